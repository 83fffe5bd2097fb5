"""Small in-memory detector fixtures: toy fine rasters, a tiny trained weights file."""

from __future__ import annotations

import numpy as np
import pytest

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
TINY_SAMPLER = SamplerConfig(p_island=0.3, p_paste=0.2, island_m=(2.0, 3.0))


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
