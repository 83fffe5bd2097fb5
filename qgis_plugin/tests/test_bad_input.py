"""Bad input in QGIS: a file that is not a rampgis result, a missing or broken rampgis
executable: a clear Processing error each, no hang, nothing half-written."""

from __future__ import annotations

import sqlite3
import time

import pytest


def _not_rampgis(tmp_path):
    """A GeoPackage of parcels: a GeoPackage, but not a rampgis inventory."""
    from qgis.core import (
        QgsCoordinateReferenceSystem,
        QgsCoordinateTransformContext,
        QgsFeature,
        QgsField,
        QgsGeometry,
        QgsVectorFileWriter,
        QgsVectorLayer,
    )
    from qgis.PyQt.QtCore import QVariant

    layer = QgsVectorLayer("Polygon?crs=EPSG:32610", "parcels", "memory")
    layer.dataProvider().addAttributes([QgsField("apn", QVariant.String)])
    layer.updateFields()
    f = QgsFeature(layer.fields())
    f.setGeometry(QgsGeometry.fromWkt("POLYGON((0 0, 1 0, 1 1, 0 0))"))
    f.setAttribute("apn", "1")
    layer.dataProvider().addFeatures([f])
    path = tmp_path / "parcels.gpkg"
    opts = QgsVectorFileWriter.SaveVectorOptions()
    opts.driverName = "GPKG"
    QgsVectorFileWriter.writeAsVectorFormatV3(layer, str(path), QgsCoordinateTransformContext(),
                                              opts)
    assert QgsCoordinateReferenceSystem("EPSG:32610").isValid()
    return path


def test_select_refuses_a_layer_that_is_not_rampgis_ramps(provider, tmp_path):
    import processing
    from qgis.core import QgsProcessingException

    path = _not_rampgis(tmp_path)
    with pytest.raises(QgsProcessingException, match="not a rampgis ramps layer"):
        processing.run("rampgis:selectramps", {"INPUT": f"{path}|layername=parcels",
                                               "OUTPUT": "memory:"})


@pytest.mark.parametrize("alg, extra", [
    ("rampgis:openreport", {"RAMP_ID": "x"}),
    ("rampgis:planvisits", {"START": "-121.74,38.54 [EPSG:4326]"}),
])
def test_report_and_plan_name_the_file_that_is_not_an_inventory(data, provider, tmp_path,
                                                                 alg, extra):
    import processing
    from qgis.core import QgsProcessingException

    path = _not_rampgis(tmp_path)
    out = tmp_path / ("x.pdf" if "report" in alg else "visits.gpkg")
    with pytest.raises(QgsProcessingException, match="layer 'ramps' missing"):
        processing.run(alg, {"INPUT": str(path), "OUTPUT": str(out), **extra})
    assert not out.exists()          # nothing half-written


def test_a_missing_executable_is_one_clear_error(data, provider, tmp_path, monkeypatch):
    import processing
    from qgis.core import QgsProcessingException
    from rampgis_qgis.logic import settings

    old = settings.configured_executable()
    monkeypatch.setenv("RAMPGIS_EXE", str(tmp_path / "nowhere" / "rampgis"))
    monkeypatch.setenv("PATH", str(tmp_path / "empty-path"))
    try:
        settings.set_executable(None)
        with pytest.raises(QgsProcessingException, match="rampgis"):
            processing.run("rampgis:openreport", {"INPUT": str(data.inventory),
                                                  "RAMP_ID": "x",
                                                  "OUTPUT": str(tmp_path / "x.pdf")})
    finally:
        settings.set_executable(old or None)


def test_a_broken_executable_is_a_clear_error_not_a_hang(data, provider, tmp_path,
                                                         monkeypatch):
    import processing
    from qgis.core import QgsProcessingException
    from rampgis_qgis.logic import settings

    broken = tmp_path / "rampgis"
    broken.write_text("#!/bin/sh\necho 'Segmentation fault (core dumped)' >&2\nexit 139\n")
    broken.chmod(0o755)
    old = settings.configured_executable()
    try:
        settings.set_executable(broken)
        t0 = time.monotonic()
        with pytest.raises(QgsProcessingException, match="exit code 139"):
            processing.run("rampgis:openreport", {"INPUT": str(data.inventory),
                                                  "RAMP_ID": "x",
                                                  "OUTPUT": str(tmp_path / "x.pdf")})
        assert time.monotonic() - t0 < 30
    finally:
        settings.set_executable(old or None)
    # the inventory itself is untouched
    con = sqlite3.connect(data.inventory)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    finally:
        con.close()
