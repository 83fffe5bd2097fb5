"""Processing algorithm "Assess point-cloud tiles": ``rampgis assess`` into a GeoPackage."""

from __future__ import annotations

from pathlib import Path

from qgis.core import (
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterDefinition,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterMultipleLayers,
    QgsProcessingParameterNumber,
    QgsProcessingParameterString,
)

from ..loading import load_inventory
from ..logic.commands import RULE_SETS, assess_command, count_tiles
from ..logic.parsing import AssessSummary, Line
from .base import RampgisAlgorithm, rampgis_executable, run_rampgis

__all__ = ["AssessAlgorithm"]

_HELP = """Finds, measures and judges every curb ramp of point-cloud tiles (LAS / LAZ / COPC) \
the way Caltrans form CEM-5773ADE asks, by running <code>rampgis assess</code>, and writes \
the ramp inventory GeoPackage (layers ramps, corners, measure_lines, detections, tiles).

<b>Tiles</b>: files; <b>Folder</b>: every .las / .laz in it. With <b>Labels from \
classification</b> the tiles' classification already holds the component codes 120-125 \
and no model runs. An existing output is resumed (tiles already done are skipped) unless \
<b>Overwrite</b> is set. Cancelling stops rampgis; a rerun resumes.

The executable is set under Plugins > rampgis (default: rampgis on PATH)."""


class AssessAlgorithm(RampgisAlgorithm):
    """``rampgis assess TILES... -o OUT.gpkg [--rules R] [...] --no-progress``."""

    TILES = "TILES"
    FOLDER = "FOLDER"
    RULES = "RULES"
    RULES_FILE = "RULES_FILE"
    LABELS = "LABELS_FROM_CLASSIFICATION"
    WORKERS = "WORKERS"
    CRS = "CRS"
    OVERWRITE = "OVERWRITE"
    LOAD = "LOAD"
    OUTPUT = "OUTPUT"

    _name = "assess"
    _display = "Assess point-cloud tiles"
    _help = _HELP

    def __init__(self) -> None:
        super().__init__()
        self._load: str | None = None

    def initAlgorithm(self, config=None) -> None:  # noqa: D102, N802
        self.addParameter(QgsProcessingParameterMultipleLayers(
            self.TILES, "Point-cloud tiles (LAS / LAZ / COPC)", QgsProcessing.TypeFile,
            optional=True))
        self.addParameter(QgsProcessingParameterFile(
            self.FOLDER, "Folder of tiles", behavior=QgsProcessingParameterFile.Folder,
            optional=True))
        self.addParameter(QgsProcessingParameterEnum(
            self.RULES, "Rule set", options=list(RULE_SETS), defaultValue=0))
        self.addParameter(QgsProcessingParameterBoolean(
            self.LABELS, "Labels from classification (codes 120-125: no models)",
            defaultValue=False))
        self.addParameter(QgsProcessingParameterBoolean(
            self.LOAD, "Add the inventory's layers to the project", defaultValue=True))
        advanced = [
            QgsProcessingParameterFile(self.RULES_FILE, "Rule set file (.toml, instead of the "
                                       "rule set)", extension="toml", optional=True),
            QgsProcessingParameterNumber(self.WORKERS, "Worker processes (0: one per CPU)",
                                         QgsProcessingParameterNumber.Integer,
                                         defaultValue=0, minValue=0),
            QgsProcessingParameterString(self.CRS, "CRS of tiles that lack one "
                                         "(e.g. EPSG:2226)", optional=True),
            QgsProcessingParameterBoolean(self.OVERWRITE, "Overwrite an existing output "
                                          "instead of resuming it", defaultValue=False),
        ]
        for p in advanced:
            p.setFlags(p.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
            self.addParameter(p)
        self.addParameter(QgsProcessingParameterFileDestination(
            self.OUTPUT, "Ramp inventory", "GeoPackage (*.gpkg)"))
        self.addOutput(QgsProcessingOutputNumber("RAMPS", "Ramps found"))
        self.addOutput(QgsProcessingOutputNumber("FAILED_TILES", "Tiles that failed"))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: D102, N802
        self._load = None
        tiles = [str(t) for t in (self.parameterAsFileList(parameters, self.TILES, context)
                                  or [])]
        tiles = [t.split("|")[0] for t in tiles if t]
        folder = self.parameterAsFile(parameters, self.FOLDER, context)
        if folder:
            tiles.append(folder)
        if not tiles:
            raise QgsProcessingException("give point-cloud tiles or a folder of tiles")
        out = self.parameterAsFileOutput(parameters, self.OUTPUT, context)
        if not out:
            raise QgsProcessingException("no output GeoPackage")
        if not out.lower().endswith(".gpkg"):
            out += ".gpkg"
        rules_file = self.parameterAsFile(parameters, self.RULES_FILE, context)
        rules = rules_file or RULE_SETS[self.parameterAsEnum(parameters, self.RULES, context)]
        workers = self.parameterAsInt(parameters, self.WORKERS, context)
        crs = self.parameterAsString(parameters, self.CRS, context).strip() or None
        cmd = assess_command(
            rampgis_executable(), tiles, out, rules=rules,
            labels_from_classification=self.parameterAsBoolean(parameters, self.LABELS,
                                                               context),
            workers=workers or None, crs=crs,
            overwrite=self.parameterAsBoolean(parameters, self.OVERWRITE, context))
        n_tiles = count_tiles(tiles)
        feedback.pushInfo(f"{n_tiles} tile(s) to assess into {out}")
        feedback.setProgress(0)
        summary: list[AssessSummary] = []

        def on_line(line: Line) -> None:
            if line.summary is not None:
                summary.append(line.summary)

        result = run_rampgis(cmd, feedback, on_line=on_line, ok_codes=(0, 1))
        if result is None:  # cancelled: the partial inventory resumes on a rerun
            return {self.OUTPUT: out if Path(out).exists() else None, "RAMPS": None,
                    "FAILED_TILES": None}
        s = summary[0] if summary else None
        if result.returncode == 1:
            feedback.reportError("some tiles failed; their errors are in the tiles layer",
                                 False)
        if not Path(out).exists():
            raise QgsProcessingException(f"rampgis wrote no output at {out}")
        feedback.setProgress(100)
        if self.parameterAsBoolean(parameters, self.LOAD, context):
            self._load = out
        return {self.OUTPUT: out, "RAMPS": s.ramps if s else None,
                "FAILED_TILES": s.failed if s else None}

    def postProcessAlgorithm(self, context, feedback):  # noqa: D102, N802
        if self._load and context.project() is not None:
            load_inventory(self._load, context.project())
        return {}
