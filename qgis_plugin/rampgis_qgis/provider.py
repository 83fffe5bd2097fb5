"""The Processing provider ``rampgis``: its algorithms in the toolbox, batches and models."""

from __future__ import annotations

import configparser
from functools import lru_cache
from pathlib import Path

from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

__all__ = ["PROVIDER_ID", "RampgisProvider", "plugin_version"]

PROVIDER_ID = "rampgis"
_HERE = Path(__file__).resolve().parent


@lru_cache(maxsize=1)
def plugin_version() -> str:
    """The plugin's version, from ``metadata.txt`` (its only source)."""
    cp = configparser.ConfigParser(interpolation=None)
    cp.read(_HERE / "metadata.txt", encoding="utf-8")
    return cp.get("general", "version", fallback="0")


class RampgisProvider(QgsProcessingProvider):
    """Assess, select, plan and report: the rampgis algorithms."""

    def id(self) -> str:  # noqa: D102
        return PROVIDER_ID

    def name(self) -> str:  # noqa: D102
        return "rampgis"

    def longName(self) -> str:  # noqa: D102, N802
        return f"rampgis curb ramps {plugin_version()}"

    def icon(self) -> QIcon:  # noqa: D102
        return QIcon(str(_HERE / "icon.svg"))

    def svgIconPath(self) -> str:  # noqa: D102, N802
        return str(_HERE / "icon.svg")

    def versionInfo(self) -> str:  # noqa: D102, N802
        return plugin_version()

    def loadAlgorithms(self) -> None:  # noqa: D102, N802
        from .algorithms import all_algorithms

        for alg in all_algorithms():
            self.addAlgorithm(alg)
