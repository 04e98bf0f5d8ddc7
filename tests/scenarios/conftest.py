"""Shared fixtures of the scenario tests."""

from __future__ import annotations

from pathlib import Path

import pytest


# --------------------------------------------------------------------------------------------------
# generation (tests/scenarios/test_gradation.py, test_generate.py): small synthetic databases
# --------------------------------------------------------------------------------------------------
def _analysis(tmp_path_factory, n: int, seed: int, tag: str, labelled: bool = True) -> Path:
    from synthetic_analysis import labelled_outlines, synthetic_outlines, write_analysis_dir

    if labelled:
        outlines, labels = labelled_outlines(n, seed=seed)
    else:
        outlines, labels = synthetic_outlines(n, seed=seed), None
    return write_analysis_dir(tmp_path_factory.mktemp("analysis") / tag, outlines, labels, per_image=8, tag=tag)


@pytest.fixture(scope="session")
def gen_db(tmp_path_factory) -> Path:
    """32 synthetic particles, bubble-pack templates; minerals basalt/greywacke, size classes 5.6-8 and
    8-11.2 mm, abrasion before/after, source 'generated'."""
    from pavedem.database.store import import_analysis

    path = tmp_path_factory.mktemp("gen_db") / "labelled.sqlite"
    import_analysis(path, _analysis(tmp_path_factory, 32, 5, "gen_a"), templates="bubblepack", progress=False)
    return path


@pytest.fixture(scope="session")
def gen_db_unlabelled(tmp_path_factory) -> Path:
    """8 synthetic particles without size classes (or any label but source), bubble-pack templates."""
    from pavedem.database.store import import_analysis

    path = tmp_path_factory.mktemp("gen_db") / "unlabelled.sqlite"
    import_analysis(
        path, _analysis(tmp_path_factory, 8, 6, "gen_b", labelled=False), templates="bubblepack", progress=False
    )
    return path


@pytest.fixture(scope="session")
def gen_db_no_templates(tmp_path_factory) -> Path:
    """8 labelled particles imported without templates."""
    from pavedem.database.store import import_analysis

    path = tmp_path_factory.mktemp("gen_db") / "no_templates.sqlite"
    import_analysis(path, _analysis(tmp_path_factory, 8, 7, "gen_c"), templates=None, progress=False)
    return path


@pytest.fixture(scope="session")
def gen_db_empty(tmp_path_factory) -> Path:
    """A valid pavedem database with no particles."""
    from pavedem.database.schema import init_db

    path = tmp_path_factory.mktemp("gen_db") / "empty.sqlite"
    init_db(path)
    return path
