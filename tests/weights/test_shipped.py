"""The weights shipped in rampgis/weights: present, pinned, documented, and working."""

from __future__ import annotations

import json

import pytest

import rampgis.weights as w


@pytest.mark.parametrize("kind", sorted(w.SHIPPED))
def test_shipped_file_matches_its_pin_and_metadata(kind):
    path = w.shipped_path(kind)
    assert path.is_file(), f"{path} is pinned but missing"
    meta = json.loads(path.with_suffix(".json").read_text())
    assert w.sha256_file(path) == w.SHIPPED[kind] == meta["sha256"]
    assert meta["kind"] == kind
    for key in ("config", "training", "metrics", "rampgis_version", "torch_version"):
        assert meta[key], key
    assert meta["training"]["seed"] is not None
    assert path.stat().st_size < 16 * 2**20


def test_every_kind_is_shipped():
    assert set(w.SHIPPED) == set(w.KINDS)


def test_shipped_segmenter_labels_a_seeded_synthetic_ramp():
    from rampgis.segment.infer import segment_points
    from rampgis.segment.metrics import component_dice
    from rampgis.synth.crop import sample_ramp_crop

    ramp, _ = sample_ramp_crop(seed=4242, density_pts_m2=800)
    assert ramp.tile.intensity is not None
    pred = segment_points(ramp.tile, tta=False)
    dice = component_dice(pred, ramp.labels)
    assert dice[120] > 0.6, dice
