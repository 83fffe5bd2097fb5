"""Edges between two planar surfaces: plane intersections and break lines.

The boundary between two planar components of a ramp is where one surface ends and the
next begins. Two estimators of it, both in plan view:

* :func:`intersection_line`: where the two planes meet (exact for surfaces that are
  continuous across the edge, like a center ramp and its flares);
* :func:`break_line`: the line that best splits the points of a band into those
  explained by plane ``A`` and those explained by plane ``B`` (minimum summed
  truncated-quadratic residual cost, searched over a fan of directions with a sorted
  cumulative sum per direction). It is exact also where the surfaces do not meet:
  a step (a lip at the gutter, a misfit landing) or a curved outline.

:func:`edge_between` runs both on a band of points around the current estimate and
keeps the intersection when it explains the band about as well as the break line (it
is the more precise of the two for continuous surfaces, since it rests on the whole of
both), else the break line. :mod:`rampgis.geometry.plane_corners` iterates it with
planes refitted near the edges (so a warped surface is represented by its shape
there); that replaces the paper's convex-hull corners.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> xy = rng.uniform(-1, 1, (4000, 2))
>>> z = np.where(xy[:, 1] < 0.2, 0.08 * xy[:, 1], 0.016 + 0.01 * (xy[:, 1] - 0.2))
>>> xyz = np.c_[xy, z + rng.normal(0, 0.002, len(xy))]
>>> ramp = Plane(np.array([0.0, -0.08, 1.0]), np.zeros(3), rms_m=0.002)
>>> land = Plane(np.array([0.0, -0.01, 1.0]), np.array([0.0, 0.2, 0.016]), rms_m=0.002)
>>> fit = edge_between(xyz, Line2D(0.0, -1.0, 0.3), (-0.8, 0.8), ramp, land, band_m=0.4)
>>> fit.method, bool(abs(fit.line.side(np.array([0.0, 0.2]))) < 1e-9)
('intersection', True)
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rampgis.errors import GeometryError
from rampgis.geometry.lines import Line2D
from rampgis.geometry.planes import Plane

__all__ = ["EdgeFit", "intersection_line", "break_line", "split_cost", "edge_between",
           "robust_scale"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Planes whose gradients differ by less than this (a fraction, 0.5 %) are treated as
#: parallel: their intersection is too poorly conditioned to be an edge.
MIN_GRADIENT_DIFF = 0.005
#: Floor of the residual scale of a plane in the break cost (metres).
_MIN_SCALE_M = 0.001
#: Residuals beyond this many scales cost the same on both sides (outliers, joints).
_TRUNCATE = 3.0


@dataclass(frozen=True)
class EdgeFit:
    """An edge between two surfaces found by :func:`edge_between`.

    Attributes
    ----------
    line : Line2D
        The edge, oriented like the given line (surface ``A`` on its positive side).
    method : str
        ``"intersection"`` (of the two planes) or ``"break"`` (break line).
    plane_a, plane_b : Plane or list of Plane
        The surfaces on the positive / negative side of the line.
    step_m : float
        Largest height difference of the two local planes along the edge segment
        (0 for surfaces that meet).
    """

    line: Line2D
    method: str
    plane_a: Plane
    plane_b: Plane
    step_m: float


def intersection_line(p: Plane, q: Plane, *, min_gradient_diff: float = MIN_GRADIENT_DIFF
                      ) -> Line2D:
    """Plan-view line where planes ``p`` and ``q`` have the same height.

    Positive on the side where ``p`` is above ``q``.

    Raises
    ------
    GeometryError
        If the gradients differ by less than ``min_gradient_diff`` (nearly parallel
        planes: the intersection is undefined or far from the data).

    >>> flat = Plane(np.array([0.0, 0.0, 1.0]), np.zeros(3))
    >>> up = Plane(np.array([-0.1, 0.0, 1.0]), np.array([2.0, 0.0, 0.0]))
    >>> ln = intersection_line(up, flat)
    >>> round(ln.a, 6), round(ln.c, 6)
    (1.0, -2.0)
    """
    dg = p.gradient - q.gradient
    if float(np.hypot(*dg)) < min_gradient_diff:
        raise GeometryError(
            f"the planes are nearly parallel (gradients differ by {np.hypot(*dg):.4f}); "
            "their intersection is not a usable edge"
        )
    c = (p.point[2] - p.gradient @ p.point[:2]) - (q.point[2] - q.gradient @ q.point[:2])
    return Line2D(float(dg[0]), float(dg[1]), float(c))


def robust_scale(r: np.ndarray) -> float:
    """Robust standard deviation of residuals *r* about zero (1.4826 x their median
    absolute value), at least 1 mm."""
    return max(1.4826 * float(np.median(np.abs(r))), _MIN_SCALE_M)


def break_line(
    xy: np.ndarray,
    cost_a: np.ndarray,
    cost_b: np.ndarray,
    init: Line2D,
    *,
    max_shift_m: float,
    max_turn_deg: float = 12.0,
    step_deg: float = 1.0,
) -> Line2D:
    """The line minimising ``sum(cost_a[positive side]) + sum(cost_b[negative side])``.

    Candidate lines are ``init`` turned by multiples of ``step_deg`` up to
    ``max_turn_deg`` about the centroid of ``xy`` projected on ``init`` and shifted by
    at most ``max_shift_m``; for each direction every split between consecutive points
    is scored at once (sort + cumulative sum). A second pass refines the best
    direction ten times finer.

    Parameters
    ----------
    xy : (n, 2)
        Points of the band.
    cost_a, cost_b : (n,)
        Cost of explaining each point by surface ``A`` (positive side) or ``B``.
    init : Line2D
        Initial line, ``A`` on its positive side.

    Raises
    ------
    GeometryError
        With fewer than 2 points.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < 2:
        raise GeometryError(f"a break line needs at least 2 points, got {len(xy)}")
    pivot = init.project(xy.mean(axis=0))
    rel = xy - pivot
    base = float(np.arctan2(init.b, init.a))
    diff = np.asarray(cost_a, np.float64) - np.asarray(cost_b, np.float64)
    total_a = float(np.sum(cost_a))

    tol = 1e-9 * max(1.0, total_a)

    def scan(angles: np.ndarray) -> tuple[float, float]:
        # ties (plateaus of the cost: truncated residuals cost the same on both sides)
        # resolve to the middle of the tied set, so that the result does not depend
        # on the order of the points or on a mirror image of the data
        costs, cuts = np.full(len(angles), np.inf), np.zeros(len(angles))
        for i, ang in enumerate(angles):
            n = np.array([np.cos(base + ang), np.sin(base + ang)])
            w = rel @ n
            order = np.argsort(w, kind="stable")
            ws = w[order]
            # cost of the split before sorted index k: B below, A from k on
            cost = total_a + np.concatenate([[0.0], np.cumsum(-diff[order])])
            cut = np.concatenate([[ws[0] - 1e-6], 0.5 * (ws[1:] + ws[:-1]), [ws[-1] + 1e-6]])
            ok = np.flatnonzero(np.abs(cut) <= max_shift_m)
            if not len(ok):
                continue
            c = cost[ok]
            tied = ok[c <= c.min() + tol]
            costs[i], cuts[i] = float(c.min()), float(np.median(cut[tied]))
        if not np.isfinite(costs).any():
            raise GeometryError("no break line within the band")
        tied = np.flatnonzero(costs <= costs.min() + tol)
        mid = tied[len(tied) // 2]
        return float(angles[mid]), float(cuts[mid])

    turn = np.radians(max_turn_deg)
    step = np.radians(step_deg)
    k = int(round(turn / step))
    ang, _ = scan(step * np.arange(-k, k + 1))
    ang, off = scan(ang + step / 10.0 * np.arange(-10, 11))
    n = np.array([np.cos(base + ang), np.sin(base + ang)])
    return Line2D(n[0], n[1], -float(n @ pivot) - off)


def _truncated_cost(r: np.ndarray, scale: float) -> np.ndarray:
    return np.minimum((r / scale) ** 2, _TRUNCATE**2)


def split_cost(xy: np.ndarray, cost_a: np.ndarray, cost_b: np.ndarray, line: Line2D) -> float:
    """``sum(cost_a[positive side of line]) + sum(cost_b[the rest])``."""
    pos = line.side(xy) > 0
    return float(cost_a[pos].sum() + cost_b[~pos].sum())


def edge_between(
    xyz: np.ndarray,
    line: Line2D,
    segment: tuple[float, float],
    plane_a: Plane | Sequence[Plane],
    plane_b: Plane,
    *,
    band_m: float = 0.25,
    scale_a_m: float | None = None,
    scale_b_m: float | None = None,
    max_cost_gap: float = 30.0,
    prefer: str = "auto",
    max_turn_deg: float = 12.0,
) -> EdgeFit:
    """The edge between surface ``A`` (positive side of ``line``) and surface ``B``.

    The break line of the two planes is searched among the points within ``band_m``
    of ``line`` and inside ``segment``; the planes' intersection replaces it when it
    explains those points about as well: its split cost exceeds the break line's by
    at most ``max_cost_gap`` (costs are squared residuals in units of the planes'
    residual scales, truncated at 3). The intersection is then the more precise line,
    since it rests on the whole of both surfaces instead of the few points at a gentle
    edge; where the surfaces do not meet (a step) it is far off and rejected.

    Parameters
    ----------
    xyz : (n, 3)
        Points (metres); only those within the band and segment are used.
    line : Line2D
        Current estimate of the edge, ``A`` on its positive side.
    segment : (lo, hi)
        Extent of the edge along ``line.direction`` (``xy @ line.direction``), away
        from the corners where a third surface begins.
    plane_a, plane_b : Plane
        The two surfaces. ``plane_a`` may be a sequence of planes (a piecewise planar
        surface: each point costs its best plane); the break line is then the edge.
    band_m : float
        Half-width of the band of points around ``line``.
    scale_a_m, scale_b_m : float, optional
        Residual scales of the planes; default: each plane's ``rms_m``.
    max_cost_gap : float
        See above.
    prefer : {"auto", "intersection", "break"}
        ``"intersection"`` takes the intersection whenever it is defined.
    max_turn_deg : float
        Largest turn of the break line from ``line``.

    Raises
    ------
    GeometryError
        Fewer than 20 points in the band.
    """
    if prefer not in ("auto", "intersection", "break"):
        raise ValueError(f"prefer must be 'auto', 'intersection' or 'break', got {prefer!r}")
    xyz = np.asarray(xyz, dtype=np.float64)
    xy = xyz[:, :2]
    d = line.direction
    along = xy @ d
    idx = np.flatnonzero((np.abs(line.side(xy)) <= band_m) & (along >= segment[0])
                         & (along <= segment[1]))
    if len(idx) < 20:
        raise GeometryError(f"edge: {len(idx)} points in its band")
    pts = xyz[idx]
    several = not isinstance(plane_a, Plane)
    planes_a = list(plane_a) if several else [plane_a]
    sb = max(scale_b_m if scale_b_m is not None else plane_b.rms_m, _MIN_SCALE_M)
    ca = np.min([_truncated_cost(p.distance(pts), max(
        scale_a_m if scale_a_m is not None else p.rms_m, _MIN_SCALE_M)) for p in planes_a],
        axis=0)
    cb = _truncated_cost(plane_b.distance(pts), sb)
    brk = break_line(pts[:, :2], ca, cb, line, max_shift_m=band_m, max_turn_deg=max_turn_deg)
    ends = _segment_ends(brk, d, segment)
    step = float(np.max(np.abs(planes_a[0].z_at(ends) - plane_b.z_at(ends))))
    chosen, method = brk, "break"
    if prefer != "break" and not several:
        try:
            inter = intersection_line(plane_a, plane_b)
        except GeometryError:
            inter = None
        if inter is not None:
            if inter.a * brk.a + inter.b * brk.b < 0:
                inter = inter.flipped()
            near = float(np.max(np.abs(inter.side(ends)))) <= band_m
            gap = split_cost(pts[:, :2], ca, cb, inter) - split_cost(pts[:, :2], ca, cb, brk)
            if near and (prefer == "intersection" or gap <= max_cost_gap):
                chosen, method = inter, "intersection"
    log.debug("edge: %s, step %.1f mm", method, 1000 * step)
    return EdgeFit(line=chosen, method=method, plane_a=plane_a, plane_b=plane_b, step_m=step)


def _segment_ends(line: Line2D, seg_dir: np.ndarray, segment: tuple[float, float]) -> np.ndarray:
    """The points of ``line`` whose coordinate along ``seg_dir`` is ``segment[0]`` / ``[1]``."""
    d = line.direction
    p0 = line.project(np.zeros(2))
    denom = float(d @ seg_dir)
    if abs(denom) < 1e-9:
        raise GeometryError("the edge turned perpendicular to its segment")
    ts = (np.asarray(segment, dtype=np.float64) - float(p0 @ seg_dir)) / denom
    return p0 + ts[:, None] * d
