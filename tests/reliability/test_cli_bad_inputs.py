"""Table of bad inputs to every ``pavedem`` command: the exit code, one error line naming the problem, no
traceback, and nothing on disk changed (the case's own folder and the shared inputs hashed before/after).

Exit codes (docs/reliability.md): 2 = usage or bad input, 1 = runtime failure (nothing processed, check
problems). Each case builds its bad input in its own folder, then runs the command through the root app,
as ``pavedem`` does.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pavedem.cli import app
from reliability_helpers import disc_image, png_bytes, png_with_header, tree_digest
from typer.testing import CliRunner


@dataclass
class Ctx:
    tmp: Path
    inp: Any  # the session fixture conftest.Inputs

    def file(self, name: str, data: bytes | str = b"") -> Path:
        p = self.tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data.encode() if isinstance(data, str) else data)
        return p

    def folder(self, name: str) -> Path:
        p = self.tmp / name
        p.mkdir(parents=True, exist_ok=True)
        return p

    def copy(self, src: Path, name: str) -> Path:
        dst = self.tmp / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, dst)
        return dst

    def out(self) -> str:
        return str(self.tmp / "out")


@dataclass
class Case:
    id: str
    setup: Callable[[Ctx], list]
    code: int
    match: str
    known: str | None = None  # a known departure from the policy: the case is expected to fail (strict xfail)


def _analysis_csv_only(c: Ctx, edit: Callable[[list[list[str]]], None] | None = None) -> Path:
    """A copy of the shared analysis folder with only particles.csv (edited by ``edit`` on its rows)."""
    d = c.copy(c.inp.analysis, "analysis")
    (d / "particles.parquet").unlink()
    if edit is not None:
        import csv

        with open(d / "particles.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        edit(rows)
        with open(d / "particles.csv", "w", newline="") as fh:
            csv.writer(fh, lineterminator="\n").writerows(rows)
    return d


def _set_cell(column: str, value: str, row: int = 2):
    def edit(rows):
        rows[row][rows[0].index(column)] = value

    return edit


def _all_rows(column: str, value: str):
    def edit(rows):
        for r in rows[1:]:
            r[rows[0].index(column)] = value

    return edit


def _db_sql(c: Ctx, sql: str, name: str = "altered.sqlite") -> Path:
    p = c.copy(c.inp.db, name)
    con = sqlite3.connect(p)
    con.execute(sql)
    con.commit()
    con.close()
    return p


def _other_sqlite(c: Ctx) -> Path:
    p = c.tmp / "other.sqlite"
    con = sqlite3.connect(p)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    return p


def _newer_db(c: Ctx) -> Path:
    p = c.copy(c.inp.db, "newer.sqlite")
    con = sqlite3.connect(p)
    con.execute("PRAGMA user_version = 99")
    con.close()
    return p


def _result_folder(c: Ctx, name: str = "out") -> Path:
    d = c.folder(name)
    (d / "manifest.json").write_text(json.dumps({"pavedem_version": "0.1.0", "command": "pavedem images analyze"}))
    (d / "particles.csv").write_text("image\n")
    return d


def SC(c: Ctx, name: str = "pour-discs", edit: Callable[[str], str] | None = None) -> str:
    """A copy of the shipped scenario ``name`` in the case's folder, its text changed by ``edit``."""
    from pavedem.scenarios import shipped

    text = shipped(name).read_text(encoding="utf-8")
    return str(c.file(f"{name}.toml", edit(text) if edit else text))


def _drop_line(start: str) -> Callable[[str], str]:
    return lambda text: "\n".join(ln for ln in text.splitlines() if not ln.startswith(start)) + "\n"


def UNWRITABLE(c: Ctx) -> str:
    """A folder no process may create, root included (as root every permission check passes)."""
    if not Path("/proc").is_dir():
        pytest.skip("needs /proc")
    return f"/proc/pavedem-{c.tmp.parent.name}"


def _record(c: Ctx) -> Path:
    """A run record (a manifest with a scenario hash) that is not a paving run."""
    d = c.folder("record")
    manifest = {"pavedem_version": "0.1.0", "scenario_sha256": "ab" * 32, "seed": 1,
                "scenario": {"name": "pour", "particles": {"gradation": "5/8"}}, "figures": {"bodies": 3}}  # fmt: skip
    (d / "manifest.json").write_text(json.dumps(manifest))
    return d


GARBAGE_CSV = "a,b\nx,y\n"
RUN_1E12_STEPS = '[[stages]]\nkind = "run"\nsteps = 1_000_000_000_000\n\n'


def _tiff(c: Ctx, name: str, arr: np.ndarray, pages: int = 1) -> Path:
    import tifffile

    p = c.tmp / name
    p.parent.mkdir(parents=True, exist_ok=True)
    with tifffile.TiffWriter(p) as tw:
        for _ in range(pages):
            tw.write(arr)
    return p


def _checkpoint_edit(c: Ctx, edit, rehash: bool) -> Path:
    import torch
    from pavedem.gan import weights_digest

    ck = torch.load(c.inp.checkpoint, map_location="cpu", weights_only=True)
    edit(ck)
    if rehash:
        ck["weights_sha256"] = weights_digest(ck)
    p = c.tmp / "edited.pt"
    torch.save(ck, p)
    return p


def _nan_weight(ck):
    name = next(n for n, v in ck["generator"].items() if v.is_floating_point())
    ck["generator"][name].view(-1)[0] = float("nan")
    ck.get("generator_ema", ck["generator"])[name].view(-1)[0] = float("nan")


def _nudge_weight(ck):
    name = next(n for n, v in ck["critic"].items() if v.is_floating_point())
    ck["critic"][name].view(-1)[0] += 1e-3


IMG = "images"
A = lambda c: str(c.inp.analysis)  # noqa: E731
DB = lambda c: str(c.inp.db)  # noqa: E731
IMGS = lambda c: str(c.inp.images)  # noqa: E731
ONE = lambda c: str(sorted(c.inp.images.glob("*.png"))[0])  # noqa: E731
DISC = lambda c: str(c.file("disc/d.png", png_bytes(disc_image())))  # noqa: E731

CASES = [
    # ---------------------------------------------------------------- images analyze
    Case(
        "images/no-such-path", lambda c: ["images", "analyze", str(c.tmp / "nope"), "--out", c.out()], 2, "no such file"
    ),
    Case(
        "images/empty-folder",
        lambda c: ["images", "analyze", str(c.folder("empty")), "--out", c.out(), "--mm-per-px", "0.1"],
        2,
        "no image files",
    ),
    Case(
        "images/folder-all-unreadable",
        lambda c: [
            "images",
            "analyze",
            str(c.file("bad/a.png", b"\x89PNG\r\n\x1a\nxx").parent),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        1,
        "failed to read",
    ),
    Case(
        "images/folder-all-garbage-jpeg",
        lambda c: [
            "images",
            "analyze",
            str(c.file("bad/a.jpg", b"\xff\xd8\xffjunk" * 3).parent),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        1,
        "failed",
    ),
    Case(
        "images/empty-file",
        lambda c: ["images", "analyze", str(c.file("e.png")), "--out", c.out(), "--mm-per-px", "0.1"],
        2,
        "empty",
    ),
    Case(
        "images/truncated-png",
        lambda c: [
            "images",
            "analyze",
            str(c.file("t.png", png_bytes(disc_image())[:60])),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "cannot read",
    ),
    Case(
        "images/text-as-png",
        lambda c: [
            "images",
            "analyze",
            str(c.file("t.png", "hello, world\n" * 20)),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "cannot read",
    ),
    Case(
        "images/garbage-tiff",
        lambda c: [
            "images",
            "analyze",
            str(c.file("t.tif", b"II*\x00garbage" * 5)),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "cannot read",
    ),
    Case(
        "images/png-header-2e6-squared",
        lambda c: [
            "images",
            "analyze",
            str(c.file("big.png", png_with_header(2_000_000, 2_000_000))),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "over the limit",
    ),
    Case(
        "images/png-header-rgba-huge",
        lambda c: [
            "images",
            "analyze",
            str(c.file("big.png", png_with_header(300_000, 300_000, colour=6))),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "over the limit",
    ),
    Case(
        "images/png-header-palette-huge",
        lambda c: [
            "images",
            "analyze",
            str(c.file("big.png", png_with_header(200_000, 200_000, colour=3))),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "limit",
    ),
    Case(
        "images/png-header-huge-in-folder",
        lambda c: [
            "images",
            "analyze",
            str(c.file("f/big.png", png_with_header(100_000, 100_000)).parent),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        1,
        "over the limit",
    ),
    Case(
        "images/max-pixels-below-image",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "0.1", "--max-pixels", "100"],
        2,
        "over the limit of 100 pixels",
    ),
    Case(
        "images/tiff-over-limit",
        lambda c: [
            "images",
            "analyze",
            str(_tiff(c, "t.tif", disc_image())),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
            "--max-pixels",
            "50",
        ],
        2,
        "over the limit",
    ),
    Case(
        "images/max-pixels-zero",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "0.1", "--max-pixels", "0"],
        2,
        "max-pixels",
    ),
    Case(
        "images/mm-per-px-zero",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "0"],
        2,
        "mm-per-px",
    ),
    Case(
        "images/mm-per-px-negative",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "-1"],
        2,
        "mm-per-px",
    ),
    Case(
        "images/mm-per-px-nan",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "nan"],
        2,
        "mm-per-px",
    ),
    Case(
        "images/mm-per-px-inf",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "inf"],
        2,
        "mm-per-px",
    ),
    Case(
        "images/mm-per-px-text",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "abc"],
        2,
        "mm-per-px",
    ),
    Case(
        "images/polarity-unknown",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "0.1", "--polarity", "grey"],
        2,
        "polarity",
    ),
    Case(
        "images/method-unknown",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "0.1", "--method", "magic"],
        2,
        "method",
    ),
    Case(
        "images/min-area-zero",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "0.1", "--min-area-px", "0"],
        2,
        "min-area-px",
    ),
    Case(
        "images/n-points-too-few",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "0.1", "--n-points", "3"],
        2,
        "n-points",
    ),
    Case(
        "images/ga-class-factor-negative",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--mm-per-px", "0.1", "--ga-class-factor", "-2"],
        2,
        "ga-class-factor",
    ),
    Case(
        "images/out-is-a-file",
        lambda c: ["images", "analyze", DISC(c), "--out", str(c.file("out", "x")), "--mm-per-px", "0.1"],
        2,
        "is a file",
    ),
    Case(
        "images/out-under-a-file",
        lambda c: ["images", "analyze", DISC(c), "--out", str(c.file("f", "x") / "sub"), "--mm-per-px", "0.1"],
        2,
        "is a file",
    ),
    Case(
        "images/out-holds-foreign-files",
        lambda c: [
            "images",
            "analyze",
            DISC(c),
            "--out",
            str(c.file("out/notes.txt", "mine").parent),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "did not write",
    ),
    Case(
        "images/out-holds-earlier-results",
        lambda c: ["images", "analyze", DISC(c), "--out", str(_result_folder(c)), "--mm-per-px", "0.1"],
        2,
        "--overwrite",
    ),
    Case(
        "images/in-place-second-run-without-overwrite",
        lambda c: [
            "images",
            "analyze",
            str(c.copy(c.inp.images, "imgs")),
            "--out",
            str(_result_folder(c, "imgs")),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "--overwrite",
    ),
    Case("images/no-pixel-size", lambda c: ["images", "analyze", DISC(c), "--out", c.out()], 2, "no pixel size"),
    Case(
        "images/scale-csv-negative",
        lambda c: [
            "images",
            "analyze",
            str(_with_disc(c, "s", "scale.csv", "image,mm_per_px\nd.png,-1\n")),
            "--out",
            c.out(),
        ],
        1,
        "mm_per_px",
    ),
    Case(
        "images/labels-csv-bad-point",
        lambda c: [
            "images",
            "analyze",
            str(_with_disc(c, "l", "labels.csv", "image,x_px,y_px,mineral\nd.png,abc,3,basalt\n")),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        1,
        "x_px",
    ),
    Case(
        "images/multi-page-tiff",
        lambda c: [
            "images",
            "analyze",
            str(_tiff(c, "m.tif", disc_image(), pages=3)),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "multi-page",
    ),
    Case(
        "images/one-pixel-image",
        lambda c: [
            "images",
            "analyze",
            str(c.file("p.png", png_bytes(np.zeros((1, 1), np.uint8)))),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "too small",
    ),
    Case(
        "images/two-by-two-image",
        lambda c: [
            "images",
            "analyze",
            str(c.file("p.png", png_bytes(np.zeros((2, 2), np.uint8)))),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "too small",
    ),
    Case(
        "images/blank-image-no-particle",
        lambda c: [
            "images",
            "analyze",
            str(c.file("b.png", png_bytes(np.full((64, 64), 200, np.uint8)))),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        1,
        "no particle",
    ),
    Case(
        "images/blank-folder-no-particle",
        lambda c: [
            "images",
            "analyze",
            str(c.file("bl/b.png", png_bytes(np.full((64, 64), 200, np.uint8))).parent),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        1,
        "no particle",
    ),
    Case(
        "images/float-tiff-with-nan",
        lambda c: [
            "images",
            "analyze",
            str(_tiff(c, "n.tif", np.where(disc_image() > 100, np.nan, 0.2).astype(np.float32))),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
        ],
        2,
        "NaN",
    ),
    Case(
        "images/mask-of-other-size",
        lambda c: [
            "images",
            "analyze",
            str(_disc_with_mask(c, np.ones((50, 40), np.uint16))),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
            "--use-masks",
        ],
        2,
        "does not match",
    ),
    Case(
        "images/mask-not-integer",
        lambda c: [
            "images",
            "analyze",
            str(_disc_with_mask(c, np.full((96, 96), 0.5, np.float32))),
            "--out",
            c.out(),
            "--mm-per-px",
            "0.1",
            "--use-masks",
        ],
        2,
        "integer",
    ),
    Case(
        "images/unknown-option",
        lambda c: ["images", "analyze", DISC(c), "--out", c.out(), "--frobnicate"],
        2,
        "frobnicate",
    ),
    Case("images/missing-out", lambda c: ["images", "analyze", DISC(c)], 2, "--out"),
    # ---------------------------------------------------------------- samples generate
    Case("samples/odd-n", lambda c: ["samples", "generate", "--out", c.out(), "--n", "33"], 2, "even"),
    Case("samples/n-zero", lambda c: ["samples", "generate", "--out", c.out(), "--n", "0"], 2, "--n"),
    Case("samples/n-negative", lambda c: ["samples", "generate", "--out", c.out(), "--n", "-4"], 2, "--n"),
    Case("samples/n-text", lambda c: ["samples", "generate", "--out", c.out(), "--n", "many"], 2, "--n"),
    Case(
        "samples/seed-negative",
        lambda c: ["samples", "generate", "--out", c.out(), "--n", "32", "--seed", "-1"],
        2,
        "--seed",
    ),
    Case(
        "samples/per-image-zero",
        lambda c: ["samples", "generate", "--out", c.out(), "--n", "32", "--per-image", "0"],
        2,
        "--per-image",
    ),
    Case(
        "samples/per-image-too-many",
        lambda c: ["samples", "generate", "--out", c.out(), "--n", "32", "--per-image", "100"],
        2,
        "--per-image",
    ),
    Case(
        "samples/out-is-a-file",
        lambda c: ["samples", "generate", "--out", str(c.file("out", "x")), "--n", "32"],
        2,
        "is a file",
    ),
    Case(
        "samples/out-under-a-file",
        lambda c: ["samples", "generate", "--out", str(c.file("f", "x") / "d"), "--n", "32"],
        2,
        "is a file",
    ),
    Case(
        "samples/out-holds-foreign-files",
        lambda c: ["samples", "generate", "--out", str(c.file("out/mine.txt", "x").parent), "--n", "32"],
        2,
        "did not write",
    ),
    Case(
        "samples/out-holds-earlier-results",
        lambda c: ["samples", "generate", "--out", str(_result_folder(c)), "--n", "32"],
        2,
        "--overwrite",
    ),
    # ---------------------------------------------------------------- db
    Case("db/check-missing", lambda c: ["db", "check", str(c.tmp / "none.sqlite")], 2, "does not exist"),
    Case(
        "db/check-junk",
        lambda c: ["db", "check", str(c.file("j.sqlite", bytes(range(256)) * 8))],
        2,
        "not a pavedem database",
    ),
    Case("db/check-empty-file", lambda c: ["db", "check", str(c.file("e.sqlite"))], 2, "empty file"),
    Case("db/check-folder", lambda c: ["db", "check", str(c.folder("d"))], 2, "is a directory"),
    Case("db/check-foreign-sqlite", lambda c: ["db", "check", str(_other_sqlite(c))], 2, "not a pavedem database"),
    Case("db/check-newer-schema", lambda c: ["db", "check", str(_newer_db(c))], 2, "newer pavedem"),
    Case(
        "db/check-altered-index",
        lambda c: [
            "db",
            "check",
            str(
                _db_sql(
                    c,
                    "UPDATE indices SET value = value + 1 WHERE particle = 1 AND name = "
                    "(SELECT min(name) FROM indices WHERE particle = 1 AND value IS NOT NULL)",
                )
            ),
        ],
        1,
        "checksum",
    ),
    Case(
        "db/check-altered-label",
        lambda c: ["db", "check", str(_db_sql(c, "UPDATE particles SET mineral = 'granite' WHERE id = 1"))],
        1,
        "checksum",
    ),
    Case(
        "db/check-altered-contour",
        lambda c: [
            "db",
            "check",
            str(_db_sql(c, "UPDATE particles SET contour = zeroblob(length(contour)) WHERE id = 2")),
        ],
        1,
        "checksum",
    ),
    Case(
        "db/check-altered-template",
        lambda c: ["db", "check", str(_db_sql(c, "UPDATE templates SET coverage = 0.5 WHERE id = 1"))],
        1,
        "checksum",
    ),
    Case(
        "db/check-altered-pebbles",
        lambda c: [
            "db",
            "check",
            str(_db_sql(c, "UPDATE templates SET pebbles = zeroblob(length(pebbles)) WHERE id = 1")),
        ],
        1,
        "template 1",
    ),
    Case(
        "db/check-removed-checksum",
        lambda c: ["db", "check", str(_db_sql(c, "UPDATE particles SET checksum = NULL WHERE id = 3"))],
        1,
        "no checksum",
    ),
    Case(
        "db/check-deleted-index-row",
        lambda c: [
            "db",
            "check",
            str(
                _db_sql(
                    c,
                    "DELETE FROM indices WHERE particle = 2 AND name = "
                    "(SELECT max(name) FROM indices WHERE particle = 2)",
                )
            ),
        ],
        1,
        "checksum",
    ),
    Case(
        "db/check-truncated-file",
        lambda c: ["db", "check", str(c.file("t.sqlite", c.inp.db.read_bytes()[: len(c.inp.db.read_bytes()) // 2]))],
        2,
        "corrupt",
    ),
    Case(
        "db/stats-junk",
        lambda c: ["db", "stats", str(c.file("j.sqlite", "not a database" * 20))],
        2,
        "not a pavedem database",
    ),
    Case(
        "db/list-junk",
        lambda c: ["db", "list", str(c.file("j.sqlite", "not a database" * 20))],
        2,
        "not a pavedem database",
    ),
    Case("db/list-missing", lambda c: ["db", "list", str(c.tmp / "none.sqlite")], 2, "does not exist"),
    Case("db/query-range-syntax", lambda c: ["db", "query", DB(c), "--range", "ga"], 2, "INDEX=LOW:HIGH"),
    Case(
        "db/query-range-not-number",
        lambda c: ["db", "query", DB(c), "--range", "circularity=a:b"],
        2,
        "could not convert",
    ),
    Case("db/query-unknown-index", lambda c: ["db", "query", DB(c), "--range", "nosuch=1:2"], 2, "no index named"),
    Case("db/query-where-syntax", lambda c: ["db", "query", DB(c), "--where", "mineral"], 2, "LABEL=VALUE"),
    Case("db/query-where-unknown-label", lambda c: ["db", "query", DB(c), "--where", "colour=red"], 2, "cannot filter"),
    Case("db/query-format-unknown", lambda c: ["db", "query", DB(c), "--format", "xml"], 2, "--format"),
    Case("db/show-short-uuid", lambda c: ["db", "show", DB(c), "ab"], 2, "6 characters"),
    Case("db/show-unknown-uuid", lambda c: ["db", "show", DB(c), "abcdef00"], 2, "no particle"),
    Case(
        "db/export-format-unknown",
        lambda c: ["db", "export", DB(c), str(c.tmp / "x.bin"), "--format", "bin"],
        2,
        "format",
    ),
    Case("db/export-out-is-folder", lambda c: ["db", "export", DB(c), str(c.folder("o")), "--format", "json"], 2, "o"),
    Case("db/export-out-under-file", lambda c: ["db", "export", DB(c), str(c.file("f", "x") / "x.json")], 2, "f"),
    Case(
        "db/export-gallery-no-templates-of-method",
        lambda c: ["db", "export", DB(c), str(c.tmp / "g.png"), "--format", "gallery", "--method", "edt"],
        2,
        "no edt templates",
    ),
    Case(
        "db/import-into-junk",
        lambda c: ["db", "import", str(c.file("j.sqlite", "junk" * 100)), A(c), "--no-progress"],
        2,
        "not a pavedem database",
    ),
    Case(
        "db/import-into-newer", lambda c: ["db", "import", str(_newer_db(c)), A(c), "--no-progress"], 2, "newer pavedem"
    ),
    Case(
        "db/import-source-missing",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), str(c.tmp / "none"), "--no-progress"],
        2,
        "not a folder",
    ),
    Case(
        "db/import-source-without-tables",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), str(c.folder("nothing")), "--no-progress"],
        2,
        "neither",
    ),
    Case(
        "db/import-csv-non-numeric-cell",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _set_cell("circularity", "abc", 3))),
            "--no-progress",
        ],
        2,
        "row 3 (line 4), column 'circularity'",
    ),
    Case(
        "db/import-csv-text-in-particle-id",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _set_cell("particle_id", "x1"))),
            "--no-progress",
        ],
        2,
        "column 'particle_id'",
    ),
    Case(
        "db/import-csv-fractional-particle-id",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _set_cell("particle_id", "1.5"))),
            "--no-progress",
        ],
        2,
        "particle_id must be an integer",
    ),
    Case(
        "db/import-csv-infinite-particle-id",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _set_cell("particle_id", "inf"))),
        ],
        2,
        "particle_id must be an integer",
    ),
    Case(
        "db/import-csv-particle-id-over-64-bits",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _set_cell("particle_id", "1e19"))),
        ],
        2,
        "particle_id must be an integer",
    ),
    Case(
        "db/import-csv-short-row",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, lambda rows: rows[2].pop())),
            "--no-progress",
        ],
        2,
        "fewer cells",
    ),
    Case(
        "db/import-csv-long-row",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, lambda rows: rows[2].append("9"))),
            "--no-progress",
        ],
        2,
        "more cells",
    ),
    Case(
        "db/import-csv-repeated-column",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, lambda rows: rows[0].__setitem__(1, rows[0][0]))),
            "--no-progress",
        ],
        2,
        "repeated",
    ),
    Case(
        "db/import-csv-bad-abrasion",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _set_cell("abrasion", "sideways"))),
            "--no-progress",
        ],
        2,
        "abrasion",
    ),
    Case(
        "db/import-csv-bad-source",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _set_cell("source", "dreamt"))),
            "--no-progress",
        ],
        2,
        "source",
    ),
    Case(
        "db/import-csv-negative-scale",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _set_cell("mm_per_px", "-0.1"))),
            "--no-progress",
        ],
        2,
        "mm_per_px",
    ),
    Case(
        "db/import-csv-not-utf8",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), str(_binary_csv(c)), "--no-progress"],
        2,
        "UTF-8",
    ),
    Case(
        "db/import-empty-table",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, lambda rows: rows.__delitem__(slice(1, None)))),
            "--no-progress",
        ],
        1,
        "table is empty",
    ),
    Case(
        "db/import-all-rows-invalid-skipped",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _all_rows("abrasion", "sideways"))),
            "--on-invalid",
            "skip",
            "--no-progress",
        ],
        1,
        "invalid",
    ),
    Case(
        "db/import-unknown-contour-key",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_analysis_csv_only(c, _set_cell("contour_key", "nosuch#1"))),
            "--no-progress",
        ],
        2,
        "no contour with this key",
    ),
    Case(
        "db/import-npz-missing",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), str(_without(c, "contours.npz")), "--no-progress"],
        2,
        "contours.npz is missing",
    ),
    Case(
        "db/import-npz-garbage",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_replace(c, "contours.npz", b"PK\x03\x04garbage")),
            "--no-progress",
        ],
        2,
        "cannot be read",
    ),
    Case(
        "db/import-npz-nan-contour",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), str(_nan_contour(c)), "--no-progress"],
        2,
        "contour",
    ),
    Case(
        "db/import-parquet-garbage",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_replace(c, "particles.parquet", b"PAR1garbagePAR1")),
            "--no-progress",
        ],
        2,
        "cannot be read",
    ),
    Case(
        "db/import-manifest-garbage",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(_replace(c, "manifest.json", b"{not json")),
            "--no-progress",
        ],
        2,
        "not valid JSON",
    ),
    Case(
        "db/import-on-duplicate-unknown",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), A(c), "--on-duplicate", "maybe", "--no-progress"],
        2,
        "on_duplicate",
    ),
    Case(
        "db/import-on-invalid-unknown",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), A(c), "--on-invalid", "maybe", "--no-progress"],
        2,
        "on_invalid",
    ),
    Case(
        "db/import-method-unknown",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), A(c), "--method", "voronoi", "--no-progress"],
        2,
        "template method",
    ),
    Case(
        "db/import-source-override-unknown",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), A(c), "--source", "alien", "--no-progress"],
        2,
        "source_override",
    ),
    Case(
        "db/import-gan-without-model",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), A(c), "--source", "gan", "--no-progress"],
        2,
        "model_id",
    ),
    Case(
        "db/import-unknown-model-id",
        lambda c: [
            "db",
            "import",
            str(c.copy(c.inp.db, "c.sqlite")),
            A(c),
            "--source",
            "gan",
            "--model-id",
            "77",
            "--no-progress",
        ],
        2,
        "not registered",
    ),
    Case(
        "db/import-duplicate-refused",
        lambda c: [
            "db",
            "import",
            str(c.copy(c.inp.db, "c.sqlite")),
            A(c),
            "--on-duplicate",
            "refuse",
            "--no-progress",
        ],
        2,
        "already in",
    ),
    Case(
        "db/import-json-garbage",
        lambda c: ["db", "import", str(c.tmp / "n.sqlite"), str(c.file("x.json", "{oops")), "--no-progress"],
        2,
        "cannot be read as JSON",
    ),
    Case(
        "db/import-json-wrong-format",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(c.file("x.json", '{"format": "other"}')),
            "--no-progress",
        ],
        2,
        "not a pavedem database export",
    ),
    Case(
        "db/import-json-malformed-rows",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(c.file("x.json", '{"format": "pavedem-aggregate-database", "schema_version": 2, "particles": [1, 2]}')),
            "--no-progress",
        ],
        2,
        "well-formed",
    ),
    Case(
        "db/import-json-newer",
        lambda c: [
            "db",
            "import",
            str(c.tmp / "n.sqlite"),
            str(c.file("x.json", '{"format": "pavedem-aggregate-database", "schema_version": 9}')),
            "--no-progress",
        ],
        2,
        "newer",
    ),
    Case(
        "db/import-json-into-non-empty",
        lambda c: [
            "db",
            "import",
            str(c.copy(c.inp.db, "c.sqlite")),
            str(c.file("x.json", '{"format": "pavedem-aggregate-database", "schema_version": 2}')),
            "--no-progress",
        ],
        2,
        "not empty",
    ),
    Case("db/init-junk", lambda c: ["db", "init", str(c.file("j.sqlite", "junk" * 100))], 2, "not a pavedem database"),
    Case("db/init-folder", lambda c: ["db", "init", str(c.folder("d"))], 2, "is a directory"),
    Case("db/init-newer", lambda c: ["db", "init", str(_newer_db(c))], 2, "newer pavedem"),
    Case("db/init-foreign-sqlite", lambda c: ["db", "init", str(_other_sqlite(c))], 2, "not a pavedem database"),
    # ---------------------------------------------------------------- gan
    Case(
        "gan/sample-garbage-checkpoint",
        lambda c: ["gan", "sample", str(c.file("g.pt", b"\x00" * 100)), "--db", str(c.tmp / "x.sqlite"), "-n", "2"],
        2,
        "corrupt",
    ),
    Case(
        "gan/sample-missing-checkpoint",
        lambda c: ["gan", "sample", str(c.tmp / "none.pt"), "--db", str(c.tmp / "x.sqlite"), "-n", "2"],
        2,
        "does not exist",
    ),
    Case(
        "gan/sample-n-zero",
        lambda c: ["gan", "sample", str(c.inp.checkpoint), "--db", str(c.tmp / "x.sqlite"), "-n", "0"],
        2,
        "-n",
    ),
    Case(
        "gan/sample-seed-negative",
        lambda c: ["gan", "sample", str(c.inp.checkpoint), "--db", str(c.tmp / "x.sqlite"), "-n", "2", "--seed", "-3"],
        2,
        "--seed",
    ),
    Case(
        "gan/sample-db-junk",
        lambda c: [
            "gan",
            "sample",
            str(c.inp.checkpoint),
            "--db",
            str(c.file("j.sqlite", "junk" * 100)),
            "-n",
            "2",
            "--size-class",
            "5.6-8",
            "--abrasion",
            "before",
            "--out",
            c.out(),
        ],
        2,
        "not a pavedem database",
    ),
    Case(
        "gan/sample-db-folder",
        lambda c: [
            "gan",
            "sample",
            str(c.inp.checkpoint),
            "--db",
            str(c.folder("d")),
            "-n",
            "2",
            "--size-class",
            "5.6-8",
            "--abrasion",
            "before",
            "--out",
            c.out(),
        ],
        2,
        "is a folder",
    ),
    Case(
        "gan/sample-out-is-file",
        lambda c: [
            "gan",
            "sample",
            str(c.inp.checkpoint),
            "--db",
            str(c.tmp / "x.sqlite"),
            "-n",
            "2",
            "--size-class",
            "5.6-8",
            "--abrasion",
            "before",
            "--out",
            str(c.file("o", "x")),
        ],
        2,
        "is a file",
    ),
    Case(
        "gan/sample-unknown-class",
        lambda c: [
            "gan",
            "sample",
            str(c.inp.checkpoint),
            "--db",
            str(c.tmp / "x.sqlite"),
            "-n",
            "2",
            "--size-class",
            "99-100",
            "--abrasion",
            "before",
            "--out",
            c.out(),
        ],
        2,
        "not a class",
    ),
    Case(
        "gan/sample-missing-class",
        lambda c: [
            "gan",
            "sample",
            str(c.inp.checkpoint),
            "--db",
            str(c.tmp / "x.sqlite"),
            "-n",
            "2",
            "--out",
            c.out(),
        ],
        2,
        "conditioned on",
    ),
    Case(
        "gan/sample-nothing-passes",
        lambda c: [
            "gan",
            "sample",
            str(c.inp.empty_checkpoint),
            "--db",
            str(c.tmp / "x.sqlite"),
            "-n",
            "3",
            "--size-class",
            "5.6-8",
            "--abrasion",
            "before",
            "--out",
            c.out(),
        ],
        1,
        "passed the quality filter",
    ),
    Case(
        "gan/sample-altered-weights",
        lambda c: [
            "gan",
            "sample",
            str(_checkpoint_edit(c, _nudge_weight, rehash=False)),
            "--db",
            str(c.tmp / "x.sqlite"),
            "-n",
            "2",
        ],
        2,
        "checksum",
    ),
    Case(
        "gan/sample-nan-weights",
        lambda c: [
            "gan",
            "sample",
            str(_checkpoint_edit(c, _nan_weight, rehash=True)),
            "--db",
            str(c.tmp / "x.sqlite"),
            "-n",
            "2",
        ],
        2,
        "NaN",
    ),
    Case(
        "gan/sample-foreign-torch-file",
        lambda c: [
            "gan",
            "sample",
            str(_torch_file(c, {"weights": [1, 2]})),
            "--db",
            str(c.tmp / "x.sqlite"),
            "-n",
            "2",
        ],
        2,
        "not a pavedem GAN",
    ),
    Case(
        "gan/sample-unsupported-version",
        lambda c: [
            "gan",
            "sample",
            str(_checkpoint_edit(c, lambda ck: ck.__setitem__("version", 99), rehash=False)),
            "--db",
            str(c.tmp / "x.sqlite"),
            "-n",
            "2",
        ],
        2,
        "not supported",
    ),
    Case(
        "gan/sample-missing-weights",
        lambda c: [
            "gan",
            "sample",
            str(_checkpoint_edit(c, lambda ck: ck.pop("critic"), rehash=False)),
            "--db",
            str(c.tmp / "x.sqlite"),
            "-n",
            "2",
        ],
        2,
        "lacks",
    ),
    Case(
        "gan/train-source-missing",
        lambda c: ["gan", "train", str(c.tmp / "none"), "--steps", "1", "--out", c.out()],
        2,
        "neither",
    ),
    Case("gan/train-steps-zero", lambda c: ["gan", "train", A(c), "--steps", "0", "--out", c.out()], 2, "--steps"),
    Case(
        "gan/train-holdout-out-of-range",
        lambda c: ["gan", "train", A(c), "--holdout", "1.5", "--out", c.out()],
        2,
        "--holdout",
    ),
    Case("gan/train-seed-negative", lambda c: ["gan", "train", A(c), "--seed", "-1", "--out", c.out()], 2, "--seed"),
    Case(
        "gan/train-out-is-file",
        lambda c: ["gan", "train", A(c), "--steps", "1", "--out", str(c.file("o", "x"))],
        2,
        "is a file",
    ),
    Case(
        "gan/train-db-junk",
        lambda c: [
            "gan",
            "train",
            A(c),
            "--steps",
            "1",
            "--out",
            c.out(),
            "--db",
            str(c.file("j.sqlite", "junk" * 100)),
        ],
        2,
        "not a pavedem database",
    ),
    Case(
        "gan/train-source-junk-db",
        lambda c: ["gan", "train", str(c.file("j.sqlite", "junk" * 100)), "--steps", "1", "--out", c.out()],
        2,
        "not a pavedem database",
    ),
    Case(
        "gan/train-checkpoint-every-zero",
        lambda c: ["gan", "train", A(c), "--checkpoint-every", "0", "--out", c.out()],
        2,
        "--checkpoint-every",
    ),
    Case(
        "gan/validate-garbage-checkpoint",
        lambda c: ["gan", "validate", str(c.file("g.pt", b"junk" * 30)), "--source", A(c), "--out", c.out()],
        2,
        "corrupt",
    ),
    Case(
        "gan/validate-n-zero",
        lambda c: ["gan", "validate", str(c.inp.checkpoint), "--source", A(c), "--n-per-class", "0", "--out", c.out()],
        2,
        "--n-per-class",
    ),
    # ---------------------------------------------------------------- run: the scenario file
    Case("run/missing-file", lambda c: ["run", str(c.tmp / "none.toml"), "--check"], 2, "no such file"),
    Case("run/file-is-folder", lambda c: ["run", str(c.folder("s")), "--check"], 2, "is a folder"),
    Case(
        "run/empty-file",
        lambda c: ["run", str(c.file("e.toml")), "--check"],
        2,
        "name: missing",
    ),
    Case("run/not-toml", lambda c: ["run", str(c.file("b.toml", "name = [unclosed")), "--check"], 2, "not valid TOML"),
    Case("run/not-utf8", lambda c: ["run", str(c.file("b.toml", b"\xff\xfe\x00x")), "--check"], 2, "UTF-8"),
    Case(
        "run/unknown-top-key",
        lambda c: ["run", SC(c, edit=lambda t: "frobnicate = 1\n" + t), "--check"],
        2,
        "frobnicate = 1: unknown key",
    ),
    Case(
        "run/unknown-table-key",
        lambda c: ["run", SC(c, edit=lambda t: t.replace("[outputs]\n", "[outputs]\nframez = true\n")), "--check"],
        2,
        "outputs.framez = True: unknown key",
    ),
    Case("run/missing-name", lambda c: ["run", SC(c, edit=_drop_line("name =")), "--check"], 2, "name: missing"),
    Case(
        "run/missing-stages",
        lambda c: ["run", SC(c, edit=lambda t: t.replace("[[stages]]", "[[stagez]]")), "--check"],
        2,
        "stagez",
    ),
    Case(
        "run/seed-text",
        lambda c: ["run", SC(c, edit=lambda t: t.replace("seed = 1", "seed = 'x'")), "--check"],
        2,
        "seed = 'x'",
    ),
    Case(
        "run/unknown-geometry",
        lambda c: ["run", SC(c, edit=lambda t: t.replace('kind = "box"', 'kind = "sphere"')), "--check"],
        2,
        "geometry[0].kind = 'sphere': unknown kind",
    ),
    Case(
        "run/unknown-law",
        lambda c: ["run", SC(c, edit=lambda t: t.replace('law = "pfc-linear"', 'law = "hertz"', 1)), "--check"],
        2,
        "contacts[0].law",
    ),
    Case(
        "run/duplicate-key",
        lambda c: ["run", SC(c, edit=lambda t: t.replace("seed = 1", "seed = 1\nseed = 2")), "--check"],
        2,
        "not valid TOML",
    ),
    Case(
        "run/gradation-csv-missing",
        lambda c: ["run", SC(c), "--set", "particles.gradation='none.csv'", "--check"],
        2,
        "none.csv",
    ),
    Case(
        "run/gradation-csv-garbage",
        lambda c: ["run", SC(c), "--set", f"particles.gradation='{c.file('g.csv', GARBAGE_CSV)}'", "--check"],
        2,
        "g.csv",
    ),
    # ---------------------------------------------------------------- run: --set values
    Case("run/set-syntax", lambda c: ["run", SC(c), "--set", "seed", "--check"], 2, "expected key.path=value"),
    Case("run/set-no-key", lambda c: ["run", SC(c), "--set", "=3", "--check"], 2, "expected key.path=value"),
    Case("run/set-unknown-key", lambda c: ["run", SC(c), "--set", "nosuch=1", "--check"], 2, "nosuch = 1: unknown"),
    Case("run/set-text-for-int", lambda c: ["run", SC(c), "--set", "seed=abc", "--check"], 2, "seed = 'abc'"),
    Case("run/set-negative-seed", lambda c: ["run", SC(c), "--set", "seed=-1", "--check"], 2, "seed = -1"),
    Case("run/set-count-zero", lambda c: ["run", SC(c), "--set", "stages[0].count=0", "--check"], 2, "count = 0"),
    Case(
        "run/set-index-out-of-range",
        lambda c: ["run", SC(c), "--set", "stages[9].count=3", "--check"],
        2,
        "no item [9]",
    ),
    Case(
        "run/set-friction-nan",
        lambda c: ["run", SC(c), "--set", "contacts[0].friction=nan", "--check"],
        2,
        "contacts[0].friction = nan",
    ),
    Case(
        "run/set-friction-negative",
        lambda c: ["run", SC(c), "--set", "contacts[0].friction=-0.5", "--check"],
        2,
        "contacts[0].friction = -0.5",
    ),
    Case(
        "run/set-modulus-inf",
        lambda c: ["run", SC(c), "--set", "contacts[0].emod=inf", "--check"],
        2,
        "contacts[0].emod",
    ),
    Case(
        "run/set-gravity-inf",
        lambda c: ["run", SC(c), "--set", "engine.gravity=[0.0,-inf]", "--check"],
        2,
        "engine.gravity[1] = -inf: expected a finite number",
    ),
    Case(
        "run/set-count-huge",
        lambda c: ["run", SC(c), "--set", "stages[0].count=1e15", "--check"],
        2,
        "stages[0].count = 1000000000000000: expected at most 10,000,000 particles",
    ),
    Case(
        "run/bed-height-huge",
        lambda c: ["run", SC(c, edit=lambda t: t.replace("count = 600", "bed_height = 1e5")), "--check"],
        2,
        "stages[0].bed_height = 100000.0: a solid area needing at least",
    ),
    Case(
        "run/steps-huge",
        lambda c: ["run", SC(c, edit=lambda t: t.replace("[recorders]", RUN_1E12_STEPS + "[recorders]")), "--check"],
        2,
        "stages[1].steps = 1000000000000: expected at most 1e+10 time steps",
    ),
    Case(
        "run/set-density-zero",
        lambda c: ["run", SC(c), "--set", "materials.aggregate.density=0", "--check"],
        2,
        "density",
    ),
    Case(
        "run/set-unknown-stage-kind",
        lambda c: ["run", SC(c), "--set", "stages[0].kind='dance'", "--check"],
        2,
        "unknown kind",
    ),
    Case(
        "run/set-unknown-particle-kind",
        lambda c: ["run", SC(c), "--set", "particles.kind='cubes'", "--check"],
        2,
        "particles.kind = 'cubes'",
    ),
    Case(
        "run/set-unknown-gradation",
        lambda c: ["run", SC(c), "--set", "particles.gradation='nosuch'", "--check"],
        2,
        "is not built in",
    ),
    Case(
        "run/set-cutoff-above-sieves",
        lambda c: ["run", SC(c), "--set", "particles.cutoff_mm=1e300", "--check"],
        2,
        "below the largest sieve",
    ),
    Case(
        "run/set-region-reversed",
        lambda c: ["run", SC(c), "--set", "stages[0].region=[0.2,0.0,0.01,0.0]", "--check"],
        2,
        "xmin < xmax",
    ),
    Case(
        "run/set-region-unclosed",
        lambda c: ["run", SC(c), "--set", "stages[0].region=[0.2,", "--check"],
        2,
        "stages[0].region",
    ),
    Case(
        "run/set-two-fill-targets",
        lambda c: ["run", SC(c), "--set", "stages[0].solid_area_m2=0.01", "--check"],
        2,
        "exactly one target",
    ),
    Case(
        "run/set-unknown-wall",
        lambda c: ["run", SC(c), "--set", "analyses[0].wall='nosuch'", "--check"],
        2,
        "analyses[0].wall = 'nosuch'",
    ),
    Case(
        "run/set-database-missing",
        lambda c: ["run", SC(c, "pour-clumps"), "--set", f"particles.database='{c.tmp / 'none.sqlite'}'", "--check"],
        2,
        "none.sqlite",
    ),
    Case(
        "run/set-database-junk",
        lambda c: [
            "run",
            SC(c, "pour-clumps"),
            "--set",
            f"particles.database='{c.file('j.sqlite', 'junk' * 50)}'",
            "--check",
        ],
        2,
        "not a pavedem database",
    ),
    Case(
        "run/set-database-folder",
        lambda c: ["run", SC(c, "pour-clumps"), "--set", f"particles.database='{c.folder('d')}'", "--check"],
        2,
        "no such file",
    ),
    Case(
        "run/set-database-foreign-sqlite",
        lambda c: ["run", SC(c, "pour-clumps"), "--set", f"particles.database='{_other_sqlite(c)}'", "--check"],
        2,
        "not a pavedem database",
    ),
    Case(
        "run/set-database-newer",
        lambda c: ["run", SC(c, "pour-clumps"), "--set", f"particles.database='{_newer_db(c)}'", "--check"],
        2,
        "newer",
    ),
    # ---------------------------------------------------------------- run: options, outputs, --resume
    Case("run/no-file", lambda c: ["run"], 2, "give a scenario FILE"),
    Case("run/file-and-resume", lambda c: ["run", SC(c), "--resume", str(c.folder("p"))], 2, "give a scenario FILE"),
    Case("run/threads-zero", lambda c: ["run", SC(c), "--threads", "0", "--check"], 2, "--threads"),
    Case(
        "run/out-is-file",
        lambda c: ["run", SC(c), "--set", "stages[0].count=5", "--out", str(c.file("o", "x"))],
        2,
        "Not a directory",
    ),
    Case(
        "run/out-under-file",
        lambda c: ["run", SC(c), "--set", "stages[0].count=5", "--out", str(c.file("o", "x") / "r")],
        2,
        "Not a directory",
    ),
    Case(
        "run/out-unwritable",
        lambda c: ["run", SC(c), "--set", "stages[0].count=5", "--out", UNWRITABLE(c)],
        2,
        "/proc/",
    ),
    Case(
        "run/resume-missing",
        lambda c: ["run", "--resume", str(c.tmp / "none.partial")],
        2,
        "not an interrupted run record",
    ),
    Case(
        "run/resume-empty-folder", lambda c: ["run", "--resume", str(c.folder("p"))], 2, "not an interrupted run record"
    ),
    Case("run/resume-file", lambda c: ["run", "--resume", str(c.file("p", "x"))], 2, "not an interrupted run record"),
    Case(
        "run/resume-complete-record",
        lambda c: ["run", "--resume", str(_result_folder(c, "done"))],
        2,
        "nothing to resume",
    ),
    Case(
        "run/resume-damaged-partial",
        lambda c: ["run", "--resume", str(c.file("r.partial/progress.json", "{garbage").parent)],
        2,
        "scenario.json",
    ),
    # ---------------------------------------------------------------- sweep
    Case("sweep/missing-file", lambda c: ["sweep", str(c.tmp / "none.toml"), "--check"], 2, "no such file"),
    Case("sweep/not-toml", lambda c: ["sweep", str(c.file("b.toml", "x = [1")), "--check"], 2, "not valid TOML"),
    Case("sweep/vary-syntax", lambda c: ["sweep", SC(c), "--vary", "friction", "--check"], 2, "key=value1,value2"),
    Case("sweep/vary-no-values", lambda c: ["sweep", SC(c), "--vary", "friction=", "--check"], 2, "key=value1,value2"),
    Case(
        "sweep/vary-unknown-key",
        lambda c: ["sweep", SC(c), "--vary", "nosuch=1", "--check"],
        2,
        "nosuch = 1: unknown key",
    ),
    Case(
        "sweep/vary-text-value",
        lambda c: ["sweep", SC(c), "--vary", "friction=a", "--check"],
        2,
        "contacts[0].friction = 'a'",
    ),
    Case(
        "sweep/vary-two-bad-values",
        lambda c: ["sweep", SC(c), "--vary", "friction=a,b", "--check"],
        2,
        "friction",
    ),
    Case("sweep/seeds-text", lambda c: ["sweep", SC(c), "--seeds", "x", "--check"], 2, "--seeds 'x'"),
    Case("sweep/seeds-zero", lambda c: ["sweep", SC(c), "--seeds", "0", "--check"], 2, "seeds = 0"),
    Case("sweep/seeds-negative", lambda c: ["sweep", SC(c), "--seeds", "1,-2", "--check"], 2, "distinct seeds >= 0"),
    Case("sweep/seeds-repeated", lambda c: ["sweep", SC(c), "--seeds", "1,1", "--check"], 2, "distinct seeds"),
    Case("sweep/set-bad-value", lambda c: ["sweep", SC(c), "--set", "seed=abc", "--check"], 2, "seed = 'abc'"),
    Case("sweep/workers-zero", lambda c: ["sweep", SC(c), "--workers", "0", "--check"], 2, "--workers"),
    Case("sweep/threads-zero", lambda c: ["sweep", SC(c), "--threads", "0", "--check"], 2, "--threads"),
    Case(
        "sweep/out-is-file",
        lambda c: ["sweep", SC(c), "--set", "stages[0].count=5", "--out", str(c.file("o", "x")), "--workers", "1"],
        2,
        "is a file, not a folder",
    ),
    Case(
        "sweep/out-unwritable",
        lambda c: ["sweep", SC(c), "--set", "stages[0].count=5", "--out", UNWRITABLE(c), "--workers", "1"],
        2,
        "is not writable",
    ),
    # ---------------------------------------------------------------- compare
    Case(
        "compare/missing",
        lambda c: ["compare", str(c.tmp / "none"), "--out", c.out()],
        2,
        "no such folder",
    ),
    Case(
        "compare/empty-folder",
        lambda c: ["compare", str(c.folder("e")), "--out", c.out()],
        2,
        "not a run record",
    ),
    Case(
        "compare/a-file",
        lambda c: ["compare", str(c.file("n.txt", "x")), "--out", c.out()],
        2,
        "not a run record",
    ),
    Case(
        "compare/not-paving",
        lambda c: ["compare", str(_record(c)), "--out", c.out()],
        2,
        "no paving run records",
    ),
    Case(
        "compare/out-is-file",
        lambda c: ["compare", str(_record(c)), "--out", str(c.file("o", "x"))],
        2,
        "is a file, not a folder",
    ),
    # ---------------------------------------------------------------- calibrate
    Case(
        "calibrate/not-repose",
        lambda c: ["calibrate", SC(c), "--target-angle", "30", "--out", c.out()],
        2,
        "has no repose_angle analysis",
    ),
    Case(
        "calibrate/out-is-file",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "30", "--out", str(c.file("o", "x"))],
        2,
        "is a file, not a folder",
    ),
    Case(
        "calibrate/out-unwritable",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "30", "--out", UNWRITABLE(c)],
        2,
        "is not writable",
    ),
    Case(
        "calibrate/missing-file",
        lambda c: ["calibrate", str(c.tmp / "none.toml"), "--target-angle", "30", "--out", c.out()],
        2,
        "no such file",
    ),
    Case(
        "calibrate/not-toml",
        lambda c: ["calibrate", str(c.file("b.toml", "x = [1")), "--target-angle", "30", "--out", c.out()],
        2,
        "not valid TOML",
    ),
    Case("calibrate/no-target", lambda c: ["calibrate", SC(c, "repose-discs"), "--out", c.out()], 2, "--target-angle"),
    Case(
        "calibrate/target-nan",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "nan", "--out", c.out()],
        2,
        "between 0 and 90",
    ),
    Case(
        "calibrate/target-negative",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "-5", "--out", c.out()],
        2,
        "between 0 and 90",
    ),
    Case(
        "calibrate/target-over-90",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "100", "--out", c.out()],
        2,
        "between 0 and 90",
    ),
    Case(
        "calibrate/vary-unknown",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "30", "--vary", "colour", "--out", c.out()],
        2,
        "--vary 'colour'",
    ),
    Case(
        "calibrate/range-syntax",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "30", "--range", "1", "--out", c.out()],
        2,
        "expected LOW,HIGH",
    ),
    Case(
        "calibrate/range-text",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "30", "--range", "a,b", "--out", c.out()],
        2,
        "expected LOW,HIGH",
    ),
    Case(
        "calibrate/range-reversed",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "30", "--range", "1.0,0.2", "--out", c.out()],
        2,
        "low < high",
    ),
    Case(
        "calibrate/seeds-zero",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "30", "--seeds", "0", "--out", c.out()],
        2,
        "--seeds",
    ),
    Case(
        "calibrate/iterations-negative",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "30", "--iterations", "-1", "--out", c.out()],
        2,
        "--iterations",
    ),
    Case(
        "calibrate/set-bad-value",
        lambda c: ["calibrate", SC(c, "repose-discs"), "--target-angle", "30", "--set", "seed=abc", "--out", c.out()],
        2,
        "seed = 'abc'",
    ),
    # ---------------------------------------------------------------- demo: its results folder
    Case(
        "demo/earlier-results",
        lambda c: ["demo", "--quick", "--out", str(_result_folder(c))],
        2,
        "holds the results of an earlier run",
    ),
    Case(
        "demo/foreign-folder",
        lambda c: ["demo", "--quick", "--out", str(c.file("out/notes.txt", "x").parent)],
        2,
        "pavedem did not write",
    ),
    Case(
        "demo/foreign-folder-overwrite",
        lambda c: ["demo", "--quick", "--overwrite", "--out", str(c.file("out/notes.txt", "x").parent)],
        2,
        "pavedem did not write",
    ),
    Case("demo/out-unwritable", lambda c: ["demo", "--quick", "--out", UNWRITABLE(c)], 2, "is not writable"),
    # ---------------------------------------------------------------- demo and the command line itself
    Case("demo/seed-negative", lambda c: ["demo", "--out", c.out(), "--seed", "-1", "--quick"], 2, "--seed"),
    Case("demo/out-is-file", lambda c: ["demo", "--out", str(c.file("o", "x")), "--quick"], 2, "is a file"),
    Case("demo/out-under-file", lambda c: ["demo", "--out", str(c.file("o", "x") / "r"), "--quick"], 2, "is a file"),
    Case("cli/unknown-command", lambda c: ["frobnicate"], 2, "No such command"),
    Case("cli/unknown-global-option", lambda c: ["--frobnicate"], 2, "frobnicate"),
    Case("cli/unknown-subcommand", lambda c: ["db", "frobnicate"], 2, "No such command"),
    Case("cli/missing-argument", lambda c: ["db", "check"], 2, "Missing argument"),
]


def _with_disc(c: Ctx, folder: str, name: str, text: str) -> Path:
    c.file(f"{folder}/d.png", png_bytes(disc_image()))
    return c.file(f"{folder}/{name}", text).parent


def _disc_with_mask(c: Ctx, mask: np.ndarray) -> Path:
    img = c.file("disc/d.png", png_bytes(disc_image()))
    _tiff(c, "disc/d_mask.tif", mask)
    return img


def _without(c: Ctx, name: str) -> Path:
    d = c.copy(c.inp.analysis, "analysis")
    (d / name).unlink()
    return d


def _replace(c: Ctx, name: str, data: bytes) -> Path:
    d = c.copy(c.inp.analysis, "analysis")
    (d / name).write_bytes(data)
    return d


def _nan_contour(c: Ctx) -> Path:
    d = c.copy(c.inp.analysis, "analysis")
    with np.load(d / "contours.npz") as z:
        arrays = {k: z[k] for k in z.files}
    k0 = sorted(arrays)[0]
    arrays[k0] = arrays[k0].copy()
    arrays[k0][3, 0] = np.nan
    np.savez(d / "contours.npz", **arrays)
    return d


def _binary_csv(c: Ctx) -> Path:
    d = _analysis_csv_only(c)
    (d / "particles.csv").write_bytes(b"image,particle_id\n\xff\xfe\xfa,1\n")
    return d


def _torch_file(c: Ctx, obj) -> Path:
    import torch

    p = c.tmp / "foreign.pt"
    torch.save(obj, p)
    return p


def test_the_table_is_large_enough():
    assert len(CASES) >= 100 and len({c.id for c in CASES}) == len(CASES)


runner = CliRunner()


@pytest.mark.parametrize(
    "case",
    [
        pytest.param(c, id=c.id, marks=[pytest.mark.xfail(strict=True, reason=c.known)] if c.known else [])
        for c in CASES
    ],
)
def test_bad_input(case: Case, request, tmp_path):
    inp = request.getfixturevalue("gan_inputs" if case.id.startswith("gan/") else "inputs")
    ctx = Ctx(tmp_path / "case", inp)
    ctx.tmp.mkdir()
    argv = [str(a) for a in case.setup(ctx)]
    before, shared_before = tree_digest(ctx.tmp), inp.digest()
    result = runner.invoke(app, argv)
    err = result.stderr
    lines = [ln for ln in err.splitlines() if ln.startswith("pavedem: error:")]
    assert result.exit_code == case.code, f"exit {result.exit_code}, expected {case.code}\n{result.output[-3000:]}"
    assert "Traceback" not in result.output and result.exception is None or isinstance(result.exception, SystemExit), (
        result.output
    )
    assert len(lines) == 1, f"expected one error line, got:\n{err[-3000:]}"
    assert case.match in lines[0], f"{case.match!r} not in {lines[0]!r}"
    assert "internal error" not in lines[0], lines[0]
    assert tree_digest(ctx.tmp) == before, f"the case's files changed: {sorted(p.name for p in ctx.tmp.rglob('*'))}"
    assert inp.digest() == shared_before, "the shared inputs changed"
