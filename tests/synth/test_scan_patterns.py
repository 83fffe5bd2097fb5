"""Scanner models: each gives the line spacing, ring geometry, density law and shadows
it should (on a tiny analytic street)."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.errors import InputDataError
from rampgis.synth.obstacles import Car, ObstacleKind
from rampgis.synth.scan_config import ScannerConfig
from rampgis.synth.scanner import scan
from rampgis.synth.worlds import (
    SCANNER_MODELS,
    WORLDS,
    World,
    sample_scan,
    scan_density_pts_m2,
    scanner_model,
    world,
)

CURB_M = 0.15


class FlatStreet:
    """A flat road (|y| < 6 m, z = 0) along x, 15 cm curbs, sidewalks to |y| = 12 m."""

    def __init__(self, length: float = 40.0):
        self.bounds_m = (0.0, -12.0, length, 12.0)
        self.trajectories = [np.array([[-60.0, 0.0], [length + 60.0, 0.0]])]

    def height_m(self, xy):
        ay = np.abs(np.asarray(xy, dtype=float)[:, 1])
        return np.where(ay < 6.0, 0.0, CURB_M)

    def surface_info(self, xy):
        ay = np.abs(np.asarray(xy, dtype=float)[:, 1])
        return np.where(ay < 6.0, 1, 2).astype(np.uint8), np.full(len(ay), 2, np.uint8)


@pytest.fixture(scope="module")
def street():
    return FlatStreet()


def _scan(street, cfg, bounds, *, seed=0, obstacles=()):
    return scan(street, cfg, rng=np.random.default_rng(seed), bounds_m=bounds,
                obstacles=obstacles, reflectance={1: 0.1, 2: 0.35})


def _density(res, box) -> float:
    x0, x1, y0, y1 = box
    x, y = res.xyz_m[:, 0], res.xyz_m[:, 1]
    m = (x >= x0) & (x < x1) & (y >= y0) & (y < y1) & (res.obstacle_kind == 0)
    return m.sum() / ((x1 - x0) * (y1 - y0))


@pytest.mark.parametrize(("model", "spacing_m"), [("mx9_x_pair", 0.08),
                                                  ("perpendicular_pair", 0.04)])
def test_profilers_line_spacing_is_speed_over_rate(street, model, spacing_m):
    cfg = scanner_model(model).with_(range_noise_m=0.0, roll_jitter_deg=0.0)
    assert cfg.line_spacing_m == pytest.approx(spacing_m)
    res = _scan(street, cfg, (15.0, -12.0, 25.0, 12.0))
    # where each profile of one head crosses y = 9 m: one crossing per profile
    m = (res.head_id == 0) & (res.xyz_m[:, 1] > 7.0) & (res.xyz_m[:, 1] < 11.0)
    key = _profile_key(res, cfg)[m]
    xy = res.xyz_m[m, :2]
    at9 = []
    for k in np.unique(key):
        line = xy[key == k]
        if len(line) >= 5:
            a, b = np.polyfit(line[:, 1], line[:, 0], 1)
            at9.append(a * 9.0 + b)
    gaps = np.diff(np.sort(at9))
    assert len(gaps) > 50
    assert np.median(gaps) == pytest.approx(spacing_m, rel=0.05)


def _profile_key(res, cfg) -> np.ndarray:
    """An id per profile: the returns of one profile share its start time."""
    start = res.time_s - (np.deg2rad(res.scan_angle_deg) + np.pi) / (
        2 * np.pi * cfg.profile_rate_hz)
    return np.round(start * cfg.profile_rate_hz * 2).astype(np.int64)


@pytest.mark.parametrize(("model", "yaw_deg"), [("mx9_x_pair", 30.0),
                                                ("perpendicular_pair", 45.0)])
def test_profile_lines_run_at_the_head_yaw(street, model, yaw_deg):
    cfg = scanner_model(model).with_(range_noise_m=0.0, roll_jitter_deg=0.0)
    res = _scan(street, cfg, (15.0, -12.0, 25.0, 12.0))
    for head, sign in ((0, 1.0), (1, -1.0)):
        m = (res.head_id == head) & (res.xyz_m[:, 1] > 6.5)
        key = _profile_key(res, cfg)[m]
        key = key - key.min()
        first = np.flatnonzero(key == np.bincount(key).argmax())
        xy = res.xyz_m[m][first, :2]
        slope = np.polyfit(xy[:, 1], xy[:, 0], 1)[0]  # dx per dy along the line
        assert slope == pytest.approx(-sign * np.tan(np.deg2rad(yaw_deg)), abs=0.02)


def test_multibeam_fires_in_vertical_half_planes_onto_rings(street):
    cfg = scanner_model("multibeam_32").with_(range_noise_m=0.0, roll_jitter_deg=0.0)
    assert cfg.firings_per_revolution == 1800
    res = _scan(street, cfg, (10.0, -12.0, 30.0, 12.0))
    assert set(np.unique(res.head_id)) == {0}
    beams = np.unique(res.scan_angle_deg.astype(np.float64))
    expected = 90.0 + cfg.beam_min_elev_deg + cfg.angular_step_deg * np.arange(cfg.beam_count)
    assert np.abs(beams[:, None] - expected[None, :]).min(axis=1).max() < 1e-4
    assert len(beams) >= 10  # several rings reach the ground
    ys = -cfg.lane_offset_m
    checked = 0
    road = np.abs(res.xyz_m[:, 1]) < 5.9
    for t in np.unique(res.time_s[road])[::29][:200]:
        f = np.flatnonzero((res.time_s == t) & road)
        if len(f) < 3:
            continue
        xy = res.xyz_m[f, :2]
        d = xy - xy.mean(axis=0)
        # all beams of a firing lie on one line in plan through the sensor
        _, sv, vt = np.linalg.svd(d, full_matrices=False)
        assert sv[1] < 1e-6 * max(sv[0], 1.0)
        u = vt[0]
        if abs(u[1]) < 0.1:
            continue
        k = (ys - xy[0, 1]) / u[1]
        sensor = xy[0] + k * u
        r = np.hypot(*(xy - sensor).T)
        elev = np.deg2rad(res.scan_angle_deg[f] - 90.0)
        expected_r = cfg.sensor_height_m / np.tan(-elev)
        np.testing.assert_allclose(r, expected_r, rtol=0, atol=0.02)
        checked += 1
    assert checked >= 10


@pytest.mark.parametrize("model", sorted(SCANNER_MODELS))
def test_density_falls_with_range_for_every_model(street, model):
    near, far = (10.0, 30.0, -9.0, -7.0), (10.0, 30.0, 7.0, 9.0)  # right, left sidewalk
    res = _scan(street, scanner_model(model), (10.0, -12.0, 30.0, 12.0))
    assert 0.2 < _density(res, far) / _density(res, near) < 0.7


@pytest.mark.parametrize(("model", "left_frac"), [("mx9_x_pair", 0.1),
                                                  ("perpendicular_pair", 0.2),
                                                  ("multibeam_32", 0.6)])
def test_every_model_casts_a_shadow_behind_a_car(street, model, left_frac):
    """Right behind a parked car the profilers see nothing (both heads look through
    it); a spinning head still sees that ground from far along the street, where its
    rays pass in front of the car, so its shadow is only partial."""
    car = Car(center_xy=(20.0, -4.6), heading_rad=0.0, ground_z=0.0)
    bounds = (8.0, -12.0, 32.0, -3.0)
    cfg = scanner_model(model)
    free = _scan(street, cfg, bounds)
    blocked = _scan(street, cfg, bounds, obstacles=[car])
    shadow, control = (19.5, 20.5, -6.9, -6.2), (10.0, 11.0, -6.9, -6.2)
    assert _density(free, shadow) > 100
    frac = _density(blocked, shadow) / _density(free, shadow)
    assert frac < left_frac
    if model == "multibeam_32":
        assert frac > 0.05
    assert _density(blocked, control) > 0.9 * _density(free, control)
    assert (blocked.obstacle_kind == ObstacleKind.CAR).sum() > 200


@pytest.mark.parametrize("model", sorted(SCANNER_MODELS))
def test_density_follows_the_law_the_worlds_use(street, model):
    bounds, box = (12.0, -12.0, 28.0, 12.0), (12.0, 28.0, 7.0, 10.0)
    ref = scanner_model(model)
    base = _density(_scan(street, ref, bounds), box)
    faster = ref.with_(speed_mps=2 * ref.speed_mps)
    if ref.pattern == "multibeam":
        coarser = ref.with_(azimuth_step_deg=2 * ref.azimuth_step_deg)
    else:
        coarser = ref.with_(angular_step_deg=2 * ref.angular_step_deg)
    for cfg in (faster, coarser):
        assert scan_density_pts_m2(cfg) == pytest.approx(0.5 * scan_density_pts_m2(ref))
        assert _density(_scan(street, cfg, bounds), box) == pytest.approx(0.5 * base, rel=0.12)


def test_intensity_full_scale_and_calibration(street):
    bounds = (15.0, -12.0, 20.0, 12.0)
    raw8 = _scan(street, scanner_model("mx9_x_pair").with_(intensity_max=255), bounds)
    ref = _scan(street, scanner_model("mx9_x_pair"), bounds)
    assert raw8.intensity.max() <= 255 and len(np.unique(raw8.intensity)) > 20
    np.testing.assert_allclose(raw8.intensity, ref.intensity / 257.0, atol=0.5 + 1e-9)
    bright = _scan(street, scanner_model("mx9_x_pair").with_(intensity_gain=1.3,
                                                             intensity_gamma=0.7), bounds)
    # the calibration is monotone: it keeps the order of the returns
    o = np.argsort(ref.intensity, kind="stable")
    assert (np.diff(bright.intensity[o].astype(int)) >= 0).all()
    assert bright.intensity.mean() > ref.intensity.mean()


def test_bad_patterns_are_rejected():
    with pytest.raises(InputDataError, match="pattern"):
        ScannerConfig(pattern="spiral")
    with pytest.raises(InputDataError, match="multibeam"):
        ScannerConfig(pattern="multibeam", beam_min_elev_deg=5.0)
    with pytest.raises(InputDataError, match="intensity_max"):
        ScannerConfig(intensity_max=0)
    with pytest.raises(InputDataError, match="unknown scanner model"):
        scanner_model("lidar9000")
    with pytest.raises(InputDataError, match="unknown world.*mx9_x_pair-suburban"):
        world("mars")
    with pytest.raises(InputDataError, match="sum to 1"):
        World(name="w", scanner="mx9_x_pair", style="suburban", intensity=(0.5, 0.4, 0.0))


def test_worlds_draw_their_ranges():
    names = {w.scanner for w in WORLDS.values()}
    assert names == set(SCANNER_MODELS)
    w = WORLDS["perpendicular_pair-downtown"]
    kinds = []
    for k in range(60):
        cfg, layout, has_i = sample_scan(w, np.random.default_rng(k))
        lo, hi = w.density_pts_m2
        assert lo * 0.999 <= scan_density_pts_m2(cfg) <= hi * 1.001
        assert w.range_noise_m[0] <= cfg.range_noise_m <= w.range_noise_m[1]
        assert 5.0 <= cfg.speed_mps <= 15.0 and cfg.head_yaw_deg == 45.0
        assert w.ramp_clearance_m[0] <= layout.ramp_clearance_m <= w.ramp_clearance_m[1]
        kinds.append((cfg.intensity_max, has_i))
    assert {k for k in kinds} >= {(65535, True), (255, True)}
    assert any(not h for _, h in kinds)
    a = sample_scan(w, np.random.default_rng(3))
    b = sample_scan(w, np.random.default_rng(3))
    assert a == b
