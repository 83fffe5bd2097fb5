"""Open ramp report: ``rampgis report --ramp ID`` writes a one-page PDF (not opened here)."""

from __future__ import annotations

import re
import sqlite3

import pytest


def _first_ramp_id(path) -> str:
    con = sqlite3.connect(path)
    try:
        return con.execute("SELECT ramp_id FROM ramps ORDER BY fid LIMIT 1").fetchone()[0]
    finally:
        con.close()


def test_report_writes_one_page(data, provider, tmp_path):
    import processing
    from qgis.core import QgsProcessingFeedback

    infos = []

    class Feedback(QgsProcessingFeedback):
        def pushInfo(self, info):  # noqa: N802
            infos.append(info)

    ramp_id = _first_ramp_id(data.inventory)
    out = tmp_path / f"{ramp_id}.pdf"
    res = processing.run("rampgis:openreport", {"INPUT": str(data.inventory),
                                                "RAMP_ID": ramp_id, "OUTPUT": str(out)},
                         feedback=Feedback())
    assert res["OUTPUT"] == str(out)
    body = out.read_bytes()
    assert body.startswith(b"%PDF")
    assert len(re.findall(rb"/Type\s*/Page(?![s\w])", body)) == 1
    assert any("not opened (headless)" in x for x in infos)


def test_unknown_ramp_is_a_processing_error(data, provider, tmp_path):
    import processing
    from qgis.core import QgsProcessingException

    with pytest.raises(QgsProcessingException, match="rampgis failed"):
        processing.run("rampgis:openreport", {"INPUT": str(data.inventory),
                                              "RAMP_ID": "no_such_ramp",
                                              "OUTPUT": str(tmp_path / "x.pdf")})
