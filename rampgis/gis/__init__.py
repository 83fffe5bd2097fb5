"""The run's inventory GeoPackage: contract layers, writer, styles, metadata, reader.

Modules: :mod:`~rampgis.gis.schema` (what a run hands over, layer and field names),
:mod:`~rampgis.gis.rows` (a tile's rows per layer), :mod:`~rampgis.gis.write`
(:class:`~rampgis.gis.write.InventoryWriter`, exactly-once tile commits),
:mod:`~rampgis.gis.styles` (QGIS styles), :mod:`~rampgis.gis.metadata` (the run's
metadata) and :mod:`~rampgis.gis.read` (reading and validating a file).

The main names are importable from here; the modules load on first use, so importing
:mod:`rampgis.gis.schema` alone stays light.
"""

from __future__ import annotations

import importlib

__all__ = ["RampRow", "TileResult", "InventoryWriter", "read_ramps", "read_layer",
           "validate", "read_run_meta"]

_WHERE = {
    "RampRow": "schema", "TileResult": "schema", "InventoryWriter": "write",
    "read_ramps": "read", "read_layer": "read", "validate": "read",
    "read_run_meta": "metadata",
}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
