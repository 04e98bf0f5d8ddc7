"""Compare paving runs by gradation: one table and one figure (``pavedem compare RECORD_OR_SWEEP ...``).

Every argument is a run record (a folder with ``manifest.json``), a sweep folder (``sweep.json``; its
completed points are read), or a folder holding run records. The runs are grouped by their gradation
(``particles.gradation`` of the resolved scenario); each figure of the ``paving`` analysis is given as the mean
and the sample standard deviation over the runs (seeds) of a group. With two groups whose names start with
"SMA" and "AC", the ratio SMA / AC of every mean is added, with the paper's ratios for the tamper and screed
work (Wang et al., section 5: tamper 8.87e8 / 5.42e8 = 1.64, screed 5.85e8 / 4.80e8 = 1.22, areas under force
against the time step) for reference.

Outputs in ``--out``: ``compare.csv`` (one row per group), ``compare.md`` (the same table, with the ratios),
``compare.json`` and ``compare.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

__all__ = ["METRICS", "PAPER_RATIOS", "collect_runs", "compare", "compare_command"]

#: The figures compared: key in the run's figures, label, unit.
METRICS: tuple[tuple[str, str, str], ...] = (
    ("tamper_work_j_per_m", "tamper work (F.v dt)", "J/m"),
    ("screed_work_j_per_m", "screed work (F.v dt)", "J/m"),
    ("tamper_force_step_area", "tamper area of force x steps (paper's measure)", "N steps/m"),
    ("screed_force_step_area", "screed area of force x steps (paper's measure)", "N steps/m"),
    ("tamper_impulse_n_s_per_m", "tamper impulse (force x dt)", "N s/m"),
    ("screed_impulse_n_s_per_m", "screed impulse (force x dt)", "N s/m"),
    ("solid_fraction_before_behind", "solid fraction before the pass (behind window)", "-"),
    ("solid_fraction_ahead", "solid fraction ahead", "-"),
    ("solid_fraction_behind", "solid fraction behind", "-"),
    ("compaction_increase_ratio", "solid fraction behind / before", "-"),
    ("thickness_behind_m", "layer thickness behind", "m"),
    ("moved_reach_ahead_m", "rearrangement reach ahead of the tamper", "m"),
    ("moved_depth_m", "lowest moved grain (start height)", "m"),
    ("screed_contact_fraction", "screed in contact (fraction of the records)", "-"),
    ("screed_force_drift", "screed force drift, middle to last third of the pass", "-"),
    ("thickness_drift", "thickness-behind drift, middle to last third", "-"),
    ("energy_balance_error", "energy balance error (relative to the wall work)", "-"),
)

#: The paper's SMA 11 / AC 11 ratios (section 5; areas under the force against the time step).
PAPER_RATIOS = {"tamper_force_step_area": 8.87e8 / 5.42e8, "screed_force_step_area": 5.85e8 / 4.80e8}


class CompareError(ValueError):
    """Inputs that cannot be compared (one-line message)."""


def _records_in(path: Path) -> list[Path]:
    if (path / "manifest.json").is_file():
        return [path]
    if (path / "sweep.json").is_file():
        return sorted(p.parent for p in (path / "points").glob("*/manifest.json"))
    found = sorted(p.parent for p in path.glob("*/manifest.json"))
    if found:
        return found
    raise CompareError(
        f"{path}: not a run record (manifest.json), a sweep folder (sweep.json) or a folder of "
        "run records; give the folders `pavedem run` or `pavedem sweep` wrote"
    )


def _gradation_name(manifest: dict[str, Any]) -> str:
    p = (manifest.get("scenario") or {}).get("particles") or {}
    g = p.get("gradation", "?")
    if isinstance(g, dict):
        g = g.get("name", "inline")
    return str(g)


def collect_runs(paths: list[Path]) -> list[dict[str, Any]]:
    """One row per run record with a ``paving`` analysis: record, gradation, seed and its figures."""
    rows = []
    for path in paths:
        path = Path(path)
        if not path.exists():
            raise CompareError(f"{path}: no such folder; give run records or sweep folders")
        for rec in _records_in(path):
            m = json.loads((rec / "manifest.json").read_text())
            f = m.get("figures", {})
            if "tamper_work_j_per_m" not in f:
                continue
            stages = m.get("stages", [])
            fill: dict[str, Any] = next((s for s in stages if s.get("kind") == "fill"), {})
            pave: dict[str, Any] = next((s for s in stages if s.get("kind") == "pave"), {})
            rows.append(
                {
                    "record": str(rec),
                    "gradation": _gradation_name(m),
                    "seed": m.get("seed"),
                    "particles": fill.get("particles"),
                    "elements": f.get("elements"),
                    "dropped_mass_fraction": fill.get("dropped_mass_fraction"),
                    "cutoff_mm": fill.get("cutoff_mm"),
                    "speed_scale": pave.get("speed_scale"),
                    "wall_s": m.get("wall_s"),
                    **{k: f.get(k) for k, _, _ in METRICS},
                }
            )
    if not rows:
        raise CompareError(
            f"no paving run records among {', '.join(map(str, paths))}; run scenarios with a "
            "'paving' analysis (scenarios/paving-*.toml) first"
        )
    return rows


def _stats(values: list[Any]) -> tuple[float, float, int]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(float(x))], dtype=np.float64)
    if v.size == 0:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan, int(v.size)


def _ratio_pair(groups: list[str]) -> tuple[str, str] | None:
    sma = [g for g in groups if g.upper().startswith("SMA")]
    ac = [g for g in groups if g.upper().startswith("AC")]
    if len(sma) == 1 and len(ac) == 1:
        return sma[0], ac[0]
    if len(groups) == 2:
        return groups[0], groups[1]
    return None


def compare(paths: list[Path], out: Path) -> dict[str, Any]:
    """Group the runs by gradation and write the table and the figure; returns the summary."""
    rows = collect_runs(paths)
    groups = sorted({r["gradation"] for r in rows})
    summary: dict[str, Any] = {"groups": {}, "runs": rows}
    for g in groups:
        rs = [r for r in rows if r["gradation"] == g]
        entry = {
            "runs": len(rs),
            "seeds": sorted(r["seed"] for r in rs),
            "dropped_mass_fraction": _stats([r["dropped_mass_fraction"] for r in rs])[0],
            "particles": _stats([r["particles"] for r in rs])[0],
        }
        for k, _, _ in METRICS:
            mean, std, n = _stats([r[k] for r in rs])
            entry[k] = {"mean": mean, "std": std, "n": n}
        summary["groups"][g] = entry
    pair = _ratio_pair(groups)
    if pair is not None:
        a, b = pair
        ratios = {}
        for k, _, _ in METRICS:
            ma, mb = summary["groups"][a][k]["mean"], summary["groups"][b][k]["mean"]
            sa, sb = summary["groups"][a][k]["std"], summary["groups"][b][k]["std"]
            r = ma / mb if mb else math.nan
            # spread of the ratio from the seed spreads (first-order propagation)
            r_std = (
                abs(r) * math.sqrt((sa / ma) ** 2 + (sb / mb) ** 2)
                if ma and mb and math.isfinite(sa) and math.isfinite(sb)
                else math.nan
            )
            ratios[k] = {"ratio": r, "std": r_std, "paper": PAPER_RATIOS.get(k)}
        summary["ratio"] = {"numerator": a, "denominator": b, "values": ratios}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _write_tables(summary, groups, out)
    _figure(summary, groups, out / "compare.png")
    (out / "compare.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    return summary


def _fmt(mean: float, std: float) -> str:
    if not math.isfinite(mean):
        return "-"
    return f"{mean:.4g}" + (f" ± {std:.2g}" if math.isfinite(std) else "")


def _write_tables(summary: dict[str, Any], groups: list[str], out: Path) -> None:
    import csv

    with open(out / "compare.csv", "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(
            ["gradation", "runs", "dropped_mass_fraction"]
            + [f"{k}.{s}" for k, _, _ in METRICS for s in ("mean", "std")]
        )
        for g in groups:
            e = summary["groups"][g]
            wr.writerow(
                [g, e["runs"], e["dropped_mass_fraction"]] + [e[k][s] for k, _, _ in METRICS for s in ("mean", "std")]
            )
    head = ["quantity", "unit", *groups]
    ratio = summary.get("ratio")
    if ratio:
        head += [f"{ratio['numerator']} / {ratio['denominator']}", "paper"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines.append(
        "| runs (seeds) | | "
        + " | ".join(
            f"{summary['groups'][g]['runs']} ({', '.join(map(str, summary['groups'][g]['seeds']))})" for g in groups
        )
        + (" | | |" if ratio else " |")
    )
    lines.append(
        "| fines left out (mass fraction) | - | "
        + " | ".join(f"{summary['groups'][g]['dropped_mass_fraction']:.3g}" for g in groups)
        + (" | | |" if ratio else " |")
    )
    for k, label, unit in METRICS:
        cells = [_fmt(summary["groups"][g][k]["mean"], summary["groups"][g][k]["std"]) for g in groups]
        row = [label, unit, *cells]
        if ratio:
            r = ratio["values"][k]
            row += [_fmt(r["ratio"], r["std"]), f"{r['paper']:.2f}" if r["paper"] else ""]
        lines.append("| " + " | ".join(row) + " |")
    (out / "compare.md").write_text("\n".join(lines) + "\n\nmean ± sample standard deviation over the seeds\n")


def _figure(summary: dict[str, Any], groups: list[str], path: Path) -> None:
    from pavedem.plotting import pyplot

    plt = pyplot()

    panels = [
        ("tamper_work_j_per_m", "screed_work_j_per_m", "work F.v dt [J/m]"),
        ("tamper_force_step_area", "screed_force_step_area", "area |F| x steps [N steps/m]"),
        ("solid_fraction_ahead", "solid_fraction_behind", "solid fraction"),
        ("thickness_behind_m", None, "layer thickness behind [m]"),
    ]
    fig, axes = plt.subplots(1, len(panels) + (1 if summary.get("ratio") else 0), figsize=(16, 3.8))
    x = np.arange(len(groups))
    for ax, (ka, kb, title) in zip(axes, panels, strict=False):  # the ratio axis, if any, comes after
        keys = [k for k in (ka, kb) if k]
        width = 0.8 / len(keys)
        for j, k in enumerate(keys):
            m = [summary["groups"][g][k]["mean"] for g in groups]
            s = [summary["groups"][g][k]["std"] for g in groups]
            s = [v if math.isfinite(v) else 0.0 for v in s]
            ax.bar(
                x + (j - (len(keys) - 1) / 2) * width,
                m,
                width,
                yerr=s,
                capsize=3,
                label=k.replace("_j_per_m", "").replace("_force_step_area", "").replace("solid_fraction_", ""),
            )
        ax.set_xticks(x, groups, fontsize=8)
        ax.set_title(title, fontsize=9)
        if len(keys) > 1:
            ax.legend(fontsize=7)
    if summary.get("ratio"):
        ax = axes[-1]
        r = summary["ratio"]
        keys = ["tamper_work_j_per_m", "screed_work_j_per_m", "tamper_force_step_area", "screed_force_step_area"]
        vals = [r["values"][k]["ratio"] for k in keys]
        errs = [r["values"][k]["std"] if math.isfinite(r["values"][k]["std"]) else 0.0 for k in keys]
        ax.bar(range(len(keys)), vals, yerr=errs, capsize=3, color="tab:gray", label="pavedem")
        paper = [r["values"][k]["paper"] or math.nan for k in keys]
        ax.plot(range(len(keys)), paper, "r*", ms=10, label="paper (section 5)")
        ax.axhline(1.0, color="k", lw=0.6)
        ax.set_xticks(range(len(keys)), ["tamper W", "screed W", "tamper area", "screed area"], fontsize=7)
        ax.set_title(f"ratio {r['numerator']} / {r['denominator']}", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def compare_command(
    records: Annotated[list[Path], typer.Argument(help="run records, sweep folders or folders of run records")],
    out: Annotated[Path, typer.Option(help="folder for compare.csv / .md / .json / .png")] = Path("compare"),
) -> None:
    """Compare paving runs by gradation (table + figure): run records, sweep folders or folders of records.

    Writes compare.csv, compare.md, compare.json and compare.png into --out and prints the table.
    """
    from pavedem.staging import check_writable_dir

    check_writable_dir(out, option="--out")
    compare(list(records), out)  # a CompareError is a ValueError: one `pavedem: error:` line, exit 2
    typer.echo((Path(out) / "compare.md").read_text())
    typer.echo(f"written: {Path(out) / 'compare.png'}")
