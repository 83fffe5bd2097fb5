"""Reference-line refinement and the slope-break search on small exact data."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.errors import InputDataError
from rampgis.measure import MeasureParams, NotMeasurable, RefLine, refine_line
from rampgis.measure.lines import PointIndex, select_neighbourhood
from rampgis.measure.profile import find_break, height_profile


def _plane(rng, slope_x=0.05, slope_y=0.02, n=20000, noise=0.002):
    xy = rng.uniform([-1, -1], [3, 1], (n, 2))
    z = slope_x * xy[:, 0] + slope_y * xy[:, 1] + rng.normal(0, noise, n)
    return np.column_stack([xy, z])


def test_slope_and_length_along_a_plane(rng):
    idx = PointIndex.build(_plane(rng))
    fit = refine_line(idx, RefLine((0.0, 0.0), (2.0, 0.0)), MeasureParams())
    assert fit.slope == pytest.approx(0.05, abs=4e-4)
    assert fit.length_m == pytest.approx(2.0 * np.hypot(1, 0.05), abs=2e-3)
    assert fit.n_points > 500 and fit.ends_m.shape == (2, 3)


def test_cross_slope_does_not_leak_into_one_sided_strip(rng):
    idx = PointIndex.build(_plane(rng, slope_x=0.0, slope_y=0.08))
    for side in (1, -1):
        fit = refine_line(idx, RefLine((0.0, 0.0), (2.0, 0.0), side=side), MeasureParams())
        assert fit.slope == pytest.approx(0.0, abs=5e-4)


def test_side_and_pool_restrict_the_neighbourhood(rng):
    xyz = _plane(rng)
    idx = PointIndex.build(xyz)
    sel, _ = select_neighbourhood(idx, RefLine((0.0, 0.0), (2.0, 0.0), side=1), MeasureParams())
    assert (xyz[sel, 1] >= 0).all()
    pool = xyz[:, 0] < 1.0
    sel, _ = select_neighbourhood(idx, RefLine((0.0, 0.0), (2.0, 0.0), pool=pool),
                                  MeasureParams())
    assert pool[sel].all()


def test_bounds_set_the_ends(rng):
    idx = PointIndex.build(_plane(rng, slope_x=0.0, slope_y=0.0))
    ref = RefLine((0.0, 0.0), (2.0, 0.0), start_bound=((0.3, -1.0), (0.0, 1.0)),
                  end_bound=((1.5, 0.0), (1.0, 1.0)))
    fit = refine_line(idx, ref, MeasureParams())
    assert fit.ends_m[0, 0] == pytest.approx(0.3, abs=1e-6)
    assert fit.ends_m[1, 0] == pytest.approx(1.5 - fit.ends_m[1, 1], abs=1e-6)


def test_too_few_points_raise(rng):
    idx = PointIndex.build(_plane(rng, n=30))
    with pytest.raises(NotMeasurable, match="points near"):
        refine_line(idx, RefLine((0.0, 0.0), (2.0, 0.0)), MeasureParams())


def test_short_line_raises(rng):
    idx = PointIndex.build(_plane(rng))
    with pytest.raises(NotMeasurable, match="too short"):
        refine_line(idx, RefLine((0.0, 0.0), (0.03, 0.0)), MeasureParams())


def test_params_are_checked():
    with pytest.raises(InputDataError):
        MeasureParams(neighbourhood="ball")
    with pytest.raises(InputDataError):
        MeasureParams(fractions=(0.0, 0.5))
    with pytest.raises(InputDataError):
        MeasureParams(min_points=500, n_nearest=300)


def _landing(rng, depth=1.2, before=0.01, after=0.06, n=6000):
    d = rng.uniform(0, 2.5, n)
    lat = rng.uniform(-0.1, 0.1, n)
    z = np.where(d < depth, before * d, before * depth + after * (d - depth))
    z += 0.015 * lat + rng.normal(0, 0.003, n)
    return np.column_stack([d, lat, z])


def test_hinge_finds_the_break(rng):
    params = MeasureParams()
    prof = height_profile(PointIndex.build(_landing(rng)), (0.0, 0.0), (1.0, 0.0), params)
    br = find_break(prof, 0.0, params, 0.02)
    assert br.found and br.d_m == pytest.approx(1.2, abs=0.02)
    assert br.slope_before == pytest.approx(0.01, abs=2e-3)
    assert br.slope_after == pytest.approx(0.06, abs=3e-3)


def test_paper_monitor_stays_on_the_profile(rng):
    """The paper's consecutive-slope monitor (kept for comparison) ends inside the data."""
    params = MeasureParams(break_method="paper")
    prof = height_profile(PointIndex.build(_landing(rng)), (0.0, 0.0), (1.0, 0.0), params)
    br = find_break(prof, 0.0, params, 0.02)
    assert prof.d[0] <= br.d_m <= prof.end_m


def test_no_break_runs_to_the_end(rng):
    params = MeasureParams()
    prof = height_profile(PointIndex.build(_landing(rng, after=0.01)), (0.0, 0.0), (1.0, 0.0),
                          params)
    br = find_break(prof, 0.0, params, 0.02)
    assert not br.found and br.d_m == pytest.approx(2.5, abs=0.05)
    assert br.slope_before == pytest.approx(0.01, abs=2e-3)


def test_gap_ends_the_profile(rng):
    xyz = _landing(rng, depth=3.0)
    xyz = xyz[(xyz[:, 0] < 0.9) | (xyz[:, 0] > 1.3)]  # a trench or a parked bike
    prof = height_profile(PointIndex.build(xyz), (0.0, 0.0), (1.0, 0.0), MeasureParams())
    assert prof.end_m == pytest.approx(0.9, abs=0.02)
