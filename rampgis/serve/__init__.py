"""The inventory served as OGC API – Features (through pygeoapi) with the web map at ``/``.

* :mod:`~rampgis.serve.provider`: a read-only pygeoapi feature provider over one layer
  of an inventory GeoPackage (the ``ramps`` layer's bbox filter is
  :func:`rampgis.gis.query.select_ramps`'s, so the API and ``rampgis query`` agree);
* :mod:`~rampgis.serve.config`: the pygeoapi configuration generated for a file;
* :mod:`~rampgis.serve.app`: the WSGI application and :func:`~rampgis.serve.app.serve`.

pygeoapi is imported only when a server is built, so importing this package is light.
"""

from __future__ import annotations

__all__ = ["provider", "config", "app"]
