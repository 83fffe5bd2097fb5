"""Reference-line fits of :mod:`rampgis.measure.lines` against analytic truth.

Every cloud here is a seeded sample of a plane whose slope along the reference line is
known exactly, so a noise-free fit must return it to rounding error and a noisy one to
within a few hundredths of a percentage point (the accuracy claimed for synthetic data).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.errors import InputDataError
from rampgis.measure.lines import (
    MAX_REACH_M,
    LineFit,
    NotMeasurable,
    PointIndex,
    RefLine,
    fit_line_3d,
    refine_line,
    select_neighbourhood,
    straightedge_gap,
)
from rampgis.measure.params import MeasureParams
from rampgis.units import INTERNATIONAL_FOOT_M, inches_to_m

#: Tolerance on a slope (fraction) fitted to noise-free points.
EXACT = 1e-9
#: 1/4 in, the rejection distance of the protocol.
QUARTER_IN = inches_to_m(0.25)
PAPER = MeasureParams(line_fit="svd")
NON_FINITE = "^points have NaN or infinite coordinates; drop them first$"
NOT_STRAIGHT = ("^only 95 points within 6.3 mm of the fitted line: "
                "the surface is not straight along it$")
POOR_COVER = (r"^the points kept cover less than 50% of the reference line "
              r"\(occlusion or a gap in the scan\)$")
#: The paper's line on whole rows of a grid (a nearest-count cut splits a row unevenly).
PAPER_ROWS = MeasureParams(line_fit="svd", neighbourhood="strip")


@dataclasses.dataclass(frozen=True)
class Scene:
    """A sampled plane, its reference line and the exact values along that line."""

    xyz: np.ndarray
    ref: RefLine
    slope: float
    length_m: float
    ends_m: np.ndarray
    lat: np.ndarray
    along: np.ndarray


def _scene(
    seed: int = 0,
    *,
    length: float = 1.6,
    half_width: float = 0.3,
    density: float = 3000.0,
    slope: float = 0.08,
    cross: float = 0.0,
    z0: float = 12.0,
    noise: float = 0.0,
    angle_deg: float = 0.0,
    origin=(0.0, 0.0),
    grid: bool = False,
    side: int = 0,
) -> Scene:
    """Points of ``z = z0 + slope * t + cross * lat`` around a reference line.

    ``t`` runs along the line from its start, ``lat`` to its left; the line starts at
    *origin* and points at *angle_deg* in plan. ``grid=True`` samples a regular grid
    symmetric about the line instead of uniform random points.
    """
    rng = np.random.default_rng(seed)
    t_lo, t_hi = -0.1, length + 0.1
    if grid:
        step = 1.0 / np.sqrt(density)
        nt = int(round((t_hi - t_lo) / step)) + 1
        nl = 2 * int(round(half_width / step)) + 1
        t, lat = np.meshgrid(np.linspace(t_lo, t_hi, nt),
                             np.linspace(-half_width, half_width, nl))
        t, lat = t.ravel(), lat.ravel()
    else:
        n = int(density * (t_hi - t_lo) * 2 * half_width)
        t = rng.uniform(t_lo, t_hi, n)
        lat = rng.uniform(-half_width, half_width, n)
    z = z0 + slope * t + cross * lat + rng.normal(0.0, noise, len(t)) * (noise > 0)
    a = np.radians(angle_deg)
    e, nrm = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    o = np.asarray(origin, float)
    xy = o + np.outer(t, e) + np.outer(lat, nrm)
    end = o + length * e
    ends = np.array([[*o, z0], [*end, z0 + slope * length]])
    return Scene(
        xyz=np.column_stack([xy, z]),
        ref=RefLine(tuple(o), tuple(end), side=side),
        slope=abs(slope),
        length_m=length * np.hypot(1.0, slope),
        ends_m=ends,
        lat=lat,
        along=t,
    )


def _fit(scene: Scene, params: MeasureParams | None = None, **ref_changes) -> LineFit:
    ref = dataclasses.replace(scene.ref, **ref_changes) if ref_changes else scene.ref
    return refine_line(PointIndex.build(scene.xyz), ref, params or MeasureParams())


# --------------------------------------------------------------------------- PointIndex


def test_build_converts_to_float_and_indexes_plan():
    idx = PointIndex.build(np.array([[0, 0, 1], [2, 1, 3], [4, 5, 6]]))
    assert idx.xyz.dtype == np.float64
    assert idx.tree.m == 2
    np.testing.assert_array_equal(idx.tree.data, [[0, 0], [2, 1], [4, 5]])


@pytest.mark.parametrize("shape", [(5, 2), (5, 4), (3,), (2, 3, 3)])
def test_build_refuses_bad_shapes(shape):
    with pytest.raises(InputDataError, match=r"must be \(n, 3\)"):
        PointIndex.build(np.zeros(shape))


def test_build_refuses_empty_and_non_finite():
    with pytest.raises(InputDataError, match="^no points to measure$"):
        PointIndex.build(np.zeros((0, 3)))
    for bad in (np.nan, np.inf, -np.inf):
        xyz = np.zeros((4, 3))
        xyz[2, 1] = bad
        with pytest.raises(InputDataError, match=NON_FINITE):
            PointIndex.build(xyz)


def test_near_segment_is_the_ball_around_the_midpoint(rng):
    xyz = np.column_stack([rng.uniform(-3, 3, (4000, 2)), np.zeros(4000)])
    idx = PointIndex.build(xyz)
    a, b, reach = np.array([-0.5, 0.2]), np.array([1.1, -0.4]), 0.3
    got = np.sort(idx.near_segment(a, b, reach))
    r = 0.5 * np.hypot(*(b - a)) + reach
    want = np.flatnonzero(np.hypot(*(xyz[:, :2] - 0.5 * (a + b)).T) <= r)
    np.testing.assert_array_equal(got, want)
    assert got.dtype == np.intp


def test_reference_line_length():
    assert RefLine((1.0, 1.0), (4.0, 5.0)).length_m == 5.0


# ------------------------------------------------------------------ line and gap primitives


def test_fit_line_3d_returns_centroid_and_unit_direction(rng):
    t = rng.uniform(-2, 2, 50)
    d_true = np.array([-2.0, 1.0, 0.3]) / np.linalg.norm([-2.0, 1.0, 0.3])
    pts = np.array([5.0, -1.0, 20.0]) + np.outer(t, d_true)
    c, d = fit_line_3d(pts)
    np.testing.assert_allclose(c, pts.mean(axis=0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(d, -d_true, rtol=0, atol=1e-12)  # turned to point the way x grows


def test_fit_line_3d_always_points_the_way_x_grows():
    rng = np.random.default_rng(5)
    for _ in range(30):
        d_true = rng.normal(size=3)
        d_true *= np.sign(d_true[0]) / np.linalg.norm(d_true)
        pts = rng.uniform(-50, 50, 3) + np.outer(rng.uniform(-1, 1, 30), d_true)
        _, d = fit_line_3d(pts)
        np.testing.assert_allclose(d, d_true, rtol=0, atol=1e-12)


def test_fit_line_3d_orients_by_y_when_x_does_not_change():
    pts = np.array([[1.0, 3.0, 0.3], [1.0, 2.0, 0.2], [1.0, 1.0, 0.1], [1.0, 0.0, 0.0]])
    c, d = fit_line_3d(pts)
    np.testing.assert_allclose(c, [1.0, 1.5, 0.15], rtol=0, atol=1e-12)
    assert d[0] == 0.0
    np.testing.assert_allclose(d, np.array([0.0, 1.0, 0.1]) / np.hypot(1.0, 0.1), rtol=0,
                               atol=1e-12)
    rng = np.random.default_rng(6)
    for _ in range(20):
        rise = rng.choice([-0.2, 0.2])
        t = rng.uniform(-1, 1, 30)
        _, d = fit_line_3d(np.column_stack([np.full(30, 2.0), t, rise * t]))
        np.testing.assert_allclose(d, np.array([0.0, 1.0, rise]) / np.hypot(1.0, rise),
                                   rtol=0, atol=1e-12)


def test_fit_line_3d_computes_in_double_precision():
    rng = np.random.default_rng(7)
    pts = (np.array([1200.0, -800.0, 35.0]) + np.outer(rng.uniform(-1, 1, 40), [0.6, 0.8, 0.05])
           + rng.normal(0, 0.01, (40, 3))).astype(np.float32)
    c, d = fit_line_3d(pts)
    c64, d64 = fit_line_3d(pts.astype(np.float64))
    np.testing.assert_allclose(c, c64, rtol=0, atol=1e-9)
    np.testing.assert_allclose(d, d64, rtol=0, atol=1e-12)


def test_straightedge_gap_computes_in_double_precision():
    rng = np.random.default_rng(8)
    pts = (np.array([300.0, 200.0, 10.0]) + rng.uniform(-1, 1, (20, 3))).astype(np.float32)
    c = np.array([300.1, 199.9, 10.0], np.float32)
    d = (np.array([0.6, 0.8, 0.05]) / np.linalg.norm([0.6, 0.8, 0.05])).astype(np.float32)
    want = straightedge_gap(pts.astype(np.float64), c.astype(np.float64), d.astype(np.float64))
    np.testing.assert_allclose(straightedge_gap(pts, c, d), want, rtol=0, atol=1e-12)


def test_straightedge_gap_ignores_offsets_along_and_sideways():
    d = np.array([3.0, 1.0, 0.4])
    d /= np.linalg.norm(d)
    c = np.array([2.0, -1.0, 5.0])
    side = np.array([-1.0, 3.0, 0.0]) / np.sqrt(10.0)  # horizontal, across the line
    up = np.cross(d, side)  # in the line's vertical plane, normal to the line
    up /= np.linalg.norm(up)
    along = np.array([-1.7, 0.0, 0.4, 2.2])
    across = np.array([0.5, -0.8, 0.0, 0.3])
    gaps = np.array([0.002, 0.01, 0.0, 0.004])
    sign = np.array([1.0, -1.0, 1.0, -1.0])
    pts = c + np.outer(along, d) + np.outer(across, side) + np.outer(sign * gaps, up)
    np.testing.assert_allclose(straightedge_gap(pts, c, d), gaps, rtol=0, atol=1e-12)


def test_straightedge_gap_of_a_vertical_line_is_the_plan_distance():
    pts = np.array([[1.3, 2.4, 9.0], [1.0, 2.0, -4.0]])
    gap = straightedge_gap(pts, np.array([1.0, 2.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(gap, [0.5, 0.0], rtol=0, atol=1e-12)


# ----------------------------------------------------------------------- neighbourhoods


def _brute_eligible(xyz, ref, lo, hi, reach):
    a, b = np.asarray(ref.start, float), np.asarray(ref.end, float)
    e = (b - a) / np.hypot(*(b - a))
    rel = xyz[:, :2] - a
    t, d = rel @ e, rel @ np.array([-e[1], e[0]])
    ok = (t >= lo) & (t <= hi) & (np.abs(d) <= reach)
    if ref.side:
        ok &= ref.side * d >= 0
    return ok, np.abs(d)


def test_too_short_line_is_refused_even_at_twice_the_trim():
    idx = PointIndex.build(_scene().xyz)
    params = MeasureParams(end_trim_m=0.25)
    with pytest.raises(NotMeasurable, match="too short"):
        select_neighbourhood(idx, RefLine((0.0, 0.0), (0.5, 0.0)), params)
    sel, _ = select_neighbourhood(idx, RefLine((0.0, 0.0), (0.5 + 1e-9, 0.0)), params)
    assert len(sel) == 0  # long enough, though nothing is left between the trims


def test_boundary_points_are_eligible():
    """Points exactly at the trimmed ends, on the line and at the reach are used."""
    params = MeasureParams(neighbourhood="strip", n_nearest=20, min_points=3)
    lo, hi, w = params.end_trim_m, 2.0 - params.end_trim_m, params.strip_max_half_width_m
    inside = np.array([[lo, 0.0, 0.0], [hi, 0.0, 0.0], [1.0, w, 0.0], [1.0, -w, 0.0],
                       [1.0, 0.0, 0.0]])
    outside = np.array([[lo - 1e-6, 0.0, 0.0], [hi + 1e-6, 0.0, 0.0], [1.0, w + 1e-6, 0.0]])
    idx = PointIndex.build(np.vstack([inside, outside]))
    sel, reach = select_neighbourhood(idx, RefLine((0.0, 0.0), (2.0, 0.0)), params)
    assert sorted(sel) == [0, 1, 2, 3, 4]
    assert reach == w
    for side, want in ((1, [0, 1, 2, 4]), (-1, [0, 1, 3, 4])):
        sel, _ = select_neighbourhood(idx, RefLine((0.0, 0.0), (2.0, 0.0), side=side), params)
        assert sorted(sel) == want
    near = dataclasses.replace(params, neighbourhood="nearest")
    sel, reach = select_neighbourhood(idx, RefLine((0.0, 0.0), (2.0, 0.0)), near)
    assert sorted(sel) == [0, 1, 2, 3, 4, 7]
    assert reach == pytest.approx(w + 1e-6, abs=1e-15)


@pytest.mark.parametrize("side", [0, 1, -1])
@pytest.mark.parametrize("density", [1500.0, 20000.0])
def test_nearest_takes_the_closest_eligible_points(side, density):
    s = _scene(3, density=density, angle_deg=37.0, origin=(4.0, -2.0), side=side)
    params = MeasureParams()
    sel, reach = select_neighbourhood(PointIndex.build(s.xyz), s.ref, params)
    ok, dist = _brute_eligible(s.xyz, s.ref, params.end_trim_m,
                               s.ref.length_m - params.end_trim_m, MAX_REACH_M)
    order = np.flatnonzero(ok)[np.argsort(dist[ok])]
    assert len(sel) == params.n_nearest == len(set(sel.tolist()))
    assert set(sel.tolist()) == set(order[: params.n_nearest].tolist())
    assert reach == dist[order[params.n_nearest - 1]]


@pytest.mark.parametrize("n_nearest", [600, 199])
def test_nearest_in_a_sparse_cloud_reaches_one_metre_and_no_further(rng, n_nearest):
    t = rng.uniform(0.1, 1.9, 400)
    lat = np.concatenate([rng.uniform(-0.98, 0.98, 200), rng.uniform(1.02, 1.5, 200)])
    xyz = np.column_stack([t, lat, 0.05 * t])
    params = MeasureParams(n_nearest=n_nearest)
    sel, reach = select_neighbourhood(PointIndex.build(xyz), RefLine((0.0, 0.0), (2.0, 0.0)),
                                      params)
    want = np.argsort(np.abs(lat[:200]))[: min(n_nearest, 200)]
    assert sorted(sel.tolist()) == sorted(want.tolist())
    assert reach == np.abs(lat[want]).max()


def test_nearest_with_nothing_near_returns_nothing():
    xyz = np.array([[1.0, 1.5, 0.0], [1.2, -1.7, 0.0]])
    sel, _ = select_neighbourhood(PointIndex.build(xyz), RefLine((0.0, 0.0), (2.0, 0.0)),
                                  MeasureParams())
    assert len(sel) == 0


@pytest.mark.parametrize("side", [0, 1])
def test_strip_half_width_follows_the_density(side):
    s = _scene(4, density=2500.0, angle_deg=-20.0, side=side)
    params = MeasureParams(neighbourhood="strip", n_nearest=300)
    sel, reach = select_neighbourhood(PointIndex.build(s.xyz), s.ref, params)
    lo, hi = params.end_trim_m, s.ref.length_m - params.end_trim_m
    wide, _ = _brute_eligible(s.xyz, s.ref, lo, hi, params.strip_max_half_width_m)
    # the density of the widest strip sizes a strip that would hold n_nearest points
    want = params.n_nearest * params.strip_max_half_width_m / wide.sum()
    assert params.strip_min_half_width_m < want < params.strip_max_half_width_m
    assert reach == pytest.approx(want, rel=1e-12)
    ok, _ = _brute_eligible(s.xyz, s.ref, lo, hi, reach)
    assert set(sel.tolist()) == set(np.flatnonzero(ok).tolist())
    assert abs(len(sel) - params.n_nearest) < 60


def test_strip_half_width_is_clipped():
    params = MeasureParams(neighbourhood="strip", n_nearest=300)
    dense = _scene(5, density=40000.0, half_width=0.12)
    _, reach = select_neighbourhood(PointIndex.build(dense.xyz), dense.ref, params)
    assert reach == params.strip_min_half_width_m
    sparse = _scene(5, density=500.0)
    sel, reach = select_neighbourhood(PointIndex.build(sparse.xyz), sparse.ref, params)
    assert reach == params.strip_max_half_width_m
    ok, _ = _brute_eligible(sparse.xyz, sparse.ref, params.end_trim_m,
                            sparse.ref.length_m - params.end_trim_m, reach)
    assert set(sel.tolist()) == set(np.flatnonzero(ok).tolist())


def test_strip_in_a_very_sparse_cloud_on_a_long_line():
    """Fewer than one point per square metre still sizes the strip from the density."""
    xs = np.linspace(5.0, 95.0, 10)
    xyz = np.column_stack([xs, np.tile([0.01, -0.02], 5), 0.02 * xs])
    params = MeasureParams(neighbourhood="strip", n_nearest=3, min_points=3)
    _, reach = select_neighbourhood(PointIndex.build(xyz), RefLine((0.0, 0.0), (100.0, 0.0)),
                                    params)
    density = 10 / (2 * params.strip_max_half_width_m * (100.0 - 2 * params.end_trim_m))
    assert density < 1.0
    want = 3 / (density * 2 * (100.0 - 2 * params.end_trim_m))
    assert reach == pytest.approx(max(want, params.strip_min_half_width_m), rel=1e-12)


def test_strip_with_no_points_keeps_the_widest_strip():
    params = MeasureParams(neighbourhood="strip")
    xyz = np.array([[1.0, 0.5, 0.0]])
    sel, reach = select_neighbourhood(PointIndex.build(xyz), RefLine((0.0, 0.0), (2.0, 0.0)),
                                      params)
    assert len(sel) == 0 and reach == params.strip_max_half_width_m


def test_pool_restricts_the_points(rng):
    s = _scene(6)
    pool = rng.random(len(s.xyz)) < 0.5
    sel, _ = select_neighbourhood(PointIndex.build(s.xyz), dataclasses.replace(s.ref, pool=pool),
                                  MeasureParams())
    assert len(sel) == 600 and pool[sel].all()


# ------------------------------------------------------------------- noise-free slopes


@pytest.mark.parametrize("neighbourhood", ["nearest", "strip"])
@pytest.mark.parametrize("slope", [0.0, 0.012, -0.05, 0.083, 0.3])
def test_plane_fit_is_exact_on_a_plane(slope, neighbourhood):
    s = _scene(1, slope=slope, cross=0.021, angle_deg=113.0, origin=(-7.0, 3.0))
    params = MeasureParams(neighbourhood=neighbourhood)
    fit = _fit(s, params)
    sel, _ = select_neighbourhood(PointIndex.build(s.xyz), s.ref, params)
    assert fit.n_points == len(sel)
    assert fit.slope == pytest.approx(s.slope, abs=EXACT)
    assert fit.length_m == pytest.approx(s.length_m, abs=1e-9)
    np.testing.assert_allclose(fit.ends_m, s.ends_m, rtol=0, atol=1e-9)
    assert fit.n_iter == 1


@pytest.mark.parametrize("slope", [0.0, 0.02, -0.08, 0.25])
def test_svd_fit_is_exact_on_a_symmetric_grid(slope):
    s = _scene(slope=slope, grid=True, density=2500.0, angle_deg=0.0)
    fit = _fit(s, PAPER_ROWS)
    sel, _ = select_neighbourhood(PointIndex.build(s.xyz), s.ref, PAPER_ROWS)
    assert fit.slope == pytest.approx(s.slope, abs=EXACT)
    assert fit.length_m == pytest.approx(s.length_m, abs=1e-9)
    np.testing.assert_allclose(fit.ends_m, s.ends_m, rtol=0, atol=1e-9)
    assert fit.n_iter == 1 and fit.n_points == len(sel)


def test_sine_and_tangent_differ_on_a_steep_line():
    """At 8 % rise over run and rise over 3-D length differ by 0.026 pp: the fit is tan."""
    s = _scene(2, slope=0.08)
    fit = _fit(s)
    assert abs(fit.slope - 0.08 / np.hypot(1.0, 0.08)) > 2e-4
    assert fit.slope == pytest.approx(0.08, abs=EXACT)


@pytest.mark.parametrize("side", [1, -1])
def test_cross_slope_does_not_leak_into_a_one_sided_strip(side):
    s = _scene(8, slope=0.01, cross=0.08, side=side, angle_deg=200.0)
    fit = _fit(s)
    sel, _ = select_neighbourhood(PointIndex.build(s.xyz), s.ref, MeasureParams())
    assert fit.n_points == len(sel)  # the slope across is modelled: no point is off it
    assert fit.slope == pytest.approx(0.01, abs=EXACT)
    np.testing.assert_allclose(fit.ends_m, s.ends_m, rtol=0, atol=1e-9)


def test_points_on_one_line_need_no_cross_term():
    """A single row of points (no spread across) fits; the far end sits on the line."""
    t = np.linspace(-0.05, 2.05, 200)
    xyz = np.column_stack([t, np.full_like(t, 4e-4), 95.0 + 0.06 * t])
    fit = refine_line(PointIndex.build(xyz), RefLine((0.0, 0.0), (2.0, 0.0)), MeasureParams())
    assert fit.slope == pytest.approx(0.06, abs=EXACT)
    np.testing.assert_allclose(fit.ends_m, [[0.0, 0.0, 95.0], [2.0, 0.0, 95.12]], rtol=0, atol=1e-9)


def test_narrow_band_keeps_points_within_a_quarter_inch():
    """In a band too narrow for a cross term, a point 5.5 mm off on either side is kept."""
    t = np.linspace(0.05, 1.95, 100)
    lat = np.where(np.arange(100) % 2, 1e-4, -1e-4)
    z = 0.03 * t
    z[[20, 70]] += 0.0055
    lat[20], lat[70] = 0.0015, -0.0015
    fit = refine_line(PointIndex.build(np.column_stack([t, lat, z])),
                      RefLine((0.0, 0.0), (2.0, 0.0)), MeasureParams())
    assert fit.n_points == 100


def test_band_with_a_millimetre_spread_fits_the_slope_across():
    """Spread across of 1 mm (std) is enough for the cross term, even at 7 mm per mm."""
    t = np.linspace(0.05, 1.95, 100)
    lat = np.tile([1e-3, -1e-3], 50)
    xyz = np.column_stack([t, lat, 0.02 * t + 7.0 * lat])
    fit = refine_line(PointIndex.build(xyz), RefLine((0.0, 0.0), (2.0, 0.0)), MeasureParams())
    assert fit.n_points == 100
    assert fit.slope == pytest.approx(0.02, abs=EXACT)


# ----------------------------------------------------------------------------- noise


def _noisy_errors(params, seeds, **kw):
    errors = []
    for seed in seeds:
        s = _scene(seed, **kw)
        errors.append(_fit(s, params).slope - s.slope)
    return np.array(errors)


@pytest.mark.parametrize("params", [MeasureParams(), PAPER], ids=["plane", "svd"])
def test_realistic_noise_is_unbiased_to_hundredths_of_a_percent(params):
    """1500 pts/m2 and 3 mm noise: the paper's 600 points give ~0.02 pp per line."""
    err = 100 * _noisy_errors(params, range(40), slope=0.08, noise=0.003, density=1500.0,
                              half_width=0.3, angle_deg=31.0)
    assert np.abs(err).mean() < 0.03
    assert abs(err.mean()) < 0.012
    assert np.abs(err).max() < 0.1


def test_dense_noisy_strip_is_within_hundredths():
    params = MeasureParams(neighbourhood="strip", n_nearest=6000)
    err = 100 * _noisy_errors(params, range(100, 110), slope=-0.075, noise=0.003,
                              density=25000.0, half_width=0.12, angle_deg=-64.0)
    assert np.abs(err).max() < 0.035
    assert abs(err.mean()) < 0.012


def test_noisy_length_and_ends():
    s = _scene(11, slope=0.06, noise=0.003, density=3000.0, angle_deg=75.0, origin=(2.0, 9.0))
    e = (s.ends_m[1, :2] - s.ends_m[0, :2]) / 1.6
    for params in (MeasureParams(), PAPER):
        fit = _fit(s, params)
        assert fit.length_m == pytest.approx(s.length_m, abs=2e-4)
        # the paper's free line runs through the points' centroid, a little to one side
        np.testing.assert_allclose((fit.ends_m[:, :2] - s.ends_m[0, :2]) @ e, [0.0, 1.6],
                                   rtol=0, atol=1e-4)
        np.testing.assert_allclose(fit.ends_m[:, 2], s.ends_m[:, 2], rtol=0, atol=1e-3)
    np.testing.assert_allclose(_fit(s).ends_m[:, :2], s.ends_m[:, :2], rtol=0, atol=1e-12)


# -------------------------------------------------------------------------- outliers


def _with_outliers(scene: Scene, frac: float, lo: float, hi: float, seed: int = 0):
    """Move a fraction of the points up or down by *lo* to *hi*; return them and the mask.

    The points moved are chosen by their position along and their distance across the
    line, so on a grid they come in mirror pairs and the rest stay balanced across it.
    """
    rng = np.random.default_rng(seed)
    key = np.round(1e4 * scene.along).astype(np.int64) * 7919 + np.round(
        1e4 * np.abs(scene.lat)).astype(np.int64)
    bad = (rng.random(100003) < frac)[key % 100003]
    xyz = scene.xyz.copy()
    xyz[bad, 2] += rng.choice([-1.0, 1.0], bad.sum()) * rng.uniform(lo, hi, bad.sum())
    return xyz, bad


@pytest.mark.parametrize("params", [MeasureParams(), PAPER_ROWS], ids=["plane", "svd"])
def test_outliers_beyond_a_quarter_inch_are_dropped_exactly(params):
    s = _scene(12, slope=0.07, grid=params.line_fit == "svd", density=2500.0)
    xyz, bad = _with_outliers(s, 0.05, 0.03, 0.2)
    idx = PointIndex.build(xyz)
    sel, _ = select_neighbourhood(idx, s.ref, params)
    fit = refine_line(idx, s.ref, params)
    assert fit.slope == pytest.approx(0.07, abs=EXACT)
    assert fit.length_m == pytest.approx(s.length_m, abs=1e-9)
    assert fit.n_points == (~bad[sel]).sum() < len(sel)
    # the paper's loop drops the outliers, then finds nothing more; the plane fit may
    # take one more round to take back inliers its first, pulled fit dropped
    assert fit.n_iter == 2 if params.line_fit == "svd" else fit.n_iter in (2, 3)


@pytest.mark.parametrize("params", [MeasureParams(), PAPER_ROWS], ids=["plane", "svd"])
def test_outliers_just_over_a_quarter_inch_are_dropped(params):
    s = _scene(13, slope=0.05, grid=params.line_fit == "svd", density=2500.0)
    xyz, bad = _with_outliers(s, 0.02, QUARTER_IN + 0.0004, QUARTER_IN + 0.001, seed=3)
    idx = PointIndex.build(xyz)
    sel, _ = select_neighbourhood(idx, s.ref, params)
    fit = refine_line(idx, s.ref, params)
    assert fit.n_points == (~bad[sel]).sum()
    assert fit.slope == pytest.approx(0.05, abs=EXACT)


def test_points_just_inside_a_quarter_inch_are_kept():
    s = _scene(14, slope=0.0, z0=0.0)
    xyz = s.xyz.copy()
    near = np.abs(s.along - 0.8) < 0.01
    xyz[near, 2] = np.where(s.lat[near] > 0, 1, -1) * (QUARTER_IN - 1e-4)
    fit = _fit(dataclasses.replace(s, xyz=xyz))
    assert fit.n_points == 600


def test_gap_of_exactly_a_quarter_inch_is_kept():
    """A point exactly 1/4 in above a flat, exact fit is within the tolerance."""
    xs = np.linspace(0.1, 1.9, 40)
    xyz = np.column_stack([np.repeat(xs, 2), np.tile([-0.05, 0.05], 40), np.zeros(80)])
    xyz = np.vstack([xyz, [[1.0, 0.0, QUARTER_IN], [1.0, 0.0, -QUARTER_IN]]])
    for params in (MeasureParams(min_points=3), dataclasses.replace(PAPER, min_points=3)):
        fit = refine_line(PointIndex.build(xyz), RefLine((0.0, 0.0), (2.0, 0.0)), params)
        assert fit.n_points == 82 and fit.n_iter == 1


def test_plane_fit_takes_back_points_an_early_fit_dropped():
    """Heavy outliers at one end tilt the first fit; the inliers it lost come back."""
    s = _scene(15, slope=0.02, density=3000.0)
    xyz = s.xyz.copy()
    bad = (s.along > 1.3) & (np.arange(len(xyz)) % 3 == 0)
    xyz[bad, 2] += 0.08
    idx = PointIndex.build(xyz)
    sel, _ = select_neighbourhood(idx, s.ref, MeasureParams())
    fit = refine_line(idx, s.ref, MeasureParams())
    assert fit.slope == pytest.approx(0.02, abs=EXACT)
    assert fit.n_points == (~bad[sel]).sum()
    assert fit.n_iter >= 3
    paper = refine_line(idx, s.ref, PAPER)  # the paper's loop never takes a point back
    assert paper.n_points < (~bad[sel]).sum()


@pytest.mark.parametrize("params", [MeasureParams(), PAPER_ROWS], ids=["plane", "svd"])
def test_one_round_only_when_max_iter_is_one(params):
    s = _scene(16, slope=0.04, grid=True, density=2500.0)
    xyz, bad = _with_outliers(s, 0.1, 0.03, 0.05, seed=5)
    fit = refine_line(PointIndex.build(xyz), s.ref, dataclasses.replace(params, max_iter=1))
    assert fit.n_iter == 1
    if params.line_fit == "plane":  # the one fit rests on every point, outliers included
        assert abs(fit.slope - 0.04) > 1e-5
    else:  # the paper refits once on what the round kept
        assert fit.slope == pytest.approx(0.04, abs=EXACT)


def test_noise_with_outliers_is_within_hundredths():
    """8 % of the points 2-30 cm off the surface cost the default fit no accuracy."""
    errs = []
    for seed in range(20, 60):
        s = _scene(seed, slope=0.08, noise=0.003, density=1500.0)
        xyz, _ = _with_outliers(s, 0.08, 0.02, 0.3, seed=seed)
        errs.append(_fit(dataclasses.replace(s, xyz=xyz)).slope - 0.08)
    err = 100 * np.array(errs)
    assert np.abs(err).mean() < 0.03
    assert abs(err.mean()) < 0.012
    assert np.abs(err).max() < 0.1


# --------------------------------------------------------------------- what cannot be measured


def test_exactly_min_points_near_is_enough():
    t = np.linspace(0.1, 1.9, 20)
    xyz = np.column_stack([t, np.tile([-0.01, 0.01], 10), 0.03 * t])
    fit = refine_line(PointIndex.build(xyz), RefLine((0.0, 0.0), (2.0, 0.0)), MeasureParams())
    assert fit.n_points == 20
    with pytest.raises(NotMeasurable, match="19 points near"):
        refine_line(PointIndex.build(xyz[1:]), RefLine((0.0, 0.0), (2.0, 0.0)),
                    MeasureParams())


@pytest.mark.parametrize("params", [MeasureParams(), PAPER], ids=["plane", "svd"])
def test_exactly_min_points_left_is_enough(params):
    t = np.linspace(0.1, 1.9, 100)
    z = 0.03 * t
    z[[10, 50, 90]] += 0.01
    z[[30, 70]] -= 0.01
    xyz = np.column_stack([t, np.zeros(100), z])
    ref = RefLine((0.0, 0.0), (2.0, 0.0))
    fit = refine_line(PointIndex.build(xyz), ref, dataclasses.replace(params, min_points=95))
    assert fit.n_points == 95
    assert fit.slope == pytest.approx(0.03, abs=EXACT)
    with pytest.raises(NotMeasurable, match=NOT_STRAIGHT):
        refine_line(PointIndex.build(xyz), ref, dataclasses.replace(params, min_points=96))


def test_cover_of_exactly_half_the_line_is_enough():
    params = MeasureParams(end_trim_m=0.25)  # usable 2.0 m of a 2.5 m line
    ref = RefLine((0.0, 0.0), (2.5, 0.0))
    t = np.linspace(0.25, 1.25, 101)
    xyz = np.column_stack([np.repeat(t, 2), np.tile([-0.02, 0.02], 101), np.repeat(0.04 * t, 2)])
    fit = refine_line(PointIndex.build(xyz), ref, params)
    assert fit.slope == pytest.approx(0.04, abs=EXACT)
    assert fit.length_m == pytest.approx(2.5 * np.hypot(1, 0.04), abs=1e-9)
    with pytest.raises(NotMeasurable, match=POOR_COVER):
        refine_line(PointIndex.build(xyz[:-2]), ref, params)


def test_cover_counts_only_the_points_kept():
    s = _scene(17, slope=0.03)
    xyz = s.xyz.copy()
    far = s.along > 0.6  # rubble beyond 0.6 m: nothing there within 1/4 in of the surface
    rng = np.random.default_rng(17)
    xyz[far, 2] += rng.choice([-1.0, 1.0], far.sum()) * rng.uniform(0.03, 0.5, far.sum())
    with pytest.raises(NotMeasurable, match="cover"):
        _fit(dataclasses.replace(s, xyz=xyz))


def test_vertical_lines_cannot_be_measured():
    z = np.linspace(0.0, 2.0, 50)
    column = np.column_stack([np.full(50, 1.0), np.zeros(50), z])
    with pytest.raises(NotMeasurable, match="^the fitted line is vertical$"):
        refine_line(PointIndex.build(column), RefLine((0.0, 0.0), (2.0, 0.0)), PAPER)
    t = np.linspace(0.1, 1.9, 60)
    wall = np.column_stack([t, np.tile([-0.01, 0.01], 30), 2e6 * t])
    with pytest.raises(NotMeasurable, match="vertical"):
        refine_line(PointIndex.build(wall), RefLine((0.0, 0.0), (2.0, 0.0)), MeasureParams())
    steep = wall.copy()
    steep[:, 2] = 1e4 * t
    fit = refine_line(PointIndex.build(steep), RefLine((0.0, 0.0), (2.0, 0.0)), MeasureParams())
    assert fit.slope == pytest.approx(1e4, rel=1e-9)


# ------------------------------------------------------------------------------ ends


@pytest.mark.parametrize("params", [MeasureParams(), PAPER_ROWS], ids=["plane", "svd"])
def test_bounds_set_the_ends_on_the_fitted_line(params):
    s = _scene(18, slope=0.05, z0=3.0, grid=True, density=2500.0)  # along +x from (0, 0)
    start_bound = ((0.3, -1.0), (0.0, 7.0))  # the line x = 0.3
    end_bound = ((1.5, 0.0), (-0.1, 0.1))  # the line x + y = 1.5
    fit = _fit(s, params, start_bound=start_bound, end_bound=end_bound)
    np.testing.assert_allclose(fit.ends_m, [[0.3, 0.0, 3.015], [1.5, 0.0, 3.075]], rtol=0,
                               atol=1e-9)
    assert fit.length_m == pytest.approx(1.2 * np.hypot(1.0, 0.05), abs=1e-9)


@pytest.mark.parametrize("params", [MeasureParams(), PAPER_ROWS], ids=["plane", "svd"])
def test_bounds_on_a_turned_line(params):
    o, ang = np.array([3.0, -2.0]), np.radians(30.0)
    s = _scene(25, slope=-0.06, z0=2.0, grid=True, density=2500.0, angle_deg=30.0, origin=o)
    e = np.array([np.cos(ang), np.sin(ang)])
    bounds = []
    for t_at, turn, scale in ((0.25, 70.0, 3.0), (1.4, -45.0, 0.2)):
        g = (scale * np.array([np.cos(ang + np.radians(turn)),
                               np.sin(ang + np.radians(turn))])).astype(np.float32)
        g64 = g.astype(np.float64)
        bounds.append((o + t_at * e - 20.0 * g64 / np.hypot(*g64), g))  # q 20 m away
    fit = _fit(s, params, start_bound=bounds[0], end_bound=bounds[1])
    want = [[*(o + 0.25 * e), 2.0 - 0.06 * 0.25], [*(o + 1.4 * e), 2.0 - 0.06 * 1.4]]
    np.testing.assert_allclose(fit.ends_m, want, rtol=0, atol=1e-9)
    assert fit.length_m == pytest.approx(1.15 * np.hypot(1.0, 0.06), abs=1e-9)


def test_nearly_parallel_bound_falls_back_to_the_perpendicular_foot():
    s = _scene(19, slope=0.05, z0=0.0)
    a = np.radians(10.0)
    at_limit = ((0.0, 0.5), (np.cos(a), np.sin(a)))  # meets the line at 10 degrees
    fit = _fit(s, start_bound=at_limit)
    x0 = -0.5 / np.tan(a)
    np.testing.assert_allclose(fit.ends_m[0], [x0, 0.0, 0.05 * x0], rtol=0, atol=1e-9)
    b = np.radians(9.9)
    below = ((0.0, 0.5), (0.2 * np.cos(b), -0.2 * np.sin(b)))
    fit = _fit(s, start_bound=below, end_bound=below)
    np.testing.assert_allclose(fit.ends_m, s.ends_m, rtol=0, atol=1e-9)


def test_ends_are_feet_of_perpendiculars_from_the_anchors():
    """The paper's line through one side's points runs beside the reference line."""
    s = _scene(20, slope=-0.04, z0=1.0, grid=True, density=2500.0, side=1)
    fit = _fit(s, PAPER_ROWS)
    assert fit.ends_m[0, 1] == pytest.approx(fit.ends_m[1, 1], abs=1e-12)
    assert fit.ends_m[0, 1] > 0.005
    np.testing.assert_allclose(fit.ends_m[:, 0], [0.0, 1.6], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fit.ends_m[:, 2], s.ends_m[:, 2], rtol=0, atol=1e-9)
    assert fit.slope == pytest.approx(0.04, abs=EXACT)
    assert fit.length_m == pytest.approx(s.length_m, abs=1e-9)
    backwards = _fit(s, PAPER_ROWS, start=s.ref.end, end=s.ref.start, side=-1)
    np.testing.assert_allclose(backwards.ends_m, fit.ends_m[::-1], rtol=0, atol=1e-9)


def test_half_width_is_the_reach_of_the_neighbourhood():
    s = _scene(21, density=1500.0)
    for params in (MeasureParams(), MeasureParams(neighbourhood="strip")):
        _, reach = select_neighbourhood(PointIndex.build(s.xyz), s.ref, params)
        assert _fit(s, params).half_width_m == reach


# ------------------------------------------------------------------------ invariances

_INVARIANT = settings(max_examples=25, deadline=None, derandomize=True)


@_INVARIANT
@given(angle=st.floats(-180.0, 180.0), dx=st.floats(-500.0, 500.0),
       dy=st.floats(-500.0, 500.0), dz=st.floats(-100.0, 100.0),
       slope=st.floats(-0.15, 0.15), fit=st.sampled_from(["plane", "svd"]))
def test_rotation_and_translation_change_nothing(angle, dx, dy, dz, slope, fit):
    base = _scene(22, slope=slope, noise=0.003, density=1500.0)
    params = MeasureParams(line_fit=fit)
    ref_fit = _fit(base, params)
    c, s_ = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    rot = np.array([[c, -s_], [s_, c]])
    shift = np.array([dx, dy])
    xyz = np.column_stack([base.xyz[:, :2] @ rot.T + shift, base.xyz[:, 2] + dz])
    ref = RefLine(tuple(rot @ np.asarray(base.ref.start) + shift),
                  tuple(rot @ np.asarray(base.ref.end) + shift))
    moved = refine_line(PointIndex.build(xyz), ref, params)
    assert moved.slope == pytest.approx(ref_fit.slope, abs=1e-9)
    assert moved.length_m == pytest.approx(ref_fit.length_m, abs=1e-8)
    assert moved.n_points == ref_fit.n_points
    ends = np.column_stack([ref_fit.ends_m[:, :2] @ rot.T + shift, ref_fit.ends_m[:, 2] + dz])
    np.testing.assert_allclose(moved.ends_m, ends, rtol=0, atol=1e-7)


@_INVARIANT
@given(scale=st.sampled_from([INTERNATIONAL_FOOT_M, 1.0 / INTERNATIONAL_FOOT_M, 0.5, 2.0]),
       fit=st.sampled_from(["plane", "svd"]), hood=st.sampled_from(["nearest", "strip"]))
def test_units_scale_out(scale, fit, hood):
    """Metres and feet measure the same once every length is in the same unit."""
    base = _scene(23, slope=0.07, noise=0.003, density=4000.0, half_width=0.25)
    params = MeasureParams(line_fit=fit, neighbourhood=hood)
    lengths = ("strip_min_half_width_m", "strip_max_half_width_m", "reject_m", "end_trim_m")
    scaled = dataclasses.replace(params, **{k: scale * getattr(params, k) for k in lengths})
    ref = RefLine(tuple(scale * np.asarray(base.ref.start)),
                  tuple(scale * np.asarray(base.ref.end)))
    a = _fit(base, params)
    b = refine_line(PointIndex.build(scale * base.xyz), ref, scaled)
    assert b.slope == pytest.approx(a.slope, abs=1e-12)
    assert b.length_m == pytest.approx(scale * a.length_m, rel=1e-12)
    assert b.half_width_m == pytest.approx(scale * a.half_width_m, rel=1e-12)
    assert (b.n_points, b.n_iter) == (a.n_points, a.n_iter)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(slope=st.floats(-0.3, 0.3), cross=st.floats(-0.1, 0.1), angle=st.floats(-180, 180),
       density=st.floats(800.0, 8000.0), hood=st.sampled_from(["nearest", "strip"]))
def test_any_plane_any_direction_any_density_is_exact(slope, cross, angle, density, hood):
    s = _scene(24, slope=slope, cross=cross, angle_deg=angle, density=density,
               origin=(30.0, -40.0))
    fit = _fit(s, MeasureParams(neighbourhood=hood))
    assert fit.slope == pytest.approx(s.slope, abs=EXACT)
    assert fit.length_m == pytest.approx(s.length_m, abs=1e-9)
    np.testing.assert_allclose(fit.ends_m, s.ends_m, rtol=0, atol=1e-9)
