"""The subpackages' one import style: a name -> submodule table ``_API`` read by a module ``__getattr__``.

Importing a subpackage loads none of its submodules; every public name resolves to the object of the submodule
the table names; the ``TYPE_CHECKING`` imports that tell type checkers what the names are agree with the table.
"""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "pavedem"
LAZY = ["database", "dem", "gan", "imaging", "scenarios", "shape"]


@pytest.mark.parametrize("name", LAZY)
def test_importing_the_subpackage_loads_none_of_its_modules(name):
    code = f"import sys, pavedem.{name}; print(sorted(m for m in sys.modules if m.startswith('pavedem.{name}.')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", f"import pavedem.{name} loaded {out.strip()}"


@pytest.mark.parametrize("name", LAZY)
def test_every_public_name_is_the_object_of_its_submodule(name):
    pkg = importlib.import_module(f"pavedem.{name}")
    table = pkg._API
    assert set(table) <= set(pkg.__all__)
    assert set(table) <= set(dir(pkg))
    for public, module in table.items():
        assert getattr(pkg, public) is getattr(importlib.import_module(f"pavedem.{name}.{module}"), public)
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        pkg.no_such_name  # noqa: B018


def _type_checking_imports(path: Path) -> dict[str, str] | None:
    """``{name: submodule}`` of the ``if TYPE_CHECKING:`` block of a package's ``__init__.py`` (None without one)."""
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            found = {}
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.module is not None
                for alias in imp.names:
                    assert alias.asname == alias.name, f"{path}: {alias.name} is not re-exported as itself"
                    found[alias.name] = imp.module.rsplit(".", 1)[-1]
            return found
    return None


# pavedem.database has no TYPE_CHECKING block yet (its names are typed Any for checkers)
@pytest.mark.parametrize("name", [n for n in LAZY if n != "database"])
def test_the_type_checkers_names_agree_with_the_table(name):
    declared = _type_checking_imports(PACKAGE / name / "__init__.py")
    assert declared == importlib.import_module(f"pavedem.{name}")._API
