"""A local ground estimate, so street grades and hills do not matter to the BEV bands.

The ground is a coarse raster (default 1 m cells, in local metres) of a *low statistic*
of z: the per-cell minimum, then a robust neighbourhood filter (a percentile filter,
default the median over 5 x 5 cells) that removes isolated low outliers and the cells
whose lowest point is a car body, a bin or a low branch. Empty cells (scan shadows under
cars, areas outside the scan) take the value of the nearest measured cell.

Heights above that ground select the *street level*: road, gutter, curb, sidewalk and
ramps lie within a few decimetres of it, car bodies, trees and building walls above.

The estimate builds from chunks (:class:`GroundAccumulator`), so a tile never has to be
in memory at once; only one minimum per occupied cell is kept.

Examples
--------
>>> rng = np.random.default_rng(0)
>>> xy = rng.uniform(0, 20, (4000, 2))
>>> z = 0.06 * xy[:, 0]                       # a 6 % grade along x
>>> g = GroundModel.from_points(np.column_stack([xy, z]))
>>> bool(abs(g.height_at(10.0, 10.0) - 0.6) < 0.05)
True
>>> street_level_mask([-0.5, 0.0, 0.15, 1.2]).tolist()
[False, True, True, False]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from affine import Affine
from scipy import ndimage

from rampgis.bev.bins import column_bounds
from rampgis.bev.grid import RasterGrid
from rampgis.errors import InputDataError
from rampgis.io.tile import chunk_slices

__all__ = [
    "GroundModel",
    "GroundAccumulator",
    "estimate_ground",
    "ground_from_minima",
    "street_level_mask",
    "STREET_BELOW_M",
    "STREET_ABOVE_M",
]

#: Street level reaches this far below the ground estimate (gutter pans, drains) ...
STREET_BELOW_M = 0.3
#: ... and this far above it (a curb is ~0.15 m; a sidewalk behind it a little more).
STREET_ABOVE_M = 0.5


def street_level_mask(
    height_above_ground_m, below_m: float = STREET_BELOW_M, above_m: float = STREET_ABOVE_M
) -> np.ndarray:
    """Points within ``[-below_m, +above_m]`` of the ground: road, gutter, curb, ramps.

    Parameters
    ----------
    height_above_ground_m
        Heights of the points above the local ground, metres.
    below_m, above_m
        Kept band below and above the ground, metres (both non-negative).

    Returns
    -------
    numpy.ndarray of bool
        ``True`` for street-level points; NaN heights are ``False``.
    """
    if below_m < 0 or above_m < 0:
        raise InputDataError(f"street band must be non-negative, got {below_m}, {above_m}")
    h = np.asarray(height_above_ground_m, dtype=np.float64)
    return (h >= -below_m) & (h <= above_m)


@dataclass(frozen=True)
class GroundModel:
    """Ground heights on a coarse raster, in local metres.

    Attributes
    ----------
    grid
        Cell layout in local metres (``crs`` is ``None``: the frame of
        :attr:`rampgis.io.PointTile.xyz_m`).
    heights_m
        ``(H, W)`` ground height of each cell centre, metres.
    """

    grid: RasterGrid
    heights_m: np.ndarray

    def __post_init__(self) -> None:
        if self.heights_m.shape != self.grid.shape:
            raise InputDataError(
                f"ground heights {self.heights_m.shape} do not match the grid {self.grid.shape}"
            )

    @property
    def cell_m(self) -> float:
        """Cell edge, metres."""
        return self.grid.pixel_size

    def height_at(self, x, y) -> np.ndarray:
        """Ground height at local ``(x, y)`` metres, bilinear between cell centres.

        Outside the raster the nearest edge value is held.
        """
        col, row = self.grid.map_to_pixel(x, y)
        coords = np.stack([np.ravel(row) - 0.5, np.ravel(col) - 0.5])
        out = ndimage.map_coordinates(self.heights_m, coords, order=1, mode="nearest")
        return out.reshape(np.shape(np.asarray(x, dtype=np.float64)))

    def height_above(self, xyz_m) -> np.ndarray:
        """Height of each point ``(n, 3)`` above the ground, metres (a slice of
        :data:`~rampgis.io.tile.PASS_CHUNK_POINTS` at a time)."""
        xyz = np.asarray(xyz_m, dtype=np.float64)
        out = np.empty(len(xyz), dtype=np.float64)
        for sl in chunk_slices(len(xyz)):
            part = xyz[sl]
            np.subtract(part[:, 2], self.height_at(part[:, 0], part[:, 1]), out=out[sl])
        return out

    @classmethod
    def from_points(cls, xyz_m, **kwargs) -> GroundModel:
        """Ground of an in-memory cloud (a slice at a time; the same minima as one
        update); keywords as :class:`GroundAccumulator`."""
        acc = GroundAccumulator(**kwargs)
        xyz = getattr(xyz_m, "xyz_m", xyz_m)
        for sl in chunk_slices(len(xyz)):
            acc.update(xyz[sl])
        return acc.finish()


_KEY_OFFSET = np.int64(2**31)


def _cell_keys(cells: np.ndarray) -> np.ndarray:
    """One ``uint64`` key per integer cell ``(ix, iy)``, ``|ix|, |iy| < 2**31``."""
    shifted = (cells + _KEY_OFFSET).astype(np.uint64)
    return (shifted[:, 0] << np.uint64(32)) | shifted[:, 1]


def _key_cells(keys: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_cell_keys`."""
    ix = (keys >> np.uint64(32)).astype(np.int64) - _KEY_OFFSET
    iy = (keys & np.uint64(0xFFFFFFFF)).astype(np.int64) - _KEY_OFFSET
    return np.column_stack([ix, iy])


class GroundAccumulator:
    """Streaming builder of a :class:`GroundModel`: ``update(chunk)`` ... ``finish()``.

    Parameters
    ----------
    cell_m
        Cell edge, metres.
    window_cells
        Edge of the square neighbourhood of the robust filter, in cells (odd, >= 1).
    percentile
        Percentile of the cell minima taken over the neighbourhood (50: median). Lower
        values hug the ground more tightly where objects cover many cells.
    source
        Named in error messages.

    Notes
    -----
    Only one ``(cell, min z)`` pair per occupied cell is kept between chunks, so memory is
    bounded by the area of the tile, not its number of points.
    """

    def __init__(
        self,
        *,
        cell_m: float = 1.0,
        window_cells: int = 5,
        percentile: float = 50.0,
        source: str = "<memory>",
    ) -> None:
        if not cell_m > 0:
            raise InputDataError(f"ground cell_m must be positive, got {cell_m}")
        if window_cells < 1 or window_cells % 2 == 0:
            raise InputDataError(f"window_cells must be odd and >= 1, got {window_cells}")
        if not 0.0 <= percentile <= 100.0:
            raise InputDataError(f"percentile must be in [0, 100], got {percentile}")
        self.cell_m = float(cell_m)
        self.window_cells = int(window_cells)
        self.percentile = float(percentile)
        self.source = source
        self._keys = np.empty(0, dtype=np.uint64)
        self._zmin = np.empty(0, dtype=np.float64)

    def update(self, xyz_m) -> None:
        """Add points ``(n, 3)`` in local metres (or a :class:`~rampgis.io.PointTile`)."""
        xyz = np.asarray(getattr(xyz_m, "xyz_m", xyz_m), dtype=np.float64)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise InputDataError(f"{self.source}: points must be (n, 3), got {xyz.shape}")
        if len(xyz) == 0:
            return
        if not np.isfinite(xyz).all():
            raise InputDataError(
                f"{self.source}: some coordinates are NaN or infinite; drop them first "
                "(e.g. pdal translate with a filters.range on X, Y, Z)"
            )
        cells = np.floor(xyz[:, :2] / self.cell_m).astype(np.int64)
        lo, hi = column_bounds(cells)
        if self.n_cells:
            old = _key_cells(self._keys)
            lo, hi = np.minimum(lo, old.min(axis=0)), np.maximum(hi, old.max(axis=0))
        w, h = (hi - lo + 1).tolist()
        if w * h <= max(4 * (len(cells) + self.n_cells), 1 << 16):
            # a dense cell grid: minima without sorting the points
            zmin = np.full(w * h, np.inf)
            np.minimum.at(zmin, (cells[:, 1] - lo[1]) * w + (cells[:, 0] - lo[0]), xyz[:, 2])
            if self.n_cells:
                np.minimum.at(zmin, (old[:, 1] - lo[1]) * w + (old[:, 0] - lo[0]), self._zmin)
            occ = np.flatnonzero(np.isfinite(zmin))
            occ_cells = np.column_stack([occ % w + lo[0], occ // w + lo[1]])
            keys = _cell_keys(occ_cells)
            order = np.argsort(keys)
            self._keys, self._zmin = keys[order], zmin[occ][order]
            return
        keys = np.concatenate([self._keys, _cell_keys(cells)])
        z = np.concatenate([self._zmin, xyz[:, 2]])
        uniq, inverse = np.unique(keys, return_inverse=True)
        zmin = np.full(len(uniq), np.inf)
        np.minimum.at(zmin, inverse.ravel(), z)
        self._keys, self._zmin = uniq, zmin

    @property
    def n_cells(self) -> int:
        """Occupied cells so far."""
        return len(self._zmin)

    def finish(self) -> GroundModel:
        """The filtered, gap-filled :class:`GroundModel`.

        Raises
        ------
        InputDataError
            If no point was added.
        """
        if self.n_cells == 0:
            raise InputDataError(f"{self.source}: no points to estimate the ground from")
        cells = _key_cells(self._keys)
        (c0, r0), (c1, r1) = column_bounds(cells)
        width, height = int(c1 - c0 + 1), int(r1 - r0 + 1)
        # row 0 at the top (north): the cell index along y grows north, rows grow south
        rows = r1 - cells[:, 1]
        cols = cells[:, 0] - c0
        raw = np.full((height, width), np.nan)
        raw[rows, cols] = self._zmin
        return ground_from_minima(raw, int(c0), int(r1), cell_m=self.cell_m,
                                  window_cells=self.window_cells, percentile=self.percentile)


def ground_from_minima(
    raw: np.ndarray, c0: int, r1: int, *, cell_m: float, window_cells: int, percentile: float
) -> GroundModel:
    """The :class:`GroundModel` of per-cell minima *raw* (NaN = empty cell), row 0 north.

    *c0* is the integer x-cell index of column 0 and *r1* the y-cell index of row 0 (cells
    are ``floor(xy / cell_m)``). Empty cells take the nearest measured value, then the
    percentile filter of :class:`GroundAccumulator` runs.
    """
    height, width = raw.shape
    empty = np.isnan(raw)
    if empty.any():
        idx = ndimage.distance_transform_edt(empty, return_distances=False, return_indices=True)
        raw = raw[idx[0], idx[1]]
    if window_cells > 1:
        raw = ndimage.percentile_filter(raw, percentile, size=window_cells, mode="nearest")
    transform = Affine(cell_m, 0.0, c0 * cell_m, 0.0, -cell_m, (r1 + 1) * cell_m)
    return GroundModel(RasterGrid(transform, height, width, None), raw)


def estimate_ground(xyz_m, **kwargs) -> GroundModel:
    """Ground of an in-memory cloud ``(n, 3)`` local metres; see :class:`GroundAccumulator`."""
    return GroundModel.from_points(xyz_m, **kwargs)
