"""The Processing algorithms of the rampgis provider."""

from __future__ import annotations

__all__ = ["all_algorithms"]


def all_algorithms() -> list:
    """One new instance of every algorithm, in toolbox order."""
    from .assess import AssessAlgorithm
    from .plan import PlanVisitsAlgorithm
    from .report import OpenReportAlgorithm
    from .select import SelectRampsAlgorithm

    return [AssessAlgorithm(), SelectRampsAlgorithm(), PlanVisitsAlgorithm(),
            OpenReportAlgorithm()]
