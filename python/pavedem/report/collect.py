"""Find what a results folder holds and lay it out as a :class:`pavedem.report.html.Page`.

A results folder is what ``pavedem demo`` writes (``manifest.json``, ``summary.txt`` and one folder per stage,
``1_images`` ... ``6_paving``), a folder of scenario run records (``pavedem run``, sweeps, ``pavedem compare``),
or a single run record. Everything is discovered from the files:

* a *stage folder* is a direct sub-folder named ``<n>_<name>``; its figures come from the demo manifest's
  ``stages[<name>]`` and the stage's own files. The known stages (images, database, gan, dem, repose, paving) get
  a tailored layout; any other stage gets the generic one (its figures, PNGs, small CSV tables);
* a *run record* is any folder whose ``manifest.json`` has a ``scenario_sha256``; it gets a card (scenario,
  hash, seed, figures table, its PNGs, links) in the section of the stage folder it lies in;
* a missing stage or file is left out; a file that exists but cannot be read is named in the page's notes.
"""

from __future__ import annotations

import csv
import json
import math
import re
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pavedem.report.html import (
    Facts,
    Figure,
    Gallery,
    Headline,
    Links,
    Note,
    Page,
    Pairs,
    RecordCard,
    Section,
    Table,
    Text,
    fmt,
)

__all__ = ["collect", "find_records", "StageInfo", "STAGE_TITLES"]

STAGE_RE = re.compile(r"^(\d+)_([A-Za-z][A-Za-z0-9_-]*)$")
#: Folders never searched for figures (frames, snapshots and series hold data, not figures).
SKIP_DIRS = {"frames", "snapshots", "series", "__pycache__", "checkpoints"}
#: Folders with more PNGs than this are linked, not embedded (sample image sets).
MAX_PNGS_PER_DIR = 24
MAX_TABLE_ROWS = 40
#: Columns of a stage's table of run records; records beyond this many per stage get collapsed cards.
MAX_RECORD_COLUMNS = 9
MAX_OPEN_RECORDS = 2

STAGE_TITLES = {
    "images": (
        "Images and shape indices",
        "A labelled set of generated aggregate images (basalt and greywacke, four size classes, before and "
        "after a simulated Los Angeles abrasion) is segmented; every particle's sub-pixel outline in mm gets "
        "the shape indices (gradient angularity GA, Form 2D, sphericities, roundness, ...).",
    ),
    "database": (
        "Aggregate database and clump templates",
        "Every analysed particle goes into one SQLite database with its provenance and a clump template "
        "(bubble pack of overlapping discs with mass properties from the outline).",
    ),
    "gan": (
        "GAN expansion (ACWGAN-gp)",
        "An auxiliary-classifier Wasserstein GAN with gradient penalty is trained on the database's "
        "silhouettes, its samples go through the same imaging pipeline back into the database "
        "(source = gan), and it is validated against held-out real particles.",
    ),
    "dem": ("2D DEM engine", "The Rust engine pours discs into a box under gravity until they come to rest."),
    "repose": (
        "Repose-angle test",
        "The paper's section 3.3 test in 2D: a hollow cylinder is filled, lifted slowly, and the angle of the "
        "pile that runs out is measured on both flanks.",
    ),
    "paving": (
        "Paver pre-compaction: SMA 11 vs AC 11",
        "A tamper bar and a screed plate pass over a loose layer of aggregate clumps (the paper's section 5): "
        "forces on the tools, the work each does, the solid fraction ahead of and behind the paver and the "
        "particle displacement field, for the two gradations.",
    ),
}

#: What a figure shows, by file name (matched against the path relative to its stage folder, then the name).
CAPTIONS = {
    "summary.png": "Shape-index distributions before and after the simulated abrasion: histograms of GA and Form 2D "
    "over all particles (top) and per size class (bottom).",
    "template_gallery.png": "Clump templates: particle outlines (top) with the discs of their bubble-pack clump "
    "templates.",
    "losses.png": "Training losses: critic and generator losses, the Wasserstein estimate and the auxiliary "
    "classifier's accuracy against the training step.",
    "cdf_ga.png": "Cumulative distributions of gradient angularity GA, generated vs held-out real particles per class "
    "(the paper's Fig. 9).",
    "cdf_form2d.png": "Cumulative distributions of Form 2D, generated vs held-out real particles per class.",
    "cdf_sphericity_diameter.png": "Cumulative distributions of the diameter sphericity, generated vs held-out real.",
    "cdf_aspect_ratio.png": "Cumulative distributions of the aspect ratio, generated vs held-out real.",
    "tsne.png": "t-SNE of classifier features: real and generated samples per class (overlap = similar images).",
    "samples.png": "Generated silhouettes per class next to real ones.",
    "settled.png": "Discs at rest in the box; lines are the contact force chains (width proportional to force).",
    "final.png": "The state at the end of the run: particles and walls.",
    "pile.png": "The pile at rest with the fitted flank lines; the angle of repose is the mean of both flanks.",
    "forces.png": "Contact forces on the tamper and the screed against time (the paper's Figs. 12 and 13).",
    "displacement.png": "Particles coloured by their displacement during the pass (the paper's Fig. 11).",
    "force_chains.png": "Contact force chains in the layer after the pass (the paper's Fig. 10).",
    "steady_state.png": "Screed force and layer height behind the screed along the pass: flat at the end when the "
    "screed has reached a steady state.",
    "solid_fraction.png": "Solid fraction and thickness of the layer along the paving direction, before and after "
    "the pass (the pre-compaction degree).",
    "sweep.png": "Every point of the sweep: its figures against the swept values.",
    "scaling.png": "The measured figure against the scaled parameter: it should not depend on the scaling.",
    "compare.png": "SMA 11 vs AC 11: work of tamper and screed, pre-compaction and thickness, with the seed spread.",
    "comparison.png": "SMA 11 vs AC 11: work of tamper and screed, pre-compaction and thickness, with the seed spread.",
}

_CAPTION_PATTERNS = [
    (re.compile(r"^losses_(.+)\.png$"), "Training losses of model {0}."),
    (re.compile(r"^cdf_(.+)\.png$"), "Cumulative distributions of {0}, generated vs held-out real particles."),
    (re.compile(r".*_overlay\.png$"), "Detected outlines (green) and particle numbers over the image."),
    (re.compile(r".*profile.*\.png$"), "Surface profile and layer height."),
    (re.compile(r".*(work|energy).*\.png$"), "Work and energy of the run."),
]

#: Figures of a record shown first in its table, per kind of run (others follow in the manifest's order).
RECORD_KEYS = {
    "repose": [
        "angle_deg",
        "angle_left_deg",
        "angle_right_deg",
        "flank_difference_deg",
        "r2_left",
        "r2_right",
        "bodies",
        "elements",
        "steps",
        "t_end_s",
    ],
    "paving": [
        "tamper_work_j_per_m",
        "screed_work_j_per_m",
        "tamper_force_step_area",
        "screed_force_step_area",
        "solid_fraction_ahead",
        "solid_fraction_behind",
        "compaction_increase_ratio",
        "thickness_behind_m",
        "moved_reach_ahead_m",
        "moved_depth_m",
        "energy_balance_error",
        "bodies",
        "elements",
        "steps",
    ],
}


def caption_for(path: Path, stage_dir: Path | None = None) -> str:
    """What a figure shows, from its name (a generic line when the name is not known)."""
    if stage_dir is not None:
        try:
            rel = path.relative_to(stage_dir).as_posix()
            if rel in CAPTIONS:
                return CAPTIONS[rel]
        except ValueError:
            pass
    if path.name in CAPTIONS:
        return CAPTIONS[path.name]
    for pat, text in _CAPTION_PATTERNS:
        m = pat.match(path.name)
        if m:
            return text.format(*(g.replace("_", " ") for g in m.groups()))
    return f"Figure {path.stem.replace('_', ' ')}."


# ------------------------------------------------------------------------------------------------ reading files
@dataclass
class Reader:
    """Reads JSON and CSV files, remembering those that could not be read (shown in the page's notes)."""

    root: Path
    notes: list[str] = field(default_factory=list)

    def rel(self, path: Path) -> str:
        try:
            return path.resolve().relative_to(self.root.resolve()).as_posix()
        except ValueError:
            return str(path)

    def json(self, path: Path) -> Any | None:
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            self.notes.append(f"{self.rel(path)}: unreadable JSON ({exc}); not used")
            return None

    def csv(self, path: Path, max_rows: int | None = None) -> tuple[list[str], list[list[Any]], int] | None:
        """Header, rows (numbers parsed) and the total row count; None when missing or unreadable."""
        if not path.is_file():
            return None
        try:
            with path.open(newline="", encoding="utf-8") as fh:
                reader = csv.reader(fh)
                header = next(reader, None)
                if header is None:
                    return None
                rows: list[list[Any]] = []
                n = 0
                for row in reader:
                    n += 1
                    if max_rows is None or len(rows) < max_rows:
                        rows.append([_num(v) for v in row])
                return header, rows, n
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            self.notes.append(f"{self.rel(path)}: unreadable CSV ({exc}); not used")
            return None


def _num(v: str) -> Any:
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


def _sub(d: dict, key: str) -> dict:
    """``d[key]`` when it is a dict, else an empty one (a record may lack the key or hold something else)."""
    v = d.get(key)
    return v if isinstance(v, dict) else {}


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float, str))


def _is_record(path: Path, reader: Reader) -> dict | None:
    m = reader.json(path / "manifest.json") if (path / "manifest.json").is_file() else None
    return m if isinstance(m, dict) and "scenario_sha256" in m else None


def find_records(folder: Path, reader: Reader | None = None, max_depth: int = 4) -> list[tuple[Path, dict]]:
    """Run records under ``folder`` (itself included): folders whose manifest.json has a ``scenario_sha256``.

    Hidden folders (interrupted runs are ``.<name>.partial``) and data folders are not searched; a record's own
    sub-folders are not searched either.
    """
    reader = reader or Reader(folder)
    out: list[tuple[Path, dict]] = []

    def walk(d: Path, depth: int) -> None:
        m = _is_record(d, reader)
        if m is not None:
            out.append((d, m))
            return
        if depth >= max_depth:
            return
        try:
            subs = sorted(
                p for p in d.iterdir() if p.is_dir() and not p.name.startswith(".") and p.name not in SKIP_DIRS
            )
        except OSError:
            return
        for s in subs:
            walk(s, depth + 1)

    walk(folder, 0)
    return out


def _pngs(folder: Path, exclude: set[Path], reader: Reader) -> tuple[list[Path], list[tuple[Path, int]]]:
    """PNGs under ``folder`` outside ``exclude`` (records, shown figures); folders with many are listed apart."""
    shown: list[Path] = []
    crowded: list[tuple[Path, int]] = []
    excl = {p.resolve() for p in exclude}
    seen_dirs: set[Path] = set()

    def walk(d: Path, depth: int = 0) -> None:
        if (
            depth > 8
            or d.resolve() in excl
            or d.resolve() in seen_dirs
            or _is_record(d, reader) is not None
            and d != folder
        ):
            return
        seen_dirs.add(d.resolve())
        try:
            entries = sorted(d.iterdir())
        except OSError:
            return
        files = [
            p
            for p in entries
            if p.is_file() and p.suffix.lower() == ".png" and not p.name.startswith(".") and p.resolve() not in excl
        ]
        excl.update(p.resolve() for p in files)  # a figure reached twice (through a symlink) is shown once
        if files and (len(files) > MAX_PNGS_PER_DIR or "samples" in d.relative_to(folder).parts):
            crowded.append((d, len(files)))
        else:
            shown.extend(files)
        for p in entries:
            if p.is_dir() and not p.name.startswith(".") and p.name not in SKIP_DIRS:
                walk(p, depth + 1)

    walk(folder)
    return shown, crowded


# ------------------------------------------------------------------------------------------------ stages
@dataclass
class StageInfo:
    """A stage folder and what is known about it."""

    key: str
    number: int
    path: Path
    results: dict[str, Any]
    seconds: float | None
    records: list[tuple[Path, dict]]


def _flat_dict(v: Any) -> bool:
    return isinstance(v, dict) and bool(v) and all(_scalar(x) for x in v.values())


def _results_facts(results: dict[str, Any], skip: tuple[str, ...] = ()) -> list[tuple[str, Any]]:
    """Scalar figures and small flat dicts (up to 4 entries) of a stage, as label / value pairs."""
    return [
        (k.replace("_", " "), v)
        for k, v in results.items()
        if k not in ("paths",) + skip and (_scalar(v) or _flat_dict(v) and len(v) <= 4)
    ]


def _results_blocks(results: dict[str, Any], skip: tuple[str, ...] = ()) -> list[Any]:
    """The stage's figures: a facts grid, and one table for the larger flat dicts (e.g. a median per class),
    dicts with the same keys side by side."""
    blocks: list[Any] = []
    facts = _results_facts(results, skip)
    if facts:
        blocks.append(Facts(facts, title="Figures of the stage"))
    big = {k: v for k, v in results.items() if k not in ("paths",) + skip and _flat_dict(v) and len(v) > 4}
    groups: dict[tuple, list[str]] = {}
    for k, v in big.items():
        groups.setdefault(tuple(v), []).append(k)
    for keys, names in groups.items():
        title = ", ".join(n.replace("_", " ") for n in names).capitalize()
        split = [str(k).rsplit(" ", 1) for k in keys]
        states = sorted({p[1] for p in split if len(p) == 2}, key=lambda x: (x != "before", x))
        if states == ["before", "after"] and all(len(p) == 2 for p in split):
            # one row per class, before / after side by side (e.g. the median GA per mineral and size class)
            classes = sorted({p[0] for p in split}, key=_natural)
            head = [""] + [f"{n.replace('_', ' ')} {st}" for n in names for st in states]
            rows = [[c, *[big[n].get(f"{c} {st}") for n in names for st in states]] for c in classes]
            blocks.append(Table(head, rows, title=f"{title} per class, before / after abrasion"))
            continue
        rows = [[key, *[big[n][key] for n in names]] for key in keys]
        blocks.append(Table(["", *[n.replace("_", " ") for n in names]], rows, title=title))
    return blocks


def _first(folder: Path, name: str) -> Path | None:
    """The first file called ``name`` under ``folder`` (breadth first), skipping data folders."""
    if (folder / name).is_file():
        return folder / name
    hits = sorted(
        (
            p
            for p in folder.rglob(name)
            if not any(part in SKIP_DIRS or part.startswith(".") for part in p.relative_to(folder).parts[:-1])
        ),
        key=lambda p: (len(p.parts), str(p)),
    )
    return hits[0] if hits else None


def _csv_table(
    path: Path, reader: Reader, title: str, caption: str = "", max_rows: int = MAX_TABLE_ROWS, max_cols: int = 16
) -> Table | None:
    got = reader.csv(path, max_rows=max_rows)
    if got is None:
        return None
    header, rows, n = got
    if len(header) > max_cols:
        caption = (caption + f" First {max_cols} of {len(header)} columns.").strip()
        header, rows = header[:max_cols], [r[:max_cols] for r in rows]
    return Table(header, rows, title=title, caption=caption, link=path, total_rows=n)


def _records_blocks(
    info: StageInfo,
    reader: Reader,
    keys: list[str] | None = None,
    table_title: str = "Run records",
    table_caption: str = "Headline figures of every run record of this stage.",
) -> list[Any]:
    """A table of the records' headline figures (always for a known kind of run, else when there are several)
    and a card per record."""
    blocks: list[Any] = []
    if not info.records:
        return blocks
    if len(info.records) > 1 or keys:
        allkeys: list[str] = []
        for _, m in info.records:
            for k, v in (m.get("figures") or {}).items():
                if k not in allkeys and isinstance(v, (int, float)) and not isinstance(v, bool):
                    allkeys.append(k)
        cols = ([k for k in (keys or []) if k in allkeys] or allkeys)[:MAX_RECORD_COLUMNS]
        rows = []
        for p, m in info.records:
            f = m.get("figures") or {}
            rows.append(
                [
                    (m.get("scenario") or {}).get("name", p.name),
                    p.name,
                    _gradation(m),
                    m.get("seed"),
                    *[f.get(k) for k in cols],
                ]
            )
        if cols:
            blocks.append(
                Table(
                    ["scenario", "record", "gradation", "seed", *[k.replace("_", " ") for k in cols]],
                    rows,
                    title=table_title,
                    caption=table_caption,
                )
            )
    collapse = len(info.records) > MAX_OPEN_RECORDS
    if collapse:
        blocks.append(Links(f"{len(info.records)} run records (click a record to open its card):", []))
    for p, m in info.records:
        f = m.get("figures") or {}
        first = [k for k in _ordered_keys(f, keys or []) if _num_of(f.get(k)) is not None][:2]
        blocks.append(
            RecordCard(
                p,
                m,
                captions={n: caption_for(p / "figures" / n) for n in CAPTIONS},
                figure_keys=_ordered_keys(f, keys or []),
                collapsed=collapse,
                summary=", ".join([f"seed {m.get('seed')}"] + [f"{k.replace('_', ' ')} {fmt(f[k])}" for k in first]),
            )
        )
    return blocks


def _ordered_keys(figs: dict, first: list[str]) -> list[str]:
    return [k for k in first if k in figs] + [k for k in figs if k not in first]


def _gradation(m: dict) -> str | None:
    scen = _sub(m, "scenario")
    parts = _sub(scen, "particles")
    g = parts.get("gradation")
    if isinstance(g, dict):
        return g.get("name")
    return g if isinstance(g, str) else None


def _more_figures(info: StageInfo, shown: list[Path], reader: Reader, title: str = "More figures") -> list[Any]:
    exclude = set(shown) | {p for p, _ in info.records}
    pngs, crowded = _pngs(info.path, exclude, reader)
    blocks: list[Any] = []
    if pngs:
        items = [(p, caption_for(p, info.path)) for p in pngs]
        blocks.append(Gallery(items, title=title if shown else "Figures", max_width=720))
    for d, n in crowded:
        blocks.append(Links(f"{n} images (not embedded) in", [(d, reader.rel(d) + "/")]))
    return blocks


def stage_images(info: StageInfo, reader: Reader) -> list[Any]:
    first = _results_blocks(info.results)
    blocks: list[Any] = [b for b in first if isinstance(b, Facts)]
    shown: list[Path] = []
    summary = _first(info.path, "summary.png")
    if summary:
        blocks.append(
            Figure(summary, CAPTIONS["summary.png"], "Shape-index distributions before and after abrasion", 1000)
        )
        shown.append(summary)
    csv_path = _first(info.path, "particles.csv")
    if csv_path:
        t = _abrasion_table(csv_path, reader)
        if t is not None:
            blocks.append(t)
    blocks += [b for b in first if not isinstance(b, Facts)]
    overlays = sorted(p for p in info.path.rglob("*_overlay.png") if not p.name.startswith("."))
    if overlays:
        pairs, single, left_out = _pair_overlays(overlays)
        if pairs:
            blocks.append(
                Pairs(
                    ["before abrasion", "after abrasion"],
                    pairs,
                    title="Images and detected outlines",
                    caption="A sample image of each class with the outline found for every particle "
                    "(green) and its number; the same mineral and size class before and after "
                    "abrasion.",
                    max_width=600,
                )
            )
        if single:
            blocks.append(
                Gallery(
                    [(p, p.stem.removesuffix("_overlay")) for p in single],
                    title="Images and detected outlines" if not pairs else "Other images",
                    caption=CAPTIONS.get("overlay", "Detected outlines over each image."),
                )
            )
        shown += overlays
        if left_out:
            folders = sorted({p.parent for p in overlays})
            blocks.append(
                Links(
                    f"{left_out} more images with their outlines (not embedded) in",
                    [(d, reader.rel(d) + "/") for d in folders],
                )
            )
    # the raw sample images are the overlays' backgrounds: linked, not embedded again
    shown += [p for p in info.path.rglob("*.png") if "samples" in p.relative_to(info.path).parts]
    blocks += _more_figures(info, shown, reader)
    return blocks + _records_blocks(info, reader)


SHAPE_INDICES = [
    ("ga", "GA [deg]"),
    ("form2d", "Form 2D"),
    ("radius_angularity", "radius angularity"),
    ("roundness", "roundness"),
    ("circularity", "circularity"),
    ("sphericity_area", "sphericity (area)"),
    ("aspect_ratio", "aspect ratio"),
    ("solidity", "solidity"),
    ("d_eq_mm", "equivalent diameter [mm]"),
]


def _abrasion_table(path: Path, reader: Reader) -> Table | None:
    got = reader.csv(path)
    if got is None:
        return None
    header, rows, _ = got
    if not rows:
        return None
    col = {h: i for i, h in enumerate(header)}
    groups = ["before", "after"] if "abrasion" in col else []
    present = [(k, lab) for k, lab in SHAPE_INDICES if k in col]
    if not present:
        return None

    def median(key: str, state: str | None) -> tuple[float | None, int]:
        vals = [
            r[col[key]]
            for r in rows
            if (state is None or r[col["abrasion"]] == state)
            and isinstance(r[col[key]], (int, float))
            and not math.isnan(r[col[key]])
        ]
        return (statistics.median(vals) if vals else None), len(vals)

    out = []
    if groups and all(median(present[0][0], g)[1] for g in groups):
        for k, lab in present:
            (b, nb), (a, na) = median(k, "before"), median(k, "after")
            change = 100.0 * (a - b) / b if a is not None and b not in (None, 0) else None
            out.append([lab, b, a, change])
        nb, na = median(present[0][0], "before")[1], median(present[0][0], "after")[1]
        return Table(
            ["index", f"median before (n={nb})", f"median after (n={na})", "change [%]"],
            out,
            title="Shape indices before and after abrasion",
            caption="Median of each index over the particles analysed, before and after the simulated "
            "abrasion: abrasion rounds the particles, so angularity and Form 2D fall.",
            link=path,
        )
    for k, lab in present:
        m, cnt = median(k, None)
        out.append([lab, m, cnt])
    return Table(
        ["index", "median", "particles"],
        out,
        title="Shape indices",
        link=path,
        caption="Median of each index over the particles analysed.",
    )


def _pair_overlays(paths: list[Path]) -> tuple[list[tuple[str, list[Path | None]]], list[Path], int]:
    """One before / after pair of overlays per class (``<class>_<before|after>_<index>_overlay.png``, the
    lowest index with both states), the overlays not named that way, and how many pairs were left out."""
    by_key: dict[str, dict[str, dict[str, Path]]] = {}
    single = []
    for p in paths:
        m = re.match(r"^(.*)_(before|after)_(.*)_overlay$", p.stem)
        if not m:
            single.append(p)
            continue
        by_key.setdefault(m.group(1), {}).setdefault(m.group(3), {})[m.group(2)] = p
    pairs, left_out = [], 0
    for key in sorted(by_key, key=_natural):
        idx = sorted(by_key[key], key=lambda i: (len(by_key[key][i]) < 2, _natural(i)))
        d = by_key[key][idx[0]]
        left_out += sum(len(by_key[key][i]) for i in idx[1:])
        pairs.append(
            (
                key.replace("_", " ") + " mm" if re.search(r"\d$", key) else key.replace("_", " "),
                [d.get("before"), d.get("after")],
            )
        )
    return pairs, single[:MAX_PNGS_PER_DIR], left_out + max(0, len(single) - MAX_PNGS_PER_DIR)


def _natural(s: str) -> list[Any]:
    return [float(t) if re.fullmatch(r"\d+(\.\d+)?", t) else t for t in re.split(r"(\d+(?:\.\d+)?)", s)]


def stage_database(info: StageInfo, reader: Reader) -> list[Any]:
    man = reader.json(info.path / "manifest.json") or {}
    res = dict(info.results)
    for k, v in (man.get("results") or {}).items():
        res.setdefault(k, v)
    stats = reader.json(info.path / "database_stats.json") or {}
    for k in ("n_particles", "n_images", "n_templates", "n_models"):
        if k in stats:
            res.setdefault(k, stats[k])
    blocks: list[Any] = _results_blocks(res)
    shown = []
    gal = info.path / "template_gallery.png"
    if gal.is_file():
        blocks.append(Figure(gal, CAPTIONS["template_gallery.png"], "Template gallery", 1400))
        shown.append(gal)
    by = _sub(stats, "by_label")
    if by:
        rows = [
            [lab, ", ".join(f"{k}: {v}" for k, v in counts.items())]
            for lab, counts in by.items()
            if isinstance(counts, dict)
        ]
        blocks.append(
            Table(
                ["label", "particles"],
                rows,
                title="Particles by label",
                caption="Counts of particles per label when the database was built (before the GAN "
                "stage adds its samples).",
                link=info.path / "database_stats.json",
            )
        )
    t = _csv_table(
        info.path / "database_stats.csv",
        reader,
        "Statistics per class",
        "Particles per mineral, size class and abrasion state with the mean of each index and the "
        "templates' fidelity (coverage of the outline by the discs, area outside it).",
    )
    if t:
        blocks.append(t)
    blocks += _more_figures(info, shown, reader)
    return blocks + _records_blocks(info, reader)


def stage_gan(info: StageInfo, reader: Reader) -> list[Any]:
    blocks: list[Any] = []
    if info.results.get("skipped"):
        return [Note(f"stage skipped: {info.results['skipped']}")]
    if info.results.get("note"):
        blocks.append(Note(str(info.results["note"])))
    blocks += _results_blocks(info.results, skip=("note",))
    shown: list[Path] = []
    losses = _first(info.path, "losses.png")
    if losses:
        blocks.append(Figure(losses, CAPTIONS["losses.png"], "Training losses", 1200))
        shown.append(losses)
    rep_path = _first(info.path, "report.json")
    rep = reader.json(rep_path) if rep_path else None
    if rep_path and isinstance(rep, dict):
        blocks += _gan_marks(rep, rep_path)
    for name, title, width in (
        ("cdf_ga.png", "GA distributions", 1300),
        ("samples.png", "Samples", 640),
        ("tsne.png", "t-SNE", 640),
    ):
        p = _first(info.path, name)
        if p and p not in shown:
            blocks.append(Figure(p, CAPTIONS[name], title, width))
            shown.append(p)
    blocks += _more_figures(info, shown, reader, title="More validation figures")
    return blocks + _records_blocks(info, reader)


def _gan_marks(rep: dict, path: Path) -> list[Any]:
    out: list[Any] = []
    marks = _sub(rep, "pass")
    models = _sub(rep, "models")
    if marks:
        rows = []
        ks = marks.get("ga_ks_within_2x_reference")
        if isinstance(ks, dict):
            rows.append(
                [
                    "GA KS <= 2 x real-vs-real reference, every class",
                    f"{sum(bool(v) for v in ks.values())} of {len(ks)} classes",
                    marks.get("all_ga_ks"),
                ]
            )
        if "classifier_ratio" in marks:
            rows.append(
                [
                    "classifier accuracy on generated / on held-out real >= 0.8",
                    marks.get("classifier_ratio"),
                    marks.get("classifier_ratio_ok"),
                ]
            )
        if "abrasion_effect_ok" in marks:
            rows.append(
                [
                    "abrasion effect: generated GA after < before in every size class",
                    f"real: {fmt(marks.get('abrasion_effect_real'))}",
                    marks.get("abrasion_effect_ok"),
                ]
            )
        rows.append(["all pass marks", "", marks.get("passed")])
        if marks.get("note"):
            rows.append([marks["note"], "", None])
        out.append(
            Table(
                ["pass mark", "value", "passed"],
                rows,
                title="Validation pass marks",
                link=path,
                caption="The marks of the model under test, each against a real-vs-real reference "
                "computed the same way (see pavedem.gan.validate).",
            )
        )
    for name, m in models.items():
        per = m.get("per_class") if isinstance(m, dict) else None
        if not isinstance(per, dict) or not per:
            continue
        rows = []
        for cls, v in per.items():
            ga = v.get("ga") if isinstance(v, dict) else None
            if not isinstance(ga, dict):
                continue
            ref = ga.get("ks_ref")
            ratio = ga.get("ks") / (2.0 * ref) if isinstance(ga.get("ks"), (int, float)) and ref else None
            rows.append(
                [
                    _class_name(cls),
                    v.get("n_gen"),
                    v.get("n_real"),
                    ga.get("ks"),
                    ref,
                    ratio,
                    ratio <= 1.0 if ratio is not None else None,
                    ga.get("median_gen"),
                    ga.get("median_real"),
                ]
            )
        if rows:
            out.append(
                Table(
                    [
                        "class",
                        "generated",
                        "held-out real",
                        "GA KS",
                        "KS reference",
                        "KS / (2 x ref)",
                        "passed",
                        "median GA generated",
                        "median GA real",
                    ],
                    rows,
                    title=f"GA per class: {name}",
                    caption="Two-sample KS statistic of GA between generated and held-out real particles of "
                    "each class, against the median KS between random halves of the real ones.",
                )
            )
    return out


def _class_name(cls: str) -> str:
    """``size_class=2-5.6,abrasion=before`` -> ``2-5.6 before``."""
    parts = [p.split("=", 1)[-1] for p in str(cls).split(",")]
    return " ".join(parts)


def stage_dem(info: StageInfo, reader: Reader) -> list[Any]:
    blocks: list[Any] = _results_blocks(info.results)
    shown = []
    png = info.path / "settled.png"
    if png.is_file():
        blocks.append(Figure(png, CAPTIONS["settled.png"], "Discs at rest", 1100))
        shown.append(png)
    ts = info.path / "timeseries.csv"
    got = reader.csv(ts)
    if got is not None and got[1]:
        header, rows, n = got
        pick = _spaced(rows, 12)
        blocks.append(
            Table(
                header,
                pick,
                title="Time series",
                link=ts,
                caption=f"{len(pick)} of the pour's {n} records, evenly spaced in time.",
            )
        )
    blocks += _more_figures(info, shown, reader)
    return blocks + _records_blocks(info, reader)


def _spaced(rows: list, k: int) -> list:
    if len(rows) <= k:
        return rows
    idx = sorted({round(i * (len(rows) - 1) / (k - 1)) for i in range(k)})
    return [rows[i] for i in idx]


def stage_generic(
    info: StageInfo,
    reader: Reader,
    keys: list[str] | None = None,
    main: tuple[str, ...] = (),
    skip: frozenset[Path] = frozenset(),
    **table: str,
) -> list[Any]:
    """Facts, the stage's main figures (by name, in order), its other PNGs, its CSV tables, its run records."""
    blocks: list[Any] = []
    if info.results.get("note"):
        blocks.append(Note(str(info.results["note"])))
    blocks += _results_blocks(info.results, skip=("note",))
    shown: list[Path] = []
    record_dirs = {p.resolve() for p, _ in info.records}
    for name in main:
        p = _first(info.path, name)
        if p and not any(par.resolve() in record_dirs for par in p.parents):
            blocks.append(Figure(p, caption_for(p, info.path), "", 1300))
            shown.append(p)
    blocks += _more_figures(info, shown, reader)
    for csv_path in sorted(info.path.glob("*.csv")):
        if csv_path in skip:
            continue
        t = _csv_table(csv_path, reader, csv_path.stem.replace("_", " ").capitalize())
        if t:
            blocks.append(t)
    for json_path in sorted(info.path.glob("*.json")):
        if json_path.name == "manifest.json":
            continue
        data = reader.json(json_path)
        t = _json_table(data, json_path)
        if t:
            blocks.append(t)
    return blocks + _records_blocks(info, reader, keys, **table)


def _json_table(data: Any, path: Path) -> Table | None:
    """A list of flat objects (a comparison table) as a table."""
    if isinstance(data, dict):
        for key in ("rows", "table", "comparison", "groups"):
            if isinstance(data.get(key), list):
                data = data[key]
                break
    if not (isinstance(data, list) and data and all(isinstance(r, dict) for r in data)):
        return None
    header: list[str] = []
    for r in data:
        header += [k for k, v in r.items() if k not in header and _scalar(v)]
    rows = [[r.get(k) for k in header] for r in data[:MAX_TABLE_ROWS]]
    return Table(header, rows, title=path.stem.replace("_", " ").capitalize(), link=path, total_rows=len(data))


def stage_repose(info: StageInfo, reader: Reader) -> list[Any]:
    return stage_generic(
        info,
        reader,
        RECORD_KEYS["repose"],
        main=("pile.png",),
        table_title="Angles of repose",
        table_caption="The angle of each run (mean of both flanks, degrees), each flank's angle and "
        "the R² of its straight-line fit.",
    )


#: Work figures whose SMA / AC ratio is a headline (the paper compares the tamper's and the screed's).
WORK_KEYS = ("tamper_work_j_per_m", "screed_work_j_per_m", "tamper_force_step_area", "screed_force_step_area")


def _compare_json(folder: Path, records: list[tuple[Path, dict]], reader: Reader) -> tuple[Path, dict] | None:
    """``compare.json`` of ``pavedem compare`` under the folder (not inside a run record)."""
    rec = {p.resolve() for p, _ in records}
    for p in sorted(folder.rglob("compare.json"), key=lambda p: len(p.parts)):
        if any(par.resolve() in rec for par in p.parents):
            continue
        data = reader.json(p)
        if isinstance(data, dict) and isinstance(data.get("groups"), dict):
            return p, data
    return None


def _metric_labels() -> dict[str, tuple[str, str]]:
    try:
        from pavedem.scenarios.compare import METRICS
    except ImportError:
        return {}
    return {k: (label, unit) for k, label, unit in METRICS}


def _compare_table(path: Path, data: dict) -> Table | None:
    """The comparison of ``pavedem compare``: one row per quantity, mean ± std per gradation, the ratio."""
    groups = [g for g, v in data["groups"].items() if isinstance(v, dict)]
    if not groups:
        return None
    labels = _metric_labels()
    keys = [k for k in labels if any(isinstance(data["groups"][g].get(k), dict) for g in groups)] or sorted(
        {k for g in groups for k, v in data["groups"][g].items() if isinstance(v, dict) and "mean" in v}
    )
    ratio = data.get("ratio") if isinstance(data.get("ratio"), dict) else None
    head = ["quantity", "unit", *groups]
    if ratio:
        head += [f"{ratio.get('numerator')} / {ratio.get('denominator')}", "paper"]

    def ms(d: Any) -> str:
        m = _num_of(d.get("mean", d.get("ratio"))) if isinstance(d, dict) else None
        if m is None:
            return "–"
        sd = _num_of(d.get("std"))
        return fmt(m) + (f" ± {sd:.2g}" if sd is not None else "")

    rows: list[list[Any]] = [
        [
            "runs (seeds)",
            "",
            *[f"{data['groups'][g].get('runs')} ({fmt(data['groups'][g].get('seeds'))})" for g in groups],
        ]
        + (["", ""] if ratio else [])
    ]
    for k in keys:
        label, unit = labels.get(k, (k.replace("_", " "), ""))
        row: list[Any] = [label, unit, *[ms(data["groups"][g].get(k)) for g in groups]]
        if ratio:
            v = (ratio.get("values") or {}).get(k) or {}
            row += [ms(v), v.get("paper")]
        rows.append(row)
    return Table(
        head,
        rows,
        title="SMA 11 vs AC 11",
        link=path,
        caption="Mean ± sample standard deviation over the seeds of each gradation and the ratio of the "
        "means (the paper's ratios: Wang et al., section 5).",
    )


def _compare_ratios(data: dict) -> list[tuple[str, float]]:
    ratio = data.get("ratio") if isinstance(data.get("ratio"), dict) else None
    if not ratio:
        return []
    out = []
    labels = _metric_labels()
    for k in WORK_KEYS:
        v = (ratio.get("values") or {}).get(k) or {}
        r = _num_of(v.get("ratio"))
        if r is not None:
            paper = _num_of(v.get("paper"))
            name = labels.get(k, (k.replace("_", " "), ""))[0]
            out.append(
                (
                    f"{name}: {ratio.get('numerator')} / {ratio.get('denominator')}"
                    + (f" (paper {paper:.2f})" if paper is not None else ""),
                    r,
                )
            )
    return out


def stage_paving(info: StageInfo, reader: Reader) -> list[Any]:
    table: Table | None = None
    skip: frozenset[Path] = frozenset()
    found = _compare_json(info.path, info.records, reader)
    if found is not None:
        table = _compare_table(*found)
        if table is not None:
            skip = frozenset({found[0].with_suffix(".csv")})  # the same table, one column per mean and std
    blocks = stage_generic(
        info,
        reader,
        RECORD_KEYS["paving"],
        skip=skip,
        main=("compare.png", "comparison.png"),
        table_title="Work and pre-compaction per run",
        table_caption="Work of tamper and screed per metre of width (J/m), solid fraction of the "
        "layer ahead of and behind the paver, layer thickness behind the screed.",
    )
    if table is not None:  # the comparison table right after its figure (or first)
        at = next(
            (
                i + 1
                for i, b in enumerate(blocks)
                if isinstance(b, Figure) and b.path.name in ("compare.png", "comparison.png")
            ),
            next((i + 1 for i, b in enumerate(blocks) if isinstance(b, (Facts, Note))), 0),
        )
        blocks.insert(at, table)
    return blocks


STAGES: dict[str, Callable[[StageInfo, Reader], list[Any]]] = {
    "images": stage_images,
    "database": stage_database,
    "gan": stage_gan,
    "dem": stage_dem,
    "repose": stage_repose,
    "paving": stage_paving,
}


# ------------------------------------------------------------------------------------------------ headlines
def _num_of(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def headlines(stages: list[StageInfo], records: list[tuple[Path, dict]], total_s: float | None) -> list[Headline]:
    """The figures a reader wants first, from whatever stages and records are there."""
    out: list[Headline] = []
    by = {s.key: s for s in stages}
    if "images" in by:
        r = by["images"].results
        if "particles_analysed" in r:
            iou = _num_of(r.get("median_true_outline_iou"))
            detail = (
                f"median IoU vs true outline {iou:.3f}"
                if iou is not None
                else (f"from {r['images']} images" if isinstance(r.get("images"), int) else "")
            )
            out.append(Headline("particles analysed", fmt(r["particles_analysed"]), detail))
    if "database" in by:
        r = dict(by["database"].results)
        stats = by["database"].path / "database_stats.json"
        if "n_templates" not in r and stats.is_file():
            try:
                r.update({k: v for k, v in json.loads(stats.read_text()).items() if k.startswith("n_")})
            except (OSError, ValueError):
                pass
        if "n_templates" in r or "templates" in r:
            cov = _num_of(r.get("coverage_median"))
            out.append(
                Headline(
                    "clump templates",
                    fmt(r.get("n_templates", r.get("templates"))),
                    f"median outline coverage {cov:.3f}" if cov is not None else "",
                )
            )
    if "gan" in by and not by["gan"].results.get("skipped"):
        r = by["gan"].results
        if "passed" in r:
            bits = []
            if _num_of(r.get("classifier_ratio")) is not None:
                bits.append(f"classifier ratio {r['classifier_ratio']:.2f} (>= 0.8)")
            if _num_of(r.get("ga_ks_max_ratio")) is not None:
                bits.append(f"GA KS ratio max {r['ga_ks_max_ratio']:.2f} (<= 1)")
            if "abrasion_effect" in r:
                bits.append(f"abrasion effect {fmt(r['abrasion_effect'])}")
            out.append(
                Headline(
                    "GAN pass marks",
                    "passed" if r["passed"] else ("not passed" if r["passed"] is False else "n/a"),
                    "; ".join(bits),
                )
            )
        if "sampled" in r:
            out.append(
                Headline(
                    "GAN particles added",
                    fmt(r["sampled"]),
                    f"acceptance {fmt(r.get('acceptance'))}" if "acceptance" in r else "",
                )
            )
    if "dem" in by:
        r = by["dem"].results
        if "discs" in r:
            z = _num_of(r.get("coordination_number"))
            out.append(Headline("DEM discs at rest", fmt(r["discs"]), f"coordination number {z:.2f}" if z else ""))
    # repose angles: the stage's own figures, else every record that measured one
    rep = by.get("repose")
    angles = []
    if rep is not None:
        for k, v in rep.results.items():
            if "angle" in k and _num_of(v) is not None and k.endswith("deg"):
                angles.append((k.replace("_", " "), float(v)))
    if not angles:
        for p, m in rep.records if rep is not None else records:
            a = _num_of((m.get("figures") or {}).get("angle_deg"))
            if a is not None:
                angles.append(((m.get("scenario") or {}).get("name", p.name), a))
    for label, a in angles[:4]:
        out.append(Headline("repose angle", f"{a:.1f}°", label))
    # SMA / AC ratios: the paving stage's own ratio figures, else from its records by gradation
    pav = by.get("paving")
    ratios = []
    if pav is not None:
        found = _compare_json(pav.path, pav.records, Reader(pav.path))
        ratios = _compare_ratios(found[1]) if found else []
        if not ratios:
            ratios = [
                (k.replace("_", " "), float(v))
                for k, v in pav.results.items()
                if "ratio" in k and ("sma" in k.lower() or "ac" in k.lower().split("_")) and _num_of(v) is not None
            ]
        if not ratios:
            ratios = _work_ratios(pav.records)
    for label, v in ratios[:4]:
        out.append(Headline("SMA / AC ratio", f"{v:.2f}", label))
    if total_s is not None:
        out.append(Headline("total wall time", f"{total_s:.0f} s"))
    return out


def _work_ratios(records: list[tuple[Path, dict]]) -> list[tuple[str, float]]:
    """SMA / AC ratios of the mean tamper and screed work over the records of each gradation."""
    groups: dict[str, dict[str, list[float]]] = {}
    for _, m in records:
        g = (_gradation(m) or "").upper().replace(" ", "")
        kind = "sma" if g.startswith("SMA") else "ac" if g.startswith("AC") else None
        if kind is None:
            continue
        for k in WORK_KEYS:
            v = _num_of((m.get("figures") or {}).get(k))
            if v is not None:
                groups.setdefault(k, {}).setdefault(kind, []).append(v)
    out = []
    for k, d in groups.items():
        if d.get("sma") and d.get("ac") and statistics.mean(d["ac"]) != 0:
            out.append(
                (
                    f"{k.replace('_', ' ')}: mean of {len(d['sma'])} SMA and {len(d['ac'])} AC runs",
                    statistics.mean(d["sma"]) / statistics.mean(d["ac"]),
                )
            )
    return out


# ------------------------------------------------------------------------------------------------ the page
def _git_revision() -> str | None:
    try:
        from pavedem.scenarios.runner import git_revision
    except ImportError:
        return None
    return git_revision()


def collect(root: Path, out_dir: Path) -> Page:
    """Lay out the results folder ``root`` for a page written into ``out_dir``.

    Raises
    ------
    FileNotFoundError, NotADirectoryError
        When ``root`` is not a folder.
    """
    root = Path(root)
    if not root.exists():
        raise FileNotFoundError(2, "No such file or directory", str(root))
    if not root.is_dir():
        raise NotADirectoryError(20, "Not a directory", str(root))
    reader = Reader(root)
    manifest = reader.json(root / "manifest.json")
    manifest = manifest if isinstance(manifest, dict) else {}
    root_record = "scenario_sha256" in manifest
    stage_results = _sub(manifest, "stages")
    timings = _sub(manifest, "timings_s")

    all_records = find_records(root, reader)
    stages: list[StageInfo] = []
    others: list[Path] = []
    if not root_record:
        for d in sorted(
            (p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")), key=lambda p: _natural(p.name)
        ):
            m = STAGE_RE.match(d.name)
            if m:
                key = m.group(2).lower()
                recs = [(p, rm) for p, rm in all_records if p == d or d in p.parents]
                res = _sub(stage_results, key)
                if not res:
                    res = _stage_manifest_results(d, key, reader)
                stages.append(StageInfo(key, int(m.group(1)), d, res, _num_of(timings.get(key)), recs))
            elif d.name not in SKIP_DIRS:
                others.append(d)

    title = "pavedem report"
    if manifest.get("command"):
        title = (
            f"{manifest['command']}: report"
            if not root_record
            else f"pavedem run {(manifest.get('scenario') or {}).get('name', root.name)}: report"
        )
    page = Page(title=title, root=root, out_dir=out_dir)
    page.notes = reader.notes

    for s in stages:
        layout = STAGES.get(s.key)
        base_title, intro = STAGE_TITLES.get(s.key, (s.key.replace("_", " ").capitalize(), ""))
        blocks = layout(s, reader) if layout else stage_generic(s, reader)
        page.sections.append(
            Section(
                id=f"stage-{s.key}",
                title=f"{s.number}. {base_title}",
                intro=intro,
                path=s.path,
                blocks=blocks,
                seconds=s.seconds,
            )
        )
    # folders that are not stages but hold run records or figures (e.g. a sweep next to the stages)
    in_stages = {p for s in stages for p, _ in s.records}
    loose = [(p, m) for p, m in all_records if p not in in_stages]
    for d in others:
        recs = [(p, m) for p, m in loose if p == d or d in p.parents]
        info = StageInfo(d.name, 0, d, {}, None, recs)
        blocks = stage_generic(info, reader)
        if any(not isinstance(b, Facts) for b in blocks):
            page.sections.append(
                Section(
                    id=f"dir-{d.name}",
                    title=d.name,
                    path=d,
                    blocks=blocks,
                    intro="A folder of the results (not a demo stage).",
                )
            )
    if root_record:
        info = StageInfo("record", 0, root, {}, None, [(root, manifest)])
        page.sections.append(
            Section(
                id="record", title="Run record", path=root, blocks=_records_blocks(info, reader, _record_keys(manifest))
            )
        )
    else:
        top = [(p, m) for p, m in loose if p.parent == root]
        if top:
            info = StageInfo("records", 0, root, {}, None, top)
            page.sections.append(
                Section(id="records", title="Run records", path=root, blocks=_records_blocks(info, reader))
            )
        if not stages and not page.sections:
            pngs, _ = _pngs(root, set(), reader)
            if pngs:
                page.sections.append(
                    Section(
                        id="figures",
                        title="Figures",
                        path=root,
                        blocks=[Gallery([(p, caption_for(p)) for p in pngs], max_width=720)],
                    )
                )

    total = sum(v for v in timings.values() if _num_of(v) is not None) if timings else None
    page.headlines = headlines(stages, all_records, total)
    if root_record:
        page.headlines += [
            Headline(k.replace("_", " "), fmt(v))
            for k, v in (manifest.get("figures") or {}).items()
            if _num_of(v) is not None
        ][:8]

    rev = manifest.get("git_revision")
    rev_src = "of the run"
    if not rev:
        revs = sorted({r for _, m in all_records if (r := m.get("git_revision"))})
        if revs:
            rev, rev_src = ", ".join(revs), "of the run records"
        else:
            rev, rev_src = _git_revision(), "of the code writing this report"
    cfg = _sub(manifest, "config")
    page.facts = [
        (k, v)
        for k, v in [
            ("command", manifest.get("command")),
            ("pavedem version", manifest.get("pavedem_version")),
            ("seed", manifest.get("seed")),
            ("quick", cfg.get("quick")),
            ("configuration sha256", manifest.get("config_sha256")),
            (f"git revision ({rev_src})", rev),
            ("created", manifest.get("created_utc")),
            ("python", manifest.get("python") or (manifest.get("machine") or {}).get("python")),
            ("platform", manifest.get("platform") or (manifest.get("machine") or {}).get("platform")),
            ("run records", len(all_records) if all_records else None),
        ]
        if v is not None
    ]
    page.timings = [(k, float(v)) for k, v in timings.items() if _num_of(v) is not None]
    if page.timings and len(page.timings) > 1:
        page.timings.append(("total", float(sum(v for _, v in page.timings))))
    summary = root / "summary.txt"
    if summary.is_file():
        try:
            page.appendix.append(
                Text("summary.txt (the demo's terminal summary)", summary.read_text(encoding="utf-8", errors="replace"))
            )
        except OSError as exc:
            reader.notes.append(f"summary.txt: unreadable ({exc.strerror}); not shown")
    if (root / "manifest.json").is_file():
        page.appendix.append(Links("The run's manifest:", [(root / "manifest.json", "manifest.json")]))
    return page


def _stage_manifest_results(d: Path, key: str, reader: Reader) -> dict[str, Any]:
    """A stage's figures from its own manifest, for a folder whose demo manifest is missing (an interrupted or
    partial run): ``results`` or ``figures`` of ``<stage>/manifest.json``; for the images stage the analysis
    manifest's particle and image counts."""
    m = reader.json(d / "manifest.json")
    if isinstance(m, dict) and "scenario_sha256" not in m:
        for k in ("results", "figures"):
            if isinstance(m.get(k), dict):
                return dict(m[k])
    if key == "images":
        found = _first(d, "particles.csv")
        am = reader.json(found.parent / "manifest.json") if found else None
        if isinstance(am, dict) and isinstance(am.get("particles"), int):
            out: dict[str, Any] = {"particles_analysed": am["particles"]}
            if isinstance(am.get("images"), list):
                out["images"] = len(am["images"])
            return out
    return {}


def _record_keys(m: dict) -> list[str] | None:
    figs = m.get("figures") or {}
    for keys in RECORD_KEYS.values():
        if any(k in figs for k in keys[:2]):
            return keys
    return None
