"""The plugin's logger: Python ``logging`` forwarded to QGIS's message log (tab "rampgis")."""

from __future__ import annotations

import logging

__all__ = ["TAG", "get_logger", "QgsMessageLogHandler"]

#: Tab of the QGIS log messages panel.
TAG = "rampgis"


class QgsMessageLogHandler(logging.Handler):
    """Writes records to ``QgsMessageLog`` with the matching message level."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from qgis.core import Qgis, QgsMessageLog

            if record.levelno >= logging.ERROR:
                level = Qgis.Critical
            elif record.levelno >= logging.WARNING:
                level = Qgis.Warning
            else:
                level = Qgis.Info
            QgsMessageLog.logMessage(self.format(record), TAG, level)
        except Exception:  # logging must never raise
            self.handleError(record)


def get_logger(name: str = "rampgis_qgis") -> logging.Logger:
    """A logger under ``rampgis_qgis`` whose records reach the QGIS message log."""
    root = logging.getLogger("rampgis_qgis")
    if not any(isinstance(h, QgsMessageLogHandler) for h in root.handlers):
        h = QgsMessageLogHandler()
        h.setFormatter(logging.Formatter("%(message)s"))
        root.addHandler(h)
        root.setLevel(logging.INFO)
        root.propagate = False
    return logging.getLogger(name) if name.startswith("rampgis_qgis") else root.getChild(name)
