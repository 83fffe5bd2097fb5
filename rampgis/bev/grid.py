"""North-up raster grids in a CRS, and exact point <-> pixel <-> map mapping.

A :class:`RasterGrid` is an affine transform (CRS units, row 0 at the top) plus a shape
and a CRS: the same triple a GeoTIFF stores, so any pixel of a BEV image maps back to the
map and, through the points that fell in it, to 3-D.

Examples
--------
>>> g = RasterGrid.from_bounds(100.0, 200.0, 110.0, 205.0, pixel_size=0.5)
>>> g.shape
(10, 20)
>>> g.pixel_to_map([0], [0])
(array([100.25]), array([204.75]))
>>> rows, cols, inside = g.pixel_index([100.1, 109.99, 111.0], [204.9, 200.01, 201.0])
>>> rows.tolist(), cols.tolist(), inside.tolist()
([0, 9, 8], [0, 19, 22], [True, True, False])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyproj
from affine import Affine

__all__ = ["RasterGrid", "accumulate"]


@dataclass(frozen=True)
class RasterGrid:
    """A north-up grid of square pixels.

    Attributes
    ----------
    transform
        Affine from (col, row) to map (x, y) in CRS units; pixel corners at integers.
    height, width
        Rows and columns.
    crs
        CRS of the map coordinates (``None`` when unknown).
    """

    transform: Affine
    height: int
    width: int
    crs: pyproj.CRS | None = None

    def __post_init__(self) -> None:
        t = self.transform
        if t.b != 0 or t.d != 0 or t.a <= 0 or t.e >= 0:
            raise ValueError("RasterGrid needs a north-up transform (a > 0, e < 0, no rotation)")
        if self.height < 1 or self.width < 1:
            raise ValueError(f"grid shape must be positive, got {self.height} x {self.width}")

    @classmethod
    def from_bounds(
        cls,
        xmin: float,
        ymin: float,
        xmax: float,
        ymax: float,
        *,
        pixel_size: float | None = None,
        shape: tuple[int, int] | None = None,
        crs: pyproj.CRS | None = None,
    ) -> RasterGrid:
        """Grid anchored at the top-left of the bounds.

        Give either *pixel_size* (CRS units; the grid covers the bounds, rounding up) or
        *shape* ``(height, width)`` (square pixels sized from the x extent).
        """
        if (pixel_size is None) == (shape is None):
            raise ValueError("give exactly one of pixel_size or shape")
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(f"empty bounds {(xmin, ymin, xmax, ymax)}")
        if shape is not None:
            height, width = int(shape[0]), int(shape[1])
            size = (xmax - xmin) / width
        else:
            size = float(pixel_size)
            if not size > 0:
                raise ValueError(f"pixel_size must be positive, got {pixel_size}")
            width = max(1, int(np.ceil((xmax - xmin) / size - 1e-9)))
            height = max(1, int(np.ceil((ymax - ymin) / size - 1e-9)))
        return cls(Affine(size, 0.0, xmin, 0.0, -size, ymax), height, width, crs)

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``."""
        return (self.height, self.width)

    @property
    def pixel_size(self) -> float:
        """Pixel edge in CRS units."""
        return float(self.transform.a)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the grid's outer pixel edges."""
        t = self.transform
        return (t.c, t.f + t.e * self.height, t.c + t.a * self.width, t.f)

    def map_to_pixel(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Continuous ``(col, row)`` of map points (pixel corners at integers)."""
        t = self.transform
        col = np.subtract(np.asarray(x, dtype=np.float64), t.c)
        col /= t.a
        row = np.subtract(np.asarray(y, dtype=np.float64), t.f)
        row /= t.e
        return col, row

    def pixel_to_map(self, col, row) -> tuple[np.ndarray, np.ndarray]:
        """Map coordinates of pixel *centres* ``(col, row)`` (integers or continuous)."""
        t = self.transform
        col = np.asarray(col, dtype=np.float64)
        row = np.asarray(row, dtype=np.float64)
        return t.c + t.a * (col + 0.5), t.f + t.e * (row + 0.5)

    def pixel_index(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integer ``(rows, cols)`` of the pixels holding each point, and an inside mask.

        Rows/cols of outside points are returned unclipped; use the mask.
        """
        col, row = self.map_to_pixel(x, y)
        # in place: the fresh arrays of map_to_pixel (allocations cost as much as the work)
        cols = np.floor(col, out=col).astype(np.int64)
        rows = np.floor(row, out=row).astype(np.int64)
        inside = (rows >= 0) & (rows < self.height) & (cols >= 0) & (cols < self.width)
        return rows, cols, inside

    def window(self, xmin: float, ymin: float, xmax: float, ymax: float) -> RasterGrid:
        """The sub-grid of whole pixels covering the given bounds, on the same lattice."""
        c0, r0 = self.map_to_pixel(xmin, ymax)
        c1, r1 = self.map_to_pixel(xmax, ymin)
        c0, r0 = int(np.floor(c0 + 1e-9)), int(np.floor(r0 + 1e-9))
        c1, r1 = int(np.ceil(c1 - 1e-9)), int(np.ceil(r1 - 1e-9))
        t = self.transform @ Affine.translation(c0, r0)
        return RasterGrid(t, max(1, r1 - r0), max(1, c1 - c0), self.crs)


def accumulate(grid: RasterGrid, x, y, values=None) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel sum of *values* (or of ones) and point count, by one ``bincount``.

    Parameters
    ----------
    grid
        Target grid.
    x, y
        Map coordinates (CRS units) of the points.
    values
        Per-point values to sum; ``None`` sums ones (then sum == count).

    Returns
    -------
    (sum, count)
        ``float64`` and ``int64`` arrays of the grid's shape; points outside are dropped.

    Examples
    --------
    >>> g = RasterGrid.from_bounds(0, 0, 2, 2, pixel_size=1.0)
    >>> s, n = accumulate(g, [0.5, 0.6, 1.5], [1.5, 1.4, 0.5], [2.0, 4.0, 1.0])
    >>> s.tolist(), n.tolist()
    ([[6.0, 0.0], [0.0, 1.0]], [[2, 0], [0, 1]])
    """
    rows, cols, inside = grid.pixel_index(x, y)
    flat = rows[inside] * grid.width + cols[inside]
    size = grid.height * grid.width
    count = np.bincount(flat, minlength=size).reshape(grid.shape)
    if values is None:
        return count.astype(np.float64), count
    v = np.asarray(values, dtype=np.float64)[inside]
    total = np.bincount(flat, weights=v, minlength=size).reshape(grid.shape)
    return total, count
