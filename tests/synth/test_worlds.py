"""Scenes written from a named world: the drawn scanner, style and intensity are kept."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from rampgis.io import read_tile
from rampgis.synth.worlds import WORLDS, generate_world_scene


def test_world_scene_records_its_settings_and_drops_intensity(tmp_path):
    w = replace(WORLDS["multibeam_32-residential"], intensity=(0.0, 0.0, 1.0),
                density_pts_m2=(150.0, 200.0))
    res = generate_world_scene(tmp_path / "a", w, seed=11, n_tiles=1, tile_size_m=30.0)
    meta = json.loads(res.ramps_json.read_text())
    assert meta["world"] == "multibeam_32-residential"
    assert meta["style"] == "residential" and meta["intensity"] is False
    assert meta["scanner"]["pattern"] == "multibeam"
    tile = read_tile(res.unlabeled_tiles[0])
    assert len(tile) > 1000 and not np.any(tile.intensity)


def test_world_scene_8bit_intensity_and_same_seed_same_bytes(tmp_path):
    w = replace(WORLDS["perpendicular_pair-downtown"], intensity=(0.0, 1.0, 0.0),
                density_pts_m2=(150.0, 200.0))
    a = generate_world_scene(tmp_path / "a", w, seed=5, n_tiles=1, tile_size_m=30.0)
    b = generate_world_scene(tmp_path / "b", w, seed=5, n_tiles=1, tile_size_m=30.0)
    assert a.tiles[0].read_bytes() == b.tiles[0].read_bytes()
    tile = read_tile(a.tiles[0])
    assert 0 < tile.intensity.max() <= 255
    assert json.loads(a.ramps_json.read_text())["style"] == "downtown"


def test_cli_world_option_and_unknown_world(tmp_path, cli_app):
    from typer.testing import CliRunner

    from rampgis.cli.synth import register

    app = cli_app(register)
    res = CliRunner().invoke(app, ["synth", str(tmp_path / "bad"), "--world", "mars",
                                   "--no-progress"])
    assert res.exit_code == 2
    assert "unknown world 'mars'" in res.output and "multibeam_32-downtown" in res.output
    res = CliRunner().invoke(app, ["synth", str(tmp_path / "ok"), "--world",
                                   "mx9_x_pair-ramp_free", "--tile-size", "30", "--seed", "3",
                                   "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "0 ramp(s)" in res.output
    meta = json.loads((tmp_path / "ok" / "ramps.json").read_text())
    assert meta["world"] == "mx9_x_pair-ramp_free" and meta["style"] == "ramp_free"
