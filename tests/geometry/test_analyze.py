"""analyze_ramp end to end: accuracy on synthetic ramps, invariances, failure modes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from rampgis.geometry import (
    CornerAngleStats,
    GeometryParams,
    analyze_ramp,
    geometry_from_points,
    requalify,
)
from rampgis.io import read_tile
from rampgis.ramp import LabeledRamp
from rampgis.synth.crop import sample_ramp_crop
from rampgis.units import m_to_inches


@pytest.fixture(scope="module")
def small_geometry(small_ramp):
    ramp, _ = small_ramp
    return geometry_from_points(ramp.xyz_m, ramp.labels)


@pytest.fixture(scope="module")
def accuracy_cases():
    """Six synthetic ramps (both kinds, warps, bulges, with and without a warning
    surface) at 800 pts/m2, analysed with the default (plane-edge) corners."""
    out = []
    for seed in (0, 3, 5, 8, 14, 17):
        ramp, truth = sample_ramp_crop(seed=seed, density_pts_m2=800.0)
        out.append((analyze_ramp(ramp), truth))
    return out


def test_plane_corners_accurate_on_synthetic_ramps(accuracy_cases, corners_of):
    err_in = np.array([m_to_inches(np.linalg.norm(g.corners_m[:, :2] - corners_of(t)[:, :2],
                                                  axis=1)) for g, t in accuracy_cases])
    assert np.isfinite(err_in).all()
    # measured (bench/bench_geometry.py, 1500 pts/m2): mean 0.7 in, max 3.2 in for P1-P4
    assert err_in[:, :4].mean() < 1.0, err_in
    assert err_in[:, :4].max() < 3.0, err_in
    assert np.median(err_in[:, 4:]) < 1.5, err_in
    assert all(g.qc.passed for g, _ in accuracy_cases), [g.qc.reasons for g, _ in accuracy_cases]


def test_paper_corners_remain_selectable(small_ramp, small_geometry, corners_of):
    ramp, truth = small_ramp
    g = geometry_from_points(ramp.xyz_m, ramp.labels, GeometryParams(corner_method="paper"))
    err = np.linalg.norm(g.corners_m[:4, :2] - corners_of(truth)[:4, :2], axis=1)
    # measured (seed 2, 600 pts/m2): P1-P4 0.045, 0.292, 0.214, 0.192 m (planes: <= 0.063)
    assert np.isfinite(err).all() and err.max() < 0.35, err
    assert err.mean() < 0.22, err
    # the method is really switched: its corners are not the plane-edge ones
    assert np.abs(g.corners_m[:4, :2] - small_geometry.corners_m[:4, :2]).max() > 0.05
    with pytest.raises(ValueError, match="corner_method"):
        GeometryParams(corner_method="hull")


def test_analysis_is_deterministic(small_ramp, small_geometry):
    ramp, _ = small_ramp
    again = geometry_from_points(ramp.xyz_m.copy(), ramp.labels.copy())
    assert np.array_equal(again.corners_m, small_geometry.corners_m)
    assert np.array_equal(again.labels, small_geometry.labels)
    assert again.qc.reasons == small_geometry.qc.reasons


def test_synthetic_geometry_shape(small_ramp, small_geometry, corners_of):
    _, truth = small_ramp
    g = small_geometry
    err = np.linalg.norm(g.corners_m[:, :2] - corners_of(truth)[:, :2], axis=1)
    assert np.isfinite(g.corners_m).all()
    assert err[:4].max() < 0.08, err  # 600 pts/m2
    assert err[4:].max() < 0.12, err
    assert set(g.planes) == {"center", "left", "right"}
    assert set(g.separators) == {"left", "right", "bottom", "top"}
    assert np.isin(g.labels, (0, 120, 122, 123)).all()
    assert g.has_warning
    # the frame: v uphill on the center plane, u = v rotated clockwise
    assert g.planes["center"].gradient @ g.v_hat > 0
    assert np.allclose(g.u_hat, [g.v_hat[1], -g.v_hat[0]])


def _moved(xyz, theta, shift):
    c, s = np.cos(theta), np.sin(theta)
    out = xyz.copy()
    out[:, :2] = xyz[:, :2] @ np.array([[c, s], [-s, c]]) + shift
    return out


@settings(max_examples=2, deadline=None, derandomize=True, phases=[Phase.generate],
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.floats(0.0, 2 * np.pi), st.floats(-50, 50), st.floats(-50, 50))
def test_rigid_motion_moves_corners_and_keeps_qc(small_ramp, small_geometry, theta, dx, dy):
    ramp, _ = small_ramp
    moved = geometry_from_points(_moved(ramp.xyz_m, theta, np.array([dx, dy])), ramp.labels)
    expect = _moved(small_geometry.corners_m, theta, np.array([dx, dy]))
    assert np.abs(moved.corners_m - expect).max() < 0.01
    assert moved.qc.passed == small_geometry.qc.passed


def test_mirrored_cloud_with_swapped_flares_mirrors_corners(small_ramp, small_geometry):
    ramp, _ = small_ramp
    xyz = ramp.xyz_m.copy()
    xyz[:, 0] *= -1
    labels = ramp.labels.copy()
    labels[ramp.labels == 122], labels[ramp.labels == 123] = 123, 122
    g = geometry_from_points(xyz, labels)
    expect = small_geometry.corners_m[[1, 0, 3, 2, 5, 4]] * [-1, 1, 1]
    assert np.abs(g.corners_m - expect).max() < 0.05


def test_missing_flare_fails_qc_with_reasons(small_ramp):
    ramp, _ = small_ramp
    labels = ramp.labels.copy()
    labels[labels == 123] = 2
    g = geometry_from_points(ramp.xyz_m, labels)
    assert not g.qc.passed
    assert any("right flare" in r for r in g.qc.reasons)
    assert np.isnan(g.corners_m[[1, 2, 5]]).all()
    assert np.isfinite(g.corners_m[[0, 3, 4]]).all()


@pytest.mark.parametrize("case", ["few", "collinear", "flat_line"])
def test_degenerate_inputs_never_raise(case, rng):
    if case == "few":
        xyz = rng.uniform(0, 1, (12, 3))
        labels = np.array([120] * 4 + [122] * 4 + [123] * 4, np.uint8)
    elif case == "collinear":
        t = np.linspace(0, 1, 300)
        xyz = np.c_[t, 2 * t, 0.1 * t]
        labels = np.repeat(np.array([120, 122, 123], np.uint8), 100)
    else:
        xyz = np.c_[rng.uniform(0, 2, 600), rng.uniform(0, 2, 600), np.zeros(600)]
        labels = np.full(600, 120, np.uint8)
    g = geometry_from_points(xyz, labels)
    assert not g.qc.passed and g.qc.reasons
    assert g.corners_m.shape == (6, 3)


def test_batch_stats_requalify(small_geometry):
    g = small_geometry
    tight = CornerAngleStats(tuple(float(a) + 20 for a in g.qc.corner_angles_deg),
                             (1.0,) * 4, 5)
    bad = requalify(g, tight)
    assert not bad.qc.passed and len(bad.qc.reasons) == len(g.qc.reasons) + 4
    stats = CornerAngleStats.from_geometries([g, dataclasses.replace(
        g, qc=dataclasses.replace(g.qc, corner_angles_deg=g.qc.corner_angles_deg + 1))])
    assert stats.count == 2 and requalify(g, stats).qc.passed == g.qc.passed


@pytest.mark.real
def test_real_crops_give_corners_or_reasons(real_crops):
    params = GeometryParams()
    for path in real_crops[::4]:
        g = analyze_ramp(LabeledRamp.from_tile(read_tile(path)), params)
        assert g.qc.passed == (not g.qc.reasons), path.name
        if g.qc.passed:
            assert np.isfinite(g.corners_m).all(), path.name


def _spill_left_flare(ramp, truth, width_m=0.25):
    """Labels as a segmenter may give them: the left flare runs past its outer edge."""
    xy = ramp.xyz_m[:, :2]
    p1, p5 = truth.corners["P1"][:2], truth.corners["P5"][:2]
    d = (p1 - p5) / np.linalg.norm(p1 - p5)
    n = np.array([-d[1], d[0]])
    centre = truth.corners["P4"][:2]
    side = (xy - p5) @ n * np.sign((centre - p5) @ n)     # > 0 toward the ramp
    along = (xy - p5) @ d
    length = np.linalg.norm(p1 - p5)
    spill = (side < 0) & (side > -width_m) & (along > 0.2) & (along < 0.8 * length)
    labels = ramp.labels.copy()
    labels[spill & (labels != 125)] = 122
    return labels


@pytest.mark.parametrize("shift_m", [(0.0, 0.0), (500.0, -300.0)])
def test_rough_flare_labels_far_from_the_origin(small_ramp, shift_m):
    """A flare outer edge refit that turns must still find its points, wherever the
    local origin is (the search segment is re-expressed along each refitted line)."""
    ramp, truth = small_ramp
    labels = _spill_left_flare(ramp, truth)
    xyz = ramp.xyz_m.copy()
    xyz[:, :2] += np.array(shift_m)
    g = geometry_from_points(xyz, labels)
    assert not [r for r in g.qc.reasons if "outer edge" in r], g.qc.reasons
    p5 = g.corners_m[4, :2] - np.array(shift_m)
    assert np.linalg.norm(p5 - truth.corners["P5"][:2]) < 0.15
