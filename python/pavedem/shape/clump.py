"""DEM clump templates from particle outlines, in one namespace: ``from pavedem.shape.clump import make_template``.

The names come from the modules that implement them, one responsibility each:

* :mod:`pavedem.shape.geometry`: outline validation, the polygon's mass properties and principal frame;
* :mod:`pavedem.shape.packing`: the pebbles, by bubble pack or by the distance-transform (EDT) method;
* :mod:`pavedem.shape.fidelity`: how well the pebbles reproduce the outline;
* :mod:`pavedem.shape.templates`: the template (frame, packing, mass properties, sizes and fidelity
  together), its sizes and its scaling.
"""

from __future__ import annotations

from pavedem.shape.fidelity import clump_fidelity
from pavedem.shape.geometry import (
    MassProperties,
    pebble_mass_properties,
    pebble_union,
    polygon_mass_properties,
    principal_frame,
    validate_outline,
)
from pavedem.shape.packing import BUBBLE_PACK_DEFAULTS, EDT_PACK_DEFAULTS, bubble_pack, edt_pack
from pavedem.shape.templates import (
    METHODS,
    SIZE_DEFINITIONS,
    ClumpTemplate,
    feret_diameters,
    make_template,
    scale_template,
    template_size,
)

__all__ = [
    "BUBBLE_PACK_DEFAULTS",
    "EDT_PACK_DEFAULTS",
    "METHODS",
    "SIZE_DEFINITIONS",
    "ClumpTemplate",
    "MassProperties",
    "bubble_pack",
    "clump_fidelity",
    "edt_pack",
    "feret_diameters",
    "make_template",
    "pebble_mass_properties",
    "pebble_union",
    "polygon_mass_properties",
    "principal_frame",
    "scale_template",
    "template_size",
    "validate_outline",
]
