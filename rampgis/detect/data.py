"""Training rasters: each labeled tile or crop pre-rendered once at a fine resolution.

A :class:`FineRaster` holds, per fine pixel (default 5 cm, local metres), the street-level
point count, the sum of *normalised* intensity (``(I - lo) / (hi - lo)`` with the source's
own :func:`~rampgis.bev.render.intensity_scale`, so pieces of different sources can be
pasted together), the sum of height above the local ground, and the ramp instance id
(0 = no ramp; ids count the ramps, codes 120-123 only). Patches for training are cut from
it at any angle by :mod:`rampgis.detect.augment`, without touching the points again.

Ramp instances of a synthetic tile come from its ``truth.gpkg`` outlines (each ramp point
goes to the nearest outline); a crop is one ramp.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rampgis.bev.ground import GroundModel
from rampgis.bev.render import intensity_scale, street_points
from rampgis.errors import InputDataError
from rampgis.io import PointTile, read_tile

__all__ = [
    "DETECT_CODES",
    "FineRaster",
    "labeled_sources",
    "load_fine",
    "prerender",
    "prerender_file",
    "ramp_instances",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

DETECT_CODES: tuple[int, ...] = (120, 121, 122, 123)
"""Component codes whose extent is a detection box (center ramp, warning, flares)."""


@dataclass
class FineRaster:
    """Fine per-pixel sums of one source, north-up in local metres.

    Attributes
    ----------
    x0, y1
        Local metres of the top-left corner.
    pixel_m
        Fine pixel edge, metres.
    count
        ``(H, W)`` street-level points per pixel.
    t_sum
        ``(H, W)`` sum of normalised intensity (NaN-free; zeros without intensity).
    h_sum
        ``(H, W)`` sum of height above ground, metres.
    inst
        ``(H, W)`` ramp instance id of the pixel's majority of points (0 = none).
    has_intensity
        False when the source has no intensity.
    source
        Name of the source.
    """

    x0: float
    y1: float
    pixel_m: float
    count: np.ndarray
    t_sum: np.ndarray
    h_sum: np.ndarray
    inst: np.ndarray
    has_intensity: bool = True
    source: str = ""

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return self.count.shape

    @property
    def n_instances(self) -> int:
        """Number of ramp instances."""
        return int(self.inst.max(initial=0))

    def instance_pixels(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Local ``(x, y)`` metres of the centres of instance *k*'s pixels."""
        r, c = np.nonzero(self.inst == k)
        return self.x0 + (c + 0.5) * self.pixel_m, self.y1 - (r + 0.5) * self.pixel_m

    def save(self, path: str | os.PathLike) -> Path:
        """Write a compressed ``.npz``."""
        path = Path(path)
        np.savez_compressed(
            path,
            meta=np.array([self.x0, self.y1, self.pixel_m, float(self.has_intensity)]),
            count=self.count,
            t_sum=self.t_sum,
            h_sum=self.h_sum,
            inst=self.inst,
            source=np.array(self.source),
        )
        return path


def load_fine(path: str | os.PathLike) -> FineRaster:
    """Read a :meth:`FineRaster.save` file."""
    with np.load(path) as z:
        x0, y1, px, has_i = (float(v) for v in z["meta"])
        return FineRaster(
            x0, y1, px, z["count"], z["t_sum"], z["h_sum"], z["inst"], bool(has_i),
            str(z["source"]),
        )


def ramp_instances(xy_m: np.ndarray, outlines_m: list[np.ndarray] | None) -> np.ndarray:
    """Instance id (1-based) of each ramp point: the nearest outline's index + 1.

    Parameters
    ----------
    xy_m
        ``(n, 2)`` ramp point coordinates.
    outlines_m
        Outline vertex arrays ``(k, 2)`` in the same frame; ``None`` or empty makes every
        point instance 1 (a crop holds one ramp).

    Examples
    --------
    >>> sq = lambda x: np.array([[x, 0], [x + 1, 0], [x + 1, 1], [x, 1]], float)
    >>> ramp_instances(np.array([[0.5, 0.5], [9.8, 0.2]]), [sq(0), sq(10)]).tolist()
    [1, 2]
    """
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    if not outlines_m:
        return np.ones(len(xy), dtype=np.int64)
    import shapely

    pts = shapely.points(xy)
    dist = np.stack([shapely.distance(pts, shapely.Polygon(o)) for o in outlines_m], axis=1)
    return np.argmin(dist, axis=1) + 1


def prerender(
    tile: PointTile,
    *,
    pixel_m: float = 0.05,
    outlines_crs: list[np.ndarray] | None = None,
    ground: GroundModel | None = None,
) -> FineRaster:
    """Fine sums of a labeled tile's street-level points, with ramp instances.

    Parameters
    ----------
    tile
        Labeled points (codes 120-123 on the ramps).
    pixel_m
        Fine pixel edge, metres.
    outlines_crs
        Ramp outlines in the tile CRS (truth), to split ramps into instances.
    ground
        Ground model (local metres); estimated from the tile when ``None``.
    """
    if ground is None:
        ground = GroundModel.from_points(tile.xyz_m, source=tile.source)
    h = ground.height_above(tile.xyz_m)
    xy_crs, h_street, inten = street_points(tile, ground)
    scale = tile.horizontal_unit_m
    xy = (xy_crs - tile.origin[:2]) * scale
    if len(xy) == 0:
        raise InputDataError(f"{tile.source}: no street-level points to pre-render")
    from rampgis.bev.ground import street_level_mask

    keep = street_level_mask(h)
    codes = tile.classification[keep]
    x0, y0 = np.floor(xy.min(axis=0) / pixel_m) * pixel_m
    x1, y1 = np.ceil(xy.max(axis=0) / pixel_m) * pixel_m + pixel_m
    w = int(round((x1 - x0) / pixel_m))
    hgt = int(round((y1 - y0) / pixel_m))
    col = np.clip(((xy[:, 0] - x0) / pixel_m).astype(np.int64), 0, w - 1)
    row = np.clip(((y1 - xy[:, 1]) / pixel_m).astype(np.int64), 0, hgt - 1)
    flat = row * w + col
    size = hgt * w
    count = np.bincount(flat, minlength=size)
    if inten is not None and inten.any():
        lo, hi = intensity_scale(inten)
        t = (inten.astype(np.float64) - lo) / (hi - lo)
        t_sum = np.bincount(flat, weights=t, minlength=size)
        has_i = True
    else:
        t_sum = np.zeros(size)
        has_i = False
    h_sum = np.bincount(flat, weights=h_street, minlength=size)
    is_ramp = np.isin(codes, DETECT_CODES)
    inst = np.zeros(size, dtype=np.uint8)
    if is_ramp.any():
        outlines = None
        if outlines_crs:
            outlines = [(np.asarray(o)[:, :2] - tile.origin[:2]) * scale for o in outlines_crs]
        ids = ramp_instances(xy[is_ramp], outlines)
        n_inst = int(ids.max())
        if n_inst > 254:
            raise InputDataError(f"{tile.source}: more than 254 ramps in one raster")
        votes = np.zeros((n_inst + 1, size), dtype=np.int32)
        np.add.at(votes, (ids, flat[is_ramp]), 1)
        votes[0] = count - votes[1:].sum(axis=0)
        inst = np.argmax(votes, axis=0).astype(np.uint8)
        # renumber so ids are 1..k without gaps
        present = np.unique(inst[inst > 0])
        lut = np.zeros(n_inst + 1, dtype=np.uint8)
        lut[present] = np.arange(1, len(present) + 1)
        inst = lut[inst]
    return FineRaster(
        float(x0),
        float(y1),
        float(pixel_m),
        count.reshape(hgt, w).astype(np.uint16),
        t_sum.reshape(hgt, w).astype(np.float32),
        h_sum.reshape(hgt, w).astype(np.float32),
        inst.reshape(hgt, w),
        has_i,
        tile.source,
    )


def _truth_outlines(tile_path: Path) -> list[np.ndarray] | None:
    truth = tile_path.parent / "truth.gpkg"
    if not truth.exists():
        return None
    import geopandas as gpd

    frame = gpd.read_file(truth)
    return [np.asarray(g.exterior.coords) for g in frame.geometry if g is not None]


def prerender_file(
    path: str | os.PathLike, *, pixel_m: float = 0.05, crs=None
) -> FineRaster:
    """:func:`prerender` of a labeled LAS/LAZ file (a ``truth.gpkg`` beside it splits ramps)."""
    path = Path(path)
    tile = read_tile(path, crs=crs)
    return prerender(tile, pixel_m=pixel_m, outlines_crs=_truth_outlines(path))


def labeled_sources(data_dirs) -> list[Path]:
    """Labeled tiles ``tile_*.laz`` (not ``*_unlabeled``) under each ``s*`` folder or dir."""
    out: list[Path] = []
    for d in data_dirs:
        d = Path(d)
        cands = sorted(d.glob("tile_*.laz")) + sorted(d.glob("s*/tile_*.laz"))
        out += [p for p in cands if not p.stem.endswith("_unlabeled")]
    return out
