"""Street furniture that occludes the scan: parked cars, poles, trees, pedestrians, buildings.

Each obstacle is a small union of analytic primitives (oriented boxes, vertical
cylinders, ellipsoids, convex prisms) with a vectorised ray intersection that also gives
the surface normal at the hit, so the scanner can find the first hit along millions of
rays without meshes and compute the true incidence angle of each return.
:func:`place_obstacles` puts street furniture in a street scene from a seed: cars on the
road side of the curb lines (parking lane), poles and trees on the sidewalk side,
pedestrians on the sidewalk, never on a ramp outline (it lives in
:mod:`rampgis.synth.placement`). :class:`Building` is the prism of
a building footprint; the street scene provides those itself.

Examples
--------
>>> import numpy as np
>>> pole = Pole(center_xy=(0.0, 5.0), ground_z=0.0, radius_m=0.1, height_m=6.0)
>>> o = np.array([[0.0, 0.0, 1.0]]); d = np.array([[0.0, 1.0, 0.0]])
>>> float(pole.intersect(o, d, rng=np.random.default_rng(0))[0].round(3))
4.9
"""

from __future__ import annotations

import abc
import enum
import logging
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Point, Polygon

from rampgis.synth.materials import BUILDING as BUILDING_CLASS
from rampgis.synth.materials import MATERIAL_REFLECTANCE, Material
from rampgis.synth.rays import (
    _EPS,
    _no_normals,
    ellipsoid_normal,
    random_facing_normals,
    ray_box,
    ray_ellipsoid,
    ray_vertical_cylinder,
)

__all__ = [
    "ObstacleKind",
    "OBSTACLE_CLASS",
    "OBSTACLE_MATERIAL",
    "OBSTACLE_REFLECTANCE",
    "Obstacle",
    "Car",
    "Pole",
    "Tree",
    "Pedestrian",
    "Building",
    "ray_box",
    "ray_vertical_cylinder",
    "ray_ellipsoid",
    "ellipsoid_normal",
    "random_facing_normals",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())



class ObstacleKind(enum.IntEnum):
    """What an obstacle is; the value is stored in :attr:`ScanResult.obstacle_kind`."""

    CAR = 1
    POLE = 2
    TREE = 3
    PEDESTRIAN = 4
    BUILDING = 5


#: LAS classification of the points on each obstacle kind. Trees are ASPRS 5 (high
#: vegetation), building walls ASPRS 6; cars, poles and pedestrians get codes of the
#: LAS 1.4 user range so a training set can tell them apart (64 vehicle, 65 pole, 66
#: pedestrian). The unlabeled copy written by :mod:`rampgis.synth.generate` turns 64-66
#: into 1.
OBSTACLE_CLASS: dict[ObstacleKind, int] = {
    ObstacleKind.CAR: 64,
    ObstacleKind.POLE: 65,
    ObstacleKind.TREE: 5,
    ObstacleKind.PEDESTRIAN: 66,
    ObstacleKind.BUILDING: BUILDING_CLASS,
}

#: Material code stored for obstacle points: 200 + kind, outside the ground materials,
#: except building walls, which carry the ground material table's ``WALL``.
OBSTACLE_MATERIAL: dict[ObstacleKind, int] = {
    **{k: 200 + int(k) for k in ObstacleKind},
    ObstacleKind.BUILDING: int(Material.WALL),
}

#: Nominal reflectance of each obstacle kind (painted metal and glass, galvanised
#: steel, bark and leaves, clothing, a painted stucco wall).
OBSTACLE_REFLECTANCE: dict[ObstacleKind, float] = {
    ObstacleKind.CAR: 0.30,
    ObstacleKind.POLE: 0.35,
    ObstacleKind.TREE: 0.45,
    ObstacleKind.PEDESTRIAN: 0.25,
    ObstacleKind.BUILDING: MATERIAL_REFLECTANCE[Material.WALL],
}


# --------------------------------------------------------------------------- obstacles


class Obstacle(abc.ABC):
    """Base of the obstacle types: a kind, a bounding sphere for culling, a footprint,
    and the ray intersection with its surface normal."""

    kind: ObstacleKind

    @property
    @abc.abstractmethod
    def center(self) -> np.ndarray:
        """Centre of the bounding sphere (3,)."""

    @property
    @abc.abstractmethod
    def radius(self) -> float:
        """Radius of the bounding sphere."""

    @abc.abstractmethod
    def footprint(self) -> Polygon:
        """The ground footprint (for placement and keep-out tests)."""

    @abc.abstractmethod
    def hit(
        self, origins: np.ndarray, dirs: np.ndarray, *, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Distance to the first hit of each ray (unit *dirs*), ``inf`` on a miss, and
        the unit surface normal (m, 3) there (meaningless on a miss)."""

    def intersect(
        self, origins: np.ndarray, dirs: np.ndarray, *, rng: np.random.Generator
    ) -> np.ndarray:
        """Distance to the first hit of each ray (unit *dirs*), ``inf`` on a miss."""
        return self.hit(origins, dirs, rng=rng)[0]

    def ray_windows(
        self,
        pos: np.ndarray,
        normal: np.ndarray,
        e_side: np.ndarray,
        roll: np.ndarray,
        theta0: float,
        step: float,
        n_angles: int,
        max_range_m: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Profiles that can see this obstacle and, per profile, the angle index range.

        A profile is a scan plane through *pos* with unit *normal*; its rays are at the
        in-plane angles ``theta0 + i * step`` (``i < n_angles``) from the nadir towards
        *e_side*, turned by *roll*. Returns ``(profile_index, i0, i1)``: rays
        ``i0 <= i < i1`` of those profiles may hit the obstacle. This default uses the
        bounding sphere.
        """
        c, r = self.center, self.radius
        rel = c[None, :] - pos
        dist_plane = np.einsum("ij,ij->i", rel, normal)
        reach = np.linalg.norm(rel, axis=1) - r
        near = np.flatnonzero((np.abs(dist_plane) < r) & (reach < max_range_m))
        if len(near) == 0:
            return near, near, near
        rel_n = rel[near]
        a = -rel_n[:, 2]  # along e_down
        b = np.einsum("ij,ij->i", rel_n, e_side[near])
        phi = np.arctan2(b, a) - roll[near]
        rho = np.hypot(a, b)
        slice_r = np.sqrt(np.maximum(r * r - dist_plane[near] ** 2, 0.0))
        half = np.where(
            rho > slice_r, np.arcsin(np.minimum(slice_r / np.maximum(rho, 1e-9), 1.0)), np.pi
        )
        i0 = np.clip(np.floor((phi - half - theta0) / step).astype(np.int64) - 1, 0, n_angles)
        i1 = np.clip(np.ceil((phi + half - theta0) / step).astype(np.int64) + 2, 0, n_angles)
        return near, i0, i1


@dataclass(frozen=True)
class Car(Obstacle):
    """A parked car: a body box and a narrower, shorter cabin box on top.

    ``heading_rad`` is the direction of the car's long axis; ``ground_z`` the road
    height under it.
    """

    center_xy: tuple[float, float]
    heading_rad: float
    ground_z: float
    length_m: float = 4.6
    width_m: float = 1.85
    height_m: float = 1.5
    clearance_m: float = 0.18

    kind = ObstacleKind.CAR  # type: ignore[assignment]

    @property
    def center(self) -> np.ndarray:
        return np.array([*self.center_xy, self.ground_z + 0.5 * self.height_m])

    @property
    def radius(self) -> float:
        return 0.5 * float(np.linalg.norm([self.length_m, self.width_m, self.height_m]))

    def _boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        body_h = 0.55 * self.height_m - self.clearance_m
        body_c = np.array([*self.center_xy, self.ground_z + self.clearance_m + 0.5 * body_h])
        body_half = np.array([0.5 * self.length_m, 0.5 * self.width_m, 0.5 * body_h])
        cab_h = 0.45 * self.height_m
        cab_c = np.array([*self.center_xy, self.ground_z + self.clearance_m + body_h + 0.5 * cab_h])
        cab_half = np.array([0.28 * self.length_m, 0.44 * self.width_m, 0.5 * cab_h])
        return [(body_c, body_half), (cab_c, cab_half)]

    def footprint(self) -> Polygon:
        c, s = np.cos(self.heading_rad), np.sin(self.heading_rad)
        hl, hw = 0.5 * self.length_m, 0.5 * self.width_m
        local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
        rot = np.array([[c, -s], [s, c]])
        return Polygon(local @ rot.T + np.asarray(self.center_xy))

    def hit(self, origins, dirs, *, rng):
        t = np.full(len(origins), np.inf)
        n = _no_normals(len(origins))
        for c, h in self._boxes():
            tb, nb = ray_box(origins, dirs, c, h, self.heading_rad, normals=True)
            closer = tb < t
            t = np.where(closer, tb, t)
            n[closer] = nb[closer]
        return t, n


@dataclass(frozen=True)
class Pole(Obstacle):
    """A street-light or sign pole: a thin vertical cylinder."""

    center_xy: tuple[float, float]
    ground_z: float
    radius_m: float = 0.12
    height_m: float = 7.0

    kind = ObstacleKind.POLE  # type: ignore[assignment]

    @property
    def center(self) -> np.ndarray:
        return np.array([*self.center_xy, self.ground_z + 0.5 * self.height_m])

    @property
    def radius(self) -> float:
        return float(np.hypot(self.radius_m, 0.5 * self.height_m))

    def footprint(self) -> Polygon:
        return Point(self.center_xy).buffer(self.radius_m, quad_segs=4)

    def hit(self, origins, dirs, *, rng):
        return ray_vertical_cylinder(
            origins,
            dirs,
            np.asarray(self.center_xy, dtype=float),
            self.radius_m,
            self.ground_z - 0.05,
            self.ground_z + self.height_m,
            normals=True,
        )


@dataclass(frozen=True)
class Tree(Obstacle):
    """A street tree: a trunk cylinder and a porous ellipsoidal crown.

    The crown is a volume of leaves: a ray entering it travels an exponentially
    distributed free path (mean ``crown_free_path_m``) before it hits a leaf and passes
    through when that path is longer than its chord, so the crown scatters points in
    depth and lets part of the beam reach the ground below. Leaves are randomly
    oriented (:func:`random_facing_normals`).
    """

    center_xy: tuple[float, float]
    ground_z: float
    trunk_radius_m: float = 0.15
    trunk_height_m: float = 2.6
    crown_radii_m: tuple[float, float, float] = (2.4, 2.4, 2.0)
    crown_free_path_m: float = 0.8

    kind = ObstacleKind.TREE  # type: ignore[assignment]

    @property
    def crown_center(self) -> np.ndarray:
        return np.array(
            [*self.center_xy, self.ground_z + self.trunk_height_m + 0.8 * self.crown_radii_m[2]]
        )

    @property
    def center(self) -> np.ndarray:
        top = self.crown_center[2] + self.crown_radii_m[2]
        return np.array([*self.center_xy, 0.5 * (self.ground_z + top)])

    @property
    def radius(self) -> float:
        top = self.crown_center[2] + self.crown_radii_m[2]
        return float(np.hypot(max(self.crown_radii_m[:2]), 0.5 * (top - self.ground_z)))

    def footprint(self) -> Polygon:
        return Point(self.center_xy).buffer(self.trunk_radius_m, quad_segs=4)

    def hit(self, origins, dirs, *, rng):
        t, n = ray_vertical_cylinder(
            origins,
            dirs,
            np.asarray(self.center_xy, dtype=float),
            self.trunk_radius_m,
            self.ground_z - 0.05,
            self.crown_center[2],
            normals=True,
        )
        t_in, t_out = ray_ellipsoid(
            origins, dirs, self.crown_center, np.asarray(self.crown_radii_m)
        )
        entered = np.flatnonzero(np.isfinite(t_in))
        if len(entered):
            free = rng.exponential(self.crown_free_path_m, size=len(entered))
            t_hit = t_in[entered] + free
            leaf = (t_hit <= t_out[entered]) & (t_hit < t[entered])
            rows = entered[leaf]
            t[rows] = t_hit[leaf]
            n[rows] = random_facing_normals(dirs[rows], rng)
        return t, n


@dataclass(frozen=True)
class Pedestrian(Obstacle):
    """A standing person: a body cylinder and a head sphere."""

    center_xy: tuple[float, float]
    ground_z: float
    height_m: float = 1.72
    body_radius_m: float = 0.22

    kind = ObstacleKind.PEDESTRIAN  # type: ignore[assignment]

    @property
    def center(self) -> np.ndarray:
        return np.array([*self.center_xy, self.ground_z + 0.5 * self.height_m])

    @property
    def radius(self) -> float:
        return float(np.hypot(self.body_radius_m, 0.5 * self.height_m))

    def footprint(self) -> Polygon:
        return Point(self.center_xy).buffer(self.body_radius_m, quad_segs=4)

    def hit(self, origins, dirs, *, rng):
        head_r = 0.11
        body_top = self.ground_z + self.height_m - 2.0 * head_r
        t, n = ray_vertical_cylinder(
            origins,
            dirs,
            np.asarray(self.center_xy, dtype=float),
            self.body_radius_m,
            self.ground_z,
            body_top,
            normals=True,
        )
        head_c = np.array([*self.center_xy, body_top + head_r])
        radii = np.full(3, head_r)
        t_head, _ = ray_ellipsoid(origins, dirs, head_c, radii)
        head = np.flatnonzero(t_head < t)
        t[head] = t_head[head]
        n[head] = ellipsoid_normal(origins[head] + t_head[head, None] * dirs[head], head_c, radii)
        return t, n


@dataclass(frozen=True, eq=False)
class Building(Obstacle):
    """A building: the vertical walls of a convex footprint, standing on sloped ground.

    ``polygon`` (k, 2) holds the counter-clockwise footprint vertices; the walls stand
    on the plane ``base_z(x, y) = base[0] + base[1] * x + base[2] * y`` and rise
    ``height_m`` above it. The roof is never seen from a street-level scanner below
    it and is not traced.

    >>> b = Building(np.array([[0.0, 0], [4, 0], [4, 4], [0, 4]]), (0.0, 0.0, 0.0), 6.0)
    >>> t, n = b.hit(np.array([[-3.0, 2, 1]]), np.array([[1.0, 0, 0]]), rng=None)
    >>> float(t[0]), n[0].round(6).tolist()
    (3.0, [-1.0, 0.0, 0.0])
    """

    polygon: np.ndarray
    base: tuple[float, float, float]
    height_m: float

    kind = ObstacleKind.BUILDING  # type: ignore[assignment]

    def _edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Outward unit normals (k, 2) and offsets (k,): inside is ``n . x <= c``."""
        a = np.asarray(self.polygon, dtype=float)
        b = np.roll(a, -1, axis=0)
        d = (b - a) / np.hypot(*(b - a).T)[:, None]
        n = np.column_stack([d[:, 1], -d[:, 0]]) + 0.0  # no negative zeros
        return n, np.einsum("ij,ij->i", n, a)

    def base_z(self, xy: np.ndarray) -> np.ndarray:
        """Ground height at the wall base, at xy (m, 2)."""
        return self.base[0] + self.base[1] * xy[:, 0] + self.base[2] * xy[:, 1]

    @property
    def center(self) -> np.ndarray:
        c = np.asarray(self.polygon).mean(axis=0)
        return np.array([*c, float(self.base_z(c[None, :])[0]) + 0.5 * self.height_m])

    @property
    def radius(self) -> float:
        c = np.asarray(self.polygon).mean(axis=0)
        r = float(np.hypot(*(np.asarray(self.polygon) - c).T).max())
        return float(np.hypot(r, 0.5 * self.height_m + 1.0))

    def footprint(self) -> Polygon:
        return Polygon(self.polygon)

    def hit(self, origins, dirs, *, rng):
        n, c = self._edges()
        m = len(origins)
        t_in = np.zeros(m)
        t_out = np.full(m, np.inf)
        face = np.zeros(m, np.int64)
        for k in range(len(c)):
            dn = dirs[:, 0] * n[k, 0] + dirs[:, 1] * n[k, 1]
            gap = c[k] - (origins[:, 0] * n[k, 0] + origins[:, 1] * n[k, 1])  # > 0 inside
            with np.errstate(divide="ignore", invalid="ignore"):
                tk = gap / dn
            entering = dn < -_EPS
            later = entering & (tk > t_in)
            t_in = np.where(later, tk, t_in)
            face = np.where(later, k, face)
            t_out = np.where(dn > _EPS, np.minimum(t_out, tk), t_out)
            t_out = np.where((np.abs(dn) <= _EPS) & (gap < 0), -np.inf, t_out)
        p = origins + t_in[:, None] * dirs
        z0 = self.base_z(p[:, :2])
        ok = (t_in > 0) & (t_in <= t_out) & (p[:, 2] >= z0 - 0.05) & (p[:, 2] <= z0 + self.height_m)
        normal = np.zeros((m, 3))
        normal[:, :2] = n[face]
        return np.where(ok, t_in, np.inf), normal

    def ray_windows(self, pos, normal, e_side, roll, theta0, step, n_angles, max_range_m):
        """Exact angle windows: the scan plane cuts the prism in a convex section."""
        n, c = self._edges()
        grow = 0.15  # covers the origin's advance through a revolution
        # the in-plane line pos + b * e_side against each half-plane n . x <= c + grow
        en = e_side[:, :2] @ n.T  # (p, k)
        gap = (c + grow)[None, :] - pos[:, :2] @ n.T
        with np.errstate(divide="ignore", invalid="ignore"):
            bk = gap / en
        b_lo = np.max(np.where(en < 0, bk, -np.inf), axis=1)
        b_hi = np.min(np.where(en > 0, bk, np.inf), axis=1)
        parallel_out = np.any((en == 0) & (gap < 0), axis=1)
        reach = max_range_m
        b_lo = np.maximum(b_lo, -reach)
        b_hi = np.minimum(b_hi, reach)
        near = np.flatnonzero((b_lo < b_hi) & ~parallel_out & ((b_lo > 0) | (b_hi < 0)))
        if len(near) == 0:
            return near, near, near
        zs = pos[near, 2]
        th = []
        for b in (b_lo[near], b_hi[near]):
            xy = pos[near, :2] + b[:, None] * e_side[near, :2]
            z0 = self.base_z(xy)
            for z in (z0 - 0.05, z0 + self.height_m):
                th.append(np.arctan2(b, zs - z))
        th = np.array(th)
        lo = th.min(axis=0) - roll[near]
        hi = th.max(axis=0) - roll[near]
        i0 = np.clip(np.floor((lo - theta0) / step).astype(np.int64) - 2, 0, n_angles)
        i1 = np.clip(np.ceil((hi - theta0) / step).astype(np.int64) + 3, 0, n_angles)
        return near, i0, i1
