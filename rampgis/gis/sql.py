"""One write transaction on a GeoPackage's SQLite database, its failure a clear error."""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from rampgis.errors import GeoPackageError, RampgisError

__all__ = ["transaction"]


@contextmanager
def transaction(con: sqlite3.Connection, path: str | Path, what: str,
                error: type[RampgisError] = GeoPackageError) -> Iterator[sqlite3.Connection]:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` on *con* (opened with ``isolation_level=None``),
    rolled back on an SQLite error, which is raised as ``error("{path}: cannot {what}: ...")``;
    *con* is closed in every case.
    """
    try:
        con.execute("BEGIN IMMEDIATE")
        yield con
        con.execute("COMMIT")
    except sqlite3.Error as exc:
        if con.in_transaction:
            con.execute("ROLLBACK")
        raise error(f"{path}: cannot {what}: {exc}") from exc
    finally:
        con.close()
