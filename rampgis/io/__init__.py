"""Point-cloud input and output: LAS/LAZ/COPC files as :class:`PointTile`."""

from rampgis.io.crs import CRSUnits, crs_units, parse_crs
from rampgis.io.las import file_crs, iter_chunks, read_boxes, read_tile, write_tile
from rampgis.io.tile import PointTile

__all__ = [
    "PointTile",
    "read_tile",
    "read_boxes",
    "file_crs",
    "iter_chunks",
    "write_tile",
    "parse_crs",
    "crs_units",
    "CRSUnits",
]
