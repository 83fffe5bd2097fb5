"""The pygeoapi configuration of one inventory: a collection per spatial layer.

:func:`pygeoapi_config` builds the configuration as a dict (validated against
pygeoapi's own schema by :func:`write_config`); every collection uses
:class:`rampgis.serve.provider.InventoryProvider` on the GeoPackage. Nothing is
editable: OGC API – Features transactions stay off.
"""

from __future__ import annotations

import logging
from pathlib import Path

__all__ = ["SERVED_LAYERS", "LAYER_TITLES", "pygeoapi_config", "write_config"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Layers served, in order (those missing or empty in a file are left out, but
#: ``ramps`` always is served).
SERVED_LAYERS: tuple[str, ...] = ("ramps", "corners", "measure_lines", "detections", "tiles",
                                  "field_visits")

#: Title and description of each collection.
LAYER_TITLES: dict[str, tuple[str, str]] = {
    "ramps": ("Curb ramps", "Measured curb ramps: outline, status, CEM-5773ADE values A1-N2 "
              "(percent, inches), standard errors, pass/fail per feature, QC"),
    "corners": ("Ramp corners", "Corners P1-P6 of each ramp (3-D points)"),
    "measure_lines": ("Measurement lines", "The line each value was measured along, with "
                      "its value, unit and pass/fail"),
    "detections": ("Detections", "Boxes the detector found, with their scores"),
    "tiles": ("Tiles", "Footprints of the point-cloud tiles processed, done or failed"),
    "field_visits": ("Field visits", "Planned visits: day, order, features to check"),
}

_PROVIDER = "rampgis.serve.provider.InventoryProvider"


def _bbox_lonlat(path: Path, layer: str) -> list[float] | None:
    import pyogrio
    import pyproj

    info = pyogrio.read_info(path, layer=layer, force_total_bounds=True)
    if not info["features"] or info["total_bounds"] is None or info["crs"] is None:
        return None
    b = info["total_bounds"]
    tr = pyproj.Transformer.from_crs(info["crs"], "EPSG:4326", always_xy=True)
    x0, y0, x1, y1 = tr.transform_bounds(*b, densify_pts=21)
    return [round(float(v), 7) for v in (x0, y0, x1, y1)]


def pygeoapi_config(gpkg: str | Path, *, host: str = "127.0.0.1", port: int = 5000,
                    url: str | None = None, page_size: int = 100,
                    max_page_size: int = 10000) -> dict:
    """The pygeoapi configuration serving the inventory *gpkg*.

    Parameters
    ----------
    gpkg : str or Path
        A rampgis inventory (checked with :func:`rampgis.gis.read.validate`).
    host, port : str, int
        Where the server binds.
    url : str, optional
        The URL clients use (default ``http://HOST:PORT``).
    page_size, max_page_size : int
        Default and largest ``limit`` of an items request.
    """
    import pyogrio

    from rampgis import __version__
    from rampgis.gis.read import validate

    path = Path(gpkg).resolve()
    validate(path, layers=("ramps",))
    present = {str(n) for n, _ in pyogrio.list_layers(path)}
    everywhere = _bbox_lonlat(path, "ramps") or [-180.0, -90.0, 180.0, 90.0]
    resources = {}
    for layer in SERVED_LAYERS:
        if layer not in present:
            continue
        n = int(pyogrio.read_info(path, layer=layer)["features"])
        if n == 0 and layer != "ramps":
            continue
        title, description = LAYER_TITLES[layer]
        resources[layer] = {
            "type": "collection",
            "title": title,
            "description": description,
            "keywords": ["curb ramps", "ADA", "CEM-5773ADE", "rampgis"],
            "links": [],
            "extents": {"spatial": {"bbox": _bbox_lonlat(path, layer) or everywhere,
                                    "crs": "http://www.opengis.net/def/crs/OGC/1.3/CRS84"}},
            "providers": [{"type": "feature", "name": _PROVIDER, "data": str(path),
                           "table": layer}],
        }
    base = url or f"http://{host}:{port}"
    return {
        "server": {
            "bind": {"host": host, "port": int(port)},
            "url": base,
            "mimetype": "application/json; charset=UTF-8",
            "encoding": "utf-8",
            "language": "en-US",
            "cors": False,
            "pretty_print": False,
            "admin": False,
            "limits": {"default_items": int(page_size), "max_items": int(max_page_size),
                       "on_exceed": "throttle"},
            "map": {"url": "https://tile.openstreetmap.org/{z}/{x}/{y}.png",
                    "attribution": "OpenStreetMap contributors"},
        },
        "logging": {"level": "ERROR"},
        "metadata": {
            "identification": {
                "title": f"rampgis inventory {path.name}",
                "description": "Curb ramps measured from mobile-LiDAR scans by rampgis "
                               f"{__version__}, judged against the rule set of the run",
                "keywords": ["curb ramps", "ADA", "accessibility", "LiDAR"],
                "url": base,
                "terms_of_service": "read-only; the data owner's terms apply",
            },
            "license": {"name": "as licensed by the data owner",
                        "url": "https://opendefinition.org/licenses/"},
            "provider": {"name": "rampgis", "url": base},
            "contact": {"name": "rampgis"},
        },
        "resources": resources,
    }


def write_config(config: dict, folder: str | Path) -> tuple[Path, Path]:
    """Write *config* and its OpenAPI document into *folder*; both paths.

    Raises
    ------
    OutputError
        If the folder cannot be written.
    RampgisError
        If pygeoapi rejects the configuration.
    """
    import yaml
    from pygeoapi.config import validate_config
    from pygeoapi.openapi import generate_openapi_document

    from rampgis.errors import OutputError, RampgisError

    folder = Path(folder)
    try:
        validate_config(config)
    except Exception as exc:  # jsonschema's ValidationError
        raise RampgisError(f"pygeoapi rejects the generated configuration: {exc}") from exc
    cfg = folder / "pygeoapi-config.yml"
    oas = folder / "pygeoapi-openapi.yml"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        cfg.write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
        oas.write_text(generate_openapi_document(cfg, "yaml"), encoding="utf-8")
    except OSError as exc:
        raise OutputError(f"{folder}: cannot write the server configuration: {exc}") from exc
    return cfg, oas
