"""Overlapping square BEV patches of LAS/LAZ tiles, streamed chunk by chunk.

The paper renders the street-level cloud as overlapping square patches on a 1280 x 1280
canvas. Here a patch is ``patch_size_m`` (25.6 m) wide, neighbours overlap by
``overlap_m`` (6.4 m), so pixels are 2 cm. All patches of a tile share one pixel lattice
(:class:`PatchLayout`), centred on the tile's extent, so a pixel means the same map cell
in every patch that holds it.

:func:`iter_patches` reads a file twice through :func:`rampgis.io.iter_chunks`:

1. the local ground (:class:`~rampgis.bev.ground.GroundAccumulator`), the extent, and a
   uniform random sample of points (``sample_points``) from which the tile's intensity
   scale is taken (street-level points only);
2. per chunk, the street-level points are binned (sums and counts) into the canvas of a
   group of patch rows; each patch is a window of it, encoded once at the end.

Memory is bounded by the canvas (``max_canvas_pixels`` x 24 bytes, plus one chunk), not
by the number of points: when a tile's canvas would be larger, patch rows are processed
in groups, one more read of the file per group.

:func:`rasterize_tiles` writes every patch of many tiles as GeoTIFF plus an index
(``patches.json``, and ``patches.gpkg`` when the tiles share one CRS).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import pyproj
from affine import Affine

from rampgis.bev.geotiff import read_geotiff, write_geotiff
from rampgis.bev.grid import RasterGrid
from rampgis.bev.ground import GroundAccumulator, street_level_mask
from rampgis.bev.render import (
    BANDS,
    DENSITY_SATURATION,
    BandSums,
    BevImage,
    accumulate_into,
    check_bands,
    encode_bands,
    intensity_scale,
    street_points,
)
from rampgis.errors import InputDataError
from rampgis.io.las import DEFAULT_CHUNK_POINTS, iter_chunks

__all__ = [
    "PATCH_SIZE_M",
    "OVERLAP_M",
    "CANVAS_PX",
    "PatchLayout",
    "patch_layout",
    "check_patch_params",
    "iter_patches",
    "write_geotiff",
    "read_geotiff",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

PATCH_SIZE_M = 25.6
OVERLAP_M = 6.4
CANVAS_PX = 1280
#: Largest accumulation canvas (pixels) held at once; ~24 bytes each.
MAX_CANVAS_PIXELS = 12_000_000


@dataclass(frozen=True)
class PatchLayout:
    """Overlapping square patches on one pixel lattice.

    Attributes
    ----------
    lattice
        Grid (CRS units) covering every patch; patch ``(r, c)`` starts at pixel
        ``(r * stride_px, c * stride_px)`` of it.
    canvas_px
        Patch edge, pixels.
    stride_px
        Offset between neighbouring patches, pixels (``canvas_px`` minus the overlap).
    n_rows, n_cols
        Patches north to south, west to east; index ``i = r * n_cols + c``.
    unit_m
        Metres per CRS unit.
    """

    lattice: RasterGrid
    canvas_px: int
    stride_px: int
    n_rows: int
    n_cols: int
    unit_m: float

    def __len__(self) -> int:
        return self.n_rows * self.n_cols

    @property
    def pixel_size_m(self) -> float:
        """Pixel edge, metres."""
        return self.lattice.pixel_size * self.unit_m

    def offset(self, index: int) -> tuple[int, int]:
        """Pixel ``(row, col)`` of patch *index*'s top-left corner in the lattice."""
        r, c = divmod(int(index), self.n_cols)
        return r * self.stride_px, c * self.stride_px

    def patch_grid(self, index: int) -> RasterGrid:
        """The grid of patch *index*."""
        if not 0 <= index < len(self):
            raise IndexError(f"patch {index} outside 0..{len(self) - 1}")
        row, col = self.offset(index)
        t = self.lattice.transform @ Affine.translation(col, row)
        return RasterGrid(t, self.canvas_px, self.canvas_px, self.lattice.crs)


def _count(extent_m: float, size_m: float, stride_m: float) -> int:
    return max(1, int(np.ceil((extent_m - size_m) / stride_m - 1e-9)) + 1)


def check_patch_params(patch_size_m: float, overlap_m: float, canvas_px: int) -> None:
    """Raise :class:`~rampgis.errors.InputDataError` for an impossible patch layout."""
    if not (patch_size_m > 0 and 0 <= overlap_m < patch_size_m):
        raise InputDataError(
            f"need patch_size_m > 0 and 0 <= overlap_m < patch_size_m, got {patch_size_m}, "
            f"{overlap_m}"
        )
    if canvas_px < 1:
        raise InputDataError(f"canvas_px must be positive, got {canvas_px}")


def patch_layout(
    bounds_crs: tuple[float, float, float, float],
    *,
    unit_m: float,
    crs: pyproj.CRS | None,
    patch_size_m: float = PATCH_SIZE_M,
    overlap_m: float = OVERLAP_M,
    canvas_px: int = CANVAS_PX,
) -> PatchLayout:
    """Patches covering *bounds_crs* (CRS units), centred on it.

    The stride is rounded to whole pixels so every patch lies on one lattice.

    >>> lay = patch_layout((0.0, 0.0, 60.0, 30.0), unit_m=1.0, crs=None)
    >>> len(lay), lay.n_rows, lay.n_cols, lay.stride_px, round(lay.pixel_size_m, 6)
    (6, 2, 3, 960, 0.02)
    """
    check_patch_params(patch_size_m, overlap_m, canvas_px)
    pixel_m = patch_size_m / canvas_px
    stride_px = max(1, int(round((patch_size_m - overlap_m) / pixel_m)))
    xmin, ymin, xmax, ymax = bounds_crs
    width_m, height_m = (xmax - xmin) * unit_m, (ymax - ymin) * unit_m
    n_cols = _count(width_m, patch_size_m, stride_px * pixel_m)
    n_rows = _count(height_m, patch_size_m, stride_px * pixel_m)
    w_px = (n_cols - 1) * stride_px + canvas_px
    h_px = (n_rows - 1) * stride_px + canvas_px
    ps = pixel_m / unit_m
    x0 = 0.5 * (xmin + xmax) - 0.5 * w_px * ps
    y0 = 0.5 * (ymin + ymax) + 0.5 * h_px * ps
    lattice = RasterGrid(Affine(ps, 0.0, x0, 0.0, -ps, y0), h_px, w_px, crs)
    return PatchLayout(lattice, int(canvas_px), stride_px, n_rows, n_cols, float(unit_m))


def _row_groups(layout: PatchLayout, max_canvas_pixels: int) -> list[range]:
    """Consecutive patch rows whose joint canvas stays under *max_canvas_pixels*."""
    width = layout.lattice.width
    per_row = layout.stride_px * width
    base = layout.canvas_px * width
    k = max(1, 1 + (max_canvas_pixels - base) // per_row) if max_canvas_pixels > base else 1
    return [range(r, min(r + k, layout.n_rows)) for r in range(0, layout.n_rows, k)]


class _Sample:
    """A uniform random sample of at most *size* points over a stream (smallest keys)."""

    def __init__(self, size: int, rng: np.random.Generator) -> None:
        self.size, self.rng = size, rng
        self.keys = np.empty(0)
        self.xyz = np.empty((0, 3))
        self.intensity: np.ndarray | None = np.empty(0, dtype=np.uint16)

    def update(self, xyz: np.ndarray, intensity: np.ndarray | None) -> None:
        keys = np.concatenate([self.keys, self.rng.random(len(xyz))])
        all_xyz = np.concatenate([self.xyz, xyz])
        inten = None
        if intensity is not None and self.intensity is not None:
            inten = np.concatenate([self.intensity, intensity])
        if len(keys) > self.size:
            keep = np.argpartition(keys, self.size - 1)[: self.size]
            keys, all_xyz = keys[keep], all_xyz[keep]
            inten = None if inten is None else inten[keep]
        self.keys, self.xyz, self.intensity = keys, all_xyz, inten


def iter_patches(
    path: str | os.PathLike,
    *,
    crs: str | int | pyproj.CRS | None = None,
    chunk_points: int = DEFAULT_CHUNK_POINTS,
    patch_size_m: float = PATCH_SIZE_M,
    overlap_m: float = OVERLAP_M,
    canvas_px: int = CANVAS_PX,
    bands: Sequence[str] = BANDS,
    intensity_range: tuple[float, float] | None = None,
    density_saturation: float = DENSITY_SATURATION,
    ground_cell_m: float = 1.0,
    sample_points: int = 1_000_000,
    skip_empty: bool = True,
    max_canvas_pixels: int = MAX_CANVAS_PIXELS,
    seed: int = 0,
) -> Iterator[BevImage]:
    """Stream a LAS/LAZ file as BEV patches (north-west first, row by row).

    Parameters
    ----------
    path
        The tile.
    crs
        Overrides the file's CRS (required when it has none).
    chunk_points
        Points per read.
    patch_size_m, overlap_m, canvas_px
        Patch edge and overlap (metres), and patch edge in pixels.
    bands
        BEV bands, in order (see :mod:`rampgis.bev.render`).
    intensity_range
        Fixed intensity scale; default the tile's robust percentiles
        (:func:`~rampgis.bev.render.intensity_scale`) of sampled street-level points.
    density_saturation
        Points per pixel mapped to 255 in the density band.
    ground_cell_m
        Cell of the ground estimate, metres.
    sample_points
        Size of the sample for the intensity scale (all points when the tile is smaller).
    skip_empty
        Do not yield patches without any street-level point.
    max_canvas_pixels
        Memory bound, see the module notes.
    seed
        Seed of the sample.

    Yields
    ------
    BevImage
        With ``meta`` keys ``patch``, ``patch_row``, ``patch_col`` besides the scales.

    Raises
    ------
    LasReadError, CRSError, UnitError
        From reading (missing/corrupt file, no or geographic CRS, absurd units).
    InputDataError
        If the tile has no points, no street-level points, or NaN coordinates.
    """
    name = str(path)
    check_patch_params(patch_size_m, overlap_m, canvas_px)
    bands = check_bands(bands)
    if sample_points < 1:
        raise InputDataError(f"sample_points must be positive, got {sample_points}")
    ground_acc = GroundAccumulator(cell_m=ground_cell_m, source=name)
    sample = _Sample(sample_points, np.random.default_rng(seed))
    lo = np.full(2, np.inf)
    hi = np.full(2, -np.inf)
    first = None
    for chunk in iter_chunks(path, crs=crs, chunk_points=chunk_points):
        if len(chunk) == 0:
            continue
        if first is None:
            first = chunk
        ground_acc.update(chunk.xyz_m)
        corners = chunk.to_crs_coords(np.stack([chunk.xyz_m.min(axis=0), chunk.xyz_m.max(axis=0)]))
        lo, hi = np.minimum(lo, corners[0, :2]), np.maximum(hi, corners[1, :2])
        sample.update(chunk.xyz_m, chunk.intensity)
    if first is None:
        raise InputDataError(f"{name}: no points in the file")
    ground = ground_acc.finish()
    street = street_level_mask(ground.height_above(sample.xyz))
    if not street.any():
        raise InputDataError(
            f"{name}: no street-level points (none within the street band around the local "
            "ground); check the vertical unit of the CRS (pass --crs) or that the tile is a "
            "street scan"
        )
    inten = None if sample.intensity is None else sample.intensity[street]
    has_intensity = inten is not None and bool(inten.any())
    if not has_intensity:
        intensity_range = None
        if "intensity" in bands:
            log.warning("%s: no intensity; the intensity band repeats the height band", name)
    elif intensity_range is None:
        intensity_range = intensity_scale(inten)
    if hi[0] <= lo[0] or hi[1] <= lo[1]:
        pad = 0.5 * patch_size_m / first.horizontal_unit_m
        lo, hi = lo - pad, hi + pad
    layout = patch_layout(
        (lo[0], lo[1], hi[0], hi[1]),
        unit_m=first.horizontal_unit_m,
        crs=first.crs,
        patch_size_m=patch_size_m,
        overlap_m=overlap_m,
        canvas_px=canvas_px,
    )
    base_meta = {"ground_cell_m": ground_acc.cell_m, "n_patches": len(layout)}
    for rows in _row_groups(layout, max_canvas_pixels):
        top = rows.start * layout.stride_px
        h_px = (len(rows) - 1) * layout.stride_px + layout.canvas_px
        t = layout.lattice.transform @ Affine.translation(0, top)
        canvas = RasterGrid(t, h_px, layout.lattice.width, layout.lattice.crs)
        sums = BandSums.zeros(canvas, intensity=has_intensity, height=True)
        chunks = iter_chunks(
            path, crs=crs, chunk_points=chunk_points, origin=first.origin, warn_units=False
        )
        for chunk in chunks:
            xy, h, ci = street_points(chunk, ground)
            accumulate_into(
                sums, xy[:, 0], xy[:, 1], intensity=ci if has_intensity else None, height_m=h
            )
        for r in rows:
            for c in range(layout.n_cols):
                index = r * layout.n_cols + c
                grid = layout.patch_grid(index)
                window = sums.window((r - rows.start) * layout.stride_px,
                                     c * layout.stride_px, grid)
                if skip_empty and window.n_points == 0:
                    log.debug("%s: patch %d has no street-level point; skipped", name, index)
                    continue
                yield encode_bands(
                    window,
                    intensity_range=intensity_range,
                    bands=bands,
                    density_saturation=density_saturation,
                    unit_m=layout.unit_m,
                    source=name,
                    meta={**base_meta, "patch": index, "patch_row": r, "patch_col": c},
                )
