"""Piecewise-linear segmentation of height profiles against analytic truth.

Every profile is synthetic and seeded: straight pieces with known slopes, breaks (folds
where the pieces meet, steps where they do not), Gaussian noise, planted outliers and a
term across the corridor. The parameters are the project's defaults
(:class:`rampgis.measure.params.MeasureParams`): 1 in bins, 4 in shortest piece, 1/4 in
rejection, slope-break thresholds of 2.5 % (landing) and 0.5 % (gutter).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

from rampgis.measure import segments as sg
from rampgis.measure.params import MeasureParams
from rampgis.measure.segments import Segment, hinge_fit, segment_profile

P = MeasureParams()
STEP = P.step_m  # 0.0254 m
MIN_LEN = P.min_segment_m  # 0.1016 m = 4 bins
REJECT = P.reject_m  # 0.00635 m
TOL = sg.STEP_TOL_REJECTS * REJECT  # largest step within one surface: 0.0127 m
LANDING = P.landing_slope_break  # 0.025
GUTTER = P.gutter_slope_break  # 0.005


def true_z(d, breaks, slopes, steps=None, z0=0.0):
    """Height of a piecewise-linear profile.

    Parameters
    ----------
    d : ndarray
        Distances along the profile (m).
    breaks : sequence of float
        Break positions (m), ascending.
    slopes : sequence of float
        Slope of each piece (one more than *breaks*).
    steps : sequence of float, optional
        Jump in height at each break (m); zero (a fold) by default.
    z0 : float
        Height of the first piece's line at ``d = 0``.

    Returns
    -------
    ndarray
        Noise-free heights.
    """
    steps = [0.0] * len(breaks) if steps is None else steps
    z = z0 + slopes[0] * d
    for b, s0, s1, h in zip(breaks, slopes[:-1], slopes[1:], steps, strict=True):
        z = z + np.where(d > b, (s1 - s0) * (d - b) + h, 0.0)
    return z


def make_profile(seed, breaks, slopes, steps=None, *, n=3000, lo=0.05, hi=2.5, noise=0.002,
                 z0=0.0, cross=0.0, half=0.1):
    """Seeded corridor ``(d, z, lat)`` of *n* points over ``[lo, hi]``.

    Parameters
    ----------
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    breaks, slopes, steps, z0
        See :func:`true_z`.
    n : int
        Number of points.
    lo, hi : float
        Extent along the profile (m).
    noise : float
        Standard deviation of the Gaussian height noise (m); 0 for exact heights.
    cross : float
        Slope across the corridor (height per metre of ``lat``).
    half : float
        Half-width of the corridor (m).

    Returns
    -------
    tuple of ndarray
        ``d`` (ascending), ``z`` and ``lat``.
    """
    rng = np.random.default_rng(seed)
    d = np.sort(rng.uniform(lo, hi, n))
    lat = rng.uniform(-half, half, n)
    z = true_z(d, breaks, slopes, steps, z0) + cross * lat
    if noise:
        z = z + rng.normal(0.0, noise, n)
    return d, z, lat


def run(d, z, lat, *, min_change=LANDING, reject_m=REJECT, min_len_m=MIN_LEN, step_m=STEP):
    """:func:`segment_profile` with the default parameters."""
    return segment_profile(d, z, lat, step_m=step_m, min_len_m=min_len_m,
                           min_change=min_change, reject_m=reject_m)


def on_grid(x, step=STEP):
    """Whether *x* is a bin edge of the grid fixed to ``d = 0``."""
    k = x / step
    return abs(k - round(k)) < 1e-9


def assert_tiling(segs, d):
    """Pieces are ordered, contiguous and span the kept points from the first to the last."""
    assert segs[0].d0_m == pytest.approx(d[0], abs=1e-12)
    assert segs[-1].d1_m <= d[-1] + 1e-12
    for s0, s1 in zip(segs[:-1], segs[1:], strict=True):
        assert s0.d1_m == s1.d0_m
        assert s0.d0_m < s0.d1_m


# --- the Segment record -------------------------------------------------------------------


def test_segment_length_and_height():
    s = Segment(d0_m=0.25, d1_m=1.75, a=0.1, slope=-0.02, n=10)
    assert s.length_m == pytest.approx(1.5)
    assert s.z_at(2.0) == pytest.approx(0.06)
    assert s.z_at(0.0) == pytest.approx(0.1)


# --- fewest points ------------------------------------------------------------------------


def test_too_few_points_give_no_pieces():
    n_min = 2 * sg.MIN_SEGMENT_POINTS
    d = np.linspace(0.05, 0.6, n_min)
    z = 0.3 + 0.02 * d
    lat = np.linspace(-0.05, 0.05, n_min)[::-1].copy()
    assert run(d[1:], z[1:], lat[1:]) == []
    segs = run(d, z, lat)
    assert len(segs) == 1
    assert segs[0].slope == pytest.approx(0.02, abs=1e-6)
    assert segs[0].a == pytest.approx(0.3, abs=1e-6)
    assert segs[0].n == n_min
    assert segs[0].d0_m == d[0] and segs[0].d1_m == d[-1]


@pytest.mark.parametrize(("drop", "n_first"), [(False, 8), (True, 9)])
def test_pieces_rest_on_enough_points(drop, n_first):
    # two points a bin; a fold at the fourth bin edge. A 4-bin piece of 8 points is
    # allowed; one of 7 (a point removed) is not, so the first run takes a fifth bin
    # and the fold is found again by the continuous fit
    d = 0.06 + 0.0127 * np.arange(60)
    if drop:
        d = np.delete(d, 3)
    lat = np.zeros_like(d)
    brk = 6 * STEP
    z = true_z(d, [brk], [0.0, 0.08])
    segs = run(d, z, lat, min_change=0.01)
    assert len(segs) == 2
    assert segs[0].n == n_first
    assert segs[0].d1_m == pytest.approx(brk, abs=1e-9)
    # the first line is the least-squares line of its points (exact heights)
    ref = np.polyfit(d[:n_first], z[:n_first], 1)[0]
    assert segs[0].slope == pytest.approx(ref, abs=1e-9)
    assert segs[1].slope == pytest.approx(0.08, abs=1e-6)


# --- folds and steps ----------------------------------------------------------------------


def test_exact_fold_is_placed_between_bin_edges():
    # 47.55 bins: between two bin edges, on the twentieth-of-a-bin grid of the knots
    brk = 47.55 * STEP
    d, z, lat = make_profile(4, [brk], [0.005, 0.06], noise=0.0, z0=1.5)
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert segs[0].d1_m == pytest.approx(brk, abs=1e-9)
    assert not on_grid(segs[0].d1_m)
    assert segs[0].slope == pytest.approx(0.005, abs=1e-3)
    assert segs[1].slope == pytest.approx(0.06, abs=1e-3)
    assert segs[0].z_at(0.5) == pytest.approx(1.5 + 0.005 * 0.5, abs=5e-4)
    assert segs[1].z_at(2.0) == pytest.approx(true_z(np.array(2.0), [brk], [0.005, 0.06],
                                                     z0=1.5), abs=5e-4)
    assert sum(s.n for s in segs) == len(d)
    assert segs[0].n in (np.sum(d < 47 * STEP), np.sum(d < 48 * STEP))
    assert_tiling(segs, d)
    assert segs[-1].d1_m == d[-1]


@pytest.mark.parametrize(("seed", "brk", "slopes"), [
    (10, 1.2065, (0.005, 0.06)),
    (11, 0.83, (-0.01, 0.07)),
    (12, 1.71, (0.08, 0.01)),
])
def test_noisy_fold_position_and_slopes(seed, brk, slopes):
    d, z, lat = make_profile(seed, [brk], list(slopes), noise=0.002)
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert segs[0].d1_m == pytest.approx(brk, abs=6e-3)
    for s, b in zip(segs, slopes, strict=True):
        assert s.slope == pytest.approx(b, abs=2e-3)
    mid = np.array([0.5 * (s.d0_m + s.d1_m) for s in segs])
    np.testing.assert_allclose([s.z_at(m) for s, m in zip(segs, mid, strict=True)],
                               true_z(mid, [brk], list(slopes)), atol=1e-3)
    assert sum(s.n for s in segs) >= len(d) - 10
    assert_tiling(segs, d)


def test_three_surfaces_landing_walk_and_ramp():
    breaks, slopes = [0.9, 1.8], [0.01, 0.06, -0.03]
    d, z, lat = make_profile(21, breaks, slopes, n=3600, hi=2.8, noise=0.0015)
    segs = run(d, z, lat)
    assert len(segs) == 3
    np.testing.assert_allclose([s.d1_m for s in segs[:-1]], breaks, atol=8e-3)
    np.testing.assert_allclose([s.slope for s in segs], slopes, atol=2e-3)


@pytest.mark.parametrize("h", [0.015, 0.02, -0.015])
def test_step_above_tolerance_stays_on_bin_edge(h):
    brk = 40 * STEP
    d, z, lat = make_profile(2, [brk], [0.01, 0.01], [h], z0=0.2)
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert segs[0].d1_m == pytest.approx(brk, abs=1e-12)
    assert on_grid(segs[0].d1_m)
    assert segs[0].slope == pytest.approx(0.01, abs=2e-3)
    assert segs[1].slope == pytest.approx(0.01, abs=2e-3)
    assert segs[1].z_at(brk) - segs[0].z_at(brk) == pytest.approx(h, abs=1.5e-3)
    assert segs[0].a == pytest.approx(0.2, abs=1.5e-3)
    assert np.sum(d < brk) - 5 <= segs[0].n <= np.sum(d < brk)


@pytest.mark.parametrize("h", [0.01, -0.01, 0.006])
def test_step_within_tolerance_is_one_surface(h):
    d, z, lat = make_profile(2, [40 * STEP], [0.01, 0.01], [h])
    segs = run(d, z, lat)
    assert len(segs) == 1
    assert sum(s.n for s in segs) >= len(d) - 10


def test_step_tolerance_scales_with_rejection():
    # 0.015 m: more than 2 x 1/4 in, less than 2 x 0.01 m
    d, z, lat = make_profile(2, [40 * STEP], [0.01, 0.01], [0.015])
    assert len(run(d, z, lat, reject_m=0.01)) == 1
    assert len(run(d, z, lat, reject_m=REJECT)) == 2


@pytest.mark.parametrize(("h", "fold"), [(0.0026, True), (0.00285, False)])
def test_fold_or_step_by_one_segment_penalty(h, fold):
    # a fold with a small step, exact heights (noise at its floor): the continuous fit
    # misses by less (0.0026 m) or more (0.00285 m) than one segment penalty
    brk = 47.55 * STEP
    d, z, lat = make_profile(5, [brk], [0.005, 0.06], [h], noise=0.0)
    segs = run(d, z, lat)
    assert len(segs) == 2
    x = segs[0].d1_m
    if fold:
        assert not on_grid(x)
        assert abs(x - brk) < sg.FOLD_REACH_BINS * STEP
    else:
        assert x == pytest.approx(48 * STEP, abs=1e-12)


def test_curb_face_is_a_step():
    # gutter (-6 %), a 6 in curb face over 2 in, then a walk at 2 %
    d, z, lat = make_profile(6, [0.6, 0.6508], [-0.06, 3.0, 0.02], n=3000, hi=1.8)
    segs = run(d, z, lat, min_change=GUTTER, min_len_m=0.05)
    slopes = [s.slope for s in segs]
    assert slopes[0] == pytest.approx(-0.06, abs=3e-3)
    assert slopes[-1] == pytest.approx(0.02, abs=3e-3)
    assert max(slopes) > 1.0
    assert segs[0].d1_m == pytest.approx(0.6, abs=0.0254)


def test_grid_is_fixed_to_the_edge_not_to_the_first_point():
    # the step sits 0.3 m past a bin edge: the boundary stays on the grid k * step_m
    brk = 40 * STEP
    for lo in (0.05, 0.0603, 0.1111):
        d, z, lat = make_profile(7, [brk], [0.0, 0.0], [0.03], lo=lo)
        segs = run(d, z, lat)
        assert len(segs) == 2
        assert segs[0].d1_m == pytest.approx(brk, abs=1e-12)
    d, z, lat = make_profile(7, [brk + 0.3], [0.0, 0.0], [0.03], lo=0.35, hi=2.8)
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert on_grid(segs[0].d1_m)
    assert abs(segs[0].d1_m - (brk + 0.3)) <= STEP


# --- merging by slope ---------------------------------------------------------------------


@pytest.mark.parametrize(("slopes", "min_change", "pieces"), [
    ((0.01, 0.04), 0.025, 2),
    ((0.01, 0.04), 0.035, 1),
    ((0.04, 0.01), 0.025, 2),
    ((0.04, 0.01), 0.035, 1),
    ((-0.02, 0.01), 0.025, 2),
    ((-0.02, 0.01), 0.035, 1),
    ((0.01, -0.02), 0.025, 2),
    ((0.01, -0.02), 0.035, 1),
    ((-0.045, -0.015), 0.025, 2),
    ((-0.045, -0.015), 0.035, 1),
])
def test_merge_by_slope_change(slopes, min_change, pieces):
    # a fold at 1.2 m whose change of slope (0.03) is above or below the threshold
    d, z, lat = make_profile(1, [1.2], list(slopes))
    segs = run(d, z, lat, min_change=min_change)
    assert len(segs) == pieces
    if pieces == 2:
        assert segs[0].d1_m == pytest.approx(1.2, abs=0.012)
        np.testing.assert_allclose([s.slope for s in segs], slopes, atol=2e-3)
    else:
        # one line through both pieces: the least-squares slope of the whole profile
        ref = np.polyfit(d, true_z(d, [1.2], list(slopes)), 1)[0]
        assert segs[0].slope == pytest.approx(ref, abs=2e-3)
        assert segs[0].d0_m == d[0] and segs[0].d1_m == d[-1]


@pytest.mark.parametrize(("slopes", "min_change", "pieces"), [
    ((0.0, 0.008), 0.005, 2),
    ((0.0, 0.008), 0.011, 1),
    ((0.008, 0.0), 0.005, 2),
    ((0.008, 0.0), 0.011, 1),
])
def test_gutter_threshold(slopes, min_change, pieces):
    d, z, lat = make_profile(8, [1.0], list(slopes), noise=0.001, n=4000, hi=2.2)
    segs = run(d, z, lat, min_change=min_change)
    assert len(segs) == pieces


def test_gentle_warp_merges_where_the_pieces_meet():
    # slopes 0 and 2 %: one surface; the lines meet at the fold (no step there), although
    # 1.15 m before it they are 0.023 m apart
    d, z, lat = make_profile(1, [1.2], [0.0, 0.02])
    segs = run(d, z, lat, min_change=LANDING)
    assert len(segs) == 1
    assert segs[0].n >= len(d) - 10


def test_warp_with_step_beyond_tolerance_is_kept():
    # slopes within the threshold, but a 0.02 m step: two surfaces
    d, z, lat = make_profile(1, [40 * STEP], [0.0, 0.015], [0.02])
    segs = run(d, z, lat, min_change=LANDING)
    assert len(segs) == 2
    assert segs[0].d1_m == pytest.approx(40 * STEP, abs=1e-12)


def test_closest_slopes_merge_first():
    # slopes 0, 1.2 % and 3.4 %: the first pair (1.2 %) merges before the second (2.2 %);
    # the merged line (0.6 %) then differs from the last by more than 2.4 %; the
    # boundary is that of the continuous fit of the merged line and the last piece
    breaks, slopes = [0.9, 1.7], [0.0, 0.012, 0.034]
    d, z, lat = make_profile(9, breaks, slopes, n=4000, noise=0.001, hi=2.6)
    segs = run(d, z, lat, min_change=0.024)
    assert len(segs) == 2
    assert abs(segs[0].d1_m - 1.7) <= sg.FOLD_REACH_BINS * STEP
    assert segs[1].n >= np.sum(d >= 1.7 + STEP) - 5
    assert segs[1].slope == pytest.approx(0.034, abs=2e-3)
    assert segs[0].slope == pytest.approx(0.006, abs=2e-3)


def test_closest_slopes_merge_first_across_a_cross_slope():
    # slopes 2.2 %, 1 % and -1.2 % under a -2 % cross slope: the first pair (1.2 %)
    # merges first; the merged line (1.6 %) is then 2.8 % off the last, which stays
    breaks, slopes = [0.9, 1.7], [0.022, 0.01, -0.012]
    d, z, lat = make_profile(9, breaks, slopes, n=4000, noise=0.001, hi=2.6, cross=-0.02)
    segs = run(d, z, lat, min_change=0.024)
    assert len(segs) == 2
    assert abs(segs[0].d1_m - 1.7) <= sg.FOLD_REACH_BINS * STEP
    assert segs[1].slope == pytest.approx(-0.012, abs=2e-3)
    first = d < 1.7
    ref = np.polyfit(d[first], true_z(d[first], breaks, slopes), 1)[0]
    assert segs[0].slope == pytest.approx(ref, abs=2e-3)


def test_all_folds_below_threshold_make_one_piece():
    breaks, slopes = [0.7, 1.4, 2.1], [0.0, 0.01, 0.0, 0.01]
    d, z, lat = make_profile(13, breaks, slopes, hi=2.8)
    segs = run(d, z, lat, min_change=LANDING)
    assert len(segs) == 1


# --- short bumps between two pieces of one surface ----------------------------------------


@pytest.mark.parametrize(("bins", "pieces"), [(5, 1), (7, 1), (8, 3), (10, 3)])
def test_short_bump_between_one_surface_is_dropped(bins, pieces):
    # a raised edge (0.02 m) over *bins* bins; pieces shorter than 2 x 4 bins go
    b0 = 40 * STEP
    b1 = (40 + bins) * STEP
    d, z, lat = make_profile(3, [b0, b1], [0.01, 0.01, 0.01], [0.02, -0.02])
    segs = run(d, z, lat)
    assert len(segs) == pieces
    if pieces == 3:
        assert segs[0].d1_m == pytest.approx(b0, abs=1e-12)
        assert segs[1].d1_m == pytest.approx(b1, abs=1e-12)
        assert segs[1].z_at(b0 + 0.02) - segs[0].z_at(b0 + 0.02) == pytest.approx(0.02,
                                                                                 abs=2e-3)
    else:
        assert segs[0].slope == pytest.approx(0.01, abs=3e-3)


def test_short_bump_between_two_surfaces_is_kept():
    # the pieces beside the bump differ by 4 % in slope
    b0, b1 = 40 * STEP, 46 * STEP
    d, z, lat = make_profile(3, [b0, b1], [0.0, 0.0, 0.04], [0.02, -0.02])
    segs = run(d, z, lat)
    assert len(segs) == 3
    assert segs[1].d0_m == pytest.approx(b0, abs=1e-12)


def test_short_bump_between_stepped_surfaces_is_kept():
    # same slope beside the bump, but the far side is 0.02 m lower
    b0, b1 = 40 * STEP, 46 * STEP
    d, z, lat = make_profile(3, [b0, b1], [0.0, 0.0, 0.0], [0.02, -0.04])
    segs = run(d, z, lat)
    assert len(segs) == 3


def test_bump_between_folded_pieces_is_tested_where_the_far_piece_starts():
    # level, a 6-bin bump, then 2 %: the outer lines meet where the far piece starts
    # (1.2192 m) and are 0.026 m apart at the profile's end
    b0, b1 = 42 * STEP, 48 * STEP
    d = np.sort(np.random.default_rng(14).uniform(0.05, 2.5, 3000))
    lat = np.random.default_rng(15).uniform(-0.1, 0.1, 3000)
    z = np.where(d < b1, 0.0, 0.02 * (d - b1))
    z = z + np.where((d >= b0) & (d < b1), 0.02, 0.0)
    z = z + np.random.default_rng(16).normal(0, 0.0015, 3000)
    segs = run(d, z, lat)
    assert len(segs) == 1


# --- rejection ----------------------------------------------------------------------------


def test_outliers_are_dropped_and_do_not_break():
    d, z, lat = make_profile(17, [1.3], [0.01, 0.07], noise=0.0)
    rng = np.random.default_rng(18)
    bad = rng.choice(len(d), 90, replace=False)
    z[bad] += rng.choice([-1.0, 1.0], 90) * rng.uniform(0.02, 0.05, 90)
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert sum(s.n for s in segs) == len(d) - 90
    assert segs[0].d1_m == pytest.approx(1.3, abs=2e-3)
    assert segs[0].slope == pytest.approx(0.01, abs=1e-3)
    assert segs[1].slope == pytest.approx(0.07, abs=1e-3)
    assert segs[1].z_at(2.0) == pytest.approx(0.013 + 0.07 * 0.7, abs=5e-4)


@pytest.mark.parametrize(("off", "dropped"), [(0.005, False), (0.006, False), (0.008, True)])
def test_rejection_distance(off, dropped):
    # exact heights, 60 points lifted by *off*: farther than 1/4 in (0.00635 m) goes
    d, z, lat = make_profile(19, [], [0.02], noise=0.0, z0=0.4)
    idx = np.random.default_rng(20).choice(len(d), 60, replace=False)
    z[idx] += off
    segs = run(d, z, lat)
    assert len(segs) == 1
    assert sum(s.n for s in segs) == len(d) - (60 if dropped else 0)
    if dropped:
        assert segs[0].slope == pytest.approx(0.02, abs=1e-9)
        assert segs[0].a == pytest.approx(0.4, abs=1e-9)


def test_last_point_dropped_shortens_the_last_piece():
    d, z, lat = make_profile(19, [], [0.02], noise=0.0)
    z[-1] += 0.05
    segs = run(d, z, lat)
    assert len(segs) == 1
    assert segs[0].d1_m == d[-2]
    assert segs[0].n == len(d) - 1


def test_rejection_follows_the_noise_when_it_exceeds_the_tolerance():
    # noise 5 mm: the cut is 3 sigma (~0.015 m), not 1/4 in; 40 planted points at
    # 0.021-0.023 m go, the noise beyond 3 sigma (0.27 %) with them
    d, z, lat = make_profile(22, [], [0.015], noise=0.005, n=3000)
    idx = np.random.default_rng(23).choice(len(d), 40, replace=False)
    z[idx] += np.random.default_rng(24).uniform(0.021, 0.023, 40)
    segs = run(d, z, lat)
    assert len(segs) == 1
    kept = sum(s.n for s in segs)
    assert len(d) - 40 - 25 <= kept <= len(d) - 40
    assert segs[0].slope == pytest.approx(0.015, abs=2e-3)


def test_too_few_points_left_keeps_all():
    # 20 points, 6 of them far off: fewer than 2 x MIN_SEGMENT_POINTS would be left
    d = np.linspace(0.05, 0.6, 20)
    lat = np.zeros(20)
    z = 0.01 * d
    z[::3] += 0.05
    segs = run(d, z, lat)
    assert sum(s.n for s in segs) == 20


# --- the term across the corridor and the datum ------------------------------------------


def test_cross_slope_is_fitted_not_rejected():
    # 6 % across a corridor 0.4 m wide: up to 0.012 m, beyond the rejection distance if
    # it were ignored
    d, z, lat = make_profile(25, [1.1], [0.01, 0.05], noise=0.0, cross=0.06, half=0.2)
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert sum(s.n for s in segs) == len(d)
    assert segs[0].slope == pytest.approx(0.01, abs=1e-3)
    assert segs[1].slope == pytest.approx(0.05, abs=1e-3)
    assert segs[0].d1_m == pytest.approx(1.1, abs=1e-3)


def test_datum_far_away():
    # heights 250 m above the datum: slopes and heights are those of the profile
    brk = 47.55 * STEP
    d, z, lat = make_profile(4, [brk], [0.005, 0.06], noise=0.0, z0=250.0)
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert segs[0].d1_m == pytest.approx(brk, abs=1e-6)
    assert segs[0].a == pytest.approx(250.0, abs=5e-4)
    assert segs[0].z_at(1.0) == pytest.approx(250.005, abs=5e-4)
    assert segs[1].z_at(2.0) == pytest.approx(250.0 + 0.005 * brk + 0.06 * (2.0 - brk),
                                              abs=5e-4)


@settings(max_examples=6, deadline=None, derandomize=True,
          phases=(Phase.explicit, Phase.generate))
@given(brk=st.floats(0.7, 1.8), s0=st.floats(-0.05, 0.05), jump=st.floats(0.04, 0.08),
       sign=st.sampled_from([-1.0, 1.0]), z0=st.floats(-5.0, 50.0))
def test_fold_property(brk, s0, jump, sign, z0):
    s1 = s0 + sign * jump
    d, z, lat = make_profile(31, [brk], [s0, s1], noise=0.0015, z0=z0)
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert segs[0].d1_m == pytest.approx(brk, abs=8e-3)
    assert segs[0].slope == pytest.approx(s0, abs=2e-3)
    assert segs[1].slope == pytest.approx(s1, abs=2e-3)
    assert segs[0].z_at(brk) == pytest.approx(z0 + s0 * brk, abs=1.5e-3)
    assert_tiling(segs, d)


# --- the continuous two-piece fit ---------------------------------------------------------


def test_hinge_fit_exact_knot_and_coefficients():
    d = np.linspace(0.0, 2.0, 201)
    z = np.where(d < 1.2, 0.3 + 0.01 * d, 0.312 + 0.06 * (d - 1.2))
    knots = np.linspace(0.2, 1.8, 17)
    k, coef, sse = hinge_fit(d, z, knots)
    assert knots[k] == pytest.approx(1.2)
    np.testing.assert_allclose(coef, [0.3, 0.01, 0.05], atol=1e-9)
    assert len(coef) == 3
    assert 0.0 <= sse < 1e-12


def test_hinge_fit_with_across_term_far_from_datum():
    rng = np.random.default_rng(26)
    d = np.sort(rng.uniform(0.0, 2.0, 400))
    lat = rng.uniform(-0.2, 0.2, 400)
    z = 300.0 + 0.02 * d - 0.07 * np.maximum(0.0, d - 0.85) + 0.03 * lat
    knots = np.arange(0.5, 1.5, 0.05)
    k, coef, sse = hinge_fit(d, z, knots, lat)
    assert knots[k] == pytest.approx(0.85)
    np.testing.assert_allclose(coef, [300.0, 0.02, -0.07, 0.03], atol=1e-7)
    assert sse < 1e-10


def test_hinge_fit_sse_is_least_squares():
    rng = np.random.default_rng(27)
    d = np.sort(rng.uniform(0.0, 2.0, 300))
    lat = rng.uniform(-0.1, 0.1, 300)
    z = 5.0 + 0.01 * d + 0.04 * np.maximum(0.0, d - 1.1) + rng.normal(0, 0.003, 300)
    knots = np.array([0.6, 0.9, 1.1, 1.3])
    k, coef, sse = hinge_fit(d, z, knots, lat)
    ref = []
    for kn in knots:
        x = np.column_stack([np.ones_like(d), d, np.maximum(0.0, d - kn), lat])
        c, *_ = np.linalg.lstsq(x, z, rcond=None)
        ref.append((float(np.sum((z - x @ c) ** 2)), c))
    best = int(np.argmin([r[0] for r in ref]))
    assert k == best == 2
    assert sse == pytest.approx(ref[best][0], rel=1e-6)
    np.testing.assert_allclose(coef, ref[best][1], atol=1e-6)


def test_hinge_fit_knot_beyond_the_data():
    d = np.linspace(0.0, 1.0, 50)
    z = 0.2 - 0.03 * d
    k, coef, sse = hinge_fit(d, z, np.array([1.5, 2.0]))
    assert coef[0] == pytest.approx(0.2, abs=1e-9)
    assert coef[1] == pytest.approx(-0.03, abs=1e-9)
    assert np.isfinite(coef).all()
    assert sse < 1e-12


def test_solve_regular_and_singular():
    rng = np.random.default_rng(28)
    a = rng.normal(size=(3, 4, 4))
    xtx = a @ np.swapaxes(a, -1, -2) + np.eye(4)
    c = rng.normal(size=(3, 4))
    xtz = np.einsum("kij,kj->ki", xtx, c)
    np.testing.assert_allclose(sg._solve(xtx, xtz), c, atol=1e-8)
    # regularised to exact singularity: the minimum-norm solution
    eps = 1e-12
    xtx = np.array([[-eps, 0.0], [0.0, eps]])
    out = sg._solve(xtx, np.array([0.0, 4e-12]))
    np.testing.assert_allclose(out, [0.0, 2.0], atol=1e-9)


def test_solve_rank_deficient_gets_the_ridge():
    # diag(4, 0): the ridge is 1e-12 (1 + mean diagonal) = 3e-12 on the lost direction
    xtx = np.array([[4.0, 0.0], [0.0, 0.0]])
    out = sg._solve(xtx, np.array([4.0, 3e-12]))
    np.testing.assert_allclose(out, [1.0, 1.0], rtol=1e-9)


def test_hinge_fit_far_datum_sse():
    rng = np.random.default_rng(30)
    d = np.sort(rng.uniform(0.0, 2.0, 300))
    z = 1e4 + 0.01 * d + 0.04 * np.maximum(0.0, d - 1.1) + rng.normal(0, 0.003, 300)
    x = np.column_stack([np.ones_like(d), d, np.maximum(0.0, d - 1.1)])
    c, *_ = np.linalg.lstsq(x, z - 1e4, rcond=None)
    ref = float(np.sum((z - 1e4 - x @ c) ** 2))
    k, coef, sse = hinge_fit(d, z, np.array([1.1]))
    assert sse == pytest.approx(ref, rel=1e-6)
    np.testing.assert_allclose(coef[1:], c[1:], atol=1e-6)


def test_hinge_fit_float32_heights():
    rng = np.random.default_rng(31)
    d = np.sort(rng.uniform(0.0, 2.0, 300))
    z = (3.0 + 0.01 * d + 0.04 * np.maximum(0.0, d - 1.1)
         + rng.normal(0, 0.003, 300)).astype(np.float32)
    knots = np.array([0.9, 1.1, 1.3])
    k32, c32, s32 = hinge_fit(d, z, knots)
    k64, c64, s64 = hinge_fit(d, z.astype(np.float64), knots)
    assert k32 == k64
    assert s32 == pytest.approx(s64, rel=1e-9)
    np.testing.assert_allclose(c32, c64, rtol=1e-9)


def test_hinge_fit_without_points():
    k, coef, sse = hinge_fit(np.array([]), np.array([]), np.array([0.5, 1.0]))
    assert k == 0
    np.testing.assert_array_equal(coef, [0.0, 0.0, 0.0])
    assert sse == 0.0


def test_float32_profile_is_fitted_in_double():
    d, z, lat = make_profile(32, [1.2], [0.01, 0.06], noise=0.002, z0=30.0)
    d, z, lat = (a.astype(np.float32) for a in (d, z, lat))
    s32 = run(d, z, lat)
    s64 = run(*(a.astype(np.float64) for a in (d, z, lat)))
    assert len(s32) == len(s64) == 2
    for a, b in zip(s32, s64, strict=True):
        assert (a.d0_m, a.d1_m, a.n) == (b.d0_m, b.d1_m, b.n)
        assert a.slope == pytest.approx(b.slope, rel=1e-9, abs=1e-12)
        assert a.a == pytest.approx(b.a, rel=1e-12)


def test_refit_with_just_enough_points_left():
    # 24 points, the last 8 alternately 0.05 m above and below: 16 are left, enough
    # to segment again without the 8
    d = np.linspace(0.05, 1.2, 24)
    lat = np.zeros(24)
    z = 0.01 * d
    z[16:] += 0.05 * np.array([1.0, -1.0] * 4)
    segs = run(d, z, lat)
    assert len(segs) == 1
    assert segs[0].n == 16
    assert segs[0].d1_m == d[15]
    assert segs[0].slope == pytest.approx(0.01, abs=1e-9)


def test_outliers_across_a_cross_slope():
    # 2 % across a corridor 0.4 m wide, 60 points 0.012 m high: with the across term
    # fitted they are the only points beyond the rejection distance
    d, z, lat = make_profile(25, [1.1], [0.01, 0.05], noise=0.0, cross=0.02, half=0.2)
    idx = np.random.default_rng(26).choice(len(d), 60, replace=False)
    z[idx] += 0.012
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert sum(s.n for s in segs) == len(d) - 60
    assert segs[0].d1_m == pytest.approx(1.1, abs=1e-3)


def test_three_exact_folds_placed_between_bin_edges():
    # both folds between bin edges (30.55 and 70.35 bins): each is placed from the
    # points of its own two pieces
    b1, b2 = 30.55 * STEP, 70.35 * STEP
    d, z, lat = make_profile(27, [b1, b2], [0.0, 0.06, -0.02], noise=0.0, hi=2.8)
    segs = run(d, z, lat)
    assert len(segs) == 3
    assert segs[0].d1_m == pytest.approx(b1, abs=1e-9)
    assert segs[1].d1_m == pytest.approx(b2, abs=1e-9)
    np.testing.assert_allclose([s.slope for s in segs], [0.0, 0.06, -0.02], atol=1e-3)


def test_far_warp_merges_where_the_pieces_meet():
    # a 2 % warp 2.2 m out: the lines meet there, 0.044 m apart at d = 0
    d, z, lat = make_profile(28, [2.2], [0.0, 0.02], hi=3.0)
    segs = run(d, z, lat)
    assert len(segs) == 1


def test_merged_piece_after_a_step_is_refitted_on_its_points():
    # a 0.03 m step at 40 bins, then level and a 2 % warp at 1.7 m: the last two merge
    breaks = [40 * STEP, 1.7]
    d, z, lat = make_profile(29, breaks, [0.0, 0.0, 0.02], [0.03, 0.0], noise=0.0015, hi=2.8)
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert segs[0].d1_m == pytest.approx(40 * STEP, abs=1e-12)
    far = d >= 40 * STEP
    ref = np.polyfit(d[far], true_z(d[far], breaks, [0.0, 0.0, 0.02], [0.03, 0.0]), 1)
    assert segs[1].slope == pytest.approx(ref[0], abs=1.5e-3)
    assert segs[1].a == pytest.approx(ref[1], abs=2e-3)


def test_first_piece_of_one_bin():
    # shortest piece one bin: a raised first bin (0.03 m) is a piece of its own
    rng = np.random.default_rng(40)
    d = np.sort(rng.uniform(0.03, 1.0, 3000))
    lat = rng.uniform(-0.1, 0.1, 3000)
    z = np.where(d < 2 * STEP, 0.03, 0.0) + 0.01 * d
    segs = run(d, z, lat, min_len_m=STEP)
    assert len(segs) == 2
    assert segs[0].d1_m == pytest.approx(2 * STEP, abs=1e-12)
    assert segs[0].n == np.sum(d < 2 * STEP)
    assert segs[1].slope == pytest.approx(0.01, abs=1e-9)


@pytest.mark.parametrize("noise", [0.0, 0.001])
def test_sparse_profile_noise_at_its_floor(noise):
    # fewer than 6 points per 4 bins: the noise is taken at its floor (1.5 mm); a 0.02 m
    # step is a break
    d = 0.05 + 0.9 * STEP * np.arange(40)
    lat = np.zeros(40)
    z = np.where(d < 20 * STEP, 0.0, 0.02)
    z = z + np.random.default_rng(41).normal(0.0, noise, 40) if noise else z
    segs = run(d, z, lat)
    assert len(segs) == 2
    assert segs[0].d1_m == pytest.approx(20 * STEP, abs=1e-12)
    assert segs[0].n == np.sum(d < 20 * STEP)
