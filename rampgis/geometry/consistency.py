"""Quality control of the corners against the labels and points they came from.

The geometry's own checks (density, corner angles, parallel edges) pass a ramp whose
corners ran up a flare as long as the quadrilateral is neat. These checks compare the
center-ramp quadrilateral P1-P2-P3-P4 with the labeled center ramp (120, with the
warning surface 121) it is meant to outline:

* **coverage**: the share of the labeled center points inside the quadrilateral
  (corners cut into the ramp when it is low);
* **purity**: the share of the points inside the quadrilateral that are labeled center
  ramp (corners reaching onto a flare, the landing or the gutter when it is low);
* **width ratio**: the quadrilateral's mean width against the labeled center's width
  (the spread of its points across the ramp, corrected to the edge of a uniform spread);
* **flares outside**: the share of each flare's labeled points inside the quadrilateral;
* **plausible size**: widths of 36-120 in and a length of 12-240 in, as on every real ramp.

Each failure is a reason string, the same sentence a user reads in ``qc_reasons``.

Examples
--------
>>> rng = np.random.default_rng(0)
>>> xy = rng.uniform([-0.8, 0.0], [2.0, 1.5], (20000, 2))
>>> lab = np.where(xy[:, 0] < 0, 122, np.where(xy[:, 0] > 1.2, 123, 120))
>>> xyz = np.column_stack([xy, np.zeros(len(xy))])
>>> good = np.array([[0, 1.5, 0], [1.2, 1.5, 0], [1.2, 0, 0], [0, 0, 0]])
>>> label_consistency(xyz, lab, good)
[]
>>> wide = good.copy(); wide[[1, 2], 0] = 2.0          # P2-P3 runs up the right flare
>>> for r in label_consistency(xyz, lab, wide): print(r)
only 60% of the points inside the corners are labeled center ramp (>= 75% expected)
the corners are 1.67 times as wide as the labeled center ramp (0.80-1.20 expected)
100% of the right flare's labeled points lie inside the corners (<= 25% expected)
"""

from __future__ import annotations

import logging

import numpy as np
from matplotlib.path import Path as _MplPath

from rampgis.ramp import Component
from rampgis.units import inches_to_m

__all__ = ["EDGE_QUANTILE", "ConsistencyLimits", "LIMITS", "spread_edge", "label_consistency",
           "labeled_width_m"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


class ConsistencyLimits:
    """Thresholds of :func:`label_consistency` (shares are fractions)."""

    min_coverage = 0.80
    min_purity = 0.75
    width_ratio = (0.80, 1.20)
    max_flare_inside = 0.25
    width_in = (36.0, 120.0)
    length_in = (12.0, 240.0)


LIMITS = ConsistencyLimits()

_CENTER = (int(Component.CENTER), int(Component.WARNING))
_FLARES = {"left": int(Component.LEFT_FLARE), "right": int(Component.RIGHT_FLARE)}
#: Quantile an edge of a labeled spread is estimated from; the edge of a uniform spread
#: is ``q_p - p / (1 - 2p) (q_(1-p) - q_p)``.
EDGE_QUANTILE = 0.02


def _inside(quad_xy: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return _MplPath(np.vstack([quad_xy, quad_xy[:1]])).contains_points(xy)


def _axes(quad: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    p1, p2, p3, p4 = quad
    u = (p3 - p4) / np.hypot(*(p3 - p4)) + (p2 - p1) / np.hypot(*(p2 - p1))
    u = u / np.hypot(*u)
    v = np.array([-u[1], u[0]])
    width = 0.5 * (float((p3 - p4) @ u) + float((p2 - p1) @ u))
    length = 0.5 * (float((p1 - p4) @ v) + float((p2 - p3) @ v))
    return u, v, width, length


def spread_edge(x: np.ndarray, upper: bool) -> float:
    """Upper or lower edge of a spread of points: the 2 % / 98 % quantile widened to
    the edge of a uniform spread.

    >>> x = np.linspace(0.0, 1.0, 1001)
    >>> round(spread_edge(x, True), 6), round(spread_edge(x, False), 6)
    (1.0, 0.0)
    """
    q_lo, q_hi = np.quantile(x, [EDGE_QUANTILE, 1 - EDGE_QUANTILE])
    pad = EDGE_QUANTILE / (1 - 2 * EDGE_QUANTILE) * (q_hi - q_lo)
    return float(q_hi + pad if upper else q_lo - pad)


def labeled_width_m(xy_center: np.ndarray, u_hat: np.ndarray) -> float:
    """Width of the labeled center points across *u_hat*: the 2 % / 98 % quantiles
    widened to the edge of a uniform spread (``NaN`` with fewer than 20 points).

    >>> rng = np.random.default_rng(1)
    >>> round(labeled_width_m(rng.uniform(0, [1.25, 2.0], (4000, 2)), np.array([1.0, 0])), 2)
    1.24
    """
    if len(xy_center) < 20:
        return float("nan")
    across = xy_center @ u_hat
    return spread_edge(across, True) - spread_edge(across, False)


def label_consistency(
    xyz_m: np.ndarray, labels: np.ndarray, corners_m: np.ndarray,
    limits: ConsistencyLimits = LIMITS,
) -> list[str]:
    """Reasons why the corners P1-P4 do not outline the labeled center ramp ([] if none).

    Parameters
    ----------
    xyz_m : (n, 3) array
        The ramp's points, local metres.
    labels : (n,) array
        Component codes (120-125); points of other codes are "other" ground.
    corners_m : (>=4, 3) array
        P1..P4 first (P5, P6 ignored).
    """
    c = np.asarray(corners_m, dtype=np.float64)[:4, :2]
    if not np.isfinite(c).all():
        return []  # missing corners are reported by the geometry's own checks
    xy = np.asarray(xyz_m, dtype=np.float64)[:, :2]
    lab = np.asarray(labels)
    u, v, width, length = _axes(c)
    out: list[str] = []
    w_in, l_in = width / inches_to_m(1.0), length / inches_to_m(1.0)
    if not limits.width_in[0] <= w_in <= limits.width_in[1]:
        out.append(f"the corners' width {w_in:.1f} in is outside the plausible "
                   f"{limits.width_in[0]:g}-{limits.width_in[1]:g} in")
    if not limits.length_in[0] <= l_in <= limits.length_in[1]:
        out.append(f"the corners' length {l_in:.1f} in is outside the plausible "
                   f"{limits.length_in[0]:g}-{limits.length_in[1]:g} in")
    center = np.isin(lab, _CENTER)
    if center.sum() < 20:
        return out
    inside = _inside(c, xy)
    coverage = float(inside[center].mean())
    if coverage < limits.min_coverage:
        out.append(f"only {coverage:.0%} of the labeled center ramp lies inside the corners "
                   f"(>= {limits.min_coverage:.0%} expected): the corners cut into the ramp")
    if inside.sum() >= 20:
        purity = float(center[inside].mean())
        if purity < limits.min_purity:
            out.append(f"only {purity:.0%} of the points inside the corners are labeled "
                       f"center ramp (>= {limits.min_purity:.0%} expected)")
    lw = labeled_width_m(xy[center], u)
    if np.isfinite(lw) and lw > 0:
        ratio = width / lw
        lo, hi = limits.width_ratio
        if not lo <= ratio <= hi:
            out.append(f"the corners are {ratio:.2f} times as wide as the labeled center "
                       f"ramp ({lo:.2f}-{hi:.2f} expected)")
    for side, code in _FLARES.items():
        fl = lab == code
        if fl.sum() >= 20:
            share = float(inside[fl].mean())
            if share > limits.max_flare_inside:
                out.append(f"{share:.0%} of the {side} flare's labeled points lie inside "
                           f"the corners (<= {limits.max_flare_inside:.0%} expected)")
    return out
