"""Planes in 3-D: the :class:`Plane` value and (robust) total-least-squares fits.

Examples
--------
>>> import numpy as np
>>> xy = np.random.default_rng(0).uniform(0, 1, (200, 2))
>>> xyz = np.c_[xy, 0.08 * xy[:, 1] + 1.0]
>>> p = fit_plane(xyz)
>>> bool(p.normal[2] > 0), round(float(p.z_at(np.array([[0.0, 1.0]]))[0]), 6)
(True, 1.08)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rampgis.errors import GeometryError

__all__ = ["Plane", "fit_plane", "fit_plane_robust", "batched_normals"]

#: A plane whose normal has a smaller z component is treated as vertical.
_MIN_NORMAL_Z = 1e-6


@dataclass(frozen=True)
class Plane:
    """A non-vertical plane ``normal . (x - point) = 0`` with ``normal[2] > 0``.

    Attributes
    ----------
    normal : (3,) float64
        Unit normal pointing up.
    point : (3,) float64
        A point of the plane (the centroid of the fitted points).
    rms_m : float
        Root-mean-square orthogonal residual of the points that defined the fit.
    """

    normal: np.ndarray
    point: np.ndarray
    rms_m: float = 0.0

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=np.float64).reshape(3)
        norm = float(np.linalg.norm(n))
        if not np.isfinite(norm) or norm == 0.0:
            raise GeometryError("a plane needs a finite non-zero normal")
        n = n / norm
        if n[2] < 0:
            n = -n
        if n[2] < _MIN_NORMAL_Z:
            raise GeometryError("the plane is vertical; a ramp surface cannot be vertical")
        object.__setattr__(self, "normal", n)
        object.__setattr__(self, "point", np.asarray(self.point, dtype=np.float64).reshape(3))
        object.__setattr__(self, "rms_m", float(self.rms_m))

    def distance(self, xyz: np.ndarray) -> np.ndarray:
        """Signed orthogonal distance of points ``(n, 3)``, positive above the plane."""
        return (np.asarray(xyz, dtype=np.float64) - self.point) @ self.normal

    def z_at(self, xy: np.ndarray) -> np.ndarray:
        """Height of the plane above points ``(n, 2)``."""
        d = np.asarray(xy, dtype=np.float64)[:, :2] - self.point[:2]
        return self.point[2] - (d @ self.normal[:2]) / self.normal[2]

    @property
    def gradient(self) -> np.ndarray:
        """``(dz/dx, dz/dy)``: the uphill direction times the slope (a fraction)."""
        return -self.normal[:2] / self.normal[2]

    @property
    def slope(self) -> float:
        """Steepest slope of the plane as a fraction (rise over run)."""
        return float(np.hypot(*self.gradient))


def _check_points(xyz: np.ndarray) -> np.ndarray:
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise GeometryError(f"a plane fit needs (n, 3) points, got shape {xyz.shape}")
    if len(xyz) < 3:
        raise GeometryError(f"a plane fit needs at least 3 points, got {len(xyz)}")
    return xyz


def _weighted_fit(xyz: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted TLS plane: centroid, unit normal, singular values."""
    w = w / w.sum()
    centroid = w @ xyz
    d = (xyz - centroid) * np.sqrt(w)[:, None]
    _, s, vt = np.linalg.svd(d, full_matrices=False)
    return centroid, vt[2], s


def fit_plane(xyz: np.ndarray) -> Plane:
    """Total-least-squares plane through points ``(n, 3)`` (SVD of the centred points).

    Raises
    ------
    GeometryError
        Fewer than 3 points, (nearly) collinear points, or a vertical plane.
    """
    xyz = _check_points(xyz)
    centroid, normal, s = _weighted_fit(xyz, np.ones(len(xyz)))
    if s[1] <= 1e-9 * max(s[0], 1e-300):
        raise GeometryError(f"the {len(xyz)} points are collinear; no plane is defined")
    plane = Plane(normal=normal, point=centroid)
    rms = float(np.sqrt(np.mean(plane.distance(xyz) ** 2)))
    return Plane(normal=plane.normal, point=centroid, rms_m=rms)


def fit_plane_robust(xyz: np.ndarray, *, iterations: int = 5, c: float = 4.685) -> Plane:
    """TLS plane with Tukey-biweight reweighting (iteratively reweighted SVD).

    Residuals are scaled by 1.4826 x their median absolute value; points beyond ``c``
    scales get zero weight. ``rms_m`` is the RMS residual of the points kept.

    Raises
    ------
    GeometryError
        As :func:`fit_plane`.
    """
    plane = fit_plane(xyz)
    xyz = np.asarray(xyz, dtype=np.float64)
    for _ in range(iterations):
        r = plane.distance(xyz)
        scale = 1.4826 * float(np.median(np.abs(r)))
        if scale <= 1e-12:
            break
        u = r / (c * scale)
        w = np.where(np.abs(u) < 1.0, (1.0 - u**2) ** 2, 0.0)
        if np.count_nonzero(w) < 3:
            break
        centroid, normal, s = _weighted_fit(xyz, w)
        if s[1] <= 1e-9 * max(s[0], 1e-300):
            break
        plane = Plane(normal=normal, point=centroid)
    r = plane.distance(xyz)
    scale = 1.4826 * float(np.median(np.abs(r)))
    kept = np.abs(r) <= max(c * scale, 1e-12)
    rms = float(np.sqrt(np.mean(r[kept] ** 2))) if kept.any() else float(np.sqrt(np.mean(r**2)))
    return Plane(normal=plane.normal, point=plane.point, rms_m=rms)


def batched_normals(
    xyz: np.ndarray, neighbours: np.ndarray, valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals of local planes, one per row of a neighbour table.

    Parameters
    ----------
    xyz : (n, 3)
        All points.
    neighbours : (m, k) int
        Indices into ``xyz``; entries where ``valid`` is False are ignored.
    valid : (m, k) bool
        Which neighbour entries take part in each fit.

    Returns
    -------
    normals : (m, 3)
        Eigenvector of the smallest eigenvalue of each weighted 3x3 covariance
        (``NaN`` rows where fewer than 3 neighbours are valid).
    counts : (m,) int
        Number of valid neighbours per row.
    """
    w = valid.astype(np.float64)
    counts = valid.sum(axis=1)
    nb = xyz[np.where(valid, neighbours, 0)]
    safe = np.maximum(counts, 1)[:, None]
    mean = np.einsum("mk,mkd->md", w, nb) / safe
    d = (nb - mean[:, None, :]) * w[:, :, None]
    cov = np.einsum("mki,mkj->mij", d, d)
    _, vecs = np.linalg.eigh(cov)
    normals = vecs[:, :, 0]
    normals[counts < 3] = np.nan
    return normals, counts
