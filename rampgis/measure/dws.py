"""Detectable warning surface: widths M1-M2 and depths N1-N2 (inches).

Measured from the points labelled 121 that lie inside the center ramp. M lines run along
u at 1/3 and 2/3 of the surface's depth, N lines along v at 1/3 and 2/3 of its width;
each line's extent is read from the points of a band around it, 1/6 of the surface's
size (at least ``params.dws_band_m``) either side, so that the two bands split the
surface and the extent rests on many points. The extent of ``n`` points
spread uniformly over a length ``L`` falls short of ``L`` by ``2 L / (n + 1)`` on average,
so the band's extent is scaled by ``(n + 1) / (n - 1)`` (the unbiased estimate).

Standard error: that of the corrected extent of ``n`` uniform samples,
``L sqrt(2 / ((n - 1)(n + 2)))`` (:func:`extent_se`), with ``L`` the extent itself. It
is the sampling error of where the outermost labeled points fall, the only randomness
of this estimate when the labels follow the surface's edge; a label edge drawn off the
surface's edge is not in it.

Examples
--------
>>> round(corrected_extent(np.linspace(0.1, 0.9, 9)), 3)
1.0
"""

from __future__ import annotations

import numpy as np

from rampgis.measure.frame import RampFrame
from rampgis.measure.lines import LineFit
from rampgis.measure.params import MeasureParams
from rampgis.measure.result import Measurements
from rampgis.ramp import Component
from rampgis.units import m_to_inches

__all__ = ["DWS_FRACTIONS", "corrected_extent", "extent_se", "inside_center", "measure_dws"]

#: Positions of the M and N lines across the warning surface.
DWS_FRACTIONS: tuple[float, float] = (1.0 / 3.0, 2.0 / 3.0)
_NAMES = ("M1", "M2", "N1", "N2")


def corrected_extent(values: np.ndarray) -> float:
    """Unbiased estimate of the length of an interval from uniform samples in it."""
    v = np.asarray(values, dtype=np.float64)
    n = len(v)
    return float((v.max() - v.min()) * (n + 1) / (n - 1))


def extent_se(extent_m: float, n: int) -> float | None:
    """Standard error of :func:`corrected_extent` for *n* uniform samples over *extent_m*.

    The range ``R`` of ``n`` uniform samples over ``L`` has variance
    ``2 (n - 1) L^2 / ((n + 1)^2 (n + 2))``; scaled by ``(n + 1) / (n - 1)`` that is
    ``2 L^2 / ((n - 1)(n + 2))``. ``None`` for fewer than 3 samples.

    >>> round(extent_se(1.0, 99), 5)
    0.01421
    """
    if n < 3:
        return None
    return float(extent_m * np.sqrt(2.0 / ((n - 1) * (n + 2))))


def inside_center(frame: RampFrame, xy: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
    """Whether plan points lie inside the quadrilateral P1-P2-P3-P4 (grown by *margin_m*)."""
    ring = np.array([frame.xy(k) for k in (4, 3, 2, 1)])  # counter-clockwise
    xy = np.asarray(xy, dtype=np.float64)
    inside = np.ones(len(xy), dtype=bool)
    for a, b in zip(ring, np.roll(ring, -1, axis=0), strict=True):
        e = (b - a) / np.hypot(*(b - a))
        inside &= (xy - a) @ np.array([-e[1], e[0]]) >= -margin_m
    return inside


def _band_line(uvz: np.ndarray, axis: int, level: float, half: float) -> tuple[np.ndarray, float]:
    """Points of the band ``|coord[1-axis] - level| <= half`` and their corrected extent."""
    band = uvz[np.abs(uvz[:, 1 - axis] - level) <= half]
    return band, corrected_extent(band[:, axis]) if len(band) >= 2 else 0.0


def measure_dws(
    xyz: np.ndarray,
    frame: RampFrame,
    params: MeasureParams,
    out: Measurements,
    labels: np.ndarray | None,
) -> None:
    """Measure M1, M2, N1, N2 into *out* (``None`` with a reason without a surface)."""
    if labels is None:
        out.missing(_NAMES, "no labels given: the detectable warning surface needs code 121")
        return
    pts = xyz[(labels == int(Component.WARNING))]
    pts = pts[inside_center(frame, pts[:, :2], margin_m=params.end_trim_m)]
    if len(pts) < params.min_points:
        out.missing(_NAMES, f"{len(pts)} detectable warning surface points (code 121) inside "
                            f"the center ramp (need {params.min_points})")
        return
    uv = frame.to_uv(pts[:, :2])
    uvz = np.column_stack([uv, pts[:, 2]])
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    for axis, prefix in ((0, "M"), (1, "N")):
        other = 1 - axis
        for i, f in enumerate(DWS_FRACTIONS, start=1):
            name = f"{prefix}{i}"
            size = hi[other] - lo[other]
            level = lo[other] + f * size
            half = max(params.dws_band_m, size / 6.0)
            band, extent = _band_line(uvz, axis, level, half)
            if len(band) < params.min_points:
                out.missing([name], f"only {len(band)} warning-surface points on the {name} line")
                continue
            mid = 0.5 * (band[:, axis].min() + band[:, axis].max())
            ends_uv = np.zeros((2, 2))
            ends_uv[:, axis] = mid - extent / 2, mid + extent / 2
            ends_uv[:, other] = level
            ends_xy = frame.xy(4) + ends_uv[:, :1] * frame.u_hat + ends_uv[:, 1:] * frame.v_hat
            z = band[[band[:, axis].argmin(), band[:, axis].argmax()], 2]
            ends = np.column_stack([ends_xy, z])
            fit = LineFit(ends_m=ends, slope=0.0, length_m=extent, n_points=len(band), n_iter=0,
                          half_width_m=half)
            se = extent_se(extent, len(band))
            out.put(name, m_to_inches(extent), fit, se=None if se is None else m_to_inches(se))
