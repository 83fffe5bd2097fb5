"""SBLF: the fast exact sweep returns the brute-force optimum and tie-break."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from rampgis.errors import GeometryError
from rampgis.geometry.lines import Line2D, average_lines
from rampgis.geometry.sblf import pair_score, sblf, sblf_bruteforce, separator_line

# the module, not the function of the same name re-exported by rampgis.geometry
sblf_module = importlib.import_module("rampgis.geometry.sblf")

grid_pts = st.lists(st.tuples(st.integers(0, 4), st.integers(0, 4)), min_size=0, max_size=14)
float_pts = st.lists(
    st.tuples(st.floats(-2, 2, allow_nan=False), st.floats(-2, 2, allow_nan=False)),
    min_size=0, max_size=14,
)


def _arr(p):
    return np.array(p, dtype=np.float64).reshape(-1, 2)


def _check(A, B, C, neighbours=(32,)):
    """Both raise (fewer than two distinct snapped candidates) or both agree."""
    try:
        fast = sblf(A, B, C, neighbours=neighbours)
    except GeometryError:
        with pytest.raises(GeometryError):
            sblf_bruteforce(A, B, C)
        assert len(np.unique(np.round(C, 5), axis=0)) < 2
        return
    brute = sblf_bruteforce(A, B, C)
    assert fast.score == brute.score
    assert (fast.pair, fast.flipped) == (brute.pair, brute.flipped)
    assert pair_score(A, B, C, fast.pair, fast.flipped) == fast.score
    # the returned line is the line through the pair (snapped to the 1 um grid)
    s_a, s_b = fast.line.side(A), fast.line.side(B)
    assert ((s_a < -1e-5).sum() + (s_b > 1e-5).sum()) <= fast.score
    assert fast.score <= ((s_a < 1e-5).sum() + (s_b > -1e-5).sum())


@settings(max_examples=150, deadline=None)
@given(grid_pts, grid_pts, st.booleans())
def test_fast_equals_bruteforce_on_grids(a, b, c_is_a):
    """Integer grids: many duplicates and collinear triples."""
    A, B = _arr(a), _arr(b)
    _check(A, B, A if c_is_a else B)


@settings(max_examples=100, deadline=None)
@given(float_pts, float_pts, st.booleans())
def test_fast_equals_bruteforce_on_floats(a, b, c_is_a):
    A, B = _arr(a), _arr(b)
    _check(A, B, A if c_is_a else B)


@settings(max_examples=100, deadline=None)
@given(grid_pts, grid_pts, grid_pts, st.sampled_from([(), (1,), (2, 5), (32,)]))
def test_fast_equals_bruteforce_with_other_candidates(a, b, c, neighbours):
    """C disjoint from A and B, or of another size; the bound levels change nothing."""
    A, B, C = _arr(a), _arr(b), _arr(c)
    _check(A, B, C, neighbours)
    _check(A, B, np.vstack([A[::2], C]), neighbours)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 60))
def test_fast_equals_bruteforce_collinear(seed, n):
    rng = np.random.default_rng(seed)
    t = rng.integers(0, 6, n)
    A = np.c_[t, 2 * t].astype(float)
    B = rng.integers(0, 6, (n // 2, 2)).astype(float)
    _check(A, B, A)
    _check(A, B, np.vstack([A, B]))


def _boundary_sets(rng, n, rough):
    """A flare-like half-square left of a noisy (or wavy) boundary, B right of it."""
    A = rng.uniform(0, 1, (n, 2)) + [-1.0, 0.0]
    B = rng.uniform(0, 1, (n, 2))
    wave = 0.05 * np.sin(6 * A[:, 1]) if rough else 0.0
    A[:, 0] += wave + rng.normal(0, 0.03, n)
    return A, B


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_larger_boundary_sets_match(seed):
    """Sizes where the bounds prune for real, in several rotations."""
    rng = np.random.default_rng(seed)
    A, B = _boundary_sets(rng, 150, rough=seed == 1)
    ang = rng.uniform(0, np.pi)
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    A, B = A @ rot.T, B @ rot.T
    for C in (A, B, rng.uniform(-1, 1, (40, 2))):
        _check(A, B, C)


def test_state_plane_coordinates_quantised():
    """Large offsets and LAS-like 1 mm quantisation: many exactly collinear points."""
    rng = np.random.default_rng(4)
    A, B = _boundary_sets(rng, 120, rough=False)
    A = np.round(A * 3.0 + [6.05e6, 2.1e6], 3)
    B = np.round(B * 3.0 + [6.05e6, 2.1e6], 3)
    _check(A, B, A)
    _check(A, B, np.round(B[::3], 1))


def test_overlapping_sets_match():
    """Inseparable sets: nothing is pruned, the sweep alone must be exact."""
    rng = np.random.default_rng(5)
    A, B = rng.normal(0, 1, (120, 2)), rng.normal(0.2, 1, (120, 2))
    _check(A, B, A)
    _check(A, B, B[:50])


def test_empty_sets_score_zero():
    C = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 2.0], [3.0, 1.0]])
    res = sblf(np.empty((0, 2)), np.empty((0, 2)), C)
    assert (res.score, res.pair, res.flipped) == (0, (0, 2), False)


def test_too_few_candidates_raise():
    A = np.array([[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(GeometryError, match="two distinct candidate points"):
        sblf(A, A, np.array([[2.0, 2.0], [2.0, 2.0]]))
    with pytest.raises(GeometryError, match="non-finite"):
        sblf(A, A, np.array([[np.nan, 0.0], [1.0, 0.0]]))


def _exact_losses(P, is_a, c, partners):
    """Points lost (wrong side or on the line) by the best orientation of each line
    from ``c`` to a partner, by exact integer cross products."""
    d = partners - c
    v = P - c
    cross = d[:, 0, None] * v[None, :, 1] - d[:, 1, None] * v[None, :, 0]
    s0 = ((cross < 0) & is_a).sum(1) + ((cross > 0) & ~is_a).sum(1)
    s1 = ((cross > 0) & is_a).sum(1) + ((cross < 0) & ~is_a).sum(1)
    return len(P) - np.maximum(s0, s1)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 40), st.integers(1, 12))
def test_knn_bound_never_exceeds_a_real_loss(seed, n, k):
    """The k-nearest bound holds for every line through the pivot."""
    rng = np.random.default_rng(seed)
    P = rng.integers(0, 30, (n, 2))
    is_a = rng.random(n) < 0.5
    Pf = P.astype(np.float64)
    pivots = P[rng.integers(0, n, 4)]
    partners = np.vstack([P, rng.integers(0, 30, (20, 2))])
    tree = cKDTree(Pf)
    flip = np.where(is_a, -1.0, 1.0)
    knn = sblf_module._knn_bounds(Pf, flip, tree, pivots.astype(np.float64), min(k, n))
    for c, bound in zip(pivots, knn, strict=True):
        keep = (partners != c).any(axis=1)
        assert (_exact_losses(P, is_a, c, partners[keep]) >= bound).all()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 30), st.floats(0.0, 8000.0))
def test_disk_bound_is_the_fewest_points_beyond_reach(seed, n, radius):
    """The disk bound is, over all directions, the fewest points on the wrong side of every
    line of that direction meeting the disk (``A`` at least ``radius`` left of the
    parallel through the centre, ``B`` as far right): at most that (it is a valid
    bound), and at least that with the margins the bound allows itself (it is tight:
    one grid step, 2e-5 rad and the 0.012 rad of its arcsine bound).
    That count changes only at the tangents from a point to the disk: it is evaluated
    between and next to all of them."""
    rng = np.random.default_rng(seed)
    Pf = rng.uniform(0, 30000, (n, 2))  # grid steps: the bound's 1-step margin is small
    is_a = rng.random(n) < 0.5
    centre = rng.uniform(5000, 25000, 2)
    bound = sblf_module._disk_bounds(Pf, np.where(is_a, -1.0, 1.0), centre[None],
                                     np.array([radius]))[0]
    v = Pf - centre
    r = np.hypot(v[:, 0], v[:, 1])
    far = r > radius
    phi = np.arctan2(v[far, 1], v[far, 0])
    tan = np.arcsin(radius / r[far])
    critical = np.mod((phi[:, None] + np.c_[tan, -tan, np.pi - tan, np.pi + tan]).ravel(),
                      2 * np.pi)
    critical = np.unique(np.r_[critical, 0.0, 2 * np.pi])
    theta = np.r_[0.5 * (critical[1:] + critical[:-1]), critical - 1e-7, critical + 1e-7]
    left = np.cos(theta)[:, None] * v[None, :, 1] - np.sin(theta)[:, None] * v[None, :, 0]
    wrong = np.where(is_a, left, -left)
    assert bound <= (wrong >= radius).sum(axis=1).min()
    assert bound >= (wrong > radius + 2.0 + 0.0125 * r).sum(axis=1).min()


def test_separator_orientation_and_position():
    rng = np.random.default_rng(0)
    A = rng.uniform(0, 1, (300, 2)) + [-1.02, 0.0]
    B = rng.uniform(0, 1, (300, 2)) + [0.02, 0.0]
    line = separator_line(A, B)
    assert line.a > 0.99  # normal points from A to B
    assert abs(line.side(np.array([[0.0, 0.5]]))[0]) < 0.03


def test_line_average_and_intersection():
    l1 = Line2D(1.0, 0.0, -1.0)
    l2 = Line2D(1.0, 0.02, -1.1)
    avg = average_lines([l1, l2], np.array([1.0, 0.0]))
    assert 1.0 < -avg.c / avg.a < 1.1
    assert np.allclose(l1.intersect(Line2D(0.0, 1.0, -2.0)), [1.0, 2.0])
    with pytest.raises(GeometryError):
        l1.intersect(Line2D(2.0, 0.0, 5.0))
    with pytest.raises(GeometryError):
        average_lines([l1, l1.flipped()], np.zeros(2))
