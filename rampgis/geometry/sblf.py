"""Score-Based Line Fitting (SBLF): the separator between two 2-D point sets.

``SBLF(A, B, C)`` (Ghafourian et al. 2025, "Score-Based Line Fitting") evaluates every
line through two points of ``C`` and returns the one that maximises

    S(l) = |{p in A : l(p) < 0}| + |{p in B : l(p) > 0}|,

both orientations of each line being candidates. Two implementations return the same
optimum:

* :func:`sblf_bruteforce` — the definition, ``O(|C|^2 (|A| + |B|))``;
* :func:`sblf` — exact and much faster: for each pivot ``c`` of ``C`` the oriented lines
  through ``c`` are swept by angle (sorted angles + binary search, ``O(n log n)`` per
  pivot), and pivots that cannot beat the best line found so far are pruned with an
  upper bound computed on their ``k`` nearest neighbours (a line's score on all points
  is at most the total minus its misclassifications among any subset, so a local
  lower bound on misclassifications is a valid global bound).

Exact predicates and tie-breaking (identical in both)
-----------------------------------------------------
* All coordinates are snapped to a common integer grid of step
  ``q = max(1e-6, extent / 2**30)`` (1 µm for a ramp) from the lower-left corner of
  ``A ∪ B ∪ C``; side tests are the exact int64 cross product
  ``(c_j - c_i) x (p - c_i)``: positive on the left of ``c_i -> c_j``. Points with a zero
  cross product (on the line, including ``c_i``, ``c_j`` and duplicates) count for
  neither set. The float angles used by :func:`sblf` only decide points farther than
  1e-9 rad from a candidate line; nearer ones are decided by the same exact cross
  product.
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
_BOUND_TOL = 1e-7  # rad; the pruning bound ignores points this close to a line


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


def _angles(v: np.ndarray) -> np.ndarray:
    """Angles in [0, 2 pi] of integer vectors (float64)."""
    phi = np.arctan2(v[..., 1].astype(np.float64), v[..., 0].astype(np.float64))
    return np.where(phi < 0.0, phi + _TWO_PI, phi)


class _Sweep:
    """All points (A and B) seen from a pivot: sorted angles, tripled for wrap-around."""

    def __init__(self, v: np.ndarray, is_a: np.ndarray) -> None:
        keep = (v != 0).any(axis=1)
        v, is_a = v[keep], is_a[keep]
        phi = _angles(v)
        order = np.argsort(phi, kind="stable")
        self.v, is_a = v[order], is_a[order]
        s = phi[order]
        self.n = len(s)
        self.phi3 = np.concatenate([s, s + _TWO_PI, s + 2 * _TWO_PI])
        wa = np.tile(is_a, 3)
        self.cum_a = np.concatenate([[0], np.cumsum(wa)])
        self.cum_b = np.concatenate([[0], np.cumsum(~wa)])
        self.is_a = is_a

    def scores(self, b: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact scores (not flipped, flipped) of the directions ``d`` (angles ``b - 2 pi``).

        Points clearly left / right of a direction are counted from the sorted angles;
        those within ``_EXACT_TOL`` of the line are decided by the exact cross product.
        """
        nq = len(b)
        if self.n == 0:
            return np.zeros(nq, np.int64), np.zeros(nq, np.int64)
        t = _EXACT_TOL
        left = np.searchsorted(self.phi3, np.concatenate([b + t, b + np.pi + t]), "left")
        right = np.searchsorted(
            self.phi3, np.concatenate([b - t, b + np.pi - t, b + _TWO_PI - t]), "right")
        l1, l2 = left[:nq], left[nq:]
        r0, r1, r2 = right[:nq], right[nq : 2 * nq], right[2 * nq :]
        ca, cb = self.cum_a, self.cum_b
        pos_a, pos_b = ca[r1] - ca[l1], cb[r1] - cb[l1]
        neg_a, neg_b = ca[r2] - ca[l2], cb[r2] - cb[l2]
        starts, ends = np.concatenate([r0, r1]), np.concatenate([l1, l2])
        lens = ends - starts
        total = int(lens.sum())
        if total:
            q = np.repeat(np.tile(np.arange(nq), 2), lens)
            first = np.repeat(starts - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens)
            k = (first + np.arange(total)) % self.n
            cross = d[q, 0] * self.v[k, 1] - d[q, 1] * self.v[k, 0]
            a = self.is_a[k]
            pos_a += np.bincount(q, weights=(cross > 0) & a, minlength=nq).astype(np.int64)
            neg_a += np.bincount(q, weights=(cross < 0) & a, minlength=nq).astype(np.int64)
            pos_b += np.bincount(q, weights=(cross > 0) & ~a, minlength=nq).astype(np.int64)
            neg_b += np.bincount(q, weights=(cross < 0) & ~a, minlength=nq).astype(np.int64)
        return neg_a + pos_b, pos_a + neg_b


def _pivot_scores(
    P: np.ndarray, is_a: np.ndarray, c: np.ndarray, partners: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Scores (not flipped, flipped) of the lines from ``c`` to each partner point."""
    d = partners - c
    return _Sweep(P - c, is_a).scores(_angles(d) + _TWO_PI, d)


def _misclassification_bounds(
    P: np.ndarray, is_a: np.ndarray, tree: cKDTree, pivots: np.ndarray, k: int
) -> np.ndarray:
    """Lower bounds on the misclassifications of any line through each pivot.

    For each pivot, the minimum over all directions of the number of its ``k`` nearest
    points lying on the wrong side by more than ``_BOUND_TOL`` rad. A point is wrong for
    the directions of a closed arc of length ``pi - 2 tol``; the count is swept around
    the circle (sorted arc ends, cumulative +1/-1), starting from the count on the
    interval that wraps through the largest end. Coincident ends can only lower the
    swept minimum, so it stays a valid lower bound.
    """
    m = len(pivots)
    _, nb = tree.query(pivots.astype(np.float64), k=k)
    nb = nb.reshape(m, k)
    v = P[nb] - pivots[:, None, :]
    w = (v != 0).any(axis=2).astype(np.int64)
    phi = _angles(v)
    t = _BOUND_TOL
    length = np.pi - 2.0 * t
    start = np.mod(np.where(is_a[nb], phi - np.pi + t, phi + t), _TWO_PI)
    end = np.mod(start + length, _TWO_PI)
    events = np.concatenate([start, end], axis=1)
    deltas = np.concatenate([w, -w], axis=1)
    order = np.argsort(events, axis=1)
    events = np.take_along_axis(events, order, axis=1)
    sweep = np.cumsum(np.take_along_axis(deltas, order, axis=1), axis=1)
    theta0 = np.mod(0.5 * (events[:, -1:] - _TWO_PI + events[:, :1]), _TWO_PI)
    g0 = (w * (np.mod(theta0 - start, _TWO_PI) <= length)).sum(axis=1)
    return g0 + np.minimum(sweep.min(axis=1), 0)


def sblf(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    *,
    neighbours: tuple[int, ...] = (32, 256),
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
    is_a = np.r_[np.ones(len(Ai), bool), np.zeros(len(Bi), bool)]
    total = len(P)
    m = len(Ci)
    upper = np.full(m, total, dtype=np.int64)
    done = np.zeros(m, dtype=bool)
    best_score, best_key = -1, (m, m, True)

    def evaluate(i: int) -> None:
        nonlocal best_score, best_key
        partners = np.flatnonzero(~done & (upper >= best_score))
        partners = partners[partners != i]
        partners = partners[(Ci[partners] != Ci[i]).any(axis=1)]
        done[i] = True
        if not len(partners):
            return
        s0, s1 = _pivot_scores(P, is_a, Ci[i], Ci[partners])
        top = int(max(s0.max(), s1.max()))
        if top < best_score:
            return
        for o, s in ((False, s0), (True, s1)):
            for j in partners[s == top]:
                j = int(j)
                key = (min(i, j), max(i, j), o ^ (i > j))
                if top > best_score or key < best_key:
                    best_score, best_key = top, key

    tree = cKDTree(P.astype(np.float64)) if total else None
    if tree is not None:
        # seed the best score with the pivots whose neighbourhoods mix A and B most
        _, nb = tree.query(Ci.astype(np.float64), k=min(16, total))
        n_a = is_a[nb.reshape(m, -1)].sum(axis=1)
        mix = np.minimum(n_a, nb.reshape(m, -1).shape[1] - n_a)
        for i in np.argsort(-mix, kind="stable")[:4]:
            evaluate(int(i))
    for k in neighbours:
        alive = np.flatnonzero(~done & (upper >= best_score))
        if tree is None or not len(alive):
            break
        k = min(k, total)
        bound = _misclassification_bounds(P, is_a, tree, Ci[alive], k)
        upper[alive] = np.minimum(upper[alive], total - bound)
        for i in alive[np.argsort(-upper[alive], kind="stable")][:4]:
            if not done[i]:
                evaluate(int(i))
        if k == total:
            break
    alive = np.flatnonzero(~done & (upper >= best_score))
    log.debug("sblf: %d of %d pivots evaluated exactly", len(alive) + done.sum(), m)
    for i in alive[np.argsort(-upper[alive], kind="stable")]:
        if upper[i] >= best_score:
            evaluate(int(i))
    i, j, flipped = best_key
    return SBLFResult(_line(Ci, origin, q, i, j, flipped), best_score, (i, j), flipped)


def separator_line(
    A: np.ndarray, B: np.ndarray, *, max_candidates: int | None = None, random_state: int = 0
) -> Line2D:
    """The paper's separator: the average of ``SBLF(A, B, A)`` and ``SBLF(A, B, B)``.

    Both lines are oriented with ``A`` on their negative side and averaged in a frame
    centred at the centroid of ``A ∪ B`` (:func:`~rampgis.geometry.lines.average_lines`).
    With ``max_candidates``, each candidate set is a deterministic subsample of at most
    that many points of ``A`` (resp. ``B``) while all points are scored: the cost is
    linear in the number of candidates.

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
