"""Top landing: cross slopes I1-I3, slopes J1-J3, widths K1-K3 and depths L1-L3.

The landing has no drawn edge. Following the paper, the search starts on the top edge
P1-P2 and runs away from the ramp until the surface slope breaks
(:func:`rampgis.measure.profile.extend_edge`), here from each of the three reference
positions (1/10, 5/10, 9/10 of the edge) perpendicular to the edge. Then, as on the
form:

* J lines run from those positions perpendicular to the top edge to their own break:
  their slopes are J, their lengths the depths L;
* I lines run parallel to the top edge at 1/10, 5/10, 9/10 of the mean depth, between
  the center ramp's side edges extended: their slopes are I, their lengths the widths
  K (the paper's minimal landing: the ramp's width carried up).

Where the ramp still rises past the corners' top edge (the search finds a first piece
steeper than the landing, see :mod:`rampgis.measure.profile`) the J line and the depth
L start where the ramp ends. A depth is only a number when the landing's end was seen:
where the landing runs to the end of the data (the crop ends, or a gap in the points)
L is ``None`` with that reason and the distance it is level for at least (before: that
distance was reported as the depth, e.g. 79-111 in on 9 of the 13 measured real
crops, with a note); its J, I and K lines still measure the part in the data.

With labels, the landing also ends where its labeled points (124) end along each J line,
when that end lies inside the data (:func:`labeled_landing_end`): the annotation
follows the sidewalk as far as it looks like the landing (a joint, a change of surface
or of the walk's direction ends it, none of which is a slope break; and joint lines
across the walk read as slope breaks): the depth is the labeled end where no break was
found or the break comes first, else the break. On the Woodland ramps with field
sheets, one landing ran 119 in without a slope break where the inspector taped 83-88 in
and the labels end at 83-87 in; on another the labels stop at 63 in and the break at
90-101 in agrees with the tape (96-110 in).

Standard errors: the slopes' are their line fits'; a width K's comes from the two side
edges it ends on, as for C (:mod:`rampgis.measure.center`: parallel sides, so only their
offsets count). A depth L's combines the top edge's at the J line's position (its
offset's standard error and, away from its middle, its direction's) with that of where
the landing ends: for a labeled end, the standard error of the sample quantile that
places it (:func:`labeled_end_se`); for a slope break, that of the knot of a
continuous two-piece line fitted to the profile's points around it
(:func:`break_se`). A depth whose landing starts past the top edge (the ramp still
rises there) has none: that start is a boundary between profile pieces placed
without an uncertainty.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from rampgis.geometry.consistency import spread_edge
from rampgis.measure.frame import RampFrame, intersect
from rampgis.measure.lines import NotMeasurable, PointIndex, RefLine, rejection_factor
from rampgis.measure.params import MeasureParams, surface_params
from rampgis.measure.profile import Break, Extension, extend_edge, height_profile
from rampgis.measure.result import Measurements
from rampgis.measure.segments import hinge_fit
from rampgis.ramp import Component
from rampgis.units import inches_to_m, m_to_inches

__all__ = [
    "landing_names",
    "runs_past_reason",
    "find_landing",
    "labeled_landing_end",
    "labeled_surface_end",
    "with_labeled_ends",
    "labeled_end_se",
    "break_se",
    "parallel_lines",
    "landing_reference_lines",
    "measure_landing",
]


def landing_names(params: MeasureParams) -> list[str]:
    """Form names the landing fills."""
    n = range(1, len(params.fractions) + 1)
    return [f"{k}{i}" for k in "IJKL" for i in n]


def runs_past_reason(br: Break) -> str:
    """Why a depth is not known: the landing's end is not in the data.

    >>> runs_past_reason(Break(d_m=2.0, z_m=0.0, found=False, slope_before=0.0, end_m=2.0))
    'the landing runs past the crop: no slope break in the 79 in of data beyond the top edge'
    """
    where = "a gap in the points (occlusion)" if br.end_gap else "the crop"
    return (f"the landing runs past {where}: no slope break in the "
            f"{m_to_inches(br.end_m):.0f} in of data beyond the top edge")


def find_landing(index: PointIndex, frame: RampFrame, params: MeasureParams) -> Extension | None:
    """The landing beyond the top edge P1-P2, or ``None`` without points there."""
    return extend_edge(index, frame.corner(1), frame.corner(2), frame.outward_top(), params,
                       min_change=params.landing_slope_break, surface="landing")


#: Half-width of the strip around a J line whose labeled points give the landing's end.
LABEL_STRIP_M = 0.05
#: A labeled end this close to the end of the data is the crop's end, not the landing's.
LABEL_END_MARGIN_M = inches_to_m(3.0)


#: Quantile of the labeled landing points along a J line taken as the landing's end.
LABEL_END_QUANTILE = 0.99


def labeled_end_se(along_m: np.ndarray, q: float = LABEL_END_QUANTILE) -> float:
    """Standard error (metres) of the *q* quantile of points spread evenly along a line.

    The sample quantile of ``n`` points has standard error ``sqrt(q (1 - q) / n) / f``
    with ``f`` the density at it; for an even spread from the first point over the
    extent ``(end - first) / q`` (the quantile's own estimate) ``f`` is one over that
    extent.

    >>> round(labeled_end_se(np.linspace(0.0, 1.0, 101)), 4)
    0.0099
    """
    a = np.asarray(along_m, dtype=np.float64)
    end = float(np.quantile(a, q))
    extent = (end - float(a.min())) / q
    return float(extent * np.sqrt(q * (1.0 - q) / len(a)))


def labeled_surface_end(
    index: PointIndex, labels: np.ndarray, ext: Extension, i: int,
    code: int = int(Component.LANDING),
) -> tuple[float, float] | None:
    """``(end, its standard error)`` in metres along the *i*-th search of *ext* of the
    points labeled *code* (the landing by default, the gutter pan for 125); ``None``
    as for :func:`labeled_landing_end`."""
    o, d = ext.origin(i), ext.outward
    reach = float(np.max(ext.depths_m)) + 3.0
    near = index.near_segment(o, o + reach * d, LABEL_STRIP_M)
    rel = index.xyz[near, :2] - o
    along = rel @ d
    across = np.abs(rel @ np.array([-d[1], d[0]]))
    strip = (across <= LABEL_STRIP_M) & (along > 0)
    land = strip & (labels[near] == int(code))
    if land.sum() < 10:
        return None
    end = float(np.quantile(along[land], LABEL_END_QUANTILE))
    if float(along[strip].max()) - end < LABEL_END_MARGIN_M:
        return None
    # The quantile sits short of the labels' end by about 1 - q of the depth; the edge of
    # the landing's uniform spread, averaged with the lower edge of the points beyond it
    # (the two one-sided biases cancel, as for the outline's sides), does not.
    upper = spread_edge(along[land], True)
    beyond = strip & ~land & (along > end)
    if beyond.sum() >= 10:
        upper = 0.5 * (upper + spread_edge(along[beyond], False))
    return upper, labeled_end_se(along[land])


def labeled_landing_end(
    index: PointIndex, labels: np.ndarray, ext: Extension, i: int
) -> float | None:
    """Distance (metres, from the top edge) at which the labeled landing ends along the
    *i*-th J line, or ``None`` when fewer than 10 landing points lie on it or the
    labels run to the end of the data (within :data:`LABEL_END_MARGIN_M`)."""
    got = labeled_surface_end(index, labels, ext, i)
    return None if got is None else got[0]


#: Reach of the profile points around a slope break that place its knot.
BREAK_WINDOW_M = 1.0
#: Step of the finite difference of the residual sum over the knot.
_KNOT_H_M = 0.005


def break_se(index: PointIndex, ext: Extension, i: int, params: MeasureParams
             ) -> float | None:
    """Standard error (metres) of where the *i*-th search of *ext* breaks.

    The points of the search's corridor within :data:`BREAK_WINDOW_M` of the break
    (not before the surface's start) are fitted with a continuous two-piece line with
    its knot at the break (:func:`rampgis.measure.segments.hinge_fit`; points more
    than ``reject_m`` off are dropped and the fit repeated); the knot's standard error
    is ``sqrt(2 sigma^2 / S'')``, ``S''`` the curvature of the residual sum of squares
    over the knot position (the profile likelihood's), scaled by
    :func:`rampgis.measure.lines.rejection_factor`. ``None`` where the break was not
    found, too few points lie on either side, or the residual sum has no minimum
    there (a step rather than a fold: its position is not a knot's).
    """
    br = ext.breaks[i]
    if not br.found:
        return None
    prof = height_profile(index, ext.origin(i), ext.outward, params)
    k = float(br.d_m)
    sel = (prof.d >= max(br.start_m, k - BREAK_WINDOW_M)) & (prof.d <= k + BREAK_WINDOW_M)
    d, z, lat = prof.d[sel], prof.z[sel], prof.lat[sel]
    for _ in range(2):
        if min(int((d < k).sum()), int((d >= k).sum())) < params.min_points:
            return None
        _, coef, _ = hinge_fit(d, z, np.array([k]), lat)
        res = z - (coef[0] + coef[1] * d + coef[2] * np.maximum(0.0, d - k) + coef[3] * lat)
        keep = np.abs(res) <= params.reject_m
        if keep.all():
            break
        d, z, lat = d[keep], z[keep], lat[keep]
    h = _KNOT_H_M
    s_m, s_0, s_p = (hinge_fit(d, z, np.array([x]), lat)[2] for x in (k - h, k, k + h))
    curv = (s_m - 2 * s_0 + s_p) / h**2
    n = len(d)
    if not curv > 0 or n <= 4:
        return None
    sigma2 = s_0 / (n - 4)
    res = z - (coef[0] + coef[1] * d + coef[2] * np.maximum(0.0, d - k) + coef[3] * lat)
    return float(np.sqrt(2.0 * sigma2 / curv) * rejection_factor(res, params.reject_m))


def with_labeled_ends(index: PointIndex, labels: np.ndarray | None, ext: Extension,
                      code: int = int(Component.LANDING)
                      ) -> tuple[Extension, list[float | None]]:
    """*ext* whose searches end at the end of the points labeled *code* (the landing by
    default, the gutter pan for 125) where no slope break was found or the break comes
    before it (a joint line in the walk, a pan's own curvature, reads as a break), and per
    search the standard error of the labeled end taken (``None`` where none was). The
    surface beyond starts at the labeled end, unless the kept break's starts further."""
    if labels is None:
        return ext, [None] * len(ext.breaks)
    breaks, used = [], []
    for i, br in enumerate(ext.breaks):
        got = labeled_surface_end(index, labels, ext, i, code)
        end = None if got is None else got[0]
        take = end is not None and end > br.start_m and (not br.found or end > br.d_m)
        if take:
            beyond = br.next_start_m if np.isfinite(br.next_start_m) else end
            br = dataclasses.replace(br, d_m=end, found=True, next_start_m=max(beyond, end))
        breaks.append(br)
        used.append(got[1] if take else None)
    return dataclasses.replace(ext, breaks=tuple(breaks)), used


def _edge_se_at(edge_se_m: Mapping[str, float | None], turn_se: Mapping[str, float | None],
                name: str, offset_m: float) -> float | None:
    """Standard error across edge *name* at *offset_m* from its middle (metres)."""
    se = edge_se_m.get(name)
    if se is None:
        return None
    turn = turn_se.get(name)
    return float(np.hypot(se, offset_m * turn)) if turn is not None else None


def parallel_lines(
    frame: RampFrame, ext: Extension, fractions, sides: tuple[tuple, tuple]
) -> list[RefLine]:
    """Lines parallel to the edge of *ext* at *fractions* of its mean extent (from the
    mean start of the surface to its mean depth).

    Each runs between the two side edges of the center ramp, given as corner pairs
    (e.g. ``((4, 1), (3, 2))``) or as plan lines ``(point, direction)``, extended as
    far as needed.
    """
    left, right = (frame.edge(*s) if np.ndim(s[0]) == 0 else s for s in sides)
    edge_dir = ext.near[1, :2] - ext.near[0, :2]
    d0 = ext.mean_start_m
    out = []
    for f in fractions:
        q = ext.near[0, :2] + (d0 + f * (ext.mean_depth_m - d0)) * ext.outward
        start = intersect(q, edge_dir, *left)
        end = intersect(q, edge_dir, *right)
        out.append(RefLine(start, end, start_bound=left, end_bound=right))
    return out


def landing_reference_lines(
    frame: RampFrame, landing: Extension, params: MeasureParams,
    sides: tuple[tuple, tuple] | None = None,
) -> dict[str, RefLine]:
    """Reference lines ``"I1"``.. (parallel to the top edge) and ``"J1"``.. (across it).

    The I lines (and the widths K) end on *sides*, the left and right edges of the
    center ramp as plan lines ``(point, direction)`` extended (default the corners'
    edges P4-P1 and P3-P2).
    """
    out = {}
    top = frame.edge(1, 2)
    for i, br in enumerate(landing.breaks):
        bound = top if br.start_m == 0.0 else None
        out[f"J{i + 1}"] = RefLine(landing.start_point(i), landing.far_point(i),
                                   start_bound=bound)
    bounds = sides if sides is not None else ((4, 1), (3, 2))
    for i, ref in enumerate(parallel_lines(frame, landing, params.fractions, bounds),
                            start=1):
        out[f"I{i}"] = ref
    return out


def measure_landing(
    index: PointIndex, frame: RampFrame, params: MeasureParams, out: Measurements,
    sides: tuple[tuple, tuple] | None = None, labels: np.ndarray | None = None,
    edge_se_m: Mapping[str, float | None] | None = None,
    edge_turn_se: Mapping[str, float | None] | None = None,
) -> Extension | None:
    """Find the landing and measure I, J, K and L into *out* (*sides*: see
    :func:`landing_reference_lines`; *labels*: end the landing where its labels end,
    see :func:`labeled_landing_end`; *edge_se_m*, *edge_turn_se*: standard errors of
    the edges' offsets at their middles (metres) and of their directions (metres per
    metre) by name, ``"left"``, ``"right"``, ``"top"``; see the module docstring)."""
    se_m, turn = edge_se_m or {}, edge_turn_se or {}
    sides_se = (se_m.get("left"), se_m.get("right"))
    top_len = float(np.hypot(*(frame.xy(2) - frame.xy(1))))
    landing = find_landing(index, frame, params)
    if landing is None:
        out.missing(landing_names(params),
                    "too few points beyond the top edge P1-P2: the crop does not cover the "
                    "landing")
        return None
    landing, by_label = with_labeled_ends(index, labels, landing)
    out.regions["landing"] = landing.quad
    try:
        refs = landing_reference_lines(frame, landing, params, sides)
    except NotMeasurable as exc:
        out.missing(landing_names(params), str(exc))
        return landing
    line_params = surface_params(params)
    for name, ref in refs.items():
        i = int(name[1:])
        if name[0] == "I":
            out.measure(index, ref, line_params, slope=name, length=f"K{i}",
                        end_se_m=sides_se)
            continue
        br = landing.breaks[i - 1]
        if br.found:
            label_se = by_label[i - 1]
            note = "ends where the labeled landing ends" if label_se is not None else None
            start_se = (None if br.start_m != 0.0 else _edge_se_at(
                se_m, turn, "top", (params.fractions[i - 1] - 0.5) * top_len))
            end_se = label_se
            if end_se is None and start_se is not None:
                end_se = break_se(index, landing, i - 1, params)
            out.measure(index, ref, line_params, slope=name, length=f"L{i}",
                        length_note=note, end_se_m=(start_se, end_se))
            continue
        if out.measure(index, ref, line_params, slope=name) is not None:
            out.notes[name] = "measured over the part of the landing in the data"
        out.missing([f"L{i}"], runs_past_reason(br))
        out.lower_bounds[f"L{i}"] = float(m_to_inches(max(br.end_m - br.start_m, 0.0)))
    if landing.truncated:
        log_depths = np.round(m_to_inches(landing.depths_m), 1).tolist()
        out.notes.setdefault("landing", f"no slope break on every search; depths {log_depths} in")
    return landing
