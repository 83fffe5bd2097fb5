"""Where P1-P4 come from: the labels, the geometry, or the geometry when it passes QC."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rampgis.measure import process as proc
from rampgis.synth import sample_ramp_crop


@pytest.fixture(scope="module")
def ramp():
    r, _ = sample_ramp_crop(seed=19, density_pts_m2=900)
    return r


def test_auto_takes_the_geometry_when_it_passes_qc(ramp):
    auto = proc.process_ramp(ramp, outline_from_labels="auto")
    geo = proc.process_ramp(ramp, outline_from_labels=False)
    lab = proc.process_ramp(ramp, outline_from_labels=True)
    assert geo.geometry.qc.passed
    assert auto.record["outline"] == "geometry" and lab.record["outline"] == "labels"
    assert np.allclose(auto.geometry.corners_m, geo.geometry.corners_m)
    assert auto.record["measurements"] == geo.record["measurements"]
    assert not np.allclose(lab.geometry.corners_m[:4], geo.geometry.corners_m[:4])


def test_auto_falls_back_to_the_labels_when_the_geometry_fails_qc(ramp, monkeypatch):
    real = proc.settle_outline

    def failing_geometry(r, geom, params=None, *, outline_from_labels=True):
        g, o = real(r, geom, params, outline_from_labels=outline_from_labels)
        if not outline_from_labels:
            g = dataclasses.replace(g, qc=dataclasses.replace(
                g.qc, passed=False, reasons=["top and bottom edges differ by 20 deg"]))
        return g, o

    monkeypatch.setattr(proc, "settle_outline", failing_geometry)
    auto = proc.process_ramp(ramp, outline_from_labels="auto")
    lab = proc.process_ramp(ramp, outline_from_labels=True)
    assert auto.record["outline"] == "labels"
    assert auto.record["measurements"] == lab.record["measurements"]
    assert auto.geometry.qc.passed


def test_bad_mode(ramp):
    with pytest.raises(ValueError, match="auto"):
        proc.process_ramp(ramp, outline_from_labels="sometimes")
