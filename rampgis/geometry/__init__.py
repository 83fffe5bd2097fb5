"""Geometry of a labelled ramp: refined components, planes, separators, corners, QC.

The paper's Algorithm 1 (OCSVM coresets, plane reassignment, half-space and quadrant
checks, local-normal consistency, isolation forest and DBSCAN), Score-Based Line
Fitting for the separators, orientation-independent corners P1-P6 and quality control.

>>> from rampgis.geometry import GeometryParams
>>> GeometryParams().cos_crit
0.999
"""

from rampgis.geometry.analyze import RampGeometry, analyze_ramp, geometry_from_points, requalify
from rampgis.geometry.lines import Line2D
from rampgis.geometry.params import GeometryParams
from rampgis.geometry.planes import Plane, fit_plane, fit_plane_robust
from rampgis.geometry.qc import CornerAngleStats, QCResult
from rampgis.geometry.sblf import SBLFResult, sblf, sblf_bruteforce, separator_line

__all__ = [
    "GeometryParams",
    "Plane",
    "Line2D",
    "QCResult",
    "CornerAngleStats",
    "RampGeometry",
    "analyze_ramp",
    "geometry_from_points",
    "requalify",
    "fit_plane",
    "fit_plane_robust",
    "SBLFResult",
    "sblf",
    "sblf_bruteforce",
    "separator_line",
]
