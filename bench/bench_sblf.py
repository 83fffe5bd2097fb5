"""SBLF speed: the exact sweep (`sblf`) against the brute force (`sblf_bruteforce`).

Two noisy half-squares A | B (the shape of a flare next to the center ramp) with the
candidate set C = A. Prints time and speed-up where the brute force still finishes, and
the fast time alone at larger sizes. Run: ``python bench/bench_sblf.py``.
"""

from __future__ import annotations

import time

import numpy as np

from rampgis.geometry.sblf import sblf, sblf_bruteforce


def two_sets(n: int, seed: int = 0, noise: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points in all: A left of x = 0 and B right of it, with boundary noise."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 1, (n // 2, 2)) + [-1.0, 0.0]
    b = rng.uniform(0, 1, (n - n // 2, 2))
    a[:, 0] += rng.normal(0, noise, len(a))
    return a, b


def timed(fn, *args, repeat: int = 1) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*args)
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    print(f"{'points':>7} {'fast s':>8} {'brute s':>8} {'speed-up':>8} {'score':>7} same")
    for n in (50, 100, 200, 400, 800):
        a, b = two_sets(n)
        tf, rf = timed(sblf, a, b, a, repeat=3)
        tb, rb = timed(sblf_bruteforce, a, b, a)
        same = rf.score == rb.score and rf.pair == rb.pair and rf.flipped == rb.flipped
        print(f"{n:7d} {tf:8.4f} {tb:8.3f} {tb / tf:8.1f} {rf.score:7d} {same}")
    for n in (5000, 20000):
        a, b = two_sets(n)
        tf, rf = timed(sblf, a, b, a)
        print(f"{n:7d} {tf:8.3f} {'-':>8} {'-':>8} {rf.score:7d}")


if __name__ == "__main__":
    main()
