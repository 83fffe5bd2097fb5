"""Top-down (bird's-eye-view) rendering of street-level points into uint8 bands.

A :class:`BevImage` is a ``(C, H, W)`` uint8 stack on a georeferenced
:class:`~rampgis.bev.grid.RasterGrid` (CRS coordinates), with the normalisation in
``meta`` so every value maps back to physical units. Value 0 always means *no point in
the pixel*; measured pixels use 1..255.

Bands (:data:`BANDS`):

``intensity``
    Mean return intensity of the pixel's points, mapped linearly from ``[lo, hi]``
    (:func:`intensity_scale`: robust 1st / 99th percentiles of the tile) to 1..255 and
    clipped. Without intensity it is a copy of the height band (``meta
    ["intensity_source"] == "height"``), with a warning.
``height``
    Mean height above the local ground (:mod:`rampgis.bev.ground`), mapped linearly from
    :data:`HEIGHT_RANGE_M` = [-0.3, +0.5] m to 1..255 and clipped.
``density``
    Points per pixel ``n``, log-scaled: ``1 + 254 * min(1, ln n / ln s)`` with the
    saturation ``s`` = :data:`DENSITY_SATURATION` points (1 point -> 1, ``s`` or more ->
    255).

Accumulation (:mod:`rampgis.bev.bins`: per-pixel sums and counts by ``bincount``) is
separate from encoding (:func:`encode_bands`), so chunks of a tile can be summed and
encoded once, giving the same image as one pass. ``BandSums``, ``accumulate_bands`` and
``accumulate_into`` are re-exported here.

Examples
--------
>>> from rampgis.bev.grid import RasterGrid
>>> g = RasterGrid.from_bounds(0, 0, 2, 1, pixel_size=1.0)
>>> img = render_points([0.5, 0.5, 1.5], [0.5, 0.5, 0.5], grid=g,
...                     intensity=[100, 300, 1000], height_m=[0.1, 0.1, 0.5],
...                     intensity_range=(0.0, 1000.0))
>>> img.band("intensity").tolist(), img.band("height").tolist()
([[52, 255]], [[128, 255]])
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pyproj

from rampgis import __version__
from rampgis.bev.bins import BandSums, accumulate_bands, accumulate_into
from rampgis.bev.grid import RasterGrid
from rampgis.bev.ground import STREET_ABOVE_M, STREET_BELOW_M, GroundModel, street_level_mask
from rampgis.errors import CRSError, InputDataError
from rampgis.io.tile import PointTile, chunk_slices

__all__ = [
    "BANDS",
    "HEIGHT_RANGE_M",
    "DENSITY_SATURATION",
    "BevImage",
    "BandSums",
    "intensity_scale",
    "accumulate_bands",
    "accumulate_into",
    "check_bands",
    "check_projected",
    "encode_bands",
    "render_points",
    "render_tile",
    "street_points",
    "tile_grid",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

BANDS: tuple[str, ...] = ("intensity", "height", "density")
#: Heights above ground (m) mapped to 1 and 255 of the ``height`` band.
HEIGHT_RANGE_M: tuple[float, float] = (-STREET_BELOW_M, STREET_ABOVE_M)
#: Points per pixel at which the ``density`` band saturates (255).
DENSITY_SATURATION = 16


@dataclass(frozen=True)
class BevImage:
    """A georeferenced BEV raster.

    Attributes
    ----------
    bands
        ``(C, H, W)`` uint8; 0 = no point, 1..255 = scaled value.
    band_names
        Name of each band, from :data:`BANDS`.
    grid
        Pixel layout in the CRS of the source (CRS units, north up).
    source
        The point cloud the image came from.
    meta
        Normalisation and provenance: ``intensity_lo``, ``intensity_hi``,
        ``intensity_source`` (``"intensity"`` or ``"height"``), ``height_range_m``,
        ``density_saturation``, ``pixel_size_m``, ``n_points``, ``rampgis_version``
        (plus what the producer adds, e.g. the patch index).
    """

    bands: np.ndarray
    band_names: tuple[str, ...]
    grid: RasterGrid
    source: str = "<memory>"
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        b = self.bands
        if b.ndim != 3 or b.dtype != np.uint8:
            raise InputDataError(f"BevImage bands must be (C, H, W) uint8, got {b.shape} {b.dtype}")
        if len(self.band_names) != b.shape[0]:
            raise InputDataError(f"{len(self.band_names)} band names for {b.shape[0]} bands")
        if b.shape[1:] != self.grid.shape:
            raise InputDataError(f"bands {b.shape[1:]} do not match the grid {self.grid.shape}")

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(C, H, W)``."""
        return tuple(self.bands.shape)

    @property
    def crs(self) -> pyproj.CRS | None:
        """CRS of the grid."""
        return self.grid.crs

    def band(self, name: str) -> np.ndarray:
        """The ``(H, W)`` band called *name*."""
        if name not in self.band_names:
            raise KeyError(f"no band {name!r}; this image has {self.band_names}")
        return self.bands[self.band_names.index(name)]


def intensity_scale(intensity, lo_pct: float = 1.0, hi_pct: float = 99.0) -> tuple[float, float]:
    """Robust intensity range: the *lo_pct* and *hi_pct* percentiles.

    Percentiles instead of min/max keep a few retro-reflective signs or sensor spikes from
    squeezing the pavement into a handful of grey levels. Compute it once per tile (from
    street-level points) so all patches of the tile share one scale.

    Parameters
    ----------
    intensity
        Return intensities (any numeric dtype).
    lo_pct, hi_pct
        Percentiles in [0, 100], ``lo_pct < hi_pct``.

    Returns
    -------
    (lo, hi)
        Floats with ``hi > lo`` (``hi = lo + 1`` for a constant intensity).

    Examples
    --------
    >>> intensity_scale(np.arange(101))
    (1.0, 99.0)
    """
    if not 0.0 <= lo_pct < hi_pct <= 100.0:
        raise InputDataError(f"need 0 <= lo_pct < hi_pct <= 100, got {lo_pct}, {hi_pct}")
    v = np.asarray(intensity).ravel()
    if v.dtype.kind != "u":  # unsigned integers (LAS intensity) hold no NaN: partitioned as
        v = np.asarray(v, dtype=np.float64)  # they are, the same percentiles as floats
        v = v[np.isfinite(v)]
    if v.size == 0:
        raise InputDataError("no intensity values to scale")
    lo, hi = (float(p) for p in np.percentile(v, [lo_pct, hi_pct]))
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def _scale_u8(
    values: np.ndarray, lo: float, hi: float, idx: np.ndarray, shape: tuple[int, int]
) -> np.ndarray:
    """Linear ``[lo, hi] -> 1..255`` (clipped) of the flat pixels *idx*, 0 elsewhere."""
    t = np.clip((values - lo) / (hi - lo), 0.0, 1.0)
    out = np.zeros(shape[0] * shape[1], dtype=np.uint8)
    out[idx] = np.rint(1.0 + 254.0 * t)
    return out.reshape(shape)


def _density_u8(count: np.ndarray, saturation: float) -> np.ndarray:
    """``1 + 254 * min(1, ln n / ln s)`` by a lookup table over ``n = 0..ceil(s)``."""
    top = int(np.ceil(saturation))
    n = np.arange(top + 1, dtype=np.float64)
    with np.errstate(divide="ignore"):
        t = np.minimum(np.log(n) / np.log(saturation), 1.0)
    lut = np.rint(1.0 + 254.0 * t)
    lut[0] = 0
    return lut.astype(np.uint8)[np.minimum(count, top)]


def check_bands(bands: Sequence[str]) -> tuple[str, ...]:
    """*bands* as a tuple, checked: distinct names from :data:`BANDS`, at least one."""
    names = tuple(bands)
    bad = [b for b in names if b not in BANDS]
    if not names or bad or len(set(names)) != len(names):
        raise InputDataError(
            f"bands must be distinct names from {BANDS}, got {names}"
        )
    return names


def encode_bands(
    sums: BandSums,
    *,
    intensity_range: tuple[float, float] | None = None,
    bands: Sequence[str] = BANDS,
    density_saturation: float = DENSITY_SATURATION,
    unit_m: float = 1.0,
    source: str = "<memory>",
    meta: dict | None = None,
) -> BevImage:
    """Turn accumulated sums into a :class:`BevImage` (see the module notes for scales).

    Parameters
    ----------
    sums
        From :func:`accumulate_bands` (possibly added over chunks).
    intensity_range
        ``(lo, hi)`` of the intensity scale; required when *sums* has intensity.
    bands
        Which bands, in order.
    density_saturation
        Points per pixel mapped to 255 (> 1).
    unit_m
        Metres per CRS unit of the grid (for ``meta["pixel_size_m"]``).
    source
        Named in messages and stored on the image.
    meta
        Extra entries for the image's ``meta``.
    """
    names = check_bands(bands)
    if not density_saturation > 1:
        raise InputDataError(f"density_saturation must be > 1, got {density_saturation}")
    count = sums.count
    idx = np.flatnonzero(count)
    n_at = count.reshape(-1)[idx]

    def _mean(total: np.ndarray) -> np.ndarray:
        return total.reshape(-1)[idx] / n_at

    info: dict = {
        "pixel_size_m": sums.grid.pixel_size * unit_m,
        "height_range_m": list(HEIGHT_RANGE_M),
        "density_saturation": float(density_saturation),
        "n_points": sums.n_points,
        "rampgis_version": __version__,
    }
    need_height = "height" in names or ("intensity" in names and sums.intensity_sum is None)
    if need_height and sums.height_sum is None:
        raise InputDataError(f"{source}: no heights to render the {names} band(s)")
    height = None
    if sums.height_sum is not None:
        height = _scale_u8(_mean(sums.height_sum), *HEIGHT_RANGE_M, idx, count.shape)
    out = []
    for name in names:
        if name == "density":
            out.append(_density_u8(count, density_saturation))
        elif name == "height":
            out.append(height)
        elif sums.intensity_sum is None:
            info.update(intensity_source="height", intensity_lo=None, intensity_hi=None)
            out.append(height)
        else:
            if intensity_range is None:
                raise InputDataError(f"{source}: intensity_range is needed to encode intensity")
            lo, hi = (float(v) for v in intensity_range)
            if not hi > lo:
                raise InputDataError(f"{source}: intensity range needs hi > lo, got {lo}, {hi}")
            info.update(intensity_source="intensity", intensity_lo=lo, intensity_hi=hi)
            out.append(_scale_u8(_mean(sums.intensity_sum), lo, hi, idx, count.shape))
    info.update(meta or {})
    return BevImage(np.stack(out), names, sums.grid, source, info)


def render_points(
    x,
    y,
    *,
    grid: RasterGrid,
    intensity=None,
    height_m=None,
    intensity_range: tuple[float, float] | None = None,
    bands: Sequence[str] = BANDS,
    density_saturation: float = DENSITY_SATURATION,
    unit_m: float = 1.0,
    source: str = "<memory>",
    meta: dict | None = None,
) -> BevImage:
    """Render points (already filtered to street level) onto *grid*.

    Parameters
    ----------
    x, y
        Point coordinates in the grid's CRS units.
    grid
        Target raster.
    intensity
        Per-point intensity, or ``None`` (the intensity band then repeats the height band,
        with a warning).
    height_m
        Per-point height above ground, metres.
    intensity_range
        ``(lo, hi)``; default :func:`intensity_scale` of *intensity*.
    bands, density_saturation, unit_m, source, meta
        As :func:`encode_bands`.
    """
    if intensity is None and "intensity" in bands:
        log.warning("%s: no intensity; the intensity band repeats the height band", source)
    if intensity is not None and intensity_range is None and np.size(intensity):
        intensity_range = intensity_scale(intensity)
    sums = accumulate_bands(grid, x, y, intensity=intensity, height_m=height_m)
    if sums.intensity_sum is not None and intensity_range is None:
        intensity_range = (0.0, 1.0)  # no points at all: every pixel is 0 anyway
    return encode_bands(
        sums,
        intensity_range=intensity_range,
        bands=bands,
        density_saturation=density_saturation,
        unit_m=unit_m,
        source=source,
        meta=meta,
    )


def street_points(
    tile: PointTile,
    ground: GroundModel,
    *,
    below_m: float = STREET_BELOW_M,
    above_m: float = STREET_ABOVE_M,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Street-level points of *tile*: CRS ``xy (k, 2)``, height above ground (m), intensity.

    Intensity is ``None`` when the tile has none.

    Raises
    ------
    InputDataError
        If a coordinate is NaN or infinite.
    """
    xyz = tile.xyz_m
    if not np.isfinite(xyz).all():
        raise InputDataError(
            f"{tile.source}: some coordinates are NaN or infinite; drop them first "
            "(e.g. pdal translate with a filters.range on X, Y, Z)"
        )
    xys, hs, intens = [], [], []
    for sl in chunk_slices(len(xyz)):  # a slice at a time: small temporaries
        h = ground.height_above(xyz[sl])
        keep = street_level_mask(h, below_m, above_m)
        xys.append(tile.to_crs_xy(xyz[sl][keep]))
        hs.append(h[keep])
        if tile.intensity is not None:
            intens.append(tile.intensity[sl][keep])
    if not xys:
        return np.zeros((0, 2)), np.zeros(0), (None if tile.intensity is None
                                              else tile.intensity[:0])

    def cat(parts):
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    return cat(xys), cat(hs), (cat(intens) if tile.intensity is not None else None)


def check_projected(crs: pyproj.CRS | None, source: str = "input") -> None:
    """Raise :class:`~rampgis.errors.CRSError` for a CRS in degrees.

    BEV pixels are square in metres, which a geographic CRS cannot give.
    """
    if crs is not None and crs.is_geographic:
        raise CRSError(
            f"{source}: CRS {crs.name!r} is in degrees; reproject the cloud to a projected CRS "
            "first, e.g. `pdal translate in.laz out.laz reprojection "
            '--filters.reprojection.out_srs="EPSG:2226"` (the State Plane or UTM zone of the '
            "survey)"
        )


def tile_grid(
    bounds_crs: tuple[float, float, float, float],
    *,
    pixel_size_m: float,
    unit_m: float,
    crs: pyproj.CRS | None,
) -> RasterGrid:
    """A grid over *bounds_crs* (CRS units) with square pixels of *pixel_size_m* metres.

    *unit_m* is metres per CRS unit (``PointTile.horizontal_unit_m``).

    >>> g = tile_grid((0.0, 0.0, 10.0, 5.0), pixel_size_m=0.3048006096 * 0.5,
    ...               unit_m=0.3048006096, crs=None)
    >>> g.shape, g.pixel_size
    ((10, 20), 0.5)
    """
    if not (pixel_size_m > 0 and unit_m > 0):
        raise InputDataError(f"pixel_size_m and unit_m must be positive: {pixel_size_m}, {unit_m}")
    check_projected(crs)
    return RasterGrid.from_bounds(*bounds_crs, pixel_size=pixel_size_m / unit_m, crs=crs)


def render_tile(
    tile: PointTile,
    grid: RasterGrid,
    *,
    ground: GroundModel | None = None,
    bands: Sequence[str] = BANDS,
    intensity_range: tuple[float, float] | None = None,
    density_saturation: float = DENSITY_SATURATION,
    meta: dict | None = None,
) -> BevImage:
    """Render the street-level points of an in-memory tile onto *grid* (CRS units).

    Parameters
    ----------
    tile
        The points.
    grid
        Target raster in the tile's CRS units (see :func:`tile_grid`).
    ground
        Ground model in the tile's local metres; estimated from the tile when ``None``.
    bands
        Which bands, in order.
    intensity_range
        Intensity scale; default the :func:`intensity_scale` of the tile's street-level
        points (not only those on *grid*), so windows of one tile share a scale.
    density_saturation, meta
        As :func:`encode_bands`.

    Raises
    ------
    CRSError
        If the tile or the grid is in a geographic CRS.
    InputDataError
        If the tile has no street-level points, or NaN coordinates.
    """
    check_projected(tile.crs, tile.source)
    check_projected(grid.crs, tile.source)
    if ground is None:
        ground = GroundModel.from_points(tile.xyz_m, source=tile.source)
    # a slice at a time into the sums: never the street band of the whole tile at once
    sums = BandSums.zeros(grid, intensity=tile.intensity is not None, height=True)
    street_inten, n_street = [], 0
    for sl in chunk_slices(len(tile)):
        xy, h, ci = street_points(tile.subset(sl), ground)
        n_street += len(h)
        accumulate_into(sums, xy[:, 0], xy[:, 1], intensity=ci, height_m=h)
        if ci is not None:
            street_inten.append(ci)
    if n_street == 0:
        raise InputDataError(
            f"{tile.source}: no street-level points (none within {STREET_BELOW_M} m below to "
            f"{STREET_ABOVE_M} m above the local ground); check the vertical unit of the CRS "
            "(pass --crs) or that the tile is a street scan"
        )
    inten = (None if tile.intensity is None else street_inten[0] if len(street_inten) == 1
             else np.concatenate(street_inten))
    if inten is not None and not inten.any():
        inten = None
        sums = BandSums(grid, sums.count, None, sums.height_sum)
    if inten is None and "intensity" in bands:
        log.warning("%s: no intensity; the intensity band repeats the height band", tile.source)
    if inten is not None and intensity_range is None:
        intensity_range = intensity_scale(inten)
    return encode_bands(
        sums,
        intensity_range=intensity_range,
        bands=bands,
        density_saturation=density_saturation,
        unit_m=tile.horizontal_unit_m,
        source=tile.source,
        meta=meta,
    )
