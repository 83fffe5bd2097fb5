"""Writing report PDFs: one ramp to one file, or every ramp of an inventory to a folder.

:func:`report_ramp` writes the page of one ramp; :func:`report_all` writes
``<ramp_id>.pdf`` for every ramp, the same pages in one ``all.pdf`` (page *i* is row *i*
of ``index.csv``) and ``index.csv`` (ramp id, status, failed features, QC, location,
file and page). Each figure is drawn once per ramp and placed on both documents.
"""

from __future__ import annotations

import csv
import logging
import os
from collections.abc import Sequence
from pathlib import Path

from rampgis.errors import OutputError
from rampgis.report.data import Inventory, RampRecord, open_inventory
from rampgis.report.figures import figure_png, locator_figure, topdown_figure
from rampgis.report.page import ReportPDF, add_ramp_page, new_document

__all__ = ["INDEX_FIELDS", "ALL_PDF", "INDEX_CSV", "ramp_figures_png", "report_ramp",
           "report_all"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Names of the combined document and of the index in a ``report_all`` folder.
ALL_PDF = "all.pdf"
INDEX_CSV = "index.csv"

#: Columns of ``index.csv``.
INDEX_FIELDS: tuple[str, ...] = ("ramp_id", "status", "failed_features", "qc_pass",
                                 "qc_reasons", "lon", "lat", "source", "pdf", "page")


def ramp_figures_png(rec: RampRecord, radius_m: float, dpi: int = 150) -> tuple[bytes, bytes]:
    """PNG bytes of the top-down figure and of the locator map of *rec*."""
    top = topdown_figure(rec)
    loc = locator_figure(rec, radius_m=radius_m)
    return figure_png(top, dpi=dpi), figure_png(loc, dpi=dpi)


def _prepare_dir(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot create the output folder ({exc.strerror or exc})"
                          ) from exc
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{folder}: the output folder is not writable")


def _write_pdf(pdf: ReportPDF, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.part")
    try:
        pdf.output(str(tmp))
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write the report ({exc.strerror or exc})") from exc
    return path


def _inventory(gpkg, rules) -> Inventory:
    return gpkg if isinstance(gpkg, Inventory) else open_inventory(gpkg, rules=rules)


def report_ramp(gpkg: str | Path | Inventory, ramp_id: str, out_pdf: str | Path, *,
                rules=None, dpi: int = 150) -> Path:
    """Write the one-page report of *ramp_id* to *out_pdf*.

    Parameters
    ----------
    gpkg : str, Path or Inventory
        An inventory GeoPackage (or one opened with :func:`open_inventory`).
    ramp_id : str
    out_pdf : str or Path
        The PDF to write (its folder is created).
    rules : str, Path or RuleSet, optional
        Limits from this rule set instead of the one each ramp names.
    dpi : int
        Resolution of the figures.

    Returns
    -------
    Path

    Raises
    ------
    GeoPackageError
        If *gpkg* is not a rampgis inventory.
    InputDataError
        If it holds no ramp *ramp_id*.
    OutputError
        If *out_pdf* cannot be written.
    """
    inv = _inventory(gpkg, rules)
    rec = inv.record(ramp_id)
    out = Path(out_pdf)
    _prepare_dir(out.parent if str(out.parent) else Path("."))
    top, loc = ramp_figures_png(rec, inv.locator_radius_m, dpi=dpi)
    pdf = new_document(f"Curb ramp {rec.ramp_id}")
    add_ramp_page(pdf, rec, top, loc, page_label="1 / 1")
    _write_pdf(pdf, out)
    log.info("%s: ramp %s (%s)", out, rec.ramp_id, rec.status)
    return out


def _index_row(rec: RampRecord, pdf_name: str, page: int) -> dict:
    return {"ramp_id": rec.ramp_id, "status": rec.status,
            "failed_features": ",".join(rec.failed_features),
            "qc_pass": int(rec.qc_pass), "qc_reasons": "; ".join(rec.qc_reasons),
            "lon": "" if rec.lon is None else f"{rec.lon:.7f}",
            "lat": "" if rec.lat is None else f"{rec.lat:.7f}",
            "source": rec.source or "", "pdf": pdf_name, "page": page}


def report_all(gpkg: str | Path | Inventory, out_dir: str | Path, progress: bool = True, *,
               combined: bool = True, rules=None, ramp_ids: Sequence[str] | None = None,
               dpi: int = 150) -> list[Path]:
    """Write one PDF per ramp (``<ramp_id>.pdf``), ``all.pdf`` and ``index.csv``.

    Parameters
    ----------
    gpkg : str, Path or Inventory
    out_dir : str or Path
        Output folder (created).
    progress : bool
        Show a tqdm progress bar.
    combined : bool
        Also write every page into ``all.pdf`` (in ``index.csv`` order).
    rules : str, Path or RuleSet, optional
        Limits from this rule set instead of the one each ramp names.
    ramp_ids : sequence of str, optional
        Only these ramps (default: every ramp, in layer order).
    dpi : int

    Returns
    -------
    list of Path
        The per-ramp PDFs, in order (``all.pdf`` and ``index.csv`` are next to them).

    Raises
    ------
    GeoPackageError, InputDataError, OutputError
        As :func:`report_ramp`.
    """
    from tqdm.auto import tqdm

    inv = _inventory(gpkg, rules)
    folder = Path(out_dir)
    _prepare_dir(folder)
    ids = list(ramp_ids) if ramp_ids is not None else inv.ramp_ids
    records = [inv.record(rid) for rid in ids] if ramp_ids is not None else None
    whole = new_document(f"Curb ramp inspection records: {inv.path.name}") if combined \
        else None
    written: list[Path] = []
    rows = []
    n = len(ids)
    for k, rid in enumerate(tqdm(ids, desc="report", unit="ramp", disable=not progress)):
        rec = records[k] if records is not None else inv.record(rid)
        top, loc = ramp_figures_png(rec, inv.locator_radius_m, dpi=dpi)
        pdf = new_document(f"Curb ramp {rec.ramp_id}")
        add_ramp_page(pdf, rec, top, loc, page_label="1 / 1")
        name = f"{rec.ramp_id}.pdf"
        written.append(_write_pdf(pdf, folder / name))
        if whole is not None:
            add_ramp_page(whole, rec, top, loc, page_label=f"{k + 1} / {n}")
        rows.append(_index_row(rec, name, k + 1))
    if whole is not None:
        _write_pdf(whole, folder / ALL_PDF)
    index = folder / INDEX_CSV
    try:
        with open(index, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=INDEX_FIELDS)
            w.writeheader()
            w.writerows(rows)
    except OSError as exc:
        raise OutputError(f"{index}: cannot write the index ({exc.strerror or exc})") from exc
    log.info("%s: %d ramp reports%s", folder, len(written),
             f" and {ALL_PDF}" if whole is not None else "")
    return written
