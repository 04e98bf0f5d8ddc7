"""Set-up shared by every test folder: this folder is put on ``sys.path``, so the helper modules beside this file
(``synthetic_analysis``: analysis folders in the imaging stage's format) import by name from any test."""

from __future__ import annotations

import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)
