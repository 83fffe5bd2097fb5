"""Where P1-P4 come from: the labels, the geometry, or the geometry when it passes QC."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rampgis.measure import process as proc
from rampgis.measure.params import MeasureParams
from rampgis.synth import sample_ramp_crop

#: What "auto" measures with: a model's labels never end the landing or the gutter pan.
MODEL = MeasureParams(landing_ends_from_labels=False, gutter_ends_from_labels=False)


@pytest.fixture(scope="module")
def ramp():
    r, _ = sample_ramp_crop(seed=19, density_pts_m2=900)
    return r


def test_auto_takes_the_geometry_when_it_passes_qc(ramp):
    auto = proc.process_ramp(ramp, outline_from_labels="auto")
    geo = proc.process_ramp(ramp, outline_from_labels=False, params=MODEL)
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
    lab = proc.process_ramp(ramp, outline_from_labels=True, params=MODEL)
    assert auto.record["outline"] == "labels"
    assert auto.record["measurements"] == lab.record["measurements"]
    assert auto.geometry.qc.passed


def test_bad_mode(ramp):
    with pytest.raises(ValueError, match="auto"):
        proc.process_ramp(ramp, outline_from_labels="sometimes")


def test_model_labels_do_not_end_the_landing(ramp):
    """A crop that ends inside the landing, whose landing is labeled only part of the
    way: human labels end the landing there, a model's do not (no depth is invented;
    the landing runs past the crop)."""
    from rampgis.ramp import Component

    c = proc.process_ramp(ramp).geometry.corners_m
    top = (c[0, :2] + c[1, :2]) / 2
    away = top - (c[2, :2] + c[3, :2]) / 2
    away /= np.linalg.norm(away)
    depth = (ramp.xyz_m[:, :2] - top) @ away
    keep = depth < 1.5                      # the crop ends 1.5 m into the landing
    tile = ramp.tile.subset(keep)
    lab = tile.classification
    lab[(lab == int(Component.LANDING)) & (depth[keep] > 0.6)] = 2
    short = type(ramp).from_tile(tile, ramp_id="short")
    human = proc.process_ramp(short).record
    model = proc.process_ramp(short, outline_from_labels=True, params=MODEL).record
    assert human["measurements"]["L2"] is not None
    assert abs(human["measurements"]["L2"] - 0.6 / 0.0254) < 4.0
    assert model["measurements"]["L2"] is None
    assert model["lower_bounds"]["L2"] > 1.3 / 0.0254
