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


#: Point Dice per component of the shipped segmenter (no TTA) on seeded synthetic crops at
#: 800 pts/m2 that it never saw; ``nan``: the crop has no such component and none may be
#: predicted.
SHIPPED_DICE = {
    4242: {120: 0.762, 121: float("nan"), 122: 0.770, 123: 0.817, 124: 0.700, 125: 0.684},
    4243: {120: 0.961, 121: 0.960, 122: 0.916, 123: 0.945, 124: 0.883, 125: 0.919},
    9001: {120: 0.940, 121: 0.962, 122: 0.886, 123: 0.931, 124: 0.878, 125: 0.904},
}


@pytest.mark.parametrize("seed", sorted(SHIPPED_DICE))
def test_shipped_segmenter_labels_a_seeded_synthetic_ramp(seed):
    import numpy as np

    from rampgis.segment.infer import segment_points
    from rampgis.segment.metrics import component_dice
    from rampgis.synth.crop import sample_ramp_crop

    ramp, _ = sample_ramp_crop(seed=seed, density_pts_m2=800)
    assert ramp.tile.intensity is not None
    truth = ramp.labels.copy()
    ramp.tile.classification[:] = 2                  # the model sees no labels
    pred = segment_points(ramp.tile, tta=False)
    dice = component_dice(pred, truth)
    for code, want in SHIPPED_DICE[seed].items():
        if np.isnan(want):
            assert np.isnan(dice[code]), (code, dice)
        else:
            assert dice[code] > want - 0.03, (code, dice)
