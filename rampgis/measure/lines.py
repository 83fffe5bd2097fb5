"""Reference lines and their refinement: the measuring core of form CEM-5773ADE.

A reference line is a segment in plan view between two points derived from the corners.
It is refined the paper's way: take the points near it, fit a 3-D line (SVD), drop the
points more than 1/4 in from that line, refit, and repeat until none is dropped. The
slope and length are read off the final line.

The distance used for dropping is the gap under a straightedge laid along the line: the
offset of a point from the line within the line's vertical plane (its sideways offset
in plan is not a deviation of the surface). A plain 3-D distance would drop every point
more than 1/4 in to the side of the line, leaving a handful.

Examples
--------
A plane rising 5 % along x, sampled on a grid:

>>> import numpy as np
>>> g = np.stack(np.meshgrid(np.linspace(0, 2, 41), np.linspace(-1, 1, 41)), -1).reshape(-1, 2)
>>> xyz = np.column_stack([g, 0.05 * g[:, 0]])
>>> fit = refine_line(PointIndex.build(xyz), RefLine((0.0, 0.0), (2.0, 0.0)), MeasureParams())
>>> round(fit.slope * 100, 6), round(fit.length_m, 4)
(5.0, 2.0025)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rampgis.errors import InputDataError
from rampgis.measure.params import MeasureParams

__all__ = [
    "NotMeasurable",
    "PointIndex",
    "RefLine",
    "LineFit",
    "fit_line_3d",
    "straightedge_gap",
    "select_neighbourhood",
    "refine_line",
    "rejection_factor",
]

#: Farthest a "nearest points" neighbourhood may reach sideways from its line (metres).
MAX_REACH_M = 1.0
#: Fraction of a reference line the kept points must span.
MIN_COVER = 0.5
#: Below this sine of the angle between a fitted line and a bounding edge, the end is
#: taken as a perpendicular projection instead of an intersection.
_MIN_SIN = np.sin(np.radians(10.0))


class NotMeasurable(Exception):
    """A measurement cannot be made from these points; the message says why."""


@dataclass(frozen=True)
class PointIndex:
    """The points of one ramp with a plan-view KD-tree, built once per ramp.

    Attributes
    ----------
    xyz : (n, 3) float64
        Local metres.
    tree : scipy.spatial.cKDTree
        Tree over ``xyz[:, :2]``.
    """

    xyz: np.ndarray
    tree: cKDTree

    @classmethod
    def build(cls, xyz_m: np.ndarray) -> PointIndex:
        """Index *xyz_m* ((n, 3), finite)."""
        xyz = np.asarray(xyz_m, dtype=np.float64)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise InputDataError(f"points must be (n, 3), got {xyz.shape}")
        if len(xyz) == 0:
            raise InputDataError("no points to measure")
        if not np.isfinite(xyz).all():
            raise InputDataError("points have NaN or infinite coordinates; drop them first")
        return cls(xyz=xyz, tree=cKDTree(xyz[:, :2]))

    def near_segment(self, a_xy, b_xy, reach_m: float) -> np.ndarray:
        """Indices of points within *reach_m* (plan) of the segment *a*-*b*, and some more.

        The ball around the midpoint of radius ``|ab|/2 + reach`` holds the whole strip.
        """
        a, b = np.asarray(a_xy, float), np.asarray(b_xy, float)
        r = 0.5 * float(np.hypot(*(b - a))) + reach_m
        return np.asarray(self.tree.query_ball_point(0.5 * (a + b), r), dtype=np.intp)


@dataclass(frozen=True)
class RefLine:
    """A reference line in plan view.

    Attributes
    ----------
    start, end : (2,) array_like
        Ends in plan (local metres).
    side : int
        ``0``: points on both sides are used; ``+1``: only points left of start->end
        (counter-clockwise side); ``-1``: only points on the right.
    start_bound, end_bound : tuple of ((2,), (2,)) or None
        A plan-view line ``(point, direction)`` on which the measured line starts / ends
        (e.g. a side edge of the ramp for a width). ``None``: the end is the foot of the
        perpendicular from *start* / *end* onto the fitted line.
    pool : (n,) bool or None
        Only these points may be used (e.g. one component's labels).
    """

    start: tuple | np.ndarray
    end: tuple | np.ndarray
    side: int = 0
    start_bound: tuple | None = None
    end_bound: tuple | None = None
    pool: np.ndarray | None = None

    @property
    def length_m(self) -> float:
        d = np.asarray(self.end, float) - np.asarray(self.start, float)
        return float(np.hypot(*d))


@dataclass(frozen=True)
class LineFit:
    """A refined reference line.

    Attributes
    ----------
    ends_m : (2, 3) float64
        Ends of the measured line on the fitted 3-D line (local metres).
    slope : float
        Unsigned rise over horizontal run of the fitted line (fraction).
    length_m : float
        3-D length between the ends.
    n_points : int
        Points the final fit rests on.
    n_iter : int
        Fit-and-drop rounds.
    half_width_m : float
        Sideways reach of the neighbourhood.
    slope_se : float or None
        Standard error of *slope* (fraction) from the fit's residual scatter and the
        spread of the kept points along the line (least squares covariance; for the
        ``"plane"`` model with the tilt across the strip as a second regressor).
        ``None`` where the fit gives none (fewer points than coefficients plus one,
        or a line built without a fit). It is the noise of the fit alone: a surface
        that is not straight along the line shows as scatter, but the position of the
        line (the corners it is built from) is not in it.
    cross_slope : float or None
        Signed slope of the surface across the line (fraction, left of start -> end
        positive) from the ``"plane"`` model's tilt term; ``None`` for ``"svd"``. A line
        turned by a small angle reads this times the angle on top of its slope.
    """

    ends_m: np.ndarray
    slope: float
    length_m: float
    n_points: int
    n_iter: int
    half_width_m: float
    slope_se: float | None = None
    cross_slope: float | None = None


def fit_line_3d(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total-least-squares 3-D line: ``(centroid (3,), unit direction (3,))``.

    The direction points the way x grows (then y), so results are reproducible.

    >>> c, d = fit_line_3d(np.array([[0, 0, 0], [1, 0, 0.1], [2, 0, 0.2]], float))
    >>> np.round(d / d[0], 6).tolist()
    [1.0, 0.0, 0.1]
    """
    p = np.asarray(points, dtype=np.float64)
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    d = vt[0]
    if d[0] < 0 or (d[0] == 0 and d[1] < 0):
        d = -d
    return c, d


def straightedge_gap(points: np.ndarray, centroid: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Offset of each point from a 3-D line within the line's vertical plane.

    The component of the offset along the line and the horizontal component across it
    are removed; what is left is the gap a straightedge on the line would show.

    >>> straightedge_gap(np.array([[1.0, 0.3, 0.02]]), np.zeros(3), np.array([1.0, 0, 0]))
    array([0.02])
    """
    r = np.asarray(points, float) - centroid
    e = r - np.outer(r @ direction, direction)
    h = np.array([-direction[1], direction[0], 0.0])
    hn = np.linalg.norm(h)
    if hn > 0:
        h /= hn
        e -= np.outer(e @ h, h)
    return np.linalg.norm(e, axis=1)


def _strip_coords(xyz: np.ndarray, a: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Along (metres from *a*) and signed across (left positive) coordinates in plan."""
    rel = xyz[:, :2] - a
    return rel @ e, rel @ np.array([-e[1], e[0]])


def select_neighbourhood(
    index: PointIndex, ref: RefLine, params: MeasureParams
) -> tuple[np.ndarray, float]:
    """Indices of the points a reference line is fitted to, and the sideways reach used.

    Only points whose foot on the line lies between its ends (less ``end_trim_m``) and on
    the allowed *side* are eligible. ``params.neighbourhood`` then picks either the
    ``n_nearest`` closest (the paper; the reach grows until enough are found, up to
    :data:`MAX_REACH_M`) or all points of a density-sized strip.
    """
    a, b = np.asarray(ref.start, float), np.asarray(ref.end, float)
    length = ref.length_m
    if not length > 2 * params.end_trim_m:
        raise NotMeasurable(f"the reference line is too short ({length:.3f} m)")
    e = (b - a) / length
    lo, hi = params.end_trim_m, length - params.end_trim_m

    def eligible(reach: float) -> tuple[np.ndarray, np.ndarray]:
        cand = index.near_segment(a, b, reach)
        if ref.pool is not None:
            cand = cand[ref.pool[cand]]
        t, d = _strip_coords(index.xyz[cand], a, e)
        ok = (t >= lo) & (t <= hi) & (np.abs(d) <= reach)
        if ref.side:
            ok &= np.sign(ref.side) * d >= 0
        return cand[ok], np.abs(d[ok])

    if params.neighbourhood == "strip":
        reach = params.strip_max_half_width_m
        cand, dist = eligible(reach)
        sides = 1 if ref.side else 2
        density = len(cand) / (sides * reach * (hi - lo))
        if density > 0:
            half = params.n_nearest / (density * sides * (hi - lo))
            reach = float(np.clip(half, params.strip_min_half_width_m, reach))
        return cand[dist <= reach], reach

    reach = max(params.strip_max_half_width_m, 0.05)
    while True:
        cand, dist = eligible(reach)
        if len(cand) >= params.n_nearest or reach >= MAX_REACH_M:
            break
        reach = min(2 * reach, MAX_REACH_M)
    if len(cand) > params.n_nearest:
        keep = np.argpartition(dist, params.n_nearest - 1)[: params.n_nearest]
        reach = float(dist[keep].max())
        cand = cand[keep]
    elif len(cand):
        reach = float(dist.max())
    return cand, reach


def _end_on_line(c: np.ndarray, d: np.ndarray, bound, anchor: np.ndarray) -> np.ndarray:
    """Point of the fitted line (c, d) where it meets *bound* (or the foot of *anchor*)."""
    dxy = d[:2]
    hxy = float(np.hypot(*dxy))
    h = dxy / hxy
    s = float((anchor - c[:2]) @ h)
    if bound is not None:
        q, g = np.asarray(bound[0], float), np.asarray(bound[1], float)
        g = g / np.hypot(*g)
        cross = h[0] * g[1] - h[1] * g[0]
        if abs(cross) >= _MIN_SIN:
            w = q - c[:2]
            s = float((w[0] * g[1] - w[1] * g[0]) / cross)
    return c + (s / hxy) * d


def _fit_strip_plane(t: np.ndarray, lat: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Least squares ``z = z0 + s t + c lat``: ``(z0, s, c)`` (``c = 0`` without spread)."""
    if np.std(lat) < 1e-3:  # points on one line: no slope across to take up
        z0, s = np.linalg.lstsq(np.column_stack([np.ones_like(t), t]), z, rcond=None)[0]
        return np.array([z0, s, 0.0])
    a = np.column_stack([np.ones_like(t), t, lat])
    return np.linalg.lstsq(a, z, rcond=None)[0]


#: Contiguous blocks along a line for the cluster-robust slope standard error.
SE_BLOCKS = 8


def _truncated_ratio(k: float) -> float:
    """``g(k) = 2 k phi(k) / (2 Phi(k) - 1)``: a standard normal truncated to
    ``|r| <= k`` has variance ``1 - g(k)``, and the cut takes ``g(k)`` off the kept
    points' ``E[psi']`` (see :func:`rejection_factor`)."""
    kept = math.erf(k / math.sqrt(2.0))
    return 2.0 * k * math.exp(-0.5 * k * k) / math.sqrt(2.0 * math.pi) / kept


def rejection_factor(res: np.ndarray, reject_m: float) -> float:
    """How much more a fit that drops residuals beyond *reject_m* scatters than its kept
    residuals tell.

    Refitting until no point beyond ``c = reject_m`` is left makes the fit an
    M-estimate with ``psi(r) = r`` for ``|r| <= c`` and 0 beyond; its variance is that
    of a least squares fit on the kept points divided by ``kappa^2``, ``kappa =
    E[psi'] / P(|r| <= c) = 1 - 2 k phi(k) / (2 Phi(k) - 1)`` with ``k = c / sigma``
    (Huber, *Robust Statistics*, ch. 3 and 7). For Gaussian noise the kept residuals'
    scatter ``s`` fixes ``k`` (``s^2 / sigma^2 = 1 - 2 k phi(k) / (2 Phi(k) - 1)``), so
    the factor ``1 / kappa`` comes from the kept residuals alone; points beyond ``c``
    (joints, a curb face) do not enter it. At 3 mm noise and the 1/4 in cut (k = 2.1)
    it is 1.23; it tends to 1 where the cut is far out in the noise.

    >>> rng = np.random.default_rng(0)
    >>> r = rng.normal(0, 0.003, 200000)
    >>> round(rejection_factor(r[np.abs(r) <= 0.00635], 0.00635), 2)
    1.23
    """
    r = np.asarray(res, dtype=np.float64)
    if len(r) < 3 or not reject_m > 0:
        return 1.0
    ratio = float(np.mean(r * r)) / reject_m**2  # s^2 / c^2 = (1 - g(k)) / k^2
    if not ratio > 0:
        return 1.0

    def excess(k: float) -> float:
        return (1.0 - _truncated_ratio(k)) / k**2 - ratio

    lo, hi = 0.05, 20.0
    if excess(hi) > 0:  # the cut lies far out in the noise: nothing is lost
        return 1.0
    if excess(lo) < 0:  # kept residuals as wide as a uniform spread over +-c: the cut
        hi = lo  # lies deep in the noise, the fit is barely determined
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if excess(mid) > 0:
            lo = mid
        else:
            hi = mid
    kappa = 1.0 - _truncated_ratio(0.5 * (lo + hi))
    return float(1.0 / max(kappa, 0.05))


def _slope_se(x: np.ndarray, res: np.ndarray, t: np.ndarray, dof: int,
              reject_m: float) -> float | None:
    """Standard error of the coefficient in column 1 of the least squares fit *x*.

    The larger of the classical ``sigma^2 (X^T X)^-1`` and a cluster-robust (sandwich)
    estimate over :data:`SE_BLOCKS` contiguous blocks along *t*: residuals that are
    not independent along the line (a warp, the domes of a warning surface, a joint)
    move the slope more than white noise of the same scatter would, and the classical
    estimate alone then comes out too small. Both are scaled by
    :func:`rejection_factor` for the points dropped beyond *reject_m*.
    """
    n = len(res)
    if dof < 1:
        return None
    try:
        xtx_inv = np.linalg.inv(x.T @ x)
    except np.linalg.LinAlgError:
        return None
    sigma2 = float(res @ res) / dof
    var = float(xtx_inv[1, 1]) * sigma2
    order = np.argsort(t, kind="stable")
    blocks = np.array_split(order, min(SE_BLOCKS, n))
    g = len(blocks)
    if g >= 2:
        meat = np.zeros((x.shape[1], x.shape[1]))
        for b in blocks:
            sc = x[b].T @ res[b]
            meat += np.outer(sc, sc)
        robust = (xtx_inv @ meat @ xtx_inv)[1, 1] * g / (g - 1) * (n - 1) / max(dof, 1)
        var = max(var, float(robust))
    if not (np.isfinite(var) and var >= 0):
        return None
    return float(np.sqrt(var) * rejection_factor(res, reject_m))


def _plane_slope_se(t: np.ndarray, lat: np.ndarray, z: np.ndarray,
                    coef: np.ndarray, reject_m: float) -> float | None:
    """Standard error of the slope ``s`` of :func:`_fit_strip_plane` on the kept points
    (:func:`_slope_se`; ``lat`` is left out of the design where it has no spread, as
    in the fit)."""
    cols = [np.ones_like(t), t - t.mean()]
    if np.std(lat) >= 1e-3:
        cols.append(lat - lat.mean())
    x = np.column_stack(cols)
    res = z - (coef[0] + coef[1] * t + coef[2] * lat)
    return _slope_se(x, res, t, len(t) - x.shape[1], reject_m)


def _svd_slope_se(pts: np.ndarray, c: np.ndarray, d: np.ndarray,
                  reject_m: float) -> float | None:
    """Standard error of the slope of a free 3-D line (:func:`fit_line_3d`).

    The straightedge gaps of the kept points give the height scatter about the line
    (a gap is the height offset times the cosine of the slope), the horizontal
    positions along the line their spread: ``sigma_z / sqrt(S_tt)`` with ``n - 2``
    degrees of freedom, scaled by :func:`rejection_factor` for the points dropped.
    """
    n = len(pts)
    hxy = float(np.hypot(d[0], d[1]))
    if n <= 2 or hxy < 1e-6:
        return None
    h = d[:2] / hxy
    t = (pts[:, :2] - c[:2]) @ h
    s_tt = float(np.sum((t - t.mean()) ** 2))
    if not s_tt > 0:
        return None
    gap = straightedge_gap(pts, c, d)
    sigma_z2 = float(gap @ gap) / (n - 2) * (1.0 + (d[2] / hxy) ** 2)
    return float(np.sqrt(sigma_z2 / s_tt) * rejection_factor(gap, reject_m))


def _refine_plane(
    pts: np.ndarray, a: np.ndarray, e: np.ndarray, usable_m: float, params: MeasureParams
):
    """Iterate the strip-plane fit; return the line (point, direction) and the points kept.

    Each round keeps, among *all* the neighbourhood's points, those within ``reject_m``
    of the current fit, until the kept set stops changing: a point dropped because an
    early fit was pulled by outliers comes back once the outliers are gone.
    """
    t, lat = _strip_coords(pts, a, e)
    z = pts[:, 2]
    keep = np.ones(len(pts), dtype=bool)
    n_iter = 0
    while n_iter < params.max_iter:
        n_iter += 1
        coef = _fit_strip_plane(t[keep], lat[keep], z[keep])
        new = np.abs(z - (coef[0] + coef[1] * t + coef[2] * lat)) <= params.reject_m
        _check_left(int(new.sum()), params)
        if np.array_equal(new, keep):
            break
        keep = new
    _check_cover(t[keep], usable_m)
    centre = np.array([a[0], a[1], coef[0]])
    direction = np.array([e[0], e[1], coef[1]])
    se = _plane_slope_se(t[keep], lat[keep], z[keep], coef, params.reject_m)
    return (centre, direction / np.linalg.norm(direction), int(keep.sum()), n_iter, se,
            float(coef[2]))


def _check_cover(t_kept: np.ndarray, usable_m: float) -> None:
    """The kept points must spread over at least :data:`MIN_COVER` of the line."""
    if float(t_kept.max() - t_kept.min()) < MIN_COVER * usable_m:
        raise NotMeasurable(
            f"the points kept cover less than {MIN_COVER:.0%} of the reference line "
            "(occlusion or a gap in the scan)"
        )


def _refine_svd(pts: np.ndarray, params: MeasureParams):
    """The paper's loop: SVD line, drop points over ``reject_m`` away, repeat."""
    n_iter = 0
    while n_iter < params.max_iter:
        n_iter += 1
        c, d = fit_line_3d(pts)
        keep = straightedge_gap(pts, c, d) <= params.reject_m
        if keep.all():
            break
        _check_left(int(keep.sum()), params)
        pts = pts[keep]
    c, d = fit_line_3d(pts)
    return c, d, len(pts), n_iter, _svd_slope_se(pts, c, d, params.reject_m)


def _check_left(n_left: int, params: MeasureParams) -> None:
    if n_left < params.min_points:
        raise NotMeasurable(
            f"only {n_left} points within {params.reject_m * 1000:.1f} mm of the fitted line: "
            "the surface is not straight along it"
        )


def refine_line(index: PointIndex, ref: RefLine, params: MeasureParams) -> LineFit:
    """Fit a reference line to the points by the iterative 1/4 in protocol.

    ``params.line_fit`` chooses the line model: ``"svd"`` is the paper's free 3-D line
    (total least squares); ``"plane"`` (default) keeps the reference line's plan
    direction and fits ``z = z0 + s t + c lat`` over the strip (``t`` along the line,
    ``lat`` across it), so that the surface's slope across the strip cannot leak into
    the slope along it where the points are not spread evenly to both sides (an uneven
    spread tilts a free 3-D line by up to ~0.1 % on a 8 % ramp). The gap tested against
    1/4 in is the vertical offset from that model.

    Raises
    ------
    NotMeasurable
        If fewer than ``params.min_points`` points are near the line or remain after
        dropping, or the fitted line is vertical.
    """
    idx, reach = select_neighbourhood(index, ref, params)
    if len(idx) < params.min_points:
        raise NotMeasurable(
            f"only {len(idx)} points near the reference line (need {params.min_points})"
        )
    pts = index.xyz[idx]
    a = np.asarray(ref.start, float)
    e = (np.asarray(ref.end, float) - a) / ref.length_m
    if params.line_fit == "plane":
        usable = ref.length_m - 2 * params.end_trim_m
        c, d, n_used, n_iter, slope_se, cross = _refine_plane(pts, a, e, usable, params)
    else:
        c, d, n_used, n_iter, slope_se = _refine_svd(pts, params)
        cross = None
    hxy = float(np.hypot(d[0], d[1]))
    if hxy < 1e-6:
        raise NotMeasurable("the fitted line is vertical")
    if d[:2] @ e < 0:  # orient the fitted line from start to end
        d = -d
    p0 = _end_on_line(c, d, ref.start_bound, a)
    p1 = _end_on_line(c, d, ref.end_bound, np.asarray(ref.end, float))
    return LineFit(
        ends_m=np.vstack([p0, p1]),
        slope=float(abs(d[2]) / hxy),
        length_m=float(np.linalg.norm(p1 - p0)),
        n_points=n_used,
        n_iter=n_iter,
        half_width_m=reach,
        slope_se=slope_se,
        cross_slope=cross,
    )
