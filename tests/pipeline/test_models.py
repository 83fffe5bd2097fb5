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
