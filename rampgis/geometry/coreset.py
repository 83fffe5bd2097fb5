"""Step (A) of the refinement: the interior coreset of a component by one-class SVM.

The SVM (RBF kernel, ``gamma = 1 / (3 sigma^2)`` with ``sigma^2`` the variance of the
centred coordinates, the paper's default heuristic) is fitted on at most
``max_points`` points drawn without replacement with a seeded generator, then its
decision function is evaluated on every point of the component (vectorised here in
chunks: it is linear in the number of points, while fitting is quadratic).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> xyz = np.c_[rng.uniform(0, 1.2, (800, 2)), np.zeros(800)]
>>> core = ocsvm_coreset(xyz)
>>> bool(0.2 < core.mean() < 0.4)     # nu = 0.7 keeps about 30 %
True
"""

from __future__ import annotations

import numpy as np
from sklearn.svm import OneClassSVM

from rampgis.errors import GeometryError

__all__ = ["ocsvm_coreset", "rbf_gamma"]


def rbf_gamma(xyz: np.ndarray) -> float:
    """``1 / (n_features * var)`` of the centred coordinates (scikit-learn's ``"scale"``)."""
    xyz = np.asarray(xyz, dtype=np.float64)
    var = float((xyz - xyz.mean(axis=0)).var())
    if var <= 0.0:
        raise GeometryError("all points coincide; no coreset can be extracted")
    return 1.0 / (xyz.shape[1] * var)


def _decision(model: OneClassSVM, x: np.ndarray, gamma: float, chunk: int = 20000) -> np.ndarray:
    """``sum_i alpha_i K(sv_i, x) - rho`` without libsvm's per-point overhead.

    Evaluated in float32 (the points are centred metres; the kernel values only
    decide the sign of a sum of order 1).
    """
    sv = model.support_vectors_.astype(np.float32)
    alpha = model.dual_coef_.ravel().astype(np.float32)
    sv2 = (sv**2).sum(axis=1)
    x = x.astype(np.float32)
    g = np.float32(gamma)
    out = np.empty(len(x))
    for s in range(0, len(x), chunk):
        xc = x[s : s + chunk]
        d2 = (xc**2).sum(axis=1)[:, None] + sv2[None, :] - 2.0 * (xc @ sv.T)
        np.maximum(d2, 0.0, out=d2)
        d2 *= -g
        out[s : s + chunk] = np.exp(d2, out=d2) @ alpha
    return out + float(model.intercept_[0])


def ocsvm_coreset(
    xyz: np.ndarray,
    *,
    nu: float = 0.7,
    max_points: int = 1000,
    random_state: int = 0,
) -> np.ndarray:
    """Boolean mask of the interior (inlier) points of one component.

    Parameters
    ----------
    xyz : (n, 3) array
        Points of one component (metres).
    nu : float
        OCSVM slack: an upper bound on the fraction of points left out.
    max_points : int
        Largest fitting sample.
    random_state : int
        Seed of the sample.

    Raises
    ------
    GeometryError
        Fewer than 3 points or all points identical.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    if len(xyz) < 3:
        raise GeometryError(f"a coreset needs at least 3 points, got {len(xyz)}")
    x = xyz - xyz.mean(axis=0)
    gamma = rbf_gamma(x)
    if len(x) > max_points:
        pick = np.random.default_rng(random_state).choice(len(x), max_points, replace=False)
        sample = x[np.sort(pick)]
    else:
        sample = x
    model = OneClassSVM(kernel="rbf", nu=nu, gamma=gamma).fit(sample)
    return _decision(model, x, gamma) >= 0.0
