"""pavedem.imaging: aggregate images -> particle contours (mm) and shape indices.

Main entry points (imported lazily so ``pavedem --help`` stays fast):

* :func:`analyze_path` -- an image file or folder -> :class:`AnalysisResult`
* :func:`analyze_array` -- one 2D array (photograph, backlit scan, binary silhouette) -> AnalysisResult
* :func:`run_analysis` -- analyze_path plus every output file of ``pavedem images analyze``
* :func:`generate_samples` -- the labelled generated sample set (``pavedem samples generate``)

See :mod:`pavedem.imaging.analyze` for the output contract and ``docs/imaging.md`` for the conventions.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "AnalysisResult": "pavedem.imaging.analyze",
    "analyze_array": "pavedem.imaging.analyze",
    "analyze_path": "pavedem.imaging.analyze",
    "run_analysis": "pavedem.imaging.analyze",
    "write_outputs": "pavedem.imaging.analyze",
    "mask_agreement": "pavedem.imaging.analyze",
    "SegmentConfig": "pavedem.imaging.segment",
    "generate_samples": "pavedem.imaging.synthetic",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'pavedem.imaging' has no attribute {name!r}")
