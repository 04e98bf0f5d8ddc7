"""Training data for the GAN: particle outlines rendered to fixed-size silhouettes.

Normalisation (what a generated pixel means)
--------------------------------------------
Every outline (a closed ``(K, 2)`` contour in millimetres) is drawn as a filled silhouette on a square canvas of
``size x size`` pixels (64 by default):

* **centred**: the polygon's area centroid sits at the canvas centre;
* **scaled per size class**: each size class has its own pixel size ``scale[class]``, chosen so that its
  particles (their largest centroid-to-boundary distance, times ``margin``) just fit. Within a class the
  silhouettes keep their relative sizes (a 3 mm grain is drawn smaller than a 5 mm one of the same class;
  exactly in proportion for a class within the size cap below), while every class uses the canvas resolution
  fully. The pixel sizes are stored with the model, so a generated image is read back in millimetres with the
  pixel size of the class it was asked for. Without a size-class label one pixel size serves every particle;
* **size range capped** (``max_size_ratio``, 1.6 by default): a class whose particles span a wider range of
  area-equivalent radius ``r`` (largest over smallest) is drawn with a pixel size that shrinks with the
  particle, ``mm_per_px = scale * (r / r_ref) ** (1 - gamma)`` (``r_ref`` the class's largest ``r``), so its
  drawn radius grows as ``r ** gamma`` and its drawn range is the cap (why: ``docs/gan.md``). The map is
  monotone and stored with the model (``size_law``), so the size order within a class survives and a generated
  image is read back in millimetres from its own pixel area (:func:`pixel_size_of`). Classes within the cap keep
  ``gamma = 1``, one pixel size;
* **orientation kept** as measured (shape descriptors do not depend on it; training augments with the eight
  flips/quarter turns);
* **anti-aliased**: drawn at ``supersample`` times the resolution and block-averaged, so the boundary carries
  sub-pixel information; pixel values are the particle's area share mapped to ``[-1, 1]`` (background -1,
  particle +1), the range of the generator's ``tanh``.

Nothing here imports torch.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: label fields the GAN conditions on by default, in this order
DEFAULT_LABELS = ("size_class", "abrasion")
#: cap of the drawn size range within a class (see the module notes)
MAX_SIZE_RATIO = 1.6


def polygon_centroid(xy: np.ndarray) -> np.ndarray:
    """Area centroid of a simple polygon (:func:`pavedem.shape.geometry.centroid`), the vertex mean if degenerate."""
    from pavedem.shape.geometry import centroid, signed_area

    if abs(signed_area(xy)) < 1e-12:
        return xy.mean(axis=0)
    return centroid(xy)


def render_silhouette(
    contour_mm: np.ndarray, mm_per_px: float, size: int = 64, supersample: int = 4, blur: float = 0.0
) -> np.ndarray:
    """Draw one outline, centred, as an anti-aliased silhouette in ``[-1, 1]``.

    Parameters
    ----------
    contour_mm : (K, 2) array
        Closed outline in millimetres (x right, y up).
    mm_per_px : float
        Pixel size of the canvas.
    size : int
        Canvas side in pixels.
    supersample : int
        Sub-pixel factor of the anti-aliasing.
    blur : float
        Standard deviation (pixels) of a Gaussian blur of the area-share image (0: none).

    Returns
    -------
    (size, size) float32 array
        Row 0 is the top of the image (largest y).
    """
    from skimage.draw import polygon

    xy = np.asarray(contour_mm, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 3:
        raise ValueError(f"contour must be a (K>=3, 2) array, got shape {xy.shape}")
    if not np.isfinite(xy).all():
        raise ValueError("contour has non-finite coordinates")
    if mm_per_px <= 0:
        raise ValueError(f"mm_per_px must be > 0, got {mm_per_px}")
    rel = (xy - polygon_centroid(xy)) / mm_per_px * supersample
    big = size * supersample
    centre = big / 2.0 - 0.5  # skimage puts sub-pixel i's centre at coordinate i
    rows, cols = polygon(centre - rel[:, 1], centre + rel[:, 0], shape=(big, big))
    canvas = np.zeros((big, big), dtype=np.float32)
    canvas[rows, cols] = 1.0
    cover = canvas.reshape(size, supersample, size, supersample).mean(axis=(1, 3))
    if blur > 0:
        from scipy.ndimage import gaussian_filter

        cover = gaussian_filter(cover, blur, mode="constant")
    elif blur < 0:
        raise ValueError(f"blur must be >= 0, got {blur}")
    return (cover * 2.0 - 1.0).astype(np.float32)


def size_gamma(radii: np.ndarray, max_ratio: float | None) -> float:
    """Exponent of the drawn radius ``r ** gamma`` that brings the radii's max/min ratio down to ``max_ratio``."""
    if max_ratio is None:
        return 1.0
    if max_ratio <= 1.0:
        raise ValueError(f"max_size_ratio must be > 1 (or None for no cap), got {max_ratio}")
    ratio = float(np.max(radii) / np.min(radii))
    return 1.0 if ratio <= max_ratio else float(np.log(max_ratio) / np.log(ratio))


def pixel_size_at(r_eq_mm, scale: float, law: Mapping[str, float] | None = None) -> np.ndarray:
    """Pixel size (mm) at which particles of area-equivalent radius ``r_eq_mm`` are drawn in their class."""
    r = np.asarray(r_eq_mm, dtype=float)
    if not law or law["gamma"] >= 1.0:
        return np.full(r.shape, float(scale))
    return scale * (r / float(law["r_ref_mm"])) ** (1.0 - float(law["gamma"]))


def pixel_size_of(area_px, scale: float, law: Mapping[str, float] | None = None) -> np.ndarray:
    """Pixel size (mm) of silhouettes of ``area_px`` pixels drawn in a class with pixel size ``scale`` and ``law``.

    ``law`` is the class's ``{"gamma": g, "r_ref_mm": r}`` (see the module notes); without one, or with
    ``g = 1``, every image of the class has the pixel size ``scale``. Inverts the drawing (up to the error of the
    anti-aliased area) of :func:`pixel_size_at`: the drawn area-equivalent radius is
    ``rho = r / mm_per_px = (r_ref / scale) (r / r_ref) ** g``.
    """
    area_px = np.asarray(area_px, dtype=float)
    if not law or law["gamma"] >= 1.0:
        return np.full(area_px.shape, float(scale))
    g = float(law["gamma"])
    rho = np.sqrt(np.maximum(area_px, 1.0) / np.pi)
    return scale * (rho * scale / float(law["r_ref_mm"])) ** ((1.0 - g) / g)


def max_radius(contour_mm: np.ndarray) -> float:
    """Largest distance from the area centroid to an outline vertex."""
    xy = np.asarray(contour_mm, dtype=float)
    return float(np.sqrt(((xy - polygon_centroid(xy)) ** 2).sum(axis=1)).max())


@dataclass
class SilhouetteSet:
    """Rendered silhouettes with their labels.

    Attributes
    ----------
    images : (N, size, size) float32 in [-1, 1]
    labels : dict label name -> (N,) int codes into ``vocab[name]``
    vocab : dict label name -> list of the label's values (strings), sorted
    mm_per_px : (N,) pixel size of each image
    scale : dict size-class value -> pixel size of its largest particle (or ``{"*": s}`` when not scaled per class)
    size_law : dict size-class value -> ``{"gamma", "r_ref_mm"}`` for the classes drawn with a size-dependent
        pixel size (see :func:`pixel_size_of`)
    keys : per-image identifier (contour key or database uuid)
    """

    images: np.ndarray
    labels: dict[str, np.ndarray]
    vocab: dict[str, list[str]]
    mm_per_px: np.ndarray
    scale: dict[str, float]
    keys: list[str]
    scale_by: str | None = "size_class"
    meta: dict = field(default_factory=dict)
    size_law: dict[str, dict[str, float]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.images)

    @property
    def size(self) -> int:
        return int(self.images.shape[-1])

    def subset(self, idx: np.ndarray) -> SilhouetteSet:
        idx = np.asarray(idx)
        return SilhouetteSet(
            images=self.images[idx],
            labels={k: v[idx] for k, v in self.labels.items()},
            vocab=self.vocab,
            mm_per_px=self.mm_per_px[idx],
            scale=self.scale,
            keys=[self.keys[i] for i in idx],
            scale_by=self.scale_by,
            meta=self.meta,
            size_law=self.size_law,
        )

    def class_codes(self) -> np.ndarray:
        """One integer per image for the joint class of all labels (row-major over ``vocab``)."""
        code = np.zeros(len(self), dtype=np.int64)
        for name in self.vocab:
            code = code * len(self.vocab[name]) + self.labels[name]
        return code

    def n_joint(self) -> int:
        return int(np.prod([len(v) for v in self.vocab.values()])) if self.vocab else 1

    def joint_names(self) -> list[str]:
        """Readable name of each joint class code, e.g. ``"size_class=5.6-8,abrasion=after"``."""
        names = [""]
        for name, values in self.vocab.items():
            names = [f"{p},{name}={v}" if p else f"{name}={v}" for p in names for v in values]
        return names

    def decode_joint(self, code: int) -> dict[str, str]:
        out = {}
        for name in reversed(list(self.vocab)):
            n = len(self.vocab[name])
            out[name] = self.vocab[name][code % n]
            code //= n
        return dict(reversed(list(out.items())))

    def fingerprint(self) -> str:
        """SHA-256 of the images and labels: identifies the training data of a model."""
        h = hashlib.sha256(np.ascontiguousarray(self.images).tobytes())
        for k in sorted(self.labels):
            h.update(k.encode())
            h.update(np.ascontiguousarray(self.labels[k]).tobytes())
        h.update(json.dumps(self.vocab, sort_keys=True).encode())
        return h.hexdigest()


def build_silhouettes(
    contours: Sequence[np.ndarray],
    labels: Mapping[str, Sequence[str]],
    keys: Sequence[str] | None = None,
    size: int = 64,
    margin: float = 1.08,
    supersample: int = 4,
    scale_by: str | None = "size_class",
    scale: Mapping[str, float] | None = None,
    vocab: Mapping[str, Sequence[str]] | None = None,
    blur: float = 0.0,
    max_size_ratio: float | None = MAX_SIZE_RATIO,
    size_law: Mapping[str, Mapping[str, float]] | None = None,
) -> SilhouetteSet:
    """Render outlines with labels into a :class:`SilhouetteSet` (see the module notes).

    Parameters
    ----------
    contours : sequence of (K, 2) arrays in mm
    labels : label name -> one string per contour (e.g. ``{"size_class": [...], "abrasion": [...]}``)
    keys : identifiers, default ``"0", "1", ...``
    size, margin, supersample : canvas side, head-room factor of the largest particle, anti-aliasing factor
    scale_by : label whose classes get their own pixel size (``None``: one for all)
    scale : pixel sizes to reuse (e.g. a trained model's), instead of deriving them from these contours
    vocab : label values to reuse (a trained model's), instead of the sorted values found here
    blur : Gaussian blur of the rendered images, pixels (see :func:`render_silhouette`)
    max_size_ratio : cap of the drawn size range within a class (``None``: no cap, one pixel size per class)
    size_law : per-class size laws to reuse with ``scale`` (a trained model's; ``None`` with ``scale``: one pixel
        size per class)
    """
    n = len(contours)
    if n == 0:
        raise ValueError("no contours to render")
    for name, vals in labels.items():
        if len(vals) != n:
            raise ValueError(f"label {name!r} has {len(vals)} values for {n} contours")
    if scale_by is not None and scale_by not in labels:
        scale_by = None
    str_labels = {k: [str(v) for v in vals] for k, vals in labels.items()}
    vocab_out = {k: list(vocab[k]) if vocab and k in vocab else label_order(v) for k, v in str_labels.items()}
    codes = {}
    for k, vals in str_labels.items():
        lookup = {v: i for i, v in enumerate(vocab_out[k])}
        unknown = sorted(set(vals) - set(lookup))
        if unknown:
            raise ValueError(f"label {k!r} has values {unknown} outside the model's vocabulary {vocab_out[k]}")
        codes[k] = np.array([lookup[v] for v in vals], dtype=np.int64)
    group = np.array(str_labels[scale_by] if scale_by else ["*"] * n)
    from pavedem.shape.geometry import signed_area

    r_eq = np.array([np.sqrt(abs(signed_area(np.asarray(c, dtype=float))) / np.pi) for c in contours])
    if scale is None:
        r_max = np.array([max_radius(c) for c in contours])
        scale, size_law = {}, {}
        for g in sorted(set(group)):
            m = group == g
            law = {"gamma": size_gamma(r_eq[m], max_size_ratio), "r_ref_mm": float(r_eq[m].max())}
            if law["gamma"] < 1.0:
                size_law[g] = law
            # the pixel size of the class's largest particle that lets every one of them fit the canvas
            scale[g] = float(np.max(2.0 * r_max[m] * margin / size / pixel_size_at(r_eq[m], 1.0, law)))
    scale = {str(k): float(v) for k, v in scale.items()}
    laws: dict[str, dict[str, float]] = {
        str(k): {"gamma": float(v["gamma"]), "r_ref_mm": float(v["r_ref_mm"])} for k, v in (size_law or {}).items()
    }
    missing = sorted(set(group) - set(scale))
    if missing:
        raise ValueError(f"no pixel size for classes {missing}")
    mmpp = np.zeros(n)
    for g in set(group):
        mmpp[group == g] = pixel_size_at(r_eq[group == g], scale[g], laws.get(g))
    images = np.stack([render_silhouette(c, s, size, supersample, blur) for c, s in zip(contours, mmpp, strict=True)])
    return SilhouetteSet(
        images=images,
        labels=codes,
        vocab=vocab_out,
        mm_per_px=mmpp,
        scale=scale,
        keys=[str(k) for k in keys] if keys is not None else [str(i) for i in range(n)],
        scale_by=scale_by,
        meta={"blur": float(blur), "max_size_ratio": max_size_ratio},
        size_law=laws,
    )


def label_order(values: Sequence[str]) -> list[str]:
    """Distinct label values in a natural order: ``before`` then ``after``; size classes by their lower bound."""
    import re

    vals = set(values)
    if vals <= {"before", "after"}:
        return [v for v in ("before", "after") if v in vals]
    matches = {v: re.match(r"\s*([0-9]+(?:\.[0-9]*)?)", v) for v in vals}
    lead = {v: float(m.group(1)) for v, m in matches.items() if m is not None}
    if len(lead) == len(vals):
        return sorted(vals, key=lambda v: (lead[v], v))
    return sorted(vals)


def split_holdout(data: SilhouetteSet, share: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (train, holdout), the holdout stratified by joint class (at least one per class kept for training)."""
    if not 0.0 <= share < 1.0:
        raise ValueError(f"holdout share must be in [0, 1), got {share}")
    rng = np.random.default_rng(seed)
    codes = data.class_codes()
    train: list[int] = []
    hold: list[int] = []
    for c in np.unique(codes):
        idx = rng.permutation(np.flatnonzero(codes == c))
        k = int(round(share * len(idx)))
        k = min(k, len(idx) - 1)
        hold.extend(idx[:k])
        train.extend(idx[k:])
    return np.sort(np.array(train, dtype=np.int64)), np.sort(np.array(hold, dtype=np.int64))


# ----------------------------------------------------------------------------------------------------------------
# Reading outlines from the other stages


def load_analysis(analysis_dir: Path, label_names: Sequence[str] = DEFAULT_LABELS) -> tuple[list, dict, list]:
    """Outlines and labels from a ``pavedem images analyze`` folder (``particles.csv`` + ``contours.npz``).

    Returns ``(contours, labels, keys)``; rows without a label value are dropped.
    """
    import csv

    analysis_dir = Path(analysis_dir)
    table = analysis_dir / "particles.csv"
    npz = analysis_dir / "contours.npz"
    for p in (table, npz):
        if not p.is_file():
            raise FileNotFoundError(f"{p} not found: expected the output of `pavedem images analyze`")
    with open(table, newline="") as fh:
        rows = list(csv.DictReader(fh))
    store = np.load(npz)
    contours: list[np.ndarray] = []
    labels: dict[str, list[str]] = {k: [] for k in label_names}
    keys: list[str] = []
    for row in rows:
        if any(not row.get(k) for k in label_names):
            continue
        contours.append(np.asarray(store[row["contour_key"]], dtype=float))
        for k in label_names:
            labels[k].append(row[k])
        keys.append(row["contour_key"])
    if not contours:
        raise ValueError(f"{table}: no particle carries all of the labels {list(label_names)}")
    return contours, labels, keys


def load_database(db_path: Path, label_names: Sequence[str] = DEFAULT_LABELS) -> tuple[list, dict, list]:
    """Outlines and labels of the non-GAN particles (``real`` and ``generated``) of a pavedem database.

    Returns ``(contours, labels, keys)`` with the particle uuids as keys; GAN rows are never training data.
    """
    from pavedem.database import query

    rows = query(db_path, where={"source": ["real", "generated"]}, contours=True)
    contours: list[np.ndarray] = []
    labels: dict[str, list[str]] = {k: [] for k in label_names}
    keys: list[str] = []
    for row in rows:
        if any(not row.get(k) for k in label_names):
            continue
        contours.append(np.asarray(row["contour"], dtype=float))
        for k in label_names:
            labels[k].append(str(row[k]))
        keys.append(str(row["uuid"]))
    if not contours:
        raise ValueError(f"{db_path}: no real or generated particle carries all of the labels {list(label_names)}")
    return contours, labels, keys


def load_outlines(source: Path, label_names: Sequence[str] = DEFAULT_LABELS) -> tuple[list, dict, list]:
    """Outlines, labels and keys from a database file or an analysis folder (decided by what ``source`` is)."""
    source = Path(source)
    if source.is_dir():
        return load_analysis(source, label_names)
    if source.is_file():
        return load_database(source, label_names)
    raise FileNotFoundError(f"{source}: neither a pavedem database file nor an analysis folder")


def training_set(
    source: Path,
    label_names: Sequence[str] = DEFAULT_LABELS,
    size: int = 64,
    holdout: float = 0.25,
    seed: int = 0,
    blur: float = 0.0,
    max_size_ratio: float | None = MAX_SIZE_RATIO,
) -> tuple[SilhouetteSet, np.ndarray, np.ndarray]:
    """All silhouettes of ``source`` with the stratified (train, holdout) split; the split is kept in ``meta``."""
    contours, labels, keys = load_outlines(source, label_names)
    data = build_silhouettes(contours, labels, keys, size=size, blur=blur, max_size_ratio=max_size_ratio)
    train, hold = split_holdout(data, holdout, seed)
    data.meta = {
        **data.meta,
        "training_data": str(source),
        "holdout_share": holdout,
        "split_seed": seed,
        "holdout_keys": [data.keys[i] for i in hold],
    }
    return data, train, hold


def model_set(
    source: Path, meta: dict, vocab: Mapping[str, Sequence[str]] | None
) -> tuple[SilhouetteSet, np.ndarray, np.ndarray]:
    """The real silhouettes of ``source`` drawn as a trained model saw them (its pixel sizes, vocabulary, split)."""
    names = list(vocab) if vocab else list(DEFAULT_LABELS)
    contours, labels, keys = load_outlines(source, names)
    data = build_silhouettes(contours, labels, keys, size=int(meta["size"]), scale_by=meta["scale_by"],
                             scale=meta["scale"], vocab=meta["vocab"], blur=float(meta["blur"]),
                             size_law=meta["size_law"])  # fmt: skip
    held = set(meta.get("holdout_keys", []))
    hold = np.array([i for i, k in enumerate(data.keys) if k in held], dtype=np.int64)
    train = np.array([i for i, k in enumerate(data.keys) if k not in held], dtype=np.int64)
    return data, train, hold
