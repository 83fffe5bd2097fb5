"""The run's metadata (rules, model hashes, parameters) in the GeoPackage metadata tables.

The GeoPackage metadata extension (OGC 12-128r18, clause F.8) keeps metadata documents
in ``gpkg_metadata`` and says what they describe in ``gpkg_metadata_reference``. The run
metadata is one JSON document (``mime_type`` ``application/json``, ``md_standard_uri``
:data:`RUN_META_URI`) referenced with scope ``geopackage``: it describes the whole file.
Other metadata (GDAL's own XML documents, for one) is left alone.
"""

from __future__ import annotations

import json
import logging
import sqlite3
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path

from rampgis.errors import GeoPackageError
from rampgis.gis.sql import transaction

__all__ = [
    "RUN_META_URI",
    "IDENTITY_KEYS",
    "write_run_meta",
    "read_run_meta",
    "run_mismatch",
]

log = logging.getLogger(__name__)

#: ``md_standard_uri`` of the run metadata document.
RUN_META_URI = "urn:rampgis:run-metadata:1"

#: Keys of the run metadata that must agree for two runs to share one file.
IDENTITY_KEYS: tuple[str, ...] = ("rules", "detector_sha256", "segmenter_sha256")

_DDL = (
    """CREATE TABLE IF NOT EXISTS gpkg_extensions (
        table_name TEXT, column_name TEXT, extension_name TEXT NOT NULL,
        definition TEXT NOT NULL, scope TEXT NOT NULL,
        CONSTRAINT ge_tce UNIQUE (table_name, column_name, extension_name))""",
    """CREATE TABLE IF NOT EXISTS gpkg_metadata (
        id INTEGER CONSTRAINT m_pk PRIMARY KEY ASC NOT NULL,
        md_scope TEXT NOT NULL DEFAULT 'dataset',
        md_standard_uri TEXT NOT NULL,
        mime_type TEXT NOT NULL DEFAULT 'text/xml',
        metadata TEXT NOT NULL DEFAULT '')""",
    """CREATE TABLE IF NOT EXISTS gpkg_metadata_reference (
        reference_scope TEXT NOT NULL,
        table_name TEXT,
        column_name TEXT,
        row_id_value INTEGER,
        timestamp DATETIME NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now')),
        md_file_id INTEGER NOT NULL,
        md_parent_id INTEGER,
        CONSTRAINT crmr_mfi_fk FOREIGN KEY (md_file_id) REFERENCES gpkg_metadata(id),
        CONSTRAINT crmr_mpi_fk FOREIGN KEY (md_parent_id) REFERENCES gpkg_metadata(id))""",
)
_EXTENSION_DEF = "http://www.geopackage.org/spec/#extension_metadata"


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


def _has_table(con: sqlite3.Connection, name: str) -> bool:
    return con.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?",
                       (name,)).fetchone() is not None


def write_run_meta(path: str | Path, meta: Mapping) -> None:
    """Store *meta* as the file's run metadata, replacing an earlier one.

    Parameters
    ----------
    path : str or Path
        An existing GeoPackage.
    meta : mapping
        JSON-serialisable (``rules``, ``detector_sha256``, ``segmenter_sha256``,
        ``rampgis_version``, ``parameters``, ``stages``, ...).
    """
    doc = json.dumps(dict(meta), sort_keys=True, default=str)
    try:
        con = sqlite3.connect(path, isolation_level=None)
    except sqlite3.Error as exc:
        raise GeoPackageError(f"{path}: cannot open as a GeoPackage: {exc}") from exc
    with transaction(con, path, "write the run metadata"):
        for ddl in _DDL:
            con.execute(ddl)
        for table in ("gpkg_metadata", "gpkg_metadata_reference"):
            con.execute(
                "INSERT OR IGNORE INTO gpkg_extensions (table_name, column_name, "
                "extension_name, definition, scope) VALUES (?, NULL, 'gpkg_metadata', ?, "
                "'read-write')", (table, _EXTENSION_DEF))
        old = [r[0] for r in con.execute(
            "SELECT id FROM gpkg_metadata WHERE md_standard_uri = ?", (RUN_META_URI,))]
        for mid in old:
            con.execute("DELETE FROM gpkg_metadata_reference WHERE md_file_id = ?", (mid,))
            con.execute("DELETE FROM gpkg_metadata WHERE id = ?", (mid,))
        cur = con.execute(
            "INSERT INTO gpkg_metadata (md_scope, md_standard_uri, mime_type, metadata) "
            "VALUES ('dataset', ?, 'application/json', ?)", (RUN_META_URI, doc))
        con.execute(
            "INSERT INTO gpkg_metadata_reference (reference_scope, table_name, column_name, "
            "row_id_value, timestamp, md_file_id, md_parent_id) "
            "VALUES ('geopackage', NULL, NULL, NULL, ?, ?, NULL)", (_now(), cur.lastrowid))


def read_run_meta(path: str | Path) -> dict | None:
    """The run metadata stored in *path*, ``None`` when it has none.

    Raises
    ------
    GeoPackageError
        If *path* cannot be read as SQLite or its run metadata is not valid JSON.
    """
    try:
        con = sqlite3.connect(f"file:{Path(path)}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise GeoPackageError(f"{path}: cannot open as a GeoPackage: {exc}") from exc
    try:
        if not (_has_table(con, "gpkg_metadata") and _has_table(con, "gpkg_metadata_reference")):
            return None
        row = con.execute(
            "SELECT m.metadata FROM gpkg_metadata m JOIN gpkg_metadata_reference r "
            "ON r.md_file_id = m.id WHERE m.md_standard_uri = ? "
            "AND r.reference_scope = 'geopackage' ORDER BY m.id DESC LIMIT 1",
            (RUN_META_URI,)).fetchone()
    except sqlite3.Error as exc:
        raise GeoPackageError(f"{path}: cannot read the run metadata: {exc}") from exc
    finally:
        con.close()
    if row is None:
        return None
    try:
        return json.loads(row[0])
    except json.JSONDecodeError as exc:
        raise GeoPackageError(f"{path}: the run metadata is not valid JSON: {exc}") from exc


def run_mismatch(stored: Mapping, current: Mapping,
                 keys: tuple[str, ...] = IDENTITY_KEYS) -> list[str]:
    """Descriptions of the *keys* on which two runs' metadata differ (empty: same run).

    >>> run_mismatch({"rules": "caltrans", "detector_sha256": "ab"},
    ...              {"rules": "ada2010", "detector_sha256": "ab"})
    ["rules: 'caltrans' in the file, 'ada2010' now"]
    """
    return [f"{k}: {stored.get(k)!r} in the file, {current.get(k)!r} now"
            for k in keys if stored.get(k) != current.get(k)]
