"""Reading aggregate images, their pixel size and their labels.

Images: PNG, JPEG, TIFF (8 or 16 bit, grey or RGB/RGBA) are read as a 2D float32 grey image in [0, 1].

Side-car CSV files (in the image folder)
----------------------------------------
``labels.csv`` (written by ``pavedem samples generate``; any user may write one) -- columns:

* ``image`` (file name, required), ``mm_per_px`` (pixel size of that image, mm),
* ``x_px, y_px`` (optional): a point inside one particle (column, row in pixels, origin at the centre of
  the top-left pixel). Rows with a point label the particle that covers it; rows without label every
  particle of the image,
* any of ``source, mineral, size_class, abrasion`` (labels copied to the analysis table), and
  ``true_outline_key`` (key into ``true_outlines.npz`` beside it: the exact outline, same convention as
  ``contours.npz`` plus the ``centroid_x_mm, centroid_y_mm`` columns of the row).

A pixel size can also come from any other ``*.csv`` beside the images with columns ``image`` or ``name``
(file name with or without extension) and ``mm_per_px`` or ``resolution`` (mm/px), such as ImageGrains'
``*_resolutions.csv``.
"""

from __future__ import annotations

import csv
import hashlib
import warnings
from pathlib import Path

import numpy as np

from pavedem import _core

__all__ = ["IMAGE_SUFFIXES", "ImageReadError", "read_image", "list_images", "read_scale_table", "read_labels"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff")
MASK_SUFFIX = "_mask"


class ImageReadError(ValueError):
    """An image file that cannot be used (empty, corrupt, wrong dimensionality)."""


def to_grey(arr: np.ndarray, name: str = "image") -> np.ndarray:
    """Convert an image array (H, W), (H, W, 3) or (H, W, 4) of any numeric type to float32 grey in [0, 1].

    Integer images are scaled by their type's range (8 bit by 255, 16 bit by 65535); float images are
    taken as they are when in [0, 1], else rescaled to their own min-max. Colour uses ITU-R BT.601 luma.
    """
    a = np.asarray(arr)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        a = a[..., :3]
        rgb = True
    elif a.ndim == 2:
        rgb = False
    else:
        raise ImageReadError(
            f"{name}: expected a 2D grey or RGB(A) image, got array of shape {a.shape} "
            "(a 3D stack or multi-page file is not supported; pass one slice)"
        )
    if a.size == 0 or min(a.shape[:2]) < 3:
        raise ImageReadError(f"{name}: image too small ({a.shape[:2]})")
    if a.dtype == bool:
        g = a.astype(np.float32)
    elif np.issubdtype(a.dtype, np.integer):
        info = np.iinfo(a.dtype)
        scale = np.float32(1.0 / (info.max - info.min))
        if info.min:
            g = a.astype(np.float32)
            g -= np.float32(info.min)
            g *= scale
        elif a.dtype in (np.uint8, np.uint16) and not rgb and a.flags.c_contiguous:  # compiled, the same rounding
            g = _core.scale_to_f32(a, scale)
        else:  # one pass: cast and scale (same float32 rounding as astype, then *=)
            g = np.multiply(a, scale, dtype=np.float32)
    elif np.issubdtype(a.dtype, np.floating):
        g = a.astype(np.float32)
        if not np.all(np.isfinite(g)):
            raise ImageReadError(f"{name}: image holds NaN or infinite values")
        lo, hi = g.min(), g.max()
        if lo < 0 or hi > 1:
            g = (g - lo) / (hi - lo) if hi > lo else np.zeros_like(g)
    else:
        raise ImageReadError(f"{name}: unsupported pixel type {a.dtype}")
    if rgb:
        g = g @ np.array([0.299, 0.587, 0.114], np.float32)
    return g


def read_raw(path: Path) -> np.ndarray:
    """Read an image file into its native array (no conversion). Raises ImageReadError on any failure."""
    return decode_raw(_file_bytes(path), path)


def read_raw_sha256(path: Path) -> tuple[np.ndarray, str]:
    """:func:`read_raw` and the file's SHA-256, from one read of the file."""
    data = _file_bytes(path)
    return decode_raw(data, path), hashlib.sha256(data).hexdigest()


def _file_bytes(path: Path) -> bytes:
    path = Path(path)
    if not path.is_file():
        raise ImageReadError(f"{path}: no such file")
    data = path.read_bytes()
    if not data:
        raise ImageReadError(f"{path}: file is empty")
    return data


def decode_raw(data: bytes, path: Path) -> np.ndarray:
    """Decode the bytes of an image file (format from ``path``'s suffix) into its native array."""
    import io as _io

    path = Path(path)
    suffix = path.suffix.lower()
    try:
        if suffix in (".tif", ".tiff"):
            import tifffile

            with tifffile.TiffFile(_io.BytesIO(data)) as tf:
                if len(tf.pages) > 1:
                    raise ImageReadError(f"{path}: multi-page TIFF ({len(tf.pages)} pages); pass one slice")
                arr = tf.asarray()
        else:
            arr = _decode_png(data)
            if arr is None:  # not a PNG the compiled reader takes: Pillow reads it, or says why not
                from PIL import Image

                with Image.open(_io.BytesIO(data)) as im:
                    if getattr(im, "n_frames", 1) > 1:
                        raise ImageReadError(f"{path}: animated/multi-frame image; pass one frame")
                    if im.mode in ("P", "PA", "LA", "CMYK", "YCbCr"):
                        im = im.convert("RGB")
                    arr = np.asarray(im)
    except ImageReadError:
        raise
    except Exception as exc:  # PIL/tifffile raise many types for corrupt data
        raise ImageReadError(f"{path}: cannot read image ({type(exc).__name__}: {exc})") from None
    if arr.size == 0:
        raise ImageReadError(f"{path}: cannot read image (no pixel data)")
    return arr


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _decode_png(data: bytes) -> np.ndarray | None:
    """A PNG decoded by the compiled reader (``pavedem._core.decode_png``, the ``png`` crate; 2.5x faster than
    Pillow on the sample set), for the layouts whose array Pillow gives unchanged (8/16-bit grey, 8-bit RGB
    and RGBA). None for anything else, corrupt data included, which Pillow then reads or reports."""
    if not data.startswith(_PNG_SIGNATURE):
        return None
    try:
        return _core.decode_png(data)
    except ValueError:
        return None


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_image(path: Path) -> tuple[np.ndarray, str]:
    """Read one image file as float32 grey in [0, 1] and return it with the file's SHA-256."""
    path = Path(path)
    raw, sha = read_raw_sha256(path)
    return to_grey(raw, name=str(path)), sha


def is_mask_file(path: Path) -> bool:
    """True for ``<stem>_mask.<ext>`` files: instance-label masks beside photographs (ImageGrains layout)."""
    return Path(path).stem.endswith(MASK_SUFFIX)


def mask_for(image_path: Path) -> Path | None:
    """The instance mask ``<stem>_mask.tif|tiff|png`` beside an image, if any."""
    p = Path(image_path)
    for ext in (".tif", ".tiff", ".png"):
        q = p.with_name(p.stem + MASK_SUFFIX + ext)
        if q.is_file():
            return q
    return None


def read_mask(path: Path) -> np.ndarray:
    """Read an instance-label mask (0 = background, k > 0 = particle k) as int64 (H, W)."""
    m = read_raw(path)
    if m.ndim != 2:
        raise ImageReadError(f"{path}: an instance mask must be 2D, got shape {m.shape}")
    if not np.issubdtype(m.dtype, np.integer) and m.dtype != bool:
        if not np.all(np.equal(np.mod(m, 1), 0)):
            raise ImageReadError(f"{path}: an instance mask must hold integer labels")
    return m.astype(np.int64)


def list_images(path: Path) -> list[Path]:
    """Image files at ``path``: the file itself, or the images of a folder (sorted, not recursive, masks excluded)."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such file or folder")
    return sorted(
        p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not is_mask_file(p)
    )


def _rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return [{(k or "").strip(): (v or "").strip() for k, v in r.items()} for r in csv.DictReader(fh)]


def read_scale_table(folder: Path) -> dict[str, float]:
    """Pixel sizes (mm/px) by image file name and by stem, from the CSV files in ``folder``."""
    scales: dict[str, float] = {}
    for csv_path in sorted(Path(folder).glob("*.csv")):
        try:
            rows = _rows(csv_path)
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            warnings.warn(f"{csv_path}: unreadable CSV skipped ({exc})", stacklevel=2)
            continue
        for r in rows:
            name = r.get("image") or r.get("name")
            val = r.get("mm_per_px") or r.get("resolution")
            if not name or not val:
                continue
            try:
                s = float(val)
            except ValueError:
                continue
            scales.setdefault(name, s)
            scales.setdefault(Path(name).stem, s)
    return scales


def read_labels(folder: Path) -> dict[str, list[dict]]:
    """Rows of ``folder/labels.csv`` grouped by image file name (empty when the file is absent)."""
    p = Path(folder) / "labels.csv"
    if not p.is_file():
        return {}
    out: dict[str, list[dict]] = {}
    for r in _rows(p):
        if r.get("image"):
            out.setdefault(r["image"], []).append(r)
    return out
