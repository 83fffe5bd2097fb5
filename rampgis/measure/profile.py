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
``"hinge"`` (default)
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
truncated.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rampgis.measure.lines import PointIndex
from rampgis.measure.params import MeasureParams

__all__ = [
    "GAP_M",
    "Profile",
    "Break",
    "Extension",
    "height_profile",
    "hinge_fit",
    "find_break",
    "extend_edge",
]

#: A gap in the corridor longer than this (metres) ends the profile.
GAP_M = 0.1
#: Smallest F statistic of a hinge over a straight line that counts as a break.
F_MIN = 25.0
#: Fewest points on either side of a hinge.
MIN_SIDE_POINTS = 8


@dataclass(frozen=True)
class Profile:
    """Corridor points beyond an edge: distance ``d`` (m, ascending), offset ``lat``, ``z``."""

    d: np.ndarray
    lat: np.ndarray
    z: np.ndarray
    end_m: float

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
    """

    d_m: float
    z_m: float
    found: bool
    slope_before: float
    slope_after: float = float("nan")
    end_m: float = float("nan")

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
    return Profile(d=d, lat=lat, z=z, end_m=float(d[-1]))


def hinge_fit(
    d: np.ndarray, z: np.ndarray, knots: np.ndarray, lat: np.ndarray | None = None
) -> tuple[int, np.ndarray, float]:
    """Best continuous two-segment fit ``z = a + b d + c max(0, d - k) [+ e lat]``.

    Returns ``(index of the best knot, (a, b, c[, e]), its residual sum of squares)``;
    vectorised over *knots* through the normal equations.

    >>> d = np.linspace(0, 2, 201)
    >>> z = np.where(d < 1.2, 0.01 * d, 0.012 + 0.06 * (d - 1.2))
    >>> k, coef, sse = hinge_fit(d, z, np.linspace(0.2, 1.8, 17))
    >>> round(float(np.linspace(0.2, 1.8, 17)[k]), 2), (np.round(coef, 4) + 0.0).tolist()
    (1.2, [0.0, 0.01, 0.05])
    """
    base = [np.ones_like(d), d] + ([lat] if lat is not None else [])
    b = np.column_stack(base)  # (n, q): the columns shared by every knot
    h = np.maximum(0.0, d[None, :] - knots[:, None])  # (k, n)
    nk, q = len(knots), b.shape[1]
    xtx = np.empty((nk, q + 1, q + 1))
    xtx[:, :q, :q] = b.T @ b
    hb = h @ b  # (k, q)
    xtx[:, :q, q] = hb
    xtx[:, q, :q] = hb
    xtx[:, q, q] = np.einsum("kn,kn->k", h, h)
    xtz = np.empty((nk, q + 1))
    xtz[:, :q] = b.T @ z
    xtz[:, q] = h @ z
    coef = np.linalg.solve(xtx + 1e-12 * np.eye(q + 1), xtz[..., None])[..., 0]
    # residual sum of squares without forming predictions: z'z - 2 c'X'z + c'X'X c
    sse = z @ z - 2 * np.einsum("ki,ki->k", coef, xtz) + np.einsum(
        "ki,kij,kj->k", coef, xtx, coef)
    k = int(np.argmin(sse))
    order = [0, 1, q] + list(range(2, q))  # (a, b, c[, e])
    return k, coef[k][order], float(max(sse[k], 0.0))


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


def _paper_break(
    d: np.ndarray, z: np.ndarray, z0: float, params: MeasureParams, min_change: float
) -> Break | None:
    """The paper's monitor over one median height per step."""
    bins = np.floor((d - d[0]) / params.step_m).astype(np.intp)
    ub, start = np.unique(bins, return_index=True)
    zk = np.array([np.median(part) for part in np.split(z, start[1:])])
    dk = d[0] + (ub + 0.5) * params.step_m
    slopes = (zk - z0) / dk
    jumps = np.flatnonzero(np.abs(np.diff(slopes)) > min_change)
    if len(jumps) == 0:
        return None
    j = int(jumps[0])
    return Break(d_m=float(dk[j]), z_m=float(zk[j]), found=True, slope_before=float(slopes[j]),
                 slope_after=float(slopes[j + 1]))


def find_break(profile: Profile, z0: float, params: MeasureParams, min_change: float) -> Break:
    """End of the surface along *profile* (``z0``: height at the ramp edge, ``d = 0``).

    *min_change* is the smallest change of slope (fraction) that counts as a break.

    A profile without a break gives ``found=False`` at the profile's end, its height
    from a straight-line fit.
    """
    d, z = profile.d, profile.z
    if len(d) == 0:
        return Break(d_m=profile.end_m, z_m=z0, found=False, slope_before=0.0,
                     end_m=profile.end_m)
    if params.break_method == "paper":
        br = _paper_break(d, z, z0, params, min_change)
    else:
        br = _hinge_break(d, z, profile.lat, params, min_change)
    if br is not None:
        return dataclasses.replace(br, end_m=profile.end_m)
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
) -> Extension | None:
    """Search beyond the edge *left_corner*-*right_corner* until the surface slope breaks.

    *min_change* is the smallest change of slope (fraction) that counts as a break.
    One search runs from each of ``params.fractions`` along the edge; with *common*, a
    single search over a corridor as wide as the edge (a surface of uniform depth
    along the edge, such as a gutter pan: many more points to place a gentle break)
    serves every position. Where a search finds no break, its end is the end of the
    data, or *unbroken_depth_m* when that is nearer. Returns ``None`` when a search has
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
        br = find_break(prof, float(origin[2]), params, min_change)
        if not br.found and unbroken_depth_m is not None and br.d_m > unbroken_depth_m:
            br = dataclasses.replace(br, d_m=unbroken_depth_m, z_m=br.z_at(unbroken_depth_m))
        breaks.append(br)
    if common:
        breaks = breaks * len(params.fractions)
    return Extension(near=near, outward=e, fractions=tuple(params.fractions),
                     breaks=tuple(breaks))
