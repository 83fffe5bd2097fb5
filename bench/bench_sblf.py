"""SBLF speed: the exact sweep (``sblf``) against the brute force and the previous version.

Point sets shaped like a flare next to the center ramp: ``A`` fills ``[-1, 0] x [0, 1]``,
``B`` fills ``[0, 1] x [0, 1]``, and the boundary between them is

* ``clean``: the line x = 0;
* ``noisy``: ``A``'s x jittered by N(0, 0.02) (some 1 % of the points cross it);
* ``rough``: a wave 0.03 sin(6 pi y) plus N(0, 0.01) jitter.

The candidate set is ``C = A`` or ``C = B``, as :func:`separator_line` uses it. Table 1:
times and speed-ups against :func:`sblf_bruteforce` where it still finishes; table 2:
larger sets against the previous implementation (the k-nearest-pruned sweep, kept
below verbatim), run in the same process. Every row checks score, pair and orientation.

Run: ``python bench/bench_sblf.py`` (``--quick``: the previous version only up to 5 000
points; at 20 000 it takes minutes).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial import cKDTree

from rampgis.geometry.sblf import (
    SBLFResult,
    _check_candidates,
    _line,
    _snap,
    sblf,
    sblf_bruteforce,
)

_TWO_PI = 2.0 * np.pi
_EXACT_TOL = 1e-9
_BOUND_TOL = 1e-7


def two_sets(n: int, boundary: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points in all, ``A`` left of a ``clean`` / ``noisy`` / ``rough`` boundary."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 1, (n // 2, 2)) + [-1.0, 0.0]
    b = rng.uniform(0, 1, (n - n // 2, 2))
    if boundary == "noisy":
        a[:, 0] += rng.normal(0, 0.02, len(a))
    elif boundary == "rough":
        a[:, 0] += 0.03 * np.sin(6 * np.pi * a[:, 1]) + rng.normal(0, 0.01, len(a))
        near = b[:, 0] < 0.1
        b[near, 0] += 0.03 * np.sin(6 * np.pi * b[near, 1])
    return a, b


def timed(fn, *args, repeat: int = 1) -> tuple[float, SBLFResult]:
    """Best wall time of ``repeat`` calls, and the result."""
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*args)
        best = min(best, time.perf_counter() - t)
    return best, out


def same(r: SBLFResult, s: SBLFResult) -> bool:
    return (r.score, r.pair, r.flipped) == (s.score, s.pair, s.flipped)


# --- the previous implementation, verbatim (private names renamed) -------------------

def _angles_prev(v: np.ndarray) -> np.ndarray:
    """Angles in [0, 2 pi] of integer vectors (float64)."""
    phi = np.arctan2(v[..., 1].astype(np.float64), v[..., 0].astype(np.float64))
    return np.where(phi < 0.0, phi + _TWO_PI, phi)


class _Sweep:
    """All points (A and B) seen from a pivot: sorted angles, tripled for wrap-around."""

    def __init__(self, v: np.ndarray, is_a: np.ndarray) -> None:
        keep = (v != 0).any(axis=1)
        v, is_a = v[keep], is_a[keep]
        phi = _angles_prev(v)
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
    return _Sweep(P - c, is_a).scores(_angles_prev(d) + _TWO_PI, d)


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
    phi = _angles_prev(v)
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


def _sblf_previous(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    *,
    neighbours: tuple[int, ...] = (32, 256),
) -> SBLFResult:
    """The pruned sweep that :func:`rampgis.geometry.sblf.sblf` replaced (verbatim).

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
    for i in alive[np.argsort(-upper[alive], kind="stable")]:
        if upper[i] >= best_score:
            evaluate(int(i))
    i, j, flipped = best_key
    return SBLFResult(_line(Ci, origin, q, i, j, flipped), best_score, (i, j), flipped)


# --- the tables ----------------------------------------------------------------------


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="run the previous version only up to 5 000 points")
    args = parser.parse_args()

    print("Table 1: fast vs brute force and the previous implementation (C = A)")
    print(f"{'points':>7} {'boundary':>8} {'fast s':>8} {'brute s':>8} {'speed-up':>9} "
          f"{'previous s':>10} {'score':>6} same")
    for n in (50, 100, 200, 400, 800):
        for boundary in ("clean", "noisy"):
            a, b = two_sets(n, boundary)
            tf, rf = timed(sblf, a, b, a, repeat=5)
            tb, rb = timed(sblf_bruteforce, a, b, a)
            tp, rp = timed(_sblf_previous, a, b, a, repeat=5)
            print(f"{n:7d} {boundary:>8} {tf:8.4f} {tb:8.3f} {tb / tf:9.1f} {tp:10.4f} "
                  f"{rf.score:6d} {same(rf, rb) and same(rf, rp)}")

    print("\nTable 2: fast vs the previous implementation")
    print(f"{'points':>7} {'boundary':>8} {'C':>2} {'fast s':>8} {'previous s':>10} "
          f"{'ratio':>7} {'score':>6} same")
    for n in (2000, 5000, 20000):
        for boundary in ("clean", "noisy", "rough"):
            a, b = two_sets(n, boundary)
            for name, c in (("A", a), ("B", b)):
                tf, rf = timed(sblf, a, b, c, repeat=3 if n <= 5000 else 1)
                if args.quick and n > 5000:
                    print(f"{n:7d} {boundary:>8} {name:>2} {tf:8.3f} {'-':>10} {'-':>7} "
                          f"{rf.score:6d} -")
                    continue
                tp, rp = timed(_sblf_previous, a, b, c)
                print(f"{n:7d} {boundary:>8} {name:>2} {tf:8.3f} {tp:10.3f} {tp / tf:7.1f} "
                      f"{rf.score:6d} {same(rf, rp)}")


if __name__ == "__main__":
    main()
