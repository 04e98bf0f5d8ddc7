"""Makes ``docs/img/pipeline.png``, the README's figure: the README's Python example, drawn.

Run from the repository root: ``.venv/bin/python docs/img/readme_figure.py``. Left: one ImageGrains photograph
with the outlines of its 20 largest grains (from the instance mask); middle: four of their clump templates
(pebbles over the outline); right: the 20 clumps at rest in a box.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402
from pavedem.dem import ContactModel, World  # noqa: E402
from pavedem.imaging import analyze_path  # noqa: E402
from pavedem.shape.clump import make_template  # noqa: E402
from PIL import Image  # noqa: E402

PHOTO = Path("tests/data/imagegrains-fh/FH/test/4_P1060348_3.jpg")
OUT = Path(__file__).resolve().parent / "pipeline.png"


def discs(ax, xyr, **kw):
    d = 2 * xyr[:, 2]
    ax.add_collection(EllipseCollection(d, d, np.zeros(len(d)), units="xy", offsets=xyr[:, :2],
                                        offset_transform=ax.transData, **kw))  # fmt: skip


def main() -> None:
    res = analyze_path(PHOTO, use_masks=True)
    rows = sorted(res.rows, key=lambda r: r["area_mm2"], reverse=True)[:20]
    rho, t = 2650.0, 1.0
    tpls = [make_template(res.contours[r["contour_key"]] * 1e-3) for r in rows]
    templates = [(p.pebbles, rho * t * p.area, rho * t * p.polar_inertia) for p in tpls]
    size = max(p.sizes["circumscribed"] for p in tpls)

    w = World(dt=1e-6)
    law = ContactModel(kn=1e7, ks=5e6, damping_n=0.3, friction=0.5)
    w.set_contact("aggregate", "aggregate", law)
    w.set_contact("aggregate", "wall", law)
    s = 1.1 * size
    w.add_wall([[0, 10 * s], [0, 0], [5 * s, 0], [5 * s, 10 * s]])
    col, row = np.arange(20) % 5, np.arange(20) // 5
    w.add_clumps((col + 0.5) * s, (row + 0.5) * s, np.zeros(20), templates, np.arange(20))
    w.configure(dt=0.2 * w.critical_dt())
    w.settle(ke_per_body=1e-6)

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), dpi=90, gridspec_kw={"width_ratios": [1.2, 1, 1]})
    ax = axes[0]
    ax.imshow(np.asarray(Image.open(PHOTO).convert("L")), cmap="gray")
    for r in rows:
        c, mm = res.contours[r["contour_key"]], r["mm_per_px"]
        x = (r["centroid_x_mm"] + c[:, 0]) / mm
        y = (r["centroid_y_mm"] - c[:, 1]) / mm
        ax.plot(np.r_[x, x[:1]], np.r_[y, y[:1]], color="lime", lw=1.2)
    ax.set_title("photograph -> outlines and indices")
    ax.axis("off")

    ax = axes[1]
    for k, p in enumerate(tpls[:4]):
        off = np.array([(k % 2) * 1.1 * size, -(k // 2) * 0.7 * size])
        o = p.outline + off
        ax.plot(np.r_[o[:, 0], o[:1, 0]], np.r_[o[:, 1], o[:1, 1]], color="k", lw=1)
        peb = p.pebbles.copy()
        peb[:, :2] += off
        discs(ax, peb, facecolors="tab:orange", edgecolors="0.3", linewidths=0.4, alpha=0.6)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_title("clump templates (bubble pack)")
    ax.axis("off")

    ax = axes[2]
    discs(ax, w.elements, facecolors="tab:orange", edgecolors="0.3", linewidths=0.3)
    for k in range(w.n_walls):
        v = w.wall_vertices(k)
        ax.plot(v[:, 0], v[:, 1], color="tab:blue", lw=2)
    ax.set_aspect("equal")
    ax.set_ylim(-0.1 * s, 2.0 * s)
    ax.set_xlim(-0.2 * s, 5.2 * s)
    ax.set_title("2D DEM: clumps at rest")
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(OUT, bbox_inches="tight")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
