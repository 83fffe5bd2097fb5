"""The center ramp's outline P1-P4 settled on its labeled extent before measuring.

The geometry stage (:func:`rampgis.geometry.analyze_ramp`) gives corners from plane
intersections. On real scans those move far: two surfaces whose slopes differ by 7 %
meet ``dz / 0.07`` away from where they should for a plane bias ``dz``, so a 1 cm warp
of a flare shifts a side by 14 cm, and on the five Woodland ramps with field sheets the
widths came out 3-54 in too wide (one side ran up a flare). Inspectors measure the width
between the ramp's joint lines on either side, which is what the hand labels follow and
what a segmenter learns.

:func:`label_outline` keeps the geometry's frame (u along the curb, v up the ramp) and
puts each edge of the center ramp where its labeled points end, robustly: strips of
10 cm across the edge, in each the 2 % / 98 % quantiles of the center points (center
ramp and warning surface; the top edge from the center ramp alone) widened to the edge
of a uniform spread and averaged with the same estimate from the neighbouring labels'
side, and a straight line through the strips (their residual scatter
gives each edge a standard error). Both sides then take one common direction (the
center ramp's width is constant by design). The corners are the intersections of the
four lines.

On the 5 Woodland ramps with a field sheet (human labels) this gave C within
-0.94 .. +0.96 in of the inspector (C and K mean |d| 0.73 in on the 4 measured ramps)
where the plane-intersection corners erred +3 .. +54 in; see the README's accuracy table.

Examples
--------
>>> rng = np.random.default_rng(3)
>>> xy = rng.uniform([-0.8, -0.5], [2.0, 3.0], (40000, 2))
>>> inside = (xy[:, 0] > 0) & (xy[:, 0] < 1.25) & (xy[:, 1] > 0) & (xy[:, 1] < 1.8)
>>> lab = np.where(inside, 120, np.where(xy[:, 1] > 1.8, 124, 122))
>>> xyz = np.column_stack([xy, 0.07 * xy[:, 1]])
>>> rough = np.array([[-0.2, 2.0, 0], [1.6, 2.0, 0], [1.6, 0.1, 0], [-0.2, 0.1, 0],
...                   [np.nan] * 3, [np.nan] * 3])
>>> out = label_outline(xyz, lab, rough)
>>> truth = np.array([[0.0, 1.8], [1.25, 1.8], [1.25, 0.0], [0.0, 0.0]])
>>> bool(np.abs(out.corners_m[:4, :2] - truth).max() < 0.015), out.moved
(True, True)
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from rampgis.geometry.consistency import EDGE_QUANTILE, spread_edge
from rampgis.measure.frame import RampFrame, intersect
from rampgis.measure.lines import NotMeasurable
from rampgis.ramp import Component

__all__ = ["STRIP_M", "EDGE_QUANTILE", "Outline", "edge_line", "label_outline", "side_offsets_m",
           "side_turns"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Width of one strip across an edge.
STRIP_M = 0.10
#: Fewest labeled points in a strip, and fewest strips for an edge.
MIN_STRIP_POINTS = 12
MIN_STRIPS = 3
#: Fewest flare (or, for the top edge, landing) points beyond a strip of a side or the
#: top edge that refine it. With 12, the strips' own count, a 10 cm strip of a 300-500
#: pts/m2 crop rarely had them (about 7 lie within reach at 300), the center labels
#: alone were left, and on synthetic ramps the settled widths came out 1.0 in (500
#: pts/m2) to 2.3 in (300) too narrow and the landing depth 1.6 in too long (300); with 4
#: the width bias is 0.04 in at 500 and -0.5 in at 300, the depth's 0.85 in at 300,
#: unchanged at 1 000 and up. The bottom edge keeps :data:`MIN_STRIP_POINTS`: beyond it
#: lie the curb face and the gutter lip, whose few labeled points turned the bottom edge
#: of woodlandADA_r8 by 11.6 degrees against the top.
MIN_SIDE_OTHER_POINTS = 4
#: Reach beyond a strip's edge of the other labels' points that refine it.
OTHER_REACH_M = 0.25
#: Strips start this far inside the other two edges (the corners' neighbourhood mixes
#: components).
STRIP_INSET = 0.1

_CENTER = (int(Component.CENTER), int(Component.WARNING))
_EDGES = ("left", "right", "bottom", "top")
#: Labels whose points bound the center ramp (flares, landing, gutter).
_NEIGHBOURS = (int(Component.LEFT_FLARE), int(Component.RIGHT_FLARE),
               int(Component.LANDING), int(Component.GUTTER))


@dataclass(frozen=True)
class Outline:
    """The settled outline.

    Attributes
    ----------
    corners_m : (6, 3) float64
        P1..P6: P1-P4 on the labeled edges (heights of the nearest points), P5 and P6
        as given.
    moved : bool
        Whether any edge was taken from the labels.
    edges : dict
        Edge name -> ``(c0, c1)``: ``u = c0 + c1 v`` (sides) or ``v = c0 + c1 u``
        (bottom, top) in the input corners' frame (relative to the input P4).
    edge_se_m : dict
        Edge name -> standard error of the edge's position at its middle (metres).
    edge_turn_se : dict
        Edge name -> standard error of its direction ``c1`` (metres across per metre
        along); for the sides that of their common direction.
    notes : dict
        Edge name -> why it was kept from the input corners.
    """

    corners_m: np.ndarray
    moved: bool
    edges: dict = field(default_factory=dict)
    edge_se_m: dict = field(default_factory=dict)
    edge_turn_se: dict = field(default_factory=dict)
    notes: dict = field(default_factory=dict)


def edge_line(
    along: np.ndarray, across: np.ndarray, span: tuple[float, float], upper: bool,
    other_along: np.ndarray | None = None, other_across: np.ndarray | None = None,
    min_other: int = MIN_STRIP_POINTS,
) -> tuple[np.ndarray, float] | None:
    """Line ``across = c0 + c1 along`` through the edge of a labeled point set.

    Parameters
    ----------
    along, across : (n,) arrays
        Coordinates of the labeled points along and across the edge.
    span : (lo, hi)
        Range of *along* the strips cover.
    upper : bool
        The edge bounds the points from above (``True``) or below in *across*.
    other_along, other_across : (m,) arrays, optional
        Points of other labels: where *min_other* of them lie within
        :data:`OTHER_REACH_M` beyond a strip's edge, their own edge (estimated the same
        way from the other side) is averaged in. The label boundary lies between the
        last point of one label and the first of the next, so each side alone sits
        inside by part of the point spacing (-0.6 in on the width of synthetic ramps
        at 1 500 pts/m2); the two biases cancel.
    min_other : int
        Fewest such points per strip (default :data:`MIN_STRIP_POINTS`;
        :data:`MIN_SIDE_OTHER_POINTS` for the side and top edges).

    Returns
    -------
    ((2,) coefficients, standard error at mid-span in metres), or ``None`` with fewer
    than :data:`MIN_STRIPS` strips of :data:`MIN_STRIP_POINTS` points.

    >>> rng = np.random.default_rng(0)
    >>> a, c = rng.uniform(0, 2, 6000), rng.uniform(0, 1.2, 6000)
    >>> coef, se = edge_line(a, c, (0.2, 1.8), upper=True)
    >>> bool(abs(coef[0] - 1.2) < 0.01), bool(abs(coef[1]) < 0.01), se < 0.005
    (True, True, True)
    """
    fit = _edge_fit(along, across, span, upper, other_along, other_across, min_other)
    return None if fit is None else (fit[0], fit[1])


def _edge_fit(
    along: np.ndarray, across: np.ndarray, span: tuple[float, float], upper: bool,
    other_along: np.ndarray | None = None, other_across: np.ndarray | None = None,
    min_other: int = MIN_STRIP_POINTS,
) -> tuple[np.ndarray, float, float] | None:
    """:func:`edge_line` with the standard error of the direction ``c1`` as well."""
    lo, hi = span
    n = int(np.floor((hi - lo) / STRIP_M))
    if n < 1:
        return None
    centers, edges = [], []
    for j in range(n):
        a0 = lo + j * STRIP_M
        s = (along >= a0) & (along < a0 + STRIP_M)
        if s.sum() < MIN_STRIP_POINTS:
            continue
        edge = spread_edge(across[s], upper)
        if other_along is not None:
            o = other_across[(other_along >= a0) & (other_along < a0 + STRIP_M)]
            o = o[np.abs(o - edge) < OTHER_REACH_M]
            o = o[o > np.median(across[s])] if upper else o[o < np.median(across[s])]
            if len(o) >= min_other:
                edge = 0.5 * (edge + spread_edge(o, not upper))
        centers.append(a0 + 0.5 * STRIP_M)
        edges.append(edge)
    if len(centers) < MIN_STRIPS:
        return None
    t, e = np.array(centers), np.array(edges)
    x = np.column_stack([np.ones_like(t), t])
    coef, *_ = np.linalg.lstsq(x, e, rcond=None)
    r = e - x @ coef
    sigma2 = float(r @ r) / max(len(t) - 2, 1)
    cov = np.linalg.inv(x.T @ x) * sigma2
    mid = np.array([1.0, 0.5 * (lo + hi)])
    return (coef, float(np.sqrt(max(mid @ cov @ mid, 0.0))),
            float(np.sqrt(max(cov[1, 1], 0.0))))


def label_outline(xyz_m: np.ndarray, labels: np.ndarray, corners_m: np.ndarray) -> Outline:
    """P1-P4 moved onto the labeled center ramp's edges (see the module docstring).

    An edge the labels do not show (too few center points near it) keeps the input
    corners' edge, with a note. Corners that do not give a frame are returned as given.
    """
    c = np.asarray(corners_m, dtype=np.float64).copy()
    try:
        frame = RampFrame.from_corners(c)
    except NotMeasurable as exc:
        return Outline(corners_m=c, moved=False, notes={"all": str(exc)})
    xyz = np.asarray(xyz_m, dtype=np.float64)
    lab = np.asarray(labels)
    uv = frame.to_uv(xyz)
    q = frame.to_uv(c[:4, :2])  # P1..P4 in the frame
    corner_lines = {
        "left": _through(q[3], q[0], 0), "right": _through(q[2], q[1], 0),
        "bottom": _through(q[3], q[2], 1), "top": _through(q[0], q[1], 1),
    }
    center = np.isin(lab, _CENTER)
    ramp_only = lab == int(Component.CENTER)
    edges, ses, turns, notes = {}, {}, {}, {}
    if center.sum() >= MIN_STRIPS * MIN_STRIP_POINTS:
        cu, cv = uv[center, 0], uv[center, 1]
        other = ~center & np.isin(lab, _NEIGHBOURS)
        ou, ov = uv[other, 0], uv[other, 1]
        u_lo, u_hi = np.quantile(cu, [EDGE_QUANTILE, 1 - EDGE_QUANTILE])
        v_lo, v_hi = np.quantile(cv, [EDGE_QUANTILE, 1 - EDGE_QUANTILE])
        du, dv = STRIP_INSET * (u_hi - u_lo), STRIP_INSET * (v_hi - v_lo)
        for name, along, across, span, upper in (
            ("left", cv, cu, (v_lo + dv, v_hi - dv), False),
            ("right", cv, cu, (v_lo + dv, v_hi - dv), True),
            ("bottom", cu, cv, (u_lo + du, u_hi - du), False),
        ):
            side = name in ("left", "right")
            o_al, o_ac = (ov, ou) if side else (ou, ov)
            fit = _edge_fit(along, across, span, upper, o_al, o_ac,
                            MIN_SIDE_OTHER_POINTS if side else MIN_STRIP_POINTS)
            if fit is not None:
                edges[name], ses[name], turns[name] = fit
        if ramp_only.sum() >= MIN_STRIPS * MIN_STRIP_POINTS:
            land = lab == int(Component.LANDING)
            fit = _edge_fit(uv[ramp_only, 0], uv[ramp_only, 1], (u_lo + du, u_hi - du), True,
                            uv[land, 0], uv[land, 1], MIN_SIDE_OTHER_POINTS)
            if fit is not None:
                edges["top"], ses["top"], turns["top"] = fit
    if "left" in edges and "right" in edges:
        _common_direction(edges, (v_lo + dv, v_hi - dv))
        common = 0.5 * float(np.hypot(turns["left"], turns["right"]))
        turns["left"] = turns["right"] = common
    for name in _EDGES:
        if name not in edges:
            notes[name] = "the labels do not show this edge: the geometry's edge is kept"
    lines = {k: edges.get(k, corner_lines[k]) for k in _EDGES}
    try:
        uv_corners = np.array([_meet(lines["left"], lines["top"]),
                               _meet(lines["right"], lines["top"]),
                               _meet(lines["right"], lines["bottom"]),
                               _meet(lines["left"], lines["bottom"])])
    except NotMeasurable as exc:
        return Outline(corners_m=c, moved=False, notes={"all": str(exc)})
    xy = frame.xy(4) + uv_corners[:, :1] * frame.u_hat + uv_corners[:, 1:] * frame.v_hat
    tree = cKDTree(xyz[:, :2])
    _, nn = tree.query(xy, k=min(8, len(xyz)))
    z = np.median(xyz[np.atleast_2d(nn), 2], axis=1)
    out = c.copy()
    out[:4, :2] = xy
    out[:4, 2] = z
    log.debug("outline from labels: %s; kept: %s", sorted(edges), sorted(notes))
    return Outline(corners_m=out, moved=bool(edges), edges=edges, edge_se_m=ses,
                   edge_turn_se=turns, notes=notes)


def _side_lines(corners_m: np.ndarray, other_m: np.ndarray):
    """``{side: (line of corners_m, line of other_m, middle v)}`` in the frame of
    *corners_m*, lines as ``u = c0 + c1 v`` (``None`` without a frame)."""
    a = np.full((6, 3), np.nan)
    a[:4] = np.asarray(corners_m, dtype=np.float64)[:4]
    b = np.asarray(other_m, dtype=np.float64)[:4, :2]
    if not (np.isfinite(a[:4]).all() and np.isfinite(b).all()):
        return None
    try:
        frame = RampFrame.from_corners(a)
    except NotMeasurable:
        return None
    q, r = frame.to_uv(a[:4, :2]), frame.to_uv(b)
    return {name: (_through(q[i], q[j], 0), _through(r[i], r[j], 0), 0.5 * (q[i][1] + q[j][1]))
            for name, (i, j) in (("left", (3, 0)), ("right", (2, 1)))}


def side_offsets_m(corners_m: np.ndarray, other_m: np.ndarray) -> dict[str, float]:
    """How far apart two outlines' sides are: ``"left"`` (P4-P1) and ``"right"`` (P3-P2).

    Each value is the distance in metres across the side, in the frame of *corners_m*,
    between its side and the same side of *other_m*, at the middle of its side (NaN
    when either outline gives no frame or line).

    >>> a = np.array([[0, 1.5, 0], [1.2, 1.5, 0], [1.2, 0, 0], [0, 0, 0.0]])
    >>> b = a.copy(); b[[1, 2], 0] += 0.05; b[[0, 3], 0] -= 0.02
    >>> {k: round(v, 3) for k, v in side_offsets_m(a, b).items()}
    {'left': 0.02, 'right': 0.05}
    """
    lines = _side_lines(corners_m, other_m)
    if lines is None:
        return {"left": float("nan"), "right": float("nan")}
    return {k: float(abs((la[0] + la[1] * v) - (lb[0] + lb[1] * v)))
            for k, (la, lb, v) in lines.items()}


def side_turns(corners_m: np.ndarray, other_m: np.ndarray) -> dict[str, float]:
    """How much two outlines' sides differ in direction (metres across per metre along,
    in the frame of *corners_m*; NaN without a frame).

    >>> a = np.array([[0, 1.5, 0], [1.2, 1.5, 0], [1.2, 0, 0], [0, 0, 0.0]])
    >>> b = a.copy(); b[1, 0] += 0.03                       # P2 out: the right side turns
    >>> {k: round(v, 3) for k, v in side_turns(a, b).items()}
    {'left': 0.0, 'right': 0.02}
    """
    lines = _side_lines(corners_m, other_m)
    if lines is None:
        return {"left": float("nan"), "right": float("nan")}
    return {k: float(abs(la[1] - lb[1])) for k, (la, lb, _) in lines.items()}


def _common_direction(edges: dict, span: tuple[float, float]) -> None:
    """Turn both sides to their mean direction about their mid-span points: the center
    ramp's width is constant by design, and one direction from both sides halves the
    angular noise of each (it matters most for the landing width K, measured on the
    sides carried up beyond the ramp)."""
    mid = 0.5 * (span[0] + span[1])
    c1 = 0.5 * (edges["left"][1] + edges["right"][1])
    for side in ("left", "right"):
        c0, s1 = edges[side]
        edges[side] = np.array([c0 + (s1 - c1) * mid, c1])


def _through(p: np.ndarray, q: np.ndarray, across_axis: int) -> np.ndarray:
    """``(c0, c1)`` of the line through *p*, *q* with ``x[across] = c0 + c1 x[along]``."""
    a = 1 - across_axis
    d = q[a] - p[a]
    c1 = (q[across_axis] - p[across_axis]) / (d if abs(d) > 1e-9 else 1e-9)
    return np.array([p[across_axis] - c1 * p[a], c1])


def _meet(side: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Intersection (u, v) of a side ``u = s0 + s1 v`` and an end ``v = e0 + e1 u``."""
    return intersect([side[0], 0.0], [side[1], 1.0], [0.0, end[0]], [1.0, end[1]])
