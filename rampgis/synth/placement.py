"""Seeded placement of street furniture in a street scene.

:func:`place_obstacles` puts cars on the road side of the curb lines (parking lane),
poles and trees on the sidewalk side and pedestrians on the sidewalk, never on a ramp
outline; the obstacle types live in :mod:`rampgis.synth.obstacles`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from rampgis.synth.obstacles import Car, Obstacle, Pedestrian, Pole, Tree
from rampgis.synth.rays import _EPS

__all__ = ["ObstacleLayout", "place_obstacles"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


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
