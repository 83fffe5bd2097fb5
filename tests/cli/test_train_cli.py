"""``rampgis train``: a tiny reproducible run through the command line, and bad --data."""

from __future__ import annotations

import json

import pytest
import typer
from typer.testing import CliRunner

from rampgis.cli.train import register
from rampgis.io import write_tile
from rampgis.synth import sample_ramp_crop


@pytest.fixture
def app(cli_app) -> typer.Typer:
    return cli_app(register)


@pytest.fixture
def synth_dir(tmp_path):
    crops = tmp_path / "data" / "s001" / "crops"
    crops.mkdir(parents=True)
    for seed in (1, 2):
        ramp, _ = sample_ramp_crop(seed=seed, density_pts_m2=300.0)
        write_tile(ramp.tile, crops / f"r{seed}.laz")
    return tmp_path / "data" / "s001"


def test_train_segmenter_tiny_run(app, synth_dir, tmp_path, monkeypatch):
    monkeypatch.delenv("RAMPGIS_REAL_DATA", raising=False)
    out = tmp_path / "w" / "seg.pt"
    args = ["train", "segmenter", "--data", str(synth_dir), "--out", str(out), "--steps", "2",
            "--batch-size", "2", "--n-analytic", "1", "--synth-repeats", "1", "--no-progress"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["kind"] == "segmenter" and meta["training"]["steps"] == 2
    assert "wrote" in res.output


@pytest.mark.parametrize("kind", ["detector", "segmenter"])
def test_bad_data_folder_exits_2(app, tmp_path, kind):
    empty = tmp_path / "empty"
    empty.mkdir()
    for data, message in ((tmp_path / "missing", "not a folder"), (empty, "rampgis synth")):
        res = CliRunner().invoke(
            app, ["train", kind, "--data", str(data), "--out", str(tmp_path / "w.pt")]
        )
        assert res.exit_code == 2
        assert message in res.output


def test_help_lists_both_models(app):
    res = CliRunner().invoke(app, ["train", "--help"])
    assert res.exit_code == 0
    assert "detector" in res.output and "segmenter" in res.output
