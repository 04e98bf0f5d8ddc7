"""Sweeps: a grid of scenario runs on Dask, one run record per point, one table of every point's figures.

A sweep is a base scenario, a grid of values (``vary``) and a number of seeds. Every combination of the
values times every seed is a *point*: the base scenario with those keys overridden, validated like a
``pavedem run --set`` before anything runs (so a bad grid fails at once), then run as a normal run record
by :func:`pavedem.scenarios.run`. The points run on a Dask ``distributed`` cluster, one run per worker
process: a :class:`distributed.LocalCluster` by default, or an existing cluster by its scheduler address
(its workers must see the same file system as the sweep folder).

The sweep folder::

    sweep.json        the grid, the seeds, the --set overrides and what each varied key resolved to, the base
                      scenario hash, the cluster (workers, engine threads per run), timings, point counts
    points.parquet    one row per point: its parameters, seed, status ("done", "reused", "failed"), error,
                      record folder, scenario hash, wall time, and every figure of its run (the run's figures
                      by their name, each stage's as ``<stage>.<figure>``)
    points.csv        the same table as CSV
    summary.parquet   the numeric figures per combination of the parameters: mean and standard deviation over
    summary.csv       the seeds (``<figure>.mean``, ``<figure>.std``), with the number of completed seeds
    figures/sweep.png the runs' figures (mean +- standard deviation) against the first varied key
    points/           the run record of every point, named ``<params>-seed<seed>-<hash8>``
    errors/           the traceback of every failed point

A failing point (any exception, or a worker that died) is recorded with its error and does not stop the
others. Rerunning the same sweep into the same folder reuses every point whose complete record is already
in ``points/`` (matched by the scenario hash in its ``manifest.json``) and runs only the rest; an
interrupted point's ``.partial`` folder is discarded and the point runs again. Only one sweep at a time
should write a folder.

Keys of ``vary`` are key paths as ``pavedem run --set`` takes them (``contacts[0].rolling_friction``,
``stages[1].lift_speed``) or one of the :data:`ALIASES`:

``rolling_friction``
    ``rolling_friction`` of every contact whose pair includes the particle material (aggregate-aggregate and
    aggregate-wall alike);
``friction``
    ``friction`` of the particle material's contact with itself (aggregate-aggregate);
``size``
    ``particles.gradation`` (a built-in gradation name such as ``5/8``, a CSV path or an inline table);
``kind``, ``model``
    ``particles.kind`` (``discs`` or ``clumps``).

The seed is not a ``vary`` key: ``seeds = N`` gives the seeds ``base seed, base seed + 1, ...,
base seed + N - 1``; a list gives them explicitly.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import shutil
import time
import traceback
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import typer

from pavedem.plotting import save_figure

__all__ = ["ALIASES", "SweepRecord", "sweep", "sweep_command", "expand_grid", "parse_vary"]

#: Built-in alias -> what it overrides (documentation; the expansion is :func:`_alias_paths`).
ALIASES: dict[str, str] = {
    "rolling_friction": "contacts[k].rolling_friction of every contact whose pair includes the particle material",
    "friction": "contacts[k].friction of the particle material's contact with itself",
    "size": "particles.gradation",
    "kind": "particles.kind",
    "model": "particles.kind",
}

SWEEP_JSON = "sweep.json"
POINTS = "points"


# ------------------------------------------------------------------------------------------ records


@dataclass
class SweepRecord:
    """A finished sweep.

    Attributes
    ----------
    path : Path
        The sweep folder.
    table : pyarrow.Table
        One row per point (parameters, seed, status, error, record, figures); ``points.parquet``.
    points : list of dict
        The same rows as dictionaries, in grid order.
    manifest : dict
        The content of ``sweep.json``.
    """

    path: Path
    table: Any = field(repr=False)
    points: list[dict[str, Any]] = field(repr=False)
    manifest: dict[str, Any] = field(repr=False)

    @property
    def failed(self) -> list[dict[str, Any]]:
        """The points that failed (with their ``error``)."""
        return [p for p in self.points if p["status"] == "failed"]

    @classmethod
    def load(cls, path: str | Path) -> SweepRecord:
        """Read a sweep folder written by :func:`sweep`."""
        import pyarrow.parquet as pq

        path = Path(path)
        try:
            manifest = json.loads((path / SWEEP_JSON).read_text())
            table = pq.read_table(path / "points.parquet")
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a sweep folder ({exc}); give the --out folder of a sweep") from None
        return cls(path, table, table.to_pylist(), manifest)


# ------------------------------------------------------------------------------------------ the grid


def _split_values(text: str) -> list[str]:
    """Split ``a,b,[c,d],{e=1,f=2}`` at the commas outside brackets and braces."""
    items, depth, cur = [], 0, ""
    for ch in text:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
        else:
            cur += ch
    items.append(cur)
    return [s.strip() for s in items]


def _parse_value(raw: str) -> Any:
    import tomllib

    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw  # a bare word such as 5/8 or clumps: a string


def parse_vary(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["rolling_friction=0.25,0.5", "size=5/8,8/11"]`` -> ``{"rolling_friction": [0.25, 0.5], "size": [...]}``.

    Values are TOML (a bare word is a string); commas inside ``[...]`` or ``{...}`` do not split.
    """
    from pavedem.scenarios.schema import ScenarioError

    vary: dict[str, list[Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        values = [v for v in _split_values(raw)] if sep else []
        if not sep or not key or not raw.strip() or any(v == "" for v in values):
            raise ScenarioError(
                [f"--vary {item!r}: expected key=value1,value2,..., e.g. --vary rolling_friction=0.25,0.5"]
            )
        if key in vary:
            raise ScenarioError([f"--vary {key}: given twice; list all its values in one --vary {key}=a,b,c"])
        vary[key] = [_parse_value(v) for v in values]
    return vary


def _alias_paths(key: str, data: Mapping[str, Any], source: str) -> list[str]:
    """The key paths a ``vary`` key stands for in the scenario ``data`` (itself when it is no alias)."""
    from pavedem.scenarios.schema import ScenarioError

    if key not in ALIASES:
        return [key]
    if key in ("size",):
        return ["particles.gradation"]
    if key in ("kind", "model"):
        return ["particles.kind"]
    material = (data.get("particles") or {}).get("material", "aggregate")
    contacts = data.get("contacts") or []
    if key == "rolling_friction":
        paths = [f"contacts[{k}].rolling_friction" for k, c in enumerate(contacts) if material in c.get("pair", ())]
        what = f"a [[contacts]] entry whose pair includes {material!r}"
    else:  # friction
        paths = [
            f"contacts[{k}].friction" for k, c in enumerate(contacts) if list(c.get("pair", ())) == [material, material]
        ]
        what = f"a [[contacts]] entry for the pair ({material}, {material})"
    if not paths:
        raise ScenarioError(
            [f"{source}: --vary {key}: the scenario has no {what}; vary a key path such as contacts[0].{key} instead"]
        )
    return paths


def _slug(value: Any) -> str:
    text = value if isinstance(value, str) else json.dumps(value, separators=(",", ""), default=str)
    text = re.sub(r"[^A-Za-z0-9._]+", "-", str(text)).strip("-.")
    return text[:24] or "x"


def _point_name(params: Mapping[str, Any], seed: int, hash8: str) -> str:
    parts = [f"{_slug(k.split('.')[-1])}={_slug(v)}" for k, v in params.items()]
    name = "_".join(parts + [f"seed{seed}"])
    name = re.sub(r"[^A-Za-z0-9._=-]", "-", name)
    return f"{name[:150]}-{hash8}"


@dataclass
class _Point:
    index: int
    params: dict[str, Any]
    seed: int
    data: dict[str, Any]  # the point's resolved scenario (JSON data)
    scenario_hash: str
    name: str


def _base(scenario_or_path: Any, overrides: Sequence[str]) -> tuple[dict[str, Any], Path, str]:
    """The base scenario as data (with ``overrides`` applied), its folder and its source name."""
    import tomllib

    from pavedem.scenarios.schema import Scenario, ScenarioError, _apply_overrides, parse_overrides

    if isinstance(scenario_or_path, Scenario):
        data = scenario_or_path.resolved()
        base_dir = Path(scenario_or_path.base_dir).resolve()
        source = f"{scenario_or_path.name} (scenario)"
    else:
        path = Path(scenario_or_path)
        source = path.name
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ScenarioError([f"{path}: no such file; give the path of a scenario .toml file"]) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError([f"{path}: cannot read ({exc}); give a readable UTF-8 TOML file"]) from None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError([f"{source}: not valid TOML: {exc}"]) from None
        base_dir = path.resolve().parent
    if overrides:
        data = _apply_overrides(data, parse_overrides(overrides), source)
    return data, base_dir, source


def expand_grid(
    scenario_or_path: Any,
    vary: Mapping[str, Sequence[Any]],
    seeds: int | Sequence[int],
    overrides: Sequence[str] = (),
) -> tuple[Any, list[_Point], dict[str, list[str]]]:
    """Every point of a sweep, each validated (all problems of all points in one :class:`ScenarioError`).

    Parameters
    ----------
    scenario_or_path : Scenario or path
        The base scenario (a file is read like ``pavedem run`` reads it).
    vary : mapping of str to list
        Key path or alias -> its values.
    seeds : int or list of int
        ``N`` seeds from the base scenario's seed on, or the seeds themselves.
    overrides : sequence of str
        ``key.path=value`` overrides of the base scenario (``--set``), applied before ``vary``.

    Returns
    -------
    (Scenario, list of points, dict)
        The validated base scenario, the points in grid order (the last key varies fastest, seeds fastest of
        all), and the key paths each ``vary`` key resolved to.
    """
    from pavedem.scenarios.schema import ScenarioError, _apply_overrides, parse_overrides, scenario_from_dict

    data, base_dir, source = _base(scenario_or_path, overrides)
    base = scenario_from_dict(data, source, base_dir)
    problems: list[str] = []
    if isinstance(seeds, bool) or (isinstance(seeds, int) and seeds < 1):
        problems.append(f"seeds = {seeds!r}: expected a number of seeds >= 1 or a list of seeds")
        seed_list: list[int] = []
    elif isinstance(seeds, int):
        seed_list = [base.seed + k for k in range(seeds)]
    else:
        seed_list = [int(s) for s in seeds]
        if not seed_list or any(s < 0 for s in seed_list) or len(set(seed_list)) != len(seed_list):
            problems.append(f"seeds = {list(seeds)}: expected distinct seeds >= 0 (at least one)")
    paths: dict[str, list[str]] = {}
    vary = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in vary.items()}  # numpy arrays too
    for key, values in vary.items():
        if key == "seed":
            problems.append("vary seed: give the seeds with seeds= (--seeds N or --seeds 1,2,3), not as a vary key")
            continue
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or len(values) == 0:
            problems.append(f"vary {key} = {values!r}: expected a non-empty list of values")
            continue
        try:
            paths[key] = _alias_paths(key, data, source)
            for p in paths[key]:
                parse_overrides([f"{p}=0"])
        except ScenarioError as exc:
            problems.extend(exc.problems)
    if problems:
        raise ScenarioError(problems)

    keys = list(paths)
    points: list[_Point] = []
    by_problem: dict[str, dict[str, None]] = {}  # problem -> the combinations that have it
    for combo in itertools.product(*(vary[k] for k in keys)):
        params = dict(zip(keys, combo, strict=True))
        changes = [(parse_overrides([f"{p}=0"])[0][0], value) for k, value in params.items() for p in paths[k]]
        label = ", ".join(f"{k}={v!r}" for k, v in params.items()) or "the seeds"
        for seed in seed_list:
            try:
                point_data = _apply_overrides(data, [*changes, (["seed"], seed)], source)
                scenario = scenario_from_dict(point_data, source, base_dir)
            except ScenarioError as exc:
                for line in exc.problems:
                    text = line[len(source) + 2 :] if line.startswith(f"{source}: ") else line
                    by_problem.setdefault(text, {}).setdefault(label, None)
                continue
            h = scenario.hash()
            points.append(
                _Point(
                    len(points),
                    params,
                    seed,
                    {**scenario.resolved(), "base_dir": str(base_dir)},
                    h,
                    _point_name(params, seed, h[:8]),
                )
            )
    for text, labels in by_problem.items():
        first, more = next(iter(labels)), len(labels) - 1
        problems.append(f"{source} [{first}{f' and {more} more' if more else ''}]: {text}")
    if problems:
        lines = list(dict.fromkeys(problems))
        if len(lines) > 12:
            lines = lines[:12] + [f"... and {len(lines) - 12} more problems of the same grid"]
        raise ScenarioError(lines)
    return base, points, paths


# ------------------------------------------------------------------------------------------ one point


def run_point(data: dict[str, Any], out: str, record_name: str, threads: int) -> dict[str, Any]:
    """Run one sweep point (on a worker): its run record under ``out``; never raises.

    Returns
    -------
    dict
        ``status`` ("done" or "failed"), ``error`` (one line), ``traceback``, ``record`` (folder), ``wall_s``,
        ``manifest`` (of the record, when done), ``worker`` (host:pid).
    """
    import platform

    t0 = time.perf_counter()
    where = f"{platform.node()}:{os.getpid()}"
    try:
        from pavedem.scenarios import run
        from pavedem.scenarios.schema import scenario_from_dict

        data = dict(data)
        base_dir = Path(data.pop("base_dir", "."))
        scenario = scenario_from_dict(data, source=record_name, base_dir=base_dir, check=False)
        partial = Path(out) / f".{record_name}.partial"
        if partial.exists():  # an interrupted or failed earlier attempt
            shutil.rmtree(partial)
        rec = run(scenario, out=out, record_name=record_name, progress=False, threads=threads)
        return {
            "status": "done",
            "error": None,
            "traceback": None,
            "record": str(rec.path),
            "wall_s": time.perf_counter() - t0,
            "manifest": rec.manifest,
            "worker": where,
        }
    except BaseException as exc:  # noqa: BLE001  a point's failure must not stop the sweep
        if isinstance(exc, KeyboardInterrupt):
            raise
        first = " ".join(str(exc).split())
        return {
            "status": "failed",
            "error": f"{type(exc).__name__}: {first}"[:2000],
            "traceback": traceback.format_exc(),
            "record": None,
            "wall_s": time.perf_counter() - t0,
            "manifest": None,
            "worker": where,
        }


def _warm_worker() -> None:
    """Import the runner and the scenario plug-ins in a worker before its first point."""
    from pavedem.scenarios import (
        load_plugins,
        runner,  # noqa: F401
    )

    load_plugins()


def complete_records(points_dir: Path) -> dict[str, Path]:
    """Scenario hash -> folder of every complete run record in ``points_dir`` (``manifest.json`` present)."""
    found: dict[str, Path] = {}
    if not points_dir.is_dir():
        return found
    for m in sorted(points_dir.glob("*/manifest.json")):
        if m.parent.name.startswith("."):
            continue
        try:
            h = json.loads(m.read_text()).get("scenario_sha256")
        except (OSError, json.JSONDecodeError):
            continue
        if h:
            found[h] = m.parent
    return found


# ------------------------------------------------------------------------------------------ the table


def _figures_of(manifest: Mapping[str, Any] | None) -> dict[str, Any]:
    """A run's figures, flat: the run's by name, each stage's as ``<stage>.<figure>``."""
    if not manifest:
        return {}
    out: dict[str, Any] = {}
    for st in manifest.get("stages", []):
        label = st.get("stage", "stage")
        for k, v in st.items():
            if k not in ("stage", "kind"):
                out[f"{label}.{k}"] = v
    out.update(manifest.get("figures", {}))
    return {k: v for k, v in out.items() if v is None or isinstance(v, (bool, int, float, str))}


def _column(values: list[Any]):
    import pyarrow as pa

    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array(
            [None if v is None else (v if isinstance(v, str) else json.dumps(v, default=str)) for v in values],
            type=pa.string(),
        )


def _table(rows: list[dict[str, Any]]):
    import pyarrow as pa

    names: dict[str, None] = {}
    for r in rows:
        names.update(dict.fromkeys(r))
    return pa.table({n: _column([r.get(n) for r in rows]) for n in names})


def _write_table(table, folder: Path, stem: str) -> None:
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    for suffix, write in ((".parquet", pq.write_table), (".csv", pacsv.write_csv)):
        path = folder / f"{stem}{suffix}"
        tmp = path.with_name(f".{path.name}.tmp")
        write(table, tmp)
        tmp.replace(path)


def _summary(rows: list[dict[str, Any]], keys: list[str], figure_names: list[str]) -> list[dict[str, Any]]:
    """Mean and standard deviation (ddof 1) of every numeric figure over the seeds of each combination."""
    import numpy as np

    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(json.dumps([r[k] for k in keys], default=str), []).append(r)
    out = []
    for members in groups.values():
        ok = [m for m in members if m["status"] != "failed"]
        row: dict[str, Any] = {k: members[0][k] for k in keys}
        row["seeds"] = len(members)
        row["completed"] = len(ok)
        for name in figure_names:
            vals = [m.get(name) for m in ok]
            if not vals or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and v is not None for v in vals
            ):
                continue
            arr = np.asarray(vals, dtype=float)
            row[f"{name}.mean"] = float(np.mean(arr))
            row[f"{name}.std"] = float(np.std(arr, ddof=1)) if len(arr) > 1 else math.nan
        out.append(row)
    return out


#: Run figures that describe the run rather than its result (left out of the sweep's figure).
_BOOKKEEPING = {"bodies", "elements", "steps", "t_end_s", "dt_s", "critical_dt_s", "element_steps_per_s"}


def plot_summary(
    summary: list[dict[str, Any]], keys: list[str], figures: list[str], path: Path, title: str = ""
) -> Path | None:
    """The sweep's figure: each run figure's mean +- standard deviation over the seeds against the first
    varied key (numeric values on a numeric axis), one line per combination of the other keys.

    Returns the PNG path, or ``None`` when no figure has a numeric mean.
    """
    panels = [f for f in figures if f not in _BOOKKEEPING and any(f"{f}.mean" in r for r in summary)][:9]
    if not panels or not keys:
        return None
    from pavedem.plotting import pyplot

    plt = pyplot()

    xkey, others = keys[0], keys[1:]
    xs = list(dict.fromkeys(json.dumps(r[xkey], default=str) for r in summary))
    numeric = all(isinstance(r[xkey], (int, float)) and not isinstance(r[xkey], bool) for r in summary)
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in summary:
        groups.setdefault(", ".join(f"{k}={r[k]}" for k in others), []).append(r)
    cols = min(3, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), dpi=110, squeeze=False)
    for ax, name in zip(axes.flat, panels, strict=False):  # spare axes of the grid are hidden below
        for label, members in groups.items():
            pts = [
                (
                    m[xkey] if numeric else xs.index(json.dumps(m[xkey], default=str)),
                    m.get(f"{name}.mean"),
                    m.get(f"{name}.std"),
                )
                for m in members
                if m.get(f"{name}.mean") is not None
            ]
            if not pts:
                continue
            pts.sort(key=lambda t: t[0])
            x, y, e = zip(*pts, strict=True)
            err = [0.0 if (v is None or math.isnan(v)) else v for v in e]
            ax.errorbar(x, y, yerr=err, marker="o", ms=4, capsize=3, label=label or None)
        ax.set_xlabel(xkey)
        ax.set_title(name, fontsize=10)
        if not numeric:
            ax.set_xticks(range(len(xs)), [json.loads(v) if v.startswith('"') else v for v in xs])
        if others and ax is axes.flat[0]:
            ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


# ------------------------------------------------------------------------------------------ the sweep


def _client(scheduler: str | None, workers: int | None):
    """A Dask client and the cluster it owns (``None`` for an external scheduler)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - a dependency of the package
        raise RuntimeError("dask.distributed is not installed; pip install 'dask[distributed]'") from None
    if scheduler:
        return Client(scheduler, timeout="30s"), None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster


def sweep(
    scenario_or_path: Any,
    vary: Mapping[str, Sequence[Any]],
    seeds: int | Sequence[int],
    out: str | Path,
    scheduler: str | None = None,
    workers: int | None = None,
    threads_per_worker: int = 1,
    progress: bool = True,
    overrides: Sequence[str] = (),
) -> SweepRecord:
    """Run a grid of a scenario on Dask and write the sweep record (see the module notes).

    Parameters
    ----------
    scenario_or_path : Scenario or path
        The base scenario, or its TOML file.
    vary : mapping of str to list
        Key path (``contacts[0].rolling_friction``) or alias (:data:`ALIASES`) -> its values.
    seeds : int or list of int
        ``N`` seeds from the base scenario's seed on, or the seeds themselves.
    out : path
        The sweep folder (created; a rerun into it reuses the complete points).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); default a local cluster.
    workers : int, optional
        Worker processes of the local cluster (default: the number of cores); ignored with ``scheduler``.
    threads_per_worker : int
        Engine threads of each run (each worker process runs one point at a time).
    progress : bool
        A progress bar over the points.
    overrides : sequence of str
        ``key.path=value`` overrides of the base scenario (``--set``), applied before ``vary``.

    Returns
    -------
    SweepRecord

    Raises
    ------
    ScenarioError
        When any point of the grid does not validate (nothing runs then).
    pavedem.errors.BadInputError
        When ``out`` is a file or cannot be written (checked before the cluster starts).
    """
    from pavedem import __version__
    from pavedem.scenarios.runner import git_revision, machine_info
    from pavedem.staging import check_writable_dir

    if threads_per_worker < 1:
        raise ValueError(f"threads_per_worker = {threads_per_worker}: expected >= 1")
    if workers is not None and workers < 1:
        raise ValueError(f"workers = {workers}: expected >= 1")
    t_start = time.perf_counter()
    vary = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in vary.items()}
    base, points, paths = expand_grid(scenario_or_path, vary, seeds, overrides)
    check_writable_dir(Path(out), option="out")  # a file or an unwritable place: refused before any run
    t_valid = time.perf_counter() - t_start
    out = Path(out).resolve()
    points_dir = out / POINTS
    points_dir.mkdir(parents=True, exist_ok=True)
    existing = complete_records(points_dir)

    results: dict[str, dict[str, Any]] = {}
    todo: dict[str, _Point] = {}
    for p in points:
        if p.scenario_hash in existing:
            folder = existing[p.scenario_hash]
            manifest = json.loads((folder / "manifest.json").read_text())
            results[p.scenario_hash] = {
                "status": "reused",
                "error": None,
                "traceback": None,
                "record": str(folder),
                "wall_s": manifest.get("wall_s"),
                "manifest": manifest,
                "worker": None,
            }
        else:
            todo.setdefault(p.scenario_hash, p)  # identical points run once

    cluster_info: dict[str, Any] = {"scheduler": scheduler, "workers": None, "threads_per_run": threads_per_worker}
    t_cluster = t_run = t_close = 0.0
    if todo:
        t0 = time.perf_counter()
        client, cluster = _client(scheduler, workers)
        try:
            client.run(_warm_worker)
            info = client.scheduler_info()
            cluster_info.update(
                scheduler=scheduler or client.scheduler.address,
                workers=len(info.get("workers", {})),
                local=cluster is not None,
            )
            t_cluster = time.perf_counter() - t0
            t0 = time.perf_counter()
            from distributed import as_completed

            futures = {}
            for h, p in todo.items():
                fut = client.submit(
                    run_point,
                    p.data,
                    str(points_dir),
                    p.name,
                    threads_per_worker,
                    key=f"pavedem-point-{p.name}-{uuid.uuid4().hex[:8]}",
                    pure=False,
                    retries=0,
                )
                futures[fut] = h
            bar = None
            if progress:
                from tqdm.auto import tqdm

                bar = tqdm(total=len(futures), unit="point", desc=f"sweep {base.name}")
            failed = 0
            for fut in as_completed(futures):
                h = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # noqa: BLE001  e.g. the worker process died (KilledWorker)
                    res = {
                        "status": "failed",
                        "error": f"{type(exc).__name__}: {' '.join(str(exc).split())}",
                        "traceback": traceback.format_exc(),
                        "record": None,
                        "wall_s": None,
                        "manifest": None,
                        "worker": None,
                    }
                results[h] = res
                failed += res["status"] == "failed"
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(failed=failed)
            if bar is not None:
                bar.close()
            t_run = time.perf_counter() - t0
        finally:
            t0 = time.perf_counter()
            client.close()
            if cluster is not None:
                cluster.close()
            t_close = time.perf_counter() - t0

    # the sweep record
    errors_dir = out / "errors"
    rows: list[dict[str, Any]] = []
    figure_names: dict[str, None] = {}
    run_figures: dict[str, None] = {}  # the runs' own figures (not the stages'), for the sweep's figure
    for p in points:
        res = results[p.scenario_hash]
        figs = _figures_of(res["manifest"])
        figure_names.update(dict.fromkeys(figs))
        run_figures.update(dict.fromkeys((res["manifest"] or {}).get("figures", {})))
        if res["status"] == "failed" and res.get("traceback"):
            errors_dir.mkdir(exist_ok=True)
            (errors_dir / f"{p.name}.txt").write_text(res["traceback"])
        rows.append(
            {
                "point": p.index,
                "name": p.name,
                **p.params,
                "seed": p.seed,
                "status": res["status"],
                "error": res["error"],
                "record": res["record"],
                "scenario_sha256": p.scenario_hash,
                "wall_s": res["wall_s"],
                "worker": res["worker"],
                **{k: v for k, v in figs.items() if k not in p.params},
            }
        )
    table = _table(rows)
    _write_table(table, out, "points")
    keys = list(paths)
    summary = _summary(rows, keys, list(figure_names))
    plot = None
    if summary:
        _write_table(_table(summary), out, "summary")
        plot = plot_summary(
            summary,
            keys,
            [f for f in run_figures if f not in keys],
            out / "figures" / "sweep.png",
            title=f"{base.name}: mean and standard deviation over {len(set(p.seed for p in points))} seeds",
        )
    counts = {s: sum(r["status"] == s for r in rows) for s in ("done", "reused", "failed")}
    manifest = {
        "pavedem_version": __version__,
        "git_revision": git_revision(),
        "machine": machine_info(),
        "command": "pavedem sweep",
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "base_scenario": base.name,
        "base_scenario_sha256": base.hash(),
        "source": str(scenario_or_path) if not hasattr(scenario_or_path, "resolved") else None,
        "overrides": list(overrides),
        "vary": {k: list(v) for k, v in vary.items()},
        "vary_paths": paths,
        "seeds": sorted({p.seed for p in points}),
        "points": len(points),
        "distinct_runs": len({p.scenario_hash for p in points}),
        "counts": counts,
        "cluster": cluster_info,
        "figure": str(plot.relative_to(out)) if plot else None,
        "timings_s": {
            "validate": t_valid,
            "cluster_start": t_cluster,
            "run": t_run,
            "cluster_close": t_close,
            "total": time.perf_counter() - t_start,
        },
    }
    from pavedem.atomic import atomic_write_text

    atomic_write_text(out / SWEEP_JSON, json.dumps(manifest, indent=1, default=str) + "\n")
    return SweepRecord(out, table, table.to_pylist(), manifest)


# ------------------------------------------------------------------------------------------ CLI


def sweep_command(
    file: Path = typer.Argument(..., help="Scenario file (TOML): the base of every point.", show_default=False),
    vary: list[str] = typer.Option(
        [],
        "--vary",
        help="A key and its values: --vary rolling_friction=0.25,0.5 "
        "(repeatable; a key path or an alias: rolling_friction, friction, size, kind).",
    ),
    seeds: str = typer.Option(
        "1", "--seeds", help="Number of seeds from the scenario's seed on (3), or the seeds (1,2,5)."
    ),
    set_: list[str] = typer.Option([], "--set", help="Override a key of the base scenario: --set stages[0].count=300."),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Address of a running Dask scheduler (tcp://host:8786); default: a local cluster."
    ),
    workers: int | None = typer.Option(
        None, "--workers", min=1, help="Worker processes of the local cluster (default: the number of cores)."
    ),
    threads: int = typer.Option(1, "--threads", min=1, help="Engine threads of each run."),
    out: Path | None = typer.Option(
        None,
        "--out",
        "-o",
        help="Sweep folder (default sweeps/<scenario name>); a rerun into it reuses the complete points.",
    ),
    check: bool = typer.Option(False, "--check", help="Only expand and validate the grid, run nothing."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Run a grid of a scenario FILE on Dask: one run record per point, one table of every point's figures.

    Without --vary the points are the seeds alone.
    """
    from pavedem.errors import BadInputError, RuntimeFailure

    text = seeds.strip()
    try:
        seed_arg: int | list[int] = [int(s) for s in text.split(",")] if "," in text else int(text)
    except ValueError:
        raise BadInputError(f"--seeds {seeds!r}: expected a number of seeds (3) or a list of seeds (1,2,5)") from None
    grid = parse_vary(vary)  # a ScenarioError: one line naming the first problem, exit 2
    if check:
        base, points, paths = expand_grid(file, grid, seed_arg, set_)
        typer.echo(
            f"{file}: {len(points)} valid points ({len({p.scenario_hash for p in points})} distinct runs); "
            + "; ".join(f"{k} -> {', '.join(v)}" for k, v in paths.items())
        )
        return
    if out is None:
        from pavedem.scenarios.schema import load_scenario

        out = Path("sweeps") / load_scenario(file, overrides=set_, check=False).name
    from pavedem.staging import check_writable_dir

    check_writable_dir(out, option="--out")  # before the cluster starts
    record = sweep(
        file,
        grid,
        seed_arg,
        out,
        scheduler=scheduler,
        workers=workers,
        threads_per_worker=threads,
        progress=not quiet,
        overrides=set_,
    )
    c = record.manifest["counts"]
    typer.echo(
        f"sweep record: {record.path}  ({c['done']} run, {c['reused']} reused, {c['failed']} failed; "
        f"{record.manifest['timings_s']['total']:.1f} s)"
    )
    for p in record.failed:
        typer.echo(f"  failed: {p['name']}: {p['error']}", err=True)
    if record.failed:
        raise RuntimeFailure(
            f"{len(record.failed)} of {len(record.points)} points failed (errors in "
            f"{record.path / 'points.csv'} and {record.path / 'errors'}); the others are recorded",
            input=file,
        )
