"""Writing a run's inventory GeoPackage, one finished tile at a time, exactly once.

:class:`InventoryWriter` is the single writer of a run: workers hand it a
:class:`~rampgis.gis.schema.TileResult` per tile and it appends the tile's rows.

Exactly once, however the run ends
----------------------------------
A run may be killed at any instant (SIGKILL, power loss) and started again on the same
file. The ``tiles`` row of a tile is its commit marker:

1. a tile's rows go to ``ramps``, ``corners``, ``measure_lines``, ``detections`` and
   ``ramp_figures`` (each append one SQLite transaction, through pyogrio / GDAL), and
   its ``tiles`` row is written **last**, in a transaction of its own;
2. on open, every row of those layers whose ``source`` has no ``tiles`` row is
   deleted (one SQLite transaction; the GeoPackage R-tree delete triggers need no
   spatial SQL functions, and the feature counts GDAL caches are recomputed);
3. :meth:`InventoryWriter.finished_sources` lists the tiles with a ``tiles`` row: the
   run skips them and redoes the rest.

A tile killed half-way therefore leaves rows that the next open removes, and it is
written again from scratch; a tile whose ``tiles`` row is committed is never written
twice. Writing a tile already in ``tiles`` (retrying a failed one) first deletes its old
rows, ``tiles`` row included, in one transaction.

A new file is built complete (all contract layers, even empty, the run metadata and the
QGIS styles) under a temporary name and renamed into place, so a run killed while
creating it leaves no half-made inventory.
"""

from __future__ import annotations

import logging
import os
import sqlite3
from datetime import UTC, datetime
from pathlib import Path

import pyogrio
import pyproj

from rampgis.errors import CRSError, GeoPackageError, OutputError, RunMismatchError
from rampgis.gis.metadata import read_run_meta, run_mismatch, write_run_meta
from rampgis.gis.read import gpkg_version, validate
from rampgis.gis.rows import frame, tile_frames
from rampgis.gis.schema import GEOMETRY_TYPES, LAYERS, SOURCE_LAYERS, TILE_STATUSES, TileResult
from rampgis.gis.sql import transaction
from rampgis.gis.styles import write_styles

__all__ = ["GPKG_OPTIONS", "InventoryWriter", "create_inventory", "recover"]

log = logging.getLogger(__name__)

#: Dataset options of every new inventory: GeoPackage 1.3, which QGIS's GDAL 3.6 reads.
GPKG_OPTIONS: dict[str, str] = {"VERSION": "1.3"}

_SIDE_FILES = ("-journal", "-wal", "-shm")


def _utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _unlink(path: Path) -> None:
    for p in [path, *(path.with_name(path.name + s) for s in _SIDE_FILES)]:
        p.unlink(missing_ok=True)


def create_inventory(path: str | Path, crs, run_meta: dict) -> Path:
    """Create a complete, empty inventory at *path*, replacing any file there.

    Every contract layer (with all its fields, in *crs*), the run metadata and the
    QGIS styles are written to a temporary file next to *path*, which is then renamed
    over *path* (an atomic replace).

    Raises
    ------
    OutputError
        If the folder cannot be created or the file cannot be written.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path.parent}: cannot create the output folder: {exc}") from exc
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.gpkg")
    _unlink(tmp)
    try:
        for i, layer in enumerate(LAYERS):
            empty = frame(layer, [], [], crs)
            geom = ({} if GEOMETRY_TYPES[layer] is None else
                    {"geometry_type": GEOMETRY_TYPES[layer], "promote_to_multi": False})
            pyogrio.write_dataframe(empty, tmp, layer=layer, driver="GPKG", **geom,
                                    **(GPKG_OPTIONS if i == 0 else {}))
        write_run_meta(tmp, run_meta)
        write_styles(tmp)
        _unlink(path)  # a hot journal of the old file must not be replayed on the new one
        os.replace(tmp, path)
    except Exception as exc:
        _unlink(tmp)
        if isinstance(exc, OSError):
            raise OutputError(f"{path}: cannot create the inventory: {exc}") from exc
        raise
    log.info("created inventory %s", path)
    return path


def _table_exists(con: sqlite3.Connection, name: str) -> bool:
    return con.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?",
                       (name,)).fetchone() is not None


def _connect(path: Path) -> sqlite3.Connection:
    try:
        con = sqlite3.connect(path, isolation_level=None, timeout=30.0)
        con.execute("SELECT count(*) FROM sqlite_master").fetchone()  # rolls back a hot journal
    except sqlite3.Error as exc:
        raise GeoPackageError(f"{path}: not a GeoPackage, or a corrupt one: {exc}") from exc
    return con


def _refresh_counts(con: sqlite3.Connection, layers) -> None:
    if not _table_exists(con, "gpkg_ogr_contents"):
        return
    for layer in layers:
        con.execute(f'UPDATE gpkg_ogr_contents SET feature_count = (SELECT count(*) FROM '
                    f'"{layer}") WHERE lower(table_name) = lower(?)', (layer,))


def _delete_sources(con: sqlite3.Connection, where: str, params=(), *,
                    layers=SOURCE_LAYERS) -> dict[str, int]:
    removed = {}
    for layer in layers:
        cur = con.execute(f'DELETE FROM "{layer}" WHERE {where}', params)
        if cur.rowcount:
            removed[layer] = cur.rowcount
    if removed:
        _refresh_counts(con, layers)
    return removed


def recover(path: str | Path) -> dict[str, int]:
    """Delete the rows of unfinished tiles (no ``tiles`` row) from *path*.

    Returns
    -------
    dict of str to int
        Rows deleted per layer (empty when the file was clean).
    """
    path = Path(path)
    with transaction(_connect(path), path, "clean up unfinished tiles") as con:
        removed = _delete_sources(
            con, 'source IS NULL OR source NOT IN (SELECT source FROM "tiles" '
                 "WHERE source IS NOT NULL)")
        if not removed:
            _refresh_counts(con, (*SOURCE_LAYERS, "tiles"))
    if removed:
        log.warning("%s: removed the rows of unfinished tiles: %s", path,
                    ", ".join(f"{n} {k}" for k, n in removed.items()))
    return removed


class InventoryWriter:
    """The single writer of one run's inventory GeoPackage.

    Parameters
    ----------
    path : str or Path
        The GeoPackage. Created (complete, every layer empty) when missing; an existing
        one is opened to resume the run that wrote it.
    crs
        The run CRS (anything :meth:`pyproj.CRS.from_user_input` takes); every geometry
        handed to :meth:`write_tile` is in it.
    run_meta : dict
        ``{"rules", "detector_sha256", "segmenter_sha256", "rampgis_version",
        "parameters", "stages"}``, stored in the GeoPackage metadata tables.
    overwrite : bool
        Replace an existing file instead of resuming it.

    Raises
    ------
    RunMismatchError
        If the existing file was written with other rules, model weights or CRS (or by
        no rampgis run); it names the file and ``--overwrite``.
    GeoPackageError
        If the existing file is not a GeoPackage or lacks contract layers.
    OutputError
        If the file cannot be created.

    Examples
    --------
    >>> with InventoryWriter(path, crs="EPSG:32610", run_meta=meta) as w:  # doctest: +SKIP
    ...     todo = [t for t in tiles if t.name not in w.finished_sources()]
    ...     for result in run(todo):
    ...         w.write_tile(result)
    """

    def __init__(self, path: str | Path, *, crs, run_meta: dict, overwrite: bool = False):
        self.path = Path(path)
        try:
            self.crs = pyproj.CRS.from_user_input(crs)
        except pyproj.exceptions.CRSError as exc:
            raise CRSError(f"{self.path}: unusable run CRS {crs!r}: {exc}") from exc
        self.run_meta = dict(run_meta)
        self._to_lonlat = pyproj.Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)
        self._closed = False
        if overwrite or not self.path.exists():
            if self.path.exists():
                log.info("%s: replacing the existing inventory (overwrite)", self.path)
            create_inventory(self.path, self.crs, self.run_meta)
            self.recovered: dict[str, int] = {}
        else:
            self._check_existing()
            self.recovered = recover(self.path)
        self._finished = self._read_finished()

    # -- opening -----------------------------------------------------------------------

    def _check_existing(self) -> None:
        _connect(self.path).close()  # a killed writer's hot journal is rolled back here
        gpkg_version(self.path)
        validate(self.path)
        stored = read_run_meta(self.path)
        hint = "; pass --overwrite to replace it"
        if stored is None:
            raise RunMismatchError(f"{self.path}: exists but was not written by a rampgis "
                                   f"run (no run metadata){hint}")
        diffs = run_mismatch(stored, self.run_meta)
        info = pyogrio.read_info(self.path, layer="ramps")
        file_crs = pyproj.CRS.from_user_input(info["crs"]) if info.get("crs") else None
        if file_crs is None or not file_crs.equals(self.crs, ignore_axis_order=True):
            diffs.append(f"crs: {info.get('crs')} in the file, {self.crs.to_string()} now")
        if diffs:
            raise RunMismatchError(f"{self.path}: written by a different run ("
                                   + "; ".join(diffs) + f"){hint}")
        for key in ("parameters", "stages"):
            if stored.get(key) != self.run_meta.get(key):
                log.warning("%s: resuming with other %s than the run that started it",
                            self.path, key)

    def _read_finished(self) -> dict[str, str]:
        con = _connect(self.path)
        try:
            rows = con.execute('SELECT source, status FROM "tiles"').fetchall()
        finally:
            con.close()
        return {str(s): str(st) for s, st in rows if s is not None}

    # -- public ------------------------------------------------------------------------

    def finished_sources(self) -> dict[str, str]:
        """Tiles committed so far: source file name to ``"done"`` or ``"failed"``."""
        return dict(self._finished)

    def write_tile(self, result: TileResult) -> None:
        """Append one finished tile's rows; its ``tiles`` row last (the commit marker).

        A tile already in the file (a retried failure) is replaced.

        Raises
        ------
        OutputError
            If the writer is closed or the rows cannot be written.
        ValueError
            If ``result.status`` is not ``"done"`` or ``"failed"``.
        """
        if self._closed:
            raise OutputError(f"{self.path}: the inventory writer is closed")
        if result.status not in TILE_STATUSES:
            raise ValueError(f"{result.source}: tile status must be one of "
                             f"{TILE_STATUSES}, got {result.status!r}")
        frames = tile_frames(result, self.crs, self._to_lonlat, _utc_now())
        if result.source in self._finished:
            self._forget(result.source)
        try:
            for layer in (*SOURCE_LAYERS, "tiles"):
                df = frames[layer]
                if len(df):
                    geom = {} if GEOMETRY_TYPES[layer] is None else {"promote_to_multi": False}
                    pyogrio.write_dataframe(df, self.path, layer=layer, driver="GPKG",
                                            append=True, **geom)
        except Exception as exc:
            raise OutputError(f"{self.path}: cannot write tile {result.source}: "
                              f"{exc}") from exc
        self._finished[result.source] = result.status
        log.debug("%s: wrote tile %s (%d ramps, %d detections)", self.path,
                  result.source, len(frames["ramps"]), len(frames["detections"]))

    def _forget(self, source: str) -> None:
        """Delete every row of *source*, its ``tiles`` row included, in one transaction."""
        with transaction(_connect(self.path), self.path, f"replace tile {source}",
                         OutputError) as con:
            _delete_sources(con, "source = ?", (source,), layers=(*SOURCE_LAYERS, "tiles"))
        self._finished.pop(source, None)
        log.info("%s: replacing tile %s", self.path, source)

    def close(self) -> None:
        """Stop writing (every written tile is already committed)."""
        self._closed = True

    def __enter__(self) -> InventoryWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"InventoryWriter({str(self.path)!r}, crs={self.crs.to_string()!r}, "
                f"{len(self._finished)} tiles)")
