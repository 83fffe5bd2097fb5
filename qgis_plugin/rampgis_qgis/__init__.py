"""rampgis for QGIS: Processing algorithms around the ``rampgis`` command-line tool.

QGIS calls :func:`classFactory` with its interface object when the plugin loads; nothing
here touches ``iface`` (or any widget) at import time.
"""

from __future__ import annotations

from typing import Any

__all__ = ["classFactory"]


def classFactory(iface: Any):  # noqa: N802 (QGIS's name)
    """The plugin object QGIS keeps while the plugin is loaded.

    Parameters
    ----------
    iface : qgis.gui.QgisInterface
        QGIS's interface (a stub in tests).
    """
    from .plugin import RampgisPlugin

    return RampgisPlugin(iface)
