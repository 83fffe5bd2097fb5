"""G and H laid as the inspector's levels (:mod:`rampgis.measure.gutter`).

On synthetic crops with true corners: a pan narrower than the 24 in level ends at its
break (G is the pan's slope where the road beyond is flatter, to 0.2 % on average over
the three lines of a short pan, H the road's to a tenth of a percent), the 2 ft level
over the lip where the road is steeper, a pan wider than the level is read over the
level's 24 in only, a break nearer the flow line than ``min_pan_m`` does not end the
pan, and one inside the labeled pan neither.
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
    return ramp, corners, truth


def _run_in(m, name):
    ends = m.lines[name]
    return float(np.hypot(*(ends[1, :2] - ends[0, :2]))) / 0.0254


@pytest.mark.parametrize(("gutter_in", "g", "h"), [(18.0, 0.04, 0.015), (30.0, 0.05, 0.02)])
def test_pan_and_road_slopes_on_either_side_of_the_break(gutter_in, g, h):
    ramp, corners, _ = _crop(11, gutter_width_m=inches_to_m(gutter_in), gutter_counter_slope=g,
                             road_cross_slope=h)
    m = measure_ramp(ramp.xyz_m, corners, labels=ramp.labels)
    gs = np.array([m.values[f"G{i}"] for i in (1, 2, 3)])
    # an 18 in pan read with 6 in of the flatter road would be off by 0.6 % and more:
    # the pan's own slope is read where it is the steeper
    assert gs.mean() == pytest.approx(100 * g, abs=0.2), gs
    assert np.abs(gs - 100 * g).max() < 0.5, gs
    for i in (1, 2, 3):
        assert m.values[f"H{i}"] == pytest.approx(100 * h, abs=0.12), (i, m.values[f"H{i}"])
        # the G lines end by the pan's break or after 24 in, whichever is first
        assert _run_in(m, f"G{i}") <= min(gutter_in, 24.0) + 1.0


def test_a_narrow_pan_under_a_steeper_road_reads_as_the_level_does():
    """A 16 in pan at 2 % before a 6 % road: the 2 ft level from the flow line bridges
    the lip and reads the steeper 24 in (about 3 %), as the inspector's does; reading the
    pan alone would call the gutter 1 % flatter than the level shows."""
    ramp, corners, truth = _crop(11, gutter_width_m=inches_to_m(16.0), gutter_counter_slope=0.02,
                                 road_cross_slope=0.06)
    m = measure_ramp(ramp.xyz_m, corners, labels=ramp.labels)
    for i in (1, 2, 3):
        name = f"G{i}"
        assert truth.values[name] > 2.6  # the level, not the pan's 2 %
        assert m.values[name] == pytest.approx(truth.values[name], abs=0.25), name
        assert 22.0 <= _run_in(m, name) <= 25.0
        assert "level" in m.notes[name]
    for i in (1, 2, 3):  # the road is still read beyond the lip
        assert m.values[f"H{i}"] == pytest.approx(6.0, abs=0.15)


def test_labels_beyond_a_break_end_the_pan_and_short_labels_do_not():
    """The pan's end: a break inside the labeled pan is the pan's own shape."""
    from rampgis.measure.gutter import labeled_pan_ends
    from rampgis.measure.lines import PointIndex

    rng = np.random.default_rng(5)
    xy = rng.uniform([-0.5, -1.5], [0.5, 0.0], (6000, 2))
    index = PointIndex.build(np.column_stack([xy, np.zeros(len(xy))]))
    near = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])

    def end(label_end_m, break_m, found=True):
        lab = np.where(xy[:, 1] > -label_end_m, 125, 0)
        br = Break(d_m=break_m, z_m=0.0, found=found, slope_before=0.05, end_m=1.5,
                   start_m=0.0, next_start_m=break_m + 0.01, next_end_m=1.5)
        ext = Extension(near, np.array([0.0, -1.0]), (0.5,), (br,))
        return labeled_pan_ends(index, lab, ext).breaks[0]

    got = end(0.55, 0.30)  # break at 12 in, labels to 22 in
    assert got.d_m == pytest.approx(0.55, abs=0.01) and got.found
    assert got.next_start_m == pytest.approx(got.d_m)
    got = end(0.20, 0.45)  # labels short of the break: the break stands
    assert got.d_m == pytest.approx(0.45)
    got = end(0.50, 1.5, found=False)  # no break: the labels end it
    assert got.d_m == pytest.approx(0.50, abs=0.01) and got.found
    got = end(1.6, 0.30)  # labels to the end of the data: not the pan's end
    assert got.d_m == pytest.approx(0.30)
    ext = Extension(near, np.array([0.0, -1.0]), (0.5,), (got,))
    assert labeled_pan_ends(index, None, ext) is ext  # no labels (or a model's): unchanged


def test_model_labels_leave_the_pan_to_its_breaks():
    """``gutter_ends_from_labels=False`` (a model's labels) gives the measurement of a
    crop whose labels were never read for the pan; the default reads them."""
    from rampgis.synth.ramp_model import RampModel

    ramp, corners, truth = _crop(11, gutter_width_m=inches_to_m(18.0),
                                 gutter_counter_slope=0.05, road_cross_slope=0.02)
    lab = ramp.labels.copy()
    # labels that run 5 in beyond the pan's edge onto the road (ASPRS ground there)
    s, t = RampModel.from_design(truth.design).to_local(ramp.xyz_m[:, :2])
    wide = (np.abs(s) < truth.design.width_m / 2) & (t < 0) & (t > -inches_to_m(23.0))
    lab[wide & (lab == 2)] = 125
    human = measure_ramp(ramp.xyz_m, corners, labels=lab)
    model = measure_ramp(ramp.xyz_m, corners, labels=lab,
                         params=MeasureParams(gutter_ends_from_labels=False))
    for i in (1, 2, 3):
        assert _run_in(model, f"G{i}") <= 19.0  # the break at 18 in ends it
        assert _run_in(human, f"G{i}") >= 21.0  # the labels run on
        assert model.values[f"G{i}"] == pytest.approx(5.0, abs=0.5)
        assert human.values[f"G{i}"] < model.values[f"G{i}"]  # 5 in of the 2 % road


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


def _tail_then_pan(fall_m: float, tail_m: float = 0.3, seed: int = 3):
    """Points falling *fall_m* over *tail_m* out from the edge (the ramp's tail below a
    bottom edge drawn up the ramp), then a pan rising 4 %; one common search from 0."""
    from rampgis.measure.lines import PointIndex

    rng = np.random.default_rng(seed)
    xy = rng.uniform([-0.5, -1.5], [0.5, 0.0], (20000, 2))
    d = -xy[:, 1]
    z = np.where(d < tail_m, fall_m * (1 - d / max(tail_m, 1e-9)), 0.04 * (d - tail_m))
    z = z + rng.normal(0.0, 0.002, len(z))
    index = PointIndex.build(np.column_stack([xy, z]))
    br = Break(d_m=0.1, z_m=0.0, found=True, slope_before=-0.1, end_m=1.5, start_m=0.0,
               next_start_m=0.1, next_end_m=1.5)
    ext = Extension(np.array([[-0.4, 0.0, 0.0], [0.4, 0.0, 0.0]]), np.array([0.0, -1.0]),
                    (0.1, 0.5, 0.9), (br, br, br))
    return index, ext


@pytest.mark.parametrize(("fall_in", "moved"), [(2.0, True), (0.4, True), (0.1, False)])
def test_each_line_starts_at_its_flow_line(fall_in, moved):
    from rampgis.measure.gutter import flow_line_starts

    index, ext = _tail_then_pan(inches_to_m(fall_in))
    out = flow_line_starts(index, ext, MeasureParams())
    for br in out.breaks:
        if moved:  # the lowest inch bin, at the joint 0.3 m out
            assert br.start_m == pytest.approx(0.3, abs=inches_to_m(1.5))
        else:  # a fall within the noise and the 1/4 in tolerance: the start stays
            assert br.start_m == 0.0


def test_a_pan_rising_from_the_edge_keeps_its_start():
    from rampgis.measure.gutter import flow_line_starts

    index, ext = _tail_then_pan(0.0, tail_m=0.0)
    assert all(br.start_m == 0.0 for br in flow_line_starts(index, ext, MeasureParams()).breaks)
