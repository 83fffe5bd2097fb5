"""Street furniture that occludes the scan: parked cars, poles, trees, pedestrians, buildings.

Each obstacle is a small union of analytic primitives (oriented boxes, vertical
cylinders, ellipsoids, convex prisms) with a vectorised ray intersection that also gives
the surface normal at the hit, so the scanner can find the first hit along millions of
rays without meshes and compute the true incidence angle of each return.
:func:`place_obstacles` puts street furniture in a street scene from a seed: cars on the
road side of the curb lines (parking lane), poles and trees on the sidewalk side,
pedestrians on the sidewalk, never on a ramp outline. :class:`Building` is the prism of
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
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from rampgis.synth.materials import BUILDING as BUILDING_CLASS
from rampgis.synth.materials import MATERIAL_REFLECTANCE, Material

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
    "ObstacleLayout",
    "place_obstacles",
    "ray_box",
    "ray_vertical_cylinder",
    "ray_ellipsoid",
    "ellipsoid_normal",
    "random_facing_normals",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_EPS = 1e-12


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


# --------------------------------------------------------------------------- primitives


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


# --------------------------------------------------------------------------- placement


@dataclass(frozen=True)
class ObstacleLayout:
    """How densely obstacles are placed (all lengths in metres).

    Attributes
    ----------
    car_occupancy : float
        Probability that a parking slot along a curb holds a car.
    car_offset_m : float
        Distance from the curb line to a parked car's long axis (road side).
    pole_spacing_m, tree_spacing_m : float
        Mean spacing along a curb line (gaps are jittered by +-30 %).
    pole_offset_m, tree_offset_m : float
        Distance from the curb line into the sidewalk.
    pedestrians_per_100m : float
        Mean number of pedestrians per 100 m of curb line.
    ramp_clearance_m : float
        Nothing stands closer than this to a ramp outline.
    lane_clearance_m : float
        Cars keep at least this distance from every driving trajectory (keeps them out
        of the travel lanes and intersections).
    """

    car_occupancy: float = 0.6
    car_offset_m: float = 1.2
    pole_spacing_m: float = 28.0
    pole_offset_m: float = 0.45
    tree_spacing_m: float = 12.0
    tree_offset_m: float = 1.0
    pedestrians_per_100m: float = 4.0
    ramp_clearance_m: float = 1.0
    lane_clearance_m: float = 2.5
    curb_check_m: float = 0.3


@dataclass
class _CurbFrame:
    line: LineString
    road_sign: float  # +1: road on the left normal, -1: road on the right normal
    length: float = field(init=False)

    def __post_init__(self) -> None:
        self.length = float(self.line.length)

    def station(self, s: np.ndarray, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points at arc length *s* shifted *offset* towards the road (negative: sidewalk)
        and the unit tangents there."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        p0 = shapely.get_coordinates(self.line.interpolate(np.maximum(s - 0.05, 0.0)))
        p1 = shapely.get_coordinates(self.line.interpolate(np.minimum(s + 0.05, self.length)))
        tan = p1 - p0
        tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), _EPS)
        left = np.column_stack([-tan[:, 1], tan[:, 0]])
        base = shapely.get_coordinates(self.line.interpolate(s))
        return base + (self.road_sign * np.asarray(offset))[:, None] * left, tan


def _curb_frames(scene) -> list[_CurbFrame]:
    """Each curb line with the side its road lies on (towards the nearest trajectory)."""
    trajectories = [LineString(t) for t in scene.trajectories if len(t) >= 2]
    frames = []
    for cl in scene.curb_lines:
        cl = np.asarray(cl, dtype=float)
        if len(cl) < 2:
            continue
        line = LineString(cl)
        mid = np.asarray(line.interpolate(0.5, normalized=True).coords[0])
        nearest = min(trajectories, key=lambda t: t.distance(Point(mid)))
        target = np.asarray(nearest.interpolate(nearest.project(Point(mid))).coords[0])
        frame = _CurbFrame(line, 1.0)
        _, tan = frame.station(np.array([0.5 * frame.length]), np.zeros(1))
        left = np.array([-tan[0, 1], tan[0, 0]])
        frame.road_sign = 1.0 if float(np.dot(target - mid, left)) >= 0 else -1.0
        frames.append(frame)
    return frames


def _ramp_keepout(scene, clearance_m: float):
    """Union of the buffered ramp outlines (shapely geometry) or ``None``."""
    from rampgis.synth.truth import ramp_truth  # the scene model, imported when used

    polys = []
    for design in scene.ramps:
        truth = ramp_truth(design)
        outline = np.asarray(truth.outline_xy, dtype=float)
        polys.append(Polygon(outline).buffer(clearance_m))
    return shapely.union_all(polys) if polys else None


def _gaps(rng: np.random.Generator, length: float, spacing: float, start: float) -> np.ndarray:
    """Stations ``start, start + g1, ...`` below *length* with jittered gaps."""
    n = int(length / spacing) + 2
    steps = spacing * rng.uniform(0.7, 1.3, size=n)
    s = start + np.concatenate([[0.0], np.cumsum(steps)])
    return s[s < length]


def place_obstacles(
    scene,
    rng: np.random.Generator,
    layout: ObstacleLayout | None = None,
) -> list[Obstacle]:
    """Seeded street furniture for *scene*.

    Cars fill parking slots on the road side of each curb line, poles and trees stand
    on the sidewalk side, pedestrians walk on the sidewalk. Nothing is placed within
    ``layout.ramp_clearance_m`` of a ramp outline (``ramp_truth(design).outline_xy``),
    outside ``scene.bounds_m``, or (for the sidewalk objects) where the ground is not
    raised above the road, so an obstacle never sits in a curb cut.

    Parameters
    ----------
    scene
        A street scene (``curb_lines``, ``trajectories``, ``ramps``, ``bounds_m``,
        ``height_m``).
    rng
        The only source of randomness.
    layout
        Densities and offsets; the defaults give a typical urban block.

    Returns
    -------
    list of Obstacle
    """
    lay = layout or ObstacleLayout()
    keepout = _ramp_keepout(scene, lay.ramp_clearance_m)
    xmin, ymin, xmax, ymax = scene.bounds_m
    area = shapely.box(xmin, ymin, xmax, ymax)
    lanes = shapely.union_all(
        [LineString(t).buffer(lay.lane_clearance_m) for t in scene.trajectories if len(t) >= 2]
    )
    out: list[Obstacle] = []

    def free(geom) -> bool:
        return area.contains(geom) and (keepout is None or not keepout.intersects(geom))

    def raised(xy: np.ndarray, frame: _CurbFrame, s: float) -> bool:
        road_xy, _ = frame.station(np.array([s]), np.array([lay.curb_check_m]))
        z = scene.height_m(np.vstack([xy[None, :], road_xy]))
        return bool(z[0] > z[1] + 0.05)

    for frame in _curb_frames(scene):
        # parked cars: slots of car length + gap
        s = rng.uniform(0.0, 3.0)
        while s < frame.length - 2.5:
            length = rng.uniform(4.2, 5.0)
            sc = s + 0.5 * length
            if rng.random() < lay.car_occupancy:
                xy, tan = frame.station(np.array([sc]), np.array([lay.car_offset_m]))
                z = float(scene.height_m(xy)[0])
                car = Car(
                    center_xy=(float(xy[0, 0]), float(xy[0, 1])),
                    heading_rad=float(np.arctan2(tan[0, 1], tan[0, 0])),
                    ground_z=z,
                    length_m=length,
                    width_m=rng.uniform(1.75, 1.95),
                    height_m=rng.uniform(1.4, 1.8),
                )
                fp = car.footprint()
                if free(fp) and not lanes.intersects(fp):
                    out.append(car)
            s += length + rng.uniform(0.8, 2.5)

        sidewalk_items = [
            (
                _gaps(rng, frame.length, lay.pole_spacing_m, rng.uniform(2, lay.pole_spacing_m)),
                lay.pole_offset_m,
                "pole",
            ),
            (
                _gaps(rng, frame.length, lay.tree_spacing_m, rng.uniform(2, lay.tree_spacing_m)),
                lay.tree_offset_m,
                "tree",
            ),
        ]
        n_ped = rng.poisson(lay.pedestrians_per_100m * frame.length / 100.0)
        sidewalk_items.append((np.sort(rng.uniform(0, frame.length, n_ped)), None, "pedestrian"))
        for stations, offset, what in sidewalk_items:
            if len(stations) == 0:
                continue
            offs = (
                np.full(len(stations), offset)
                if offset is not None
                else rng.uniform(1.5, 3.0, len(stations))
            )
            pts, _ = frame.station(stations, -offs)
            zs = scene.height_m(pts)
            for xy, z, st in zip(pts, zs, stations, strict=True):
                xy_t = (float(xy[0]), float(xy[1]))
                if what == "pole":
                    obj: Obstacle = Pole(xy_t, float(z), height_m=rng.uniform(5.5, 9.0))
                elif what == "tree":
                    r = rng.uniform(1.8, 3.0)
                    obj = Tree(
                        xy_t,
                        float(z),
                        trunk_height_m=rng.uniform(2.3, 3.2),
                        crown_radii_m=(r, r * rng.uniform(0.85, 1.15), r * rng.uniform(0.7, 1.0)),
                    )
                else:
                    obj = Pedestrian(xy_t, float(z), height_m=rng.uniform(1.55, 1.90))
                fp = obj.footprint().buffer(0.2 if what == "pedestrian" else 0.0)
                if free(fp) and raised(xy, frame, float(st)) and not _overlaps(fp, out):
                    out.append(obj)
    log.debug("placed %d obstacles", len(out))
    return out


def _overlaps(fp: Polygon, placed: Sequence[Obstacle]) -> bool:
    return any(fp.intersects(o.footprint()) for o in placed)
