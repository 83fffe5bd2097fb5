"""Reading an inventory back; a corrupt or foreign file is refused with its name."""

from __future__ import annotations

import sqlite3

import geopandas as gpd
import pyogrio
import pytest
from shapely.geometry import Point

from rampgis.errors import GeoPackageError, RampgisError, RunMismatchError
from rampgis.gis.read import read_layer, read_ramps, validate
from rampgis.gis.schema import LAYERS
from rampgis.gis.write import InventoryWriter


@pytest.fixture
def empty_inventory(fast_dir, crs, run_meta):
    path = fast_dir / "inv.gpkg"
    InventoryWriter(path, crs=crs, run_meta=run_meta).close()
    return path


def test_read_ramps_types(fast_dir, ramp_results, tile_maker, crs, run_meta):
    path = fast_dir / "inv.gpkg"
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        w.write_tile(tile_maker("a.laz", ramp_results))
    df = read_ramps(path)
    assert isinstance(df, gpd.GeoDataFrame) and df.crs.to_epsg() == 32610
    assert str(df["A_pass"].dtype) == "Int64" and str(df["qc_pass"].dtype) == "bool"
    assert df["M_pass"].isna().all()
    assert len(read_ramps(path, where="status = 'qc_failed'")) == 1
    assert str(read_layer(path, "measure_lines")["pass"].dtype) == "Int64"


def test_empty_read(empty_inventory):
    for layer in LAYERS:
        assert len(read_layer(empty_inventory, layer)) == 0
    with pytest.raises(GeoPackageError, match="no layer 'nope'"):
        read_layer(empty_inventory, "nope")


def test_garbage_file_refused(fast_dir, crs, run_meta):
    path = fast_dir / "inv.gpkg"
    path.write_bytes(b"this is not a database\n" * 100)
    for call in (lambda: validate(path), lambda: read_ramps(path),
                 lambda: InventoryWriter(path, crs=crs, run_meta=run_meta)):
        with pytest.raises(GeoPackageError) as err:
            call()
        assert str(path) in str(err.value) and "not a GeoPackage" in str(err.value)
        assert isinstance(err.value, RampgisError) and isinstance(err.value, OSError)


def test_truncated_file_refused(empty_inventory, crs, run_meta):
    data = empty_inventory.read_bytes()
    empty_inventory.write_bytes(data[: len(data) // 3])
    with pytest.raises(GeoPackageError, match=str(empty_inventory)):
        InventoryWriter(empty_inventory, crs=crs, run_meta=run_meta)


def test_missing_file(fast_dir):
    with pytest.raises(GeoPackageError, match="no such GeoPackage"):
        validate(fast_dir / "missing.gpkg")


def test_plain_sqlite_refused(fast_dir):
    path = fast_dir / "plain.gpkg"
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    with pytest.raises(GeoPackageError, match="not a GeoPackage"):
        validate(path)


def test_foreign_geopackage_refused(fast_dir, crs, run_meta):
    path = fast_dir / "other.gpkg"
    gdf = gpd.GeoDataFrame({"name": ["x"]}, geometry=[Point(0, 0)], crs=crs)
    pyogrio.write_dataframe(gdf, path, layer="ramps")
    with pytest.raises(GeoPackageError) as err:
        validate(path)
    assert "layer 'tiles' missing" in str(err.value) and "lacks field(s)" in str(err.value)
    with pytest.raises(GeoPackageError):
        InventoryWriter(path, crs=crs, run_meta=run_meta)
    with InventoryWriter(path, crs=crs, run_meta=run_meta, overwrite=True):
        pass
    assert validate(path)["ramps"] == 0


def test_missing_run_meta_refused(empty_inventory, crs, run_meta):
    con = sqlite3.connect(empty_inventory)
    con.execute("DELETE FROM gpkg_metadata_reference")
    con.execute("DELETE FROM gpkg_metadata")
    con.commit()
    con.close()
    with pytest.raises(RunMismatchError, match="no run metadata"):
        InventoryWriter(empty_inventory, crs=crs, run_meta=run_meta)


def test_output_folder_created(tmp_path, crs, run_meta):
    path = tmp_path / "a" / "b" / "inv.gpkg"
    InventoryWriter(path, crs=crs, run_meta=run_meta).close()
    assert validate(path)["tiles"] == 0
