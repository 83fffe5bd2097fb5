"""Where P1-P4 come from: the labels, the geometry, or the geometry when it passes QC."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rampgis.measure import process as proc
from rampgis.measure.frame import RampFrame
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


def _geometry_failing(monkeypatch):
    """The planes' corners fail QC (their own outline: ``outline_from_labels=False``)."""
    real = proc.settle_outline

    def failing_geometry(r, geom, params=None, *, outline_from_labels=True):
        g, o = real(r, geom, params, outline_from_labels=outline_from_labels)
        if not outline_from_labels:
            g = dataclasses.replace(g, qc=dataclasses.replace(
                g.qc, passed=False, reasons=["top and bottom edges differ by 20 deg"]))
        return g, o

    monkeypatch.setattr(proc, "settle_outline", failing_geometry)


def test_auto_falls_back_to_the_labels_when_the_geometry_fails_qc(ramp, monkeypatch):
    _geometry_failing(monkeypatch)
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


def _relabel_center(ramp, in_center):
    """A copy of *ramp* whose center ramp (120) is the points *in_center* selects among
    the center and flare points; the others of them go to the flare on their side."""
    from rampgis.ramp import Component

    corners = proc.process_ramp(ramp).geometry.corners_m
    frame = RampFrame.from_corners(corners)
    uv = frame.to_uv(ramp.xyz_m[:, :2])
    q = frame.to_uv(corners[:4, :2])
    mid_u = 0.5 * (q[:, 0].min() + q[:, 0].max())
    lab = ramp.tile.classification.copy()
    movable = np.isin(lab, [int(Component.CENTER), int(Component.LEFT_FLARE),
                            int(Component.RIGHT_FLARE)])
    inside = in_center(uv, q)
    lab[movable & inside] = int(Component.CENTER)
    out = movable & ~inside
    lab[out & (uv[:, 0] < mid_u)] = int(Component.LEFT_FLARE)
    lab[out & (uv[:, 0] >= mid_u)] = int(Component.RIGHT_FLARE)
    tile = ramp.tile.subset(np.ones(len(lab), dtype=bool))
    tile.classification[:] = lab
    return type(ramp).from_tile(tile, ramp_id="relabeled")


def _sheared(corners, deg):
    """*corners* with both sides turned by *deg* about their middles (ends kept)."""
    frame = RampFrame.from_corners(corners)
    q = frame.to_uv(corners[:4, :2])
    mid_v = 0.5 * (q[:, 1].min() + q[:, 1].max())
    q[:, 0] += np.tan(np.radians(deg)) * (q[:, 1] - mid_v)
    out = corners.copy()
    out[:4, :2] = frame.xy(4) + q[:, :1] * frame.u_hat + q[:, 1:] * frame.v_hat
    return out


@pytest.mark.parametrize(("deg", "passes"), [(7.0, True), (12.0, False)])
def test_an_off_square_outline_from_predicted_labels_fails_qc(ramp, monkeypatch, deg,
                                                              passes):
    """The labels' outline a parallelogram ``deg`` off square (the planes' corners
    failing): within MODEL_OUTLINE_MAX_ANGLE_DEV_DEG (10) it passes QC, beyond it QC
    fails saying so. Human labels are held to the geometry's 45 deg only."""
    real = proc.label_outline

    def sheared_outline(xyz, labels, corners):
        o = real(xyz, labels, corners)
        return dataclasses.replace(o, corners_m=_sheared(o.corners_m, deg))

    _geometry_failing(monkeypatch)
    monkeypatch.setattr(proc, "label_outline", sheared_outline)
    auto = proc.process_ramp(ramp, outline_from_labels="auto")
    human = proc.process_ramp(ramp, outline_from_labels=True)
    assert auto.record["outline"] == "labels"
    dev = np.abs(np.asarray(auto.geometry.qc.corner_angles_deg) - 90).max()
    assert abs(dev - deg) < 1.5
    assert human.geometry.qc.passed, human.geometry.qc.reasons
    assert auto.geometry.qc.passed is passes
    square = [r for r in auto.geometry.qc.reasons if "deg from square" in r]
    assert bool(square) is not passes
    if not passes:
        assert "more than 10 deg from square" in square[0]
        assert auto.record["status"] == "qc_failed"


def test_auto_widths_carry_the_labels_disagreement_as_their_error(ramp):
    """The planes' corners measure; the labels' outline, its right side 6 cm further
    out, is a second estimate of that side: C's standard error becomes about
    0.06 / sqrt(2) m (1.67 in), where it is a fraction of an inch when they agree."""
    def wider(uv, q):
        return ((uv[:, 0] > q[:, 0].min()) & (uv[:, 0] < q[:, 0].max() + 0.06)
                & (uv[:, 1] > q[:, 1].min()) & (uv[:, 1] < q[:, 1].max()))

    def same(uv, q):
        return ((uv[:, 0] > q[:, 0].min()) & (uv[:, 0] < q[:, 0].max())
                & (uv[:, 1] > q[:, 1].min()) & (uv[:, 1] < q[:, 1].max()))

    agree = proc.process_ramp(_relabel_center(ramp, same), outline_from_labels="auto")
    apart = proc.process_ramp(_relabel_center(ramp, wider), outline_from_labels="auto")
    assert agree.record["outline"] == apart.record["outline"] == "geometry"
    se0, se1 = (r.record["standard_errors"]["C1"] for r in (agree, apart))
    assert se0 < 0.5
    expected = np.hypot(se0, 0.06 / np.sqrt(2) / 0.0254)
    assert abs(se1 - expected) < 0.35
    # the landing width K, measured between the same sides, carries the same error
    k0, k1 = (r.record["standard_errors"]["K1"] for r in (agree, apart))
    assert k0 is not None and k0 < 0.5
    assert k1 is not None and abs(k1 - se1) < 0.35
    # the value is the planes' either way
    assert abs(agree.record["measurements"]["C1"] - apart.record["measurements"]["C1"]) < 0.6


def test_disagreement_se_counts_only_the_sides_the_labels_show():
    a = np.array([[0, 1.5, 0], [1.2, 1.5, 0], [1.2, 0, 0], [0, 0, 0.0]])
    b = a.copy()
    b[[1, 2], 0] += 0.04
    b[[0, 3], 0] -= 0.10
    both = proc.disagreement_se_m(a, b)
    assert both == pytest.approx({"left": 0.10 / np.sqrt(2), "right": 0.04 / np.sqrt(2)})
    shown = proc.Outline(corners_m=b, moved=True, edges={"right": np.zeros(2)})
    assert proc.disagreement_se_m(a, b, shown) == pytest.approx({"right": 0.04 / np.sqrt(2)})
    assert proc.disagreement_se_m(a, np.full((4, 3), np.nan)) == {}
