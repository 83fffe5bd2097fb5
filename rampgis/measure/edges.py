"""Side edges of the center ramp refined on the points: where the flare's slope begins.

The widths C (along the B lines) and K (the ramp's width carried up onto the landing,
along the I lines) end on the side edges P4-P1 and P3-P2. Corners found by the geometry
stage place those edges from plane intersections, and a 1 mm bias of a plane (warp of
the ramp, dome relief of the warning surface) moves an intersection of surfaces whose
slopes differ by 5 % by 2 cm; on synthetic ramps end to end the side edges sat 0.3-0.6 in
off at each corner (mean over P1-P4), so C erred 0.61 in and K 0.91 in mean.

Here each side edge is found again on the points, locally. Across the edge the height
changes slope: the center ramp's cross slope (0-3 %) on one side, the flare rising
outward along the curb (5-12 %) on the other, continuous at the edge. Along the edge,
in stations of :data:`STATION_M`, the points within :data:`WINDOW_M` of the corners'
edge give a profile ``z(w)`` (``w`` across the edge, outward) that is fitted with a
continuous two-piece line (:func:`rampgis.measure.segments.hinge_fit`, with a term along
the edge for the running slope; points more than ``reject_m`` off, the edge's joint
groove, are dropped and the fit repeated). A station counts when it is well
conditioned: :data:`MIN_SIDE_POINTS` on each side of the hinge, the slope rising
outward by at least :data:`MIN_CHANGE`, the hinge inside its search range and
significant (F test). The hinges of the stations, weighted by their precision (the
curvature of the residual sum over the knot), give the edge by a robust straight-line
fit; it is used when :data:`MIN_STATIONS` stations spanning :data:`MIN_SPAN` of the
edge agree, else the corners' edge is kept and a note says so.

With labels, only center-ramp (120) and flare (122 / 123) points are used: the domes
of the warning surface (121) would lift the ramp's side by ~1.5 mm and move the hinge
by an inch, and the landing and the sidewalk beyond the flare's outer edge are other
surfaces. Without labels the flare side stops at the flare's outer edge P1-P5 / P2-P6
when that corner is known.

Measured on synthetic crops (1500 pts/m2, 3 mm noise; ``measure_ramp(...,
refine_edges=True)``, without the significance gate :data:`MIN_SHIFT_SIGMAS`):

=====================  ===========  ===========  ===========  ===========
corners                C MAE (in)   K MAE (in)   C, refined   K, refined
=====================  ===========  ===========  ===========  ===========
geometry, seeds 1000+  0.605        0.909        0.299        0.596
geometry, seeds 1030+  0.582        0.896        0.310        0.625
true corners, 1000+    0.003        0.004        0.331        0.765
=====================  ===========  ===========  ===========  ===========

(window 14 in and stations of 6 in; 10 in / 4 in gave C 0.41, K 0.87). The stations
scatter by ~0.5 in each (3 mm noise, ~200 points: the hinge rests on the intercepts of
two short lines whose slopes differ by 5-10 %), so the refined edge's ends carry
0.2-0.4 in of noise, and more where few stations count; good corners get worse. The gate
keeps the corners' edge unless the refined one moves an end by 3 standard errors, but
the stations' standard errors (from the residual curvature) are still too small: with
true corners it accepts shifts of 1-1.8 in on seeds 12 and 13 (1200 pts/m2). Hence
:func:`rampgis.measure.measure_ramp` does not use it by default.

Examples
--------
A 6 % ramp between flares rising 8 % outward, its left edge at x = 0:

>>> rng = np.random.default_rng(1)
>>> xy = rng.uniform([-0.6, 0.0], [1.8, 2.0], (20000, 2))
>>> z = 0.06 * xy[:, 1] + np.where(xy[:, 0] < 0, -0.08 * xy[:, 0], 0.0)
>>> z = z + np.where(xy[:, 0] > 1.2, 0.08 * (xy[:, 0] - 1.2), 0.0)
>>> xyz = np.column_stack([xy, z + rng.normal(0, 0.002, len(z))])
>>> c = np.array([[0.01, 2, .12], [1.2, 2, .12], [1.2, 0, 0], [0.01, 0, 0],
...               [np.nan] * 3, [np.nan] * 3])
>>> e = side_edge(PointIndex.build(xyz), RampFrame.from_corners(c), "left")
>>> e.refined, abs(float(e.point[0])) < 0.01, e.n_stations >= 10
(True, True, True)
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np

from rampgis.measure.frame import RampFrame, rot90
from rampgis.measure.lines import PointIndex
from rampgis.measure.params import MeasureParams
from rampgis.measure.segments import hinge_fit
from rampgis.ramp import Component
from rampgis.units import inches_to_m

__all__ = [
    "STATION_M",
    "WINDOW_M",
    "SideEdge",
    "station_hinge",
    "side_edge",
    "parallel_sides",
    "side_edges",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Length of one station along the edge.
STATION_M = inches_to_m(6.0)
#: Reach of a station's points to either side of the corners' edge.
WINDOW_M = inches_to_m(14.0)
#: Farthest the hinge may lie from the corners' edge.
MAX_SHIFT_M = inches_to_m(4.0)
#: Stations stop this far from the corners (the landing, the gutter and the curb).
INSET_M = inches_to_m(3.0)
#: Grid of the knot search.
KNOT_STEP_M = 0.001
#: Fewest points on either side of a station's hinge.
MIN_SIDE_POINTS = 15
#: Least rise of the slope across the edge (outward, fraction): the flare against the
#: center ramp's cross slope (5 % - 3 % on a compliant ramp, less is not an edge).
MIN_CHANGE = 0.015
#: Smallest F statistic of the hinge over one straight line.
F_MIN = 25.0
#: Fewest agreeing stations, and the least fraction of the edge they span.
MIN_STATIONS = 4
MIN_SPAN = 0.4
#: Largest turn of the refined edge from the corners' edge.
MAX_TURN = np.tan(np.radians(4.0))
#: A station off the edge line by more than this many of its standard errors (and of
#: :data:`MIN_RESIDUAL_M`) is dropped from the line fit.
OUTLIER_SIGMAS = 3.0
MIN_RESIDUAL_M = 0.003
#: The refined edge replaces the corners' edge only where it moves one of its ends by
#: more than this many standard errors: good corners are not traded for the stations'
#: noise (0.2-0.4 in at an end).
MIN_SHIFT_SIGMAS = 3.0

_SIDES = {"left": (4, 1, Component.LEFT_FLARE, 5), "right": (3, 2, Component.RIGHT_FLARE, 6)}


@dataclass(frozen=True)
class SideEdge:
    """A side edge of the center ramp.

    Attributes
    ----------
    point : (2,) float64
        Plan point of the edge on the bottom edge's corner side (near P4 / P3).
    direction : (2,) float64
        Unit plan direction, bottom to top.
    refined : bool
        Whether the edge was found on the points (else the corners' edge).
    n_stations : int
        Stations the refined edge rests on.
    shift_m : (2,) float64
        Outward offset of the refined edge from the corners' edge at its two corners
        (bottom, top); zeros when not refined.
    reason : str
        Why the corners' edge was kept (empty when refined).
    se_m : float or None
        Standard error of the refined edge's offset at the middle of the edge (metres,
        from the stations' weighted line fit, scaled up by their scatter where that
        exceeds their own standard errors); ``None`` when not refined. The module
        docstring says why it can be too small: the stations' errors from the residual
        curvature are.
    """

    point: np.ndarray
    direction: np.ndarray
    refined: bool
    n_stations: int = 0
    shift_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    reason: str = ""
    se_m: float | None = None

    @property
    def line(self) -> tuple[np.ndarray, np.ndarray]:
        """``(point, direction)`` as :func:`rampgis.measure.frame.intersect` takes it."""
        return self.point, self.direction


def _sse_at(w, z, lat, knots) -> np.ndarray:
    return np.array([hinge_fit(w, z, np.array([k]), lat)[2] for k in knots])


def station_hinge(
    w: np.ndarray, z: np.ndarray, lat: np.ndarray, reject_m: float,
    max_shift_m: float = MAX_SHIFT_M,
) -> tuple[float, float] | None:
    """Hinge of one station's profile ``z(w)`` (*w* outward across the edge, *lat* along
    it): ``(knot, its standard error)`` in metres, or ``None`` if not well conditioned.

    >>> rng = np.random.default_rng(0)
    >>> w, lat = rng.uniform(-0.25, 0.25, 300), rng.uniform(-0.05, 0.05, 300)
    >>> z = 0.01 * w + 0.07 * np.maximum(0, w - 0.012) + 0.06 * lat
    >>> k, se = station_hinge(w, z + rng.normal(0, 0.002, 300), lat, 0.00635)
    >>> abs(k - 0.012) < 0.02, 0 < se < 0.02
    (True, True)
    """
    for _ in range(2):
        if len(w) < 2 * MIN_SIDE_POINTS + 4:
            return None
        ws = np.sort(w)
        lo = max(-max_shift_m, ws[MIN_SIDE_POINTS - 1])
        hi = min(max_shift_m, ws[-MIN_SIDE_POINTS])
        if hi - lo < 4 * KNOT_STEP_M:
            return None
        knots = np.arange(np.ceil(lo / KNOT_STEP_M), np.floor(hi / KNOT_STEP_M) + 1) * KNOT_STEP_M
        k, coef, sse = hinge_fit(w, z, knots, lat)
        knot = float(knots[k])
        a, b, c, e = coef
        res = z - (a + b * w + c * np.maximum(0.0, w - knot) + e * lat)
        keep = np.abs(res) <= reject_m
        if keep.all():
            break
        w, z, lat = w[keep], z[keep], lat[keep]
    n = len(w)
    if c < MIN_CHANGE or k in (0, len(knots) - 1):
        return None
    if min(int((w < knot).sum()), int((w >= knot).sum())) < MIN_SIDE_POINTS:
        return None
    x = np.column_stack([np.ones(n), w, lat])
    sse1 = float(np.sum((z - x @ np.linalg.lstsq(x, z, rcond=None)[0]) ** 2))
    sigma2 = sse / max(n - 4, 1)
    if (sse1 - sse) / max(sigma2, 1e-18) < F_MIN:
        return None
    h = 3 * KNOT_STEP_M
    s_m, s_0, s_p = _sse_at(w, z, lat, [knot - h, knot, knot + h])
    curv = (s_m - 2 * s_0 + s_p) / h**2
    if not curv > 0:
        return None
    return knot, float(np.sqrt(2.0 * sigma2 / curv))


def _robust_line(
    t: np.ndarray, k: np.ndarray, se: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted line ``k = c0 + c1 t`` dropping stations far off it: ``(coef, its
    covariance, kept)``; the covariance is scaled by the scatter of the stations when
    that exceeds their standard errors."""
    keep = np.ones(len(t), dtype=bool)
    coef, cov = np.zeros(2), np.eye(2)
    for _ in range(len(t)):
        wt = 1.0 / se[keep]
        x = np.column_stack([np.ones(keep.sum()), t[keep]]) * wt[:, None]
        coef = np.linalg.lstsq(x, k[keep] * wt, rcond=None)[0]
        chi2 = float(np.sum(((x @ coef) - k[keep] * wt) ** 2)) / max(keep.sum() - 2, 1)
        cov = np.linalg.inv(x.T @ x) * max(chi2, 1.0)
        res = np.abs(k - (coef[0] + coef[1] * t))
        new = res <= OUTLIER_SIGMAS * np.maximum(se, MIN_RESIDUAL_M)
        if np.array_equal(new, keep) or new.sum() < MIN_STATIONS:
            break
        keep = new
    return coef, cov, keep


def side_edge(
    index: PointIndex,
    frame: RampFrame,
    side: str,
    params: MeasureParams = MeasureParams(),
    labels: np.ndarray | None = None,
) -> SideEdge:
    """The *side* (``"left"``: P4-P1, ``"right"``: P3-P2) edge refined on the points.

    Never raises: where the points do not show the edge well, the corners' edge is
    returned with ``refined=False`` and the reason.
    """
    i0, i1, flare_code, outer = _SIDES[side]
    a, b = frame.xy(i0), frame.xy(i1)
    length = float(np.hypot(*(b - a)))
    g = (b - a) / length
    n = rot90(g) if side == "left" else -rot90(g)  # outward, away from the center ramp
    keep_corners = SideEdge(point=a, direction=g, refined=False)
    usable = length - 2 * INSET_M
    if usable < MIN_STATIONS * STATION_M:
        return _kept(keep_corners, "the edge is too short for stations")
    cand = index.near_segment(a, b, WINDOW_M)
    if labels is not None:
        cand = cand[np.isin(labels[cand], (Component.CENTER, flare_code))]
    rel = index.xyz[cand, :2] - a
    t, w = rel @ g, rel @ n
    ok = (t >= INSET_M) & (t <= length - INSET_M) & (np.abs(w) <= WINDOW_M)
    if labels is None and frame.has(outer):  # stop at the flare's outer edge
        p, q = frame.xy(i1), frame.xy(outer)
        m = rot90(q - p)
        inner = np.sign((a - p) @ m)
        ok &= inner * ((index.xyz[cand, :2] - p) @ m) / np.hypot(*m) > inches_to_m(1.0)
    cand, t, w = cand[ok], t[ok], w[ok]
    z = index.xyz[cand, 2]
    n_st = int(usable // STATION_M)
    start = INSET_M + 0.5 * (usable - n_st * STATION_M)
    which = np.floor((t - start) / STATION_M).astype(np.intp)
    ts, ks, ses = [], [], []
    for j in range(n_st):
        sel = which == j
        mid = start + (j + 0.5) * STATION_M
        hinge = station_hinge(w[sel], z[sel], t[sel] - mid, params.reject_m)
        if hinge is not None:
            ts.append(mid)
            ks.append(hinge[0])
            ses.append(hinge[1])
    if len(ts) < MIN_STATIONS:
        return _kept(keep_corners, f"{len(ts)} of {n_st} stations show the edge")
    ts, ks, ses = np.array(ts), np.array(ks), np.array(ses)
    coef, cov, kept = _robust_line(ts, ks, ses)
    span = float(ts[kept].max() - ts[kept].min()) if kept.any() else 0.0
    if kept.sum() < MIN_STATIONS or span < MIN_SPAN * length:
        return _kept(keep_corners, f"{int(kept.sum())} agreeing stations over "
                                   f"{span / length:.0%} of the edge")
    if abs(coef[1]) > MAX_TURN:
        return _kept(keep_corners, f"the stations turn the edge by "
                                   f"{np.degrees(np.arctan(coef[1])):.1f} degrees")
    d = g + coef[1] * n
    ends = np.array([[1.0, 0.0], [1.0, length]])
    shift = ends @ coef
    z_shift = np.abs(shift) / np.sqrt(np.einsum("ij,jk,ik->i", ends, cov, ends))
    if z_shift.max() < MIN_SHIFT_SIGMAS:
        return _kept(keep_corners, f"the points agree with it (shift {1000 * shift[0]:.1f}, "
                                   f"{1000 * shift[1]:.1f} mm at its corners, "
                                   f"{z_shift.max():.1f} standard errors)")
    log.debug("%s edge: %d stations, shift %s mm", side, int(kept.sum()),
              np.round(1000 * shift, 1).tolist())
    mid = np.array([1.0, 0.5 * length])
    return SideEdge(point=a + coef[0] * n, direction=d / np.hypot(*d), refined=True,
                    n_stations=int(kept.sum()), shift_m=shift,
                    se_m=float(np.sqrt(max(mid @ cov @ mid, 0.0))))


def _kept(edge: SideEdge, reason: str) -> SideEdge:
    log.debug("side edge kept from the corners: %s", reason)
    return SideEdge(point=edge.point, direction=edge.direction, refined=False, reason=reason)


def parallel_sides(sides: dict[str, SideEdge], frame: RampFrame) -> dict[str, SideEdge]:
    """Both side edges turned to their mean direction about their mid-edge points.

    The center ramp's width is constant by design (QC rejects sides more than a few
    degrees apart), so one direction estimated from both edges halves the angular
    noise of each; it matters most for the landing width K, measured on the sides
    carried up beyond the ramp. Over 40 synthetic ramps end to end: C 0.37 -> 0.30 in,
    K 0.58 -> 0.33 in, slopes unchanged.
    """
    d = sides["left"].direction + sides["right"].direction
    d = d / np.hypot(*d)
    out = {}
    for side, edge in sides.items():
        i0, i1, _, _ = _SIDES[side]
        mid = 0.5 * (frame.xy(i0) + frame.xy(i1))
        pivot = edge.point + ((mid - edge.point) @ edge.direction) * edge.direction
        out[side] = dataclasses.replace(edge, point=pivot, direction=d)
    return out


def side_edges(
    index: PointIndex,
    frame: RampFrame,
    params: MeasureParams = MeasureParams(),
    labels: np.ndarray | None = None,
) -> dict[str, SideEdge]:
    """``{"left": SideEdge, "right": SideEdge}``: each refined on the points
    (:func:`side_edge`), then given one common direction (:func:`parallel_sides`)."""
    sides = {s: side_edge(index, frame, s, params, labels) for s in ("left", "right")}
    return parallel_sides(sides, frame)
