"""Small in-memory detector fixtures: toy fine rasters, a tiny trained weights file."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.detect.augment import AugmentConfig
from rampgis.detect.data import FineRaster
from rampgis.detect.sampler import SamplerConfig, Sources

TINY_CONFIG = {
    "in_channels": 3,
    "widths": [8, 12, 16],
    "out_stride": 2,
    "pixel_size_m": 0.2,
    "patch_px": 32,
    "bands": ["intensity", "height", "density"],
}
TINY_SAMPLER = SamplerConfig(p_island=0.3, p_paste=0.2, island_m=(2.0, 3.0),
                             augment=AugmentConfig(p_drop_intensity=0.0))


def toy_fine(rng: np.random.Generator, *, size_m: float = 16.0, n_ramps: int = 2) -> FineRaster:
    """A flat street at 0.1 m with bright, raised rectangular 'ramps' (instances 1..n)."""
    px = 0.1
    n = int(size_m / px)
    count = rng.integers(2, 6, size=(n, n)).astype(np.uint16)
    t = np.full((n, n), 0.3) + rng.normal(0, 0.05, (n, n))
    h = rng.normal(0, 0.01, (n, n))
    inst = np.zeros((n, n), np.uint8)
    for k in range(1, n_ramps + 1):
        r0, c0 = rng.integers(5, n - 32, size=2)
        hh, ww = rng.integers(15, 30, size=2)
        inst[r0 : r0 + hh, c0 : c0 + ww] = k
        t[r0 : r0 + hh, c0 : c0 + ww] = 0.9
        h[r0 : r0 + hh, c0 : c0 + ww] = 0.12
    return FineRaster(0.0, size_m, px, count, (t * count).astype(np.float32),
                      (h * count).astype(np.float32), inst, True, "toy")


@pytest.fixture(scope="module")
def toy_sources() -> Sources:
    rng = np.random.default_rng(7)
    return Sources(tiles=[toy_fine(rng), toy_fine(rng)], crops=[toy_fine(rng, size_m=5.0,
                                                                        n_ramps=1)])


@pytest.fixture(scope="module")
def tiny_weights(tmp_path_factory, toy_sources):
    """A tiny detector trained for a few steps (shape and plumbing, not accuracy)."""
    import torch

    from rampgis.detect.train import train_on_sources

    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("weights") / "tiny.pt"
    train_on_sources(toy_sources, out_path=out, steps=3, batch_size=2, config=TINY_CONFIG,
                     sampler=TINY_SAMPLER, progress=False, checkpoint_every=0)
    return out


BRIGHT_CONFIG = {
    "in_channels": 3,
    "widths": [1],
    "out_stride": 1,
    "pixel_size_m": 0.2,
    "patch_px": 64,
    "bands": ["intensity", "height", "density"],
}


def bright_net():
    """A :class:`~rampgis.detect.model.RampNet` built by hand to fire on bright pixels.

    Every 3x3 convolution passes the intensity band through its centre tap (batch norm at
    its identity statistics), so the mask logit is ``40 (I - 0.3)`` and the heat logit
    ``2 I - 3`` of the pixel's own scaled intensity ``I``: a pixel is ramp when
    ``I > 0.3``, and a box scores ``sigmoid(2 I_max - 3) < 0.3`` (below the peak
    threshold, so no component is split). Boxes are then the exact pixel extent of the
    bright patches.
    """
    import torch

    from rampgis.detect.model import build_model

    net = build_model(BRIGHT_CONFIG)
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        for m in net.modules():
            if isinstance(m, torch.nn.Conv2d) and m.kernel_size == (3, 3):
                m.weight[0, 0, 1, 1] = 1.0
            elif isinstance(m, torch.nn.BatchNorm2d):
                m.weight.fill_(1.0)
        net.mask.weight[0, 0] = 40.0
        net.mask.bias.fill_(-12.0)
        net.heat.weight[0, 0] = 2.0
        net.heat.bias.fill_(-3.0)
    return net.eval()


@pytest.fixture(scope="module")
def bright_weights(tmp_path_factory):
    """:func:`bright_net` saved as a detector weights file (with its metadata)."""
    from rampgis.weights import save_weights

    out = tmp_path_factory.mktemp("weights") / "bright.pt"
    return save_weights(bright_net().state_dict(), out, kind="detector",
                        config=BRIGHT_CONFIG, training={"seed": 0, "steps": 0},
                        metrics={"constructed": True})
