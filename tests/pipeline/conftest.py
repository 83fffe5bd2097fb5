"""Fixtures of the pipeline tests: one small synthetic scene, trimmed around its ramps."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import geopandas as gpd
import numpy as np
import pytest

from rampgis.io import PointTile, read_tile, write_tile

#: Points farther than this from every truth ramp's box are dropped (metres).
TRIM_MARGIN_M = 4.5


@dataclass
class Scene:
    """A labeled and an unlabeled tile around the ramps, and the truth."""

    labeled: Path
    unlabeled: Path
    truth: gpd.GeoDataFrame
    tile: PointTile

    @property
    def unit_m(self) -> float:
        return self.tile.horizontal_unit_m

    def centres(self) -> np.ndarray:
        c = self.truth.geometry.centroid
        return np.column_stack([c.x, c.y])


def trim(tile: PointTile, boxes, margin: float) -> PointTile:
    xy = tile.to_crs_coords(tile.xyz_m)[:, :2]
    keep = np.zeros(len(xy), dtype=bool)
    for xmin, ymin, xmax, ymax in boxes:
        keep |= ((xy[:, 0] >= xmin - margin) & (xy[:, 0] <= xmax + margin)
                 & (xy[:, 1] >= ymin - margin) & (xy[:, 1] <= ymax + margin))
    return tile.subset(keep)


def split_tile(tile: PointTile, cuts_x, out_dir: Path, *, overlap: float = 0.0,
               stem: str = "part") -> list[Path]:
    """Tiles of the points between consecutive x cuts (each grown by *overlap*)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    x = tile.to_crs_coords(tile.xyz_m)[:, 0]
    edges = [-np.inf, *sorted(cuts_x), np.inf]
    paths = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        part = tile.subset((x >= lo - overlap) & (x < hi + overlap))
        part.source = f"{stem}_{i}.laz"
        p = out_dir / f"{stem}_{i}.laz"
        write_tile(part, p)
        paths.append(p)
    return paths


@pytest.fixture(scope="session")
def scene(tmp_path_factory) -> Scene:
    from rampgis.synth.generate import generate_scene

    base = tmp_path_factory.mktemp("scene")
    res = generate_scene(base / "synth", n_tiles=1, seed=0, tile_size_m=40.0, progress=False)
    truth = gpd.read_file(res.truth_gpkg, layer="truth_ramps")
    boxes = list(truth.geometry.bounds.itertuples(index=False, name=None))
    out = []
    for src in (res.tiles[0], res.unlabeled_tiles[0]):
        tile = read_tile(src)
        small = trim(tile, boxes, TRIM_MARGIN_M / tile.horizontal_unit_m)
        d = base / ("labeled" if src == res.tiles[0] else "unlabeled")
        d.mkdir()
        write_tile(small, d / "tile_000.laz")
        out.append((d / "tile_000.laz", small))
    return Scene(labeled=out[0][0], unlabeled=out[1][0], truth=truth, tile=out[0][1])


def match_truth(ramps: gpd.GeoDataFrame, truth: gpd.GeoDataFrame, tol: float) -> dict:
    """Truth ramp_id -> rows of *ramps* whose outline centre lies within *tol* of it."""
    tc = truth.geometry.centroid
    rc = ramps.geometry.centroid
    out = {}
    for tid, t in zip(truth["ramp_id"], tc, strict=True):
        out[tid] = [i for i, r in enumerate(rc) if r is not None and r.distance(t) <= tol]
    return out
