"""The fpdf2 page of one ramp, laid out like a CEM-5773ADE inspection record.

One US-Letter portrait page per ramp: a header (ramp id, status, location, rule set),
the top-down figure and the locator map side by side, the form's values A1 ... N2 in
two tables (value, standard error, the rule set's limit and the feature's result), the
verdict (status, failed features, QC and its reasons, why the status) and how the record
was made (rampgis version, rules, model hashes, processing time, source tile).

Text is set in DejaVu Sans, embedded from matplotlib's fonts, so ``≤ ≥ ± —`` print as
themselves. Every page is exactly one page: long texts are shortened, never flowed onto
a second page.
"""

from __future__ import annotations

import io
import logging
from datetime import UTC, datetime
from pathlib import Path

from fpdf import FPDF
from fpdf.fonts import FontFace

from rampgis.report.data import RampRecord
from rampgis.report.fmt import (
    FEATURE_NAMES,
    format_limit,
    format_pass,
    format_se,
    format_value,
)
from rampgis.rules import FEATURES, SUBFEATURES

__all__ = ["PAGE_FORMAT", "TOPDOWN_SIZE_IN", "ReportPDF", "new_document", "add_ramp_page",
           "shorten"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Paper of every page (US Letter, portrait; mm).
PAGE_FORMAT = "letter"
_MARGIN = 10.0
#: Size of the top-down figure (inches; drawn 117 mm wide on the page).
TOPDOWN_SIZE_IN: tuple[float, float] = (4.6, 3.3)
_FONT = "DejaVu"
_MONO = "DejaVuMono"

#: Features of the left and right value tables.
_LEFT, _RIGHT = tuple("ABCDEFG"), tuple("HIJKLMN")

_STATUS_RGB: dict[str, tuple[int, int, int]] = {
    "compliant": (51, 160, 44), "non_compliant": (227, 26, 28), "review": (255, 127, 0),
    "qc_failed": (150, 150, 150),
}
_FAIL = FontFace(emphasis="BOLD", color=(200, 0, 0), fill_color=(253, 228, 228))
_PASS = FontFace(color=(30, 120, 30))
_GREY = FontFace(color=(120, 120, 120))


def _font_files() -> dict[tuple[str, str], str]:
    from matplotlib import font_manager

    regular = Path(font_manager.findfont("DejaVu Sans", fallback_to_default=False))
    folder = regular.parent
    return {(_FONT, ""): str(regular), (_FONT, "B"): str(folder / "DejaVuSans-Bold.ttf"),
            (_MONO, ""): str(folder / "DejaVuSansMono.ttf")}


class ReportPDF(FPDF):
    """An :class:`fpdf.FPDF` with the report's fonts, paper and no automatic page breaks."""

    def __init__(self) -> None:
        super().__init__(orientation="portrait", unit="mm", format=PAGE_FORMAT)
        for (family, style), path in _font_files().items():
            self.add_font(family, style, path)
        self.set_auto_page_break(False)
        self.set_margins(_MARGIN, _MARGIN, _MARGIN)
        from rampgis import __version__

        self.set_creator(f"rampgis {__version__} (rampgis report)")
        self.set_producer(f"rampgis {__version__} with fpdf2")


def new_document(title: str = "Curb ramp inspection records") -> ReportPDF:
    """An empty report document (add pages with :func:`add_ramp_page`)."""
    pdf = ReportPDF()
    pdf.set_title(title)
    pdf.set_subject("Curb ramp measurements after Caltrans form DOT CEM-5773ADE")
    return pdf


def shorten(text: str, n: int) -> str:
    """*text* cut to at most *n* characters, ending in ``…`` when cut.

    >>> shorten("abcdef", 4), shorten("abc", 4)
    ('abc…', 'abc')
    """
    return text if len(text) <= n else text[: max(0, n - 1)] + "…"


def _sha(value) -> str:
    return str(value) if value else ""


def _header(pdf: ReportPDF, rec: RampRecord) -> None:
    w = pdf.epw
    pdf.set_xy(_MARGIN, _MARGIN)
    pdf.set_font(_FONT, "B", 12)
    pdf.cell(w * 0.62, 6, "Curb ramp inspection record")
    pdf.set_font(_FONT, "", 7)
    pdf.cell(w * 0.38, 6, "after Caltrans form DOT CEM-5773ADE · rampgis", align="R",
             new_x="LMARGIN", new_y="NEXT")
    pdf.set_draw_color(60, 60, 60)
    pdf.line(_MARGIN, pdf.get_y() + 0.5, _MARGIN + w, pdf.get_y() + 0.5)
    pdf.set_y(pdf.get_y() + 2)
    pdf.set_font(_FONT, "B", 15)
    pdf.cell(pdf.get_string_width(f"Ramp {rec.ramp_id}") + 4, 8, f"Ramp {rec.ramp_id}")
    rgb = _STATUS_RGB.get(rec.status, (0, 0, 0))
    pdf.set_fill_color(*rgb)
    pdf.set_text_color(255, 255, 255)
    pdf.set_font(_FONT, "B", 10)
    pdf.cell(pdf.get_string_width(rec.status) + 6, 7, rec.status, fill=True, align="C")
    pdf.set_text_color(0, 0, 0)
    pdf.set_fill_color(255, 255, 255)
    pdf.set_font(_FONT, "", 7.5)
    failed = ", ".join(rec.failed_features) or "none"
    pdf.cell(0, 7, f"   failed features: {failed}   ·   QC "
             f"{'passed' if rec.qc_pass else 'FAILED'}", new_x="LMARGIN", new_y="NEXT")
    pdf.set_font(_FONT, "", 7.5)
    loc = ("lon —, lat —" if rec.lon is None or rec.lat is None
           else f"lon {rec.lon:.6f}, lat {rec.lat:.6f} (WGS 84)")
    pdf.cell(0, 4.2, shorten(f"{loc}   ·   source tile {rec.source or '—'}   ·   rules "
                             f"{rec.rules.name}: {rec.rules.title}", 150),
             new_x="LMARGIN", new_y="NEXT")


def _location_block(pdf: ReportPDF, rec: RampRecord, x: float, y: float, w: float) -> None:
    pdf.set_xy(x, y)
    pdf.set_font(_FONT, "", 6.8)
    lines = []
    if rec.crs is not None:
        epsg = rec.crs.to_epsg()
        crs_name = f"EPSG:{epsg}" if epsg else rec.crs.name
        lines.append(shorten(f"run CRS {crs_name} ({rec.crs.name})", 60))
    if rec.centre_xy is not None:
        lines.append(f"x {rec.centre_xy[0]:.2f}   y {rec.centre_xy[1]:.2f} {rec.crs_unit}")
    lines.append("top-down: points by component (stored raster)" if rec.figure is not None
                 else "top-down: points not stored; components from the corners")
    for text in lines:
        pdf.cell(w, 3.4, text, new_x="LEFT", new_y="NEXT")


def _value_table(pdf: ReportPDF, rec: RampRecord, features: tuple[str, ...], x: float,
                 y: float, w: float) -> float:
    """One value table at (x, y), *w* wide; returns the y below it."""
    widths = (8.0, 25.0, 16.0, 12.0, 17.0, 0.0)
    widths = (*widths[:5], w - sum(widths[:5]))
    pdf.set_xy(x, y)
    old_margin = pdf.l_margin
    pdf.set_left_margin(x)
    pdf.set_font(_FONT, "", 6.8)
    pdf.set_draw_color(150, 150, 150)
    with pdf.table(width=w, col_widths=widths, align="LEFT", line_height=3.3,
                   text_align=("LEFT", "LEFT", "RIGHT", "RIGHT", "CENTER", "CENTER"),
                   headings_style=FontFace(emphasis="BOLD", fill_color=(225, 225, 225)),
                   padding=(0.2, 0.8)) as table:
        table.row(["field", "feature", "value", "SE", "limit", "result"])
        for letter in features:
            subs = [k for k in SUBFEATURES if k[0] == letter]
            regulated = letter in rec.rules.features
            passed = rec.feature_pass.get(letter)
            result = format_pass(passed, regulated)
            style = (_GREY if not regulated or passed is None
                     else (_PASS if passed else _FAIL))
            for j, key in enumerate(subs):
                row = table.row()
                value = rec.values.get(key)
                row.cell(key, style=_FAIL if style is _FAIL else None)
                if j == 0:
                    row.cell(FEATURE_NAMES[letter], rowspan=len(subs))
                row.cell(format_value(key, value), style=_GREY if value is None else None)
                row.cell(format_se(rec.standard_errors.get(key)), style=_GREY)
                if j == 0:
                    row.cell(format_limit(letter, rec.rules), rowspan=len(subs),
                             style=None if regulated else _GREY)
                    row.cell(result, rowspan=len(subs), style=style)
    end = pdf.get_y()
    pdf.set_left_margin(old_margin)
    return end


def _section(pdf: ReportPDF, title: str) -> None:
    pdf.set_x(_MARGIN)
    pdf.set_font(_FONT, "B", 8.5)
    pdf.cell(0, 5, title, new_x="LMARGIN", new_y="NEXT")
    pdf.set_draw_color(180, 180, 180)
    pdf.line(_MARGIN, pdf.get_y(), _MARGIN + pdf.epw, pdf.get_y())
    pdf.set_y(pdf.get_y() + 0.8)


def _pair(pdf: ReportPDF, key: str, value: str, *, mono: bool = False, key_w: float = 34.0,
          max_chars: int = 150, lines: int = 1) -> None:
    pdf.set_x(_MARGIN)
    pdf.set_font(_FONT, "B", 7)
    pdf.cell(key_w, 3.5, key)
    pdf.set_font(_MONO if mono else _FONT, "", 6.8 if mono else 7)
    pdf.multi_cell(pdf.epw - key_w, 3.5, shorten(value, max_chars * lines),
                   new_x="LMARGIN", new_y="NEXT", align="LEFT")


def _verdict(pdf: ReportPDF, rec: RampRecord) -> None:
    _section(pdf, "Verdict")
    _pair(pdf, "status", rec.status)
    failed = ", ".join(f"{f} ({FEATURE_NAMES.get(f, '?')})" for f in rec.failed_features)
    _pair(pdf, "failed features", failed or "none")
    _pair(pdf, "QC pass", "yes" if rec.qc_pass else "no")
    _pair(pdf, "QC reasons", "; ".join(rec.qc_reasons) or "none", lines=2)
    _pair(pdf, "why this status", "; ".join(rec.notes) or "every feature clear of its limit",
          lines=2)


def _provenance(pdf: ReportPDF, rec: RampRecord) -> None:
    meta = rec.run_meta
    _section(pdf, "How this record was made")
    run_version = meta.get("rampgis_version")
    version = rec.rampgis_version or "not recorded"
    if run_version and run_version != rec.rampgis_version:
        version += f" (run metadata: {run_version})"
    _pair(pdf, "rampgis version", version)
    unjudged = [f for f in FEATURES if f not in rec.rules.features]
    rule_note = (f"tolerance {rec.rules.tolerance_pct:g} % of each limit"
                 + (f", not regulated: {', '.join(unjudged)}" if unjudged else ""))
    _pair(pdf, "rules", f"{rec.rules_name}: {rec.rules.title}; {rule_note} "
          f"({rec.rules.source or 'given with --rules'})")
    labels = bool((meta.get("parameters") or {}).get("labels_from_classification"))
    none_sha = "none (labels from classification, no model)" if labels else "none recorded"
    if not meta:
        none_sha = "not recorded (the file has no run metadata)"
    _pair(pdf, "detector sha256", _sha(meta.get("detector_sha256")) or none_sha, mono=True)
    _pair(pdf, "segmenter sha256", _sha(meta.get("segmenter_sha256")) or none_sha, mono=True)
    _pair(pdf, "processed_at", rec.processed_at or "not recorded")
    tile = rec.source or "—"
    if rec.tile_info:
        n = rec.tile_info.get("n_points")
        tile += f" ({n:,} points, tile {rec.tile_info.get('status') or '?'})" \
            if n is not None else ""
    _pair(pdf, "source tile", tile)
    score = "—" if rec.detection_score is None else f"{rec.detection_score:.3f}"
    dens = "—" if rec.density_pts_m2 is None else f"{rec.density_pts_m2:.0f} pts/m²"
    _pair(pdf, "detection / density", f"score {score}   ·   point density {dens}")
    _pair(pdf, "inventory", rec.path.name)


def _footer(pdf: ReportPDF, rec: RampRecord, page_label: str) -> None:
    from rampgis import __version__

    pdf.set_xy(_MARGIN, pdf.h - _MARGIN - 3)
    pdf.set_font(_FONT, "", 6)
    pdf.set_text_color(110, 110, 110)
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    pdf.cell(pdf.epw * 0.7, 3, f"rampgis report {__version__} · {stamp} · values from the "
             "scan; verify on site where the result is review or qc_failed")
    pdf.cell(pdf.epw * 0.3, 3, page_label, align="R")
    pdf.set_text_color(0, 0, 0)


def add_ramp_page(pdf: ReportPDF, rec: RampRecord, topdown_png: bytes, locator_png: bytes,
                  *, page_label: str = "") -> None:
    """Add the page of *rec* to *pdf*.

    Parameters
    ----------
    pdf : ReportPDF
    rec : RampRecord
    topdown_png, locator_png : bytes
        PNG images of :func:`rampgis.report.figures.topdown_figure` and
        :func:`~rampgis.report.figures.locator_figure`.
    page_label : str
        Printed at the bottom right (``"3 / 60"``).
    """
    pdf.add_page()
    _header(pdf, rec)
    top = pdf.get_y() + 1.5
    fig_w = 117.0
    pdf.image(io.BytesIO(topdown_png), x=_MARGIN, y=top, w=fig_w,
              alt_text=f"top-down figure of ramp {rec.ramp_id}")
    loc_x = _MARGIN + fig_w + 3
    loc_w = pdf.epw - fig_w - 3
    pdf.image(io.BytesIO(locator_png), x=loc_x, y=top, w=loc_w,
              alt_text=f"locator map of ramp {rec.ramp_id}")
    _location_block(pdf, rec, loc_x + 2, top + loc_w + 1, loc_w - 2)
    fig_h = fig_w * TOPDOWN_SIZE_IN[1] / TOPDOWN_SIZE_IN[0]
    y = top + fig_h + 2
    pdf.set_xy(_MARGIN, y)
    pdf.set_font(_FONT, "B", 8.5)
    pdf.cell(0, 5, f"Measurements ({rec.rules.name} limits)", new_x="LMARGIN", new_y="NEXT")
    y = pdf.get_y() + 0.5
    half = (pdf.epw - 4) / 2
    end_l = _value_table(pdf, rec, _LEFT, _MARGIN, y, half)
    end_r = _value_table(pdf, rec, _RIGHT, _MARGIN + half + 4, y, half)
    pdf.set_xy(_MARGIN, max(end_l, end_r) + 2)
    _verdict(pdf, rec)
    pdf.set_y(pdf.get_y() + 1.5)
    _provenance(pdf, rec)
    if pdf.get_y() > pdf.h - _MARGIN - 3:
        log.warning("ramp %s: the page content runs into the footer", rec.ramp_id)
    _footer(pdf, rec, page_label)
