"""A self-contained offline web map of an inventory (``rampgis map``).

One HTML file holds Leaflet (vendored, inlined), the map script and the data: ramp
outlines coloured by status (the QGIS style's colours), a popup per ramp with its
values beside the rule set's limits, pass / fail per feature, standard errors and its
top-down figure; a legend; filters by status and by failed feature; the tile footprints
and a scale bar; field-visit routes by day; links to the ramps' PDF reports. It opens
from a USB stick without a network; an OpenStreetMap base map is optional.

Modules: :mod:`~rampgis.webmap.data` (GeoPackage -> JSON-ready data),
:mod:`~rampgis.webmap.html` (the page) and :mod:`~rampgis.webmap.build`
(:func:`build_map`).
"""

from __future__ import annotations

from rampgis.webmap.build import BASEMAPS, build_map
from rampgis.webmap.data import MapData, map_data
from rampgis.webmap.html import LEAFLET_VERSION, embed_json, render_page

__all__ = ["BASEMAPS", "LEAFLET_VERSION", "MapData", "build_map", "embed_json", "map_data",
           "render_page"]
