"""Vectorised ray intersections with analytic primitives and their surface normals.

Oriented boxes, vertical cylinders and ellipsoids: each function takes ray origins and
unit directions ``(m, 3)`` and returns the entry distance (``inf`` for a miss), with
the normal at the hit where asked, so the scanner can intersect millions of rays with
street furniture without meshes.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ray_box",
    "ray_vertical_cylinder",
    "ray_ellipsoid",
    "ellipsoid_normal",
    "random_facing_normals",
]

_EPS = 1e-12


def _no_normals(m: int) -> np.ndarray:
    n = np.zeros((m, 3))
    n[:, 2] = 1.0
    return n


def ray_box(
    origins: np.ndarray,
    dirs: np.ndarray,
    center: np.ndarray,
    half_size: np.ndarray,
    yaw_rad: float,
    *,
    normals: bool = False,
):
    """Entry distance of rays into a box rotated by *yaw_rad* about z (slab method).

    Parameters
    ----------
    origins, dirs : (m, 3) float
        Ray origins and unit directions.
    center, half_size : (3,) float
        Box centre and half extents along its own axes.
    yaw_rad : float
        Rotation of the box's first axis from +x, counter-clockwise.
    normals : bool
        Also return the outward unit normal (m, 3) of the face hit.

    Returns
    -------
    (m,) float
        Distance to the first intersection, ``inf`` where the ray misses (or starts
        inside); with *normals*, the tuple ``(t, normal)``.

    >>> t = ray_box(np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.array([5.0, 0, 0]),
    ...             np.array([1.0, 1, 1]), 0.0)
    >>> float(t[0])
    4.0
    >>> ray_box(np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.array([5.0, 0, 0]),
    ...         np.array([1.0, 1, 1]), 0.0, normals=True)[1].tolist()
    [[-1.0, 0.0, 0.0]]
    """
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    # world -> box frame: a rotation about z by -yaw
    ox = (origins[:, 0] - center[0]) * c + (origins[:, 1] - center[1]) * s
    oy = -(origins[:, 0] - center[0]) * s + (origins[:, 1] - center[1]) * c
    oz = origins[:, 2] - center[2]
    dx = dirs[:, 0] * c + dirs[:, 1] * s
    dy = -dirs[:, 0] * s + dirs[:, 1] * c
    dz = dirs[:, 2]
    t_near = np.full(len(origins), -np.inf)
    t_far = np.full(len(origins), np.inf)
    axis = np.zeros(len(origins), np.int8)
    for k, (o, d, h) in enumerate(((ox, dx, half_size[0]), (oy, dy, half_size[1]),
                                   (oz, dz, half_size[2]))):
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / np.where(np.abs(d) < _EPS, _EPS, d)
        t1 = (-h - o) * inv
        t2 = (h - o) * inv
        lo = np.minimum(t1, t2)
        if normals:
            axis[lo > t_near] = k
        np.maximum(t_near, lo, out=t_near)
        np.minimum(t_far, np.maximum(t1, t2), out=t_far)
    hit = (t_near <= t_far) & (t_near > 0.0)
    t = np.where(hit, t_near, np.inf)
    if not normals:
        return t
    nb = np.zeros((len(origins), 3))
    rows = np.arange(len(origins))
    d_axis = np.stack([dx, dy, dz], axis=1)[rows, axis]
    nb[rows, axis] = -np.sign(d_axis)
    n = np.empty_like(nb)
    n[:, 0] = nb[:, 0] * c - nb[:, 1] * s  # back to the world frame
    n[:, 1] = nb[:, 0] * s + nb[:, 1] * c
    n[:, 2] = nb[:, 2]
    return t, n


def ray_vertical_cylinder(
    origins: np.ndarray,
    dirs: np.ndarray,
    center_xy: np.ndarray,
    radius_m: float,
    z0: float,
    z1: float,
    *,
    normals: bool = False,
):
    """Entry distance of rays into a vertical cylinder ``z0 <= z <= z1`` (side or cap).

    With *normals*, returns ``(t, normal)``: the radial normal on the side, +-z on a cap.

    >>> t = ray_vertical_cylinder(np.array([[0.0, 0, 1]]), np.array([[1.0, 0, 0]]),
    ...                           np.array([3.0, 0.0]), 0.5, 0.0, 2.0)
    >>> float(t[0])
    2.5
    """
    ox = origins[:, 0] - center_xy[0]
    oy = origins[:, 1] - center_xy[1]
    dx, dy, dz = dirs[:, 0], dirs[:, 1], dirs[:, 2]
    a = dx * dx + dy * dy
    b = ox * dx + oy * dy
    cc = ox * ox + oy * oy - radius_m * radius_m
    disc = b * b - a * cc
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        t_side = np.where((disc >= 0) & (a > _EPS), (-b - sq) / a, np.inf)
    finite = np.isfinite(t_side)
    z_side = origins[:, 2] + np.where(finite, t_side, 0.0) * dz
    t_side = np.where(finite & (t_side > 0) & (z_side >= z0) & (z_side <= z1), t_side, np.inf)
    # caps (the top matters for rays from above, e.g. a tall sensor over a short bollard)
    t_cap = np.full(len(origins), np.inf)
    cap_z = np.zeros(len(origins))
    for zc, up in ((z0, -1.0), (z1, 1.0)):
        with np.errstate(divide="ignore", invalid="ignore"):
            tc = (zc - origins[:, 2]) / np.where(np.abs(dz) < _EPS, _EPS, dz)
        px = ox + tc * dx
        py = oy + tc * dy
        ok = (tc > 0) & (px * px + py * py <= radius_m * radius_m) & (tc < t_cap)
        t_cap = np.where(ok, tc, t_cap)
        cap_z = np.where(ok, up, cap_z)
    t = np.minimum(t_side, t_cap)
    if not normals:
        return t
    side = t_side <= t_cap
    ts = np.where(np.isfinite(t), t, 0.0)
    n = np.zeros((len(origins), 3))
    n[:, 0] = np.where(side, (ox + ts * dx) / radius_m, 0.0)
    n[:, 1] = np.where(side, (oy + ts * dy) / radius_m, 0.0)
    n[:, 2] = np.where(side, 0.0, cap_z)
    return t, n


def ray_ellipsoid(
    origins: np.ndarray,
    dirs: np.ndarray,
    center: np.ndarray,
    radii: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit distances of rays through an axis-aligned ellipsoid.

    Returns ``(t_in, t_out)``, both ``inf`` where the ray misses.

    >>> t_in, t_out = ray_ellipsoid(np.zeros((1, 3)), np.array([[0.0, 1, 0]]),
    ...                             np.array([0.0, 10, 0]), np.array([1.0, 2, 1]))
    >>> float(t_in[0]), float(t_out[0])
    (8.0, 12.0)
    """
    o = (origins - center) / radii
    d = dirs / radii
    a = np.einsum("ij,ij->i", d, d)
    b = np.einsum("ij,ij->i", o, d)
    c = np.einsum("ij,ij->i", o, o) - 1.0
    disc = b * b - a * c
    sq = np.sqrt(np.maximum(disc, 0.0))
    t_in = (-b - sq) / a
    t_out = (-b + sq) / a
    hit = (disc >= 0) & (t_out > 0)
    t_in = np.where(hit, np.maximum(t_in, 0.0), np.inf)
    t_out = np.where(hit, t_out, np.inf)
    return t_in, t_out


def ellipsoid_normal(points: np.ndarray, center: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Outward unit normals (m, 3) of an axis-aligned ellipsoid at points on it.

    >>> ellipsoid_normal(np.array([[0.0, 2.0, 0.0]]), np.zeros(3), np.array([1.0, 2, 1]))
    array([[0., 1., 0.]])
    """
    g = (points - center) / (radii * radii)
    return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), _EPS)


def random_facing_normals(dirs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Unit normals of randomly oriented facets (leaves) hit by rays *dirs* (m, 3).

    The cosine between each normal and the reversed ray is uniform on [0, 1], as for
    an isotropic distribution of facet orientations seen from one side.
    """
    m = len(dirs)
    cos = rng.uniform(0.0, 1.0, m)
    perp = np.column_stack([-dirs[:, 1], dirs[:, 0], np.zeros(m)])
    norm = np.linalg.norm(perp, axis=1, keepdims=True)
    vertical = norm[:, 0] < 1e-9
    perp[vertical] = (1.0, 0.0, 0.0)
    norm[vertical] = 1.0
    perp /= norm
    return -cos[:, None] * dirs + np.sqrt(1.0 - cos * cos)[:, None] * perp
