"""G and H laid as the inspector's levels (:mod:`rampgis.measure.gutter`).

On synthetic crops with true corners: a pan narrower than the 24 in level ends at its
break (G is the pan's slope, to 0.2 % on average over the three lines of a short pan,
H the road's to a tenth of a percent), a pan wider
than the level is read over the level's 24 in only, and a break nearer the flow line than
``min_pan_m`` does not end the pan.
"""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.measure import MeasureParams, measure_ramp
from rampgis.measure.gutter import level_spans
from rampgis.measure.profile import Break, Extension
from rampgis.synth.crop import sample_ramp_crop
from rampgis.synth.design import sample_design
from rampgis.synth.truth import CORNER_NAMES
from rampgis.units import inches_to_m


def _crop(seed: int, **over):
    design = sample_design(np.random.default_rng(seed), overrides=over)
    ramp, truth = sample_ramp_crop(design, seed=seed, density_pts_m2=1200.0)
    corners = np.array([truth.corners[n] for n in CORNER_NAMES], dtype=np.float64)
    return ramp, corners


@pytest.mark.parametrize(("gutter_in", "g", "h"), [(18.0, 0.04, 0.015), (20.0, 0.02, 0.05),
                                                    (30.0, 0.05, 0.02)])
def test_pan_and_road_slopes_on_either_side_of_the_break(gutter_in, g, h):
    ramp, corners = _crop(11, gutter_width_m=inches_to_m(gutter_in), gutter_counter_slope=g,
                          road_cross_slope=h)
    m = measure_ramp(ramp.xyz_m, corners, labels=ramp.labels)
    gs = np.array([m.values[f"G{i}"] for i in (1, 2, 3)])
    # an 18 in pan read with 6 in of the road would be off by 0.6 % and more
    assert gs.mean() == pytest.approx(100 * g, abs=0.2), gs
    assert np.abs(gs - 100 * g).max() < 0.5, gs
    for i in (1, 2, 3):
        assert m.values[f"H{i}"] == pytest.approx(100 * h, abs=0.12), (i, m.values[f"H{i}"])
    # the G lines end by the pan's break or after 24 in, whichever is first
    for i in (1, 2, 3):
        ends = m.lines[f"G{i}"]
        run_in = float(np.hypot(*(ends[1, :2] - ends[0, :2]))) / 0.0254
        assert run_in <= min(gutter_in, 24.0) + 1.0


def _spans(d_m, start_m=0.1, found=True, end_m=3.0, **params):
    br = Break(d_m=d_m, z_m=0.0, found=found, slope_before=0.04, end_m=end_m,
               start_m=start_m, next_start_m=d_m + 0.02, next_end_m=end_m)
    ext = Extension(np.array([[0.0, 0.0, 0.0], [1.2, 0.0, 0.0]]), np.array([0.0, -1.0]),
                    (0.1, 0.5, 0.9), (br, br, br))
    return level_spans(ext, MeasureParams(**params))[0]


@pytest.mark.parametrize("pan_in", [4.0, 7.9])
def test_a_break_near_the_flow_line_is_bridged(pan_in):
    s = _spans(0.1 + inches_to_m(pan_in))
    assert not s.pan_ended
    assert s.g_end_m - s.g_start_m == pytest.approx(inches_to_m(24.0))
    assert s.h_start_m == pytest.approx(s.g_end_m)
    assert s.h_end_m - s.h_start_m == pytest.approx(inches_to_m(48.0))


@pytest.mark.parametrize("pan_in", [8.1, 12.0, 23.0])
def test_a_break_beyond_min_pan_ends_the_pan(pan_in):
    s = _spans(0.1 + inches_to_m(pan_in))
    assert s.pan_ended
    assert s.g_end_m == pytest.approx(0.1 + inches_to_m(pan_in))
    assert s.h_start_m == pytest.approx(s.g_end_m + 0.02)  # past the lip


def test_min_pan_follows_its_parameter():
    assert not _spans(0.1 + inches_to_m(10.0), min_pan_m=inches_to_m(12.0)).pan_ended
    assert _spans(0.1 + inches_to_m(10.0), min_pan_m=inches_to_m(9.0)).pan_ended


def test_levels_stop_at_the_end_of_the_data():
    s = _spans(5.0, found=False, end_m=0.1 + inches_to_m(30.0))
    assert s.g_end_m - s.g_start_m == pytest.approx(inches_to_m(24.0))
    assert s.h_end_m == pytest.approx(0.1 + inches_to_m(30.0))
    s = _spans(5.0, found=False, end_m=0.1 + inches_to_m(10.0))
    assert s.g_end_m == pytest.approx(0.1 + inches_to_m(10.0))
    assert s.h_end_m <= s.h_start_m
