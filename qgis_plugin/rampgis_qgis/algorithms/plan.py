"""Processing algorithm "Plan field visits": ``rampgis plan`` and its layers loaded."""

from __future__ import annotations

from pathlib import Path

from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsProcessingException,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterDefinition,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterNumber,
    QgsProcessingParameterPoint,
)

from ..loading import PLAN_LAYERS, load_gpkg
from ..logic.commands import plan_command
from ..logic.selection import STATUSES
from .base import RampgisAlgorithm, rampgis_executable, run_rampgis

__all__ = ["PlanVisitsAlgorithm"]

_HELP = """Plans the field visits of a rampgis inventory with <code>rampgis plan</code>: \
every ramp whose status is one of the <b>statuses</b> (default non_compliant, review, \
qc_failed) is visited once; the ramps are grouped into days of at most <b>Ramps per \
day</b>, each day starting and ending at the <b>Start</b> point, and each day routed.

Writes the layers field_visits (a point per visit: ramp_id, visit_order, day, \
features_to_check) and field_routes (a line per day) to the output GeoPackage, and \
optionally a GPX file, and adds the layers to the project."""


class PlanVisitsAlgorithm(RampgisAlgorithm):
    """``rampgis plan RAMPS.gpkg --start LON,LAT [--per-day N] [--status ...] -o VISITS``."""

    INPUT = "INPUT"
    START = "START"
    PER_DAY = "PER_DAY"
    STATUS = "STATUS"
    HOURS = "HOURS_PER_DAY"
    MINUTES = "MINUTES_PER_RAMP"
    TIME_LIMIT = "TIME_LIMIT_S"
    LOAD = "LOAD"
    OUTPUT = "OUTPUT"
    GPX = "GPX"

    _name = "planvisits"
    _display = "Plan field visits"
    _help = _HELP

    def __init__(self) -> None:
        super().__init__()
        self._load: str | None = None

    def initAlgorithm(self, config=None) -> None:  # noqa: D102, N802
        self.addParameter(QgsProcessingParameterFile(
            self.INPUT, "Ramp inventory (rampgis GeoPackage)", extension="gpkg"))
        self.addParameter(QgsProcessingParameterPoint(
            self.START, "Start (and end) of each day"))
        self.addParameter(QgsProcessingParameterNumber(
            self.PER_DAY, "Ramps per day (most)", QgsProcessingParameterNumber.Integer,
            defaultValue=25, minValue=1))
        self.addParameter(QgsProcessingParameterEnum(
            self.STATUS, "Statuses that need a visit (default: non_compliant, review, "
            "qc_failed)", options=list(STATUSES), allowMultiple=True, optional=True))
        self.addParameter(QgsProcessingParameterBoolean(
            self.LOAD, "Add field_visits and field_routes to the project", defaultValue=True))
        advanced = [
            QgsProcessingParameterNumber(self.HOURS, "Longest day (hours)",
                                         QgsProcessingParameterNumber.Double,
                                         defaultValue=7.0, minValue=0.1),
            QgsProcessingParameterNumber(self.MINUTES, "Time at each ramp (minutes)",
                                         QgsProcessingParameterNumber.Double,
                                         defaultValue=15.0, minValue=0.0),
            QgsProcessingParameterNumber(self.TIME_LIMIT, "Solver time per number of days "
                                         "tried (seconds; empty: rampgis's default)",
                                         QgsProcessingParameterNumber.Double,
                                         optional=True, minValue=0.01),
        ]
        for p in advanced:
            p.setFlags(p.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
            self.addParameter(p)
        self.addParameter(QgsProcessingParameterFileDestination(
            self.OUTPUT, "Field visits", "GeoPackage (*.gpkg)"))
        self.addParameter(QgsProcessingParameterFileDestination(
            self.GPX, "Field visits as GPX", "GPX (*.gpx)", optional=True,
            createByDefault=False))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: D102, N802
        self._load = None
        ramps = self.parameterAsFile(parameters, self.INPUT, context)
        if not ramps or not Path(ramps.split("|")[0]).is_file():
            raise QgsProcessingException(f"no such inventory: {ramps!r}")
        ramps = ramps.split("|")[0]
        point = self.parameterAsPoint(parameters, self.START, context)
        crs = self.parameterAsPointCrs(parameters, self.START, context)
        wgs84 = QgsCoordinateReferenceSystem("EPSG:4326")
        if crs.isValid() and crs != wgs84:
            point = QgsCoordinateTransform(crs, wgs84, context.transformContext()).transform(
                point)
        out = self.parameterAsFileOutput(parameters, self.OUTPUT, context)
        if not out.lower().endswith(".gpkg"):
            out += ".gpkg"
        gpx = self.parameterAsFileOutput(parameters, self.GPX, context) or None
        time_limit = parameters.get(self.TIME_LIMIT)
        statuses = [STATUSES[i] for i in self.enums_given(parameters, self.STATUS, context)]
        cmd = plan_command(
            rampgis_executable(), ramps, (point.x(), point.y()), out,
            per_day=self.parameterAsInt(parameters, self.PER_DAY, context),
            statuses=statuses or None, gpx=gpx,
            hours_per_day=self.parameterAsDouble(parameters, self.HOURS, context),
            minutes_per_ramp=self.parameterAsDouble(parameters, self.MINUTES, context),
            time_limit_s=(self.parameterAsDouble(parameters, self.TIME_LIMIT, context)
                          if time_limit not in (None, "") else None))
        result = run_rampgis(cmd, feedback)
        if result is None:
            return {self.OUTPUT: None, self.GPX: None}
        if self.parameterAsBoolean(parameters, self.LOAD, context):
            self._load = out
        feedback.setProgress(100)
        return {self.OUTPUT: out, self.GPX: gpx}

    def postProcessAlgorithm(self, context, feedback):  # noqa: D102, N802
        if self._load and context.project() is not None:
            load_gpkg(self._load, context.project(), layers=PLAN_LAYERS, always=PLAN_LAYERS,
                      group_name=f"{Path(self._load).stem} (field visits)")
        return {}
