"""SBLF: the fast exact sweep returns the brute-force optimum and tie-break."""

from __future__ import annotations

import importlib
import logging
import re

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


@pytest.fixture(autouse=True, scope="module")
def _each_pivot_swept_once():
    """Every exact sweep marks its pivots done, so one call of :func:`sblf` makes at most
    ``m`` sweeps plus one per bound level: fail at once instead of sweeping forever."""
    inner, state = sblf_module._batch_scores, {"P": None, "calls": 0}

    def guarded(P, Pf, is_a, piv, Q):
        if P is not state["P"]:
            state["P"], state["calls"] = P, 0
        state["calls"] += 1
        assert state["calls"] <= 2000, "the same pivots are swept again and again"
        return inner(P, Pf, is_a, piv, Q)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sblf_module, "_batch_scores", guarded)
        yield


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
    assert fast.line == brute.line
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


def _unit_cross_offset(d):
    """An integer vector ``e`` with ``d x e == 1`` for a primitive integer vector ``d``."""
    (x0, x1), (y0, y1), a, b = (1, 0), (0, 1), int(d[0]), int(d[1])
    while b:
        k = a // b
        a, b, x0, x1, y0, y1 = b, a - k * b, x1, x0 - k * x1, y1, y0 - k * y1
    # x0 * d0 + y0 * d1 == a == +-1, and d x (-y0, x0) == d0 * x0 + d1 * y0
    return np.array([-y0, x0]) * a


def _tolerance_sets(seed, spread=5_000_000):
    """Points hundreds of metres along the candidate lines and one grid step (1 um) off
    them: their angles differ from the line's by far less than the tolerance.

    ``A`` and ``B`` are the points right and left of ``C[0] -> C[1]`` (a primitive grid
    vector): ``(0, 1, False)`` is the only perfect line, as only it passes between its
    own pairs of far points."""
    rng = np.random.default_rng(seed)
    C = rng.integers(0, spread, (8, 2))  # um
    while np.gcd(*(C[1] - C[0])) != 1:
        C[1, 0] += 1
    P = [rng.integers(0, spread, (80, 2))]
    for i in range(len(C)):
        for j in range(i + 1, len(C)):
            d = C[j] - C[i]
            d = d // np.gcd(d[0], d[1])
            e = _unit_cross_offset(d)
            assert d[0] * e[1] - d[1] * e[0] == 1
            k = 400_000_000 // int(np.abs(d).max())
            for far in (C[i] + k * d, C[i] - k * d):
                P.append(np.array([far - e, far + e]))
    P = np.vstack(P)
    d = C[1] - C[0]
    cross = d[0] * (P[:, 1] - C[0, 1]) - d[1] * (P[:, 0] - C[0, 0])
    return P[cross < 0] * 1e-6, P[cross > 0] * 1e-6, C * 1e-6


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("limits", [{}, {"_MAX_BATCH": 1, "_SEEDS": 1},
                                    {"_MAX_BATCH": 1, "_SEEDS": 0, "_BATCH_ELEMENTS": 7}])
def test_points_within_the_angular_tolerance(seed, limits):
    """Only the exact cross products of the tolerance windows classify the far points.

    One pivot per batch, a line is scored once, from the endpoint swept first (``C[0]``:
    the bounds tie), so each orientation's window count is checked on its own; tiny
    chunks split the windows."""
    A, B, C = _tolerance_sets(seed)
    n = len(A) + len(B)
    with pytest.MonkeyPatch.context() as mp:
        for name, value in limits.items():
            mp.setattr(sblf_module, name, value)
        for (P, Q), flipped in (((A, B), False), ((B, A), True)):
            res = sblf(P, Q, C)
            assert (res.score, res.pair, res.flipped) == (n, (0, 1), flipped)
            _check(P, Q, np.vstack([C, P[:3]]))


def test_tolerance_sets_far_apart_and_translated():
    """Candidates 200 m apart make int64 cross products beyond 2**53 (no float can hold
    them); state-plane offsets must not change the 1 um grid (it starts at the lower-left
    corner of the data)."""
    A, B, C = _tolerance_sets(4, spread=200_000_000)
    n = len(A) + len(B)
    for (P, Q), flipped in (((A, B), False), ((B, A), True)):
        assert pair_score(P, Q, C, (0, 1), flipped) == n
        _check(P, Q, C)
    offset = np.array([6.05e6, 2.1e6])
    A, B, C = _tolerance_sets(5)
    n = len(A) + len(B)
    for (P, Q), flipped in (((A, B), False), ((B, A), True)):
        assert pair_score(P + offset, Q + offset, C + offset, (0, 1), flipped) == n
        for solve in (sblf, sblf_bruteforce):
            res = solve(P + offset, Q + offset, C + offset)
            assert (res.score, res.pair, res.flipped) == (n, (0, 1), flipped)


def test_float32_input_is_read_as_float64():
    """Coordinates are converted to float64 before snapping: float32 input gives the
    result of the same values in float64."""
    rng = np.random.default_rng(6)
    A, B = _boundary_sets(rng, 40, rough=True)
    A = (A * 60 + [100.0, 350.0]).astype(np.float32)
    B = (B * 60 + [100.0, 350.0]).astype(np.float32)
    for solve in (sblf, sblf_bruteforce):
        got, ref = solve(A, B, A), solve(A.astype(float), B.astype(float), A.astype(float))
        assert (got.score, got.pair, got.flipped, got.line) == (
            ref.score, ref.pair, ref.flipped, ref.line)
    assert pair_score(A, B, B, (0, 1), True) == pair_score(
        A.astype(float), B.astype(float), B.astype(float), (0, 1), True)
    digits = [[f"{x:.6f}" for x in row] for row in A.astype(float)]
    assert sblf(digits, B, A).pair == sblf(A, B, A).pair  # numeric text is accepted too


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


# --- several batches --------------------------------------------------------------------


class _BatchSpy:
    """Records the (pivots, partners) sizes of every exact batch sweep."""

    def __init__(self, mp):
        self.calls = []
        inner = sblf_module._batch_scores

        def spy(P, Pf, is_a, piv, Q):
            self.calls.append((len(piv), len(Q)))
            return inner(P, Pf, is_a, piv, Q)

        mp.setattr(sblf_module, "_batch_scores", spy)


def _grid_cloud(rng, n, m, width=16):
    """``A`` and ``B`` overlapping on a small integer grid (long runs of collinear points),
    and ``m`` candidates drawn from them."""
    A = rng.integers(0, width, (n, 2)).astype(float) - [2.0, 0.0]
    B = rng.integers(0, width, (n, 2)).astype(float)
    C = np.vstack([A, B])[rng.choice(2 * n, m, replace=False)]
    return A, B, C


def _normal_cloud(rng, n, m):
    A, B = rng.normal(0, 1, (n, 2)), rng.normal(0.1, 1, (n, 2))
    return A, B, np.vstack([A, B])[rng.choice(2 * n, m, replace=False)]


@pytest.mark.parametrize(
    "kind, seed, n, m",
    [("normal", 0, 10_000, 60), ("grid", 0, 10_000, 60), ("grid", 1, 4_000, 80)],
)
def test_default_batches_several_sweeps_match(kind, seed, n, m):
    """Many points and few candidates: the pivots left after the bounds need several
    batches of the default size (and, on the grid, several chunks of tolerance windows)."""
    rng = np.random.default_rng(seed)
    A, B, C = (_grid_cloud if kind == "grid" else _normal_cloud)(rng, n, m)
    with pytest.MonkeyPatch.context() as mp:
        spy = _BatchSpy(mp)
        _check(A, B, C)
    # besides the seed sweeps of at most _SEEDS pivots, at least two full batches
    assert sum(b > sblf_module._SEEDS for b, _ in spy.calls) >= 1
    assert len(spy.calls) >= 4


batch_limits = st.tuples(
    st.sampled_from([1, 2, 3, 5]),  # _MAX_BATCH
    st.sampled_from([1, 5, 40, 2**19]),  # _BATCH_ELEMENTS
    st.sampled_from([0, 1, 3, 8]),  # _SEEDS
    st.sampled_from([1, 2, 10**9]),  # _CELL_STOP
)


@settings(max_examples=60, deadline=None)
@given(grid_pts, grid_pts, grid_pts, batch_limits, st.sampled_from([(), (1,), (3,), (2, 32)]))
def test_small_batches_match_bruteforce(a, b, c, limits, neighbours):
    """Tiny batches, chunks, seed counts and quadtree depths: every bound and sweep loop
    runs many times and the tie-break must hold across batches."""
    A, B, C = _arr(a), _arr(b), _arr(c)
    max_batch, elements, seeds, cell_stop = limits
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sblf_module, "_MAX_BATCH", max_batch)
        mp.setattr(sblf_module, "_BATCH_ELEMENTS", elements)
        mp.setattr(sblf_module, "_SEEDS", seeds)
        mp.setattr(sblf_module, "_CELL_STOP", cell_stop)
        _check(A, B, np.vstack([C, A]), neighbours)
        _check(A, B, B, neighbours)


@pytest.mark.parametrize("seed", [3, 4])
def test_small_batches_on_larger_sets(seed):
    """Boundary and mixed sets swept one or two pivots at a time, windows in tiny chunks."""
    rng = np.random.default_rng(seed)
    A, B = _boundary_sets(rng, 60, rough=True)
    A2, B2, C2 = _grid_cloud(rng, 50, 40, width=7)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sblf_module, "_MAX_BATCH", 1 + seed % 2)
        mp.setattr(sblf_module, "_BATCH_ELEMENTS", 97)
        spy = _BatchSpy(mp)
        _check(A, B, A)
        _check(A2, B2, C2)
        _check(A2, B2, B2, neighbours=())
    assert len(spy.calls) > 20


# --- pruning ----------------------------------------------------------------------------


def _swept(caplog, A, B, C, neighbours=(32,)):
    caplog.clear()
    with caplog.at_level(logging.DEBUG, logger=sblf_module.__name__):
        res = sblf(A, B, C, neighbours=neighbours)
    msgs = [r.getMessage() for r in caplog.records if r.name == sblf_module.__name__]
    assert len(msgs) == 1
    match = re.fullmatch(r"sblf: (\d+) of (\d+) pivots swept exactly", msgs[0])
    assert match is not None
    assert int(match[2]) == len(C)
    return res, int(match[1])


@pytest.mark.parametrize("seed, counts", [(0, (27, 34, 52)), (1, (20, 40, 35))])
def test_bounds_prune_most_pivots(caplog, seed, counts):
    """On ramp-like sets either bound alone leaves only a few dozen of 300 pivots to sweep.

    The pivot order is deterministic, so the counts are known; the slack of two only
    allows for float32 rounding differences between platforms in the bounds."""
    rng = np.random.default_rng(seed)
    A, B = _boundary_sets(rng, 300, rough=seed == 1)
    brute = sblf_bruteforce(A, B, A)
    res, swept = _swept(caplog, A, B, A)
    assert (res.score, res.pair, res.flipped) == (brute.score, brute.pair, brute.flipped)
    assert abs(swept - counts[0]) <= 2
    res, swept = _swept(caplog, A, B, A, neighbours=())  # quadtree disks only
    assert (res.score, res.pair, res.flipped) == (brute.score, brute.pair, brute.flipped)
    assert abs(swept - counts[1]) <= 2
    with pytest.MonkeyPatch.context() as mp:  # k-nearest bounds only
        mp.setattr(sblf_module, "_CELL_STOP", 10**9)
        res, swept = _swept(caplog, A, B, A, neighbours=(16, 64))
    assert (res.score, res.pair, res.flipped) == (brute.score, brute.pair, brute.flipped)
    assert abs(swept - counts[2]) <= 2


def test_swept_count_without_points(caplog):
    """With no points to score, nothing is pruned: every candidate is swept, in one batch."""
    C = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    res, swept = _swept(caplog, np.empty((0, 2)), np.empty((0, 2)), C)
    assert (res.score, res.pair, res.flipped, swept) == (0, (0, 1), False, 3)
    res, swept = _swept(caplog, np.empty((0, 2)), np.empty((0, 2)), C[:2])
    assert (res.score, res.pair, res.flipped, swept) == (0, (0, 1), False, 2)


def _min_over_directions(phi, lo, hi):
    """Fewest of the arcs ``(phi + lo, phi + hi)`` (closed when ``lo == 0``) that any
    direction lies in, evaluated on and between all arc ends."""
    if not len(phi):
        return 0
    ends = np.mod(np.r_[phi + lo, phi + hi, phi, phi + np.pi], 2 * np.pi)
    ends = np.unique(np.r_[ends, 0.0, 2 * np.pi])
    theta = np.r_[0.5 * (ends[1:] + ends[:-1]), ends]
    rel = np.mod(theta[:, None] - phi[None, :], 2 * np.pi)
    inside = (rel >= lo) & (rel <= hi) if lo == 0.0 else (rel > lo) & (rel < hi)
    return int(inside.sum(axis=1).min())


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 40), st.integers(1, 40))
def test_knn_bound_is_the_cover_of_the_neighbours(seed, n, k):
    """The k-nearest bound is, up to its margin, exactly the fewest of the ``k`` nearest
    points lost by a line through the pivot in any direction (coincident ones always)."""
    rng = np.random.default_rng(seed)
    P = rng.integers(0, 50, (n, 2)).astype(np.float64)
    is_a = rng.random(n) < 0.5
    flip = np.where(is_a, -1.0, 1.0)
    pivots = np.vstack([P[rng.integers(0, n, 3)], rng.integers(0, 50, (3, 2))]).astype(float)
    k = min(k, n)
    tree = cKDTree(P)
    bounds = sblf_module._knn_bounds(P, flip, tree, pivots, k)
    assert bounds.shape == (len(pivots),)
    for c, bound in zip(pivots, bounds, strict=True):
        _, nb = tree.query(c, k=k)
        v = (P[np.atleast_1d(nb)] - c) * flip[np.atleast_1d(nb), None]
        same = (v == 0.0).all(axis=1)
        phi = np.arctan2(v[~same, 1], v[~same, 0])
        most = same.sum() + _min_over_directions(phi, 0.0, np.pi)
        least = same.sum() + _min_over_directions(phi, 3e-5, np.pi - 3e-5)
        assert least <= bound <= most


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 30), st.floats(0.0, 0.6))
def test_min_cover_is_the_fewest_arcs(seed, n, delta):
    """The sweep's count is the minimum cover of the active, shrunk arcs, row by row."""
    rng = np.random.default_rng(seed)
    dx = rng.integers(-20, 21, (3, n)).astype(np.float64)
    dy = rng.integers(-20, 21, (3, n)).astype(np.float64)
    dx[dx == 0.0] = 1.0
    active = rng.random((3, n)) < 0.7
    shrink = np.full((3, n), delta)
    got = sblf_module._min_cover(dx, dy, shrink, active)
    for row in range(3):
        phi = np.arctan2(dy[row, active[row]], dx[row, active[row]])
        s = delta + sblf_module._COVER_TOL
        most = _min_over_directions(phi, max(s - 1e-5, 0.0) or 0.0, np.pi - s + 1e-5)
        least = _min_over_directions(phi, s + 1e-5, np.pi - s - 1e-5)
        assert least <= got[row] <= most


def test_disk_bound_margin_is_one_grid_step():
    """Two B points ``h`` below the centre of a disk of radius 50, 10 000 to either side,
    and one far above: the horizontal lines through the disk lose neither lower point
    for ``h <= 50``; the bound ignores them up to its margin (one grid step plus the
    2e-5 rad at 10 000, 1.2 in all) and counts one point beyond it."""
    centre = np.array([20000.0, 20000.0])
    for h, bound in ((49.5, 0), (50.5, 0), (51.7, 1), (53.0, 1)):
        P = np.array([[-1e4, -h], [1e4, -h], [0.0, 1e4]]) + centre
        assert sblf_module._disk_bounds(P, np.ones(3), centre[None], np.array([50.0]))[0] == bound


def test_disk_bound_ignores_points_at_the_tangent():
    """Points just outside the disk (by a hundredth of a grid step on a radius of 1e8)
    have wrong-side arcs too short to resolve: they bound nothing."""
    centre = np.array([[3e8, 3e8]])
    r = 1e8 + 1.01
    P = centre + np.array([[r, 0.0], [0.0, r], [-r, 0.0], [0.0, -r]])
    assert sblf_module._disk_bounds(P, np.ones(4), centre, np.array([1e8]))[0] == 0
    assert sblf_module._disk_bounds(P, -np.ones(4), centre, np.array([1e8]))[0] == 0


def test_disk_bound_keeps_short_arcs_near_the_tangent():
    """Two far points leave gaps of 3e-5 rad around 0 and pi; two points 4e-5 beyond the
    tangent (arcs of 1.4e-4 rad, still resolved) cover them: the bound is 1, and 0
    without either of them."""
    rho = 1e4
    rt = (rho + 1.0) * (1.0 + 4.05e-9)
    P = np.array([[1e9, 0.0], [-1e9, 0.0], [0.0, -rt], [0.0, rt]])
    centre = np.zeros((1, 2))
    assert sblf_module._disk_bounds(P, np.ones(4), centre, np.array([rho]))[0] == 1
    assert sblf_module._disk_bounds(P[:3], np.ones(3), centre, np.array([rho]))[0] == 0


# --- helpers ----------------------------------------------------------------------------


def test_asin_upper_bounds_arcsin_tightly():
    x = np.linspace(0.0, 1.0, 20001)
    excess = sblf_module._asin_upper(x) - np.arcsin(x)
    assert excess.min() >= -1e-12
    assert excess.max() <= 0.012
    assert sblf_module._asin_upper(np.array([0.0]))[0] == 0.0
    assert abs(sblf_module._asin_upper(np.array([1.0]))[0] - np.pi / 2) < 1e-12


def test_tolerance_bits_and_window():
    for n, bits in [(0, 1), (1, 1), (2, 1), (3, 2), (4, 2), (5, 3), (1024, 10), (1025, 11),
                    (20000, 15)]:
        got_bits, window = sblf_module._tolerance(n)
        assert got_bits == bits
        assert window == max(1e-9, 2.0 ** (bits - 40))
    assert sblf_module._tolerance(1024)[1] == 1e-9
    assert 2.9e-8 < sblf_module._tolerance(20000)[1] < 3.1e-8


@pytest.mark.parametrize("dtype, width", [(np.float32, np.int32), (np.float64, np.int64)])
def test_with_payload_sets_only_the_low_bits(dtype, width):
    rng = np.random.default_rng(9)
    x = rng.uniform(0.0, 7.0, (4, 50)).astype(dtype)
    payload = (np.arange(50) % 8).astype(width)
    y = sblf_module._with_payload(x, payload, 3)
    assert y.dtype == dtype
    xi, yi = x.view(width), y.view(width)
    assert ((yi & 7) == payload).all()
    assert ((yi & ~7) == (xi & ~7)).all()
    assert (np.sort(y, axis=1).view(width) & 7 == np.argsort(x, axis=1) % 8).mean() > 0.9


def test_angles_and_wrap():
    dx = np.array([1.0, 0.0, -1.0, 0.0, 1.0, -1.0, 3.0, 0.0])
    dy = np.array([0.0, 1.0, 0.0, -1.0, -1.0, -1.0, 4.0, 0.0])
    phi = sblf_module._angles(dx, dy)
    assert np.allclose(phi, np.mod(np.arctan2(dy, dx), 2 * np.pi))
    assert phi[2] == np.pi and phi[3] == 1.5 * np.pi and phi[0] == 0.0
    assert ((phi >= 0.0) & (phi < 2 * np.pi)).all()
    x = np.array([-2 * np.pi, -1.0, 0.0, 1.0, 2 * np.pi, 2 * np.pi + 1.0, 4 * np.pi - 0.5])
    w = sblf_module._wrap(x)
    assert np.allclose(w, [0.0, 2 * np.pi - 1.0, 0.0, 1.0, 0.0, 1.0, 2 * np.pi - 0.5])
    assert w[4] == 0.0 and w[2] == 0.0 and w[3] == 1.0


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 60), st.integers(1, 5))
def test_cells_group_by_quadtree_cell(seed, m, level):
    rng = np.random.default_rng(seed)
    Cf = rng.integers(0, 100, (m, 2)).astype(np.float64)
    ids = np.flatnonzero(rng.random(m) < 0.8)
    if not len(ids):
        ids = np.array([0])
    out, sizes, centers, radii = sblf_module._cells(Cf, ids, level)
    assert sorted(out.tolist()) == sorted(ids.tolist())
    assert sizes.sum() == len(ids) and (sizes > 0).all()
    side = 2**level
    span = max(np.ptp(Cf, axis=0).max(), 1.0)
    cell = np.minimum(((Cf - Cf.min(axis=0)) * (side / span)).astype(int), side - 1)
    key = cell[:, 0] * side + cell[:, 1]
    groups = np.split(out, np.cumsum(sizes)[:-1])
    assert len(groups) == len(np.unique(key[ids]))
    keys = [key[g[0]] for g in groups]
    assert keys == sorted(keys)
    for g, centre, radius in zip(groups, centers, radii, strict=True):
        assert (key[g] == key[g[0]]).all()
        assert g.tolist() == sorted(g.tolist())  # stable within a cell
        pts = Cf[g]
        assert np.allclose(centre, 0.5 * (pts.min(axis=0) + pts.max(axis=0)))
        assert np.isclose(radius, np.hypot(*(pts - centre).T).max())


# --- predicates, snapping, public API ---------------------------------------------------


def test_pair_score_counts_each_orientation():
    A = np.array([[0.0, -1.0], [1.0, -2.0], [2.0, 1.0], [5.0, 0.0]])
    B = np.array([[0.0, 1.0], [3.0, 2.0], [4.0, -3.0], [6.0, 0.0]])
    C = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 5.0]])
    # x axis, left of (0,0) -> (1,0) is y > 0: A below 2, B above 2; on it: (5,0), (6,0)
    assert pair_score(A, B, C, (0, 1), False) == 4
    assert pair_score(A, B, C, (0, 1), True) == 2
    # y axis upwards: left is x < 0; A right of it 3, B right of it 3, nobody left
    assert pair_score(A, B, C, (0, 2), False) == 3
    assert pair_score(A, B, C, (0, 2), True) == 3
    # (1,0) -> (0,5): left is 5x + y < 5, with A (0,-1), (1,-2) and B (0,1)
    assert pair_score(A, B, C, (1, 2), False) == 3
    assert pair_score(A, B, C, (1, 2), True) == 5
    for res in (sblf(A, B, C), sblf_bruteforce(A, B, C)):
        assert (res.score, res.pair, res.flipped) == (5, (1, 2), True)
        assert abs(res.line.side(C[[1, 2]])).max() < 1e-9
        assert np.allclose([res.line.a, res.line.b], np.array([5.0, 1.0]) / np.sqrt(26))


def test_pair_score_one_grid_step_off_the_line():
    """Cross products of one grid step squared (1 um): the smallest off-line distance."""
    um = 1e-6
    A = np.array([[2.0, 1.0], [3.0, -1.0], [6.0, -1.0]]) * um
    B = np.array([[4.0, 1.0], [5.0, -1.0]]) * um
    C = np.array([[0.0, 0.0], [1.0, 0.0]]) * um
    assert pair_score(A, B, C, (0, 1), False) == 3
    assert pair_score(A, B, C, (0, 1), True) == 2
    for res in (sblf(A, B, C), sblf_bruteforce(A, B, C)):
        assert (res.score, res.pair, res.flipped) == (3, (0, 1), False)
    res = sblf_bruteforce(B, A, C)
    assert (res.score, res.pair, res.flipped) == (3, (0, 1), True)


def test_snapping_grid_step():
    """The grid step is 1 um, or extent / 2**30 for extents beyond about 1 km."""
    far = np.array([[1.0e4, 0.0]])
    close = np.array([[0.0, 0.0], [3e-6, 0.0]])
    with pytest.raises(GeometryError, match="two distinct candidate points"):
        sblf(far, np.empty((0, 2)), close)  # step 9.3 um: both snap to the origin
    with pytest.raises(GeometryError):
        sblf_bruteforce(far, np.empty((0, 2)), close)
    near = np.array([[1.0, 0.0]])
    assert sblf(near, np.empty((0, 2)), close).pair == (0, 1)
    tiny = np.array([[0.0, 0.0], [4e-7, 0.0]])
    with pytest.raises(GeometryError):
        sblf(near, near, tiny)  # below the 1 um floor of the step
    # a point 0.4 um off the line is on it after snapping
    A = np.array([[0.5, 4e-7], [0.5, -2e-6]])
    B = np.array([[0.25, 4e-7], [0.75, 2e-6]])
    C = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert pair_score(A, B, C, (0, 1), False) == 2
    assert sblf(A, B, C).score == sblf_bruteforce(A, B, C).score == 2


def test_input_validation_messages():
    good = np.zeros((3, 2))
    for name, args in (("A", (good[:, :1], good, good)), ("B", (good, np.zeros(3), good)),
                       ("C", (good, good, np.zeros((2, 3, 2))))):
        with pytest.raises(GeometryError, match=rf"^SBLF needs \(n, 2\) points for {name}, "
                                                r"got shape \("):
            sblf(*args)
    bad = np.array([[0.0, np.inf], [1.0, 0.0]])
    for name, args in (("A", (bad, good, good)), ("B", (good, bad, good)),
                       ("C", (good, good, bad))):
        with pytest.raises(GeometryError, match=rf"^SBLF: {name} has non-finite coordinates$"):
            sblf_bruteforce(*args)
    with pytest.raises(GeometryError, match=r"^SBLF needs two distinct candidate points in "
                                            r"C, got 1 point\(s\) at no more than one "
                                            r"location$"):
        sblf(good, good, good[:1])
    with pytest.raises(GeometryError, match="got 3 point"):
        sblf_bruteforce(good, good, good)
    # extra columns are ignored
    rng = np.random.default_rng(2)
    A3, B3 = rng.normal(0, 1, (20, 3)), rng.normal(1, 1, (20, 3))
    a, b = sblf(A3, B3, A3), sblf(A3[:, :2], B3[:, :2], A3[:, :2])
    assert (a.score, a.pair, a.flipped) == (b.score, b.pair, b.flipped)
    assert a.line == b.line


def test_separator_subsamples_candidates():
    rng = np.random.default_rng(3)
    A = rng.uniform(0, 1, (40, 2)) + [-1.05, 0.0]
    B = rng.uniform(0, 1, (90, 2)) + [0.05, 0.0]
    for k, state in ((40, 0), (40, 7), (25, 3)):
        sub = np.random.default_rng(state)

        def cand(X, k=k, sub=sub):
            if len(X) <= k:
                return X
            return X[np.sort(sub.choice(len(X), k, replace=False))]

        expected = average_lines([sblf(A, B, cand(A)).line, sblf(A, B, cand(B)).line],
                                 np.vstack([A, B]).mean(axis=0))
        got = separator_line(A, B, max_candidates=k, random_state=state)
        assert np.allclose([got.a, got.b, got.c], [expected.a, expected.b, expected.c])
    got = separator_line(A, B, max_candidates=25)
    again = separator_line(A, B, max_candidates=25, random_state=0)
    assert (got.a, got.b, got.c) == (again.a, again.b, again.c)
    assert (got.a, got.b, got.c) != tuple(
        getattr(separator_line(A, B, max_candidates=25, random_state=1), k) for k in "abc")
    for name, args in (("A", (A[:, :1], B)), ("B", (A, B[:, :1]))):
        with pytest.raises(GeometryError, match=rf"points for {name}, got shape"):
            separator_line(*args)
    full = average_lines([sblf(A, B, A).line, sblf(A, B, B).line],
                         np.vstack([A, B]).mean(axis=0))
    got = separator_line(A, B)
    assert np.allclose([got.a, got.b, got.c], [full.a, full.b, full.c])
    assert got.a > 0.99


def test_separator_refuses_perpendicular_or_opposite_lines():
    """SBLF(A, B, A) is the x axis (normal +y) and SBLF(A, B, B) the y axis (normal -x)."""
    A = np.array([[0.0, 0.0], [1.0, 0.0]])
    B = np.array([[0.0, 1.0], [0.0, 2.0]])
    assert sblf(A, B, A).line.b == 1.0 and sblf(A, B, B).line.a == -1.0
    message = r"^the two SBLF lines point in opposite directions; A and B overlap$"
    with pytest.raises(GeometryError, match=message):
        separator_line(A, B)
    # an X: A on y = -0.3 x, B on y = 0.3 x, normals (0.29, 0.96) and (0.29, -0.96)
    A2 = np.array([[-10.0, 3.0], [-20.0, 6.0]])
    B2 = np.array([[10.0, 3.0], [20.0, 6.0]])
    la, lb = sblf(A2, B2, A2).line, sblf(A2, B2, B2).line
    assert np.allclose([la.a, la.b, lb.a, lb.b], np.array([0.3, 1.0, 0.3, -1.0]) / np.hypot(0.3, 1))
    with pytest.raises(GeometryError, match=message):
        separator_line(A2, B2)


def test_separator_averages_about_the_centroid():
    """The separator is exactly the average of the two lines about the centroid of A u B
    (with state-plane offsets the rounding depends on that centre)."""
    rng = np.random.default_rng(11)
    A = (rng.uniform(0, 1, (6, 2)) + [-1.1, 0.0]) * 3 + [6.05e6, 2.1e6]
    B = (rng.uniform(0, 1, (7, 2)) + [0.1, 0.0]) * 3 + [6.05e6, 2.1e6]
    la, lb = sblf(A, B, A).line, sblf(A, B, B).line
    assert la != lb
    assert separator_line(A, B) == average_lines([la, lb], np.vstack([A, B]).mean(axis=0))
