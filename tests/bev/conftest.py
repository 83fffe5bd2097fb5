"""Small seeded scenes for the BEV tests: a ramp crop with a parked car and a tree."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.io import PointTile, write_tile
from rampgis.synth.crop import sample_ramp_crop


def box_points(rng, lo, hi, n) -> np.ndarray:
    """*n* points uniform in the axis box ``lo..hi`` (3-vectors)."""
    return rng.uniform(lo, hi, (n, 3))


def scene_tile(seed: int, *, crs="EPSG:32610", origin=(0.0, 0.0, 0.0), intensity=True):
    """A ramp crop plus a car body (0.6-1.5 m up) and a tree crown (3-6 m up)."""
    crop, _ = sample_ramp_crop(seed=seed, density_pts_m2=300, crs=crs, origin=origin)
    base = crop.tile
    rng = np.random.default_rng(seed)
    car = box_points(rng, (-3.5, -2.0, 0.6), (0.5, -0.2, 1.5), 1500)
    tree = box_points(rng, (2.0, 3.0, 3.0), (4.0, 5.0, 6.0), 800)
    extra = np.concatenate([car, tree])
    xyz = np.concatenate([base.xyz_m, extra])
    inten = None
    if intensity:
        inten = np.concatenate([base.intensity, rng.integers(1000, 60000, len(extra))])
    cls = np.concatenate([base.classification, np.full(len(extra), 1, np.uint8)])
    return PointTile(
        xyz_m=xyz,
        intensity=inten,
        classification=cls,
        crs=base.crs,
        origin=base.origin,
        horizontal_unit_m=base.horizontal_unit_m,
        vertical_unit_m=base.vertical_unit_m,
        source=f"scene-{seed}",
    ), len(base)


@pytest.fixture(scope="module")
def scene():
    """(tile, number of street points at the front of the arrays)."""
    return scene_tile(3)


@pytest.fixture
def scene_laz(tmp_path):
    """The scene written as LAZ in feet (EPSG:2226) far from the CRS origin."""
    tile, _ = scene_tile(3, crs="EPSG:2226", origin=(6_000_000.0, 2_000_000.0, 100.0))
    path = tmp_path / "scene.laz"
    write_tile(tile, path)
    return path
