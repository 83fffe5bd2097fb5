"""Height profiles beyond a ramp edge and the slope break that ends the landing or gutter.

The landing and the gutter have no visible edge; the paper finds their far end by
extending the side edges of the center ramp in small steps, projecting each end point
vertically onto the surface and stopping where the slope breaks. Here the search runs
perpendicular to the ramp edge from each reference position (1/10, 5/10, 9/10 of the
edge, the first and last next to the side edges), the points of a corridor along it
give the height profile ``z(d)`` (``d`` the distance beyond the edge; ``lat`` the
offset across the corridor), and the break is found in one of two ways:

``"paper"``
    The paper's monitor: at each step the slope of the line from the first profile
    height to the projected end point; the search stops when two consecutive slopes
    differ by more than the slope-break threshold.
``"segments"`` (default)
    The profile is cut into straight pieces by optimal partitioning
    (:func:`rampgis.measure.segments.segment_profile`: exact dynamic programming, at
    least ``min_segment_m`` per piece, outliers dropped, neighbours of one surface
    merged) and the surface is read off the pieces (:func:`surface_from_segments`):

    * the landing starts at the edge, or after a first piece that still rises like the
      ramp (steeper than :data:`RAMP_TAIL_SLOPE` and by ``landing_slope_break`` more than
      the next: the ramp's top lies beyond the corners' top edge), and ends where its
      piece ends;
    * the gutter starts at the edge, or after a first piece falling (by more than
      :data:`GUTTER_TAIL_SLOPE`) like the ramp's bottom into the flow line (corners on
      the ramp side of the curb line): a pan rises from its flow line; it ends
      where its piece ends; the road starts after the next piece when that is a short
      steep gutter lip (shorter than :data:`LIP_MAX_M`, :data:`LIP_MIN_CHANGE` steeper
      or flatter than both neighbours) and runs on over the pieces whose slopes stay
      within :data:`LIP_MIN_CHANGE` of its first (a crowned road bends gently).
``"hinge"``
    A continuous two-segment line fit to every corridor point, ``z = a + b d +
    c max(0, d - k) + e lat`` (least squares over candidate breaks ``k`` on the step
    grid, refined to a tenth of a step; the ``lat`` term takes up the slope across the
    corridor); points more than ``reject_m`` off the first fit (joint grooves) are
    dropped and the fit repeated. The break is kept when the slopes differ by at least
    the slope-break threshold and the fit improves significantly (F test); the search recurses
    into the part before a break, so the *first* break is returned. It uses every
    point instead of one height per step, so it is far less sensitive to noise (see
    ``bench/bench_measure_accuracy.py``).

The profile ends where the points do (the crop edge, or a gap of more than
:data:`GAP_M`); a surface that runs to that end without a break is reported as
truncated (``Break.found`` false, ``Profile.gap`` tells a gap from the crop's end).

Measured effect of ``"segments"`` over ``"hinge"`` (21 real crops, geometry corners,
``bench/bench_real_crops.py``): landing depths that had stopped on the ramp's own top
(wdlndADA070324_r9 L2 12 in: the ramp still rose 3 % for 12 in past the top edge) or on
a 2 %-to-level warp of the landing (wdlndADA070324_r3 L2 23 in, labelled landing 40 in)
now run to the step that ends the landing; gutter widths moved from the hinge's
smeared 10 in to the pan's 14-16 in on SF1_19_run3_1_Left_gnd_3_6 (hand label: 14 in),
and the road lines start beyond the gutter lip instead of on it. On synthetic truth
(true corners, 60 seeds) the accuracy of every feature stays within the targets; see
the tables in the module docstring of :mod:`rampgis.measure.gutter`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rampgis.measure.lines import PointIndex
from rampgis.measure.params import MeasureParams
from rampgis.measure.segments import Segment, hinge_fit, segment_profile
from rampgis.units import inches_to_m

__all__ = [
    "GAP_M",
    "Profile",
    "Break",
    "Extension",
    "height_profile",
    "binned_medians",
    "hinge_fit",
    "find_break",
    "surface_from_segments",
    "extend_edge",
    "RAMP_TAIL_SLOPE",
    "GUTTER_TAIL_SLOPE",
    "LIP_MAX_M",
    "LIP_MIN_CHANGE",
]

#: A gap in the corridor longer than this (metres) ends the profile.
GAP_M = 0.1
#: Smallest F statistic of a hinge over a straight line that counts as a break.
F_MIN = 25.0
#: Fewest points on either side of a hinge.
MIN_SIDE_POINTS = 8
#: A first piece steeper than this (rising onto the landing, or falling into the flow
#: line) is still the ramp when the corners' edge is placed short of the ramp's end.
RAMP_TAIL_SLOPE = 0.03
#: A first piece falling by more than this into a rising one is the ramp's bottom, not
#: the gutter pan (a pan rises from its flow line; on the real crop
#: ALA61_run2_Right_gnd_2 the ramp's bottom falls 2.6 % for 14 in into the flow line).
GUTTER_TAIL_SLOPE = 0.005
#: Longest gutter lip (the short steep transition between gutter pan and road).
LIP_MAX_M = inches_to_m(10.0)
#: Least slope difference of a lip to both the gutter and the road.
LIP_MIN_CHANGE = 0.02
#: A first piece ending farther than this from the edge is the surface itself.
START_WINDOW_M = inches_to_m(24.0)


@dataclass(frozen=True)
class Profile:
    """Corridor points beyond an edge: distance ``d`` (m, ascending), offset ``lat``, ``z``."""

    d: np.ndarray
    lat: np.ndarray
    z: np.ndarray
    end_m: float
    gap: bool = False

    def __len__(self) -> int:
        return len(self.d)


@dataclass(frozen=True)
class Break:
    """Where a surface ends along a profile.

    Attributes
    ----------
    d_m : float
        Distance of the end from the ramp edge.
    z_m : float
        Surface height there (on the corridor's axis).
    found : bool
        ``True`` when a slope break ended the surface, ``False`` when the profile ran
        out first (then ``d_m`` is the profile's end: a lower bound) or was capped.
    slope_before, slope_after : float
        Signed profile slopes before and after the break (``nan`` when not found).
    end_m : float
        Where the profile's points end.
    start_m : float
        Where the surface starts (0: on the edge; more where the ramp runs past it).
    next_start_m, next_end_m : float
        Extent of the surface beyond the break (the road beyond a gutter, past its
        lip); ``nan`` where not known.
    end_gap : bool
        Whether the profile ended at a gap in the points (occlusion) rather than at the
        end of the data.
    """

    d_m: float
    z_m: float
    found: bool
    slope_before: float
    slope_after: float = float("nan")
    end_m: float = float("nan")
    start_m: float = 0.0
    next_start_m: float = float("nan")
    next_end_m: float = float("nan")
    end_gap: bool = False

    def z_at(self, d_m: float) -> float:
        """Surface height at distance *d_m*, extrapolated along the slope before."""
        return self.z_m + self.slope_before * (d_m - self.d_m)


def height_profile(
    index: PointIndex,
    origin_xy,
    direction_xy,
    params: MeasureParams,
    half_width_m: float | None = None,
) -> Profile:
    """Points within *half_width_m* (default ``profile_half_width_m``) of the ray
    *origin* + d * *direction*.

    Only ``lead_in_m <= d <= max_search_m`` is kept, up to the first gap of
    :data:`GAP_M`.
    """
    o = np.asarray(origin_xy, dtype=np.float64)
    e = np.asarray(direction_xy, dtype=np.float64)
    e = e / np.hypot(*e)
    hw = params.profile_half_width_m if half_width_m is None else half_width_m
    cand = index.near_segment(o, o + params.max_search_m * e, hw)
    rel = index.xyz[cand, :2] - o
    d = rel @ e
    lat = rel @ np.array([-e[1], e[0]])
    ok = (np.abs(lat) <= hw) & (d >= params.lead_in_m) & (d <= params.max_search_m)
    order = np.argsort(d[ok], kind="stable")
    d, lat, z = d[ok][order], lat[ok][order], index.xyz[cand[ok][order], 2]
    empty = Profile(d=d[:0], lat=lat[:0], z=z[:0], end_m=params.lead_in_m)
    if len(d) == 0 or d[0] - params.lead_in_m > GAP_M:
        return empty
    gaps = np.flatnonzero(np.diff(d) > GAP_M)
    if len(gaps):
        stop = gaps[0] + 1
        d, lat, z = d[:stop], lat[:stop], z[:stop]
    return Profile(d=d, lat=lat, z=z, end_m=float(d[-1]), gap=bool(len(gaps)))


def _line_fit(d: np.ndarray, z: np.ndarray, lat: np.ndarray) -> tuple[np.ndarray, float]:
    """``z = a + b d + e lat``: ``((a, b, e), sse)``."""
    x = np.column_stack([np.ones_like(d), d, lat])
    coef = np.linalg.lstsq(x, z, rcond=None)[0]
    return coef, float(((x @ coef - z) ** 2).sum())


def _best_hinge(d, z, lat, params: MeasureParams) -> tuple[float, np.ndarray, float] | None:
    """Knot, coefficients and SSE of the best hinge on a step grid refined tenfold."""
    lo, hi = d[MIN_SIDE_POINTS - 1], d[-MIN_SIDE_POINTS]
    knots = np.arange(d[0] + params.step_m, d[-1], params.step_m)
    knots = knots[(knots >= lo) & (knots <= hi)]
    if len(knots) == 0:
        return None
    k, _, _ = hinge_fit(d, z, knots, lat)
    fine = np.linspace(knots[k] - params.step_m, knots[k] + params.step_m, 21)
    fine = fine[(fine >= lo) & (fine <= hi)]
    k, coef, sse = hinge_fit(d, z, fine, lat)
    return float(fine[k]), coef, sse


def _hinge_break(d, z, lat, params: MeasureParams, min_change: float) -> Break | None:
    """First significant hinge in the profile, or ``None``."""
    if len(d) < 2 * MIN_SIDE_POINTS + 4:
        return None
    best = _best_hinge(d, z, lat, params)
    if best is None:
        return None
    knot, coef, _ = best
    pred = coef[0] + coef[1] * d + coef[2] * np.maximum(0.0, d - knot) + coef[3] * lat
    keep = np.abs(z - pred) <= params.reject_m
    if keep.sum() < 2 * MIN_SIDE_POINTS + 4:
        return None
    d, z, lat = d[keep], z[keep], lat[keep]
    best = _best_hinge(d, z, lat, params)
    if best is None:
        return None
    knot, (a, b, c, _), sse2 = best
    _, sse1 = _line_fit(d, z, lat)
    f_stat = (sse1 - sse2) / max(sse2 / (len(d) - 4), 1e-18)
    if abs(c) < min_change or f_stat < F_MIN:
        return None
    before = d < knot
    earlier = _hinge_break(d[before], z[before], lat[before], params, min_change)
    if earlier is not None:
        return earlier
    return Break(d_m=knot, z_m=float(a + b * knot), found=True, slope_before=float(b),
                 slope_after=float(b + c))


def binned_medians(d: np.ndarray, z: np.ndarray, step_m: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median of *z* per *step_m* bin of *d* (sorted; bins counted from ``d[0]``): the
    occupied bins' centres, medians and point counts.

    >>> c, m, n = binned_medians(np.array([0.0, 0.1, 0.25, 0.7]), np.array([1.0, 3, 5, 7]), 0.2)
    >>> c.tolist(), m.tolist(), n.tolist()
    ([0.1, 0.30000000000000004, 0.7000000000000001], [2.0, 5.0, 7.0], [2, 1, 1])
    """
    bins = np.floor((d - d[0]) / step_m).astype(np.intp)
    ub, start = np.unique(bins, return_index=True)
    med = np.array([np.median(part) for part in np.split(z, start[1:])])
    return d[0] + (ub + 0.5) * step_m, med, np.diff(np.append(start, len(z)))


def _paper_break(
    d: np.ndarray, z: np.ndarray, z0: float, params: MeasureParams, min_change: float
) -> Break | None:
    """The paper's monitor over one median height per step."""
    dk, zk, _ = binned_medians(d, z, params.step_m)
    slopes = (zk - z0) / dk
    jumps = np.flatnonzero(np.abs(np.diff(slopes)) > min_change)
    if len(jumps) == 0:
        return None
    j = int(jumps[0])
    return Break(d_m=float(dk[j]), z_m=float(zk[j]), found=True, slope_before=float(slopes[j]),
                 slope_after=float(slopes[j + 1]))


def surface_from_segments(segs: list[Segment], surface: str, min_change: float,
                          end_m: float, min_len_m: float = 0.0) -> Break | None:
    """The landing or gutter (*surface*) and what lies beyond it, from profile pieces.

    See the module docstring for the rules; a first piece shorter than *min_len_m*
    (its boundary refined towards the edge: the ramp's end or the flow line just
    beyond the corners' edge) is skipped too. ``found`` is false when the surface's
    piece is the last one (it runs to *end_m*).

    >>> segs = [Segment(0.05, 0.3, 0.0, -0.06, 50), Segment(0.3, 0.8, -0.03, 0.04, 90),
    ...         Segment(0.8, 0.95, -0.1, 0.15, 30), Segment(0.95, 2.0, 0.04, 0.02, 200)]
    >>> br = surface_from_segments(segs, "gutter", 0.005, 2.0)
    >>> br.start_m, br.d_m, br.next_start_m, br.next_end_m
    (0.3, 0.8, 0.95, 2.0)
    """
    if not segs:
        return None
    k = 0
    if len(segs) > 1 and segs[0].d1_m <= START_WINDOW_M:
        first, second = segs[0].slope, segs[1].slope
        if surface == "landing":
            tail = first >= RAMP_TAIL_SLOPE and first - second >= min_change
        else:
            # a pan rises from its flow line: any fall before it is the ramp's bottom
            tail = first <= -GUTTER_TAIL_SLOPE and second - first >= min_change
        k = 1 if tail or segs[0].length_m < min_len_m else 0
    s = segs[k]
    start = s.d0_m if k else 0.0
    if k + 1 >= len(segs):
        return Break(d_m=end_m, z_m=s.z_at(end_m), found=False, slope_before=s.slope,
                     end_m=end_m, start_m=start)
    j = k + 1
    if j + 1 < len(segs) and segs[j].length_m <= LIP_MAX_M and min(
            abs(segs[j].slope - s.slope), abs(segs[j].slope - segs[j + 1].slope)
    ) >= LIP_MIN_CHANGE:
        j += 1
    last = j  # the road runs on over pieces within LIP_MIN_CHANGE of its first slope
    while last + 1 < len(segs) and abs(segs[last + 1].slope - segs[j].slope) < LIP_MIN_CHANGE:
        last += 1
    return Break(d_m=s.d1_m, z_m=s.z_at(s.d1_m), found=True, slope_before=s.slope,
                 slope_after=segs[k + 1].slope, end_m=end_m, start_m=start,
                 next_start_m=segs[j].d0_m, next_end_m=segs[last].d1_m)


def find_break(profile: Profile, z0: float, params: MeasureParams, min_change: float,
               surface: str = "landing") -> Break:
    """End of the surface along *profile* (``z0``: height at the ramp edge, ``d = 0``).

    *min_change* is the smallest change of slope (fraction) that counts as a break;
    *surface* (``"landing"`` or ``"gutter"``) picks the rules of ``"segments"``.

    A profile without a break gives ``found=False`` at the profile's end, its height
    from a straight-line fit.
    """
    d, z = profile.d, profile.z
    if len(d) == 0:
        return Break(d_m=profile.end_m, z_m=z0, found=False, slope_before=0.0,
                     end_m=profile.end_m)
    if params.break_method == "segments":
        segs = segment_profile(d, z, profile.lat, step_m=params.step_m,
                               min_len_m=params.min_segment_m, min_change=min_change,
                               reject_m=params.reject_m)
        br = surface_from_segments(segs, surface, min_change, profile.end_m,
                                   params.min_segment_m)
        if br is not None:
            return br
    elif params.break_method == "paper":
        br = _paper_break(d, z, z0, params, min_change)
    else:
        br = _hinge_break(d, z, profile.lat, params, min_change)
    if br is not None:
        return dataclasses.replace(br, end_m=profile.end_m, next_start_m=br.d_m,
                                   next_end_m=profile.end_m)
    if len(d) >= 3:
        (a, b, _), _ = _line_fit(d, z, profile.lat)
    else:
        a, b = z0, 0.0
    return Break(d_m=profile.end_m, z_m=float(a + b * profile.end_m), found=False,
                 slope_before=float(b), end_m=profile.end_m)


@dataclass(frozen=True)
class Extension:
    """A surface found beyond one edge of the center ramp (the landing or the gutter).

    Attributes
    ----------
    near : (2, 3) float64
        The two ramp corners of the edge, left then right.
    outward : (2,) float64
        Unit plan normal of the edge pointing away from the ramp (the search direction).
    fractions : tuple of float
        Positions along the edge of the searches.
    breaks : tuple of Break
        The break (or profile end) found at each position.
    """

    near: np.ndarray
    outward: np.ndarray
    fractions: tuple[float, ...]
    breaks: tuple[Break, ...]

    def origin(self, i: int) -> np.ndarray:
        """Plan start of search *i* on the edge."""
        f = self.fractions[i]
        return (1 - f) * self.near[0, :2] + f * self.near[1, :2]

    def far_point(self, i: int) -> np.ndarray:
        """Plan end of search *i*."""
        return self.origin(i) + self.breaks[i].d_m * self.outward

    def start_point(self, i: int) -> np.ndarray:
        """Plan start of the surface on search *i* (the origin unless the ramp runs past
        the edge there)."""
        return self.origin(i) + self.breaks[i].start_m * self.outward

    @property
    def mean_start_m(self) -> float:
        return float(np.mean([b.start_m for b in self.breaks]))

    @property
    def depths_m(self) -> np.ndarray:
        return np.array([b.d_m for b in self.breaks])

    @property
    def mean_depth_m(self) -> float:
        return float(self.depths_m.mean())

    @property
    def truncated(self) -> bool:
        """Whether some search ran to the end of the data without a break."""
        return not all(b.found for b in self.breaks)

    def depth_at(self, f) -> np.ndarray:
        """Depth at edge fraction(s) *f* from a straight-line fit of the found depths."""
        fr, dep = np.asarray(self.fractions), self.depths_m
        if len(fr) < 2:
            return np.full(np.shape(f), dep[0])
        slope, icpt = np.polyfit(fr, dep, 1)
        return icpt + slope * np.asarray(f, dtype=np.float64)

    @property
    def quad(self) -> np.ndarray:
        """Outline near-left, near-right, far-right, far-left as (4, 3) (far z: mean)."""
        far_z = float(np.mean([b.z_m for b in self.breaks]))
        d0, d1 = self.depth_at([0.0, 1.0])
        fr = [[*(self.near[1, :2] + d1 * self.outward), far_z],
              [*(self.near[0, :2] + d0 * self.outward), far_z]]
        return np.vstack([self.near, fr])


def extend_edge(
    index: PointIndex,
    left_corner: np.ndarray,
    right_corner: np.ndarray,
    outward_xy: np.ndarray,
    params: MeasureParams,
    *,
    min_change: float,
    unbroken_depth_m: float | None = None,
    common: bool = False,
    surface: str = "landing",
) -> Extension | None:
    """Search beyond the edge *left_corner*-*right_corner* until the surface slope breaks.

    *min_change* is the smallest change of slope (fraction) that counts as a break.
    One search runs from each of ``params.fractions`` along the edge; with *common*, a
    single search over a corridor as wide as the edge (a surface of uniform depth
    along the edge, such as a gutter pan: many more points to place a gentle break)
    serves every position. Where a search finds no break, its end is the end of the
    data, or *unbroken_depth_m* when that is nearer. *surface* (``"landing"`` or
    ``"gutter"``) is passed to :func:`find_break`. Returns ``None`` when a search has
    too few points.
    """
    near = np.vstack([left_corner, right_corner]).astype(np.float64)
    e = np.asarray(outward_xy, dtype=np.float64)
    e = e / np.hypot(*e)
    if common:
        searches = [(0.5, 0.5 * float(np.hypot(*(near[1, :2] - near[0, :2]))))]
    else:
        searches = [(f, None) for f in params.fractions]
    breaks = []
    for f, half_width in searches:
        origin = (1 - f) * near[0] + f * near[1]
        prof = height_profile(index, origin[:2], e, params, half_width)
        if len(prof) < 2 * MIN_SIDE_POINTS:
            return None
        br = find_break(prof, float(origin[2]), params, min_change, surface)
        br = dataclasses.replace(br, end_gap=prof.gap)
        if not br.found and unbroken_depth_m is not None and br.d_m > unbroken_depth_m:
            br = dataclasses.replace(br, d_m=unbroken_depth_m, z_m=br.z_at(unbroken_depth_m),
                                     next_start_m=unbroken_depth_m, next_end_m=br.end_m)
        breaks.append(br)
    if common:
        breaks = breaks * len(params.fractions)
    return Extension(near=near, outward=e, fractions=tuple(params.fractions),
                     breaks=tuple(breaks))
