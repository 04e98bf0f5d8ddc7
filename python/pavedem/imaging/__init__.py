"""pavedem.imaging: aggregate images -> particle contours (mm) and shape indices.

Main entry points (imported lazily so ``pavedem --help`` stays fast):

* :func:`analyze_path` -- an image file or folder -> :class:`AnalysisResult`
* :func:`analyze_array` -- one 2D array (photograph, backlit scan, binary silhouette) -> AnalysisResult
* :func:`run_analysis` -- analyze_path plus every output file of ``pavedem images analyze``
* :func:`generate_samples` -- the labelled generated sample set (``pavedem samples generate``)

See :mod:`pavedem.imaging.analyze` for the output contract and ``docs/imaging.md`` for the conventions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pavedem._lazy import attach

if TYPE_CHECKING:  # the lazy names for type checkers (``X as X`` marks a re-export)
    from pavedem.imaging.analyze import AnalysisResult as AnalysisResult
    from pavedem.imaging.analyze import analyze_array as analyze_array
    from pavedem.imaging.analyze import analyze_path as analyze_path
    from pavedem.imaging.analyze import mask_agreement as mask_agreement
    from pavedem.imaging.analyze import run_analysis as run_analysis
    from pavedem.imaging.analyze import write_outputs as write_outputs
    from pavedem.imaging.segment import SegmentConfig as SegmentConfig
    from pavedem.imaging.synthetic import generate_samples as generate_samples

#: Public name -> the submodule that defines it (imported on first use).
_API = {
    "AnalysisResult": "analyze",
    "analyze_array": "analyze",
    "analyze_path": "analyze",
    "run_analysis": "analyze",
    "write_outputs": "analyze",
    "mask_agreement": "analyze",
    "SegmentConfig": "segment",
    "generate_samples": "synthetic",
}

__all__ = sorted(_API)


__getattr__, __dir__ = attach(__name__, _API, __all__)
