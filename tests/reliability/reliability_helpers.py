"""File helpers of the bad-input suite (a module of its own: conftest modules of several test folders share
the name ``conftest``, so tests import these from here)."""

from __future__ import annotations

import hashlib
import io
import struct
import zlib
from pathlib import Path

import numpy as np


# --------------------------------------------------------------------------------------------------
# file helpers
# --------------------------------------------------------------------------------------------------
def tree_digest(root: Path) -> str:
    """SHA-256 over every path (relative), kind and file content below ``root`` (empty for a missing root)."""
    root = Path(root)
    h = hashlib.sha256()
    if not root.exists():
        return "missing"
    if root.is_file():
        return hashlib.sha256(root.read_bytes()).hexdigest()
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_dir():
            h.update(f"D {rel}\n".encode())
        else:
            h.update(f"F {rel} ".encode() + hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()


def png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png_with_header(width: int, height: int, colour: int = 0, depth: int = 8, idat: bytes = b"\x00" * 16) -> bytes:
    """A PNG whose IHDR claims ``width x height`` but whose data is a few bytes (a decompression bomb header)."""
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr) + png_chunk(b"IDAT", zlib.compress(idat))
            + png_chunk(b"IEND", b""))  # fmt: skip


def png_bytes(arr: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="PNG")
    return buf.getvalue()


def disc_image(size: int = 96, r: float = 20.0) -> np.ndarray:
    """A dark disc on a light background, 8-bit grey."""
    yy, xx = np.mgrid[:size, :size]
    img = np.full((size, size), 230, np.uint8)
    img[(xx - size / 2) ** 2 + (yy - size / 2) ** 2 < r * r] = 30
    return img
