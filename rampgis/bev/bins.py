"""Per-pixel sums and counts of points, the additive state of a BEV rendering.

:class:`BandSums` holds, on one :class:`~rampgis.bev.grid.RasterGrid`, the number of
points per pixel and the sums of their intensity and height. Sums of chunks add
(``a + b``, or :func:`accumulate_into` in place), so a tile streamed in pieces encodes to
the same image as one pass (:func:`rampgis.bev.render.encode_bands`).

Examples
--------
>>> from rampgis.bev.grid import RasterGrid
>>> g = RasterGrid.from_bounds(0, 0, 2, 1, pixel_size=1.0)
>>> a = accumulate_bands(g, [0.5, 1.5], [0.5, 0.5], height_m=[0.1, 0.3])
>>> b = accumulate_bands(g, [0.6], [0.2], height_m=[0.2])
>>> s = a + b
>>> s.count.tolist(), s.height_sum.round(3).tolist()
([[2, 1]], [[0.3, 0.3]])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rampgis.bev.grid import RasterGrid
from rampgis.errors import InputDataError

__all__ = ["BandSums", "accumulate_bands", "accumulate_into", "column_bounds"]


def column_bounds(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-column minimum and maximum of a 2-D array.

    The same as ``a.min(axis=0), a.max(axis=0)``, reduced one contiguous-strided column
    at a time: numpy's axis-0 reduction of a tall ``(n, 2)`` array is about 7x slower
    (0.09 s against 0.014 s for 4.4 M points).

    >>> column_bounds(np.array([[1.0, 5.0], [-2.0, 7.0], [3.0, 6.0]]))
    (array([-2.,  5.]), array([3., 7.]))
    """
    a = np.asarray(a)
    lo = np.array([a[:, j].min() for j in range(a.shape[1])], dtype=a.dtype)
    hi = np.array([a[:, j].max() for j in range(a.shape[1])], dtype=a.dtype)
    return lo, hi


@dataclass(frozen=True)
class BandSums:
    """Per-pixel sums and counts on a grid, the additive state of a rendering.

    ``intensity_sum`` is ``None`` when the points have no intensity, ``height_sum`` when
    they have no height.
    """

    grid: RasterGrid
    count: np.ndarray
    intensity_sum: np.ndarray | None = None
    height_sum: np.ndarray | None = None

    @classmethod
    def zeros(cls, grid: RasterGrid, *, intensity: bool, height: bool) -> BandSums:
        """Empty sums on *grid*, holding intensity and/or height sums."""

        def _z() -> np.ndarray:
            return np.zeros(grid.shape, dtype=np.float64)

        count = np.zeros(grid.shape, dtype=np.int64)
        return cls(grid, count, _z() if intensity else None, _z() if height else None)

    def __add__(self, other: BandSums) -> BandSums:
        if other.grid != self.grid:
            raise InputDataError("cannot add band sums of different grids")

        def _add(a, b):
            return None if a is None or b is None else a + b

        return BandSums(
            self.grid,
            self.count + other.count,
            _add(self.intensity_sum, other.intensity_sum),
            _add(self.height_sum, other.height_sum),
        )

    @property
    def n_points(self) -> int:
        """Points accumulated."""
        return int(self.count.sum())

    def window(self, row: int, col: int, grid: RasterGrid) -> BandSums:
        """The sums of *grid* (same lattice) whose top-left pixel is ``(row, col)`` here."""
        sl = np.s_[row : row + grid.height, col : col + grid.width]
        if self.count[sl].shape != grid.shape:
            raise InputDataError("window falls outside the accumulated grid")

        def _cut(a):
            return None if a is None else a[sl]

        return BandSums(grid, self.count[sl], _cut(self.intensity_sum), _cut(self.height_sum))


def _as_1d(name: str, values, n: int) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64).ravel()
    if a.shape != (n,):
        raise InputDataError(f"{name} must have {n} values, got {a.shape}")
    if not np.isfinite(a).all():
        raise InputDataError(f"{name} has NaN or infinite values; drop those points first")
    return a


def _flat_index(grid: RasterGrid, x, y) -> tuple[np.ndarray, np.ndarray, int]:
    """Flat pixel index of the points inside *grid*, their mask, and the point count."""
    x = np.asarray(x, dtype=np.float64).ravel()
    n = x.size
    x = _as_1d("x", x, n)
    y = _as_1d("y", y, n)
    rows, cols, inside = grid.pixel_index(x, y)
    return rows[inside] * grid.width + cols[inside], inside, n


def accumulate_into(sums: BandSums, x, y, *, intensity=None, height_m=None) -> None:
    """Add points to *sums* in place (one ``bincount`` per array over the touched span).

    Points outside the grid are dropped; coordinates are in the grid's (CRS) units.
    *intensity* / *height_m* are required exactly when *sums* holds those sums.
    """
    for name, values, total in (
        ("intensity", intensity, sums.intensity_sum),
        ("height_m", height_m, sums.height_sum),
    ):
        if (values is None) != (total is None):
            raise InputDataError(f"{name} must be given exactly when the sums hold it")
    flat, inside, n = _flat_index(sums.grid, x, y)
    if flat.size == 0:
        return
    lo = int(flat.min())
    flat -= lo
    span = int(flat.max()) + 1
    sums.count.reshape(-1)[lo : lo + span] += np.bincount(flat, minlength=span)
    for values, total in ((intensity, sums.intensity_sum), (height_m, sums.height_sum)):
        if total is not None:
            w = _as_1d("values", values, n)[inside]
            total.reshape(-1)[lo : lo + span] += np.bincount(flat, weights=w, minlength=span)


def accumulate_bands(grid: RasterGrid, x, y, *, intensity=None, height_m=None) -> BandSums:
    """Per-pixel point count and sums of intensity and height on a fresh :class:`BandSums`.

    Points outside *grid* are dropped. Coordinates are in the grid's units (CRS units).
    """
    flat, inside, n = _flat_index(grid, x, y)
    size = grid.height * grid.width

    def _sum(values) -> np.ndarray | None:
        if values is None:
            return None
        w = _as_1d("values", values, n)[inside]
        return np.bincount(flat, weights=w, minlength=size).reshape(grid.shape)

    count = np.bincount(flat, minlength=size).reshape(grid.shape)
    return BandSums(grid, count, _sum(intensity), _sum(height_m))
