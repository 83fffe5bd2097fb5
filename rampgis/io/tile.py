"""The :class:`PointTile`: one point cloud in local metres with its CRS and origin."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyproj

from rampgis.errors import InputDataError

__all__ = ["PASS_CHUNK_POINTS", "PointTile", "chunk_slices", "in_box"]

#: Points taken at a time by passes over a whole tile (ground minima, heights above
#: ground, box tests). A slice's temporaries (8 MB a column) are reused by the
#: allocator; whole-tile temporaries (50 MB a column for 6 M points) are mapped fresh
#: from the kernel each time, and their first touch cost as much as the arithmetic.
PASS_CHUNK_POINTS = 1 << 20


def chunk_slices(n: int, chunk_points: int = PASS_CHUNK_POINTS) -> list[slice]:
    """Consecutive slices of at most *chunk_points* covering ``range(n)``.

    >>> chunk_slices(5, 2)
    [slice(0, 2, None), slice(2, 4, None), slice(4, 5, None)]
    >>> chunk_slices(0)
    []
    """
    return [slice(a, min(a + chunk_points, n)) for a in range(0, n, chunk_points)]


def in_box(xy: np.ndarray, box) -> np.ndarray:
    """Mask of the points ``(n, 2)`` inside ``(xmin, ymin, xmax, ymax)``, edges included.

    >>> in_box(np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 1.0]]), (0.0, 0.0, 1.0, 2.0)).tolist()
    [True, True, False]
    """
    xmin, ymin, xmax, ymax = box
    x, y = xy[:, 0], xy[:, 1]
    return (x >= xmin) & (y >= ymin) & (x <= xmax) & (y <= ymax)


@dataclass
class PointTile:
    """A point cloud shifted to a local origin and scaled to metres.

    ``xyz_m = (crs_coords - origin) * [horizontal_unit_m, horizontal_unit_m,
    vertical_unit_m]``, so every length inside the library is metres while output
    geometries return to the input CRS with :meth:`to_crs_coords`.

    Attributes
    ----------
    xyz_m : (n, 3) float64
        Local coordinates in metres.
    intensity : (n,) uint16 or None
        Return intensity, ``None`` when the file has none.
    classification : (n,) uint8
        LAS classification (ASPRS codes or ramp component codes 120-125).
    crs : pyproj.CRS or None
        Horizontal (or compound) CRS of the source.
    origin : (3,) float64
        Local origin in CRS units.
    horizontal_unit_m, vertical_unit_m : float
        Metres per CRS unit, horizontal and vertical.
    source : str
        File name or description, used in every error message.
    rgb : (n, 3) uint16 or None
        Colour when the file has it.
    """

    xyz_m: np.ndarray
    intensity: np.ndarray | None
    classification: np.ndarray
    crs: pyproj.CRS | None
    origin: np.ndarray
    horizontal_unit_m: float = 1.0
    vertical_unit_m: float = 1.0
    source: str = "<memory>"
    rgb: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.xyz_m = np.asarray(self.xyz_m, dtype=np.float64)
        if self.xyz_m.ndim != 2 or self.xyz_m.shape[1] != 3:
            raise InputDataError(f"{self.source}: xyz must be (n, 3), got {self.xyz_m.shape}")
        n = len(self.xyz_m)
        self.classification = np.asarray(self.classification, dtype=np.uint8)
        if self.classification.shape != (n,):
            raise InputDataError(f"{self.source}: classification must have {n} values")
        if self.intensity is not None:
            self.intensity = np.asarray(self.intensity, dtype=np.uint16)
            if self.intensity.shape != (n,):
                raise InputDataError(f"{self.source}: intensity must have {n} values")
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(3)

    def __len__(self) -> int:
        return len(self.xyz_m)

    @property
    def unit_scale_m(self) -> np.ndarray:
        """Metres per CRS unit for x, y, z."""
        h, v = self.horizontal_unit_m, self.vertical_unit_m
        return np.array([h, h, v], dtype=np.float64)

    def to_crs_coords(self, xyz_m: np.ndarray) -> np.ndarray:
        """Local metres back to CRS coordinates (float64)."""
        return np.asarray(xyz_m, dtype=np.float64) / self.unit_scale_m + self.origin

    def to_crs_xy(self, xyz_m: np.ndarray) -> np.ndarray:
        """Local metres back to CRS ``x, y`` (float64, ``(n, 2)``): the plan part of
        :meth:`to_crs_coords` without converting the heights (4-5x faster on a tile)."""
        xy = np.asarray(xyz_m)[:, :2].astype(np.float64)
        xy /= self.horizontal_unit_m
        xy += self.origin[:2]
        return xy

    def box_indices(self, boxes, chunk_points: int = PASS_CHUNK_POINTS) -> list[np.ndarray]:
        """Indices of the points inside each box (CRS units, edges included; the same
        points as :func:`in_box` on :meth:`to_crs_xy`), converted a slice at a time."""
        boxes = [tuple(float(v) for v in b) for b in boxes]
        found: list[list[np.ndarray]] = [[] for _ in boxes]
        for sl in chunk_slices(len(self), chunk_points):
            xy = self.to_crs_xy(self.xyz_m[sl])
            for k, box in enumerate(boxes):
                found[k].append(np.flatnonzero(in_box(xy, box)) + sl.start)
        return [np.concatenate(f) if f else np.zeros(0, np.int64) for f in found]

    def from_crs_coords(self, xyz: np.ndarray) -> np.ndarray:
        """CRS coordinates to local metres."""
        return (np.asarray(xyz, dtype=np.float64) - self.origin) * self.unit_scale_m

    def subset(self, mask: np.ndarray) -> PointTile:
        """A new tile with the points selected by a boolean mask or index array."""
        return PointTile(
            xyz_m=self.xyz_m[mask],
            intensity=None if self.intensity is None else self.intensity[mask],
            classification=self.classification[mask],
            crs=self.crs,
            origin=self.origin.copy(),
            horizontal_unit_m=self.horizontal_unit_m,
            vertical_unit_m=self.vertical_unit_m,
            source=self.source,
            rgb=None if self.rgb is None else self.rgb[mask],
            extra=dict(self.extra),
        )
