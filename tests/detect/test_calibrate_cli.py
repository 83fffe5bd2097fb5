"""`rampgis calibrate` / calibrate_weights: the calibration lands in the weights' JSON."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rampgis.cli.calibrate import register
from rampgis.detect import Detector
from rampgis.evaluate import detection
from rampgis.evaluate.detection import TileDetections
from rampgis.weights import sha256_file, shipped_path


@pytest.fixture
def weights(tmp_path) -> Path:
    src = shipped_path("detector")
    dst = tmp_path / "det.pt"
    shutil.copy(src, dst)
    meta = json.loads(src.with_suffix(".json").read_text())
    meta.pop("calibration", None)
    dst.with_suffix(".json").write_text(json.dumps(meta))
    return dst


def _fake(monkeypatch, n_true=40, n_false=40):
    rng = np.random.default_rng(0)
    items = []
    for k in range(n_true + n_false):
        true = k < n_true
        b = np.array([[k * 10.0, 0, k * 10.0 + 3, 3]])
        truth = b if true else np.zeros((0, 4))
        s = np.array([rng.uniform(0.5, 0.9) if true else rng.uniform(0.1, 0.6)])
        items.append(TileDetections(Path(f"t{k}.laz"), "w", b, s, truth,
                                    np.ones(len(truth), bool), 0.0036))
    monkeypatch.setattr(detection, "scene_tiles", lambda d: [Path("t.laz")])
    monkeypatch.setattr(detection, "detect_scene", lambda tiles, det, **kw: items)


def test_cli_writes_the_calibration_and_keeps_the_hash(weights, monkeypatch, cli_app, tmp_path):
    _fake(monkeypatch)
    before = sha256_file(weights)
    res = CliRunner().invoke(cli_app(register), ["calibrate", str(weights), "--data",
                                                 str(tmp_path), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "threshold" in res.output
    assert sha256_file(weights) == before
    det = Detector.load(weights)
    assert det.calibration is not None
    assert det.default_threshold == det.calibration.threshold
    raw = np.linspace(0, 1, 50)
    assert np.all(np.diff(det.scores(raw)) > 0)
    np.testing.assert_array_equal(det.scores(raw, calibrated=False), raw)


def test_cli_bad_input(weights, monkeypatch, cli_app, tmp_path):
    app = cli_app(register)
    res = CliRunner().invoke(app, ["calibrate", "detector", "--data", str(tmp_path)])
    assert res.exit_code == 2 and "give a detector .pt file" in res.output
    res = CliRunner().invoke(app, ["calibrate", str(weights), "--data", str(tmp_path / "none"),
                                   "--no-progress"])
    assert res.exit_code == 2 and "no tile_*_unlabeled.laz" in res.output
    _fake(monkeypatch, n_false=0)
    res = CliRunner().invoke(app, ["calibrate", str(weights), "--data", str(tmp_path),
                                   "--no-progress"])
    assert res.exit_code == 2 and "true and false" in res.output
