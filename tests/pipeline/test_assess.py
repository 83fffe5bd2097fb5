"""``rampgis.pipeline.assess`` end to end on a small synthetic scene (labeled path)."""

from __future__ import annotations

import shutil
from collections import Counter
from pathlib import Path

import geopandas as gpd
import pytest

from rampgis.pipeline import assess

from .conftest import match_truth, split_tile

TOL_M = 1.0


def _ramps(path: Path) -> gpd.GeoDataFrame:
    return gpd.read_file(path, layer="ramps")


def _tiles(path: Path) -> gpd.GeoDataFrame:
    return gpd.read_file(path, layer="tiles")


def _check_against_truth(out: Path, scene) -> gpd.GeoDataFrame:
    """Every truth ramp found once, measured (not qc_failed), and never compliant where
    the truth fails (statuses at the edge of a limit may differ: review vs definite)."""
    ramps = _ramps(out)
    assert ramps["ramp_id"].is_unique
    matched = match_truth(ramps, scene.truth, TOL_M / scene.unit_m)
    assert all(len(v) == 1 for v in matched.values()), matched
    assert len(ramps) == len(scene.truth)
    for (_, rows), truth_status in zip(matched.items(), scene.truth["status"], strict=True):
        ours = ramps["status"].iloc[rows[0]]
        assert ours in {"compliant", "non_compliant", "review"}
        assert not (ours == "compliant" and truth_status == "non_compliant")
    return ramps


def test_one_tile_finds_every_truth_ramp(scene, tmp_path):
    out = tmp_path / "ramps.gpkg"
    summary = assess([scene.labeled], out, labels_from_classification=True, workers=1,
                     progress=False)
    assert summary.exit_code == 0 and summary.done == ["tile_000.laz"]
    ramps = _check_against_truth(out, scene)
    assert sum(summary.ramps.values()) == len(ramps) == 2
    assert set(summary.stage_s) >= {"read", "cluster", "crop", "measure"}
    tiles = _tiles(out)
    assert tiles["status"].tolist() == ["done"]
    # ramp ids come from the location: the same on another run
    again = tmp_path / "again.gpkg"
    assess([scene.labeled], again, labels_from_classification=True, workers=1, progress=False)
    assert sorted(_ramps(again)["ramp_id"]) == sorted(ramps["ramp_id"])


def test_ramp_across_a_tile_edge_is_measured_once(scene, tmp_path):
    cx = scene.centres()[0, 0]
    paths = split_tile(scene.tile, [cx], tmp_path / "split")
    out = tmp_path / "ramps.gpkg"
    summary = assess([tmp_path / "split"], out, labels_from_classification=True, workers=2,
                     progress=False)
    assert summary.exit_code == 0 and len(summary.done) == len(paths) == 2
    ramps = _check_against_truth(out, scene)
    whole = tmp_path / "whole.gpkg"
    assess([scene.labeled], whole, labels_from_classification=True, workers=1, progress=False)
    assert sorted(ramps["ramp_id"]) == sorted(_ramps(whole)["ramp_id"])


@pytest.mark.parametrize("overlap_m", [2.0, 9.0])
def test_overlapping_tiles_give_no_duplicate(scene, tmp_path, overlap_m):
    cx = scene.centres()[0, 0]
    split_tile(scene.tile, [cx], tmp_path / "overlap", overlap=overlap_m / scene.unit_m)
    out = tmp_path / "ramps.gpkg"
    summary = assess([tmp_path / "overlap"], out, labels_from_classification=True, workers=1,
                     progress=False)
    assert summary.exit_code == 0
    ramps = _check_against_truth(out, scene)
    assert Counter(ramps["ramp_id"]).most_common(1)[0][1] == 1


def test_rerun_after_finish_is_a_no_op(scene, tmp_path):
    out = tmp_path / "ramps.gpkg"
    first = assess([scene.labeled], out, labels_from_classification=True, workers=1,
                   progress=False)
    assert not first.already_complete
    before = out.stat().st_mtime_ns, len(_ramps(out))
    second = assess([scene.labeled], out, labels_from_classification=True, workers=1,
                    progress=False)
    assert second.already_complete and second.exit_code == 0
    assert "already complete" in second.lines()[0]
    assert (out.stat().st_mtime_ns, len(_ramps(out))) == before


def test_resume_runs_only_the_missing_tiles(scene, tmp_path):
    cx = scene.centres()[0, 0]
    a, b = split_tile(scene.tile, [cx], tmp_path / "split")
    out = tmp_path / "ramps.gpkg"
    assess([a, b], out, labels_from_classification=True, workers=1, progress=False)
    full = sorted(_ramps(out)["ramp_id"])
    # forget tile b as if the run had stopped before it
    partial = tmp_path / "partial.gpkg"
    shutil.copy(out, partial)
    import sqlite3

    with sqlite3.connect(partial) as con:
        con.execute("DELETE FROM tiles WHERE source = 'part_1.laz'")
    s = assess([a, b], partial, labels_from_classification=True, workers=1, progress=False)
    assert s.skipped == ["part_0.laz"] and s.done == ["part_1.laz"]
    assert sorted(_ramps(partial)["ramp_id"]) == full


def test_other_rules_on_an_existing_output_ask_for_overwrite(scene, tmp_path):
    from rampgis.errors import RunMismatchError

    out = tmp_path / "ramps.gpkg"
    assess([scene.labeled], out, labels_from_classification=True, workers=1, progress=False)
    with pytest.raises(RunMismatchError, match="--overwrite"):
        assess([scene.labeled], out, rules="ada2010", labels_from_classification=True,
               workers=1, progress=False)
    s = assess([scene.labeled], out, rules="ada2010", labels_from_classification=True,
               workers=1, progress=False, overwrite=True)
    assert s.exit_code == 0 and set(_ramps(out)["rules"]) == {"ada2010"}
