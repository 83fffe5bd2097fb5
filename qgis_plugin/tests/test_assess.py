"""Assess point-cloud tiles: runs ``rampgis assess``, loads the inventory, can be cancelled."""

from __future__ import annotations

import os
import threading
import time

import pytest
from rampgis_qgis.logic.process import process_group_alive


def test_assess_writes_and_loads_the_inventory(tile_data, provider, project, tmp_path):
    import processing
    from qgis.core import QgsProcessingFeedback

    class Feedback(QgsProcessingFeedback):
        def __init__(self):
            super().__init__()
            self.infos, self.progress = [], []
            self.progressChanged.connect(self.progress.append)

        def pushInfo(self, info):  # noqa: N802
            self.infos.append(info)

        def pushConsoleInfo(self, info):  # noqa: N802
            self.infos.append(info)

    out = tmp_path / "street.gpkg"
    fb = Feedback()
    res = processing.run("rampgis:assess", {
        "TILES": [str(tile_data.tile)], "RULES": 0, "LABELS_FROM_CLASSIFICATION": True,
        "WORKERS": 1, "OUTPUT": str(out)}, feedback=fb)
    assert res["OUTPUT"] == str(out) and out.is_file()
    assert res["RAMPS"] == tile_data.n_truth and res["FAILED_TILES"] == 0
    assert any("tile(s) done" in x for x in fb.infos), fb.infos
    assert fb.progress and fb.progress[-1] == 100
    group = project.layerTreeRoot().findGroup("street")
    assert group is not None
    names = [n.layer().name() for n in group.findLayers()]
    assert {"ramps", "corners", "measure_lines", "detections", "tiles"} <= set(names)
    ramps = next(n.layer() for n in group.findLayers() if n.layer().name() == "ramps")
    assert ramps.featureCount() == tile_data.n_truth
    assert ramps.renderer().type() == "categorizedSymbol"
    assert ramps.renderer().classAttribute() == "status"


def test_a_missing_tile_is_a_processing_error(tile_data, provider, project, tmp_path):
    import processing
    from qgis.core import QgsProcessingException

    with pytest.raises(QgsProcessingException, match="rampgis"):
        processing.run("rampgis:assess", {"TILES": [str(tmp_path / "missing.laz")],
                                           "LABELS_FROM_CLASSIFICATION": True,
                                           "OUTPUT": str(tmp_path / "x.gpkg")})


def test_cancel_stops_a_running_assessment(tile_data, provider, project, tmp_path):
    import processing
    from qgis.core import QgsProcessingFeedback

    pids: list[int] = []

    class Feedback(QgsProcessingFeedback):
        def pushDebugInfo(self, info):  # noqa: N802
            if info.startswith("started process "):
                pids.append(int(info.split()[-1]))
                threading.Timer(1.0, self.cancel).start()  # once rampgis is running

    tiles = tmp_path / "tiles"
    tiles.mkdir()
    for i in range(4):  # more work than a second: the run is stopped midway
        os.link(tile_data.tile, tiles / f"tile_{i:03d}.laz")
    fb = Feedback()
    t0 = time.monotonic()
    res = processing.run("rampgis:assess", {
        "FOLDER": str(tiles), "LABELS_FROM_CLASSIFICATION": True, "WORKERS": 2,
        "OUTPUT": str(tmp_path / "canceled.gpkg")}, feedback=fb)
    elapsed = time.monotonic() - t0
    assert fb.isCanceled() and pids
    assert elapsed < 8.0, elapsed
    assert not process_group_alive(pids[0]), "rampgis or one of its workers still runs"
    with pytest.raises(ProcessLookupError):
        os.kill(pids[0], 0)
    assert res["RAMPS"] is None
    assert project.layerTreeRoot().findGroup("canceled") is None
