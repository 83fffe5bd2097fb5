"""The JSON record (strict JSON, input-CRS corners) and the top-down figure."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from rampgis.errors import OutputError
from rampgis.io import PointTile
from rampgis.io.crs import parse_crs
from rampgis.measure import measure_ramp
from rampgis.measure.plot import plot_ramp
from rampgis.measure.record import build_record
from rampgis.ramp import LabeledRamp
from rampgis.rules import SUBFEATURES, judge, load_rules
from rampgis.units import US_SURVEY_FOOT_M


@pytest.fixture(scope="module")
def measured(ramp_maker):
    r = ramp_maker(seed=31, density=700.0)
    tile = PointTile(xyz_m=r.xyz, intensity=None, classification=r.labels,
                     crs=parse_crs("EPSG:2226"), origin=[6_200_000.0, 2_000_000.0, 40.0],
                     horizontal_unit_m=US_SURVEY_FOOT_M, vertical_unit_m=US_SURVEY_FOOT_M,
                     source="test.laz")
    ramp = LabeledRamp(tile=tile, ramp_id="r31")
    corners = r.corners.copy()
    corners[5] = np.nan  # P6 not found
    qc = SimpleNamespace(passed=True, reasons=[], density_pts_m2=712.3,
                         corner_angles_deg=np.array([90.1, 89.9, 90.0, np.nan]),
                         edge_parallelism_deg=0.4)
    geom = SimpleNamespace(corners_m=corners, qc=qc, labels=r.labels)
    m = measure_ramp(ramp.xyz_m, corners, labels=ramp.labels)
    return ramp, geom, m, judge(m.values, load_rules("caltrans"))


def test_record_is_strict_json_in_the_input_crs(measured):
    ramp, geom, m, verdict = measured
    rec = build_record(ramp, geom, m, verdict)
    text = json.dumps(rec, allow_nan=False)
    back = json.loads(text)
    assert {"ramp_id", "status", "qc", "measurements", "pass", "corners", "rules", "source",
            "rampgis_version", "units"} <= set(back)
    assert back["ramp_id"] == "r31" and back["status"] == verdict.status
    assert list(back["measurements"]) == list(SUBFEATURES)
    assert back["measurements"]["E1"] is None and "P6" in back["notes"]["E1"]
    assert back["corners"]["P6"] is None
    p1_ft = ramp.tile.to_crs_coords(geom.corners_m[0])
    assert back["corners"]["P1"] == pytest.approx(p1_ft.tolist(), abs=1e-3)
    assert back["corners"]["P1"][0] > 6_000_000  # feet, not local metres
    assert back["qc"]["corner_angles_deg"][3] is None
    assert back["crs"] == "EPSG:2226" and back["units"]["slope"] == "percent"
    assert back["lines"]["A2"][0][0] > 6_000_000


def test_record_without_measurements(measured):
    ramp, geom, _, _ = measured
    failed = SimpleNamespace(corners_m=np.full((6, 3), np.nan), qc=SimpleNamespace(
        passed=False, reasons=["density 120 pts/m2 below 500"], density_pts_m2=120.0,
        corner_angles_deg=np.full(4, np.nan), edge_parallelism_deg=np.nan))
    verdict = judge({}, load_rules(), qc_pass=False, qc_reasons=failed.qc.reasons)
    rec = json.loads(json.dumps(build_record(ramp, failed, None, verdict), allow_nan=False))
    assert rec["status"] == "qc_failed" and rec["qc"]["reasons"]
    assert all(v is None for v in rec["measurements"].values())
    assert all("quality control" in rec["notes"][k] for k in SUBFEATURES)


def test_plot_writes_a_png(measured, tmp_path):
    ramp, geom, m, verdict = measured
    out = plot_ramp(ramp, geom, m, tmp_path / "fig" / "r31.png", verdict=verdict)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 20_000


def test_plot_to_an_unwritable_path(measured, tmp_path):
    ramp, geom, m, _ = measured
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError):
        plot_ramp(ramp, geom, m, blocker / "r.png")
