"""The designed truth agrees with fits to noise-free points and is frame invariant."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.synth.crop import sample_ramp_crop
from rampgis.synth.design import sample_design
from rampgis.synth.materials import Material
from rampgis.synth.ramp_model import RampModel
from rampgis.synth.truth import OUTLINE_ORDER, ramp_truth, truth_record
from rampgis.units import inches_to_m, m_to_inches

PCT_TOL = 0.01  # percentage points, planar designs
IN_TOL = 0.05  # inches


def _planar(seed: int, **kw):
    d = sample_design(np.random.default_rng(seed), **kw)
    return dataclasses.replace(d, warp_amplitude_m=0.0, has_dws=True)


def _gradient(xyz: np.ndarray) -> np.ndarray:
    a = np.column_stack([np.ones(len(xyz)), xyz[:, 0], xyz[:, 1]])
    coef, *_ = np.linalg.lstsq(a, xyz[:, 2], rcond=None)
    return coef[1:]


@pytest.fixture(scope="module")
def planar_crops():
    out = []
    for seed in (1, 2, 3):
        d = _planar(seed, origin_xy_m=(5.0 * seed, -3.0), u_dir=(np.cos(seed), np.sin(seed)))
        crop, tr = sample_ramp_crop(d, seed=seed, density_pts_m2=2500.0, noise_m=0.0,
                                    relief=False, curb_faces=False)
        out.append((crop, tr))
    return out


def _level_reading(pan: float, road: float, gutter_m: float) -> float | None:
    """Least-squares slope of a pan rising at *pan* for *gutter_m*, then a road at
    *road*, under a 24 in level from the curb line (``None`` where the pan is as wide)."""
    length = inches_to_m(24.0)
    if length - gutter_m < inches_to_m(1.0):
        return None
    x = np.linspace(0.0, length, 4001)
    z = np.where(x <= gutter_m, pan * x, pan * gutter_m + road * (x - gutter_m))
    return float(np.polyfit(x, z, 1)[0])


def test_slopes_match_plane_fits_of_each_component(planar_crops):
    for crop, tr in planar_crops:
        d, v = tr.design, tr.values
        u, w = np.array(d.u_dir), np.array(d.v_dir)
        m = RampModel.from_design(d)
        xyz, lab = crop.xyz_m, crop.labels

        def grad(mask, xyz=xyz):
            assert mask.sum() > 200
            return _gradient(xyz[mask])

        g = grad(np.isin(lab, (120, 121)))
        assert abs(100 * g @ w) == pytest.approx(v["A2"], abs=PCT_TOL)
        assert abs(100 * g @ u) == pytest.approx(v["B2"], abs=PCT_TOL)
        assert abs(100 * grad(lab == 122) @ u) == pytest.approx(v["D1"], abs=PCT_TOL)
        assert abs(100 * grad(lab == 123) @ u) == pytest.approx(v["E1"], abs=PCT_TOL)
        g = grad(lab == 125)
        assert abs(100 * g @ u) == pytest.approx(v["F1"], abs=PCT_TOL)
        pan = abs(100 * g @ w)
        level = _level_reading(pan / 100.0, d.road_cross_slope, d.gutter_width_m)
        if level is None:  # a pan as wide as the level: its own slope
            assert v["G2"] == pytest.approx(pan, abs=PCT_TOL)
        else:  # narrower: the steeper of the pan and the 2 ft level over its edge
            assert v["G2"] == pytest.approx(max(pan, 100 * level), abs=PCT_TOL)
        g = grad(lab == 124)
        assert abs(100 * g @ u) == pytest.approx(v["I2"], abs=PCT_TOL)
        assert abs(100 * g @ w) == pytest.approx(v["J2"], abs=PCT_TOL)
        s, t = m.to_local(xyz[:, :2])
        road = (np.abs(s) < d.width_m / 2) & (t < -d.gutter_width_m) & (
            t > -d.gutter_width_m - 0.9)
        assert abs(100 * grad(road) @ w) == pytest.approx(v["H2"], abs=PCT_TOL)


def _label_run_in(model: RampModel, a, b, codes) -> float:
    """Length (inches) of the part of segment a-b whose label is in *codes*, 0.2 mm steps."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = int(np.hypot(*(b - a)) / 2e-4) + 1
    w = np.linspace(-0.1, 1.1, int(1.2 * n))
    s, t = a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])
    _, _, lab = model.evaluate(s, t, relief=False)
    step = np.hypot(*(b - a)) * (w[1] - w[0])
    return float(m_to_inches(np.isin(lab, codes).sum() * step))


@pytest.mark.parametrize("seed", [4, 5])
def test_lengths_match_labeled_extents(seed):
    d = _planar(seed)
    tr, m = ramp_truth(d), RampModel.from_design(d)
    lr, ld, hw = m.run_length_m, d.landing_depth_m, d.width_m / 2
    v = tr.values
    # C along the B2 line, extended beyond the ramp: center ramp + warning surface labels.
    c = _label_run_in(m, (-hw - 0.0, 0.5 * lr), (hw, 0.5 * lr), (120, 121))
    assert c == pytest.approx(v["C2"], abs=IN_TOL)
    assert _label_run_in(m, (0.0, lr), (0.0, lr + ld), (124,)) == pytest.approx(
        v["L2"], abs=IN_TOL)
    k = _label_run_in(m, (-hw, lr + 0.5 * ld), (hw, lr + 0.5 * ld), (124,))
    assert min(k, v["C2"]) == pytest.approx(v["K2"], abs=IN_TOL)
    dd = min(d.dws_depth_m, lr)
    assert _label_run_in(m, (-hw, dd / 3), (hw, dd / 3), (121,)) == pytest.approx(
        v["M1"], abs=IN_TOL)
    assert _label_run_in(m, (0.0, 0.0), (0.0, dd), (121,)) == pytest.approx(v["N1"], abs=IN_TOL)


def test_warped_truth_is_line_fit_of_the_surface():
    """Warped designs: the truth is the line fit, not the plane fit (looser check)."""
    d = dataclasses.replace(_planar(6), warp_amplitude_m=0.006)
    tr, m = ramp_truth(d), RampModel.from_design(d)
    crop, _ = sample_ramp_crop(d, seed=6, density_pts_m2=20000.0, noise_m=0.0, relief=False,
                               curb_faces=False)
    s, t = m.to_local(crop.xyz_m[:, :2])
    lr = m.run_length_m
    for name, frac in (("A1", 0.1), ("A2", 0.5), ("A3", 0.9)):
        s_k = -d.width_m / 2 + frac * d.width_m
        near = (np.abs(s - s_k) < 0.005) & (t >= 0) & (t <= lr)
        fit = np.polyfit(t[near], crop.xyz_m[near, 2], 1)[0]
        # Points within 5 mm of the line, the surface bends across: 0.03 pp.
        assert 100 * abs(fit) == pytest.approx(tr.values[name], abs=0.03)
    planar = ramp_truth(dataclasses.replace(d, warp_amplitude_m=0.0))
    assert tr.values["A2"] != pytest.approx(planar.values["A2"], abs=0.03)


def test_corners_and_outline():
    d = _planar(7)
    tr, m = ramp_truth(d), RampModel.from_design(d)
    assert [tuple(p) for p in tr.outline_xy] == [tuple(tr.corners[n][:2]) for n in OUTLINE_ORDER]
    p1, p2, p3, p4 = (tr.corners[n] for n in ("P1", "P2", "P3", "P4"))
    assert np.hypot(*(p3 - p4)[:2]) == pytest.approx(d.width_m)
    assert np.hypot(*(p1 - p4)[:2]) == pytest.approx(m.run_length_m)
    # P5/P6 on the curb line, at curb height above the flow line.
    for n in ("P5", "P6"):
        _, t = m.to_local(tr.corners[n][None, :2])
        assert t[0] == pytest.approx(0.0, abs=1e-12)
    assert tr.corners["P5"][2] - d.origin_z_m == pytest.approx(
        d.curb_height_m + d.gutter_slope_along * m.corners_st["P5"][0])
    mat, lab = m.surface_info(np.array([(p1 + p3)[:2] / 2]))
    assert lab[0] in (120, 121) and mat[0] in (Material.CONCRETE, Material.DWS)


def test_violating_design_fails_its_feature():
    d = dataclasses.replace(_planar(8, noncompliant_rate=0.0), running_slope=0.095)
    tr = ramp_truth(d)
    assert not tr.compliant and "A" in tr.verdict.failed_features
    assert tr.verdict.status == "non_compliant"
    rec = truth_record(tr)
    assert rec["compliant"] is False and "A" in rec["failed_features"]
    assert rec["A2"] == pytest.approx(9.5)


def test_no_dws_gives_none():
    d = dataclasses.replace(_planar(9), has_dws=False)
    v = ramp_truth(d).values
    assert v["M1"] is None and v["N2"] is None


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    angle=st.floats(-np.pi, np.pi),
    dx=st.floats(-1e4, 1e4),
    dy=st.floats(-1e4, 1e4),
    dz=st.floats(-100, 100),
)
def test_truth_invariant_under_rigid_motion(seed, angle, dx, dy, dz):
    d0 = sample_design(np.random.default_rng(seed))
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    o = rot @ np.array(d0.origin_xy_m) + (dx, dy)
    d1 = dataclasses.replace(d0, origin_xy_m=tuple(o), u_dir=tuple(rot @ np.array(d0.u_dir)),
                             origin_z_m=d0.origin_z_m + dz)
    t0, t1 = ramp_truth(d0), ramp_truth(d1)
    for k, v0 in t0.values.items():
        if v0 is None:
            assert t1.values[k] is None
        else:
            assert t1.values[k] == pytest.approx(v0, abs=1e-7), k
    assert t0.compliant == t1.compliant
    for n, p in t0.corners.items():
        q = np.r_[rot @ p[:2] + (dx, dy), p[2] + dz]
        np.testing.assert_allclose(t1.corners[n], q, atol=1e-6)
