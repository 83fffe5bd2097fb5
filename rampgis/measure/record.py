"""The per-ramp JSON record of ``rampgis measure`` (docs/design.md, "GeoPackage contract").

``{"ramp_id", "status", "qc": {...}, "measurements": {"A1": ...}, "pass": {"A": ...},
"corners": {"P1": [x, y, z], ...}}`` plus ``rules``, ``source``, ``rampgis_version``,
``units``, ``crs``, the verdict's reasons, the notes on unmeasured values, the
measurement lines and ``standard_errors`` (per value, its unit; ``null`` where not
measured or not known). Coordinates are in the input CRS (the tile's units), values in percent
and inches. The record is strict JSON: no NaN or infinity (``null`` instead).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from rampgis import __version__
from rampgis.measure.frame import CORNER_NAMES
from rampgis.measure.result import Measurements
from rampgis.ramp import LabeledRamp
from rampgis.rules import SUBFEATURES, Verdict

__all__ = ["VALUE_DECIMALS", "SE_DECIMALS", "COORD_DECIMALS", "json_safe", "build_record"]

#: Decimals kept for form values (percent, inches), their standard errors, and for
#: coordinates (CRS units).
VALUE_DECIMALS = 3
SE_DECIMALS = 4
COORD_DECIMALS = 4


def json_safe(obj):
    """*obj* with numpy scalars and arrays made plain, NaN / infinity made ``None``.

    >>> json_safe({"a": np.float64("nan"), "b": np.arange(2), "c": (1.5, np.inf)})
    {'a': None, 'b': [0, 1], 'c': [1.5, None]}
    """
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def _round(v: float | None, nd: int) -> float | None:
    return None if v is None or not math.isfinite(v) else round(float(v), nd)


def _crs_name(ramp: LabeledRamp) -> str | None:
    crs = ramp.tile.crs
    if crs is None:
        return None
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg else crs.to_wkt()


def _to_crs(ramp: LabeledRamp, xyz_m: np.ndarray) -> list:
    out = ramp.tile.to_crs_coords(np.atleast_2d(xyz_m))
    return [[_round(c, COORD_DECIMALS) for c in row] for row in out]


def build_record(
    ramp: LabeledRamp,
    geometry,
    measurements: Measurements | None,
    verdict: Verdict,
) -> dict:
    """The JSON record of one ramp.

    Parameters
    ----------
    ramp : LabeledRamp
        The input (its tile gives the CRS and origin for the coordinates).
    geometry : RampGeometry or None
        Corners and QC (``None`` when the geometry stage did not run).
    measurements : Measurements or None
        ``None`` when the ramp was not measured (QC failed): every value is then
        ``null`` with that reason.
    verdict : Verdict
        From :func:`rampgis.rules.judge`.
    """
    qc = getattr(geometry, "qc", None)
    qc_rec = {
        "passed": bool(qc.passed) if qc is not None else False,
        "reasons": list(qc.reasons) if qc is not None else ["geometry not computed"],
        "density_pts_m2": _round(getattr(qc, "density_pts_m2", None), 1),
        "corner_angles_deg": [_round(a, 2) for a in np.asarray(
            getattr(qc, "corner_angles_deg", []), dtype=float).ravel()],
        "edge_parallelism_deg": _round(getattr(qc, "edge_parallelism_deg", None), 3),
    }
    if measurements is None:
        reason = "not measured: quality control failed" if qc is not None else "not measured"
        values = {k: None for k in SUBFEATURES}
        notes = {k: reason for k in SUBFEATURES}
        lines = {}
        bounds = {}
        ses = {k: None for k in SUBFEATURES}
    else:
        values = {k: _round(measurements.values.get(k), VALUE_DECIMALS) for k in SUBFEATURES}
        ses = {k: _round(measurements.standard_errors.get(k), SE_DECIMALS)
               for k in SUBFEATURES}
        notes = dict(measurements.notes)
        bounds = {k: _round(v, VALUE_DECIMALS) for k, v in measurements.lower_bounds.items()}
        lines = {k: _to_crs(ramp, v) for k, v in measurements.lines.items()}
    corners = {}
    corners_m = getattr(geometry, "corners_m", None)
    for i, name in enumerate(CORNER_NAMES):
        row = None if corners_m is None else np.asarray(corners_m[i], dtype=float)
        corners[name] = None if row is None or not np.isfinite(row).all() else _to_crs(ramp, row)[0]
    record = {
        "ramp_id": ramp.ramp_id,
        "status": verdict.status,
        "qc": qc_rec,
        "measurements": values,
        "standard_errors": ses,
        "pass": dict(verdict.feature_pass),
        "corners": corners,
        "rules": verdict.rules,
        "failed_features": list(verdict.failed_features),
        "review_features": list(verdict.review_features),
        "reasons": list(verdict.reasons),
        "notes": notes,
        "lower_bounds": bounds,
        "lines": lines,
        "source": ramp.source,
        "crs": _crs_name(ramp),
        "units": {"slope": "percent", "length": "inch",
                  "coordinates": "CRS units (input CRS)"},
        "rampgis_version": __version__,
    }
    return json_safe(record)
