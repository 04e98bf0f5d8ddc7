"""The examples of the documentation run: the Python blocks of the README and the getting-started page, the
``>>>`` examples of the package's docstrings, and the ``pavedem`` commands those pages show.

Each page's Python blocks run in order as one script in a fresh interpreter, in a temporary folder where the
repository's read-only inputs (``tests/data``, ``scenarios``) sit at the relative paths the examples use, so an
example that writes files writes them there. Where a page says what its example prints ("it prints `...` and
`...`"), every quoted line must be a line of the output.
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import io
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import typer

ROOT = Path(__file__).resolve().parents[1]
PAGES = ("README.md", "docs/getting-started.md")
INPUTS = ("tests/data", "scenarios")  # read-only inputs the examples name by their path from the repository root
PACKAGE = ROOT / "python" / "pavedem"

FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
CLAIM = re.compile(r"\bprints\s+((?:`[^`]+`(?:\s*,\s*|\s+and\s+)?)+)")


def blocks(page: str, lang: str) -> list[tuple[int, str, str]]:
    """The fenced blocks of ``lang`` in ``page``: (line number, code, the prose up to the next block)."""
    text = (ROOT / page).read_text(encoding="utf-8")
    found = list(FENCE.finditer(text))
    out = []
    for k, m in enumerate(found):
        if m.group(1) != lang:
            continue
        end = found[k + 1].start() if k + 1 < len(found) else len(text)
        out.append((text.count("\n", 0, m.start()) + 1, m.group(2), text[m.end() : end]))
    return out


def claimed_output(prose: str) -> list[str]:
    """The lines the prose after an example says it prints (backquoted, after "prints")."""
    return [line for m in CLAIM.finditer(prose) for line in re.findall(r"`([^`]+)`", m.group(1))]


def workdir(tmp_path: Path) -> Path:
    """A folder where the repository's inputs are at their relative paths (symbolic links, read-only use)."""
    for rel in INPUTS:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).symlink_to(ROOT / rel, target_is_directory=True)
    return tmp_path


PAGES_WITH_CODE = [p for p in PAGES if blocks(p, "python")]


def test_the_readme_has_a_python_example_that_says_what_it_prints():
    code = blocks("README.md", "python")
    assert code, "README.md has no ```python block"
    assert any(claimed_output(prose) for _, _, prose in code), "no 'it prints `...`' after the README's example"


@pytest.mark.parametrize("page", PAGES_WITH_CODE)
def test_python_blocks_of_the_page_run_and_print_what_it_says(page, tmp_path):
    found = blocks(page, "python")
    script = "\n".join(f"# {page}:{line}\n{code}" for line, code, _ in found)
    (tmp_path / "example.py").write_text(script, encoding="utf-8")
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0"}
    run = subprocess.run(
        [sys.executable, "example.py"], cwd=workdir(tmp_path), env=env, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, f"the Python example of {page} failed:\n{run.stderr[-3000:]}"
    printed = run.stdout.splitlines()
    for _, _, prose in found:
        for line in claimed_output(prose):
            assert line in printed, f"{page} says the example prints {line!r}; it printed {printed}"


# ---------------------------------------------------------------------------------------------- the commands shown
def shown_commands(page: str) -> list[str]:
    """``pavedem ...`` command lines of a page: lines of its ``sh`` blocks and inline code spans."""
    text = (ROOT / page).read_text(encoding="utf-8")
    lines = [ln.split("#")[0].strip() for _, code, _ in blocks(page, "sh") for ln in code.splitlines()]
    lines += re.findall(r"(?<!`)`(pavedem [^`]+)`", FENCE.sub("", text))
    return [ln for ln in lines if ln.startswith("pavedem ")]


def resolve(line: str) -> tuple[list[str], object, set[str]]:
    """The command path of a shown command line, its click command and every option name valid there."""
    from pavedem.cli import app

    cmd = typer.main.get_command(app)  # typer's own click: a group is a command with `commands`
    path = []
    for tok in shlex.split(line.replace("[", " ").replace("]", " "))[1:]:
        sub = getattr(cmd, "commands", {}).get(tok)
        if sub is None:
            break
        path.append(tok)
        cmd = sub
    return path, cmd, {"--help"} | {o for p in cmd.params for o in (*p.opts, *p.secondary_opts) if o.startswith("-")}


SHOWN = sorted({(page, line) for page in PAGES for line in shown_commands(page)})


def test_the_pages_show_commands():
    assert len(SHOWN) >= 10, SHOWN


@pytest.mark.parametrize("page, line", SHOWN, ids=[f"{p}: {ln}" for p, ln in SHOWN])
def test_a_shown_command_exists_with_the_options_it_is_shown_with(page, line):
    path, cmd, names = resolve(line)
    assert path and not hasattr(cmd, "commands"), f"{page}: `{line}` names no pavedem command"
    options = {tok.split("=")[0] for tok in re.findall(r"(?<![\w.-])--?[A-Za-z][\w-]*(?:=\S*)?", line)}
    assert options <= names, f"{page}: `{line}`: no option {sorted(options - names)} of `pavedem {' '.join(path)}`"


# ---------------------------------------------------------------------------------------------- docstring examples
def modules_with_examples() -> list[str]:
    """The package's modules whose source holds a ``>>>`` example (found without importing anything)."""
    mods = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if ">>>" in path.read_text(encoding="utf-8"):
            parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
            mods.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return mods


EXAMPLES = modules_with_examples()


def test_the_main_public_functions_have_examples():
    assert {
        "pavedem.imaging.analyze",
        "pavedem.shape.indices",
        "pavedem.dem.world",
        "pavedem.dem.output",
        "pavedem.scenarios",
    } <= set(EXAMPLES), EXAMPLES


@pytest.mark.parametrize("module", EXAMPLES)
def test_docstring_examples_run(module, tmp_path, monkeypatch):
    if module.split(".")[:2] == ["pavedem", "gan"] and importlib.util.find_spec("torch") is None:
        pytest.skip("the GAN's examples need the gan extra (pip install -e '.[gan]')")
    monkeypatch.chdir(workdir(tmp_path))
    mod = importlib.import_module(module)
    tests = [t for t in doctest.DocTestFinder(exclude_empty=True).find(mod, module) if t.examples]
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    report = io.StringIO()
    for t in tests:
        runner.run(t, out=report.write)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, report.getvalue()
    assert result.attempted > 0, f"{module}: every example is skipped"
