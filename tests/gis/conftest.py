"""Fixtures of the GeoPackage tests: a few processed synthetic ramps and tiles of them."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from shapely.geometry import box

from rampgis.gis.schema import RampRow, TileResult
from rampgis.measure.process import RampResult, process_ramp
from rampgis.synth import sample_ramp_crop

#: UTM 10N near Davis, CA: lon/lat of the ramps are about (-121.74, 38.54).
CRS = "EPSG:32610"
ORIGIN = (609000.0, 4266000.0, 15.0)

RUN_META = {
    "rules": "caltrans",
    "detector_sha256": "d" * 64,
    "segmenter_sha256": "s" * 64,
    "rampgis_version": "0.1.0",
    "parameters": {"score_threshold": 0.5, "tile_overlap_m": 5.0},
    "stages": ["read", "detect", "segment", "measure"],
}


@pytest.fixture(scope="session")
def ramp_results() -> list[RampResult]:
    """Two measured ramps and one that fails quality control (too sparse)."""
    out = []
    for seed, dx, density in ((1, 0.0, 1500.0), (3, 20.0, 1500.0), (2, 40.0, 40.0)):
        ramp, _ = sample_ramp_crop(seed=seed, density_pts_m2=density, crs=CRS,
                                   origin=(ORIGIN[0] + dx, ORIGIN[1], ORIGIN[2]))
        out.append(process_ramp(ramp))
    assert out[-1].record["status"] == "qc_failed"
    assert all(r.record["status"] != "qc_failed" for r in out[:2])
    return out


def make_tile(source: str, results: list[RampResult], *, status: str = "done",
              error: str | None = None) -> TileResult:
    """A tile whose ramps are *results* (ids ``<source>/<i>``), one detection per ramp."""
    rows, dets = [], []
    for i, res in enumerate(results):
        det_id = f"{source}/d{i}"
        rows.append(RampRow(ramp_id=f"{source}/{i}", source=source,
                            detection_score=0.5 + 0.1 * i, result=res, det_id=det_id))
        xs = [c[0] for c in res.record["corners"].values() if c]
        ys = [c[1] for c in res.record["corners"].values() if c]
        dets.append({"det_id": det_id, "score": 0.5 + 0.1 * i, "ramp_id": f"{source}/{i}",
                     "geometry": box(min(xs), min(ys), max(xs), max(ys))})
    return TileResult(source=source, n_points=1000 * (len(results) + 1),
                      footprint=box(ORIGIN[0] - 10, ORIGIN[1] - 10, ORIGIN[0] + 60,
                                    ORIGIN[1] + 10),
                      status=status, error=error, elapsed_s=1.25, ramps=rows,
                      detections=dets, stage_s={"measure": 1.0})


@pytest.fixture
def fast_dir(tmp_path) -> Iterator[Path]:
    """A scratch folder in memory when the system has one (appends fsync on disk)."""
    shm = Path("/dev/shm")
    if shm.is_dir() and os.access(shm, os.W_OK):
        with tempfile.TemporaryDirectory(dir=shm, prefix="rampgis-gis-") as d:
            yield Path(d)
    else:
        yield tmp_path


@pytest.fixture(scope="session")
def tile_maker():
    """The :func:`make_tile` factory."""
    return make_tile


@pytest.fixture(scope="session")
def crs() -> str:
    return CRS


@pytest.fixture
def run_meta() -> dict:
    return {**RUN_META, "parameters": dict(RUN_META["parameters"])}
