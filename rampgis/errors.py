"""Exceptions raised by rampgis.

Every exception derives from :class:`RampgisError`; each subclass also derives from
the built-in exception a caller would expect (``OSError`` for files, ``ValueError``
for bad values), so ``except OSError`` keeps working for code that does not know
rampgis.
"""

from __future__ import annotations

__all__ = [
    "RampgisError",
    "RampgisIOError",
    "LasReadError",
    "LasWriteError",
    "CRSError",
    "UnitError",
    "InputDataError",
    "NoRampLabelsError",
    "GeometryError",
    "RuleSetError",
    "WeightsError",
    "OutputError",
    "GeoPackageError",
    "RunMismatchError",
    "PlanError",
    "QueryError",
]


class RampgisError(Exception):
    """Root of every error raised by rampgis."""


class RampgisIOError(RampgisError, OSError):
    """A file could not be read or written."""


class LasReadError(RampgisIOError):
    """A LAS/LAZ/COPC file is missing, truncated, or not a point cloud."""


class LasWriteError(RampgisIOError):
    """A LAS/LAZ file could not be written."""


class OutputError(RampgisIOError):
    """An output folder or file cannot be created or written."""


class CRSError(RampgisError, ValueError):
    """A coordinate reference system is missing, unknown or unusable."""


class UnitError(RampgisError, ValueError):
    """A unit is unknown or a value is absurd for its unit."""


class InputDataError(RampgisError, ValueError):
    """Input values are unusable (NaNs, empty arrays, wrong shapes, ...)."""


class NoRampLabelsError(InputDataError):
    """A crop carries none of the ramp component codes 120-125."""


class GeometryError(RampgisError, ValueError):
    """The geometry of a ramp cannot be recovered from its points."""


class RuleSetError(RampgisError, ValueError):
    """A rule set is unknown or malformed."""


class WeightsError(RampgisError, ValueError):
    """A model weights file is missing, altered (hash mismatch) or of the wrong kind."""


class GeoPackageError(RampgisIOError):
    """A file is not a GeoPackage, is corrupt, or lacks a layer or field of the contract."""


class RunMismatchError(OutputError, ValueError):
    """An existing output was written by a run with other rules, weights or CRS."""


class PlanError(RampgisError, RuntimeError):
    """The routing solver found no field-visit plan that keeps every day's limits."""


class QueryError(RampgisError, ValueError):
    """A filter of an inventory query is malformed (unknown status or feature, bad bbox...)."""
