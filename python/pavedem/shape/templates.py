"""DEM clump templates from particle outlines: frame, packing, mass properties, sizes and fidelity together.

A *clump template* is a rigid set of overlapping discs ("pebbles", rows ``x, y, r``) that approximates a
particle outline, stored in the outline's **centroid frame along its principal axes**. The pebbles only
define the contact surface; mass, centroid and polar inertia always come from the outline polygon
(:func:`pavedem.shape.geometry.polygon_mass_properties`, the 2D equivalent of PFC's ``surfcalculate``), never
from the overlapping pebbles.

Units: whatever length unit the outline is in (the imaging stage writes millimetres), so areas are in
that unit squared and polar inertia *per unit density and unit thickness* in that unit to the fourth
power. :func:`scale_template` rescales; :mod:`pavedem.database` converts to SI (metres) where scenarios
draw templates.

The packing methods are in :mod:`pavedem.shape.packing`, the fidelity report in :mod:`pavedem.shape.fidelity`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from pavedem.shape.fidelity import clump_fidelity
from pavedem.shape.geometry import principal_frame, signed_area, validate_outline
from pavedem.shape.indices import feret
from pavedem.shape.packing import BUBBLE_PACK_DEFAULTS, EDT_PACK_DEFAULTS, bubble_pack, edt_pack

__all__ = [
    "METHODS",
    "SIZE_DEFINITIONS",
    "ClumpTemplate",
    "TemplateMethod",
    "feret_diameters",
    "make_template",
    "scale_template",
    "template_size",
]

#: Size definitions of :func:`template_size`.
SIZE_DEFINITIONS = ("circumscribed", "equivalent", "feret_min", "feret_max")


def feret_diameters(outline: Any) -> tuple[float, float]:
    """Minimum and maximum Feret (caliper) diameters of an outline, from its convex hull.

    Returns
    -------
    (float, float)
        ``(feret_min, feret_max)`` in the outline's units (:func:`pavedem.shape.indices.feret`).
    """
    f = feret(validate_outline(outline))
    return f["feret_min"], f["feret_max"]


def template_size(outline: Any, definition: str = "circumscribed") -> float:
    """The size of an outline under a named definition, used to scale templates to a gradation.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
    definition : {"circumscribed", "equivalent", "feret_min", "feret_max"}
        ``circumscribed``: diameter of the smallest enclosing circle (the paper's "diameter of the
        external sphere", section 3.3, the default); ``equivalent``: diameter of the circle of equal
        area; ``feret_min`` / ``feret_max``: minimum / maximum caliper width (``feret_min`` is the 2D
        analogue of the sieve size: the narrowest slot the outline passes).

    Returns
    -------
    float
        Size in the outline's units.
    """
    if definition not in SIZE_DEFINITIONS:
        raise ValueError(f"size definition must be one of {SIZE_DEFINITIONS}; got {definition!r}")
    return _size(validate_outline(outline), definition)


def _size(pts: np.ndarray, definition: str) -> float:
    """:func:`template_size` of a validated outline."""
    if definition == "circumscribed":
        import shapely

        return 2.0 * float(shapely.minimum_bounding_radius(shapely.Polygon(pts)))
    if definition == "equivalent":
        return float(np.sqrt(4.0 * signed_area(pts) / np.pi))
    f = feret(pts)
    return f["feret_min"] if definition == "feret_min" else f["feret_max"]


@dataclass
class ClumpTemplate:
    """A clump template in its outline's centroid frame, principal axes along x and y.

    Attributes
    ----------
    method : str
        ``"bubblepack"`` or ``"edt"``.
    params : dict
        Every packing parameter used (defaults filled in).
    pebbles : ndarray, shape (P, 3)
        ``x, y, r`` (L), local frame.
    outline : ndarray, shape (K, 2)
        The outline in the local frame (L).
    area : float
        Outline area (L^2) = mass per unit density and thickness.
    polar_inertia : float
        Outline polar moment about the centroid per unit density and thickness (L^4).
    centroid : ndarray, shape (2,)
        The centroid in the original (image) frame (L).
    angle : float
        Rotation (rad) from the local to the original frame: ``p = centroid + R(angle) @ local``.
    sizes : dict
        ``circumscribed``, ``equivalent``, ``feret_min``, ``feret_max`` diameters (L).
    fidelity : dict
        :func:`~pavedem.shape.fidelity.clump_fidelity` of the pebbles against the outline.
    """

    method: str
    params: dict[str, Any]
    pebbles: np.ndarray
    outline: np.ndarray
    area: float
    polar_inertia: float
    centroid: np.ndarray
    angle: float
    sizes: dict[str, float] = field(default_factory=dict)
    fidelity: dict[str, float] = field(default_factory=dict)


#: A packing method's name (a key of :data:`METHODS`).
TemplateMethod = Literal["bubblepack", "edt"]

#: Packing methods of :func:`make_template`: name -> (packing function, its default parameters).
METHODS: dict[str, tuple[Callable[..., np.ndarray], dict[str, Any]]] = {
    "bubblepack": (bubble_pack, BUBBLE_PACK_DEFAULTS),
    "edt": (edt_pack, EDT_PACK_DEFAULTS),
}


def make_template(outline: Any, method: TemplateMethod = "bubblepack", **params: Any) -> ClumpTemplate:
    """Build a clump template: principal frame, packing, mass properties, sizes and fidelity.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
        Particle outline in any frame (L).
    method : {"bubblepack", "edt"}
        Packing method (:func:`~pavedem.shape.packing.bubble_pack` or :func:`~pavedem.shape.packing.edt_pack`).
    **params
        Keyword arguments of the packing function; unknown names are an error.

    Returns
    -------
    ClumpTemplate
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}; got {method!r}")
    func, defaults = METHODS[method]
    unknown = set(params) - set(defaults)
    if unknown:
        raise ValueError(f"unknown {method} parameter(s) {sorted(unknown)}; valid: {sorted(defaults)}")
    full = {**defaults, **params}
    local, props = principal_frame(outline)
    pebbles = func(local, **full)
    sizes = {d: _size(local, d) for d in SIZE_DEFINITIONS}
    return ClumpTemplate(
        method=method,
        params=full,
        pebbles=pebbles,
        outline=local,
        area=props.area,
        polar_inertia=props.polar_inertia,
        centroid=props.centroid,
        angle=props.principal_angle,
        sizes=sizes,
        fidelity=clump_fidelity(local, pebbles),
    )


def scale_template(
    pebbles: Any, area: float, polar_inertia: float, current_size: float, target_size: float
) -> tuple[np.ndarray, float, float]:
    """Scale a template (in its centroid frame) so its size equals ``target_size``.

    Lengths scale by ``s = target_size / current_size``, area by ``s^2`` and polar inertia per unit
    density and thickness by ``s^4``. Both sizes must use the same definition (see :func:`template_size`).

    Returns
    -------
    (ndarray (P, 3), float, float)
        Scaled pebbles, area and polar inertia.
    """
    if not (current_size > 0 and target_size > 0 and np.isfinite(current_size) and np.isfinite(target_size)):
        raise ValueError(f"sizes must be finite and > 0; got current={current_size!r}, target={target_size!r}")
    s = float(target_size) / float(current_size)
    return np.asarray(pebbles, dtype=np.float64) * s, float(area) * s * s, float(polar_inertia) * s**4
