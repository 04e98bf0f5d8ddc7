"""Overlay images (contours and ids on the photograph) and the summary figure of an analysis."""

from __future__ import annotations

import io as _io
from pathlib import Path

import numpy as np

from pavedem.atomic import atomic_write_bytes
from pavedem.plotting import save_figure

__all__ = ["write_overlay", "write_summary"]


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType sizing
        return ImageFont.load_default()


def write_overlay(path: Path, image: np.ndarray, result, mm_per_px: float) -> None:
    """Draw every detected contour (green) and its particle id on the image and save a PNG.

    ``image`` is the image as read (grey or colour, any bit depth). Particles removed (border, too
    small) are not drawn; the title bar gives the counts.
    """
    from PIL import Image, ImageDraw

    from pavedem.imaging.io import to_grey

    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] in (3, 4):  # colour: keep it, scaled to 8 bit per channel
        rgb = np.stack([to_grey(a[..., k]) for k in range(3)], axis=2)
    else:
        rgb = np.repeat(to_grey(a)[..., None], 3, axis=2)
    im = Image.fromarray((np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8))
    draw = ImageDraw.Draw(im)
    h, w = a.shape[:2]
    lw = max(1, round(max(h, w) / 600))
    font = _font(max(10, round(max(h, w) / 60)))
    for row in result.rows:
        c = result.contours[row["contour_key"]]
        x = (c[:, 0] + row["centroid_x_mm"]) / mm_per_px
        y = (-c[:, 1] + row["centroid_y_mm"]) / mm_per_px
        pts = list(zip(x.tolist(), y.tolist(), strict=True))
        draw.line(pts + pts[:1], fill=(0, 220, 0), width=lw)
        draw.text(
            (row["centroid_x_mm"] / mm_per_px, row["centroid_y_mm"] / mm_per_px),
            str(row["particle_id"]),
            fill=(255, 40, 40),
            font=font,
            anchor="mm",
        )
    rep = result.images[-1] if result.images else {}
    draw.text(
        (4, 4),
        f"{rep.get('image', '')}: {rep.get('particles', 0)} particles, "
        f"{rep.get('border_excluded', 0)} at border excluded, {rep.get('too_small', 0)} too small",
        fill=(255, 160, 0),
        font=_font(max(10, round(max(h, w) / 80))),
    )
    buf = _io.BytesIO()
    im.save(buf, format="PNG", compress_level=1)
    atomic_write_bytes(Path(path), buf.getvalue())


def write_summary(path: Path, rows: list[dict]) -> None:
    """GA and Form 2D distributions; per size class and abrasion state where those labels exist."""
    from pavedem.plotting import pyplot

    plt = pyplot()

    ga = np.array([r["ga"] for r in rows], float)
    f2 = np.array([r["form2d"] for r in rows], float)
    labelled = any(r.get("size_class") for r in rows)
    fig, axes = plt.subplots(2 if labelled else 1, 2, figsize=(11, 8 if labelled else 4), squeeze=False)
    order = {"before": 0, "after": 1}
    abr = sorted({r.get("abrasion") or "unlabelled" for r in rows}, key=lambda a: (order.get(a, 2), a))
    for ax, vals, name in ((axes[0, 0], ga, "GA (degrees)"), (axes[0, 1], f2, "Form 2D")):
        bins = np.histogram_bin_edges(vals, bins=30) if len(vals) else 10
        for a in abr:
            sel = np.array([(r.get("abrasion") or "unlabelled") == a for r in rows], bool)
            ax.hist(vals[sel], bins=bins, alpha=0.6, label=f"{a} (n={sel.sum()})")
        ax.set_xlabel(name)
        ax.set_ylabel("particles")
        ax.legend(fontsize=8)
    if labelled:
        classes = sorted({c for r in rows if (c := r.get("size_class"))}, key=_class_key)
        for ax, key, name in ((axes[1, 0], "ga", "GA (degrees)"), (axes[1, 1], "form2d", "Form 2D")):
            data, pos, ticks = [], [], []
            for i, sc in enumerate(classes):
                for j, a in enumerate(abr):
                    v = [r[key] for r in rows if r.get("size_class") == sc and (r.get("abrasion") or "unlabelled") == a]
                    if v:
                        data.append(v)
                        pos.append(i * (len(abr) + 1) + j)
                ticks.append(i * (len(abr) + 1) + (len(abr) - 1) / 2)
            bp = ax.boxplot(data, positions=pos, widths=0.8, patch_artist=True, showfliers=False)
            colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
            for k, patch in enumerate(bp["boxes"]):
                patch.set_facecolor(colours[(pos[k] % (len(abr) + 1)) % len(colours)])
                patch.set_alpha(0.6)
            ax.set_xticks(ticks, [f"{c} mm" for c in classes], fontsize=8)
            ax.set_ylabel(name)
            ax.set_title(f"{name} by size class ({' / '.join(abr)})", fontsize=9)
    fig.suptitle(f"{len(rows)} particles", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def _class_key(c: str) -> float:
    try:
        return float(str(c).split("-")[0])
    except ValueError:
        return float("inf")
