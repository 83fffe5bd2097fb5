"""The plugin object: registers the Processing provider and a settings menu entry."""

from __future__ import annotations

from typing import Any

from qgis.core import QgsApplication

from .log import get_logger
from .provider import RampgisProvider

__all__ = ["RampgisPlugin"]

log = get_logger("rampgis_qgis.plugin")

_MENU = "&rampgis"


class RampgisPlugin:
    """What QGIS keeps while the plugin is loaded (see :func:`rampgis_qgis.classFactory`)."""

    def __init__(self, iface: Any) -> None:
        self.iface = iface
        self.provider: RampgisProvider | None = None
        self.actions: list = []

    def initProcessing(self) -> None:  # noqa: N802 (QGIS's name)
        """Register the provider (QGIS calls this itself, also in ``qgis_process``)."""
        if self.provider is None:
            provider = RampgisProvider()
            # the registry owns the provider from here on (and deletes it on failure)
            if QgsApplication.processingRegistry().addProvider(provider):
                self.provider = provider
                log.info("rampgis Processing provider registered")
            else:
                log.warning("a Processing provider 'rampgis' is registered already")

    def initGui(self) -> None:  # noqa: N802
        """The provider and the menu entry "Set the rampgis executable…"."""
        self.initProcessing()
        if self.iface is None:
            return
        from qgis.PyQt.QtWidgets import QAction

        for text, slot in (("Add a rampgis inventory…", self.add_inventory),
                           ("Set the rampgis executable…", self.choose_executable)):
            action = QAction(text, self.iface.mainWindow())
            action.triggered.connect(slot)
            self.iface.addPluginToMenu(_MENU, action)
            self.actions.append(action)

    def unload(self) -> None:
        """Remove the provider and the menu entries."""
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
        for action in self.actions:
            if self.iface is not None:
                self.iface.removePluginMenu(_MENU, action)
        self.actions = []

    def add_inventory(self) -> None:
        """Ask for a rampgis GeoPackage and add its layers, styled, in a group."""
        from qgis.PyQt.QtWidgets import QFileDialog, QMessageBox

        from .loading import load_inventory

        path, _ = QFileDialog.getOpenFileName(self.iface.mainWindow(), "rampgis inventory",
                                              "", "GeoPackage (*.gpkg)")
        if not path:
            return
        try:
            load_inventory(path)
        except (OSError, ValueError) as exc:
            QMessageBox.warning(self.iface.mainWindow(), "rampgis", f"{path}: {exc}")

    def choose_executable(self) -> None:
        """Ask for the executable's path and store it (empty: use PATH)."""
        from qgis.PyQt.QtWidgets import QFileDialog, QMessageBox

        from .logic.settings import (
            ExecutableNotFound,
            configured_executable,
            executable,
            set_executable,
        )

        path, _ = QFileDialog.getOpenFileName(
            self.iface.mainWindow(), "The rampgis executable (cancel: keep; empty: PATH)",
            configured_executable())
        if path:
            set_executable(path)
        try:
            QMessageBox.information(self.iface.mainWindow(), "rampgis",
                                    f"rampgis executable: {executable()}")
        except ExecutableNotFound as exc:
            QMessageBox.warning(self.iface.mainWindow(), "rampgis", str(exc))
