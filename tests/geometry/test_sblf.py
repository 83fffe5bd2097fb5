"""SBLF: the fast exact sweep returns the brute-force optimum and tie-break."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.errors import GeometryError
from rampgis.geometry.lines import Line2D, average_lines
from rampgis.geometry.sblf import pair_score, sblf, sblf_bruteforce, separator_line

grid_pts = st.lists(st.tuples(st.integers(0, 4), st.integers(0, 4)), min_size=0, max_size=14)
float_pts = st.lists(
    st.tuples(st.floats(-2, 2, allow_nan=False), st.floats(-2, 2, allow_nan=False)),
    min_size=0, max_size=14,
)


def _arr(p):
    return np.array(p, dtype=np.float64).reshape(-1, 2)


def _check(A, B, C):
    """Both raise (fewer than two distinct snapped candidates) or both agree."""
    try:
        fast = sblf(A, B, C)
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


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 60))
def test_fast_equals_bruteforce_collinear(seed, n):
    rng = np.random.default_rng(seed)
    t = rng.integers(0, 6, n)
    A = np.c_[t, 2 * t].astype(float)
    B = rng.integers(0, 6, (n // 2, 2)).astype(float)
    _check(A, B, A)
    _check(A, B, np.vstack([A, B]))


def test_larger_random_sets_match():
    rng = np.random.default_rng(3)
    A = rng.uniform(0, 1, (150, 2)) + [-1.0, 0.0] + rng.normal(0, 0.05, (150, 2))
    B = rng.uniform(0, 1, (150, 2))
    for C in (A, B):
        assert sblf(A, B, C).score == sblf_bruteforce(A, B, C).score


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
