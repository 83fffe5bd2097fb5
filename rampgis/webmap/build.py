"""Build the web map: inventory (and plan) -> one self-contained HTML file.

Examples
--------
>>> from rampgis.webmap import build_map                     # doctest: +SKIP
>>> build_map("ramps.gpkg", "map.html", visits="visits.gpkg")  # doctest: +SKIP
PosixPath('map.html')
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path

from rampgis.errors import OutputError

__all__ = ["BASEMAPS", "build_map"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Accepted ``basemap`` values.
BASEMAPS: tuple[str, ...] = ("none", "osm")


def _check_output(out: Path) -> None:
    if out.exists() and out.is_dir():
        raise OutputError(f"{out}: is a folder; give the HTML file to write (e.g. map.html)")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.exists():
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{out}: cannot create the folder {parent}: {exc}") from exc
    if not parent.is_dir():
        raise OutputError(f"{out}: {parent} is not a folder")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{out}: the folder {parent} is not writable")


def build_map(gpkg: str | Path, out_html: str | Path, *, visits: str | Path | None = None,
              basemap: str = "none", reports_dir: str | Path | None = None,
              figures: bool = True, rules: str | None = None,
              title: str | None = None) -> Path:
    """Write the web map of the inventory *gpkg* to *out_html*.

    Parameters
    ----------
    gpkg : str or Path
        An inventory written by ``rampgis assess``.
    out_html : str or Path
        The page to write (replaced whole: written to a temporary file, then renamed).
    visits : str or Path, optional
        A plan written by ``rampgis plan``: its routes and visits are drawn per day.
    basemap : {"none", "osm"}
        ``"osm"`` adds an OpenStreetMap tile layer (online only); the page works
        without it.
    reports_dir : str or Path, optional
        Folder of ``<ramp_id>.pdf`` reports (``rampgis report --all``); default
        ``reports/`` beside the page. A ramp links to its report when the file exists.
    figures : bool
        Embed the ramps' top-down figures (about 13 KB each); ``False`` for a smaller
        page.
    rules : str, optional
        Limits from this rule set instead of the one the ramps name.
    title : str, optional
        Page title.

    Returns
    -------
    Path
        *out_html*.

    Raises
    ------
    GeoPackageError
        If *gpkg* is not a rampgis inventory or *visits* not a plan.
    OutputError
        If *out_html* cannot be written.
    """
    from rampgis.webmap.data import map_data
    from rampgis.webmap.html import render_page

    if basemap not in BASEMAPS:
        raise ValueError(f"basemap must be one of {', '.join(BASEMAPS)}, got {basemap!r}")
    out = Path(out_html)
    _check_output(out)
    rdir = Path(reports_dir) if reports_dir is not None else out.parent / "reports"
    md = map_data(gpkg, visits=visits, reports_dir=rdir, html_dir=out.parent,
                  figures=figures, rules=rules)
    page = render_page(md.data, md.figures, basemap=basemap, title=title)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp",
                                   dir=out.parent if str(out.parent) else ".")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(page)
            os.chmod(tmp, 0o644)
            os.replace(tmp, out)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as exc:
        raise OutputError(f"{out}: cannot write the map: {exc}") from exc
    log.info("%s: %d ramps, %.1f MB", out, md.data["meta"]["n_ramps"],
             out.stat().st_size / 1e6)
    return out
