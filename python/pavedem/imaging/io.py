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

A folder's own analysis outputs are never inputs: when a folder holds the ``manifest.json`` of a
``pavedem images analyze`` run, the files it lists (``summary.png``, the tables) are not images nor scale
tables of that folder (see :data:`ANALYSIS_OUTPUTS`).

Pixel limit
-----------
Every reader checks the image's width x height against :func:`max_image_pixels` from the file's header,
before the pixels are allocated (the compiled PNG reader too), and refuses a larger image with an
:class:`ImageReadError`. The default, :data:`DEFAULT_MAX_IMAGE_PIXELS` (100 million pixels), is changed
with :func:`set_max_image_pixels`, the environment variable ``PAVEDEM_MAX_IMAGE_PIXELS`` or
``pavedem images analyze --max-pixels``. The decoded array is also limited to
:data:`MAX_BYTES_PER_PIXEL` bytes per allowed pixel, so one image takes at most
``limit x (8 + 4)`` bytes once read (raw array and its float32 grey version), 1.2 GB at the default.
"""

from __future__ import annotations

import csv
import hashlib
import io as _io
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pavedem import _core
from pavedem.errors import BadInputError

__all__ = [
    "IMAGE_SUFFIXES", "ImageReadError", "read_image", "list_images", "read_scale_table", "read_labels", "load_labels",
    "Labels",
    "max_image_pixels", "set_max_image_pixels", "DEFAULT_MAX_IMAGE_PIXELS", "ANALYSIS_OUTPUTS",
]  # fmt: skip

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff")
MASK_SUFFIX = "_mask"
#: Files and folders ``pavedem images analyze`` writes into its output folder.
ANALYSIS_OUTPUTS = ("particles.csv", "particles.parquet", "contours.npz", "summary.png", "overlays", "manifest.json")
#: Name of the analysis manifest when the analysis goes into a folder that holds another run's manifest.json
#: (``pavedem images analyze DIR --out DIR`` on a generated sample set).
ANALYSIS_MANIFEST_IN_PLACE = "analysis_manifest.json"
#: Default pixel-count limit of every image reader (width x height).
DEFAULT_MAX_IMAGE_PIXELS = 100_000_000
#: Largest decoded size allowed per pixel of the limit (16-bit RGBA), bytes.
MAX_BYTES_PER_PIXEL = 8
_max_pixels: int | None = None
#: Formats Pillow may open (by content, whatever the suffix); nothing that runs external programs.
_PIL_FORMATS = ("PNG", "JPEG", "MPO", "TIFF", "BMP", "GIF", "WEBP")


def max_image_pixels() -> int:
    """The pixel-count limit in force: :func:`set_max_image_pixels`, else ``PAVEDEM_MAX_IMAGE_PIXELS``,
    else :data:`DEFAULT_MAX_IMAGE_PIXELS`."""
    import os

    if _max_pixels is not None:
        return _max_pixels
    env = os.environ.get("PAVEDEM_MAX_IMAGE_PIXELS")
    if env:
        try:
            value = int(env)
        except ValueError:
            raise ImageReadError(
                f"PAVEDEM_MAX_IMAGE_PIXELS must be a whole number of pixels > 0; got {env!r}"
            ) from None
        if value > 0:
            return value
        raise ImageReadError(f"PAVEDEM_MAX_IMAGE_PIXELS must be > 0; got {env!r}")
    return DEFAULT_MAX_IMAGE_PIXELS


def set_max_image_pixels(n: int | None) -> None:
    """Set the pixel-count limit of every reader (None: back to the environment / default)."""
    global _max_pixels
    if n is not None and (isinstance(n, bool) or int(n) != n or n <= 0):
        raise ImageReadError(f"the pixel limit must be a whole number > 0; got {n!r}")
    _max_pixels = None if n is None else int(n)


def _check_pixels(path: Path, width: int, height: int, bytes_needed: int | None = None) -> None:
    limit = max_image_pixels()
    n = int(width) * int(height)
    if n > limit or (bytes_needed is not None and bytes_needed > MAX_BYTES_PER_PIXEL * limit):
        raise ImageReadError(
            f"{path}: image of {width} x {height} = {n} pixels is over the limit of {limit} pixels; if it is "
            "genuine, raise the limit (--max-pixels N or PAVEDEM_MAX_IMAGE_PIXELS), else the file is damaged"
        )


class ImageReadError(BadInputError):
    """An image file that cannot be used (empty, corrupt, wrong dimensionality, over the pixel limit)."""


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
                page = tf.pages.first
                shape = tuple(int(v) for v in page.shape)
                nbytes = int(np.prod(shape, dtype=np.float64) * np.dtype(page.dtype).itemsize) if page.dtype else None
                _check_pixels(path, int(page.imagewidth), int(page.imagelength), nbytes)
                arr = tf.asarray()
        else:
            decoded = _decode_png(data, path)
            if decoded is not None:
                arr = decoded
            else:  # not a PNG the compiled reader takes: Pillow reads it, or says why not
                from PIL import Image

                with Image.open(_io.BytesIO(data), formats=_PIL_FORMATS) as im:
                    _check_pixels(path, im.size[0], im.size[1])  # from the header, before the pixels are read
                    if getattr(im, "n_frames", 1) > 1:
                        raise ImageReadError(f"{path}: animated/multi-frame image; pass one frame")
                    pixels = im.convert("RGB") if im.mode in ("P", "PA", "LA", "CMYK", "YCbCr") else im
                    arr = np.asarray(pixels)
    except ImageReadError:
        raise
    except Exception as exc:  # PIL/tifffile raise many types for corrupt data
        raise ImageReadError(f"{path}: cannot read image ({type(exc).__name__}: {exc})") from None
    if arr.size == 0:
        raise ImageReadError(f"{path}: cannot read image (no pixel data)")
    return arr


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _decode_png(data: bytes, path: Path | str = "image") -> np.ndarray | None:
    """A PNG decoded by the compiled reader (``pavedem._core.decode_png``, the ``png`` crate; 2.5x faster than
    Pillow on the sample set), for the layouts whose array Pillow gives unchanged (8/16-bit grey, 8-bit RGB
    and RGBA). None for anything else, corrupt data included, which Pillow then reads or reports. A header
    over the pixel limit raises :class:`ImageReadError` (checked in the compiled reader before allocating)."""
    if not data.startswith(_PNG_SIGNATURE):
        return None
    limit = max_image_pixels()
    try:
        return _core.decode_png(data, limit)
    except ValueError as exc:
        if str(exc).startswith("pixel limit: "):
            raise ImageReadError(
                f"{path}: {str(exc)[len('pixel limit: ') :]}; if the image is genuine, raise the limit "
                "(--max-pixels N or PAVEDEM_MAX_IMAGE_PIXELS), else the file is damaged"
            ) from None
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


def _manifest(path: Path) -> dict | None:
    import json

    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    return doc if isinstance(doc, dict) and "pavedem_version" in doc else None


def is_analysis_manifest(path: Path) -> bool:
    """True for the manifest of a ``pavedem images analyze`` run (or of the demo's image stage)."""
    doc = _manifest(Path(path))
    return doc is not None and "images" in str(doc.get("command", "")) and "outputs" in doc


def own_outputs(folder: Path) -> set[str]:
    """Names of the files in ``folder`` that a ``pavedem images analyze`` run wrote there (from its manifest,
    ``manifest.json`` or, beside another run's manifest, ``analysis_manifest.json``)."""
    names: set[str] = set()
    for name in ("manifest.json", ANALYSIS_MANIFEST_IN_PLACE):
        doc = _manifest(Path(folder) / name)
        if doc is None:
            continue
        names.add(name)
        if is_analysis_manifest(Path(folder) / name):
            names |= set(ANALYSIS_OUTPUTS) - {"manifest.json"}
            outputs = doc.get("outputs")
            if isinstance(outputs, dict):
                names |= {Path(str(v)).name for v in outputs.values()}
    return names


def list_images(path: Path) -> list[Path]:
    """Image files at ``path``: the file itself, or the images of a folder (sorted, not recursive, masks and
    the folder's own analysis outputs excluded, see the module notes)."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such file or folder")
    own = own_outputs(path)
    return sorted(
        p for p in path.iterdir()
        if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not is_mask_file(p) and p.name not in own
        and not p.name.startswith(".")
    )  # fmt: skip


def _rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return [{(k or "").strip(): (v or "").strip() for k, v in r.items()} for r in csv.DictReader(fh)]


def read_scale_table(folder: Path) -> dict[str, float]:
    """Pixel sizes (mm/px) by image file name and by stem, from the CSV files in ``folder``."""
    scales: dict[str, float] = {}
    own = own_outputs(folder) | {"particles.csv"}  # an analysis table is an output, never a scale table
    for csv_path in sorted(Path(folder).glob("*.csv")):
        if csv_path.name in own:
            continue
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


@dataclass
class Labels:
    """The rows of a folder's ``labels.csv`` grouped by image file name, and what was read.

    ``path`` and ``sha256`` are those of the bytes the rows were parsed from (None when there is no file);
    ``rows`` counts its rows (those without an image name included).
    """

    by_image: dict[str, list[dict]] = field(default_factory=dict)
    path: Path | None = None
    sha256: str | None = None
    rows: int = 0

    def get(self, image: str, default: list[dict] | None = None) -> list[dict] | None:
        return self.by_image.get(image, default)


def load_labels(folder: Path) -> Labels:
    """``folder/labels.csv``, read once: its rows by image and the file's SHA-256 (empty when absent)."""
    p = Path(folder) / "labels.csv"
    if not p.is_file():
        return Labels()
    data = p.read_bytes()
    text = data.decode("utf-8")
    rows = [
        {(k or "").strip(): (v or "").strip() for k, v in r.items()}
        for r in csv.DictReader(_io.StringIO(text, newline=""))
    ]
    out: dict[str, list[dict]] = {}
    for r in rows:
        if r.get("image"):
            out.setdefault(r["image"], []).append(r)
    return Labels(out, p, hashlib.sha256(data).hexdigest(), len(rows))


def read_labels(folder: Path) -> dict[str, list[dict]]:
    """Rows of ``folder/labels.csv`` grouped by image file name (empty when the file is absent)."""
    return load_labels(folder).by_image
