"""The whole job over many tiles: find, crop, label, measure and judge, into one GeoPackage.

:func:`assess` is what ``rampgis assess`` runs. Modules: :mod:`~rampgis.pipeline.tiles`
(finding the inputs, the tile index from the headers, ownership), :mod:`~rampgis.pipeline.labels`
(ramps from a classification holding the component codes), :mod:`~rampgis.pipeline.tasks`
(the per-tile task) and :mod:`~rampgis.pipeline.run` (process pool or Dask, the writer loop).
"""

from rampgis.pipeline.run import RunSummary, assess
from rampgis.pipeline.tasks import RunOptions, process_tile
from rampgis.pipeline.tiles import TileIndex, TileInfo, build_tile_index, discover_tiles

__all__ = [
    "RunOptions",
    "RunSummary",
    "TileIndex",
    "TileInfo",
    "assess",
    "build_tile_index",
    "discover_tiles",
    "process_tile",
]
