"""Command lines of the ``rampgis`` subcommands the algorithms run.

Each function returns an argument list for :func:`subprocess.Popen` (no shell), the
executable first. Options follow ``rampgis SUBCOMMAND --help``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Union

__all__ = ["RULE_SETS", "LAS_SUFFIXES", "assess_command", "plan_command", "report_command",
           "query_command", "version_command", "count_tiles", "format_lonlat"]

#: Rule sets shipped with rampgis (``--rules NAME``); a ``.toml`` path also works.
RULE_SETS: tuple[str, ...] = ("caltrans", "ada2010", "prowag2023")
#: Suffixes ``rampgis assess`` takes from a folder (case-insensitive).
LAS_SUFFIXES: tuple[str, ...] = (".las", ".laz")

# typing.Union, not ``|``: QGIS 3.22 builds may ship Python 3.9
PathLike = Union[str, "os.PathLike[str]"]  # noqa: UP007


def _s(p: PathLike) -> str:
    return os.fspath(p)


def assess_command(exe: PathLike, tiles: Sequence[PathLike], out: PathLike, *,
                   rules: str | None = None, labels_from_classification: bool = False,
                   workers: int | None = None, crs: str | None = None,
                   overwrite: bool = False, verbose: bool = True) -> list[str]:
    """``rampgis [-v] assess TILES... -o OUT [--rules R] [...] --no-progress``.

    >>> assess_command("rampgis", ["a.laz", "d/"], "o.gpkg", rules="ada2010", workers=2,
    ...                labels_from_classification=True)  # doctest: +NORMALIZE_WHITESPACE
    ['rampgis', '-v', 'assess', 'a.laz', 'd/', '-o', 'o.gpkg', '--rules', 'ada2010',
     '--labels-from-classification', '--workers', '2', '--no-progress']
    """
    if not tiles:
        raise ValueError("no tiles to assess")
    cmd = [_s(exe)] + (["-v"] if verbose else []) + ["assess", *map(_s, tiles), "-o", _s(out)]
    if rules:
        cmd += ["--rules", str(rules)]
    if crs:
        cmd += ["--crs", str(crs)]
    if labels_from_classification:
        cmd.append("--labels-from-classification")
    if workers is not None and int(workers) > 0:
        cmd += ["--workers", str(int(workers))]
    if overwrite:
        cmd.append("--overwrite")
    cmd.append("--no-progress")
    return cmd


def format_lonlat(lon: float, lat: float) -> str:
    """``"LON,LAT"`` with 7 decimals (about 1 cm), as ``--start`` / ``--near`` take it.

    >>> format_lonlat(-121.74051234567, 38.5449)
    '-121.7405123,38.5449000'
    """
    return f"{float(lon):.7f},{float(lat):.7f}"


def plan_command(exe: PathLike, ramps: PathLike, start_lonlat: tuple[float, float],
                 out: PathLike, *, per_day: int | None = None,
                 statuses: Sequence[str] | None = None, gpx: PathLike | None = None,
                 hours_per_day: float | None = None, minutes_per_ramp: float | None = None,
                 time_limit_s: float | None = None) -> list[str]:
    """``rampgis plan RAMPS --start LON,LAT -o OUT [--per-day N] [--status ...] [--gpx G]``.

    >>> plan_command("rampgis", "r.gpkg", (-121.74, 38.54), "v.gpkg", per_day=10,
    ...              statuses=["review", "qc_failed"])  # doctest: +NORMALIZE_WHITESPACE
    ['rampgis', 'plan', 'r.gpkg', '--start', '-121.7400000,38.5400000', '-o', 'v.gpkg',
     '--per-day', '10', '--status', 'review,qc_failed']
    """
    cmd = [_s(exe), "plan", _s(ramps), "--start", format_lonlat(*start_lonlat), "-o", _s(out)]
    if per_day is not None:
        cmd += ["--per-day", str(int(per_day))]
    if statuses:
        cmd += ["--status", ",".join(statuses)]
    if hours_per_day is not None:
        cmd += ["--hours-per-day", repr(float(hours_per_day))]
    if minutes_per_ramp is not None:
        cmd += ["--minutes-per-ramp", repr(float(minutes_per_ramp))]
    if time_limit_s is not None:
        cmd += ["--time-limit-s", repr(float(time_limit_s))]
    if gpx:
        cmd += ["--gpx", _s(gpx)]
    return cmd


def report_command(exe: PathLike, ramps: PathLike, ramp_id: str, out: PathLike, *,
                   rules: str | None = None) -> list[str]:
    """``rampgis report RAMPS --ramp ID -o OUT.pdf [--rules R]``.

    >>> report_command("rampgis", "r.gpkg", "9qc7m8xnqf", "r.pdf")
    ['rampgis', 'report', 'r.gpkg', '--ramp', '9qc7m8xnqf', '-o', 'r.pdf']
    """
    if not str(ramp_id).strip():
        raise ValueError("no ramp_id to report")
    cmd = [_s(exe), "report", _s(ramps), "--ramp", str(ramp_id).strip(), "-o", _s(out)]
    if rules:
        cmd += ["--rules", str(rules)]
    return cmd


def query_command(exe: PathLike, ramps: PathLike, out: PathLike, *,
                  statuses: Sequence[str] | None = None, features: Sequence[str] | None = None,
                  all_features: bool = False, within: PathLike | None = None,
                  bbox_lonlat: tuple[float, float, float, float] | None = None) -> list[str]:
    """``rampgis query RAMPS [--status ...] [--feature ...] [--within A] [--bbox B] -o OUT``.

    >>> query_command("rampgis", "r.gpkg", "x.csv", statuses=["non_compliant"],
    ...               features=["A", "C"])  # doctest: +NORMALIZE_WHITESPACE
    ['rampgis', 'query', 'r.gpkg', '--status', 'non_compliant', '--feature', 'A,C',
     '-o', 'x.csv']
    """
    cmd = [_s(exe), "query", _s(ramps)]
    if statuses:
        cmd += ["--status", ",".join(statuses)]
    if features:
        cmd += ["--feature", ",".join(features)]
        if all_features:
            cmd.append("--all-features")
    if within:
        cmd += ["--within", _s(within)]
    if bbox_lonlat is not None:
        cmd += ["--bbox", ",".join(repr(float(v)) for v in bbox_lonlat)]
    return cmd + ["-o", _s(out)]


def version_command(exe: PathLike) -> list[str]:
    """``rampgis --version``."""
    return [_s(exe), "--version"]


def count_tiles(inputs: Sequence[PathLike]) -> int:
    """How many tiles ``rampgis assess`` will see: files as given, folders' ``*.las/*.laz``."""
    n = 0
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            n += sum(1 for q in p.iterdir() if q.is_file() and q.suffix.lower() in LAS_SUFFIXES)
        else:
            n += 1
    return n
