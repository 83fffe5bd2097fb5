"""The shipped detector on worlds it must hold up in: hard negatives, no intensity,
other scanners; and its calibration.

Tiles are 36 m scenes of seeds the training never used (training: 20000-21199,
calibration: 30000-31199, bench test: 40000-41199).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import geopandas as gpd
import numpy as np
import pytest

from rampgis.detect import Detector, detect_tile
from rampgis.detect.metrics import evaluate_boxes
from rampgis.synth.worlds import WORLDS, generate_world_scene

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def shipped():
    return Detector.load("detector")


def _boxes(frame) -> np.ndarray:
    return np.array([g.bounds for g in frame.geometry]).reshape(-1, 4)


def test_shipped_weights_are_calibrated_and_monotone(shipped):
    cal = shipped.calibration
    assert cal is not None
    assert 0.0 < cal.threshold < 1.0 and cal.target_precision >= 0.95
    grid = np.linspace(0.0, 1.0, 1001)
    assert np.all(np.diff(cal(grid)) > 0)
    assert shipped.default_threshold == cal.threshold
    assert {"worlds", "n_detections"} <= set(cal.info)


@pytest.fixture(scope="module")
def driveways(tmp_path_factory):
    """A ramp-free residential street: driveway aprons, flareless curb cuts, alleys."""
    w = replace(WORLDS["mx9_x_pair-ramp_free"], density_pts_m2=(400.0, 600.0))
    out = tmp_path_factory.mktemp("driveways")
    res = generate_world_scene(out, w, seed=61001, n_tiles=1, tile_size_m=48.0)
    return res


def test_driveway_aprons_and_curb_cuts_give_no_ramp(driveways, shipped):
    from rampgis.synth.surfaces import build_street_scene

    scene = build_street_scene(61001, n_tiles=1, tile_size_m=48.0, style="ramp_free")
    assert not scene.ramps
    kinds = {type(f).__name__ for f in scene._features} | (
        {"Driveway"} if scene._driveways else set())
    assert kinds & {"Driveway", "CurbCut", "AlleyEntrance"}
    dets = detect_tile(driveways.unlabeled_tiles[0], weights=shipped)
    assert len(dets) == 0, dets[["score"]]


@pytest.mark.parametrize(("name", "seed"), [("multibeam_32-downtown", 61011),
                                            ("perpendicular_pair-residential", 61012)])
def test_other_scanners_and_no_intensity_still_detect(tmp_path, shipped, name, seed, caplog):
    w = replace(WORLDS[name], intensity=(0.0, 0.0, 1.0), density_pts_m2=(300.0, 500.0))
    res = generate_world_scene(tmp_path, w, seed=seed, n_tiles=1, tile_size_m=60.0)
    truth = gpd.read_file(res.truth_gpkg, layer="truth_ramps")
    assert len(truth) >= 2
    with caplog.at_level(logging.WARNING):
        dets = detect_tile(res.unlabeled_tiles[0], weights=shipped)
    assert "no intensity" in caplog.text
    m = evaluate_boxes(_boxes(dets), dets["score"].to_numpy(), _boxes(truth))
    assert m.recall >= 0.75, m
    assert m.fp <= 1, m
