"""Processing algorithm "Open ramp report": ``rampgis report --ramp ID`` and open the PDF."""

from __future__ import annotations

import os
from pathlib import Path

from qgis.core import (
    QgsProcessingException,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterString,
)

from ..logic.commands import report_command
from .base import RampgisAlgorithm, rampgis_executable, run_rampgis

__all__ = ["OpenReportAlgorithm", "can_open_files"]

_HELP = """Writes the inspection-record PDF of one ramp with <code>rampgis report --ramp \
ID</code> (location, a top-down figure with corners and reference lines, every value A1 \
... N2 beside its limit, status and QC) and opens it in the system's PDF viewer."""


def can_open_files() -> bool:
    """Whether opening a file in a desktop application makes sense (not headless/tests)."""
    if os.environ.get("QT_QPA_PLATFORM", "") in ("offscreen", "minimal"):
        return False
    return os.environ.get("RAMPGIS_QGIS_NO_OPEN", "") in ("", "0")


class OpenReportAlgorithm(RampgisAlgorithm):
    """``rampgis report RAMPS.gpkg --ramp ID -o FILE.pdf``, then open FILE.pdf."""

    INPUT = "INPUT"
    RAMP_ID = "RAMP_ID"
    RULES = "RULES"
    OPEN = "OPEN"
    OUTPUT = "OUTPUT"

    _name = "openreport"
    _display = "Open ramp report"
    _help = _HELP

    def __init__(self) -> None:
        super().__init__()
        self._open: str | None = None

    def initAlgorithm(self, config=None) -> None:  # noqa: D102, N802
        self.addParameter(QgsProcessingParameterFile(
            self.INPUT, "Ramp inventory (rampgis GeoPackage)", extension="gpkg"))
        self.addParameter(QgsProcessingParameterString(self.RAMP_ID, "ramp_id"))
        self.addParameter(QgsProcessingParameterString(
            self.RULES, "Rule set for the limits (empty: the inventory's)", optional=True))
        self.addParameter(QgsProcessingParameterBoolean(
            self.OPEN, "Open the PDF", defaultValue=True))
        self.addParameter(QgsProcessingParameterFileDestination(
            self.OUTPUT, "Report", "PDF (*.pdf)"))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: D102, N802
        self._open = None
        ramps = self.parameterAsFile(parameters, self.INPUT, context).split("|")[0]
        if not ramps or not Path(ramps).is_file():
            raise QgsProcessingException(f"no such inventory: {ramps!r}")
        ramp_id = self.parameterAsString(parameters, self.RAMP_ID, context).strip()
        if not ramp_id:
            raise QgsProcessingException("give the ramp_id of the ramp to report")
        out = self.parameterAsFileOutput(parameters, self.OUTPUT, context)
        if not out.lower().endswith(".pdf"):
            out += ".pdf"
        rules = self.parameterAsString(parameters, self.RULES, context).strip() or None
        result = run_rampgis(report_command(rampgis_executable(), ramps, ramp_id, out,
                                            rules=rules), feedback)
        if result is None:
            return {self.OUTPUT: None}
        if not Path(out).is_file():
            raise QgsProcessingException(f"rampgis wrote no report at {out}")
        if self.parameterAsBoolean(parameters, self.OPEN, context):
            self._open = out
        return {self.OUTPUT: out}

    def postProcessAlgorithm(self, context, feedback):  # noqa: D102, N802
        if self._open and can_open_files():
            from qgis.PyQt.QtCore import QUrl
            from qgis.PyQt.QtGui import QDesktopServices

            QDesktopServices.openUrl(QUrl.fromLocalFile(self._open))
        elif self._open:
            feedback.pushInfo(f"not opened (headless): {self._open}")
        return {}
