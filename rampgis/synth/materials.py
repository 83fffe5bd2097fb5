"""Surface materials of the synthetic street and their nominal reflectance.

The reflectance is the diffuse reflectance at the near-infrared wavelength of a
mobile-LiDAR scanner (905 nm / 1550 nm class), as a fraction; the scanner turns it
into an intensity (range and incidence effects are the scanner's business).

>>> MATERIAL_REFLECTANCE[Material.DWS] > MATERIAL_REFLECTANCE[Material.CONCRETE]
True
"""

from __future__ import annotations

import enum

import numpy as np

__all__ = [
    "Material",
    "MATERIAL_REFLECTANCE",
    "GROUND",
    "BUILDING",
    "reflectance_of",
]

#: ASPRS class of ground points outside the ramp.
GROUND = 2
#: ASPRS class of building walls.
BUILDING = 6


class Material(enum.IntEnum):
    """Material code of a surface point (uint8 in arrays)."""

    ASPHALT = 1
    CONCRETE = 2
    CONCRETE_GUTTER = 3
    DWS = 4
    SOIL = 5
    GRASS = 6
    JOINT = 7
    CURB_FACE = 8
    WALL = 9
    PAINT = 10
    METAL = 11


#: Nominal NIR reflectance (fraction) per material: dark weathered asphalt, light
#: broom-finished concrete, a slightly dirtier gutter pan, yellow detectable warning
#: tiles, dry planter soil, grass (vegetation is bright in the NIR), the smooth tooled
#: concrete of joint grooves and the formed curb face (both brighter than the weathered
#: broom finish, and facing the scanner: joints and curb lines are the bright lines of
#: the real scans, see :mod:`rampgis.synth.scanner`), a painted stucco wall, white
#: retro-reflective road paint (crosswalks, stop bars, bike-lane lines) and dark cast
#: iron (manhole covers, tree grates).
MATERIAL_REFLECTANCE: dict[Material, float] = {
    Material.ASPHALT: 0.10,
    Material.CONCRETE: 0.35,
    Material.CONCRETE_GUTTER: 0.28,
    Material.DWS: 0.55,
    Material.SOIL: 0.20,
    Material.GRASS: 0.45,
    Material.JOINT: 0.75,
    Material.CURB_FACE: 0.55,
    Material.WALL: 0.40,
    Material.PAINT: 0.60,
    Material.METAL: 0.12,
}

_LUT = np.zeros(256, dtype=np.float64)
_LUT[[int(m) for m in MATERIAL_REFLECTANCE]] = list(MATERIAL_REFLECTANCE.values())


def reflectance_of(material: np.ndarray) -> np.ndarray:
    """Nominal reflectance (float64) of an array of material codes.

    >>> reflectance_of(np.array([Material.ASPHALT, Material.DWS], dtype=np.uint8))
    array([0.1 , 0.55])
    """
    return _LUT[np.asarray(material, dtype=np.uint8)]
