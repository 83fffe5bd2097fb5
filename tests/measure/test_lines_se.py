"""Standard errors of reference-line slopes (:mod:`rampgis.measure.lines`).

The standard error of a fitted slope is checked three ways: exactly, against an
ordinary least squares formula written out here (classical ``sigma^2 / S_tt`` and a
block sandwich over eight contiguous blocks along the line, the larger one, times the
truncation factor solved here with :func:`scipy.optimize.brentq` on the variance of a
truncated normal); statistically, by the share of seeded noisy planes whose true slope
lies within two standard errors of the fitted one; and by its trends (more points,
more noise, a warp along the line).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import norm, truncnorm

from rampgis.measure import lines
from rampgis.measure.lines import (
    LineFit,
    PointIndex,
    RefLine,
    fit_line_3d,
    refine_line,
    rejection_factor,
    select_neighbourhood,
)
from rampgis.measure.params import MeasureParams
from rampgis.units import inches_to_m

QUARTER_IN = inches_to_m(0.25)
PLANE = MeasureParams()
SVD = MeasureParams(line_fit="svd")


# --------------------------------------------------------------- independent formulas


def _kappa(k: float) -> float:
    """Variance of a standard normal truncated to ``|r| <= k``."""
    return float(truncnorm(-k, k).var())


def ref_factor(res, c: float) -> float:
    """Truncation factor ``1 / kappa(k)`` with ``s^2 / c^2 = kappa(k) / k^2``."""
    r = np.asarray(res, float)
    if len(r) < 3 or not c > 0:
        return 1.0
    ratio = float(np.mean(r * r)) / c**2
    if not ratio > 0:
        return 1.0
    f = lambda k: _kappa(k) / k**2 - ratio  # noqa: E731
    if f(20.0) > 0:
        return 1.0
    k = 0.05 if f(0.05) < 0 else brentq(f, 0.05, 20.0, xtol=1e-15, rtol=1e-15)
    return 1.0 / max(_kappa(k), 0.05)


def ols_se(cols, res, t, reject_m: float = 0.0, blocks: int = 8):
    """SE of the coefficient of ``cols[1]``: max(classical, block sandwich) * factor."""
    x = np.column_stack(cols).astype(float)
    res = np.asarray(res, float)
    n, p = x.shape
    dof = n - p
    xtx_inv = np.linalg.inv(x.T @ x)
    classical = xtx_inv[1, 1] * float(np.sum(res**2)) / dof
    order = sorted(range(n), key=lambda i: t[i])  # stable
    g = min(blocks, n)
    sizes = [n // g + (1 if j < n % g else 0) for j in range(g)]
    w = xtx_inv[1] @ x.T  # influence of each point on the coefficient
    robust, start = 0.0, 0
    for size in sizes:
        idx = order[start:start + size]
        start += size
        robust += float(np.sum(w[idx] * res[idx])) ** 2
    robust *= g / (g - 1) * (n - 1) / dof
    return math.sqrt(max(classical, robust)) * ref_factor(res, reject_m)


def _plane_ls(t, lat, z):
    """Least squares ``z = z0 + s t + c lat`` and the residuals."""
    a = np.column_stack([np.ones_like(t), t, lat])
    coef = np.linalg.lstsq(a, z, rcond=None)[0]
    return coef, z - a @ coef


# ------------------------------------------------------------------------------ scenes


def _strip(rng, *, n=400, length=1.2, half=0.1, slope=0.06, cross=0.02, noise=0.002,
           angle=0.0, warp=0.0, phase=0.0):
    """Points of a plane (optionally warped along the line) around a reference line
    from the origin at *angle* (radians) in plan."""
    t = rng.uniform(-0.05, length + 0.05, n)
    lat = rng.uniform(-half, half, n)
    z = 3.0 + slope * t + cross * lat + noise * rng.normal(size=n)
    z += warp * np.sin(2 * np.pi * t / length + phase)
    e = np.array([math.cos(angle), math.sin(angle)])
    nrm = np.array([-e[1], e[0]])
    xy = np.outer(t, e) + np.outer(lat, nrm)
    return np.column_stack([xy, z]), RefLine((0.0, 0.0), tuple(length * e))


def _kept_coords(xyz, ref, params):
    """Along / across / height of the neighbourhood (all points kept in these scenes)."""
    idx, _ = select_neighbourhood(PointIndex.build(xyz), ref, params)
    a = np.asarray(ref.start, float)
    e = (np.asarray(ref.end, float) - a) / ref.length_m
    rel = xyz[idx, :2] - a
    return rel @ e, rel @ np.array([-e[1], e[0]]), xyz[idx, 2]


# ---------------------------------------------------------------- rejection factor


def test_truncated_ratio_is_one_minus_truncated_variance():
    for k in (0.05, 0.3, 1.0, 2.1, 3.0, 6.0):
        g = 2 * k * norm.pdf(k) / (2 * norm.cdf(k) - 1)
        assert lines._truncated_ratio(k) == pytest.approx(g, rel=1e-12)
        assert 1 - lines._truncated_ratio(k) == pytest.approx(_kappa(k), rel=1e-9)


def test_rejection_factor_on_gaussian_noise():
    rng = np.random.default_rng(0)
    r = rng.normal(0, 0.003, 200_000)
    f = rejection_factor(r[np.abs(r) <= QUARTER_IN], QUARTER_IN)
    k = QUARTER_IN / 0.003
    assert f == pytest.approx(1 / _kappa(k), rel=5e-3)
    assert f == pytest.approx(1.23, abs=0.005)


@pytest.mark.parametrize("s_over_c", [0.15, 0.2, 0.25, 0.4, 0.5, 0.55])
def test_rejection_factor_matches_the_truncated_normal(s_over_c):
    # residuals +-s: mean square s^2 exactly
    c = 0.01
    r = np.array([s_over_c * c, -s_over_c * c] * 10)
    got = rejection_factor(r, c)
    assert got == pytest.approx(ref_factor(r, c), rel=1e-9)
    assert got > 1.0


def test_rejection_factor_depends_on_scatter_relative_to_the_cut():
    r = np.array([1.0, -1.0, 1.0, -1.0])
    assert rejection_factor(r * 0.002, 0.01) == pytest.approx(rejection_factor(r, 5.0))
    assert rejection_factor(r * 0.004, 0.01) > rejection_factor(r * 0.002, 0.01)
    # the mean square, not the mean: a sign change of residuals changes nothing
    assert rejection_factor(np.array([0.3, 0.3, -0.3]), 1.0) == pytest.approx(
        rejection_factor(np.array([0.3, 0.3, 0.3]), 1.0))


def test_rejection_factor_is_clipped_where_kappa_is_small():
    # k = 0.3: 1 / kappa would be ~34, it is clipped to 1 / 0.05
    c = 1.0
    s = math.sqrt(_kappa(0.3)) / 0.3 * c
    r = np.array([s, -s, s, -s])
    assert 1 / _kappa(0.3) > 30
    assert rejection_factor(r, c) == pytest.approx(20.0, rel=1e-12)
    # k = 0.5: not clipped
    s = math.sqrt(_kappa(0.5)) / 0.5 * c
    r = np.array([s, -s, s, -s])
    assert rejection_factor(r, c) == pytest.approx(1 / _kappa(0.5), rel=1e-9)
    assert rejection_factor(r, c) < 20.0


def test_rejection_factor_scatter_as_wide_as_the_cut():
    # kept residuals at +-c (wider than any truncated normal): the smallest k, clipped
    r = np.array([1.0, -1.0, 1.0])
    assert rejection_factor(r, 1.0) == pytest.approx(20.0, rel=1e-12)
    assert rejection_factor(r * 0.7, 1.0) == pytest.approx(20.0, rel=1e-12)


def test_rejection_factor_far_cut_is_one():
    # s / c below 1 / 20: the cut lies beyond the search, nothing is lost
    r = np.array([1.0, -1.0, 1.0, -1.0])
    assert rejection_factor(r * 0.04, 1.0) == 1.0
    assert rejection_factor(r * 0.001, 1.0) == 1.0
    # just inside the search (k slightly below 20): the factor is 1 to rounding
    assert rejection_factor(r * 0.0505, 1.0) == pytest.approx(1.0, abs=1e-12)
    # k = 3.5: small but not nothing
    s = math.sqrt(_kappa(3.5)) / 3.5
    f = rejection_factor(r * s, 1.0)
    assert 1.0 < f < 1.05 and f == pytest.approx(1 / _kappa(3.5), rel=1e-9)


def test_rejection_factor_degenerate_inputs():
    r3 = np.array([0.004, -0.004, 0.004])
    assert rejection_factor(r3, QUARTER_IN) > 1.0
    assert rejection_factor(r3[:2], QUARTER_IN) == 1.0  # fewer than 3 residuals
    assert rejection_factor([], QUARTER_IN) == 1.0
    assert rejection_factor(r3, 0.0) == 1.0
    assert rejection_factor(r3, -QUARTER_IN) == 1.0
    assert rejection_factor(r3, math.nan) == 1.0
    assert rejection_factor(np.zeros(5), QUARTER_IN) == 1.0  # no scatter
    assert rejection_factor(np.array([0.004, math.nan, 0.004]), QUARTER_IN) == 1.0
    assert rejection_factor([0.004, -0.004, 0.004], QUARTER_IN) == rejection_factor(
        r3, QUARTER_IN)  # a list is taken as an array
    assert isinstance(rejection_factor(r3, QUARTER_IN), float)


def test_rejection_factor_computes_in_double_precision():
    rng = np.random.default_rng(3)
    r32 = (0.003 * rng.normal(size=500)).astype(np.float32)
    r32 = r32[np.abs(r32) <= QUARTER_IN]
    assert rejection_factor(r32, QUARTER_IN) == rejection_factor(
        r32.astype(np.float64), QUARTER_IN)


# ----------------------------------------------------------------------- _slope_se


def test_slope_se_by_hand():
    # t = -1, 0, 1; residuals 1, -2, 1 (orthogonal to both columns), 1 degree of freedom:
    # sigma^2 = 6, (X^T X)^-1 = diag(1/3, 1/2), classical variance 3; blocks of one point:
    # sandwich 0.25 * (1 + 0 + 1) * 3/2 * 2/1 = 1.5; the classical one is larger
    t = np.array([-1.0, 0.0, 1.0])
    x = np.column_stack([np.ones(3), t])
    res = np.array([1.0, -2.0, 1.0])
    assert lines._slope_se(x, res, t, 1, 0.0) == pytest.approx(math.sqrt(3.0), rel=1e-12)
    assert lines._slope_se(x, res, t, 1, 1e6) == pytest.approx(math.sqrt(3.0), rel=1e-12)
    # a cut at the scatter: the factor multiplies
    got = lines._slope_se(x, res, t, 1, 2.0)
    assert got == pytest.approx(math.sqrt(3.0) * ref_factor(res, 2.0), rel=1e-9)
    assert got > math.sqrt(3.0)


def test_slope_se_sandwich_by_hand():
    # residuals 2, 0, 2 at t = -1, 0, 1 (not a least squares residual, as from a fit
    # made elsewhere), 2 degrees of freedom given: classical 0.5 * 8 / 2 = 2; sandwich
    # 0.25 * (4 + 0 + 4) * 3/2 * 2/2 = 3 is the larger
    t = np.array([-1.0, 0.0, 1.0])
    x = np.column_stack([np.ones(3), t])
    res = np.array([2.0, 0.0, 2.0])
    assert lines._slope_se(x, res, t, 2, 0.0) == pytest.approx(math.sqrt(3.0), rel=1e-12)
    assert lines._slope_se(x, res, t, 1, 0.0) == pytest.approx(math.sqrt(6.0), rel=1e-12)


def test_slope_se_two_blocks():
    # two points, two blocks of one: with an intercept the sandwich equals the classical
    # estimate; without one (identity design, residuals 0 and 1) the sandwich
    # 1 * 2/1 * 1/1 = 2 is twice the classical 1
    t = np.array([0.0, 1.0])
    x = np.column_stack([np.ones(2), t])
    res = np.array([1.0, 1.0])
    assert lines._slope_se(x, res, t, 1, 0.0) == pytest.approx(2.0, rel=1e-12)
    assert lines._slope_se(np.eye(2), np.array([0.0, 1.0]), t, 1, 0.0) == pytest.approx(
        math.sqrt(2.0), rel=1e-12)


@pytest.mark.parametrize("n", [3, 5, 7, 8, 9, 17, 40, 203])
@pytest.mark.parametrize("kind", ["white", "warp"])
def test_slope_se_matches_independent_formula(n, kind):
    rng = np.random.default_rng(n)
    t = rng.uniform(0, 2, n)
    lat = rng.uniform(-0.1, 0.1, n)
    z = 0.05 * t + 0.01 * lat + 0.003 * rng.normal(size=n)
    if kind == "warp":
        z += 0.004 * np.sin(np.pi * t)
    cols = [np.ones(n), t - t.mean(), lat - lat.mean()]
    x = np.column_stack(cols)
    res = z - x @ np.linalg.lstsq(x, z, rcond=None)[0]
    for reject in (0.0, QUARTER_IN):
        got = lines._slope_se(x, res, t, n - 3, reject)
        if n == 3:
            assert got is None
        else:
            assert got == pytest.approx(ols_se(cols, res, t, reject), rel=1e-9)


def test_slope_se_blocks_follow_the_line_not_the_input_order():
    rng = np.random.default_rng(4)
    n = 64
    t = np.linspace(0, 1, n)
    res = 0.003 * np.sin(2 * np.pi * t) + 0.0005 * rng.normal(size=n)
    x = np.column_stack([np.ones(n), t - t.mean()])
    perm = rng.permutation(n)
    want = ols_se([x[:, 0], x[:, 1]], res, t)
    sorted_se = lines._slope_se(x, res, t, n - 2, 0.0)
    shuffled_se = lines._slope_se(x[perm], res[perm], t[perm], n - 2, 0.0)
    assert sorted_se == pytest.approx(want, rel=1e-9)
    assert shuffled_se == pytest.approx(want, rel=1e-9)
    # the warp makes the blocks decide: the classical estimate is much smaller
    classical = math.sqrt(float(res @ res) / (n - 2) / float(x[:, 1] @ x[:, 1]))
    assert want > 1.5 * classical


def test_slope_se_ties_along_the_line_keep_their_order():
    # many points share a position along the line (rows of a grid): the blocks take
    # tied points in input order, so the result does not depend on the sort algorithm
    rng = np.random.default_rng(5)
    t = np.repeat(np.linspace(0, 1, 13), 23)
    n = len(t)
    lat = np.tile(np.linspace(-0.1, 0.1, 23), 13)
    perm = rng.permutation(n)
    t, lat = t[perm], lat[perm]
    res = 0.003 * rng.normal(size=n) + 0.004 * np.sign(lat) * (t > 0.5)
    cols = [np.ones(n), t - t.mean(), lat - lat.mean()]
    x = np.column_stack(cols)
    want = ols_se(cols, res, t)
    assert lines._slope_se(x, res, t, n - 3, 0.0) == pytest.approx(want, rel=1e-9)


def test_slope_se_exact_fit_is_zero():
    t = np.linspace(0, 1, 30)
    x = np.column_stack([np.ones(30), t])
    assert lines._slope_se(x, np.zeros(30), t, 28, QUARTER_IN) == 0.0


def test_slope_se_none_cases():
    t = np.array([-1.0, 0.0, 1.0])
    x = np.column_stack([np.ones(3), t])
    res = np.array([1.0, -2.0, 1.0])
    assert lines._slope_se(x, res, t, 0, 0.0) is None  # no degree of freedom
    assert lines._slope_se(x, res, t, -1, 0.0) is None
    flat = np.column_stack([np.ones(3), np.zeros(3)])  # no spread along the line
    assert lines._slope_se(flat, res, np.zeros(3), 1, 0.0) is None
    assert lines._slope_se(x, np.array([1.0, math.nan, 1.0]), t, 1, 0.0) is None
    with np.errstate(over="ignore", invalid="ignore"):
        assert lines._slope_se(x, np.array([1e200, -2e200, 1e200]), t, 1, 0.0) is None
        assert lines._slope_se(x, np.array([math.inf, 0.0, 1.0]), t, 1, 0.0) is None


# ------------------------------------------------------------------ _plane_slope_se


@pytest.mark.parametrize("spread", [True, False])
def test_plane_slope_se_matches_independent_formula(spread):
    rng = np.random.default_rng(11)
    n = 150
    t = rng.uniform(0, 1.5, n)
    lat = rng.uniform(-0.1, 0.1, n) if spread else np.full(n, 0.02) + 1e-5 * rng.normal(size=n)
    z = 1.0 + 0.07 * t + 0.02 * lat + 0.003 * rng.normal(size=n)
    coef = lines._fit_strip_plane(t, lat, z)
    res = z - (coef[0] + coef[1] * t + coef[2] * lat)
    cols = [np.ones(n), t] + ([lat] if spread else [])
    got = lines._plane_slope_se(t, lat, z, coef, QUARTER_IN)
    assert got == pytest.approx(ols_se(cols, res, t, QUARTER_IN), rel=1e-9)


def test_plane_slope_se_lat_spread_threshold():
    # std(lat) just above / below 1e-3: the tilt across is a regressor or it is not
    rng = np.random.default_rng(12)
    n = 60
    t = rng.uniform(0, 1, n)
    base = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    z = 0.05 * t + 0.003 * rng.normal(size=n)
    for s, with_lat in ((1.02e-3, True), (0.98e-3, False), (1.000001e-3, True)):
        lat = s * base
        assert (np.std(lat) >= 1e-3) == with_lat
        coef = lines._fit_strip_plane(t, lat, z)
        res = z - (coef[0] + coef[1] * t + coef[2] * lat)
        cols = [np.ones(n), t] + ([lat] if with_lat else [])
        got = lines._plane_slope_se(t, lat, z, coef, 0.0)
        assert got == pytest.approx(ols_se(cols, res, t), rel=1e-9), s


def test_plane_slope_se_uses_the_given_coefficients():
    rng = np.random.default_rng(13)
    n = 80
    t = rng.uniform(0, 1, n)
    lat = rng.uniform(-0.1, 0.1, n)
    z = 0.5 + 0.05 * t + 0.03 * lat + 0.002 * rng.normal(size=n)
    coef = lines._fit_strip_plane(t, lat, z)
    for k, delta in ((0, 0.001), (1, 0.004), (2, 0.01)):
        off = coef.copy()
        off[k] += delta
        res = z - (off[0] + off[1] * t + off[2] * lat)
        got = lines._plane_slope_se(t, lat, z, off, 0.0)
        assert got == pytest.approx(ols_se([np.ones(n), t, lat], res, t), rel=1e-9)


def test_plane_slope_se_far_along_the_line():
    # positions far from the line's start (a long line, or a start far away): the
    # regressors are centred, so the estimate stays accurate
    rng = np.random.default_rng(14)
    n = 200
    off = 1e6
    t = off + rng.uniform(0, 1, n)
    lat = off + rng.uniform(-0.1, 0.1, n)
    z = 0.05 * (t - off) + 0.003 * rng.normal(size=n)
    tc, lc = t - off, lat - off
    coef_c, res = _plane_ls(tc, lc, z)
    coef = np.array([coef_c[0] - (coef_c[1] + coef_c[2]) * off, coef_c[1], coef_c[2]])
    want = ols_se([np.ones(n), tc, lc], res, tc)
    got = lines._plane_slope_se(t, lat, z, coef, 0.0)
    assert got == pytest.approx(want, rel=1e-6)


def test_plane_slope_se_lat_spread_exactly_at_the_threshold():
    # std(lat) == 1e-3 exactly: the tilt across is a regressor (as in the fit)
    rng = np.random.default_rng(15)
    n = 60
    t = rng.uniform(0, 1, n)
    lat = np.where(np.arange(n) % 2 == 0, 0.0010000000000000002, -0.0010000000000000002)
    assert np.std(lat) == 1e-3
    z = 0.05 * t + 0.003 * rng.normal(size=n)
    coef = lines._fit_strip_plane(t, lat, z)
    assert coef[2] != 0.0
    res = z - (coef[0] + coef[1] * t + coef[2] * lat)
    got = lines._plane_slope_se(t, lat, z, coef, 0.0)
    assert got == pytest.approx(ols_se([np.ones(n), t, lat], res, t), rel=1e-9)
    assert got != pytest.approx(ols_se([np.ones(n), t], res, t), rel=1e-4)


# -------------------------------------------------------------------- _svd_slope_se


def _svd_expected(pts, reject_m):
    """sigma_z / sqrt(S_tt) from the perpendicular offsets in the line's vertical
    plane (points in the plane y = 0 here)."""
    c, d = fit_line_3d(pts)
    m = d[2] / d[0]
    x, z = pts[:, 0] - c[0], pts[:, 2] - c[2]
    perp = (z - m * x) / math.sqrt(1 + m * m)  # signed distance to the line in x-z
    vert = z - m * x
    n = len(pts)
    sigma = math.sqrt(float(vert @ vert) / (n - 2))
    return sigma / math.sqrt(float(np.sum((x - x.mean()) ** 2))) * ref_factor(perp, reject_m)


@pytest.mark.parametrize("slope", [0.0, 0.08, 0.5, -0.3])
def test_svd_slope_se_matches_independent_formula(slope):
    rng = np.random.default_rng(21)
    n = 120
    x = rng.uniform(0, 1.5, n)
    z = slope * x + 0.003 * rng.normal(size=n)
    pts = np.column_stack([x, np.zeros(n), z])
    c, d = fit_line_3d(pts)
    for reject in (0.0, QUARTER_IN):
        got = lines._svd_slope_se(pts, c, d, reject)
        assert got == pytest.approx(_svd_expected(pts, reject), rel=1e-9)


def test_svd_slope_se_in_any_plan_direction():
    rng = np.random.default_rng(22)
    n = 100
    s = rng.uniform(0, 1.2, n)
    z = 0.06 * s + 0.003 * rng.normal(size=n)
    flat = np.column_stack([s, np.zeros(n), z])
    c, d = fit_line_3d(flat)
    want = lines._svd_slope_se(flat, c, d, QUARTER_IN)
    a = math.radians(130.0)
    rot = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    pts = flat @ rot.T + np.array([5.0, -2.0, 0.0])
    c, d = fit_line_3d(pts)
    assert lines._svd_slope_se(pts, c, d, QUARTER_IN) == pytest.approx(want, rel=1e-8)


def test_svd_slope_se_three_points_by_hand():
    # (0, 0), (1, 0.1 + h), (2, 0.2)... with offsets -h/3, 2h/3, -h/3 about the line
    h = 0.003
    pts = np.array([[0, 0, 0], [1, 0, 0.1 + h], [2, 0, 0.2]], float)
    c, d = fit_line_3d(pts)
    got = lines._svd_slope_se(pts, c, d, 0.0)
    assert got == pytest.approx(_svd_expected(pts, 0.0), rel=1e-9)
    # line slope 0.1 exactly; vertical offsets h/3 * (-1, 2, -1), S_tt = 2
    assert got == pytest.approx(math.sqrt((6 * h * h / 9) / 1 / 2), rel=1e-3)


def test_svd_slope_se_none_cases():
    pts = np.array([[0, 0, 0], [1, 0, 0.1], [2, 0, 0.25]], float)
    c, d = fit_line_3d(pts)
    assert lines._svd_slope_se(pts, c, d, 0.0) is not None
    assert lines._svd_slope_se(pts[:2], c, d, 0.0) is None  # two points: no scatter
    vertical = np.array([0.0, 0.0, 1.0])
    assert lines._svd_slope_se(pts, c, vertical, 0.0) is None
    nearly = np.array([2e-6, 0.0, 1.0])
    nearly /= np.linalg.norm(nearly)
    assert lines._svd_slope_se(pts, c, nearly, 0.0) is not None
    at_limit = np.array([1e-6, 0.0, 1.0])  # horizontal part exactly 1e-6: still a slope
    assert lines._svd_slope_se(pts, c, at_limit, 0.0) is not None
    same_spot = np.array([[1, 1, 0], [1, 1, 0.1], [1, 1, 0.2]], float)
    assert lines._svd_slope_se(same_spot, np.array([1.0, 1, 0.1]),
                               np.array([1.0, 0, 0]), 0.0) is None  # no spread along


def test_svd_slope_se_any_point_of_the_line():
    # the same line given through another of its points: the same SE
    rng = np.random.default_rng(23)
    n = 50
    x = rng.uniform(0, 1, n)
    pts = np.column_stack([x, 0.2 * x, 0.05 * x + 0.003 * rng.normal(size=n)])
    c, d = fit_line_3d(pts)
    want = lines._svd_slope_se(pts, c, d, QUARTER_IN)
    for shift in (-0.7, 0.4, 3.0):
        got = lines._svd_slope_se(pts, c + shift * d, d, QUARTER_IN)
        assert got == pytest.approx(want, rel=1e-9)


def test_svd_slope_se_short_line():
    # 20 points over 0.3 m (S_tt well below 1 m^2)
    rng = np.random.default_rng(24)
    x = np.linspace(0, 0.3, 20)
    pts = np.column_stack([x, np.zeros(20), 0.04 * x + 0.002 * rng.normal(size=20)])
    c, d = fit_line_3d(pts)
    got = lines._svd_slope_se(pts, c, d, QUARTER_IN)
    assert got == pytest.approx(_svd_expected(pts, QUARTER_IN), rel=1e-9)


def test_svd_slope_se_exact_line_is_zero():
    pts = np.column_stack([np.linspace(0, 1, 10), np.zeros(10), 0.05 * np.linspace(0, 1, 10)])
    c, d = fit_line_3d(pts)
    assert lines._svd_slope_se(pts, c, d, QUARTER_IN) == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------ through refine_line


def test_refine_line_plane_se_is_the_formula_on_the_kept_points():
    rng = np.random.default_rng(31)
    xyz, ref = _strip(rng, n=900, noise=0.002, angle=0.4)
    fit = refine_line(PointIndex.build(xyz), ref, PLANE)
    t, lat, z = _kept_coords(xyz, ref, PLANE)
    assert fit.n_points == len(t)  # nothing beyond 1/4 in at 2 mm
    _, res = _plane_ls(t, lat, z)
    want = ols_se([np.ones_like(t), t, lat], res, t, QUARTER_IN)
    assert fit.slope_se == pytest.approx(want, rel=1e-6)


def test_refine_line_svd_se_is_the_formula_on_the_kept_points():
    rng = np.random.default_rng(32)
    n = 400
    x = rng.uniform(-0.05, 1.25, n)
    z = 0.07 * x + 0.002 * rng.normal(size=n)
    xyz = np.column_stack([x, np.zeros(n), z])  # on the line's vertical plane
    ref = RefLine((0.0, 0.0), (1.2, 0.0))
    fit = refine_line(PointIndex.build(xyz), ref, SVD)
    idx, _ = select_neighbourhood(PointIndex.build(xyz), ref, SVD)
    assert fit.n_points == len(idx)
    assert fit.slope_se == pytest.approx(_svd_expected(xyz[idx], QUARTER_IN), rel=1e-6)


def test_refine_line_se_of_kept_points_only():
    # a step of 2 cm on a tenth of the line is dropped; the SE is that of the rest
    rng = np.random.default_rng(33)
    xyz, ref = _strip(rng, n=900, noise=0.002)
    t_all = xyz[:, 0]
    step = (t_all > 0.5) & (t_all < 0.62)
    xyz[step, 2] += 0.02
    fit = refine_line(PointIndex.build(xyz), ref, PLANE)
    t, lat, z = _kept_coords(xyz, ref, PLANE)
    ok = ~((t > 0.5) & (t < 0.62))
    assert fit.n_points == int(ok.sum())
    _, res = _plane_ls(t[ok], lat[ok], z[ok])
    want = ols_se([np.ones(ok.sum()), t[ok], lat[ok]], res, t[ok], QUARTER_IN)
    assert fit.slope_se == pytest.approx(want, rel=1e-6)


@pytest.mark.parametrize("params", [PLANE, SVD], ids=["plane", "svd"])
def test_two_se_coverage_on_noisy_planes(params):
    rng = np.random.default_rng(2024)
    hits, n_lines = 0, 400
    ses = []
    for _ in range(n_lines):
        slope = rng.uniform(0.01, 0.1)
        xyz, ref = _strip(rng, n=250, slope=slope, noise=0.003,
                          cross=0.0 if params is SVD else rng.uniform(-0.03, 0.03),
                          half=0.0 if params is SVD else 0.1, angle=rng.uniform(0, 6.28))
        fit = refine_line(PointIndex.build(xyz), ref, params)
        assert fit.slope_se is not None and fit.slope_se > 0
        ses.append(fit.slope_se)
        hits += abs(fit.slope - slope) <= 2 * fit.slope_se
    frac = hits / n_lines
    assert 0.925 <= frac <= 0.975, frac
    # about sigma / sqrt(kappa S_tt): ~221 points kept over 1.149 m, kappa(2.12) = 0.81
    assert np.median(ses) == pytest.approx(0.003 / math.sqrt(0.81 * 221 * 1.149**2 / 12),
                                           rel=0.1)


def test_block_estimate_takes_over_on_warped_lines():
    rng = np.random.default_rng(41)
    ratios = []
    for _ in range(20):
        xyz, ref = _strip(rng, n=600, noise=0.0005, warp=0.002, phase=rng.uniform(0, 6.28))
        fit = refine_line(PointIndex.build(xyz), ref, PLANE)
        t, lat, z = _kept_coords(xyz, ref, PLANE)
        assert fit.n_points == len(t)
        coef, res = _plane_ls(t, lat, z)
        x = np.column_stack([np.ones_like(t), t - t.mean(), lat - lat.mean()])
        classical = math.sqrt(np.linalg.inv(x.T @ x)[1, 1] * float(res @ res) / (len(t) - 3))
        classical *= ref_factor(res, QUARTER_IN)
        want = ols_se([np.ones_like(t), t, lat], res, t, QUARTER_IN)
        assert fit.slope_se == pytest.approx(want, rel=1e-6)
        ratios.append(fit.slope_se / classical)
    assert min(ratios) >= 1.0
    assert np.median(ratios) > 2.0
    # white noise of the same scatter: the classical estimate is about right
    xyz, ref = _strip(np.random.default_rng(42), n=600, noise=0.0015)
    assert refine_line(PointIndex.build(xyz), ref, PLANE).slope_se < np.median(
        [refine_line(PointIndex.build(_strip(np.random.default_rng(43 + i), n=600,
                                              noise=0.0005, warp=0.002, phase=i)[0]),
                     ref, PLANE).slope_se for i in range(5)])


@pytest.mark.parametrize("params", [PLANE, SVD], ids=["plane", "svd"])
def test_se_shrinks_with_more_points_and_grows_with_noise(params):
    half = 0.1 if params is PLANE else 0.0

    def mean_se(n, noise):
        rng = np.random.default_rng(7)
        out = []
        for _ in range(12):
            xyz, ref = _strip(rng, n=n, noise=noise, half=half)
            out.append(refine_line(PointIndex.build(xyz), ref,
                                   MeasureParams(line_fit=params.line_fit,
                                                 n_nearest=n)).slope_se)
        return float(np.mean(out))

    base = mean_se(200, 0.002)
    assert mean_se(800, 0.002) == pytest.approx(base / 2, rel=0.2)
    assert mean_se(200, 0.001) == pytest.approx(base / 2, rel=0.2)
    assert mean_se(200, 0.0002) == pytest.approx(base / 10, rel=0.2)


def test_noise_free_plane_has_zero_se():
    rng = np.random.default_rng(51)
    xyz, ref = _strip(rng, n=300, noise=0.0)
    assert refine_line(PointIndex.build(xyz), ref, PLANE).slope_se == pytest.approx(
        0.0, abs=1e-12)
    assert refine_line(PointIndex.build(xyz), ref, SVD).slope_se < 1e-3


def test_line_without_a_fit_has_no_se():
    fit = LineFit(ends_m=np.zeros((2, 3)), slope=0.0, length_m=0.0, n_points=0, n_iter=0,
                  half_width_m=0.0)
    assert fit.slope_se is None


def test_se_is_a_float():
    xyz, ref = _strip(np.random.default_rng(52), n=300)
    for params in (PLANE, SVD):
        se = refine_line(PointIndex.build(xyz), ref, params).slope_se
        assert type(se) is float and math.isfinite(se)
