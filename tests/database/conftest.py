"""Fixtures: synthetic analysis folders in the imaging stage's output format, and databases built from them."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from pavedem.database.store import import_analysis
from synthetic_analysis import labelled_outlines as labelled
from synthetic_analysis import write_analysis_dir


@pytest.fixture(scope="session")
def analysis_dir(tmp_path_factory) -> Path:
    outlines, labels = labelled(32, seed=1)
    return write_analysis_dir(tmp_path_factory.mktemp("analysis") / "a", outlines, labels, per_image=8, tag="set_a")


@pytest.fixture(scope="session")
def other_analysis_dir(tmp_path_factory) -> Path:
    outlines, labels = labelled(16, seed=2)
    return write_analysis_dir(tmp_path_factory.mktemp("analysis") / "b", outlines, labels, per_image=8, tag="set_b")


@pytest.fixture(scope="session")
def built_db(tmp_path_factory, analysis_dir) -> Path:
    path = tmp_path_factory.mktemp("db") / "built.sqlite"
    import_analysis(path, analysis_dir, templates=["bubblepack", "edt"], progress=False)
    return path


@pytest.fixture()
def db_copy(built_db, tmp_path) -> Path:
    """A private copy of the built database, free to modify."""
    path = tmp_path / "copy.sqlite"
    shutil.copy(built_db, path)
    return path
