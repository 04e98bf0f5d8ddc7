"""PNG figures as ``data:`` URIs for a self-contained page.

A figure is read, checked to be a PNG that decodes, and embedded as ``data:image/png;base64,...``. Large
images (overlays of whole sample photographs are 1-2 MB each) are scaled down to the width they are shown at
and, when still large, reduced to a 256-colour palette, so that a page with dozens of figures stays a few MB.
Smaller files are embedded byte for byte.
"""

from __future__ import annotations

import base64
import io
from dataclasses import dataclass
from pathlib import Path

__all__ = ["EmbeddedImage", "embed_png", "PNG_SIGNATURE"]

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: Files at most this size [bytes] and width are embedded unchanged.
KEEP_BYTES = 350_000


@dataclass(frozen=True)
class EmbeddedImage:
    """A PNG ready for an ``<img src=...>``.

    Attributes
    ----------
    uri : str
        ``data:image/png;base64,...``.
    width, height : int
        Pixel size of the embedded image.
    original_width, original_height : int
        Pixel size of the file on disk.
    nbytes : int
        Size of the embedded PNG [bytes].
    """

    uri: str
    width: int
    height: int
    original_width: int
    original_height: int
    nbytes: int


def embed_png(path: Path, max_width: int = 1600) -> tuple[EmbeddedImage | None, str | None]:
    """Read ``path`` as a PNG for embedding; returns ``(image, None)`` or ``(None, why not)``.

    Parameters
    ----------
    path : Path
        A PNG file.
    max_width : int
        Widest image embedded [px]; wider ones are scaled down (aspect kept).

    Returns
    -------
    (EmbeddedImage or None, str or None)
        The image, or the reason it cannot be shown (unreadable, not a PNG, does not decode).
    """
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        return None, f"unreadable ({exc.strerror or exc})"
    if not data.startswith(PNG_SIGNATURE):
        return None, "not a PNG file"
    try:
        with Image.open(io.BytesIO(data)) as im:
            im.load()  # decodes every pixel: a truncated file fails here
            w0, h0 = im.size
            if w0 <= 0 or h0 <= 0:
                return None, "empty image"
            if len(data) <= KEEP_BYTES and w0 <= max_width:
                return _image(data, w0, h0, w0, h0), None
            out = im
            if w0 > max_width:
                h = max(1, round(h0 * max_width / w0))
                out = _rgb(im).resize((max_width, h), Image.Resampling.LANCZOS)
            buf = io.BytesIO()
            out.save(buf, format="PNG", optimize=True)
            if buf.tell() > KEEP_BYTES and out.mode not in ("P", "L", "1"):
                buf = io.BytesIO()
                _rgb(out).quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
                    buf, format="PNG", optimize=True
                )
            small = buf.getvalue()
            if len(small) >= len(data) and w0 <= max_width:
                small = data
            with Image.open(io.BytesIO(small)) as check:
                w, h = check.size
            return _image(small, w, h, w0, h0), None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        return None, f"does not decode as a PNG ({exc})"


def _rgb(im):
    if im.mode in ("RGB", "RGBA", "L"):
        return im
    return im.convert("RGBA" if "A" in im.getbands() or im.mode == "P" else "RGB")


def _image(data: bytes, w: int, h: int, w0: int, h0: int) -> EmbeddedImage:
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    return EmbeddedImage(uri=uri, width=w, height=h, original_width=w0, original_height=h0, nbytes=len(data))
