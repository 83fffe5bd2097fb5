"""Form CEM-5773ADE measurements of a ramp from its points and six corners.

>>> from rampgis.measure import MeasureParams, measure_ramp
>>> MeasureParams().n_nearest
600
"""

from rampgis.measure.lines import LineFit, NotMeasurable, RefLine, refine_line
from rampgis.measure.measurements import measure_ramp
from rampgis.measure.params import MeasureParams
from rampgis.measure.result import Measurements, unit_of

__all__ = [
    "MeasureParams",
    "Measurements",
    "measure_ramp",
    "unit_of",
    "RefLine",
    "LineFit",
    "refine_line",
    "NotMeasurable",
]
