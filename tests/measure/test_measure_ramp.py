"""measure_ramp on planar ramps with exactly known values."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.errors import InputDataError
from rampgis.measure import MeasureParams, measure_ramp
from rampgis.rules import SUBFEATURES

# percent (G lines are short: ~0.6 m), inches, inches
SLOPE_TOL, SHORT_SLOPE_TOL, LENGTH_TOL, DEPTH_TOL = 0.15, 0.3, 0.4, 1.5


def _check(values: dict, truth: dict) -> list[str]:
    bad = []
    for k, tv in truth.items():
        mv = values[k]
        tol = (DEPTH_TOL if k[0] in "LMN" else LENGTH_TOL if k[0] in "CK"
               else SHORT_SLOPE_TOL if k[0] == "G" else SLOPE_TOL)
        if mv is None or abs(mv - tv) > tol:
            bad.append(f"{k}: {mv} vs {tv:.3f}")
    return bad


def test_planar_ramp_every_value(planar_ramp):
    m = measure_ramp(planar_ramp.xyz, planar_ramp.corners, labels=planar_ramp.labels)
    assert set(m.values) == set(SUBFEATURES)
    assert _check(m.values, planar_ramp.truth) == []
    for name, v in m.values.items():
        assert v is not None, (name, m.notes.get(name))
        assert m.lines[name].shape == (2, 3)
        assert m.n_points[name] >= MeasureParams().min_points
    assert m.regions["landing"].shape == (4, 3) and m.regions["gutter"].shape == (4, 3)


@pytest.mark.parametrize("params", [
    MeasureParams(neighbourhood="strip"),
    MeasureParams(n_nearest=300),
])
def test_variants_measure_the_planar_ramp(planar_ramp, params):
    m = measure_ramp(planar_ramp.xyz, planar_ramp.corners, labels=planar_ramp.labels,
                     params=params)
    assert _check({k: v for k, v in m.values.items() if k[0] != "G"}, {
        k: v for k, v in planar_ramp.truth.items() if k[0] != "G"}) == []


def test_paper_svd_line_on_the_running_slope(planar_ramp):
    m = measure_ramp(planar_ramp.xyz, planar_ramp.corners,
                     params=MeasureParams(line_fit="svd", n_nearest=300))
    for i in (1, 2, 3):
        assert m.values[f"A{i}"] == pytest.approx(planar_ramp.truth[f"A{i}"], abs=SLOPE_TOL)


def test_paper_break_gives_a_number_or_a_reason(planar_ramp):
    m = measure_ramp(planar_ramp.xyz, planar_ramp.corners, labels=planar_ramp.labels,
                     params=MeasureParams(break_method="paper"))
    for i in (1, 2, 3):
        assert m.values[f"L{i}"] is not None or m.notes[f"L{i}"], i


def test_slopes_are_unsigned(ramp_maker):
    r = ramp_maker(seed=3, cross=-0.015, landing_slope=-0.012, gutter_along=-0.008)
    m = measure_ramp(r.xyz, r.corners, labels=r.labels)
    assert _check(m.values, r.truth) == []
    assert min(v for v in m.values.values() if v is not None) >= 0


def test_outliers_are_rejected(ramp_maker):
    r = ramp_maker(seed=4)
    rng = np.random.default_rng(0)
    xyz = r.xyz.copy()
    spikes = rng.choice(len(xyz), len(xyz) // 50, replace=False)
    xyz[spikes, 2] += rng.uniform(0.03, 0.3, len(spikes))  # leaves, litter, a cone
    m = measure_ramp(xyz, r.corners, labels=r.labels)
    assert _check(m.values, r.truth) == []


def test_violating_ramp_is_measured_as_violating(ramp_maker):
    r = ramp_maker(seed=5, running=0.095, width=1.15, landing_depth=1.0)
    m = measure_ramp(r.xyz, r.corners, labels=r.labels)
    assert min(m.values[f"A{i}"] for i in (1, 2, 3)) > 9.0
    assert max(m.values[f"C{i}"] for i in (1, 2, 3)) < 46.0
    assert max(m.values[f"L{i}"] for i in (1, 2, 3)) < 41.0


def test_no_labels_leaves_warning_surface_unmeasured(planar_ramp):
    m = measure_ramp(planar_ramp.xyz, planar_ramp.corners)
    for k in ("M1", "M2", "N1", "N2"):
        assert m.values[k] is None and "121" in m.notes[k]
    assert m.values["A2"] is not None and m.values["D1"] is not None


def test_missing_flare_corner(planar_ramp):
    c = planar_ramp.corners.copy()
    c[4] = np.nan
    m = measure_ramp(planar_ramp.xyz, c, labels=planar_ramp.labels)
    assert m.values["D1"] is None and "P5" in m.notes["D1"]
    assert m.values["E1"] is not None


@pytest.mark.parametrize("row", [0, 1, 2, 3])
def test_missing_center_corner_gives_reasons_not_numbers(planar_ramp, row):
    c = planar_ramp.corners.copy()
    c[row] = np.nan
    m = measure_ramp(planar_ramp.xyz, c, labels=planar_ramp.labels)
    assert all(v is None for v in m.values.values())
    assert all(f"P{row + 1}" in m.notes[k] for k in SUBFEATURES)


def test_mirrored_corner_order_is_refused(planar_ramp):
    c = planar_ramp.corners[[1, 0, 3, 2, 5, 4]]  # left and right swapped, not the cloud
    m = measure_ramp(planar_ramp.xyz, c, labels=planar_ramp.labels)
    assert all(v is None for v in m.values.values())
    assert "ordered" in m.notes["A1"]


def test_degenerate_corners(planar_ramp):
    c = planar_ramp.corners.copy()
    c[1] = c[0] + [0.01, 0, 0]
    m = measure_ramp(planar_ramp.xyz, c)
    assert all(v is None for v in m.values.values())
    assert "degenerate" in m.notes["A1"]


def test_crop_without_landing_or_road(ramp_maker):
    r = ramp_maker(seed=6, landing_room=0.0, landing_depth=0.02, road_room=0.0, gutter_w=0.05)
    m = measure_ramp(r.xyz, r.corners, labels=r.labels)
    for k in ("I1", "J2", "K3", "L1", "H2", "G1", "F1"):
        assert m.values[k] is None, k
        assert "crop does not cover" in m.notes[k] or "pavement" in m.notes[k], m.notes[k]
    assert m.values["A2"] is not None


def test_landing_running_past_the_crop_is_not_a_number(ramp_maker):
    r = ramp_maker(seed=8, landing_depth=1.0, landing_room=0.0, beyond=0.0)
    m = measure_ramp(r.xyz, r.corners, labels=r.labels)
    assert m.values["L2"] is None
    assert "runs past" in m.notes["L2"]


def test_sparse_cloud_is_not_measured_rather_than_guessed(ramp_maker):
    r = ramp_maker(seed=9, density=3.0)
    m = measure_ramp(r.xyz, r.corners, labels=r.labels)
    assert all(v is None for v in m.values.values())
    assert all(m.notes[k] for k in SUBFEATURES)


def test_every_missing_value_has_a_reason(ramp_maker):
    r = ramp_maker(seed=10, road_room=0.1, landing_room=0.0)
    m = measure_ramp(r.xyz, r.corners)
    assert m.unmeasured()
    assert all(k in m.notes and m.notes[k] for k in m.unmeasured())


@pytest.mark.parametrize("bad", ["nan", "shape", "empty"])
def test_bad_points_raise(planar_ramp, bad):
    xyz = planar_ramp.xyz.copy()
    if bad == "nan":
        xyz[5, 2] = np.nan
    elif bad == "shape":
        xyz = xyz[:, :2]
    else:
        xyz = xyz[:0]
    with pytest.raises(InputDataError):
        measure_ramp(xyz, planar_ramp.corners)


def test_bad_corners_and_labels_raise(planar_ramp):
    with pytest.raises(InputDataError, match="corners"):
        measure_ramp(planar_ramp.xyz, planar_ramp.corners[:4])
    with pytest.raises(InputDataError, match="labels"):
        measure_ramp(planar_ramp.xyz, planar_ramp.corners, labels=planar_ramp.labels[:-1])


def test_collinear_points_give_reasons(ramp_maker):
    x = np.linspace(-2, 2, 5000)
    xyz = np.column_stack([x, np.zeros_like(x), 0.02 * x])  # one scan line on the curb
    m = measure_ramp(xyz, ramp_maker(seed=0).corners)
    for name in ("A1", "A2", "A3", "J2", "L2", "M1"):
        assert m.values[name] is None and m.notes[name]


def test_occluded_half_line_is_not_measured(planar_ramp):
    x, y = planar_ramp.xyz[:, 0], planar_ramp.xyz[:, 1]
    parked_car = (x > -0.65) & (x < 0.65) & (y > 0.4) & (y < 1.5)  # hides the upper ramp
    m = measure_ramp(planar_ramp.xyz[~parked_car], planar_ramp.corners)
    assert m.values["A2"] is None and "cover" in m.notes["A2"]
    assert m.values["B1"] is not None
