"""The learned path: shipped detector and segmenter on one small unlabeled tile."""

from __future__ import annotations

from collections import Counter

import geopandas as gpd

from rampgis.pipeline import assess

from .conftest import match_truth


def test_shipped_models_find_the_truth_ramps(scene, tmp_path, capsys):
    out = tmp_path / "ramps.gpkg"
    summary = assess([scene.unlabeled], out, workers=1, progress=False)
    assert summary.exit_code == 0
    assert {"read", "detect", "crop", "segment", "measure"} <= set(summary.stage_s)
    ramps = gpd.read_file(out, layer="ramps")
    dets = gpd.read_file(out, layer="detections")
    assert Counter(ramps["ramp_id"]).most_common(1)[0][1] == 1
    assert set(ramps["ramp_id"]) <= set(dets["ramp_id"].dropna())
    assert ramps["detection_score"].notna().all()
    matched = match_truth(ramps, scene.truth, 1.5 / scene.unit_m)
    found = sum(len(v) == 1 for v in matched.values())
    agree = sum(len(v) == 1 and ramps["status"].iloc[v[0]] == st
                for v, st in zip(matched.values(), scene.truth["status"], strict=True))
    with capsys.disabled():
        print(f"\nshipped models: {found}/{len(scene.truth)} truth ramps found, "
              f"{len(ramps)} measured, {agree} with the truth's status; "
              + ", ".join(f"{k} {v:.1f}s" for k, v in summary.stage_s.items()))
    assert found >= 1


def test_a_streamed_tile_gives_the_same_inventory(scene, tmp_path):
    """A tile over ``max_points_in_memory`` is never loaded whole (detection streams it,
    crops are read box by box) and gives the same ramps, values and detections."""
    import numpy as np

    from rampgis.rules import SUBFEATURES

    whole, streamed = tmp_path / "whole.gpkg", tmp_path / "streamed.gpkg"
    a = assess([scene.unlabeled], whole, workers=1, progress=False)
    b = assess([scene.unlabeled], streamed, workers=1, progress=False, max_points_in_memory=1000)
    assert a.exit_code == b.exit_code == 0
    assert "read" in a.stage_s and "read" not in b.stage_s  # never read whole
    ra = gpd.read_file(whole, layer="ramps").sort_values("ramp_id").reset_index(drop=True)
    rb = gpd.read_file(streamed, layer="ramps").sort_values("ramp_id").reset_index(drop=True)
    assert len(ra) >= 1
    assert list(ra["ramp_id"]) == list(rb["ramp_id"])
    assert list(ra["status"]) == list(rb["status"])
    cols = [k for k in SUBFEATURES if k in ra.columns]
    np.testing.assert_allclose(ra[cols].to_numpy(float), rb[cols].to_numpy(float),
                               atol=1e-6, equal_nan=True)
    da = gpd.read_file(whole, layer="detections").sort_values("det_id")
    db = gpd.read_file(streamed, layer="detections").sort_values("det_id")
    np.testing.assert_allclose(da["score"], db["score"], atol=1e-4)
    ta = gpd.read_file(whole, layer="tiles")
    tb = gpd.read_file(streamed, layer="tiles")
    assert list(ta["n_points"]) == list(tb["n_points"])
