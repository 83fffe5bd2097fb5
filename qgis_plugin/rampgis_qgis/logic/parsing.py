"""Reading the ``rampgis`` output lines: what each one means for the Processing feedback.

:func:`classify` turns one line (stdout or stderr) into a :class:`Line`: its kind
(``error``, ``warning``, ``info``, ``summary``, ``progress``), its text without colour
codes, an optional progress percentage, and parsed numbers of an assess summary.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

__all__ = ["Line", "AssessSummary", "classify", "strip_ansi", "parse_assess_summary",
           "last_error"]

_ANSI = re.compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]")
_LOG = re.compile(r"^(?P<level>DEBUG|INFO|WARNING|ERROR|CRITICAL) (?P<logger>[\w.]+): (?P<msg>.*)$")
_SUMMARY = re.compile(
    r"^(?P<done>\d+) tile\(s\) done, (?P<failed>\d+) failed"
    r"(?:, (?P<skipped>\d+) already done)? of (?P<total>\d+); (?P<ramps>\d+) ramp\(s\): "
    r"(?P<by_status>.*)$")
_COMPLETE = re.compile(r"^(?P<out>.+): already complete \((?P<done>\d+) tile\(s\) done\)")
_PERCENT = re.compile(r"(?P<pct>\d{1,3})%\|")
_FRACTION = re.compile(r"\|\s*(?P<n>\d+)/(?P<total>\d+)\s*\[")
_FAILED_TILE = re.compile(r"^failed (?P<source>.+?): (?P<error>.*)$")
_TILE_DONE = re.compile(r"^tile (?P<n>\d+)/(?P<total>\d+) ")


def strip_ansi(text: str) -> str:
    """*text* without terminal colour / cursor codes and surrounding whitespace."""
    return _ANSI.sub("", text).strip()


@dataclass
class AssessSummary:
    """The first summary line of ``rampgis assess``."""

    done: int
    failed: int
    skipped: int
    total: int
    ramps: int
    by_status: dict[str, int] = field(default_factory=dict)


@dataclass
class Line:
    """One output line, read."""

    kind: str
    text: str
    progress: float | None = None
    summary: AssessSummary | None = None


def parse_assess_summary(text: str) -> AssessSummary | None:
    """The numbers of ``"1 tile(s) done, 0 failed of 1; 2 ramp(s): 1 compliant, 1 review"``.

    >>> s = parse_assess_summary("2 tile(s) done, 1 failed of 3; 5 ramp(s): 4 compliant, 1 review")
    >>> (s.done, s.failed, s.total, s.ramps, s.by_status)
    (2, 1, 3, 5, {'compliant': 4, 'review': 1})
    """
    m = _SUMMARY.match(text)
    if m is None:
        return None
    by_status: dict[str, int] = {}
    for part in m["by_status"].split(","):
        bits = part.split()
        if len(bits) == 2 and bits[0].isdigit():
            by_status[bits[1]] = int(bits[0])
    return AssessSummary(done=int(m["done"]), failed=int(m["failed"]),
                         skipped=int(m["skipped"] or 0), total=int(m["total"]),
                         ramps=int(m["ramps"]), by_status=by_status)


def classify(raw: str) -> Line:
    """What *raw* (one line of rampgis output) is.

    >>> classify("error: ramps.gpkg: no such file").kind
    'error'
    >>> classify("WARNING rampgis.io.crs: no vertical CRS").kind
    'warning'
    >>> classify("assess:  50%|#####     | 1/2 [00:03<00:03]").progress
    50.0
    >>> classify("1 tile(s) done, 0 failed of 1; 2 ramp(s): 2 compliant").kind
    'summary'
    >>> classify("INFO rampgis.pipeline.run: tile 3/4 t.laz: done, 2 ramp(s)").progress
    75.0
    """
    text = strip_ansi(raw.split("\r")[-1] if "\r" in raw.rstrip("\r") else raw)
    if not text:
        return Line("info", "")
    if text.startswith("error:") or text.startswith("Error:") or text.startswith("Traceback"):
        return Line("error", text)
    m = _LOG.match(text)
    if m is not None:
        level = m["level"]
        kind = {"ERROR": "error", "CRITICAL": "error", "WARNING": "warning"}.get(level, "info")
        tm = _TILE_DONE.match(m["msg"])
        if tm is not None and kind == "info" and int(tm["total"]) > 0:
            return Line("progress", text, progress=100.0 * int(tm["n"]) / int(tm["total"]))
        return Line(kind, text)
    summary = parse_assess_summary(text)
    if summary is not None:
        return Line("summary", text, progress=100.0, summary=summary)
    if _COMPLETE.match(text):
        return Line("summary", text, progress=100.0)
    if _FAILED_TILE.match(text):
        return Line("warning", text)
    pm = _PERCENT.search(text)
    if pm is not None:
        return Line("progress", text, progress=float(min(int(pm["pct"]), 100)))
    fm = _FRACTION.search(text)
    if fm is not None and int(fm["total"]) > 0:
        return Line("progress", text, progress=100.0 * int(fm["n"]) / int(fm["total"]))
    return Line("info", text)


def last_error(lines: list[str]) -> str:
    """The most useful line to show when a command failed: its last ``error:`` line, else
    the last line of a traceback, else the last non-empty line (``""`` when none)."""
    cleaned = [strip_ansi(x) for x in lines if strip_ansi(x)]
    for text in reversed(cleaned):
        if text.startswith("error:"):
            return text[len("error:"):].strip()
    return cleaned[-1] if cleaned else ""
