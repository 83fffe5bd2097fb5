"""Street furniture that occludes the scan: parked cars, poles, trees, pedestrians.

Each obstacle is a small union of analytic primitives (oriented boxes, vertical
cylinders, ellipsoids) with a vectorised ray intersection, so the scanner can find the
first hit along millions of rays without meshes. :func:`place_obstacles` puts them in a
street scene from a seed: cars on the road side of the curb lines (parking lane), poles
and trees on the sidewalk side, pedestrians on the sidewalk, never on a ramp outline.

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
    "ObstacleLayout",
    "place_obstacles",
    "ray_box",
    "ray_vertical_cylinder",
    "ray_ellipsoid",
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


#: LAS classification of the points on each obstacle kind. Trees are ASPRS 5 (high
#: vegetation); cars, poles and pedestrians get codes of the LAS 1.4 user range so a
#: training set can tell them apart (64 vehicle, 65 pole, 66 pedestrian). The
#: unlabeled copy written by :mod:`rampgis.synth.generate` turns 64-66 into 1.
OBSTACLE_CLASS: dict[ObstacleKind, int] = {
    ObstacleKind.CAR: 64,
    ObstacleKind.POLE: 65,
    ObstacleKind.TREE: 5,
    ObstacleKind.PEDESTRIAN: 66,
}

#: Material code stored for obstacle points (200 + kind, outside the ground materials).
OBSTACLE_MATERIAL: dict[ObstacleKind, int] = {k: 200 + int(k) for k in ObstacleKind}

#: Nominal reflectance of each obstacle kind (painted metal and glass, galvanised
#: steel, bark and leaves, clothing).
OBSTACLE_REFLECTANCE: dict[ObstacleKind, float] = {
    ObstacleKind.CAR: 0.30,
    ObstacleKind.POLE: 0.35,
    ObstacleKind.TREE: 0.45,
    ObstacleKind.PEDESTRIAN: 0.25,
}


# --------------------------------------------------------------------------- primitives


def ray_box(
    origins: np.ndarray,
    dirs: np.ndarray,
    center: np.ndarray,
    half_size: np.ndarray,
    yaw_rad: float,
) -> np.ndarray:
    """Entry distance of rays into a box rotated by *yaw_rad* about z (slab method).

    Parameters
    ----------
    origins, dirs : (m, 3) float
        Ray origins and unit directions.
    center, half_size : (3,) float
        Box centre and half extents along its own axes.
    yaw_rad : float
        Rotation of the box's first axis from +x, counter-clockwise.

    Returns
    -------
    (m,) float
        Distance to the first intersection, ``inf`` where the ray misses (or starts inside).

    >>> t = ray_box(np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.array([5.0, 0, 0]),
    ...             np.array([1.0, 1, 1]), 0.0)
    >>> float(t[0])
    4.0
    """
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # world -> box frame
    o = (origins - center) @ rot.T
    d = dirs @ rot.T
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(d) < _EPS, _EPS, d)
        t1 = (-half_size - o) * inv
        t2 = (half_size - o) * inv
    t_near = np.minimum(t1, t2).max(axis=1)
    t_far = np.maximum(t1, t2).min(axis=1)
    hit = (t_near <= t_far) & (t_near > 0.0)
    return np.where(hit, t_near, np.inf)


def ray_vertical_cylinder(
    origins: np.ndarray,
    dirs: np.ndarray,
    center_xy: np.ndarray,
    radius_m: float,
    z0: float,
    z1: float,
) -> np.ndarray:
    """Entry distance of rays into a vertical cylinder ``z0 <= z <= z1`` (side or cap).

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
    for zc in (z0, z1):
        with np.errstate(divide="ignore", invalid="ignore"):
            tc = (zc - origins[:, 2]) / np.where(np.abs(dz) < _EPS, _EPS, dz)
        px = ox + tc * dx
        py = oy + tc * dy
        ok = (tc > 0) & (px * px + py * py <= radius_m * radius_m)
        t_cap = np.where(ok, np.minimum(t_cap, tc), t_cap)
    return np.minimum(t_side, t_cap)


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


# --------------------------------------------------------------------------- obstacles


class Obstacle(abc.ABC):
    """Base of the obstacle types: a kind, a bounding sphere for culling, a footprint,
    and the ray intersection."""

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
    def intersect(
        self, origins: np.ndarray, dirs: np.ndarray, *, rng: np.random.Generator
    ) -> np.ndarray:
        """Distance to the first hit of each ray (unit *dirs*), ``inf`` on a miss."""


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

    def intersect(self, origins, dirs, *, rng):
        t = np.full(len(origins), np.inf)
        for c, h in self._boxes():
            t = np.minimum(t, ray_box(origins, dirs, c, h, self.heading_rad))
        return t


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

    def intersect(self, origins, dirs, *, rng):
        return ray_vertical_cylinder(
            origins,
            dirs,
            np.asarray(self.center_xy, dtype=float),
            self.radius_m,
            self.ground_z - 0.05,
            self.ground_z + self.height_m,
        )


@dataclass(frozen=True)
class Tree(Obstacle):
    """A street tree: a trunk cylinder and a porous ellipsoidal crown.

    The crown is a volume of leaves: a ray entering it travels an exponentially
    distributed free path (mean ``crown_free_path_m``) before it hits a leaf and passes
    through when that path is longer than its chord, so the crown scatters points in
    depth and lets part of the beam reach the ground below.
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

    def intersect(self, origins, dirs, *, rng):
        t = ray_vertical_cylinder(
            origins,
            dirs,
            np.asarray(self.center_xy, dtype=float),
            self.trunk_radius_m,
            self.ground_z - 0.05,
            self.crown_center[2],
        )
        t_in, t_out = ray_ellipsoid(
            origins, dirs, self.crown_center, np.asarray(self.crown_radii_m)
        )
        entered = np.isfinite(t_in)
        if entered.any():
            free = rng.exponential(self.crown_free_path_m, size=int(entered.sum()))
            t_leaf = np.full(len(origins), np.inf)
            t_hit = t_in[entered] + free
            t_leaf[entered] = np.where(t_hit <= t_out[entered], t_hit, np.inf)
            t = np.minimum(t, t_leaf)
        return t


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

    def intersect(self, origins, dirs, *, rng):
        head_r = 0.11
        body_top = self.ground_z + self.height_m - 2.0 * head_r
        t = ray_vertical_cylinder(
            origins,
            dirs,
            np.asarray(self.center_xy, dtype=float),
            self.body_radius_m,
            self.ground_z,
            body_top,
        )
        head_c = np.array([*self.center_xy, body_top + head_r])
        t_head, _ = ray_ellipsoid(origins, dirs, head_c, np.full(3, head_r))
        return np.minimum(t, t_head)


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
