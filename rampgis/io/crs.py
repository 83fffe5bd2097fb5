"""CRS questions answered by pyproj: which CRS, which linear units."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import pyproj
from pyproj.exceptions import CRSError as _PyprojCRSError

from rampgis.errors import CRSError

__all__ = ["CRSUnits", "parse_crs", "crs_units"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


@dataclass(frozen=True)
class CRSUnits:
    """Metres per unit of a CRS, horizontally and vertically."""

    horizontal_unit_m: float
    vertical_unit_m: float
    horizontal_unit_name: str
    vertical_unit_name: str
    vertical_guessed: bool


def parse_crs(value: str | int | pyproj.CRS, *, what: str = "--crs") -> pyproj.CRS:
    """A :class:`pyproj.CRS` from ``"EPSG:2226"``, ``2226``, WKT or PROJ text.

    Raises
    ------
    CRSError
        Naming *what* and the value when PROJ does not know it.

    >>> parse_crs("EPSG:2226").to_epsg()
    2226
    """
    if isinstance(value, pyproj.CRS):
        return value
    try:
        return pyproj.CRS.from_user_input(value)
    except (_PyprojCRSError, TypeError, ValueError) as exc:
        raise CRSError(
            f"{what}: unknown CRS {value!r}; give an EPSG code such as EPSG:2226 or a WKT string"
        ) from exc


def _axis_unit(axis) -> tuple[float, str]:
    return float(axis.unit_conversion_factor), str(axis.unit_name)


def crs_units(crs: pyproj.CRS, *, source: str = "", warn: bool = True) -> CRSUnits:
    """Linear units of *crs*.

    The horizontal unit is that of the first axis; the vertical unit comes from the
    vertical part of a compound CRS (or a 3-D CRS's third axis); otherwise it is
    guessed equal to the horizontal unit, with a warning (unless *warn* is false).

    >>> u = crs_units(parse_crs("EPSG:2226"))
    >>> round(u.horizontal_unit_m, 10), u.vertical_guessed
    (0.3048006096, True)
    """
    if crs.is_geographic:
        raise CRSError(
            f"{source}: CRS {crs.name!r} is geographic (degrees); reproject the cloud to a "
            "projected CRS in metres or feet (e.g. a State Plane or UTM zone) first, for "
            "example `pdal translate in.laz out.laz reprojection "
            '--filters.reprojection.out_srs="EPSG:2226"`'
        )
    horiz = crs
    vert = None
    if crs.is_compound:
        for sub in crs.sub_crs_list:
            if sub.is_vertical:
                vert = sub
            elif sub.is_projected:
                horiz = sub
    axes = horiz.axis_info
    if not axes:
        raise CRSError(f"{source}: CRS {crs.name!r} has no axes")
    h_m, h_name = _axis_unit(axes[0])
    if vert is not None:
        v_m, v_name = _axis_unit(vert.axis_info[0])
        guessed = False
    elif len(axes) >= 3:
        v_m, v_name = _axis_unit(axes[2])
        guessed = False
    else:
        v_m, v_name, guessed = h_m, h_name, True
        if warn:
            log.warning(
                "%s: CRS %s has no vertical part; taking heights in its horizontal unit (%s)",
                source or "input",
                crs.name,
                h_name,
            )
    return CRSUnits(h_m, v_m, h_name, v_name, guessed)
