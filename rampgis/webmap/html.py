"""The page: one HTML file with Leaflet, the map script, its style and the data inline.

The template (``static/template.html``) holds ``@@NAME@@`` placeholders filled with
plain string replacement (no format braces to escape in CSS or JS). Data goes in as
``<script type="application/json">`` blocks, which the browser never executes: the map
script parses the ramps at load and the figures only when a popup first needs one. Every
``<``, ``>`` and ``&`` inside the JSON is written as a ``\\u003c``-style escape, so no
value (a ramp id, a QC reason) can close the script element or open a comment.

Leaflet's CSS refers to a few images (the layers-control toggle, the default marker);
they are inlined as ``data:`` URIs so the page fetches nothing.

Examples
--------
>>> embed_json({"a": "</script><b>"})
'{"a":"\\\\u003c/script\\\\u003e\\\\u003cb\\\\u003e"}'
"""

from __future__ import annotations

import base64
import html
import json
import logging
import re
from importlib import resources

__all__ = ["LEAFLET_VERSION", "OSM_TILES", "OSM_ATTRIBUTION", "embed_json", "leaflet_css",
           "leaflet_js", "asset", "render_page"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: The vendored Leaflet release (``rampgis/webmap/vendor``).
LEAFLET_VERSION = "1.9.4"

#: The optional online base map (``--basemap osm``).
OSM_TILES = "https://tile.openstreetmap.org/{z}/{x}/{y}.png"
OSM_ATTRIBUTION = ('&copy; <a href="https://www.openstreetmap.org/copyright">'
                   "OpenStreetMap</a> contributors")

_JSON_ESCAPES = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026",
                 "\u2028": "\\u2028", "\u2029": "\\u2029"}
_JSON_RE = re.compile("[<>&\u2028\u2029]")


def embed_json(obj) -> str:
    """*obj* as compact JSON that is safe inside an HTML ``<script>`` element.

    ``NaN`` and infinities are refused (they are not JSON); write ``None`` instead.
    """
    text = json.dumps(obj, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return _JSON_RE.sub(lambda m: _JSON_ESCAPES[m.group(0)], text)


def asset(rel: str) -> str:
    """Text of a package file of :mod:`rampgis.webmap` (``"static/map.js"`` ...)."""
    return resources.files("rampgis.webmap").joinpath(rel).read_text(encoding="utf-8")


def _asset_bytes(rel: str) -> bytes:
    return resources.files("rampgis.webmap").joinpath(rel).read_bytes()


def leaflet_js() -> str:
    """The vendored ``leaflet.js``."""
    return asset("vendor/leaflet.js")


def leaflet_css() -> str:
    """The vendored ``leaflet.css`` with its image references as ``data:`` URIs."""
    css = asset("vendor/leaflet.css")

    def inline(m: re.Match) -> str:
        name = m.group(1)
        data = base64.b64encode(_asset_bytes(f"vendor/{name}")).decode("ascii")
        return f"url(data:image/png;base64,{data})"

    return re.sub(r"url\(images/([\w.-]+\.png)\)", inline, css)


def _safe_inline(text: str, tag: str) -> str:
    """*text* made safe inside ``<tag>``: a literal ``</tag`` would end it early."""
    return re.sub(f"</({tag})", r"<\\/\1", text, flags=re.IGNORECASE)


def render_page(data: dict, figures: dict, *, basemap: str = "none",
                title: str | None = None) -> str:
    """The whole HTML page for *data* and *figures* (from :func:`~rampgis.webmap.data.map_data`).

    Parameters
    ----------
    data, figures : dict
    basemap : {"none", "osm"}
        ``"osm"`` adds OpenStreetMap tiles (fetched online when the page is opened);
        ``"none"`` draws the tile footprints on a plain background.
    title : str, optional
        Page title (default: from the inventory's file name).
    """
    if basemap not in ("none", "osm"):
        raise ValueError(f"basemap must be 'none' or 'osm', got {basemap!r}")
    config: dict = {"basemap": basemap, "leaflet": LEAFLET_VERSION}
    if basemap == "osm":  # the only URL the page may fetch, and only when asked
        config["osm"] = {"url": OSM_TILES, "attribution": OSM_ATTRIBUTION}
    page_title = title or f"rampgis map: {data.get('meta', {}).get('title', 'ramps')}"
    parts = {
        "TITLE": html.escape(page_title),
        "LEAFLET_CSS": _safe_inline(leaflet_css(), "style"),
        "MAP_CSS": _safe_inline(asset("static/map.css"), "style"),
        "LEAFLET_JS": _safe_inline(leaflet_js(), "script"),
        "MAP_JS": _safe_inline(asset("static/map.js"), "script"),
        "DATA_JSON": embed_json(data),
        "FIGURES_JSON": embed_json(figures),
        "CONFIG_JSON": embed_json(config),
    }
    page = asset("static/template.html")
    # One pass over the template, so a placeholder-like text inside a filled part
    # (data, Leaflet) is never replaced again.
    return re.sub(r"@@([A-Z_]+)@@", lambda m: parts[m.group(1)], page)
