"""Interrupts of a real ``pavedem`` process: Ctrl-C (SIGINT) and SIGTERM while a result folder is staged.

Each case starts ``pavedem demo --quick`` in a subprocess, waits until its staging folder ``.res.tmp-*``
exists (the first stage is running), sends the signal and checks the policy (docs/reliability.md): one line
``pavedem: interrupted ...`` / ``pavedem: terminated ...`` saying what was kept, exit 130 / 143, no
traceback, no staging folder left, and an earlier results folder (given with ``--overwrite``) untouched.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from reliability_helpers import tree_digest

CASES = [
    # (id, signal, exit code, text of the line, an earlier results folder given with --overwrite)
    ("sigint", signal.SIGINT, 130, "pavedem: interrupted (SIGINT, Ctrl-C); nothing was half-written", False),
    ("sigterm", signal.SIGTERM, 143, "pavedem: terminated (SIGTERM); nothing was half-written", False),
    ("sigterm-overwrite", signal.SIGTERM, 143, "pavedem: terminated (SIGTERM)", True),
]


def _earlier_results(folder: Path) -> None:
    from pavedem.manifest import write_manifest

    folder.mkdir()
    write_manifest(folder, "pavedem demo", 1, {})
    (folder / "summary.txt").write_text("the earlier run")


@pytest.mark.parametrize(("sig", "code", "text", "earlier"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_an_interrupted_command_prints_one_line_and_leaves_nothing(tmp_path, sig, code, text, earlier):
    res = tmp_path / "res"
    if earlier:
        _earlier_results(res)
    before = tree_digest(tmp_path)
    argv = [sys.executable, "-m", "pavedem.cli", "demo", "--quick", "--out", str(res)]
    proc = subprocess.Popen(
        argv + (["--overwrite"] if earlier else []),
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        # Ctrl-C's default action, also when pytest itself runs in the background (where SIGINT is ignored, and
        # a child that inherits the ignored signal never sees it)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 300
        while not list(tmp_path.glob(".res.tmp-*")):
            assert proc.poll() is None, f"the demo ended before it was interrupted: {proc.communicate()}"
            assert time.monotonic() < deadline, "no staging folder appeared"
            time.sleep(0.02)
        proc.send_signal(sig)
        _, err_bytes = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = err_bytes.decode(errors="replace")
    lines = [ln for ln in err.splitlines() if ln.startswith("pavedem:")]
    assert proc.returncode == code, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    assert len(lines) == 1 and lines[0].startswith(text), err[-3000:]
    assert tree_digest(tmp_path) == before, sorted(p.name for p in tmp_path.rglob("*"))
