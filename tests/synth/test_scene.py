"""Street scenes: determinism, rotation, ramps sitting on the curbs, the 6-in curb."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from rampgis.synth.materials import Material
from rampgis.synth.ramp_model import RampModel
from rampgis.synth.surfaces import build_street_scene
from rampgis.synth.truth import ramp_truth
from rampgis.units import INCH_M


@pytest.fixture(scope="module")
def scene():
    return build_street_scene(3, rotation_deg=0.0)


@pytest.fixture(scope="module")
def rotated():
    return build_street_scene(3, rotation_deg=37.0)


def test_deterministic_for_a_seed(scene):
    again = build_street_scene(3, rotation_deg=0.0)
    xy = np.random.default_rng(0).uniform(0, 60, (5000, 2))
    np.testing.assert_array_equal(scene.height_m(xy), again.height_m(xy))
    np.testing.assert_array_equal(scene.surface_info(xy)[1], again.surface_info(xy)[1])
    assert scene.ramps == again.ramps
    assert build_street_scene(4, rotation_deg=0.0).ramps != scene.ramps
    drawn = build_street_scene(3)
    assert drawn.rotation_deg == build_street_scene(3).rotation_deg


def test_tiles_cover_the_bounds():
    sc = build_street_scene(1, n_tiles=2, tile_size_m=40.0, rotation_deg=10.0)
    assert sc.bounds_m == (0.0, 0.0, 80.0, 40.0)
    assert shapely.union_all([shapely.box(*t) for t in sc.tiles]).equals(shapely.box(*sc.bounds_m))
    assert sc.trajectories and sc.curb_lines
    for line in sc.trajectories:
        assert line.ndim == 2 and line.shape[1] == 2 and len(line) >= 2


def test_rotation_moves_everything_rigidly(scene, rotated):
    assert [d.ramp_id for d in scene.ramps] == [d.ramp_id for d in rotated.ramps]
    c = np.array([30.0, 30.0])
    a = math.radians(37.0)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    for d0, d1 in zip(scene.ramps, rotated.ramps, strict=True):
        t0, t1 = ramp_truth(d0), ramp_truth(d1)
        for k, v in t0.values.items():
            assert (v is None and t1.values[k] is None) or t1.values[k] == pytest.approx(v)
        for n, p in t0.corners.items():
            np.testing.assert_allclose(t1.corners[n][:2], rot @ (p[:2] - c) + c, atol=1e-9)
            assert t1.corners[n][2] == pytest.approx(p[2])
    xy = np.random.default_rng(1).uniform(10, 50, (3000, 2))
    np.testing.assert_allclose(rotated.height_m((xy - c) @ rot.T + c), scene.height_m(xy),
                               atol=1e-9)


@pytest.mark.parametrize("which", ["scene", "rotated"])
def test_every_ramp_is_labeled_where_its_outline_is(which, request):
    sc = request.getfixturevalue(which)
    assert len(sc.ramps) >= 2
    rng = np.random.default_rng(2)
    for d in sc.ramps:
        tr = ramp_truth(d)
        poly = shapely.Polygon(tr.outline_xy).buffer(-0.01)
        xmin, ymin, xmax, ymax = poly.bounds
        pts = rng.uniform((xmin, ymin), (xmax, ymax), (4000, 2))
        pts = pts[shapely.contains_xy(poly, pts[:, 0], pts[:, 1])]
        _, lab = sc.surface_info(pts)
        assert len(pts) > 100 and np.isin(lab, (120, 121, 122, 123)).all(), d.ramp_id
        m = RampModel.from_design(d)
        lr = m.run_length_m
        probes = m.to_xy(np.array([0.0, 0.0, 0.0]),
                         np.array([lr + d.landing_depth_m / 2, -d.gutter_width_m / 2, lr / 2]))
        _, lab = sc.surface_info(probes)
        assert lab.tolist() == [124, 125, 121 if d.has_dws and d.dws_depth_m > lr / 2 else 120]


def test_scene_surfaces_are_the_designed_ones(scene):
    """A plane fit of the scene's center-ramp heights gives the truth's slopes."""
    for d in scene.ramps[:3]:
        m, tr = RampModel.from_design(d), ramp_truth(d)
        if d.warp_amplitude_m:
            continue
        g = np.linspace(0.05, 0.95, 40)
        s, t = np.meshgrid(-d.width_m / 2 + g * d.width_m, g * m.run_length_m)
        xy = m.to_xy(s.ravel(), t.ravel())
        z = scene.height_m(xy)
        mat, _ = scene.surface_info(xy)
        ok = mat == Material.CONCRETE
        a = np.column_stack([np.ones(ok.sum()), s.ravel()[ok], t.ravel()[ok]])
        coef, *_ = np.linalg.lstsq(a, z[ok], rcond=None)
        assert 100 * abs(coef[2]) == pytest.approx(tr.values["A2"], abs=0.01)
        assert 100 * abs(coef[1]) == pytest.approx(tr.values["B2"], abs=0.01)


def test_curb_is_a_six_inch_step(scene):
    h = scene.params.curb_height_m
    assert 5.5 * INCH_M <= h <= 6.5 * INCH_M
    steps = []
    for line in scene.curb_lines:
        a, b = line[:-1], line[1:]
        seg = b - a
        length = np.hypot(*seg.T)
        keep = length > 0.5
        mid = (a[keep] + b[keep]) / 2
        n = np.column_stack([seg[keep, 1], -seg[keep, 0]]) / length[keep, None]  # street side
        up = scene.height_m(mid - 0.03 * n)
        down = scene.height_m(mid + 0.03 * n)
        steps.append(up - down)
    steps = np.concatenate(steps)
    # Most of the curb line is a full curb; ramps and driveways cut it.
    assert np.mean(np.abs(steps - h) < 0.006) > 0.6
    for d in scene.ramps:
        m = RampModel.from_design(d)
        s = m.corners_st["P5"][0] - 0.3
        zt, zb = m.height_local(np.array([s, s]), np.array([0.02, -0.02]), relief=False)
        sc_z = scene.height_m(m.to_xy(np.array([s, s]), np.array([0.02, -0.02])))
        assert sc_z[0] - sc_z[1] == pytest.approx(zt - zb, abs=1e-9)
        assert zt - zb == pytest.approx(d.curb_height_m, abs=0.005)


def test_building_prisms_stand_where_the_roofs_are(scene):
    assert scene.buildings  # seed 3 has a building block in the scene
    rng = np.random.default_rng(4)
    for b in scene.buildings:
        poly = shapely.Polygon(b.polygon)
        inner = poly.buffer(-0.05)
        pts = rng.uniform(b.polygon.min(axis=0), b.polygon.max(axis=0), (3000, 2))
        pts = pts[shapely.contains_xy(inner, pts[:, 0], pts[:, 1])]
        np.testing.assert_allclose(scene.height_m(pts, buildings=False), b.base_z(pts), atol=1e-9)
        np.testing.assert_allclose(scene.height_m(pts), b.base_z(pts) + b.height_m, atol=1e-9)
        assert (scene.surface_info(pts)[1] == 6).all()
        # just outside the walls: the strip, continuous with the wall base
        ring = np.asarray(poly.exterior.coords)[:-1]
        mid = 0.5 * (ring + np.roll(ring, -1, axis=0))
        out = mid + 0.01 * (mid - ring.mean(axis=0)) / np.hypot(*(mid - ring.mean(axis=0)).T)[
            :, None]
        _, lab = scene.surface_info(out)
        assert (lab != 6).all()
        gap = np.abs(scene.height_m(out, buildings=False) - b.base_z(out))
        assert gap.max() < 0.01


def test_ramp_seam_and_warning_surface_frame_are_grooved(scene):
    from rampgis.synth.ramp_model import JOINT_DEPTH_M

    d = next(d for d in scene.ramps if d.has_dws)
    m = RampModel.from_design(d)
    depth = min(d.dws_depth_m, m.run_length_m)
    s = np.zeros(3)
    t = np.array([0.004, 0.3, depth + 0.006])
    xy = m.to_xy(s, t)
    mat, lab = scene.surface_info(xy)
    assert mat[0] == Material.JOINT and mat[2] == Material.JOINT  # seam, frame top
    assert mat[1] == Material.DWS
    z = scene.height_m(xy)
    z_model = m.height_local(s, t)
    assert z[0] == pytest.approx(z_model[0] - JOINT_DEPTH_M, abs=1e-9)
    assert lab[0] == 121 and lab[2] == 120  # labels keep their component
