"""A vectorised isolation forest (Liu, Ting & Zhou 2008) for step (F) of the refinement.

All trees are grown together, level by level, as complete binary trees stored in
arrays; scoring walks every point down every tree at once. This is the algorithm of
scikit-learn's ``IsolationForest`` (sub-samples of ``min(256, n)`` points, height limit
``ceil(log2(sample))``, a random non-constant feature and a uniform split per node,
the ``c(n)`` path-length correction at the leaves) without its per-tree Python
overhead, which dominates for the few-thousand-point components of a ramp (about
0.15 s per forest of 100 trees there, 10-20 ms here).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> x = np.r_[rng.normal(0, 1, (500, 3)), [[8.0, 8.0, 8.0]]]
>>> s = isolation_scores(x, random_state=0)
>>> int(np.argmax(s))
500
>>> int(isolation_outliers(x, contamination=0.01).sum())
5
"""

from __future__ import annotations

import numpy as np

__all__ = ["isolation_scores", "isolation_outliers", "average_path_length"]


def average_path_length(n: np.ndarray) -> np.ndarray:
    """``c(n)``: mean path length of an unsuccessful BST search among ``n`` points."""
    n = np.asarray(n, dtype=np.float64)
    out = np.zeros_like(n)
    out[n == 2] = 1.0
    big = n > 2
    out[big] = 2.0 * (np.log(n[big] - 1.0) + np.euler_gamma) - 2.0 * (n[big] - 1.0) / n[big]
    return out


def isolation_scores(
    x: np.ndarray, *, n_trees: int = 100, max_samples: int = 256, random_state: int = 0
) -> np.ndarray:
    """Anomaly scores ``s = 2 ** (-E[h(x)] / c(psi))`` in (0, 1]; larger is more anomalous.

    The forest is grown on ``x`` and evaluated on ``x``.
    """
    x = np.asarray(x, dtype=np.float64)
    n, dims = x.shape
    if n < 2:
        return np.full(n, 0.5)
    rng = np.random.default_rng(random_state)
    psi = min(max_samples, n)
    height = int(np.ceil(np.log2(max(psi, 2))))
    n_nodes = 2 ** (height + 1) - 1
    samples = np.argsort(rng.random((n_trees, n)), axis=1)[:, :psi]
    feature = np.full((n_trees, n_nodes), -1, dtype=np.int64)
    threshold = np.zeros((n_trees, n_nodes))
    size = np.zeros((n_trees, n_nodes), dtype=np.int64)
    node = np.zeros((n_trees, psi), dtype=np.int64)
    tree_row = np.repeat(np.arange(n_trees), psi)
    pts = x[samples.ravel()]
    for depth in range(height):
        flat = tree_row * n_nodes + node.ravel()
        np.add.at(size.ravel(), flat, 1)
        lo = np.full((n_trees * n_nodes, dims), np.inf)
        hi = np.full((n_trees * n_nodes, dims), -np.inf)
        np.minimum.at(lo, flat, pts)
        np.maximum.at(hi, flat, pts)
        first, last = 2**depth - 1, 2 ** (depth + 1) - 1
        idx = (np.arange(n_trees)[:, None] * n_nodes + np.arange(first, last)[None, :]).ravel()
        lo_d, hi_d = lo[idx], hi[idx]
        varying = (hi_d > lo_d) & (size.ravel()[idx] > 1)[:, None]
        keys = np.where(varying, rng.random(varying.shape), -1.0)
        f = np.argmax(keys, axis=1)
        split = varying.any(axis=1)
        rows = np.arange(len(idx))
        span = np.where(split, hi_d[rows, f] - lo_d[rows, f], 0.0)
        thr = np.where(split, lo_d[rows, f], 0.0) + rng.random(len(idx)) * span
        feature.ravel()[idx] = np.where(split, f, -1)
        threshold.ravel()[idx] = thr
        f_s = feature.ravel()[flat]
        go = f_s >= 0
        right = pts[np.arange(len(flat)), np.maximum(f_s, 0)] > threshold.ravel()[flat]
        new = np.where(go, 2 * node.ravel() + 1 + right, node.ravel())
        node = new.reshape(n_trees, psi)
    flat = tree_row * n_nodes + node.ravel()
    leaf_level = node.ravel() >= 2**height - 1
    np.add.at(size.ravel(), flat[leaf_level], 1)

    feat_f, thr_f, size_f = feature.ravel(), threshold.ravel(), size.ravel()
    base = (np.arange(n_trees) * n_nodes)[:, None]
    xt = np.ascontiguousarray(x.T).ravel()
    pid = np.arange(n)[None, :]
    cur = np.zeros((n_trees, n), dtype=np.int64)
    depth_of = np.zeros((n_trees, n))
    for _ in range(height):
        g = cur + base
        f = feat_f.take(g)
        go = f >= 0
        right = xt.take(np.maximum(f, 0) * n + pid) > thr_f.take(g)
        cur = np.where(go, 2 * cur + 1 + right, cur)
        depth_of += go
    path = depth_of + average_path_length(size_f.take(cur + base))
    return 2.0 ** (-path.mean(axis=0) / average_path_length(np.array([psi]))[0])


def isolation_outliers(
    x: np.ndarray,
    *,
    contamination: float = 0.02,
    n_trees: int = 100,
    random_state: int = 0,
) -> np.ndarray:
    """Mask of the ``contamination`` fraction of points with the highest anomaly score.

    As scikit-learn: a point is an outlier when its score exceeds the
    ``1 - contamination`` quantile of the scores.
    """
    s = isolation_scores(x, n_trees=n_trees, random_state=random_state)
    if len(s) == 0 or contamination <= 0.0:
        return np.zeros(len(s), dtype=bool)
    return s > np.quantile(s, 1.0 - contamination)
