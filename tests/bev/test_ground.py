"""Ground estimate: follows grades and curb steps, ignores cars; streams; bad input."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.bev.ground import GroundAccumulator, GroundModel, street_level_mask
from rampgis.errors import InputDataError


def _plane(rng, n=20000, size=30.0, grade=0.06):
    xy = rng.uniform(0, size, (n, 2))
    z = 12.0 + grade * xy[:, 0] + rng.normal(0, 0.005, n)
    return np.column_stack([xy, z])


def test_follows_a_six_percent_grade(rng):
    pts = _plane(rng)
    g = GroundModel.from_points(pts)
    qx, qy = rng.uniform(2, 28, (2, 200))
    err = g.height_at(qx, qy) - (12.0 + 0.06 * qx)
    assert np.abs(err).max() < 0.05
    assert np.abs(g.height_above(pts)).max() < 0.08


def test_follows_a_curb_step(rng):
    xy = rng.uniform(0, 20, (20000, 2))
    z = np.where(xy[:, 1] > 10.0, 0.15, 0.0)  # sidewalk 15 cm above the road
    g = GroundModel.from_points(np.column_stack([xy, z]))
    assert abs(g.height_at(10.0, 5.0) - 0.0) < 0.02
    assert abs(g.height_at(10.0, 15.0) - 0.15) < 0.02
    # every point, road, curb or sidewalk, is street level
    assert street_level_mask(g.height_above(np.column_stack([xy, z]))).all()


def test_street_mask_drops_a_car_but_keeps_the_road_under_it(rng):
    road = _plane(rng, grade=0.0)
    car = np.column_stack([rng.uniform(10, 14.5, 3000), rng.uniform(10, 12, 3000),
                           12.0 + rng.uniform(0.35, 1.5, 3000)])
    pts = np.concatenate([road, car])
    g = GroundModel.from_points(pts)
    keep = street_level_mask(g.height_above(pts))
    assert keep[: len(road)].all()
    assert not keep[len(road):][car[:, 2] > 12.55].any()
    assert abs(g.height_at(12.0, 11.0) - 12.0) < 0.03


def test_empty_cells_take_the_nearest_value(rng):
    pts = _plane(rng, grade=0.0)
    pts = pts[(pts[:, 0] < 10) | (pts[:, 0] > 16)]  # a 6 m scan shadow
    g = GroundModel.from_points(pts)
    assert abs(g.height_at(13.0, 15.0) - 12.0) < 0.03


def test_chunks_give_the_same_model(rng):
    pts = _plane(rng)
    acc = GroundAccumulator()
    for part in np.array_split(pts, 7):
        acc.update(part)
    a, b = acc.finish(), GroundModel.from_points(pts)
    assert a.grid == b.grid
    np.testing.assert_array_equal(a.heights_m, b.heights_m)


def test_bad_input_is_named():
    acc = GroundAccumulator(source="t.laz")
    with pytest.raises(InputDataError, match="t.laz.*no points"):
        acc.finish()
    with pytest.raises(InputDataError, match="t.laz.*NaN"):
        acc.update(np.array([[0.0, np.nan, 1.0]]))
    with pytest.raises(InputDataError, match="odd"):
        GroundAccumulator(window_cells=4)


def test_sliced_passes_equal_whole_ones(rng, monkeypatch):
    """from_points and height_above go a slice of points at a time: the same model and
    the same heights as one update and one interpolation of every point."""
    import rampgis.bev.ground as ground_mod
    from rampgis.io.tile import chunk_slices

    pts = _plane(rng, n=30000)
    acc = GroundAccumulator()
    acc.update(pts)
    whole = acc.finish()
    want = pts[:, 2] - whole.height_at(pts[:, 0], pts[:, 1])
    monkeypatch.setattr(ground_mod, "chunk_slices", lambda n: chunk_slices(n, 4099))
    sliced = GroundModel.from_points(pts)
    np.testing.assert_array_equal(sliced.heights_m, whole.heights_m)
    np.testing.assert_array_equal(sliced.height_above(pts), want)
    assert sliced.height_above(pts[:0]).shape == (0,)
