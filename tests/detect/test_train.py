"""A tiny training run lowers the loss, reproducibly; sampler and augmentation plumbing."""

from __future__ import annotations

import json

import numpy as np
import torch

from rampgis.detect.augment import AugmentConfig, cut_patch, encode_patch, paste
from rampgis.detect.loss import detection_loss
from rampgis.detect.model import build_model
from rampgis.detect.sampler import PatchSampler
from rampgis.detect.train import train_on_sources
from rampgis.weights import load_weights

from .conftest import TINY_CONFIG, TINY_SAMPLER, toy_fine


def test_cut_patch_box_follows_rotation(rng):
    fine = toy_fine(rng, n_ramps=1)
    xs, ys = fine.instance_pixels(1)
    centre = (float(xs.mean()), float(ys.mean()))
    plain = cut_patch(fine, centre, 0.0, False, patch_px=64, pixel_m=0.2, rng=rng)
    quarter = cut_patch(fine, centre, np.pi / 2, False, patch_px=64, pixel_m=0.2, rng=rng)
    (w0, h0), (w1, h1) = (np.diff(b[0].reshape(2, 2), axis=0)[0] for b in (plain.boxes,
                                                                            quarter.boxes))
    assert abs(w0 - h1) < 0.6 and abs(h0 - w1) < 0.6  # a quarter turn swaps the box sides
    assert plain.count.sum() > 0 and plain.mask.any()
    # the ramp's mask lies inside its box
    r, c = np.nonzero(plain.mask)
    b = plain.boxes[0]
    assert c.min() >= np.floor(b[0]) and c.max() < np.ceil(b[2]) + 1


def test_paste_replaces_and_keeps_targets(rng):
    base = cut_patch(toy_fine(rng, n_ramps=0), (8.0, 8.0), 0.3, True, patch_px=64, pixel_m=0.2,
                     rng=rng)
    crop = toy_fine(rng, size_m=5.0, n_ramps=1)
    piece = cut_patch(crop, (2.5, 2.5), 1.0, False, patch_px=64, pixel_m=0.2, rng=rng)
    both = paste(base, piece)
    cover = piece.count > 0
    np.testing.assert_array_equal(both.count[cover], piece.count[cover])
    assert len(both.boxes) == 1
    sample = encode_patch(both, rng, pixel_m=0.2, aug=AugmentConfig())
    assert sample.image.dtype == np.uint8 and sample.image.shape == (3, 64, 64)


def test_sampler_is_reproducible(toy_sources):
    a = PatchSampler(toy_sources, TINY_SAMPLER, seed=3).batch(3, out_stride=2)
    b = PatchSampler(toy_sources, TINY_SAMPLER, seed=3).batch(3, out_stride=2)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1]["heat"], b[1]["heat"])


def _fixed_loss(model, batch) -> float:
    x, tgt = batch
    model.train()
    with torch.no_grad():
        out = model(torch.from_numpy(x))
        loss, _ = detection_loss(out, {k: torch.from_numpy(v) for k, v in tgt.items()})
    return float(loss)


def test_tiny_training_lowers_loss(tmp_path, toy_sources):
    torch.set_num_threads(1)
    cfg = {**TINY_CONFIG, "patch_px": 32}
    sampler = PatchSampler(toy_sources, TINY_SAMPLER, seed=99)
    batch = sampler.batch(8, out_stride=2)
    torch.manual_seed(0)
    before = _fixed_loss(build_model(cfg), batch)
    out = tmp_path / "t.pt"
    metrics = train_on_sources(toy_sources, out_path=out, seed=0, steps=40, batch_size=4,
                               lr=5e-3, config=cfg, sampler=TINY_SAMPLER, progress=False,
                               checkpoint_every=0)
    state, meta = load_weights(out, kind="detector")
    model = build_model(meta["config"])
    model.load_state_dict(state)
    after = _fixed_loss(model, batch)
    assert after < 0.8 * before
    assert metrics["final_loss"]["total"] < metrics["first_loss"]["total"]
    assert meta["training"]["seed"] == 0 and meta["training"]["steps"] == 40
    hist = json.loads((tmp_path / "t.metrics.json").read_text())
    assert hist["history"][-1]["step"] == 40


def test_same_seed_same_weights(tmp_path, toy_sources):
    torch.set_num_threads(1)
    states = []
    for name in ("a", "b"):
        out = tmp_path / f"{name}.pt"
        train_on_sources(toy_sources, out_path=out, seed=5, steps=3, batch_size=2,
                         config=TINY_CONFIG, sampler=TINY_SAMPLER, progress=False,
                         checkpoint_every=0)
        states.append(load_weights(out, kind="detector")[0])
    for k in states[0]:
        assert torch.equal(states[0][k], states[1][k]), k


def test_dropped_intensity_repeats_the_height_band():
    from dataclasses import replace

    from rampgis.detect.augment import PatchSums

    rng = np.random.default_rng(0)
    count = rng.integers(0, 5, (32, 32)).astype(float)
    ps = PatchSums(count, rng.random((32, 32)) * count, 0.05 * count, np.zeros((32, 32)))
    aug = replace(AugmentConfig(), max_occluders=0, height_offset_m=0.0)
    kept = encode_patch(ps, np.random.default_rng(1), pixel_m=0.2,
                        aug=replace(aug, p_drop_intensity=0.0))
    dropped = encode_patch(ps, np.random.default_rng(1), pixel_m=0.2,
                           aug=replace(aug, p_drop_intensity=1.0))
    np.testing.assert_array_equal(dropped.image[0], dropped.image[1])
    assert not np.array_equal(kept.image[0], kept.image[1])
    np.testing.assert_array_equal(kept.image[1:], dropped.image[1:])
