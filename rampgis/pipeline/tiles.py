"""Finding the input tiles and indexing them from their LAS headers.

The :class:`TileIndex` is built once per run from the headers alone (bounds, point
count, CRS) and handed to every tile task: it says which tiles a crop box touches
(:meth:`TileIndex.intersecting`), which tile owns a ramp (:meth:`TileIndex.owner`), and
which tile keeps a point where tiles overlap (:meth:`TileIndex.keep_mask`), so a ramp
across a tile edge is cropped from the mosaic and measured once.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rampgis.errors import CRSError, InputDataError, LasReadError, RampgisError

__all__ = [
    "LAS_SUFFIXES",
    "TileInfo",
    "TileIndex",
    "discover_tiles",
    "source_names",
    "read_tile_info",
    "build_tile_index",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: File suffixes taken as point-cloud tiles when a folder is given (case-insensitive).
LAS_SUFFIXES: tuple[str, ...] = (".las", ".laz")


def discover_tiles(inputs: Iterable[str | os.PathLike]) -> list[Path]:
    """The LAS/LAZ/COPC files named by *inputs* (files, or folders: their files, not sub-folders).

    Files given explicitly are kept whatever their suffix (a corrupt or mis-named file
    then fails as a tile, with its reason); folders contribute their ``*.las`` /
    ``*.laz`` / ``*.copc.laz`` files. The result is sorted and without duplicates.

    Raises
    ------
    InputDataError
        No input given, an input that does not exist, or no tile found at all.
    """
    inputs = [Path(p) for p in inputs]
    if not inputs:
        raise InputDataError("no input tiles given; name LAS/LAZ files or folders holding them")
    found: dict[str, Path] = {}
    for p in inputs:
        if p.is_dir():
            hits = [q for q in p.iterdir() if q.is_file() and q.suffix.lower() in LAS_SUFFIXES]
            if not hits:
                log.warning("%s: no .las/.laz files in this folder", p)
            for q in hits:
                found.setdefault(str(q.resolve()), q)
        elif p.exists():
            found.setdefault(str(p.resolve()), p)
        else:
            raise InputDataError(f"{p}: no such file or folder")
    if not found:
        raise InputDataError(
            f"{', '.join(str(p) for p in inputs)}: no LAS/LAZ files found (looked for "
            f"{', '.join(LAS_SUFFIXES)} in the folders)"
        )
    return [found[k] for k in sorted(found)]


def source_names(paths: Sequence[Path]) -> list[str]:
    """The ``source`` key of each tile: its file name, or a longer path where names repeat.

    >>> source_names([Path("a/t1.laz"), Path("b/t2.laz")])
    ['t1.laz', 't2.laz']
    >>> source_names([Path("/d/a/t1.laz"), Path("/d/b/t1.laz")])
    ['a/t1.laz', 'b/t1.laz']
    """
    names = [p.name for p in paths]
    counts = Counter(names)
    if all(counts[n] == 1 for n in names):
        return names
    resolved = [p.resolve() for p in paths]
    common = Path(os.path.commonpath([str(r.parent) for r in resolved]))
    return [
        r.relative_to(common).as_posix() if counts[p.name] > 1 else p.name
        for p, r in zip(paths, resolved, strict=True)
    ]


@dataclass(frozen=True)
class TileInfo:
    """What the header of one tile says.

    Attributes
    ----------
    path : str
        File path.
    source : str
        Unique name of the tile in the run (the ``tiles`` layer key).
    bounds : tuple of float or None
        ``(xmin, ymin, xmax, ymax)`` from the header, in CRS units.
    n_points : int
        Header point count.
    crs_wkt : str or None
        CRS of the file (or the run's ``--crs``), WKT.
    error : str or None
        Why the tile cannot be processed (unreadable header, no CRS, another CRS, no
        points); such a tile becomes a failed tile of the run.
    """

    path: str
    source: str
    bounds: tuple[float, float, float, float] | None
    n_points: int
    crs_wkt: str | None
    error: str | None = None

    @property
    def ok(self) -> bool:
        """Whether the tile can be processed."""
        return self.error is None and self.bounds is not None

    @property
    def centre(self) -> tuple[float, float]:
        """Centre of the header footprint."""
        xmin, ymin, xmax, ymax = self.bounds  # type: ignore[misc]
        return ((xmin + xmax) / 2.0, (ymin + ymax) / 2.0)

    def footprint(self):
        """The header footprint as a shapely Polygon (``None`` when unknown)."""
        if self.bounds is None:
            return None
        import shapely

        return shapely.box(*self.bounds)


def read_tile_info(path: str | os.PathLike, source: str, *, crs=None) -> TileInfo:
    """A :class:`TileInfo` from the header of *path*; problems go to ``error``, not raised."""
    import laspy

    from rampgis.io.crs import parse_crs
    from rampgis.io.las import _open, read_header_crs

    try:
        with _open(path) as reader:
            header = reader.header
            found = parse_crs(crs) if crs is not None else read_header_crs(header, source=str(path))
            n = int(header.point_count)
            mins, maxs = np.asarray(header.mins, float), np.asarray(header.maxs, float)
            data_at = int(getattr(header, "offset_to_point_data", 0) or 0)
        size = Path(path).stat().st_size
    except (RampgisError, OSError, ValueError, laspy.errors.LaspyException) as exc:
        return TileInfo(str(path), source, None, 0, None, error=str(exc))
    bounds = (float(mins[0]), float(mins[1]), float(maxs[0]), float(maxs[1]))
    wkt = found.to_wkt() if found is not None else None
    error = None
    if n > 0 and size <= data_at:
        error = (f"{path}: the file ends before its point data ({size} bytes, points start at "
                 f"byte {data_at}); re-export or re-copy it")
    elif found is None:
        error = (f"{path}: the file has no CRS (no WKT or GeoTIFF keys); pass one with "
                 "--crs EPSG:XXXX")
    elif n == 0:
        error = f"{path}: the file holds no points"
    elif not all(math.isfinite(v) for v in bounds) or not (
            bounds[2] >= bounds[0] and bounds[3] >= bounds[1]):
        error = f"{path}: the header bounds {bounds} are not a valid extent; re-export the file"
    return TileInfo(str(path), source, bounds, n, wkt, error=error)


@dataclass(frozen=True)
class TileIndex:
    """The tiles of a run: header footprints, the run CRS, ownership and overlap rules.

    Ownership: a location belongs to the tile whose footprint contains it; where
    footprints overlap, to the one whose footprint centre is nearest, then by ``source``
    name; a location outside every footprint to the nearest footprint.
    """

    tiles: tuple[TileInfo, ...]
    crs_wkt: str
    _by_source: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        self._by_source.update({t.source: t for t in self.tiles})

    @property
    def crs(self):
        """The run CRS (pyproj)."""
        import pyproj

        return pyproj.CRS.from_wkt(self.crs_wkt)

    def __len__(self) -> int:
        return len(self.tiles)

    def __getitem__(self, source: str) -> TileInfo:
        return self._by_source[source]

    @property
    def usable(self) -> list[TileInfo]:
        """The tiles that can be read."""
        return [t for t in self.tiles if t.ok]

    def intersecting(self, box: Sequence[float]) -> list[TileInfo]:
        """Usable tiles whose footprint intersects *box* ``(xmin, ymin, xmax, ymax)``."""
        xmin, ymin, xmax, ymax = box
        return [
            t for t in self.usable
            if t.bounds[0] <= xmax and t.bounds[2] >= xmin  # type: ignore[index]
            and t.bounds[1] <= ymax and t.bounds[3] >= ymin  # type: ignore[index]
        ]

    @staticmethod
    def _rank(t: TileInfo, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xmin, ymin, xmax, ymax = t.bounds  # type: ignore[misc]
        dx = np.maximum(np.maximum(xmin - x, x - xmax), 0.0)
        dy = np.maximum(np.maximum(ymin - y, y - ymax), 0.0)
        cx, cy = t.centre
        return np.hypot(dx, dy), np.hypot(x - cx, y - cy)

    def owner(self, x: float, y: float) -> str | None:
        """``source`` of the tile that owns the location ``(x, y)`` (``None``: no tiles)."""
        best, key = None, None
        for t in self.usable:
            out, centre = self._rank(t, np.array(x), np.array(y))
            k = (float(out), float(centre), t.source)
            if key is None or k < key:
                best, key = t.source, k
        return best

    def keep_mask(self, source: str, xy: np.ndarray) -> np.ndarray:
        """Which points of tile *source* (CRS ``xy``) it keeps in a mosaic.

        A point is dropped when another tile's footprint also contains it and that tile
        owns the location, so overlapping tiles give each location's points once.
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        me = self[source]
        keep = np.ones(len(xy), dtype=bool)
        if not len(xy):
            return keep
        x, y = xy[:, 0], xy[:, 1]
        _, my_centre = self._rank(me, x, y)
        for t in self.intersecting((x.min(), y.min(), x.max(), y.max())):
            if t.source == source:
                continue
            out, centre = self._rank(t, x, y)
            beats = (out == 0.0) & (
                (centre < my_centre) | ((centre == my_centre) & (t.source < source))
            )
            keep &= ~beats
        return keep


def build_tile_index(paths: Sequence[str | os.PathLike], *, crs=None) -> TileIndex:
    """Read the header of every tile and fix the run CRS.

    The run CRS is *crs* when given (it then overrides every file's), else the CRS most
    tiles carry (ties to the first tile by name). Tiles without a CRS, or with another
    one, are kept as failed entries with the reason.

    Raises
    ------
    CRSError
        No tile carries a CRS and *crs* is not given, or *crs* is unusable.
    """
    from rampgis.io.crs import parse_crs

    if crs is not None:
        parse_crs(crs)
    paths = [Path(p) for p in paths]
    names = source_names(paths)
    infos = [read_tile_info(p, n, crs=crs) for p, n in zip(paths, names, strict=True)]
    with_crs = [t for t in infos if t.crs_wkt is not None]
    if not with_crs:
        readable = [t for t in infos if t.bounds is not None]
        if readable:
            raise CRSError(
                f"{readable[0].path}: the file has no CRS (no WKT or GeoTIFF keys) and neither "
                "have the other tiles; pass one with --crs EPSG:XXXX (e.g. EPSG:2226)"
            )
        raise LasReadError(
            "no input tile could be read: " + "; ".join(t.error or t.path for t in infos[:3])
        )
    import pyproj

    counts = Counter(t.crs_wkt for t in with_crs)
    top = max(counts.values())
    run_wkt = next(t.crs_wkt for t in with_crs if counts[t.crs_wkt] == top)
    run_crs = pyproj.CRS.from_wkt(run_wkt)
    _check_projected(run_crs, with_crs[0].path)
    out = []
    for t in infos:
        if t.crs_wkt is None:
            pass
        elif t.crs_wkt == run_wkt or pyproj.CRS.from_wkt(t.crs_wkt) == run_crs:
            # one shared string: the index pickles the WKT once, not once per tile
            t = dataclasses.replace(t, crs_wkt=run_wkt)
        elif t.error is None:
            other = pyproj.CRS.from_wkt(t.crs_wkt)
            t = dataclasses.replace(t, error=(
                f"{t.path}: its CRS {_crs_name(other)} differs from the run's "
                f"{_crs_name(run_crs)}; reproject it or run it separately"))
        out.append(t)
    return TileIndex(tuple(out), run_wkt)


def _check_projected(crs, path) -> None:
    if crs.is_geographic:
        raise CRSError(f"{path}: CRS {crs.name!r} is geographic; give a projected CRS in feet "
                       "or metres with --crs")


def _crs_name(crs) -> str:
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg else repr(crs.name)
