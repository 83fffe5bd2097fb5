"""A tile's BEV lattice from one read of the file: ground, street band and band sums.

:func:`render_lattice` gives the same raster values as :func:`rampgis.bev.patches.iter_patches`
(same ground, same street band, same intensity scale from the same seeded sample, same
band sums chunk by chunk) but reads the file once instead of twice, decompresses only the
dimensions it uses (x, y, z, intensity, classification) and keeps them (27 bytes a point)
between the ground pass and the band pass:

1. read: local metres of every point (the float64 steps of :func:`rampgis.io.iter_chunks`),
   intensity and classification;
2. ground: per-cell minima by ``np.minimum.at`` on a dense cell index (no sort), then the
   filters of :class:`~rampgis.bev.ground.GroundAccumulator`;
3. band sums: per block, height above ground, the street band, one flat pixel index on the
   tile-wide lattice, reused by the ``bincount`` of every band;
4. encode once on the lattice; each patch is a window of it (:meth:`LatticeRender.patches`),
   never re-binned.

Memory is those arrays plus one block of float64 temporaries, so it suits one tile
(tens of millions of points); :func:`iter_patches` stays the bounded-memory streamer.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import laspy
import numpy as np
import pyproj
from scipy import ndimage

from rampgis.bev.bins import BandSums
from rampgis.bev.ground import GroundModel, ground_from_minima, street_level_mask
from rampgis.bev.patches import (
    CANVAS_PX,
    OVERLAP_M,
    PATCH_SIZE_M,
    PatchLayout,
    check_patch_params,
    patch_layout,
)
from rampgis.bev.render import (
    BANDS,
    DENSITY_SATURATION,
    BevImage,
    check_bands,
    encode_bands,
    intensity_scale,
)
from rampgis.errors import InputDataError, LasReadError
from rampgis.io.las import (
    _READ_ERRORS,
    DEFAULT_CHUNK_POINTS,
    _header_frame,
    _local_m,
    _name,
    _open,
)

__all__ = ["NON_GROUND_CLASSES", "LatticeRender", "only_non_ground", "render_lattice"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: ASPRS classes that are never street level: vegetation (3-5), building (6), noise (7, 18).
NON_GROUND_CLASSES: frozenset[int] = frozenset({3, 4, 5, 6, 7, 18})


def only_non_ground(classification: np.ndarray) -> bool:
    """Whether every point is of a class in :data:`NON_GROUND_CLASSES` (vegetation,
    building, noise): nothing on the street to detect. ``False`` for no points.

    >>> only_non_ground(np.array([5, 6, 5], np.uint8)), only_non_ground(np.array([2, 5]))
    (True, False)
    """
    present = np.flatnonzero(np.bincount(np.asarray(classification), minlength=1)).tolist()
    return bool(present) and NON_GROUND_CLASSES.issuperset(present)


#: Points decoded per read: the record buffer (~15 MB) stays under glibc's mmap threshold,
#: so it is reused instead of page-faulted in afresh for every chunk.
_READ_CHUNK = 1 << 19

_DIMS = (
    laspy.DecompressionSelection.XY_RETURNS_CHANNEL
    | laspy.DecompressionSelection.Z
    | laspy.DecompressionSelection.INTENSITY
    | laspy.DecompressionSelection.CLASSIFICATION
)


@dataclass
class LatticeRender:
    """The encoded tile-wide lattice and its patch layout.

    ``image`` is ``None`` when the tile has nothing to detect in (``reason`` says why:
    only vegetation / building / noise classes). ``timings`` holds seconds per stage
    (``read``, ``ground``, ``bands``, ``encode``).
    """

    layout: PatchLayout
    image: BevImage | None
    count: np.ndarray | None
    has_intensity: bool
    n_points: int
    source: str
    crs: pyproj.CRS | None
    reason: str | None = None
    meta: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def patches(self, *, skip_empty: bool = True) -> list[BevImage]:
        """The patches (views of the lattice), north-west first, row by row.

        With *skip_empty*, patches without a street-level point are left out.
        """
        if self.image is None:
            return []
        lay, px = self.layout, self.layout.canvas_px
        out = []
        for i in range(len(lay)):
            r, c = lay.offset(i)
            n = int(self.count[r : r + px, c : c + px].sum())
            if skip_empty and n == 0:
                continue
            pr, pc = divmod(i, lay.n_cols)
            out.append(BevImage(
                self.image.bands[:, r : r + px, c : c + px], self.image.band_names,
                lay.patch_grid(i), self.source,
                {**self.image.meta, **self.meta, "n_points": n, "patch": i, "patch_row": pr,
                 "patch_col": pc},
            ))
        return out


@dataclass
class _Points:
    """Local metres (float64, as :attr:`rampgis.io.PointTile.xyz_m`), intensity, class."""

    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    intensity: np.ndarray | None
    classification: np.ndarray
    origin: np.ndarray
    unit: np.ndarray  # metres per CRS unit, x y z
    crs: pyproj.CRS


def _read_points(path, crs, chunk_points: int, laz_backend) -> _Points:
    name = _name(path)
    kwargs: dict = {"decompression_selection": _DIMS}
    if laz_backend is not None:
        kwargs["laz_backend"] = laz_backend
    with _open(path, **kwargs) as reader:
        header = reader.header
        the_crs, _, unit, origin = _header_frame(header, crs, name)
        n_max = int(header.point_count)
        has_int = "intensity" in set(header.point_format.dimension_names)
        scales = np.asarray(header.scales, dtype=np.float64)
        offsets = np.asarray(header.offsets, dtype=np.float64)
        xyz = [np.empty(n_max) for _ in range(3)]
        inten = np.empty(n_max, np.uint16) if has_int else None
        cls = np.empty(n_max, np.uint8)
        o = 0
        try:
            for chunk in reader.chunk_iterator(min(chunk_points, _READ_CHUNK)):
                k = len(chunk)
                if o + k > n_max:
                    raise ValueError("more points than the header says")
                a = chunk.array
                for axis, dim in enumerate("XYZ"):
                    _local_m(a[dim], scales[axis], offsets[axis], origin[axis], unit[axis],
                             out=xyz[axis][o : o + k])
                if inten is not None:
                    inten[o : o + k] = a["intensity"]
                cls[o : o + k] = chunk.classification
                o += k
        except _READ_ERRORS as exc:
            raise LasReadError(
                f"{name}: the file ends early or is corrupt ({exc}); re-export or re-copy it"
            ) from exc
    return _Points(xyz[0][:o], xyz[1][:o], xyz[2][:o], None if inten is None else inten[:o],
                   cls[:o], origin, unit, the_crs)


def _to_pixel(v_m: np.ndarray, unit: float, origin: float, c: float, a: float) -> np.ndarray:
    """``floor(((v_m / unit + origin) - c) / a)`` as int64, in place on a float temporary."""
    t = v_m / unit
    t += origin
    t -= c
    t /= a
    np.floor(t, out=t)
    return t.astype(np.int64)


def _height_above(ground: GroundModel, x_m, y_m, z_m) -> np.ndarray:
    """``z - ground.height_at(x, y)`` with one preallocated coordinate array."""
    t = ground.grid.transform
    coords = np.empty((2, len(x_m)))
    r, c = coords[0], coords[1]
    np.subtract(y_m, t.f, out=r)
    r /= t.e
    r -= 0.5
    np.subtract(x_m, t.c, out=c)
    c /= t.a
    c -= 0.5
    g = ndimage.map_coordinates(ground.heights_m, coords, order=1, mode="nearest")
    np.subtract(z_m, g, out=g)
    return g


def _cell(v_m: np.ndarray, cell: float) -> np.ndarray:
    """``floor(v_m / cell)`` as int64 (``/ 1.0`` is exact, so skipped)."""
    t = np.floor(v_m / cell if cell != 1.0 else v_m)
    return t.astype(np.int64)


def _sample_indices(n: int, size: int, seed: int, block: int) -> np.ndarray:
    """Indices of the *size* points with the smallest keys of a seeded uniform stream.

    The same sample as :class:`rampgis.bev.patches._Sample` fed block by block (the keys
    are one ``Generator.random`` stream), found from a candidate threshold instead of a
    partition per block.
    """
    if n <= size:
        return np.arange(n)
    rng = np.random.default_rng(seed)
    thr = min(1.0, 1.05 * size / n + 4.0 * np.sqrt(size) / n)
    idx, keys = [], []
    for s in range(0, n, block):
        k = rng.random(min(block, n - s))
        sel = np.flatnonzero(k < thr)
        idx.append(sel + s)
        keys.append(k[sel])
    idx_a, keys_a = np.concatenate(idx), np.concatenate(keys)
    if len(idx_a) < size:  # astronomically unlikely: take the exact partition
        keys_a = np.random.default_rng(seed).random(n)
        idx_a = np.arange(n)
    keep = np.argpartition(keys_a, size - 1)[:size]
    return np.sort(idx_a[keep])


def render_lattice(
    path: str | os.PathLike,
    *,
    crs: str | int | pyproj.CRS | None = None,
    chunk_points: int = DEFAULT_CHUNK_POINTS,
    patch_size_m: float = PATCH_SIZE_M,
    overlap_m: float = OVERLAP_M,
    canvas_px: int = CANVAS_PX,
    bands: Sequence[str] = BANDS,
    density_saturation: float = DENSITY_SATURATION,
    ground_cell_m: float = 1.0,
    sample_points: int = 1_000_000,
    seed: int = 0,
    laz_backend=None,
    warn_no_intensity: bool = True,
) -> LatticeRender:
    """Read *path* once and encode its street-level points on the patch lattice.

    Parameters as :func:`rampgis.bev.patches.iter_patches` (the patch rasters are the
    same); *laz_backend* is a :class:`laspy.LazBackend` (default laspy's choice);
    *warn_no_intensity* false leaves the no-intensity warning to the caller.
    A tile whose points are all classified vegetation, building or noise
    (:data:`NON_GROUND_CLASSES`) gives an empty render (``image`` ``None``).

    Raises
    ------
    LasReadError, CRSError, UnitError
        From reading.
    InputDataError
        If the tile has no points or no street-level points.
    """
    name = str(path)
    check_patch_params(patch_size_m, overlap_m, canvas_px)
    bands = check_bands(bands)
    if sample_points < 1:
        raise InputDataError(f"sample_points must be positive, got {sample_points}")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    pts = _read_points(path, crs, chunk_points, laz_backend)
    n = len(pts.x_m)
    timings["read"] = time.perf_counter() - t0
    if n == 0:
        raise InputDataError(f"{name}: no points in the file")
    hu = float(pts.unit[0])

    # extent and lattice as iter_patches
    ends_m = np.array([[pts.x_m.min(), pts.y_m.min()], [pts.x_m.max(), pts.y_m.max()]])
    lo = ends_m[0] / pts.unit[:2] + pts.origin[:2]
    hi = ends_m[1] / pts.unit[:2] + pts.origin[:2]
    if hi[0] <= lo[0] or hi[1] <= lo[1]:
        pad = 0.5 * patch_size_m / hu
        lo, hi = lo - pad, hi + pad
    layout = patch_layout(
        (lo[0], lo[1], hi[0], hi[1]), unit_m=hu, crs=pts.crs, patch_size_m=patch_size_m,
        overlap_m=overlap_m, canvas_px=canvas_px,
    )
    meta = {"ground_cell_m": float(ground_cell_m), "n_patches": len(layout)}
    out = LatticeRender(layout, None, None, False, n, name, pts.crs, meta=meta, timings=timings)
    if only_non_ground(pts.classification):
        out.reason = "only vegetation, building or noise points (no ground-like class)"
        return out

    # ground: per-cell minima on a dense cell raster
    t0 = time.perf_counter()
    if not ground_cell_m > 0:
        raise InputDataError(f"ground cell_m must be positive, got {ground_cell_m}")
    cell = float(ground_cell_m)
    cx = np.floor(ends_m[:, 0] / cell).astype(np.int64)
    cy = np.floor(ends_m[:, 1] / cell).astype(np.int64)
    c0, c1, r0, r1 = int(cx.min()), int(cx.max()), int(cy.min()), int(cy.max())
    gw, gh = c1 - c0 + 1, r1 - r0 + 1
    zmin = np.full(gh * gw, np.inf)
    for s in range(0, n, chunk_points):
        sl = slice(s, s + chunk_points)
        ix = _cell(pts.x_m[sl], cell) - c0
        iy = _cell(pts.y_m[sl], cell)
        np.subtract(r1, iy, out=iy)
        iy *= gw
        flat = iy
        flat += ix
        np.minimum.at(zmin, flat, pts.z_m[sl])
    raw = zmin.reshape(gh, gw)
    raw[np.isinf(raw)] = np.nan
    ground: GroundModel = ground_from_minima(raw, c0, r1, cell_m=cell, window_cells=5,
                                             percentile=50.0)
    timings["ground"] = time.perf_counter() - t0

    # band sums: one flat lattice index per block, reused by every band
    t0 = time.perf_counter()
    grid = layout.lattice
    tr = grid.transform
    size = grid.height * grid.width
    sample = _sample_indices(n, sample_points, seed, chunk_points)
    sample_street = np.zeros(len(sample), bool)
    has_int_dim = pts.intensity is not None
    count = np.zeros(size, np.int64)
    isum = np.zeros(size) if has_int_dim else None
    hsum = np.zeros(size)
    for s in range(0, n, chunk_points):
        sl = slice(s, s + chunk_points)
        x_m, y_m = pts.x_m[sl], pts.y_m[sl]
        h = _height_above(ground, x_m, y_m, pts.z_m[sl])
        keep = street_level_mask(h)
        a, b = np.searchsorted(sample, [s, s + len(x_m)])
        sample_street[a:b] = keep[sample[a:b] - s]
        cols = _to_pixel(x_m[keep], hu, pts.origin[0], tr.c, tr.a)
        rows = _to_pixel(y_m[keep], hu, pts.origin[1], tr.f, tr.e)
        h = h[keep]
        w = None if isum is None else pts.intensity[sl][keep]
        if len(rows) == 0:
            continue
        if (rows.min() < 0 or rows.max() >= grid.height or cols.min() < 0
                or cols.max() >= grid.width):
            inside = (rows >= 0) & (rows < grid.height) & (cols >= 0) & (cols < grid.width)
            rows, cols, h = rows[inside], cols[inside], h[inside]
            w = None if w is None else w[inside]
        flat = rows
        flat *= grid.width
        flat += cols
        count += np.bincount(flat, minlength=size)
        hsum += np.bincount(flat, weights=h, minlength=size)
        if w is not None:  # bincount sums uint16 weights as float64
            isum += np.bincount(flat, weights=w, minlength=size)
    timings["bands"] = time.perf_counter() - t0
    if not sample_street.any():
        raise InputDataError(
            f"{name}: no street-level points (none within the street band around the local "
            "ground); check the vertical unit of the CRS (pass --crs) or that the tile is a "
            "street scan"
        )

    t0 = time.perf_counter()
    inten = None if pts.intensity is None else pts.intensity[sample[sample_street]]
    has_intensity = inten is not None and bool(inten.any())
    intensity_range = None
    if not has_intensity:
        isum = None
        if "intensity" in bands and warn_no_intensity:
            log.warning("%s: no intensity; the intensity band repeats the height band", name)
    else:
        intensity_range = intensity_scale(inten)
    shape = grid.shape
    sums = BandSums(grid, count.reshape(shape), None if isum is None else isum.reshape(shape),
                    hsum.reshape(shape))
    out.image = encode_bands(sums, intensity_range=intensity_range, bands=bands,
                             density_saturation=density_saturation, unit_m=layout.unit_m,
                             source=name, meta=meta)
    out.count = sums.count
    out.has_intensity = has_intensity
    timings["encode"] = time.perf_counter() - t0
    return out
