"""Inputs of ``rampgis compare``: rampgis records, an inspector's field sheet, matching.

Records are ``rampgis measure --json`` files (one record or a list), folders of them, or
the ``ramps`` layer of a rampgis GeoPackage; each is reduced by :func:`normalize_record`
to ``ramp_id``, ``status``, ``source``, ``measurements`` (A1 ... N2 -> float or None),
``lower_bounds`` and ``file``. The field sheet is a CSV with one row per ramp, keyed by
``File Name`` or ``ramp_id``, with any of the columns A1 ... N2 (percent for slopes,
inches for lengths; a blank cell was not recorded).
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from rampgis.errors import InputDataError, RampgisIOError
from rampgis.rules import SUBFEATURES

__all__ = ["load_records", "load_field_sheet", "normalize_record", "match_records"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_MISSING_TEXT = {"", "na", "n/a", "nan", "none", "null", "-", "--"}
_UNIT_SUFFIX = re.compile(r"\s*(%|\"|''|in\.?|inch(es)?)$", re.IGNORECASE)
_FRACTION = re.compile(r"^(?:(\d+)\s+)?(\d+)/(\d+)$")
_RECORD_HINT = "give records written by `rampgis measure --json` (or a rampgis GeoPackage)"


def _number(v, where: str) -> float | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise InputDataError(f"{where}: {v!r} is not a number or null; {_RECORD_HINT}")
    return float(v) if math.isfinite(float(v)) else None


def _letters(value, where: str) -> list[str] | None:
    """Feature letters from a list or a comma-separated string (``None``: not stated).

    >>> _letters("A, C", "x"), _letters(["B"], "x"), _letters("", "x"), _letters(None, "x")
    (['A', 'C'], ['B'], [], None)
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if isinstance(value, str):
        return [v.strip() for v in value.split(",") if v.strip()]
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return [v.strip() for v in value]
    raise InputDataError(f"{where}: expected feature letters, got {value!r}; {_RECORD_HINT}")


def normalize_record(obj: Mapping, where: str = "record") -> dict:
    """*obj* reduced to what a comparison reads; raises when it is not a rampgis record.

    >>> r = normalize_record({"ramp_id": "r1", "measurements": {"A1": 7.0, "L2": None},
    ...                       "lower_bounds": {"L2": 80.0}})
    >>> r["measurements"]["A1"], r["measurements"]["B1"], r["lower_bounds"], r["status"]
    (7.0, None, {'L2': 80.0}, None)

    Raises
    ------
    InputDataError
        No ``measurements`` object, no ``ramp_id``, or a value that is not a number.
    """
    if not isinstance(obj, Mapping) or not isinstance(obj.get("measurements"), Mapping):
        raise InputDataError(f"{where}: not a rampgis record (no 'measurements'); {_RECORD_HINT}")
    rid = obj.get("ramp_id")
    if not isinstance(rid, str) or not rid.strip():
        raise InputDataError(f"{where}: record without a ramp_id; {_RECORD_HINT}")
    meas, bounds = obj["measurements"], obj.get("lower_bounds") or {}
    if not isinstance(bounds, Mapping):
        raise InputDataError(f"{where}: 'lower_bounds' is not an object; {_RECORD_HINT}")
    src = obj.get("source")
    return {
        "failed_features": _letters(obj.get("failed_features"), f"{where}, failed_features"),
        "review_features": _letters(obj.get("review_features"), f"{where}, review_features"),
        "ramp_id": rid.strip(),
        "status": None if obj.get("status") is None else str(obj["status"]),
        "source": None if src is None or (isinstance(src, float) and math.isnan(src))
        else str(src),
        "measurements": {k: _number(meas.get(k), f"{where}, {k}") for k in SUBFEATURES},
        "lower_bounds": {k: b for k in SUBFEATURES
                         if (b := _number(bounds.get(k), f"{where}, lower_bounds {k}"))
                         is not None},
        "file": obj.get("file"),
    }


def _read_gpkg(path: Path) -> list[dict]:
    import pyogrio

    try:
        df = pyogrio.read_dataframe(path, layer="ramps", read_geometry=False)
    except (pyogrio.errors.DataSourceError, pyogrio.errors.DataLayerError, OSError) as exc:
        raise InputDataError(f"{path}: no readable layer 'ramps' ({exc}); {_RECORD_HINT}") from None
    if "ramp_id" not in df.columns:
        raise InputDataError(f"{path}: layer 'ramps' has no ramp_id column; {_RECORD_HINT}")
    out = []
    for row in df.to_dict("records"):
        status = row.get("status") if isinstance(row.get("status"), str) else None
        if status is None and row.get("qc_pass") in (0, False):
            status = "qc_failed"
        meas = {k: (None if pd.isna(row[k]) else float(row[k])) for k in SUBFEATURES if k in row}
        # the layer names the failed features; which passing ones were review it does not
        rec = {"ramp_id": str(row["ramp_id"]), "status": status, "source": row.get("source"),
               "measurements": meas, "file": str(path),
               "failed_features": row.get("failed_features")}
        out.append(normalize_record(rec, f"{path}, ramp {row['ramp_id']!r}"))
    return out


def _read_json(path: Path, strict: bool) -> list[dict]:
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputDataError(f"{path}: not valid JSON ({exc.msg}, line {exc.lineno}); "
                             f"{_RECORD_HINT}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RampgisIOError(f"{path}: cannot read ({exc})") from None
    items = obj if isinstance(obj, list) else [obj]
    out = []
    for i, item in enumerate(items):
        where = f"{path}" + (f" [item {i}]" if isinstance(obj, list) else "")
        if not strict and not (isinstance(item, Mapping) and "measurements" in item):
            log.warning("%s: not a rampgis record, skipped", where)
            continue
        out.append(normalize_record(item, where) | {"file": str(path)})
    return out


def load_records(paths: str | os.PathLike | Iterable[str | os.PathLike]) -> dict[str, dict]:
    """Read rampgis records: JSON files, folders of ``*.json`` / ``*.gpkg``, GeoPackages.

    Parameters
    ----------
    paths
        One path or several. A JSON file holds one record or a list of them; in a folder,
        JSON files that are not records (e.g. ``ramps.json``) are skipped with a log
        warning. A GeoPackage is read from its ``ramps`` layer.

    Returns
    -------
    dict
        ``ramp_id`` -> ``{"ramp_id", "status", "source", "measurements" (A1 ... N2 ->
        float or None), "lower_bounds", "file"}``.

    Raises
    ------
    RampgisIOError
        A path does not exist or cannot be read.
    InputDataError
        Invalid JSON, not a record, a ramp_id given twice, or no record at all.
    """
    paths = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
    out: dict[str, dict] = {}
    for p in map(Path, paths):
        if p.is_dir():
            files = sorted(p.glob("*.json")) + sorted(p.glob("*.gpkg"))
            if not files:
                raise InputDataError(f"{p}: folder holds no *.json or *.gpkg; {_RECORD_HINT}")
        elif p.is_file():
            files = [p]
        else:
            raise RampgisIOError(f"{p}: no such file or folder; {_RECORD_HINT}")
        for f in files:
            recs = _read_gpkg(f) if f.suffix.lower() == ".gpkg" else _read_json(f, p == f)
            for rec in recs:
                rid = rec["ramp_id"]
                if rid in out:
                    raise InputDataError(f"ramp_id {rid!r} appears twice ({out[rid]['file']} and "
                                         f"{rec['file']}); give each record once")
                out[rid] = rec
    if not out:
        raise InputDataError(f"no rampgis record in {', '.join(map(str, paths))}; {_RECORD_HINT}")
    log.info("read %d records", len(out))
    return out



def _parse_cell(text: str) -> float:
    """A field-sheet cell as a number: ``"49.75"``, ``'49 3/4"'``, ``"7.1 %"``; blank -> NaN.

    >>> _parse_cell(' 49 3/4" '), _parse_cell("7.1 %"), _parse_cell("")
    (49.75, 7.1, nan)
    """
    s = text.strip()
    if s.lower() in _MISSING_TEXT:
        return math.nan
    s = _UNIT_SUFFIX.sub("", s).strip()
    try:
        v = float(s)
    except ValueError:
        m = _FRACTION.match(s)
        if not m or int(m.group(3)) == 0:
            raise ValueError(text) from None
        v = int(m.group(1) or 0) + int(m.group(2)) / int(m.group(3))
    if not math.isfinite(v):
        raise ValueError(text)
    return v


def _norm(name: str) -> str:
    return re.sub(r"[\s_]", "", str(name)).lower()


def load_field_sheet(path: str | os.PathLike) -> pd.DataFrame:
    """Read an inspector's field sheet (CSV) into a float table.

    Parameters
    ----------
    path
        CSV with a key column ``ramp_id`` or ``File Name`` (``ramp_id`` wins) and any of
        A1 ... N2; cells may carry a unit (``7.1%``, ``49 3/4"``), blank / ``NA`` = NaN.
        Other columns are ignored.

    Returns
    -------
    pandas.DataFrame
        Index = the key (named after its column); the A1 ... N2 columns present, in form
        order, float64.

    Raises
    ------
    RampgisIOError
        The file does not exist.
    InputDataError
        No key column, no A1 ... N2 column, a blank or repeated key, a non-numeric cell.
    """
    p = Path(path)
    if not p.is_file():
        raise RampgisIOError(f"{p}: no such field sheet; give the inspector's CSV (one row "
                             "per ramp, a File Name or ramp_id column and columns A1 ... N2)")
    try:
        df = pd.read_csv(p, dtype=str, keep_default_na=False, encoding="utf-8-sig")
        if df.shape[1] == 1 and ";" in str(df.columns[0]):
            df = pd.read_csv(p, dtype=str, keep_default_na=False, encoding="utf-8-sig", sep=";")
    except pd.errors.EmptyDataError:
        raise InputDataError(f"{p}: the field sheet is empty; give a CSV with a header") from None
    except (pd.errors.ParserError, UnicodeDecodeError, OSError) as exc:
        raise InputDataError(f"{p}: not a readable CSV ({exc}); save the sheet as CSV") from None
    df.columns = [str(c).strip() for c in df.columns]
    key_col = next((c for c in df.columns if _norm(c) == "rampid"), None) or next(
        (c for c in df.columns if _norm(c) == "filename"), None)
    if key_col is None:
        raise InputDataError(f"{p}: no 'File Name' or 'ramp_id' column to key the rows by; add "
                             "one (e.g. File Name = woodlandADA_r8_Left_GND_16.las)")
    value_cols = {c.upper(): c for c in df.columns if c.upper() in SUBFEATURES}
    if not value_cols:
        found = ", ".join(df.columns[:8]) + (" ..." if df.shape[1] > 8 else "")
        raise InputDataError(f"{p}: no A1 ... N2 column (found: {found}); name the value "
                             "columns as on form CEM-5773ADE (A1, A2, ..., N2)")
    order = [s for s in SUBFEATURES if s in value_cols]
    cells = df[[key_col, *(value_cols[s] for s in order)]].fillna("").map(str.strip)
    cells = cells[(cells != "").any(axis=1)]  # blank lines
    keys = cells[key_col].tolist()
    for line, key in zip(cells.index + 2, keys, strict=True):
        if not key:
            raise InputDataError(f"{p}: line {line} has values but no {key_col}; fill it in")
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise InputDataError(f"{p}: {key_col} repeated: {', '.join(dup)}; give each ramp one row")
    values = np.full((len(keys), len(order)), np.nan)
    for j, sub in enumerate(order):
        for i, (key, text) in enumerate(zip(keys, cells[value_cols[sub]], strict=True)):
            try:
                values[i, j] = _parse_cell(text)
            except ValueError:
                raise InputDataError(
                    f"{p}: row {key!r}, column {sub}: {text!r} is not a number; write a plain "
                    "number (percent or inches) or leave the cell blank") from None
    out = pd.DataFrame(values, index=pd.Index(keys, name=key_col), columns=order)
    out.attrs["source"] = str(p)
    log.info("%s: %d rows, %d value columns", p, len(out), len(order))
    return out



def _base(text: str) -> str:
    return re.split(r"[\\/]", text.strip())[-1]


def _stem(text: str) -> str:
    stem = Path(_base(text)).stem
    return stem[: -len(".copc")] if stem.lower().endswith(".copc") else stem


def match_records(records: dict[str, dict], keys: Sequence[str]) -> dict[str, str]:
    """Field-sheet key -> ``ramp_id`` of its record (keys without a record are left out).

    Tried in order, the first rule with a hit wins: ``ramp_id`` == key; ``ramp_id`` == the
    key's file name or stem; the record's ``source`` basename or stem == the key's.

    >>> recs = {"r1": {"source": None}, "det-2": {"source": "/data/r2.las"}}
    >>> match_records(recs, ["r1.las", "r2.las", "r9.las"])
    {'r1.las': 'r1', 'r2.las': 'det-2'}

    Raises
    ------
    InputDataError
        A key matches several records, or a record several keys.
    """
    key_names = {k: {str(k).strip(), _base(str(k)), _stem(str(k))} for k in keys}
    src_names = {rid: ({_base(r["source"]), _stem(r["source"])} if r.get("source") else set())
                 for rid, r in records.items()}
    rankers = (
        lambda k, rid: rid == str(k).strip(),
        lambda k, rid: rid in key_names[k],
        lambda k, rid: bool(key_names[k] & src_names[rid]),
    )
    match: dict[str, str] = {}
    for k in keys:
        for ranker in rankers:
            found = [rid for rid in records if ranker(k, rid)]
            if len(found) > 1:
                raise InputDataError(f"field row {k!r} matches several records "
                                     f"({', '.join(found)}); key the sheet by ramp_id")
            if found:
                match[k] = found[0]
                break
    by_rid: dict[str, list[str]] = {}
    for k, rid in match.items():
        by_rid.setdefault(rid, []).append(str(k))
    for rid, ks in by_rid.items():
        if len(ks) > 1:
            raise InputDataError(f"record {rid!r} matches several field rows ({', '.join(ks)}); "
                                 "give each ramp one row")
    return match
