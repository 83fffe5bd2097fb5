import io

import laspy
import numpy as np
import pyproj
import pytest

from rampgis.errors import CRSError, LasReadError, RampgisError, UnitError
from rampgis.io import PointTile, crs_units, iter_chunks, parse_crs, read_tile, write_tile
from rampgis.units import US_SURVEY_FOOT_M


def _tile(rng, n=2000, crs="EPSG:2226", origin=(6_480_000.0, 1_868_000.0, 100.0)) -> PointTile:
    c = parse_crs(crs)
    u = crs_units(c)
    xyz = rng.uniform([0, 0, 0], [10, 8, 0.5], size=(n, 3))
    return PointTile(
        xyz_m=xyz,
        intensity=rng.integers(1, 60000, n).astype(np.uint16),
        classification=rng.choice([2, 120, 121, 122], n).astype(np.uint8),
        crs=c,
        origin=np.array(origin),
        horizontal_unit_m=u.horizontal_unit_m,
        vertical_unit_m=u.vertical_unit_m,
        source="test",
    )


@pytest.mark.parametrize("laz", [True, False])
def test_bytesio_roundtrip(rng, laz):
    t = _tile(rng)
    buf = io.BytesIO()
    buf.name = "x.laz" if laz else "x.las"
    write_tile(t, buf)
    buf.seek(0)
    r = read_tile(buf)
    assert r.crs.to_epsg() == 2226
    assert np.isclose(r.horizontal_unit_m, US_SURVEY_FOOT_M)
    np.testing.assert_allclose(r.to_crs_coords(r.xyz_m), t.to_crs_coords(t.xyz_m), atol=1e-3)
    np.testing.assert_array_equal(r.classification, t.classification)
    np.testing.assert_array_equal(r.intensity, t.intensity)


def test_feet_tile_is_metres_inside(rng, tmp_path):
    t = _tile(rng)
    p = tmp_path / "ft.laz"
    write_tile(t, p)
    r = read_tile(p)
    # local coordinates are metres: the extent is the 10 m x 8 m we wrote
    ext = r.xyz_m.max(0) - r.xyz_m.min(0)
    assert 9.9 < ext[0] < 10.01 and 7.9 < ext[1] < 8.01


def test_chunks_cover_file_with_one_origin(rng, tmp_path):
    t = _tile(rng, n=5000)
    p = tmp_path / "c.las"
    write_tile(t, p)
    chunks = list(iter_chunks(p, chunk_points=1000))
    assert [len(c) for c in chunks] == [1000] * 5
    assert all((c.origin == chunks[0].origin).all() for c in chunks)
    whole = read_tile(p, chunk_points=777)
    np.testing.assert_allclose(np.concatenate([c.xyz_m for c in chunks]), whole.xyz_m)


def test_bounds_crop(rng, tmp_path):
    t = _tile(rng)
    p = tmp_path / "b.las"
    write_tile(t, p)
    full = read_tile(p)
    xy = full.to_crs_coords(full.xyz_m)[:, :2]
    b = (xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].min() + 5, xy[:, 1].min() + 5)
    part = read_tile(p, bounds=b, chunk_points=300)
    assert 0 < len(part) < len(full)
    pxy = part.to_crs_coords(part.xyz_m)[:, :2]
    assert (pxy[:, 0] <= b[2]).all() and (pxy[:, 1] <= b[3]).all()


def test_no_crs_needs_override(rng, tmp_path):
    t = _tile(rng)
    t.crs = None
    p = tmp_path / "nocrs.las"
    write_tile(t, p)
    with pytest.raises(CRSError, match="--crs"):
        read_tile(p)
    r = read_tile(p, crs="EPSG:32610")
    assert r.horizontal_unit_m == 1.0


def test_unknown_and_geographic_crs(rng, tmp_path):
    with pytest.raises(CRSError, match="unknown CRS"):
        parse_crs("EPSG:999999")
    with pytest.raises(CRSError, match="geographic"):
        crs_units(pyproj.CRS("EPSG:4326"))


def test_compound_crs_vertical_unit():
    c = pyproj.CRS("EPSG:2226+6360")  # zone II ftUS + NAVD88 height ftUS
    u = crs_units(c)
    assert not u.vertical_guessed and np.isclose(u.vertical_unit_m, US_SURVEY_FOOT_M)
    c2 = pyproj.CRS("EPSG:26910+5703")  # UTM metres + NAVD88 metres
    assert crs_units(c2).vertical_unit_m == 1.0


def test_bad_files(tmp_path):
    missing = tmp_path / "nope.las"
    with pytest.raises(LasReadError, match="no such file"):
        read_tile(missing)
    empty = tmp_path / "empty.las"
    empty.write_bytes(b"")
    with pytest.raises(LasReadError, match="empty"):
        read_tile(empty)
    text = tmp_path / "text.las"
    text.write_text("x,y,z\n1,2,3\n")
    with pytest.raises(LasReadError, match="not a readable LAS"):
        read_tile(text)
    with pytest.raises(OSError):  # callers can catch the built-in
        read_tile(text)


def test_truncated_file(rng, tmp_path):
    t = _tile(rng, n=20000)
    p = tmp_path / "full.laz"
    write_tile(t, p)
    cut = tmp_path / "cut.laz"
    cut.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    with pytest.raises(RampgisError, match="cut.laz"):
        read_tile(cut)


def test_absurd_units(rng, tmp_path):
    t = _tile(rng, n=10, crs="EPSG:32610", origin=(500000.0, 4000000.0, 0.0))
    t.xyz_m[0, 0] = 200_000.0  # a 200 km wide "tile"
    p = tmp_path / "absurd.las"
    write_tile(t, p)
    with pytest.raises(UnitError, match="unit is probably wrong"):
        read_tile(p)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_zero_points_file(tmp_path, suffix):
    from rampgis.io import read_boxes

    h = laspy.LasHeader(point_format=6, version="1.4")
    h.add_crs(pyproj.CRS("EPSG:2226"))
    p = tmp_path / f"zero{suffix}"
    laspy.LasData(h).write(str(p))
    with pytest.raises(LasReadError, match="no points"):
        read_tile(p)
    for allow_empty in (False, True):
        with pytest.raises(LasReadError, match=f"zero{suffix}: no points"):
            read_boxes(p, [(0.0, 0.0, 1.0, 1.0)], allow_empty=allow_empty)


def test_no_intensity_becomes_none(rng, tmp_path):
    t = _tile(rng)
    t.intensity = np.zeros(len(t), np.uint16)
    p = tmp_path / "noint.las"
    write_tile(t, p)
    assert read_tile(p).intensity is None


@pytest.mark.real
def test_real_crop_reads_in_metres(real_crop_copy):
    t = read_tile(real_crop_copy)
    assert t.crs.to_epsg() in (2226, 2227)
    assert np.isclose(t.horizontal_unit_m, US_SURVEY_FOOT_M)
    ext = t.xyz_m.max(0) - t.xyz_m.min(0)
    assert 3.0 < ext[0] < 12.0  # ~20 ft crops, in metres


def test_read_boxes_is_read_tile_per_box_in_one_pass(tmp_path, rng):
    from rampgis.io import read_boxes

    xy = rng.uniform(0, 20, (5000, 2))
    xyz = np.column_stack([xy, rng.normal(0, 1, 5000)])
    tile = PointTile(xyz_m=xyz, intensity=rng.integers(1, 60000, 5000).astype(np.uint16),
                     classification=np.full(5000, 2, np.uint8), crs=parse_crs("EPSG:32610"),
                     origin=np.array([500000.0, 4200000.0, 0.0]))
    path = tmp_path / "t.laz"
    write_tile(tile, path)
    boxes = [(500002.0, 4200002.0, 500008.0, 4200006.0), (500005.0, 4200005.0, 500019.0, 4200019.0)]
    both = read_boxes(path, boxes, chunk_points=700)
    for box, got in zip(boxes, both, strict=True):
        one = read_tile(path, bounds=box)
        assert np.array_equal(got.xyz_m, one.xyz_m)
        assert np.array_equal(got.intensity, one.intensity)
    with pytest.raises(LasReadError, match="inside the requested bounds"):
        read_boxes(path, [boxes[0], (0.0, 0.0, 1.0, 1.0)])


@pytest.mark.parametrize("crs", ["EPSG:32610", "EPSG:2226"])
def test_read_boxes_equals_the_full_read_masked_points_on_the_edges_included(tmp_path, crs):
    """The raw-integer prefilter drops no point of a box, even points lying exactly on
    its edges, and converts them to the same bits as the full read."""
    from rampgis.io import read_boxes

    c = parse_crs(crs)
    u = crs_units(c).horizontal_unit_m
    g = np.arange(0, 40) * 0.25  # a 0.25 CRS-unit grid: box edges fall on points
    x, y = np.meshgrid(g, g)
    n = x.size
    origin = np.array([500000.0, 4200000.0, 10.0])
    tile = PointTile(xyz_m=np.column_stack([x.ravel() * u, y.ravel() * u, np.zeros(n)]),
                     intensity=np.arange(n, dtype=np.uint16) + 1,
                     classification=np.full(n, 2, np.uint8), crs=c, origin=origin,
                     horizontal_unit_m=u, vertical_unit_m=u)
    path = tmp_path / "grid.laz"
    write_tile(tile, path)
    full = read_tile(path)
    fxy = full.to_crs_xy(full.xyz_m)
    boxes = [(origin[0] + 1.0, origin[1] + 2.0, origin[0] + 3.5, origin[1] + 4.25),
             (origin[0] + 9.0, origin[1] + 0.0, origin[0] + 9.75, origin[1] + 9.75)]
    got = read_boxes(path, boxes, chunk_points=333)
    for box, part in zip(boxes, got, strict=True):
        m = (fxy[:, 0] >= box[0]) & (fxy[:, 1] >= box[1]) & (fxy[:, 0] <= box[2]) & (
            fxy[:, 1] <= box[3])
        assert m.sum() == len(part) > 0
        assert np.array_equal(part.xyz_m, full.xyz_m[m])
        assert np.array_equal(part.intensity, full.intensity[m])
    if crs == "EPSG:32610":  # in metres the grid's coordinates are exact: 11 x 10 points
        assert len(got[0]) == 11 * 10
    empty, shifted = read_boxes(path, [(0.0, 0.0, 1.0, 1.0), boxes[0]], allow_empty=True,
                                origin=origin)
    assert len(empty) == 0 and empty.xyz_m.shape == (0, 3)
    np.testing.assert_allclose(shifted.to_crs_xy(shifted.xyz_m), fxy[
        (fxy[:, 0] >= boxes[0][0]) & (fxy[:, 1] >= boxes[0][1]) & (fxy[:, 0] <= boxes[0][2])
        & (fxy[:, 1] <= boxes[0][3])], atol=1e-9)


def test_read_tile_fills_one_array_the_same_as_chunked_reads(tmp_path, rng):
    t = _tile(rng, n=5000)
    path = tmp_path / "t.laz"
    write_tile(t, path)
    whole = read_tile(path, chunk_points=777)
    parts = list(iter_chunks(path, chunk_points=777, warn_units=False))
    assert np.array_equal(whole.xyz_m, np.concatenate([p.xyz_m for p in parts]))
    assert np.array_equal(whole.intensity, np.concatenate([p.intensity for p in parts]))
    assert np.array_equal(whole.classification,
                          np.concatenate([p.classification for p in parts]))
    xy = whole.to_crs_xy(whole.xyz_m)
    assert np.array_equal(xy, whole.to_crs_coords(whole.xyz_m)[:, :2])


def test_laz_backend_is_single_threaded_only_in_one_thread_processes(monkeypatch, tmp_path, rng):
    from rampgis.io.las import laz_backend

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert laz_backend() is None
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert laz_backend() is None
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert laz_backend() is laspy.LazBackend.Lazrs
    t = _tile(rng, n=3000)
    write_tile(t, tmp_path / "t.laz")
    one = read_tile(tmp_path / "t.laz")
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert np.array_equal(one.xyz_m, read_tile(tmp_path / "t.laz").xyz_m)


@pytest.mark.parametrize("merge_gap", [0, 7, 50_000])
def test_read_boxes_seeking_runs_of_a_layered_laz_equals_the_whole_pass(tmp_path, rng, monkeypatch,
                                                                       merge_gap):
    """A LAZ 1.4 file's boxes are found from its X, Y layer and read by seeking to the
    runs that hold them: the same points, bits and order as reading every point, for
    runs that cross chunk boundaries, boxes without points and points on box edges."""
    import rampgis.io.las as las

    n = 6000
    # a scan in time order along x: a box's points lie in a few runs of the file
    x = np.sort(rng.uniform(0, 60, n))
    xyz = np.column_stack([x, rng.uniform(0, 10, n), rng.normal(0, 1, n)])
    tile = PointTile(xyz_m=xyz, intensity=np.arange(n, dtype=np.uint16) + 1,
                     classification=rng.integers(0, 20, n).astype(np.uint8),
                     crs=parse_crs("EPSG:32610"), origin=np.array([500000.0, 4200000.0, 0.0]))
    path = tmp_path / "scan.laz"
    write_tile(tile, path)
    o = tile.origin
    boxes = [(o[0] + 10.0, o[1] + 2.0, o[0] + 14.0, o[1] + 8.0),
             (o[0] + 40.0, o[1] - 5.0, o[0] + 52.5, o[1] + 20.0),
             (o[0] + 100.0, o[1], o[0] + 110.0, o[1] + 5.0)]
    monkeypatch.setattr(las, "RUN_MERGE_GAP_POINTS", merge_gap)
    with laspy.open(path) as r:
        runs = las._box_runs(path, r.header, np.asarray(boxes), 500)
    assert runs is not None and runs == sorted(runs)
    decoded = sum(b - a for a, b in runs)
    if merge_gap < 100:  # a default gap bridges this small file in one run
        assert decoded < n / 2 and len(runs) >= 2
    else:
        assert len(runs) == 1
    seek = las.read_boxes(path, boxes, chunk_points=500, allow_empty=True)
    monkeypatch.setattr(las, "_box_runs", lambda *a, **k: None)
    whole = las.read_boxes(path, boxes, chunk_points=500, allow_empty=True)
    assert [len(t) for t in seek] == [len(t) for t in whole]
    assert len(seek[0]) > 0 and len(seek[1]) > 0 and len(seek[2]) == 0
    for a, b in zip(seek, whole, strict=True):
        assert np.array_equal(a.xyz_m, b.xyz_m)
        assert np.array_equal(a.intensity, b.intensity)
        assert np.array_equal(a.classification, b.classification)
        assert np.array_equal(a.origin, b.origin)


def test_read_boxes_with_no_point_in_any_box_gives_empty_tiles(tmp_path, rng):
    from rampgis.io import read_boxes

    t = _tile(rng, n=3000, crs="EPSG:32610", origin=(500000.0, 4200000.0, 0.0))
    path = tmp_path / "t.laz"
    write_tile(t, path)
    far = [(0.0, 0.0, 1.0, 1.0), (10.0, 10.0, 20.0, 20.0)]
    got = read_boxes(path, far, allow_empty=True)
    assert [len(g) for g in got] == [0, 0]
    assert got[0].intensity is not None and got[0].crs == t.crs
    with pytest.raises(LasReadError, match="inside the requested bounds"):
        read_boxes(path, far)


def test_read_boxes_of_a_truncated_laz_names_the_file(rng, tmp_path):
    from rampgis.io import read_boxes

    t = _tile(rng, n=20000, crs="EPSG:32610", origin=(500000.0, 4200000.0, 0.0))
    path = tmp_path / "cut.laz"
    write_tile(t, path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(LasReadError, match="cut.laz"):
        read_boxes(path, [(500001.0, 4200001.0, 500009.0, 4200007.0)], allow_empty=True)


def test_read_boxes_of_a_laz_that_cannot_seek_reads_it_through(tmp_path, rng, monkeypatch):
    """A LAZ whose chunks cannot be sought (no usable chunk table) is read in one pass."""
    import rampgis.io.las as las

    t = _tile(rng, n=4000, crs="EPSG:32610", origin=(500000.0, 4200000.0, 0.0))
    path = tmp_path / "t.laz"
    write_tile(t, path)
    box = [(500001.0, 4200001.0, 500006.0, 4200005.0)]
    want = las.read_boxes(path, box)[0]

    def no_seek(self, pos, whence=0):
        raise laspy.errors.LaspyException("no chunk table")

    monkeypatch.setattr(laspy.LasReader, "seek", no_seek)
    with laspy.open(path) as r:
        assert las._box_runs(path, r.header, np.asarray(box), 1000) is None
    got = las.read_boxes(path, box)[0]
    assert np.array_equal(got.xyz_m, want.xyz_m) and len(got) > 0
