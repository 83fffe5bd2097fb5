"""The mobile mapping scanner on a tiny analytic street (no scene model needed)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.errors import InputDataError
from rampgis.synth.materials import MATERIAL_REFLECTANCE, Material
from rampgis.synth.obstacles import (
    Building,
    Car,
    ObstacleKind,
    Pedestrian,
    Pole,
    Tree,
)
from rampgis.synth.placement import place_obstacles
from rampgis.synth.raycast import HeightRaster, intersect_heightfield
from rampgis.synth.rays import ray_box, ray_ellipsoid, ray_vertical_cylinder
from rampgis.synth.scanner import ScannerConfig, ScanResult, scan

CURB_M = 0.1524
ASPHALT, CONCRETE = 1, 2
REFLECTANCE = {
    ASPHALT: 0.10,
    CONCRETE: 0.35,
    **{int(m): MATERIAL_REFLECTANCE[m] for m in (Material.JOINT, Material.CURB_FACE)},
}


class ToyStreet:
    """Road along x (|y| < 6 m, crowned), 6-in curbs, sidewalks to |y| = 12 m, one curb
    cut at x in ramp_x on the +y side labelled 120."""

    def __init__(self, length: float = 30.0):
        self.bounds_m = (0.0, -12.0, length, 12.0)
        self.tiles = [self.bounds_m]
        self.trajectories = [np.array([[-50.0, 0.0], [length + 50.0, 0.0]])]
        self.curb_lines = [
            np.array([[0.0, 6.0], [length, 6.0]]),
            np.array([[length, -6.0], [0.0, -6.0]]),
        ]
        self.ramps: list = []
        self.rotation_deg = 0.0
        self.seed = 0
        self.ramp_x = (0.4 * length, 0.4 * length + 1.5)

    def _in_ramp(self, xy):
        x, y = xy[:, 0], xy[:, 1]
        return (x >= self.ramp_x[0]) & (x < self.ramp_x[1]) & (y >= 6.0) & (y < 8.0)

    def height_m(self, xy):
        xy = np.asarray(xy, dtype=float)
        ay = np.abs(xy[:, 1])
        z = np.where(ay < 6.0, 0.12 * (1.0 - ay / 6.0), CURB_M)
        return np.where(self._in_ramp(xy), CURB_M * (xy[:, 1] - 6.0) / 2.0, z)

    def surface_info(self, xy):
        xy = np.asarray(xy, dtype=float)
        mat = np.where(np.abs(xy[:, 1]) < 6.0, ASPHALT, CONCRETE).astype(np.uint8)
        lab = np.where(self._in_ramp(xy), 120, 2).astype(np.uint8)
        return mat, lab


def _scan(scene, bounds, *, seed=1, obstacles=(), **cfg):
    return scan(
        scene,
        ScannerConfig(**cfg),
        rng=np.random.default_rng(seed),
        bounds_m=bounds,
        obstacles=obstacles,
        reflectance=REFLECTANCE,
    )


def _count(res: ScanResult, x0, x1, y0, y1, *, head=None) -> int:
    """Ground points in a box (of one scanner head)."""
    x, y = res.xyz_m[:, 0], res.xyz_m[:, 1]
    m = (x >= x0) & (x < x1) & (y >= y0) & (y < y1) & (res.obstacle_kind == 0)
    if head is not None:
        m &= res.head_id == head
    return int(m.sum())


@pytest.fixture(scope="module")
def street():
    return ToyStreet(30.0)


@pytest.fixture(scope="module")
def strip(street):
    """A 6 m long cross-street strip, both sidewalks: the workhorse scan."""
    return _scan(street, (12.0, -12.0, 18.0, 12.0))


def test_car_casts_an_occlusion_shadow(street):
    # the vehicle drives +x at y = -1.8 m; a car parked at y = -4.8 m, x = 15 m
    car = Car(center_xy=(15.0, -4.8), heading_rad=0.0, ground_z=0.04)
    bounds = (2.0, -9.0, 20.0, -3.0)
    free = _scan(street, bounds)
    blocked = _scan(street, bounds, obstacles=[car])
    shadow = (14.5, 15.5, -7.5, -6.5)  # sidewalk right behind the car
    control = (4.0, 5.0, -7.5, -6.5)  # same strip, no car
    assert _count(free, *shadow) > 500
    assert _count(blocked, *shadow) < 0.1 * _count(free, *shadow)
    assert _count(blocked, *control) > 0.9 * _count(free, *control)
    on_car = blocked.obstacle_kind == ObstacleKind.CAR
    assert on_car.sum() > 1000
    assert set(np.unique(blocked.classification[on_car])) == {64}


def test_pole_and_tree_shadows_and_codes(street):
    pole = Pole(center_xy=(15.0, -6.5), ground_z=CURB_M, radius_m=0.15, height_m=6.0)
    tree = Tree(center_xy=(8.0, -7.0), ground_z=CURB_M)
    res = _scan(street, (4.0, -12.0, 18.0, -3.0), obstacles=[pole, tree])
    assert (res.classification[res.obstacle_kind == ObstacleKind.TREE] == 5).all()
    crown = (res.obstacle_kind == ObstacleKind.TREE) & (res.xyz_m[:, 2] > 3.5)
    assert crown.sum() > 500  # rays above the horizon reach the crown
    free = _scan(street, (14.0, -12.0, 16.0, -3.0))

    # the X pattern: head 0's rays to the right also run +x (tan 30 = 0.577 m per m), so
    # its pole shadow is a diagonal band; head 1 still sees that ground from the other side
    def band(r, head=None):
        x, y = r.xyz_m[:, 0], r.xyz_m[:, 1]
        x_at_pole = x - np.tan(np.deg2rad(30.0)) * (-6.5 - y)
        m = (np.abs(x_at_pole - 15.0) < 0.1) & (y > -9.0) & (y < -6.8) & (r.obstacle_kind == 0)
        return int((m & (r.head_id == head)).sum()) if head is not None else int(m.sum())

    assert band(free, 0) > 50
    assert band(res, 0) < 0.1 * band(free, 0)
    assert band(res) > 0.3 * band(free)


def test_density_falls_with_range(strip):
    # lateral bins on the road and near sidewalk, by distance from the vehicle path
    lateral = np.abs(strip.xyz_m[:, 1] + 1.8)
    dens = [
        np.sum((lateral >= a) & (lateral < a + 1.0) & (strip.obstacle_kind == 0)) / 6.0
        for a in (2.0, 4.0, 6.0, 8.0, 10.0)
    ]
    assert all(a > b for a, b in zip(dens, dens[1:], strict=False)), dens
    near = _count(strip, 12.0, 18.0, -8.0, -6.2) / (6 * 1.8)
    far = _count(strip, 12.0, 18.0, 6.2, 8.0) / (6 * 1.8)
    assert 700 < near < 4000
    assert near > 1.8 * far


def test_curb_faces_are_sampled(strip):
    x, y, z = strip.xyz_m.T
    # the near curb face is seen by the scanner: points between gutter and sidewalk top
    face = (np.abs(y + 6.0) < 0.01) & (z > 0.02) & (z < CURB_M - 0.02)
    assert face.sum() > 200
    # and no point floats above or sinks under the surface elsewhere
    ground = strip.obstacle_kind == 0
    # (the toy curb cut has vertical side faces at x = 12 and 13.5 m too)
    far_from_curb = (
        ground
        & (np.abs(np.abs(y) - 6.0) > 0.05)
        & (np.abs(x - 12.0) > 0.05)
        & (np.abs(x - 13.5) > 0.05)
    )
    err = z[far_from_curb] - ToyStreet().height_m(strip.xyz_m[far_from_curb, :2])
    assert np.abs(err).max() < 0.02
    assert 0.0007 < np.std(err) < 0.004  # range noise of ~1 mm, not more


def test_labels_materials_and_intensity(strip):
    x, y = strip.xyz_m[:, 0], strip.xyz_m[:, 1]
    in_ramp = (x > 12.05) & (x < 13.45) & (y > 6.05) & (y < 7.95)
    assert (strip.classification[in_ramp] == 120).all()
    assert (strip.classification[~in_ramp & (np.abs(y) > 8.1)] == 2).all()
    assert (strip.intensity % 257 == 0).all()  # 8-bit scanner scaled to 16 bit
    # matched range: asphalt within a metre of the near curb vs the sidewalk behind it
    asph = np.median(strip.intensity[(y > -5.5) & (y < -4.5)])
    conc = np.median(strip.intensity[(y > -7.5) & (y < -6.5)])
    assert 17_000 < conc < 22_000
    assert 0.8 < asph / conc < 0.97  # the weak contrast of the real crops (~0.89)


def test_same_seed_same_points_other_seed_differs(street):
    bounds = (10.0, -8.0, 12.0, -5.0)
    a, b, c = (_scan(street, bounds, seed=s) for s in (3, 3, 4))
    assert np.array_equal(a.xyz_m, b.xyz_m) and np.array_equal(a.intensity, b.intensity)
    assert len(a) != len(c) or not np.array_equal(a.xyz_m, c.xyz_m)


def test_second_pass_doubles_the_far_side(street):
    bounds = (10.0, 5.0, 13.0, 9.0)
    one = _scan(street, bounds)
    two = _scan(street, bounds, second_pass=True)
    assert set(np.unique(two.pass_id)) == {0, 1}
    assert set(np.unique(one.pass_id)) == {0}
    # on the return trip this side is the near side
    assert len(two) > 2.5 * len(one)


def test_x_pattern_two_heads(strip):
    assert set(np.unique(strip.head_id)) == {0, 1}
    assert strip.scan_angle_deg.min() < -60 and strip.scan_angle_deg.max() > 60


def test_result_subset_and_concatenate(strip):
    part = strip.subset(strip.classification == 120)
    both = ScanResult.concatenate([part, part])
    assert len(both) == 2 * len(part) > 0
    assert len(ScanResult.concatenate([])) == 0


def test_bad_config_is_rejected():
    with pytest.raises(InputDataError, match="speed_mps"):
        ScannerConfig(speed_mps=0)
    with pytest.raises(InputDataError, match="min_range_m"):
        ScannerConfig(min_range_m=50.0)
    with pytest.raises(InputDataError, match="bounds"):
        scan(
            ToyStreet(),
            rng=np.random.default_rng(0),
            bounds_m=(1, 1, 0, 2),
            reflectance=REFLECTANCE,
        )


def test_place_obstacles_sides(street):
    obs = place_obstacles(street, np.random.default_rng(5))
    kinds = {o.kind for o in obs}
    assert {ObstacleKind.CAR, ObstacleKind.TREE} <= kinds
    for o in obs:
        y = abs(o.center[1])
        if o.kind == ObstacleKind.CAR:
            assert 2.5 < y < 6.0  # parking lane, clear of the travel lane
        else:
            assert y > 6.0  # sidewalk side of the curb
    again = place_obstacles(street, np.random.default_rng(5))
    assert [o.center.tolist() for o in again] == [o.center.tolist() for o in obs]


# --------------------------------------------------------------------------- geometry


unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    sx=st.floats(-0.2, 0.2),
    sy=st.floats(-0.2, 0.2),
    c=st.floats(-1.0, 1.0),
    dx=unit,
    dy=unit,
    dz=st.floats(-1.0, -0.15),
)
def test_heightfield_hit_lies_on_a_plane(sx, sy, c, dx, dy, dz):
    class Plane:
        def height_m(self, xy):
            return c + sx * xy[:, 0] + sy * xy[:, 1]

    plane = Plane()

    def surface(xy):
        return plane.height_m(xy), np.ones(len(xy), np.uint8), np.full(len(xy), 2, np.uint8)

    o = np.array([[0.0, 0.0, 3.0]])
    d = np.array([[dx, dy, dz]]) / np.linalg.norm([dx, dy, dz])
    raster = HeightRaster.from_heights(plane.height_m, (-30, -30, 30, 30), 0.05)
    t, _, lab = intersect_heightfield(o, d, raster, surface)
    p = o + t[:, None] * d
    if np.isfinite(t[0]) and np.abs(p[0, :2]).max() < 29:
        assert abs(p[0, 2] - plane.height_m(p[:, :2])[0]) < 1e-6
        assert lab[0] == 2


@settings(max_examples=60, deadline=None)
@given(ox=st.floats(-10, -3), oz=st.floats(-1, 3), dy=unit, dz=unit, yaw=st.floats(-3, 3))
def test_box_hit_lies_on_its_surface(ox, oz, dy, dz, yaw):
    o = np.array([[ox, 0.2, oz]])
    d = np.array([[1.0, dy, dz]]) / np.linalg.norm([1.0, dy, dz])
    center, half = np.array([0.0, 0.0, 1.0]), np.array([1.5, 0.8, 0.6])
    t = ray_box(o, d, center, half, yaw)
    if np.isfinite(t[0]):
        p = (o + t[:, None] * d)[0] - center
        c, s = np.cos(yaw), np.sin(yaw)
        local = np.array([c * p[0] + s * p[1], -s * p[0] + c * p[1], p[2]])
        assert np.isclose(np.max(np.abs(local) / half), 1.0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(oy=st.floats(-8, 8), oz=st.floats(0.5, 2.5), dz=st.floats(-0.5, 0.5))
def test_cylinder_and_ellipsoid_hits(oy, oz, dz):
    o = np.array([[-10.0, oy, oz]])
    d = np.array([[1.0, 0.0, dz]]) / np.hypot(1.0, dz)
    t = ray_vertical_cylinder(o, d, np.array([0.0, 0.0]), 0.5, 0.0, 3.0)
    if np.isfinite(t[0]):
        p = (o + t[:, None] * d)[0]
        on_side = np.isclose(np.hypot(p[0], p[1]), 0.5, atol=1e-9)
        on_cap = np.isclose(p[2], 0.0) or np.isclose(p[2], 3.0)
        assert (on_side and 0.0 <= p[2] <= 3.0) or on_cap
    else:
        assert abs(oy) > 0.5 - 1e-9 or not 0.0 <= oz + 10.0 * dz <= 3.0 or abs(dz) > 0.3
    radii = np.array([1.0, 2.0, 0.7])
    t_in, t_out = ray_ellipsoid(o, d, np.array([0.0, 0.0, 1.5]), radii)
    if np.isfinite(t_in[0]):
        for tt in (t_in[0], t_out[0]):
            p = (o[0] + tt * d[0] - np.array([0.0, 0.0, 1.5])) / radii
            assert np.isclose(np.dot(p, p), 1.0, atol=1e-9)


def test_pedestrian_blocks_a_horizontal_ray():
    ped = Pedestrian(center_xy=(4.0, 0.0), ground_z=0.0)
    t = ped.intersect(
        np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]), rng=np.random.default_rng(0)
    )
    assert np.isclose(t[0], 4.0 - ped.body_radius_m)


# --------------------------------------------------------------------------- realism


class WalledStreet(ToyStreet):
    """ToyStreet with a 5 m building behind the +y sidewalk (x 10-20 m, y >= 9.5 m)."""

    def __init__(self):
        super().__init__(30.0)
        poly = np.array([[10.0, 9.5], [20.0, 9.5], [20.0, 14.0], [10.0, 14.0]])
        self.buildings = [Building(poly, (CURB_M, 0.0, 0.0), 5.0)]


class JointedStreet(ToyStreet):
    """ToyStreet whose -y sidewalk has 12 mm x 8 mm joints across it every 1.5 m."""

    def joint(self, xy):
        ph = np.mod(xy[:, 0], 1.5)
        return (xy[:, 1] < -6.0) & ((ph < 0.006) | (ph > 1.5 - 0.006))

    def height_m(self, xy):
        return super().height_m(xy) - 0.008 * self.joint(np.asarray(xy, dtype=float))

    def surface_info(self, xy):
        mat, lab = super().surface_info(xy)
        return np.where(self.joint(np.asarray(xy, dtype=float)), JOINT, mat).astype(np.uint8), lab


JOINT = int(Material.JOINT)


def test_building_walls_are_traced_and_the_ground_at_their_base_kept():
    street = WalledStreet()
    res = _scan(street, (8.0, 6.5, 22.0, 16.0))
    wall = res.obstacle_kind == ObstacleKind.BUILDING
    assert wall.sum() > 2000
    assert set(np.unique(res.classification[wall])) == {6}
    assert set(np.unique(res.material[wall])) == {int(Material.WALL)}
    x, y, z = res.xyz_m[wall].T
    on_face = (np.abs(y - 9.5) < 0.02) | (np.abs(x - 10.0) < 0.02) | (np.abs(x - 20.0) < 0.02)
    assert on_face.all() and (np.abs(y - 9.5) < 0.02).mean() > 0.5
    assert z.max() > 4.0  # rays above the horizon reach the upper wall
    assert z.min() < CURB_M + 0.3
    # nothing behind the wall, and the ground right at its base is as dense as nearby
    ground = res.obstacle_kind == 0
    behind = (np.abs(res.xyz_m[:, 1] - 11.75) < 2.2) & (np.abs(res.xyz_m[:, 0] - 15.0) < 4.95)
    assert not (ground & behind).any()
    base = _count(res, 12.0, 18.0, 9.3, 9.5)
    before = _count(res, 12.0, 18.0, 8.9, 9.1)
    assert base > 0.7 * before > 0


def test_walls_and_obstacles_use_their_incidence_angle():
    # a car side facing the scanner returns more than its roof, seen at a grazing angle
    car = Car(center_xy=(15.0, -4.8), heading_rad=0.0, ground_z=0.04, height_m=1.5)
    res = _scan(ToyStreet(), (12.0, -6.0, 18.0, -3.5), obstacles=[car])
    on = res.obstacle_kind == ObstacleKind.CAR
    x, y, z = res.xyz_m[on].T
    side = np.abs(y - (-4.8 + 0.5 * car.width_m)) < 0.01
    roof = z > 0.04 + car.height_m - 0.01
    assert side.sum() > 100 and roof.sum() > 100
    assert np.median(res.intensity[on][side]) > np.median(res.intensity[on][roof]) + 500


def test_curb_face_returns_are_faces_and_bright(strip):
    x, y, z = strip.xyz_m.T
    face = (np.abs(y + 6.0) < 0.01) & (z > 0.02) & (z < CURB_M - 0.02)
    assert np.mean(strip.material[face] == Material.CURB_FACE) > 0.95
    top = (y < -6.05) & (y > -6.3)
    assert np.median(strip.intensity[face]) > np.median(strip.intensity[top])


@pytest.mark.parametrize("footprint", [True, False])
def test_joints_show_through_the_beam_footprint(footprint):
    street = JointedStreet()
    res = scan(
        street,
        ScannerConfig(footprint=footprint),
        rng=np.random.default_rng(4),
        bounds_m=(6.0, -10.0, 24.0, -6.3),
        reflectance=REFLECTANCE,
    )
    ph = np.mod(res.xyz_m[:, 0] + 0.75, 1.5) - 0.75  # signed distance to the nearest joint
    inten = res.intensity.astype(float)
    slab = np.median(inten[np.abs(ph) > 0.15])
    in_joint = np.median(inten[np.abs(ph) < 0.004])
    beside = np.median(inten[(np.abs(ph) > 0.008) & (np.abs(ph) < 0.02)])
    assert in_joint > 1.05 * slab  # the groove wall faces the scanner, tooled concrete
    if footprint:
        assert beside > 1.01 * slab  # footprints that touch the joint see it
    else:
        assert abs(beside - slab) <= 257
