"""Score-Based Line Fitting (SBLF): the separator between two 2-D point sets.

``SBLF(A, B, C)`` (Ghafourian et al. 2025, "Score-Based Line Fitting") evaluates every
line through two points of ``C`` and returns the one that maximises

    S(l) = |{p in A : l(p) < 0}| + |{p in B : l(p) > 0}|,

both orientations of each line being candidates. Two implementations return the same
optimum:

* :func:`sblf_bruteforce` -- the definition, ``O(|C|^2 (|A| + |B|))``;
* :func:`sblf` -- exact and fast (below).

Algorithm of :func:`sblf`
-------------------------
*Angular sweep.* Around a pivot ``c``, a point at angle ``phi`` lies on the left of the
direction ``theta`` iff ``phi`` is in the open arc ``(theta, theta + pi)``. With the
angles of ``A ∪ B`` around ``c`` sorted and prefix counts of ``A``, the four counts
(``A`` / ``B``, left / right) of the line from ``c`` to any partner take four binary
searches: ``O((n + m) log n)`` per pivot for all ``m`` partners instead of ``O(n m)``.
Pivots go in batches: a ``(batch, n)`` angle matrix is sorted along its rows (the point
index rides in the low mantissa bits, so a plain sort replaces an argsort) and all the
batch's searches, sorted by angle, are one :func:`numpy.searchsorted` on the rows laid
end to end.

*Branch and bound.* A line scores nothing for the points on its wrong side or on it
(it *loses* them). Each point is on the wrong side of the lines through ``c`` for an arc
of directions, so the fewest points any line through ``c`` loses is at least the
minimum cover of those arcs, one sorted sweep of their ends; and ``n`` minus it caps
every line through ``c``. Two kinds of such bounds prune the pivots:

1. per pivot, from its ``k`` nearest points (``neighbours``; cheap and local);
2. per cell of a quadtree over ``C`` (2**level cells a side, coarse to fine), from all
   points: every line through a pivot of the cell meets the cell's enclosing disk, and
   a point at distance ``r`` from its centre is on the wrong side of *all* such lines
   of a direction over the point's arc shrunk by ``asin(radius / r)`` at both ends.

After each bound level the most promising pivots are swept exactly to raise the best
score; a pivot or partner whose cap is below it is dropped, and one whose cap equals
it stays a partner but is swept only if it can still win the tie-break. The bounds
run in float32 with every arc shrunk by 2e-5 rad beyond its float error, so they never
exceed a real loss. On ramp-like sets (a noisy or wavy boundary between ``A`` and
``B``) a few dozen to a few hundred pivots are left to sweep; inseparable, fully
mixed sets prune little and cost up to ``O(m (n + m) log n)``.

Exact predicates and tie-breaking (identical in both)
-----------------------------------------------------
* All coordinates are snapped to a common integer grid of step
  ``q = max(1e-6, extent / 2**30)`` (1 µm for a ramp) from the lower-left corner of
  ``A ∪ B ∪ C``; side tests are the exact int64 cross product
  ``(c_j - c_i) x (p - c_i)``: positive on the left of ``c_i -> c_j``. Points with a zero
  cross product (on the line, including ``c_i``, ``c_j`` and duplicates) count for
  neither set. The float angles used by :func:`sblf` only decide points farther than a
  tolerance (1e-9 rad up to 1024 points, 3e-8 rad at 20 000) from a candidate line;
  nearer ones are decided by the same exact cross product.
* A pair of coincident points (after snapping) defines no line and is skipped.
* A candidate is the triple ``(i, j, flipped)`` with ``i < j`` indices into ``C``;
  ``flipped=False`` puts the positive side on the left of ``c_i -> c_j``. Among the
  candidates of maximal score the lexicographically smallest triple is returned.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(1)
>>> A = rng.uniform(0, 1, (40, 2)) + [-1.1, 0]   # left of x = 0
>>> B = rng.uniform(0, 1, (40, 2)) + [0.1, 0]    # right of x = 0
>>> fast, brute = sblf(A, B, A), sblf_bruteforce(A, B, A)
>>> fast.score == brute.score == 78, fast.pair == brute.pair
(True, True)
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rampgis.errors import GeometryError
from rampgis.geometry.lines import Line2D, average_lines

__all__ = ["SBLFResult", "sblf", "sblf_bruteforce", "pair_score", "separator_line"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_TWO_PI = 2.0 * np.pi
_EXACT_TOL = 1e-9  # rad; float angles decide only points farther than this from a line
_COVER_TOL = 2e-5  # rad; the float32 bounds shrink every arc by this much
_SENTINEL = 7.0  # angle given to points coincident with the pivot: after every real one
_BATCH_ELEMENTS = 2**19  # pivots x points per batch: bounds the working memory (~50 MB)
_MAX_BATCH = 512  # pivots per batch; also keeps the row offsets of the search exact
_CELL_STOP = 2  # disk bounds stop once cells hold fewer pivots than this on average
_SEEDS = 8  # pivots swept exactly after each bound level to raise the best score


@dataclass(frozen=True)
class SBLFResult:
    """The optimal separator.

    Attributes
    ----------
    line : Line2D
        Oriented so that ``A`` is counted on its negative side and ``B`` on its
        positive side.
    score : int
        ``S(line)``, computed with the exact predicates.
    pair : tuple of int
        ``(i, j)``, ``i < j``: the indices into ``C`` of the two points defining it.
    flipped : bool
        False when the positive side is the left of ``C[i] -> C[j]``.
    """

    line: Line2D
    score: int
    pair: tuple[int, int]
    flipped: bool


def _as_xy(points: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise GeometryError(f"SBLF needs (n, 2) points for {name}, got shape {arr.shape}")
    arr = arr[:, :2]
    if not np.isfinite(arr).all():
        raise GeometryError(f"SBLF: {name} has non-finite coordinates")
    return arr


def _snap(A, B, C) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Integer grid coordinates of A, B, C, the grid origin and step."""
    A, B, C = _as_xy(A, "A"), _as_xy(B, "B"), _as_xy(C, "C")
    union = np.vstack([A, B, C])
    origin = union.min(axis=0) if len(union) else np.zeros(2)
    extent = float((union.max(axis=0) - origin).max()) if len(union) else 0.0
    q = max(1e-6, extent / 2.0**30)

    def grid(p: np.ndarray) -> np.ndarray:
        return np.rint((p - origin) / q).astype(np.int64)

    return grid(A), grid(B), grid(C), origin, q


def _line(Ci: np.ndarray, origin: np.ndarray, q: float, i: int, j: int, flipped: bool) -> Line2D:
    line = Line2D.through(origin + q * Ci[i], origin + q * Ci[j])
    return line.flipped() if flipped else line


def _check_candidates(Ci: np.ndarray) -> None:
    if len(Ci) < 2 or not (Ci != Ci[0]).any():
        raise GeometryError(
            f"SBLF needs two distinct candidate points in C, got {len(Ci)} point(s) "
            "at no more than one location"
        )


def pair_score(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, pair: tuple[int, int], flipped: bool
) -> int:
    """Exact score of the candidate ``(pair, flipped)`` with the SBLF predicates."""
    Ai, Bi, Ci, _, _ = _snap(A, B, C)
    i, j = pair
    d = Ci[j] - Ci[i]
    xa = d[0] * (Ai[:, 1] - Ci[i, 1]) - d[1] * (Ai[:, 0] - Ci[i, 0])
    xb = d[0] * (Bi[:, 1] - Ci[i, 1]) - d[1] * (Bi[:, 0] - Ci[i, 0])
    if flipped:
        return int((xa > 0).sum() + (xb < 0).sum())
    return int((xa < 0).sum() + (xb > 0).sum())


def sblf_bruteforce(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> SBLFResult:
    """SBLF by its definition: every pair of ``C``, both orientations.

    Parameters
    ----------
    A, B : (n, 2) array
        Points expected on the negative / positive side (extra columns ignored).
    C : (m, 2) array
        Candidate points; lines through two of them are evaluated.

    Raises
    ------
    GeometryError
        If ``C`` has fewer than two distinct points.
    """
    Ai, Bi, Ci, origin, q = _snap(A, B, C)
    _check_candidates(Ci)
    best_score, best = -1, (0, 0, False)
    for i in range(len(Ci) - 1):
        d = Ci[i + 1 :] - Ci[i]
        pa, pb = Ai - Ci[i], Bi - Ci[i]
        xa = d[:, 0, None] * pa[None, :, 1] - d[:, 1, None] * pa[None, :, 0]
        xb = d[:, 0, None] * pb[None, :, 1] - d[:, 1, None] * pb[None, :, 0]
        scores = np.stack(
            [(xa < 0).sum(1) + (xb > 0).sum(1), (xa > 0).sum(1) + (xb < 0).sum(1)], axis=1
        )
        scores[~(d != 0).any(axis=1)] = -1
        k = int(np.argmax(scores))
        if scores.flat[k] > best_score:
            best_score, best = int(scores.flat[k]), (i, i + 1 + k // 2, bool(k % 2))
    i, j, flipped = best
    return SBLFResult(_line(Ci, origin, q, i, j, flipped), best_score, (i, j), flipped)


def _angles(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Angles in [0, 2 pi] of vectors with float64 integer components.

    ``dy`` is a difference of equal-typed integers, never -0.0, so no angle is -0.0.
    """
    phi = np.arctan2(dy, dx)
    return np.where(phi < 0.0, phi + _TWO_PI, phi)


def _wrap(x: np.ndarray) -> np.ndarray:
    """Angles in [-2 pi, 4 pi) brought into [0, 2 pi]."""
    x = np.where(x >= _TWO_PI, x - _TWO_PI, x)
    return np.where(x < 0.0, x + _TWO_PI, x)


def _with_payload(x: np.ndarray, payload: np.ndarray | int, bits: int) -> np.ndarray:
    """Floats ``x`` (float32 or float64) with their ``bits`` lowest mantissa bits set to
    ``payload``.

    Each value moves by less than ``2**bits`` ulp, so sorting the result sorts ``x`` to
    within that and carries ``payload`` along: a cheap argsort.

    >>> y = _with_payload(np.array([3.0, 1.0, 2.0]), np.arange(3), 2)
    >>> (np.sort(y).view(np.int64) & 3).tolist()
    [1, 2, 0]
    """
    x = np.ascontiguousarray(x)
    ints = x.view(np.int32 if x.dtype == np.float32 else np.int64)
    low = (1 << bits) - 1
    return ((ints & ~low) | payload).view(x.dtype)


def _tolerance(n: int) -> tuple[int, float]:
    """Index bits of ``n`` points and the angular window their payload allows.

    Angles are below 8, so the payload moves a key by less than ``2**(bits - 50)``;
    the window is at least 1024 times wider.
    """
    bits = max(1, (max(n, 1) - 1).bit_length())
    return bits, max(_EXACT_TOL, 2.0 ** (bits - 40))


def _min_cover(dx: np.ndarray, dy: np.ndarray, delta: np.ndarray, active: np.ndarray
               ) -> np.ndarray:
    """Per row, a lower bound on the fewest ``active`` points on the wrong side of a line.

    ``(dx, dy)`` are the points seen from the line's pivot (or disk centre), negated for
    ``A``; a point at angle ``phi`` is then on the wrong side of the oriented direction
    ``theta`` for ``theta`` in the open arc ``(phi, phi + pi)``, shrunk here by
    ``delta + _COVER_TOL`` at both ends. The arcs are swept in float32 from angle
    ``-pi``, where the wrapping ones cover, through their sorted ends; the shrink makes
    the rounding and the order of near-equal ends irrelevant. Inactive points' events
    sort last, start before end.
    """
    shrink = delta + _COVER_TOL
    start = np.arctan2(dy.astype(np.float32), dx.astype(np.float32)) + shrink.astype(np.float32)
    start = np.where(start >= np.pi, start - _TWO_PI, start)
    end = start + (np.pi - 2.0 * shrink).astype(np.float32)
    end = np.where(end >= np.pi, end - _TWO_PI, end)
    wrapped = ((start > end) & active).sum(axis=1)
    start = _with_payload(np.where(active, start, _SENTINEL).astype(np.float32), 1, 1)
    end = _with_payload(np.where(active, end, _SENTINEL + 0.5).astype(np.float32), 0, 1)
    events = np.concatenate([start, end], axis=1)
    events.sort(axis=1)
    run = np.cumsum(2 * (events.view(np.int32) & 1) - 1, axis=1, dtype=np.int32)
    return wrapped + np.minimum(run.min(axis=1), 0)


def _knn_bounds(
    Pf: np.ndarray, flip: np.ndarray, tree: cKDTree, pivots: np.ndarray, k: int
) -> np.ndarray:
    """Lower bounds on the points lost (wrong side or on the line) by every line through
    each pivot, from its ``k`` nearest points: those coincident with it are lost by every
    line, the others through :func:`_min_cover`. ``flip`` is -1 for ``A``, 1 for ``B``."""
    _, nb = tree.query(pivots, k=k)
    nb = nb.reshape(len(pivots), k)
    dx = Pf[nb, 0] - pivots[:, 0, None]
    dy = Pf[nb, 1] - pivots[:, 1, None]
    same = (dx == 0.0) & (dy == 0.0)
    cover = _min_cover(dx * flip[nb], dy * flip[nb], np.zeros(1), ~same)
    return same.sum(axis=1) + cover


def _asin_upper(x: np.ndarray) -> np.ndarray:
    """An upper bound of ``arcsin`` on [0, 1], at most 0.012 above it (cheaper than it).

    The Maclaurin series of ``arcsin`` has positive terms: cut after ``x**5`` with the
    remainder bounded by its value at 1, it is an upper bound near 0; cut after ``y**5``
    it bounds ``arcsin(y)`` from below, so ``pi / 2 - (...)(sqrt(1 - x**2))`` is an
    upper bound near 1.

    >>> x = np.linspace(0.0, 1.0, 101)
    >>> bool(np.all(_asin_upper(x) >= np.arcsin(x) - 1e-12))
    True
    """
    x2 = x * x
    y2 = 1.0 - x2
    near0 = x * (1.0 + x2 * (1.0 / 6.0 + x2 * (3.0 / 40.0 + (np.pi / 2 - 298.0 / 240.0) * x2)))
    near1 = np.pi / 2 - np.sqrt(y2) * (1.0 + y2 * (1.0 / 6.0 + 3.0 / 40.0 * y2))
    return np.minimum(near0, near1)


def _disk_bounds(
    Pf: np.ndarray, flip: np.ndarray, centers: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """Lower bounds on the points lost by every line meeting each disk, from all points.

    A line of direction ``theta`` at most ``rho`` from the centre has a point at distance
    ``r > rho`` and angle ``phi`` strictly on its left when ``phi - theta`` is in
    ``(asin(rho / r), pi - asin(rho / r))``: the arcs of :func:`_min_cover` shrink by
    (an upper bound of) ``asin(rho / r)``. The radius gets one grid step of margin
    against rounding; points inside the disk bound nothing.
    """
    dx = (Pf[None, :, 0] - centers[:, 0, None]) * flip
    dy = (Pf[None, :, 1] - centers[:, 1, None]) * flip
    rho2 = ((radii + 1.0) ** 2)[:, None]
    r2 = dx * dx + dy * dy
    delta = _asin_upper(np.sqrt(rho2 / np.maximum(r2, rho2)))
    active = (r2 > rho2) & (delta < 0.5 * np.pi - 4.0 * _COVER_TOL)
    return _min_cover(dx, dy, delta, active)


def _cells(Cf: np.ndarray, ids: np.ndarray, level: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Group the candidates ``ids`` by cell of a ``2**level`` grid over ``C``'s extent.

    Returns the ids ordered by cell, the group sizes, and each group's enclosing disk
    (centre of its bounding box, largest distance of a member to it).
    """
    lo = Cf.min(axis=0)
    side = 1 << level
    span = max(float((Cf.max(axis=0) - lo).max()), 1.0)
    cell = np.minimum(((Cf[ids] - lo) * (side / span)).astype(np.int64), side - 1)
    key = cell[:, 0] * side + cell[:, 1]
    order = np.argsort(key, kind="stable")
    ids, key = ids[order], key[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    sizes = np.diff(np.r_[starts, len(ids)])
    pts = Cf[ids]
    centers = 0.5 * (np.minimum.reduceat(pts, starts) + np.maximum.reduceat(pts, starts))
    dist = np.hypot(*(pts - np.repeat(centers, sizes, axis=0)).T)
    return ids, sizes, centers, np.maximum.reduceat(dist, starts)


def _window_counts(
    P: np.ndarray, is_a: np.ndarray, piv: np.ndarray, d: np.ndarray, order: np.ndarray,
    nv: np.ndarray, starts: np.ndarray, lens: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact contributions of the points in the tolerance windows of each query.

    Query ``w`` of the flat ``(batch * partners)`` list has two windows of sorted
    positions (``starts[w, s] + arange(lens[w, s])`` modulo the row's valid count);
    their points are classified by the exact cross product with the direction ``d[w]``.
    Processed in chunks of about ``_BATCH_ELEMENTS`` points.
    """
    nq, mq = len(d), len(d) // len(piv)
    s0, s1 = np.zeros(nq, np.int64), np.zeros(nq, np.int64)
    flat_len, flat_start = lens.ravel(), starts.ravel()
    ends = np.cumsum(flat_len)
    lo = 0
    while lo < len(flat_len):
        hi = max(lo + 1, int(np.searchsorted(ends, ends[lo] - flat_len[lo] + _BATCH_ELEMENTS)))
        ln = flat_len[lo:hi]
        total = int(ln.sum())
        if total:
            win = np.repeat(np.arange(lo, hi), ln)
            step = np.arange(total) - np.repeat(np.cumsum(ln) - ln, ln)
            query, row = win // 2, win // (2 * mq)
            pt = order[row, (flat_start[win] + step) % nv[row]]
            v = P[pt] - piv[row]
            cross = d[query, 0] * v[:, 1] - d[query, 1] * v[:, 0]
            a = is_a[pt]
            s0 += np.bincount(query, (a & (cross < 0)) | (~a & (cross > 0)), nq).astype(np.int64)
            s1 += np.bincount(query, (a & (cross > 0)) | (~a & (cross < 0)), nq).astype(np.int64)
        lo = hi
    return s0, s1


def _batch_scores(
    P: np.ndarray, Pf: np.ndarray, is_a: np.ndarray, piv: np.ndarray, Q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Exact scores ``(b, mq)`` (not flipped, flipped) of the lines from each pivot to each
    partner; -1 where a partner coincides with its pivot.

    Around each pivot the circle of angles is cut, for a partner direction ``theta``,
    into ``[theta - t, theta + t)``, ``[theta + t, theta + pi - t)`` (surely left),
    ``[theta + pi - t, theta + pi + t)`` and ``[theta + pi + t, theta - t)`` (surely
    right); the sure arcs are counted from prefix sums, the two windows exactly. The
    partners are sorted by angle too, so that the binary searches run in order.
    """
    b, n, mq = len(piv), len(P), len(Q)
    bits, tol = _tolerance(max(n, mq))
    low = (1 << bits) - 1
    pf = piv.astype(np.float64)
    dx = Pf[None, :, 0] - pf[:, 0, None]
    dy = Pf[None, :, 1] - pf[:, 1, None]
    same = (dx == 0.0) & (dy == 0.0)
    phi = _angles(dx, dy)
    phi[same] = _SENTINEL
    keys = _with_payload(phi, np.arange(n), bits)
    keys.sort(axis=1)
    order = keys.view(np.int64) & low
    nv = n - same.sum(axis=1)
    cum_a = np.zeros((b, n + 1), np.int32)
    np.cumsum(is_a[order], axis=1, out=cum_a[:, 1:])

    d = Q[None, :, :] - piv[:, None, :]
    theta = _angles(d[..., 0].astype(np.float64), d[..., 1].astype(np.float64))
    theta = _with_payload(theta, np.arange(mq), bits)
    theta.sort(axis=1)
    partner = theta.view(np.int64) & low
    d = np.take_along_axis(d, partner[..., None], axis=1)
    valid = (d != 0).any(axis=2)
    cuts = _wrap(theta[:, None, :] + np.array([[-tol], [tol], [np.pi - tol], [np.pi + tol]]))
    offset = 8.0 * np.arange(b)  # rows laid end to end: keys < 8
    pos = np.searchsorted(
        (keys + offset[:, None]).ravel(), (cuts + offset[:, None, None]).ravel()
    ).reshape(b, 4 * mq) - (n * np.arange(b))[:, None]
    a_at = np.take_along_axis(cum_a, pos, axis=1).reshape(b, 4, mq)
    pos = pos.reshape(b, 4, mq)
    wrap = cuts > np.roll(cuts, -1, axis=1)  # arc [cut_s, cut_s+1) passes 2 pi
    count = np.roll(pos, -1, axis=1) - pos + wrap * nv[:, None, None]
    count_a = np.roll(a_at, -1, axis=1) - a_at + wrap * cum_a[np.arange(b), nv][:, None, None]
    left_a, right_a = count_a[:, 1], count_a[:, 3]
    left_b, right_b = count[:, 1] - left_a, count[:, 3] - right_a
    lens = (count[:, [0, 2]] * valid[:, None, :]).transpose(0, 2, 1).reshape(-1, 2)
    starts = pos[:, [0, 2]].transpose(0, 2, 1).reshape(-1, 2)
    w0, w1 = _window_counts(P, is_a, piv, d.reshape(-1, 2), order, nv, starts, lens)
    scores = []
    for s, w in ((right_a + left_b, w0), (left_a + right_b, w1)):
        s = np.where(valid, s + w.reshape(b, mq), -1)
        out = np.empty_like(s)
        np.put_along_axis(out, partner, s, axis=1)
        scores.append(out)
    return scores[0], scores[1]


def sblf(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    *,
    neighbours: tuple[int, ...] = (32,),
) -> SBLFResult:
    """SBLF, exact and fast: same optimal score and tie-break as :func:`sblf_bruteforce`.

    Parameters
    ----------
    A, B : (n, 2) array
        Points expected on the negative / positive side.
    C : (m, 2) array
        Candidate points.
    neighbours : tuple of int
        Neighbourhood sizes of the successive pruning bounds (speed only; the result
        does not depend on them).

    Raises
    ------
    GeometryError
        If ``C`` has fewer than two distinct points.
    """
    Ai, Bi, Ci, origin, q = _snap(A, B, C)
    _check_candidates(Ci)
    P = np.vstack([Ai, Bi])
    Pf, Cf = P.astype(np.float64), Ci.astype(np.float64)
    is_a = np.r_[np.ones(len(Ai), bool), np.zeros(len(Bi), bool)]
    flip = np.where(is_a, -1.0, 1.0)
    n, m = len(P), len(Ci)
    upper = np.full(m, n, dtype=np.int64)
    done = np.zeros(m, dtype=bool)
    best_score, best_key = -1, 2 * m * m  # key (i * m + j) * 2 + flipped
    swept = 0

    def alive() -> tuple[np.ndarray, np.ndarray]:
        """Live partners, and the pivots among them still worth a sweep."""
        partner = ~done & (upper >= best_score)
        pivot = partner & ((upper > best_score) | (np.arange(m) <= best_key // (2 * m)))
        return np.flatnonzero(partner), np.flatnonzero(pivot)

    def sweep(ids: np.ndarray) -> None:
        nonlocal best_score, best_key, swept
        if not len(ids):
            return
        partners = alive()[0]
        done[ids] = True
        swept += len(ids)
        scores = _batch_scores(P, Pf, is_a, Ci[ids], Ci[partners])
        top = int(max(s.max() for s in scores))
        if top < best_score:
            return
        for orientation, s in enumerate(scores):
            r, c = np.nonzero(s == top)
            i, j = ids[r], partners[c]
            keys = (np.minimum(i, j) * m + np.maximum(i, j)) * 2 + (orientation ^ (i > j))
            if len(keys) and (top > best_score or keys.min() < best_key):
                best_score, best_key = top, int(keys.min())

    tree = cKDTree(Pf) if n else None
    for k in neighbours if tree is not None else ():
        k = min(k, n)
        partners, _ = alive()
        step = max(1, _BATCH_ELEMENTS // k)
        for ids in (partners[s : s + step] for s in range(0, len(partners), step)):
            upper[ids] = np.minimum(upper[ids], n - _knn_bounds(Pf, flip, tree, Cf[ids], k))
        _, pivots = alive()
        sweep(pivots[np.argsort(-upper[pivots], kind="stable")[:_SEEDS]])
    for level in range(2, 31) if n else ():
        partners, _ = alive()
        if not len(partners):
            break
        ids, sizes, centers, radii = _cells(Cf, partners, level)
        if _CELL_STOP * len(sizes) > len(partners):
            break
        step = max(1, _BATCH_ELEMENTS // n)
        bound = np.concatenate([_disk_bounds(Pf, flip, centers[s : s + step], radii[s : s + step])
                                for s in range(0, len(sizes), step)])
        upper[ids] = np.minimum(upper[ids], n - np.repeat(bound, sizes))
        _, pivots = alive()
        sweep(pivots[np.argsort(-upper[pivots], kind="stable")[:_SEEDS]])
    while True:
        partners, pivots = alive()
        if not len(pivots):
            break
        size = int(np.clip(_BATCH_ELEMENTS // (n + 4 * len(partners) + 1), 1, _MAX_BATCH))
        sweep(pivots[np.argsort(-upper[pivots], kind="stable")[:size]])
    log.debug("sblf: %d of %d pivots swept exactly", swept, m)
    i, j, flipped = best_key // (2 * m), (best_key // 2) % m, bool(best_key % 2)
    return SBLFResult(_line(Ci, origin, q, i, j, flipped), best_score, (i, j), flipped)


def separator_line(
    A: np.ndarray, B: np.ndarray, *, max_candidates: int | None = None, random_state: int = 0
) -> Line2D:
    """The paper's separator: the average of ``SBLF(A, B, A)`` and ``SBLF(A, B, B)``.

    Both lines are oriented with ``A`` on their negative side and averaged in a frame
    centred at the centroid of ``A ∪ B`` (:func:`~rampgis.geometry.lines.average_lines`).
    With ``max_candidates``, each candidate set is a deterministic subsample of at most
    that many points of ``A`` (resp. ``B``) while all points are scored.

    Raises
    ------
    GeometryError
        If ``A`` or ``B`` has fewer than two distinct points.
    """
    A, B = _as_xy(A, "A"), _as_xy(B, "B")
    rng = np.random.default_rng(random_state)

    def candidates(X: np.ndarray) -> np.ndarray:
        if max_candidates is None or len(X) <= max_candidates:
            return X
        return X[np.sort(rng.choice(len(X), max_candidates, replace=False))]

    la, lb = sblf(A, B, candidates(A)).line, sblf(A, B, candidates(B)).line
    if la.a * lb.a + la.b * lb.b <= 0.0:
        raise GeometryError("the two SBLF lines point in opposite directions; A and B overlap")
    return average_lines([la, lb], np.vstack([A, B]).mean(axis=0))
