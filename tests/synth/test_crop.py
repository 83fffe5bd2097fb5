"""Labeled crops of one synthetic ramp."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely

from rampgis.errors import InputDataError
from rampgis.ramp import RAMP_CODES
from rampgis.synth.crop import sample_ramp_crop
from rampgis.synth.design import sample_design
from rampgis.synth.ramp_model import RampModel
from rampgis.units import INCH_M, US_SURVEY_FOOT_M


def test_deterministic_for_a_seed():
    a, ta = sample_ramp_crop(seed=21, density_pts_m2=300.0)
    b, tb = sample_ramp_crop(seed=21, density_pts_m2=300.0)
    c, _ = sample_ramp_crop(seed=22, density_pts_m2=300.0)
    np.testing.assert_array_equal(a.xyz_m, b.xyz_m)
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.tile.intensity, b.tile.intensity)
    assert ta.values == tb.values
    assert len(a.xyz_m) != len(c.xyz_m) or not np.array_equal(a.xyz_m, c.xyz_m)


def test_every_component_is_labeled_and_inside_outline():
    d = dataclasses.replace(sample_design(np.random.default_rng(3)), has_dws=True,
                            flare_bulge_left_m=0.1)
    crop, tr = sample_ramp_crop(d, seed=3, density_pts_m2=1000.0, curb_faces=False)
    assert set(RAMP_CODES) <= set(np.unique(crop.labels).tolist())
    inner = shapely.Polygon(tr.outline_xy).buffer(-0.002)
    inside = shapely.contains_xy(inner, crop.xyz_m[:, 0], crop.xyz_m[:, 1])
    assert inside.sum() > 1000
    assert np.isin(crop.labels[inside], (120, 121, 122, 123)).all()
    # The bulged left flare reaches outside the straight outline.
    out_122 = (crop.labels == 122) & ~shapely.contains_xy(
        shapely.Polygon(tr.outline_xy).buffer(0.01), crop.xyz_m[:, 0], crop.xyz_m[:, 1])
    assert out_122.any()


def test_curb_is_a_six_inch_step_with_a_sampled_face():
    d = sample_design(np.random.default_rng(4))
    crop, tr = sample_ramp_crop(d, seed=4, density_pts_m2=1500.0, noise_m=0.0, relief=False)
    m = RampModel.from_design(d)
    s, t = m.to_local(crop.xyz_m[:, :2])
    z = crop.xyz_m[:, 2] - d.gutter_slope_along * s
    off = s < m.corners_st["P5"][0] - 0.2
    walk = off & (t > 0.0) & (t < 0.03)
    gutter = off & (t < 0.0) & (t > -0.03)
    face = off & (np.abs(t) < 1e-9)
    step = np.median(z[walk]) - np.median(z[gutter])
    assert step == pytest.approx(d.curb_height_m, abs=0.005)
    assert 5.5 * INCH_M <= d.curb_height_m <= 6.5 * INCH_M
    assert face.sum() > 20
    assert np.ptp(z[face]) > 0.8 * d.curb_height_m


def test_noise_and_intensity():
    d = dataclasses.replace(sample_design(np.random.default_rng(8)), has_dws=True)
    crop, _ = sample_ramp_crop(d, seed=8, density_pts_m2=800.0, noise_m=0.003, relief=False,
                               curb_faces=False)
    m = RampModel.from_design(d)
    resid = crop.xyz_m[:, 2] - m.height_m(crop.xyz_m[:, :2], relief=False)
    assert np.std(resid) == pytest.approx(0.003, rel=0.05)
    dws = np.median(crop.tile.intensity[crop.labels == 121])
    center = np.median(crop.tile.intensity[crop.labels == 120])
    road = np.median(crop.tile.intensity[crop.labels == 2])
    assert dws > center > road


def test_feet_crs_sets_units_but_keeps_metres():
    a, _ = sample_ramp_crop(seed=30, density_pts_m2=200.0)
    b, _ = sample_ramp_crop(seed=30, density_pts_m2=200.0, crs="EPSG:2226",
                            origin=(6e6, 2e6, 0.0))
    np.testing.assert_array_equal(a.xyz_m, b.xyz_m)
    assert a.tile.horizontal_unit_m == 1.0 and a.tile.crs.to_epsg() == 32610
    assert b.tile.horizontal_unit_m == pytest.approx(US_SURVEY_FOOT_M)
    assert b.tile.vertical_unit_m == pytest.approx(US_SURVEY_FOOT_M)
    assert b.tile.to_crs_coords(b.xyz_m[:1])[0, 0] == pytest.approx(
        6e6 + b.xyz_m[0, 0] / US_SURVEY_FOOT_M)


@pytest.mark.parametrize("kw", [{"density_pts_m2": 0.0}, {"noise_m": -1.0}])
def test_bad_arguments(kw):
    with pytest.raises(InputDataError):
        sample_ramp_crop(seed=1, **kw)
