"""Run manifests: every run writes ``manifest.json`` so a result can be traced back to what produced it.

The manifest holds the code version, the versions of the numerical libraries (:func:`library_versions`), the
seed, the configuration and its hash (:func:`config_hash`), and the timings of the run's stages
(:class:`Timings`). It is written atomically (:mod:`pavedem.atomic`).
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pavedem import __version__
from pavedem.atomic import atomic_write_text


def config_hash(config: Mapping[str, Any]) -> str:
    """SHA-256 of a configuration, independent of key order.

    Parameters
    ----------
    config : mapping
        JSON-serialisable configuration (paths and numbers are converted with ``str``).

    Returns
    -------
    str
        Hex digest of the canonical JSON form.
    """
    canonical = json.dumps(config, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


#: The libraries whose versions a manifest records (those that shape a result's numbers).
LIBRARIES = ("numpy", "scipy", "scikit-image", "shapely", "torch")


def library_versions(names: tuple[str, ...] = LIBRARIES) -> dict[str, str | None]:
    """Installed version of each distribution in ``names`` (None where it is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


class Timings:
    """Named wall-clock timers for a manifest: ``with timings("segment"): ...``."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start


def write_manifest(
    out_dir: Path,
    command: str,
    seed: int | None,
    config: Mapping[str, Any],
    timings: Mapping[str, float] | Timings | None = None,
    extra: Mapping[str, Any] | None = None,
    name: str = "manifest.json",
) -> Path:
    """Write ``out_dir/manifest.json`` describing one run.

    Parameters
    ----------
    out_dir : Path
        Folder of the run's results.
    command : str
        What was run (e.g. ``"pavedem images analyze"``).
    seed : int or None
        Seed of every random choice of the run.
    config : mapping
        The run's full configuration; its hash identifies it.
    timings : mapping or Timings, optional
        Seconds per named stage.
    extra : mapping, optional
        Further JSON-serialisable facts (counts, figures).

    Returns
    -------
    Path
        The manifest file.
    """
    if isinstance(timings, Timings):
        timings = timings.seconds
    manifest = {
        "pavedem_version": __version__,
        "command": command,
        "seed": seed,
        "config": dict(config),
        "config_sha256": config_hash(config),
        "timings_s": dict(timings or {}),
        "python": sys.version.split()[0],
        "libraries": library_versions(),
        "platform": platform.platform(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    if extra:
        manifest.update(extra)
    path = Path(out_dir) / name
    atomic_write_text(path, json.dumps(manifest, indent=2, default=str) + "\n")
    return path
