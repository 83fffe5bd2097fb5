"""A tiny training run, inference on points and tiles, and ``rampgis segment``."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from rampgis.io import read_tile, write_tile
from rampgis.ramp import RAMP_CODES
from rampgis.segment.infer import UNCLASSIFIED, load_segmenter, segment_points, segment_tile
from rampgis.synth import sample_ramp_crop

TINY = {"base": 4, "head_channels": 4, "input_px": 64}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from rampgis.segment.train import train_segmenter

    root = tmp_path_factory.mktemp("seg")
    crops = root / "s001" / "crops"
    crops.mkdir(parents=True)
    for seed in (1, 2):
        ramp, _ = sample_ramp_crop(seed=seed, density_pts_m2=300.0)
        write_tile(ramp.tile, crops / f"r{seed}.laz")
    out = root / "w" / "seg.pt"
    metrics = train_segmenter(synth_dirs=[root / "s001"], real_dir=None, out_path=out,
                              seed=0, steps=60, batch_size=4, lr=1e-2, n_analytic=1,
                              synth_repeats=2, config=TINY, checkpoint_every=20,
                              log_every=10, progress=False)
    return out, metrics


def test_training_lowers_the_loss_and_saves_metadata(trained):
    out, metrics = trained
    curve = metrics["loss_curve"]
    assert curve[-1][1] < curve[0][1]
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["kind"] == "segmenter" and meta["config"]["input_px"] == 64
    assert meta["training"]["steps"] == 60 and meta["training"]["seed"] == 0
    assert json.loads(out.with_suffix(".metrics.json").read_text())["n_samples"] == 5
    assert not out.with_suffix(".ckpt").exists()


def test_training_is_reproducible(trained, tmp_path):
    from rampgis.segment.train import train_segmenter

    out, metrics = trained
    again = train_segmenter(synth_dirs=[out.parents[1] / "s001"], real_dir=None,
                            out_path=tmp_path / "again.pt", seed=0, steps=60, batch_size=4,
                            lr=1e-2, n_analytic=1, synth_repeats=2, config=TINY,
                            log_every=10, progress=False)
    assert again["loss_curve"] == metrics["loss_curve"]


def test_segment_points_and_tile(trained):
    out, _ = trained
    model = load_segmenter(out)
    ramp, _ = sample_ramp_crop(seed=9, density_pts_m2=300.0)
    tile = ramp.tile
    high = np.flatnonzero(tile.classification == 2)[:50]
    tile.xyz_m[high, 2] += 5.0                       # overhead points: never ramp
    labels = segment_points(tile, model=model)
    assert labels.shape == (len(tile),) and labels.dtype == np.uint8
    assert set(np.unique(labels)) <= set(RAMP_CODES) | {2, UNCLASSIFIED}
    assert np.all(labels[high] == 2)                 # kept their ground code
    bare = segment_points(tile.xyz_m, tile.intensity, model=model)
    ramp_pts = np.isin(labels, RAMP_CODES)
    np.testing.assert_array_equal(bare[ramp_pts], labels[ramp_pts])
    assert np.all(bare[~ramp_pts] == UNCLASSIFIED)
    labeled = segment_tile(tile, model=model)
    np.testing.assert_array_equal(labeled.classification, labels)
    assert labeled.crs == tile.crs and labeled is not tile


def _invoke(args):
    from rampgis.cli.segment import register

    app = typer.Typer()
    register(app)
    app.command("noop")(lambda: None)  # keep "segment" a named subcommand
    try:
        return CliRunner().invoke(app, args)
    finally:
        logger = logging.getLogger("rampgis")
        for h in [h for h in logger.handlers if getattr(h, "_rampgis_cli", False)]:
            logger.removeHandler(h)


def _unlabeled_crop(seed, path):
    """Write a synthetic crop whose classification is all ground; return its truth labels."""
    ramp, _ = sample_ramp_crop(seed=seed, density_pts_m2=300.0)
    truth = ramp.labels.copy()
    ramp.tile.classification[:] = 2
    write_tile(ramp.tile, path)
    return truth


#: Point Dice of the shipped segmenter (TTA) on the unlabeled crop of seed 4243, 300 pts/m2.
CLI_DICE = {120: 0.964, 121: 0.967, 122: 0.923, 123: 0.948, 124: 0.892, 125: 0.911}


def test_cli_segments_an_unlabeled_crop(tmp_path):
    from rampgis.segment.metrics import component_dice

    src = tmp_path / "crop.laz"
    truth = _unlabeled_crop(4243, src)
    assert not np.isin(read_tile(src).classification, RAMP_CODES).any()
    dst = tmp_path / "labeled.las"
    res = _invoke(["segment", str(src), "-o", str(dst)])      # the shipped segmenter
    assert res.exit_code == 0, res.output
    got = read_tile(dst)
    assert len(got) == len(truth)
    np.testing.assert_allclose(got.xyz_m, read_tile(src).xyz_m, atol=1e-3)
    dice = component_dice(got.classification, truth)
    for code, want in CLI_DICE.items():
        assert dice[code] > want - 0.03, (code, dice)
    center = truth == 120
    assert np.mean(got.classification[center] == 120) > 0.9, dice
    off = ~np.isin(got.classification, RAMP_CODES)
    assert np.all(got.classification[off] == 2)              # ground keeps its code
    assert "120: " in res.output


def test_cli_uses_the_given_weights(trained, tmp_path):
    out, _ = trained
    src = tmp_path / "crop.laz"
    _unlabeled_crop(1, src)                                   # a training crop: learned
    dst = tmp_path / "labeled.las"
    res = _invoke(["segment", str(src), "-o", str(dst), "--weights", str(out)])
    assert res.exit_code == 0, res.output
    want = segment_points(read_tile(src), model=load_segmenter(out))
    assert np.isin(want, RAMP_CODES).any()
    np.testing.assert_array_equal(read_tile(dst).classification, want)


def test_cli_bad_weights_is_a_clear_error(tmp_path):
    src = tmp_path / "crop.laz"
    ramp, _ = sample_ramp_crop(seed=1, density_pts_m2=100.0)
    write_tile(ramp.tile, src)
    res = _invoke(["segment", str(src), "-o", str(tmp_path / "o.las"),
                   "--weights", str(tmp_path / "missing.pt")])
    assert res.exit_code == 2 and "no such weights file" in res.output


def test_tta_prediction_is_mirror_equivariant(trained, rng):
    from rampgis.segment.image import ramp_image
    from rampgis.segment.infer import predict_probabilities

    model = load_segmenter(trained[0])
    ramp, _ = sample_ramp_crop(seed=4, density_pts_m2=300.0)
    img = ramp_image(ramp.xyz_m, ramp.tile.intensity)
    mirrored = type(img)(img.channels[:, :, ::-1].copy(), img.grid512, img.grid256,
                         img.point_rows, img.point_cols, img.rendered, img.filled512)
    p = predict_probabilities(model, img, tta=True)
    q = predict_probabilities(model, mirrored, tta=True)
    swap = [0, 1, 3, 2, 4, 5]                        # 122 <-> 123
    np.testing.assert_allclose(q[swap][:, :, ::-1], p, atol=1e-5)


def test_flare_sides_follow_the_ramp_orientation():
    from rampgis.segment.infer import assign_flare_sides

    m = np.zeros((9, 9), np.uint8)
    m[:, 0] = 125              # gutter on the left edge: the curb runs north-south
    m[3:6, 1:3] = 121
    m[3:6, 3:6] = 120
    m[3:6, 6:] = 124           # landing to the east: v points +x, right is -y (south)
    m[0:3, 2:6] = 123          # north of the ramp: left as seen from the street
    m[6:9, 2:6] = 122
    out = assign_flare_sides(m)
    assert np.all(out[0:3, 2:6] == 122) and np.all(out[6:9, 2:6] == 123)
    keep = ~np.isin(m, (122, 123))
    np.testing.assert_array_equal(out[keep], m[keep])
    # no center ramp: unchanged
    n = np.where(m == 120, 0, m).astype(np.uint8)
    np.testing.assert_array_equal(assign_flare_sides(n), n)
