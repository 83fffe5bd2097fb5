"""Flare slopes D1 (left, P4 -> P5) and E1 (right, P3 -> P6) along the curb.

The reference line is the flare's bottom edge on the curb line, from P4 (P3) as far as
P5 (P6) reaches along it. Its direction (``params.flare_line``): by default the flare's
own front edge, fitted through the front-most labeled flare points (:func:`front_edge`),
where the inspector lays the level ("directly along that edge", the field protocol). A
flare at a curb return does not run along the center ramp's bottom edge: on the real
ramps of the field sheet its front edge turns 5-13 degrees up the ramp, and the outer
corner (the flare's extreme point) lies below that edge. Without labels, or where the
edge cannot be fitted, the line runs along the curb (``params.along_frame``) or
straight to P5 (P6) (the paper). A flare's outer corner is the least certain corner, and a line
pointing up the flare would add the running slope to the flare slope. Only the points
on the flare's side of the line are used (the other side is gutter, a different surface), and, when
labels are given, only the flare's own points (122 left, 123 right) if enough carry them.

Standard error: the line fit's (:attr:`rampgis.measure.lines.LineFit.slope_se`) and
what the uncertain direction of the line adds (:func:`direction_se`): the flare rises
up the ramp as well as along the curb, so a line turned by ``da`` reads its slope
across (the fit's :attr:`~rampgis.measure.lines.LineFit.cross_slope`, about the running
slope) times ``da``. The turn comes from the two ends' positions across the line: the
inner corner P4 / P3 from the bottom edge's standard error where the outline gives one,
the outer corner P5 / P6 (an extreme labeled point) from the point spacing ``s`` as
``s / sqrt(12)``, the standard deviation of a position known to one spacing. End to
end on 40 synthetic ramps (outline settled on the labels) the D and E errors follow
that term (correlation 0.76), and the truth lies within 2 SE for 0.78-0.80 of them with
the fit's error alone, 0.95 with the direction's.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from rampgis.geometry.planar import robust_scale
from rampgis.measure.frame import RampFrame
from rampgis.measure.lines import PointIndex, RefLine
from rampgis.measure.params import MeasureParams
from rampgis.measure.result import Measurements
from rampgis.ramp import Component

__all__ = ["MIN_FLARE_M", "EDGE_BIN_M", "EDGE_MAX_TURN_DEG", "FrontEdge", "direction_se",
           "flare_reference_lines", "front_edge", "measure_flares"]

#: A flare whose outer corner reaches less than this along the curb is not measured.
MIN_FLARE_M = 0.1

#: Length of the bins along a flare in which its front-most labeled points are taken.
EDGE_BIN_M = 0.05

#: A fitted front edge turned more than this from the corners' line is not used (labels
#: that spill along the gutter or the curb would turn it).
EDGE_MAX_TURN_DEG = 25.0

#: Fewest bins with points, and shortest extent along the flare, of a front-edge fit.
_EDGE_MIN_BINS = 8
_EDGE_MIN_EXTENT_M = 0.4


@dataclass(frozen=True)
class FrontEdge:
    """A flare's front edge in plan view.

    Attributes
    ----------
    direction : (2,) float64
        Unit vector along the edge, from the inner corner outward.
    turn_se : float
        Standard error of the edge's direction (metres across per metre along).
    n_bins : int
        Bins whose front-most points the edge was fitted through.
    """

    direction: np.ndarray
    turn_se: float
    n_bins: int


def front_edge(xy_m: np.ndarray, start, end, side: int) -> FrontEdge | None:
    """Fit the front edge of a flare through its front-most points.

    *xy_m* are the flare's points in plan (local metres), *start* / *end* the inner and
    outer corners, *side* the side of start->end the flare lies on (``+1`` left,
    ``-1`` right). Along start->end the points are binned every :data:`EDGE_BIN_M`; in
    each bin the point nearest the front (least far to *side*) marks the edge, and a
    line is fitted through those marks, dropping marks more than three robust standard
    deviations off it (a stray label) and refitting until none is dropped (a mark once
    dropped stays dropped, so the loop ends). ``None`` when fewer than
    8 bins over 0.4 m hold points, or the edge turns more than
    :data:`EDGE_MAX_TURN_DEG` from start->end.

    >>> s, t = np.meshgrid(np.linspace(0, 1.2, 61), np.linspace(0, 0.6, 31))
    >>> s, t = s.ravel(), t.ravel()
    >>> keep = t >= 0.1 * s                      # front edge rises 0.1 m per metre
    >>> xy = np.column_stack([s[keep], t[keep]])
    >>> e = front_edge(xy, (0.0, 0.0), (1.2, 0.0), side=1)
    >>> round(float(np.degrees(np.arctan2(e.direction[1], e.direction[0]))), 1)  # 5.7 true
    5.6
    """
    a = np.asarray(start, dtype=np.float64)
    d = np.asarray(end, dtype=np.float64) - a
    length = float(np.hypot(*d))
    xy = np.asarray(xy_m, dtype=np.float64)
    if length <= 0 or len(xy) == 0:
        return None
    d = d / length
    n = side * np.array([-d[1], d[0]])  # toward the flare
    q = xy - a
    s, t = q @ d, q @ n
    inside = (s >= 0) & (s <= length)
    if not inside.any():
        return None
    s, t = s[inside], t[inside]
    k = np.floor(s / EDGE_BIN_M).astype(np.int64)
    order = np.lexsort((t, k))
    first = np.ones(len(order), dtype=bool)
    first[1:] = k[order][1:] != k[order][:-1]
    ms, mt = s[order][first], t[order][first]
    if len(ms) < _EDGE_MIN_BINS or np.ptp(ms) < _EDGE_MIN_EXTENT_M:
        return None
    keep = np.ones(len(ms), dtype=bool)
    while True:  # drop only: ends within len(ms) rounds
        slope, icpt = np.polyfit(ms[keep], mt[keep], 1)
        r = mt - (slope * ms + icpt)
        scale = robust_scale(r[keep])
        new = keep & (np.abs(r) <= 3.0 * scale)
        if new.sum() < _EDGE_MIN_BINS or new.sum() == keep.sum():
            break
        keep = new
    if np.degrees(np.arctan(abs(slope))) > EDGE_MAX_TURN_DEG:
        return None
    sk = ms[keep]
    spread = float(np.sum((sk - sk.mean()) ** 2))
    dof = max(int(keep.sum()) - 2, 1)
    turn_se = float(np.sqrt(np.sum(r[keep] ** 2) / dof / spread)) if spread > 0 else 0.0
    direction = d + slope * n
    return FrontEdge(direction / np.hypot(*direction), turn_se, int(keep.sum()))

_FLARES = (("D1", 4, 5, Component.LEFT_FLARE), ("E1", 3, 6, Component.RIGHT_FLARE))

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


def _side(a, b, frame: RampFrame) -> int:
    """The side of a->b the flare lies on: up the ramp (+v) from its bottom edge."""
    left_normal = np.array([-(b - a)[1], (b - a)[0]])
    return 1 if left_normal @ frame.v_hat > 0 else -1


def flare_reference_lines(
    frame: RampFrame, labels: np.ndarray | None, params: MeasureParams,
    xy_m: np.ndarray | None = None, edges: dict | None = None,
) -> dict[str, RefLine]:
    """Reference lines ``"D1"`` and ``"E1"`` for the flares whose outer corner was found
    (and lies at least :data:`MIN_FLARE_M` beyond the center ramp along the curb).

    With ``params.flare_line == "edge"``, labels and the points' plan coordinates
    *xy_m*, a line runs along the flare's fitted front edge (:func:`front_edge`) as far
    as the outer corner reaches along it; *edges*, if given, receives each
    :class:`FrontEdge` used."""
    out = {}
    for name, inner, outer, code in _FLARES:
        if not frame.has(outer):
            continue
        a, b = frame.xy(inner), frame.xy(outer)
        outward = -1.0 if name == "D1" else 1.0  # left flare lies in -u, right in +u
        reach = float((b - a) @ frame.u_hat) * outward
        if reach < MIN_FLARE_M:
            continue
        pool = None
        if labels is not None:
            mask = labels == int(code)
            if mask.sum() >= params.min_points:
                pool = mask
        edge = None
        if params.flare_line == "edge" and pool is not None and xy_m is not None:
            edge = front_edge(xy_m[pool], a, b, _side(a, b, frame))
            if edge is None:
                log.debug("%s: no front edge fitted, line to the corner", name)
        if edge is not None:
            b = a + float((b - a) @ edge.direction) * edge.direction
            if edges is not None:
                edges[name] = edge
        elif params.along_frame:
            b = a + outward * reach * frame.u_hat
        out[name] = RefLine(a, b, side=_side(a, b, frame), pool=pool)
    return out


def direction_se(fit, ref: RefLine, params: MeasureParams,
                 inner_se_m: float | None = None) -> float | None:
    """The slope error (fraction) a flare line's uncertain direction adds (module notes).

    ``None`` when the fit has no slope across (the ``"svd"`` line model) or no points.

    >>> from rampgis.measure.lines import LineFit
    >>> fit = LineFit(np.zeros((2, 3)), 0.07, 1.5, n_points=600, n_iter=2,
    ...               half_width_m=0.1, cross_slope=-0.08)
    >>> ref = RefLine((0.0, 0.0), (1.5, 0.0), side=1)
    >>> round(direction_se(fit, ref, MeasureParams()) * 100, 3)  # percent
    0.034
    >>> round(direction_se(fit, ref, MeasureParams(), inner_se_m=0.01) * 100, 3)
    0.058
    """
    if fit.cross_slope is None or fit.n_points < 1 or not fit.half_width_m > 0:
        return None
    run = max(ref.length_m - 2 * params.end_trim_m, 1e-3)
    area = fit.half_width_m * run * (1 if ref.side else 2)
    spacing = float(np.sqrt(area / fit.n_points))
    outer = spacing / np.sqrt(12.0)
    inner = outer if inner_se_m is None else float(inner_se_m)
    return abs(fit.cross_slope) * float(np.hypot(inner, outer)) / ref.length_m


def measure_flares(
    index: PointIndex,
    frame: RampFrame,
    params: MeasureParams,
    out: Measurements,
    labels: np.ndarray | None = None,
    inner_se_m: float | None = None,
) -> None:
    """Measure D1 and E1 into *out*; *inner_se_m*: standard error of the inner corners'
    position across the flare lines (the bottom edge's, metres), ``None`` if unknown."""
    edges: dict[str, FrontEdge] = {}
    refs = flare_reference_lines(frame, labels, params, index.xyz[:, :2], edges)
    for name, _, outer, _ in _FLARES:
        if name not in refs:
            reason = (f"flare corner P{outer} not found" if not frame.has(outer) else
                      f"flare corner P{outer} does not lie beyond the center ramp along the "
                      "curb")
            out.missing([name], reason)
            continue
        fit = out.measure(index, refs[name], params, slope=name)
        if fit is None:
            continue
        if name in edges:  # the fitted edge's direction, not the corners'
            if fit.cross_slope is not None:
                out.widen_se(name, abs(fit.cross_slope) * edges[name].turn_se)
            continue
        extra = direction_se(fit, refs[name], params, inner_se_m)
        if extra is not None:
            out.widen_se(name, extra)
