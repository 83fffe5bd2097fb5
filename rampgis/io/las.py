"""Read and write LAS/LAZ/COPC point clouds as :class:`~rampgis.io.tile.PointTile`.

Reading is chunked: :func:`iter_chunks` streams a file in pieces of bounded size and
:func:`read_tile` keeps only what falls inside optional bounds, so a tile larger than
memory can be cropped without loading it.
"""

from __future__ import annotations

import datetime as _dt
import io as _io
import logging
import os
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import laspy
import numpy as np

try:  # the LAZ backend raises its own error type on corrupt chunks
    from lazrs import LazrsError as _LazrsError
except ImportError:  # pragma: no cover - lazrs is a dependency
    _LazrsError = laspy.errors.LaspyException
import pyproj

from rampgis.errors import CRSError, InputDataError, LasReadError, LasWriteError, UnitError
from rampgis.io.crs import crs_units, parse_crs
from rampgis.io.tile import PointTile, in_box

__all__ = [
    "DEFAULT_CHUNK_POINTS",
    "file_crs",
    "iter_chunks",
    "laz_backend",
    "read_boxes",
    "read_header_crs",
    "read_tile",
    "write_tile",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

DEFAULT_CHUNK_POINTS = 2_000_000
#: A single tile wider than this (metres) is taken as a unit mistake.
MAX_TILE_EXTENT_M = 50_000.0

_READ_ERRORS = (laspy.errors.LaspyException, _LazrsError, ValueError, OSError, EOFError)

PathOrFile = str | os.PathLike | BinaryIO


def _name(source: PathOrFile) -> str:
    if isinstance(source, (str, os.PathLike)):
        return str(source)
    return getattr(source, "name", "<stream>")


def laz_backend() -> laspy.LazBackend | None:
    """The LAZ decoder for this process: single-threaded lazrs when the process is held
    to one thread (``OMP_NUM_THREADS=1``, as ``assess`` sets for each of several pool
    workers on few cores), else laspy's default (lazrs' parallel decoder).

    Two workers on two cores each decoding with two threads only fight over the cores:
    decoding costs the same CPU either way (1.2 s for 4.8 M points here), and one
    thread per worker keeps the other stages from waiting on it.
    """
    if os.environ.get("OMP_NUM_THREADS", "").strip() == "1" and \
            laspy.LazBackend.Lazrs.is_available():
        return laspy.LazBackend.Lazrs
    return None


def _open(source: PathOrFile, **open_kwargs) -> laspy.LasReader:
    """Open *source* for reading; *open_kwargs* go to :func:`laspy.open`
    (``laz_backend``, ``decompression_selection``; the backend defaults to
    :func:`laz_backend`)."""
    name = _name(source)
    if open_kwargs.get("laz_backend") is None:
        open_kwargs["laz_backend"] = laz_backend()
    if isinstance(source, (str, os.PathLike)):
        p = Path(source)
        if not p.exists():
            raise LasReadError(f"{name}: no such file")
        if p.is_dir():
            raise LasReadError(f"{name}: is a folder, not a LAS/LAZ file")
        if p.stat().st_size == 0:
            raise LasReadError(f"{name}: the file is empty (0 bytes); re-export it")
    try:
        return laspy.open(
            source if not isinstance(source, os.PathLike) else str(source), **open_kwargs
        )
    except _READ_ERRORS as exc:
        raise LasReadError(
            f"{name}: not a readable LAS/LAZ file ({exc}); check that it is LAS 1.2-1.4 or LAZ "
            "and was copied completely"
        ) from exc


def read_header_crs(reader_or_header, *, source: str = "") -> pyproj.CRS | None:
    """The CRS stored in a LAS header (WKT or GeoTIFF keys), or ``None``."""
    header = getattr(reader_or_header, "header", reader_or_header)
    try:
        return header.parse_crs()
    except Exception as exc:  # laspy raises bare errors on odd VLRs
        log.warning("%s: could not parse the CRS VLRs (%s)", source, exc)
        return None


def _resolve_crs(header, crs: str | int | pyproj.CRS | None, name: str) -> pyproj.CRS:
    if crs is not None:
        return parse_crs(crs)
    found = read_header_crs(header, source=name)
    if found is None:
        raise CRSError(
            f"{name}: the file has no CRS (no WKT or GeoTIFF keys); pass one with "
            "--crs EPSG:XXXX (e.g. EPSG:2226 for California zone II, US survey feet)"
        )
    return found


def file_crs(source: PathOrFile, *, crs: str | int | pyproj.CRS | None = None) -> pyproj.CRS:
    """The CRS of a LAS/LAZ file from its header alone (or *crs* when given).

    Raises
    ------
    LasReadError
        If the file is missing or not LAS/LAZ.
    CRSError
        If the file has no CRS and none is given.
    """
    name = _name(source)
    with _open(source) as reader:
        return _resolve_crs(reader.header, crs, name)


def _header_frame(header, crs, name: str, *, origin=None, warn: bool = True):
    """CRS, units, metres per CRS unit ``(x, y, z)`` and local origin of a LAS header;
    refuses a cloud whose extent says the CRS unit is wrong."""
    the_crs = _resolve_crs(header, crs, name)
    units = crs_units(the_crs, source=name, warn=warn)
    scale = np.array([units.horizontal_unit_m] * 2 + [units.vertical_unit_m])
    if origin is None:
        origin = np.floor(np.asarray(header.mins, dtype=np.float64))
    extent_m = (np.asarray(header.maxs) - np.asarray(header.mins))[:2] * scale[:2]
    if header.point_count and (extent_m > MAX_TILE_EXTENT_M).any():
        raise UnitError(
            f"{name}: the cloud spans {extent_m.max():.0f} m in CRS {the_crs.name!r}; "
            "the CRS unit is probably wrong, pass the right one with --crs"
        )
    return the_crs, units, scale, origin


def _local_m(raw, scale: float, offset: float, origin: float, unit: float, *, out):
    """Local metres of raw LAS integers into *out*: ``(raw * scale + offset - origin) *
    unit``, one IEEE operation after the other (so bit-identical to laspy's scaling then
    :class:`~rampgis.io.PointTile`'s shift), without temporaries."""
    np.multiply(raw, scale, out=out, dtype=np.float64)
    out += offset
    out -= origin
    out *= unit
    return out


def _local_columns(chunk, origin: np.ndarray, scale: np.ndarray, keep=None,
                   out: np.ndarray | None = None) -> np.ndarray:
    """Local metres ``(n, 3)`` of a laspy point record (or its *keep* subset), column by
    column with :func:`_local_m`."""
    raws = (chunk.X, chunk.Y, chunk.Z)
    n = len(chunk) if keep is None else int(np.count_nonzero(keep)) if keep.dtype == bool \
        else len(keep)
    out = np.empty((n, 3), dtype=np.float64) if out is None else out
    for i, raw in enumerate(raws):
        raw = np.asarray(raw)
        if keep is not None:
            raw = raw[keep]
        _local_m(raw, chunk.scales[i], chunk.offsets[i], origin[i], scale[i], out=out[:, i])
    return out


def _raw_box_mask(chunk, boxes: np.ndarray) -> np.ndarray:
    """Points of a laspy record inside any of *boxes* (CRS units), tested on the raw
    integer coordinates (no float conversion of the whole chunk)."""
    # contiguous copies: the record's columns are strided views of its points
    x, y = np.ascontiguousarray(chunk.X), np.ascontiguousarray(chunk.Y)
    sx, sy = chunk.scales[:2]
    ox, oy = chunk.offsets[:2]
    keep = np.zeros(len(x), dtype=bool)
    for xmin, ymin, xmax, ymax in boxes:
        # the integer range whose scaled values lie inside the box (one unit of slack
        # each way; the exact test follows on the converted points)
        lo_x, hi_x = np.floor((xmin - ox) / sx) - 1, np.ceil((xmax - ox) / sx) + 1
        lo_y, hi_y = np.floor((ymin - oy) / sy) - 1, np.ceil((ymax - oy) / sy) + 1
        keep |= (x >= lo_x) & (x <= hi_x) & (y >= lo_y) & (y <= hi_y)
    return keep


def _chunk_tile(chunk, frame, dims: set, name: str, keep=None) -> PointTile:
    """A :class:`PointTile` of one laspy record (or its *keep* subset)."""
    the_crs, units, scale, origin = frame

    def col(dim, dtype=None):
        a = np.asarray(getattr(chunk, dim))
        a = a if keep is None else a[keep]
        return a if dtype is None else a.astype(dtype, copy=False)

    inten = col("intensity") if "intensity" in dims else None
    rgb = (np.column_stack([col("red"), col("green"), col("blue")])
           if {"red", "green", "blue"} <= dims else None)
    return PointTile(
        xyz_m=_local_columns(chunk, origin, scale, keep),
        intensity=inten,
        classification=col("classification", np.uint8),
        crs=the_crs,
        origin=origin,
        horizontal_unit_m=units.horizontal_unit_m,
        vertical_unit_m=units.vertical_unit_m,
        source=name,
        rgb=rgb,
    )


def _empty_tile(frame, dims: set, name: str) -> PointTile:
    """A tile of no points with the file's frame and attributes."""
    the_crs, units, _, origin = frame
    return PointTile(
        xyz_m=np.zeros((0, 3)), classification=np.zeros(0, np.uint8),
        intensity=np.zeros(0, np.uint16) if "intensity" in dims else None,
        rgb=np.zeros((0, 3), np.uint16) if {"red", "green", "blue"} <= dims else None,
        crs=the_crs, origin=origin, horizontal_unit_m=units.horizontal_unit_m,
        vertical_unit_m=units.vertical_unit_m, source=name)


def _records(source: PathOrFile, crs, chunk_points: int, origin, warn_units: bool,
             boxes: np.ndarray | None = None):
    """``(frame, dims, n_points, record iterator)`` of a file, errors named.

    With *boxes*, the iterator may skip records holding no point inside any box (a
    layered LAZ file, :func:`_box_runs`); every point inside is still yielded, in file
    order.
    """
    name = _name(source)
    if chunk_points < 1:
        raise InputDataError(f"chunk_points must be positive, got {chunk_points}")
    reader = _open(source)
    header = reader.header
    try:
        frame = _header_frame(header, crs, name, origin=origin, warn=warn_units)
    except BaseException:
        reader.close()
        raise
    dims = set(header.point_format.dimension_names)

    def records():
        with reader:
            try:
                runs = None if boxes is None else _box_runs(source, header, boxes,
                                                             chunk_points)
                if runs is None:
                    yield from reader.chunk_iterator(chunk_points)
                    return
                for start, stop in runs:
                    reader.seek(start)
                    for a in range(start, stop, chunk_points):
                        yield reader.read_points(min(chunk_points, stop - a))
            except _READ_ERRORS as exc:
                raise LasReadError(
                    f"{name}: the file ends early or is corrupt ({exc}); re-export or re-copy "
                    "it"
                ) from exc

    return frame, dims, int(header.point_count), records()


def iter_chunks(
    source: PathOrFile,
    *,
    crs: str | int | pyproj.CRS | None = None,
    chunk_points: int = DEFAULT_CHUNK_POINTS,
    origin: np.ndarray | None = None,
    warn_units: bool = True,
) -> Iterator[PointTile]:
    """Stream a LAS/LAZ/COPC file as tiles of at most *chunk_points* points.

    All chunks share one local origin (the header minimum unless given). A CRS without
    a vertical part logs that heights are taken in the horizontal unit, unless
    *warn_units* is false (for the second pass over a file already warned about).

    Raises
    ------
    LasReadError
        If the file is missing, truncated or not LAS/LAZ.
    CRSError
        If the file has no CRS and none is given.
    """
    name = _name(source)
    frame, dims, _, records = _records(source, crs, chunk_points, origin, warn_units)
    for chunk in records:
        yield _chunk_tile(chunk, frame, dims, name)


def read_tile(
    source: PathOrFile,
    *,
    crs: str | int | pyproj.CRS | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    chunk_points: int = DEFAULT_CHUNK_POINTS,
) -> PointTile:
    """Read a LAS/LAZ/COPC file (or the part inside *bounds*) into a :class:`PointTile`.

    Parameters
    ----------
    source
        Path or binary file object.
    crs
        Overrides the file's CRS (required when the file has none).
    bounds
        ``(xmin, ymin, xmax, ymax)`` in CRS units; only points inside are kept,
        chunk by chunk, so memory stays bounded by the result.
    chunk_points
        Points per read.

    The whole file is read into arrays allocated once from the header's point count
    and filled chunk by chunk (no per-chunk copies joined at the end).
    """
    if bounds is not None:
        return read_boxes(source, [bounds], crs=crs, chunk_points=chunk_points)[0]
    name = _name(source)
    frame, dims, n, records = _records(source, crs, chunk_points, None, True)
    the_crs, units, scale, origin = frame
    xyz = np.empty((n, 3), dtype=np.float64)
    cls = np.empty(n, dtype=np.uint8)
    inten = np.empty(n, dtype=np.uint16) if "intensity" in dims else None
    rgb = np.empty((n, 3), dtype=np.uint16) if {"red", "green", "blue"} <= dims else None
    filled = 0
    for chunk in records:
        k = len(chunk)
        if filled + k > n:  # laspy reads no more than the header's count
            raise LasReadError(f"{name}: more points than the header says; re-export it")
        sl = slice(filled, filled + k)
        _local_columns(chunk, origin, scale, out=xyz[sl])
        cls[sl] = np.asarray(chunk.classification)
        if inten is not None:
            inten[sl] = np.asarray(chunk.intensity)
        if rgb is not None:
            for i, c in enumerate(("red", "green", "blue")):
                rgb[sl, i] = np.asarray(getattr(chunk, c))
        filled += k
    part = PointTile(
        xyz_m=xyz[:filled], intensity=None if inten is None else inten[:filled],
        classification=cls[:filled], crs=the_crs, origin=origin,
        horizontal_unit_m=units.horizontal_unit_m, vertical_unit_m=units.vertical_unit_m,
        source=name, rgb=None if rgb is None else rgb[:filled])
    return _join([part], name, "")


def read_boxes(
    source: PathOrFile,
    boxes,
    *,
    crs: str | int | pyproj.CRS | None = None,
    chunk_points: int = DEFAULT_CHUNK_POINTS,
    origin: np.ndarray | None = None,
    allow_empty: bool = False,
    warn_units: bool = True,
) -> list[PointTile]:
    """The points inside each of several boxes, read in one streaming pass over the file.

    Only the points inside some box are converted (the test runs on the raw integer
    coordinates first), so reading a few crops from a large tile costs little more
    than decompressing it.

    Parameters
    ----------
    source
        Path or binary file object.
    boxes
        ``(xmin, ymin, xmax, ymax)`` rows in CRS units (boxes may overlap).
    crs, chunk_points
        As in :func:`read_tile`.
    origin : (3,) float, optional
        Local origin of the returned tiles (CRS units; default the header minimum).
    allow_empty : bool
        Return an empty tile for a box without points instead of raising.
    warn_units : bool
        As in :func:`iter_chunks`.

    Raises
    ------
    LasReadError
        When a box holds no point (unless *allow_empty*), or the file is unreadable.
    """
    name = _name(source)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    frame, dims, n_points, records = _records(source, crs, chunk_points, origin,
                                              warn_units, boxes=boxes)
    parts: list[list[PointTile]] = [[] for _ in boxes]
    like = None
    for chunk in records:
        near = _raw_box_mask(chunk, boxes)
        tile = _chunk_tile(chunk, frame, dims, name, keep=near)
        like = tile
        xy = tile.to_crs_xy(tile.xyz_m)
        for k, box in enumerate(boxes):
            parts[k].append(tile.subset(in_box(xy, box)))
    if allow_empty:
        if n_points == 0:
            raise LasReadError(f"{name}: no points in the file")
        if like is None:  # no record read: none held a point inside a box
            like = _empty_tile(frame, dims, name)
        return [like.subset(np.zeros(len(like), bool)) if sum(len(q) for q in p) == 0
                else _join(p, name, "") for p in parts]
    return [_join(p, name, " inside the requested bounds") for p in parts]


#: Points between two runs below which :func:`_box_runs` reads through instead of
#: seeking (a seek decodes from the start of its LAZ chunk, 50 000 points by default).
RUN_MERGE_GAP_POINTS = 50_000


def _box_runs(source: PathOrFile, header, boxes: np.ndarray, chunk_points: int):
    """Runs ``[(start, stop), ...]`` of point indices holding every point of a LAZ file
    inside some box, found by decoding only the X, Y layer; ``None`` where that does
    not pay or cannot be done (not a path, not compressed, a point format 0-5 whose LAZ
    has no layers, no points, or no chunk table to seek with).

    LAZ 1.4 (point formats 6-10) compresses each attribute in its own layer, so the
    coordinates alone decode in about half the time of the whole point (0.9 s against
    1.6 s for 6 M points here); the points inside the boxes are then decoded whole by
    seeking to each run. A crop near a neighbour tile's edge costs about half a read.
    """
    if not isinstance(source, (str, os.PathLike)) or not header.are_points_compressed \
            or header.point_format.id < 6 or header.point_count == 0:
        return None
    selection = laspy.DecompressionSelection.xy_returns_channel()
    starts, stops = [], []
    first = 0
    with _open(source, decompression_selection=selection) as reader:
        try:  # seeking needs the chunk table; without one, read the file through
            reader.seek(min(1, header.point_count - 1))
            reader.seek(0)
        except (*_READ_ERRORS, IndexError) as exc:
            log.debug("%s: not seekable (%s); read through", _name(source), exc)
            return None
        for chunk in reader.chunk_iterator(chunk_points):
            idx = np.flatnonzero(_raw_box_mask(chunk, boxes))
            if len(idx):
                cut = np.flatnonzero(np.diff(idx) > RUN_MERGE_GAP_POINTS)
                starts.extend((first + idx[np.r_[0, cut + 1]]).tolist())
                stops.extend((first + idx[np.r_[cut, len(idx) - 1]] + 1).tolist())
            first += len(chunk)
    runs: list[tuple[int, int]] = []
    for a, b in zip(starts, stops, strict=True):  # runs across chunk boundaries join
        if runs and a - runs[-1][1] <= RUN_MERGE_GAP_POINTS:
            runs[-1] = (runs[-1][0], b)
        else:
            runs.append((a, b))
    return runs


def _join(parts: list[PointTile], name: str, where: str) -> PointTile:
    """One tile from the chunks of one file (the chunks share origin and CRS)."""
    if not parts or sum(len(p) for p in parts) == 0:
        raise LasReadError(f"{name}: no points" + (where or " in the file"))
    first = parts[0]

    def cat(arrays):
        return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)

    inten = None if any(p.intensity is None for p in parts) else cat(
        [p.intensity for p in parts]
    )
    if inten is not None and not inten.any():
        log.warning("%s: every intensity value is 0; treating it as having no intensity", name)
        inten = None
    rgb = None if any(p.rgb is None for p in parts) else cat([p.rgb for p in parts])
    xyz = cat([p.xyz_m for p in parts])
    if not np.isfinite(xyz).all():
        raise InputDataError(f"{name}: some coordinates are NaN or infinite")
    return PointTile(
        xyz_m=xyz,
        intensity=inten,
        classification=cat([p.classification for p in parts]),
        crs=first.crs,
        origin=first.origin,
        horizontal_unit_m=first.horizontal_unit_m,
        vertical_unit_m=first.vertical_unit_m,
        source=name,
        rgb=rgb,
    )


def write_tile(
    tile: PointTile,
    dest: PathOrFile,
    *,
    scale_crs_units: float | None = None,
    extra_dims: dict[str, np.ndarray] | None = None,
    creation_date: _dt.date | None = None,
) -> None:
    """Write *tile* as LAS or LAZ (by suffix, or LAZ for a file object named ``*.laz``).

    Coordinates go back to CRS units; the CRS is stored as WKT. *scale_crs_units* is
    the coordinate resolution (default 0.25 mm expressed in the CRS unit).
    *creation_date* (default: today) goes into the header; pin it for byte-identical
    output.
    """
    name = _name(dest)
    try:
        fmt = 7 if tile.rgb is not None else 6
        header = laspy.LasHeader(point_format=fmt, version="1.4")
        if creation_date is not None:
            header.creation_date = creation_date
        if tile.crs is not None:
            header.add_crs(tile.crs)
        if scale_crs_units is None:
            scale_crs_units = 0.00025 / tile.horizontal_unit_m
        header.scales = np.array([scale_crs_units] * 3)
        xyz = tile.to_crs_coords(tile.xyz_m)
        header.offsets = np.floor(xyz.min(axis=0)) if len(xyz) else tile.origin
        for dim_name, values in (extra_dims or {}).items():
            header.add_extra_dim(laspy.ExtraBytesParams(name=dim_name, type=values.dtype))
        las = laspy.LasData(header)
        las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
        if tile.intensity is not None:
            las.intensity = tile.intensity
        las.classification = tile.classification
        if tile.rgb is not None:
            las.red, las.green, las.blue = tile.rgb.T
        for dim_name, values in (extra_dims or {}).items():
            las[dim_name] = values
        if isinstance(dest, (str, os.PathLike)):
            p = Path(dest)
            if not p.parent.exists():
                raise LasWriteError(f"{name}: folder {p.parent} does not exist")
            las.write(str(p))
        else:
            compress = name.lower().endswith(".laz")
            las.write(dest, do_compress=compress)
    except (OSError, laspy.errors.LaspyException) as exc:
        if isinstance(exc, LasWriteError):
            raise
        raise LasWriteError(f"{name}: cannot write ({exc})") from exc


def _roundtrip_bytes(tile: PointTile, *, laz: bool = True) -> PointTile:
    """Write *tile* to memory and read it back (used in tests and doctests)."""
    buf = _io.BytesIO()
    buf.name = "mem.laz" if laz else "mem.las"
    write_tile(tile, buf)
    buf.seek(0)
    return read_tile(buf)
