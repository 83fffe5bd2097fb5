"""Units of length and slope, converted once at the edges of the library.

Inside rampgis every length is metres and every slope a fraction (rise over run).
The form CEM-5773ADE speaks percent and inches; CRSs in California speak US survey
feet. The two feet differ by 2 ppm, which is 0.6 mm per 1000 ft of coordinate: small
on a ramp, but not on a state-plane easting of 6 000 000 ft, so the right one is
always used.

Examples
--------
>>> round(feet_to_m(1.0, LengthUnit.US_SURVEY_FOOT), 10)
0.3048006096
>>> m_to_inches(0.0254)
1.0
>>> slope_to_pct(0.083)
8.3
"""

from __future__ import annotations

import enum

import numpy as np

from rampgis.errors import UnitError

__all__ = [
    "LengthUnit",
    "METRE",
    "INCH_M",
    "INTERNATIONAL_FOOT_M",
    "US_SURVEY_FOOT_M",
    "unit_to_m",
    "to_m",
    "from_m",
    "feet_to_m",
    "m_to_inches",
    "inches_to_m",
    "slope_to_pct",
    "pct_to_slope",
    "parse_length_unit",
]

METRE = 1.0
INTERNATIONAL_FOOT_M = 0.3048
US_SURVEY_FOOT_M = 1200.0 / 3937.0
INCH_M = 0.0254


class LengthUnit(enum.StrEnum):
    """A linear unit, valued by its name in PROJ/EPSG terms."""

    METRE = "metre"
    INTERNATIONAL_FOOT = "foot"
    US_SURVEY_FOOT = "US survey foot"
    INCH = "inch"

    @property
    def metres(self) -> float:
        """Length of one unit in metres."""
        return _UNIT_M[self]


_UNIT_M = {
    LengthUnit.METRE: METRE,
    LengthUnit.INTERNATIONAL_FOOT: INTERNATIONAL_FOOT_M,
    LengthUnit.US_SURVEY_FOOT: US_SURVEY_FOOT_M,
    LengthUnit.INCH: INCH_M,
}

_ALIASES = {
    "m": LengthUnit.METRE,
    "metre": LengthUnit.METRE,
    "meter": LengthUnit.METRE,
    "metres": LengthUnit.METRE,
    "meters": LengthUnit.METRE,
    "ft": LengthUnit.INTERNATIONAL_FOOT,
    "foot": LengthUnit.INTERNATIONAL_FOOT,
    "feet": LengthUnit.INTERNATIONAL_FOOT,
    "international foot": LengthUnit.INTERNATIONAL_FOOT,
    "ftus": LengthUnit.US_SURVEY_FOOT,
    "us-ft": LengthUnit.US_SURVEY_FOOT,
    "us_ft": LengthUnit.US_SURVEY_FOOT,
    "us survey foot": LengthUnit.US_SURVEY_FOOT,
    "us survey feet": LengthUnit.US_SURVEY_FOOT,
    "foot_survey_us": LengthUnit.US_SURVEY_FOOT,
    "in": LengthUnit.INCH,
    "inch": LengthUnit.INCH,
    "inches": LengthUnit.INCH,
}


def parse_length_unit(name: str | LengthUnit) -> LengthUnit:
    """Return the :class:`LengthUnit` for a name such as ``"m"``, ``"ftUS"``, ``"foot"``.

    >>> parse_length_unit("ftUS") is LengthUnit.US_SURVEY_FOOT
    True
    """
    if isinstance(name, LengthUnit):
        return name
    key = str(name).strip().lower()
    if key in _ALIASES:
        return _ALIASES[key]
    raise UnitError(
        f"unknown length unit {name!r}; use one of m, ft (international), ftUS (US survey), in"
    )


def unit_to_m(unit: str | LengthUnit) -> float:
    """Metres per unit for *unit*."""
    return parse_length_unit(unit).metres


def to_m(values, unit: str | LengthUnit):
    """Convert *values* in *unit* to metres (scalar or array)."""
    return np.multiply(values, unit_to_m(unit)) if not np.isscalar(values) else (
        float(values) * unit_to_m(unit)
    )


def from_m(values_m, unit: str | LengthUnit):
    """Convert *values_m* in metres to *unit* (scalar or array)."""
    return np.divide(values_m, unit_to_m(unit)) if not np.isscalar(values_m) else (
        float(values_m) / unit_to_m(unit)
    )


def feet_to_m(values_ft, unit: LengthUnit = LengthUnit.INTERNATIONAL_FOOT):
    """Feet (international by default, or US survey) to metres."""
    if unit not in (LengthUnit.INTERNATIONAL_FOOT, LengthUnit.US_SURVEY_FOOT):
        raise UnitError(f"feet_to_m needs a foot unit, got {unit}")
    return to_m(values_ft, unit)


def m_to_inches(values_m):
    """Metres to inches."""
    return from_m(values_m, LengthUnit.INCH)


def inches_to_m(values_in):
    """Inches to metres."""
    return to_m(values_in, LengthUnit.INCH)


def slope_to_pct(slope):
    """Slope fraction (rise/run) to percent. ``0.083 -> 8.3``."""
    out = np.multiply(slope, 100.0)
    return float(np.round(out, 12)) if np.isscalar(slope) else out


def pct_to_slope(pct):
    """Percent to slope fraction. ``8.3 -> 0.083``."""
    out = np.divide(pct, 100.0)
    return float(out) if np.isscalar(pct) else out
