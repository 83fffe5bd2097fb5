"""Tile discovery, the tile index (ownership, overlaps), ramp clusters and ids."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.errors import InputDataError
from rampgis.pipeline.labels import cluster_ramp_points
from rampgis.pipeline.tasks import RunOptions, _grown, geohash, ramp_id_at
from rampgis.pipeline.tiles import TileIndex, TileInfo, discover_tiles, source_names


def _index(*bounds, names=None) -> TileIndex:
    names = names or [f"t{i}.laz" for i in range(len(bounds))]
    return TileIndex(tuple(TileInfo(n, n, b, 10, "WKT") for n, b in zip(names, bounds,
                                                                      strict=True)), "WKT")


def test_discover_lists_las_files_of_folders(tmp_path):
    (tmp_path / "a.laz").write_bytes(b"")
    (tmp_path / "B.LAS").write_bytes(b"")
    (tmp_path / "notes.txt").write_text("")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "c.laz").write_bytes(b"")
    got = discover_tiles([tmp_path, tmp_path / "a.laz"])
    assert [p.name for p in got] == ["B.LAS", "a.laz"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputDataError, match="no LAS/LAZ files found"):
        discover_tiles([tmp_path / "empty"])
    with pytest.raises(InputDataError, match="no such file"):
        discover_tiles([tmp_path / "missing.laz"])


def test_source_names_repeat_only_where_needed(tmp_path):
    assert source_names([tmp_path / "x" / "t.laz", tmp_path / "y" / "u.laz"]) == ["t.laz",
                                                                                  "u.laz"]
    assert source_names([tmp_path / "x" / "t.laz", tmp_path / "y" / "t.laz"]) == ["x/t.laz",
                                                                                  "y/t.laz"]


def test_owner_is_the_containing_tile_then_nearest_centre_then_name():
    idx = _index((0, 0, 10, 10), (10, 0, 20, 10))
    assert idx.owner(4, 5) == "t0.laz"
    assert idx.owner(16, 5) == "t1.laz"
    assert idx.owner(10, 5) == "t0.laz"  # on the shared edge: equal centres distance, by name
    assert idx.owner(25, 5) == "t1.laz"  # outside every footprint: the nearest
    ov = _index((0, 0, 12, 10), (8, 0, 20, 10))
    assert ov.owner(9, 5) == "t0.laz" and ov.owner(11, 5) == "t1.laz"
    same = _index((0, 0, 10, 10), (0, 0, 10, 10), names=["b.laz", "a.laz"])
    assert same.owner(5, 5) == "a.laz"


def test_keep_mask_gives_each_overlap_location_once():
    idx = _index((0, 0, 12, 10), (8, 0, 20, 10))
    xy = np.column_stack([np.linspace(0, 20, 201), np.full(201, 5.0)])
    in0 = xy[:, 0] <= 12
    in1 = xy[:, 0] >= 8
    k0 = idx.keep_mask("t0.laz", xy[in0])
    k1 = idx.keep_mask("t1.laz", xy[in1])
    count = np.zeros(len(xy), int)
    count[np.flatnonzero(in0)[k0]] += 1
    count[np.flatnonzero(in1)[k1]] += 1
    assert (count == 1).all()


def test_clusters_split_ramps_and_drop_specks(rng):
    a = rng.uniform([0, 0], [3, 2], (3000, 2))
    b = rng.uniform([10, 0], [13, 2], (3000, 2))
    speck = rng.uniform([20, 20], [20.2, 20.2], (20, 2))
    other = rng.uniform([0, 5], [13, 6], (500, 2))
    xy = np.vstack([a, b, speck, other])
    cls = np.r_[np.full(6020, 120), np.full(500, 2)].astype(np.uint8)
    cls[:100] = 122
    lab = cluster_ramp_points(xy, cls)
    assert set(lab[:3000]) == {0} and set(lab[3000:6000]) == {1}
    assert set(lab[6000:]) == {-1}


def test_grow_matches_the_detector_crop():
    from rampgis.detect.infer import CROP_GROW_FRACTION, CROP_MIN_MARGIN_M, grow_box

    o = RunOptions()
    assert (o.grow, o.min_margin_m) == (CROP_GROW_FRACTION, CROP_MIN_MARGIN_M)
    box = (100.0, 200.0, 130.0, 212.0)
    assert _grown(box, o, 0.3048) == pytest.approx(
        grow_box(box, CROP_GROW_FRACTION, min_margin=CROP_MIN_MARGIN_M / 0.3048))


def test_ramp_id_is_a_geohash_of_the_centre():
    import pyproj

    crs = pyproj.CRS("EPSG:32610")
    x, y = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(-122.4194,
                                                                                 37.7749)
    assert ramp_id_at(x, y, crs) == geohash(-122.4194, 37.7749, 10)
    assert ramp_id_at(x, y, crs).startswith("9q8yyk8yt")
    assert ramp_id_at(x + 5, y, crs) != ramp_id_at(x, y, crs)


def test_labeled_path_needs_no_torch(scene, tmp_path):
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from rampgis.pipeline.run import run_meta\n"
        "from rampgis.pipeline.tasks import RunOptions, process_tile\n"
        "from rampgis.pipeline.tiles import build_tile_index\n"
        f"p = {str(scene.labeled)!r}\n"
        "o = RunOptions(labels_from_classification=True)\n"
        f"run_meta(o, {str(tmp_path / 'o.gpkg')!r})\n"
        "r = process_tile(p, build_tile_index([p]), o)\n"
        "print(r.status, len(r.ramps), 'torch' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.split() == ["done", str(len(scene.truth)), "False"], out.stderr[-2000:]
