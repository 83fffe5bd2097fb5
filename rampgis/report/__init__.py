"""One PDF page per ramp, like a CEM-5773ADE inspection record (``rampgis report``).

Modules: :mod:`~rampgis.report.data` (one ramp's record gathered from the inventory
GeoPackage), :mod:`~rampgis.report.fmt` (how values, limits and verdicts are written),
:mod:`~rampgis.report.figures` (top-down figure and locator map, matplotlib),
:mod:`~rampgis.report.page` (the fpdf2 page) and :mod:`~rampgis.report.build`
(:func:`report_ramp`, :func:`report_all`).

Examples
--------
>>> from rampgis.report import report_all, report_ramp  # doctest: +SKIP
>>> report_ramp("ramps.gpkg", "9qc7m8xnqf", "9qc7m8xnqf.pdf")  # doctest: +SKIP
>>> report_all("ramps.gpkg", "reports/")  # doctest: +SKIP
"""

from __future__ import annotations

import logging

from rampgis.report.build import ALL_PDF, INDEX_CSV, INDEX_FIELDS, report_all, report_ramp
from rampgis.report.data import (
    LOCATOR_RADIUS_M,
    Inventory,
    MeasureLine,
    Neighbour,
    RampRecord,
    open_inventory,
    read_ramp_figure,
)

__all__ = [
    "ALL_PDF",
    "INDEX_CSV",
    "INDEX_FIELDS",
    "LOCATOR_RADIUS_M",
    "Inventory",
    "MeasureLine",
    "Neighbour",
    "RampRecord",
    "open_inventory",
    "read_ramp_figure",
    "report_all",
    "report_ramp",
]

logging.getLogger(__name__).addHandler(logging.NullHandler())
