"""QGIS styles of the contract layers, stored in the GeoPackage ``layer_styles`` table.

QGIS looks for a default style of each layer in ``layer_styles`` (the table it creates
itself with *Save as default*) and applies it when the layer is opened, so the file opens
styled. Each style is a QML document (the QGIS style format) with an equivalent SLD:

* ``ramps``: filled by ``status`` (compliant green, non_compliant red, review orange,
  qc_failed grey), labeled with ``failed_features``;
* ``measure_lines``: by ``pass`` (1 green, 0 red, NULL grey);
* ``corners``: small dark points labeled with their ``name``;
* ``detections``: blue dashed outline, no fill;
* ``tiles``: outline by ``status`` (done grey, failed red).
"""

from __future__ import annotations

import logging
import sqlite3
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from rampgis.errors import GeoPackageError
from rampgis.gis.sql import transaction

__all__ = [
    "STATUS_COLORS",
    "PASS_COLORS",
    "Category",
    "layer_qml",
    "layer_sld",
    "write_styles",
    "read_styles",
]

log = logging.getLogger(__name__)

#: RGB fill of each ramp status.
STATUS_COLORS: dict[str, tuple[int, int, int]] = {
    "compliant": (51, 160, 44),
    "non_compliant": (227, 26, 28),
    "review": (255, 127, 0),
    "qc_failed": (150, 150, 150),
}
#: RGB of a measurement line by its feature's pass flag (``None``: not judged).
PASS_COLORS: dict[int | None, tuple[int, int, int]] = {
    1: (51, 160, 44), 0: (227, 26, 28), None: (150, 150, 150),
}

_QGIS_VERSION = "3.28.0-Firenze"
_GEOM_TYPE = {"point": 0, "line": 1, "fill": 2}  # QML layerGeometryType


@dataclass(frozen=True)
class Category:
    """One class of a categorized renderer: the value, its legend label and color."""

    value: str | int | None
    label: str
    rgb: tuple[int, int, int]


def _rgba(rgb: tuple[int, int, int], alpha: int = 255) -> str:
    return f"{rgb[0]},{rgb[1]},{rgb[2]},{alpha}"


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def _options(props: dict[str, str]) -> str:
    items = "".join(f'<Option name={quoteattr(k)} type="QString" value={quoteattr(v)}/>'
                    for k, v in props.items())
    return f'<Option type="Map">{items}</Option>'


def _symbol_layer(kind: str, rgb, *, fill_alpha: int = 160, dashed: bool = False,
                  no_fill: bool = False, width: float = 0.6) -> str:
    if kind == "fill":
        cls = "SimpleFill"
        props = {"color": _rgba(rgb, fill_alpha), "style": "no" if no_fill else "solid",
                 "outline_color": _rgba(rgb if no_fill else (35, 35, 35)),
                 "outline_style": "dash" if dashed else "solid",
                 "outline_width": str(width), "outline_width_unit": "MM",
                 "joinstyle": "bevel"}
    elif kind == "line":
        cls = "SimpleLine"
        props = {"line_color": _rgba(rgb), "line_style": "dash" if dashed else "solid",
                 "line_width": str(width), "line_width_unit": "MM", "capstyle": "round",
                 "joinstyle": "round"}
    else:
        cls = "SimpleMarker"
        props = {"color": _rgba(rgb), "name": "circle", "size": "1.8", "size_unit": "MM",
                 "outline_color": "255,255,255,255", "outline_width": "0.2",
                 "outline_style": "solid"}
    return (f'<layer class="{cls}" enabled="1" locked="0" pass="0">'
            f"{_options(props)}</layer>")


def _symbol(name: str, kind: str, rgb, **kw) -> str:
    return (f'<symbol type="{kind}" name={quoteattr(name)} alpha="1" clip_to_extent="1" '
            f'force_rhr="0">{_symbol_layer(kind, rgb, **kw)}</symbol>')


def _renderer(kind: str, attr: str | None, cats: list[Category], **kw) -> str:
    if attr is None:
        return (f'<renderer-v2 type="singleSymbol" symbollevels="0" forceraster="0" '
                f'enableorderby="0"><symbols>{_symbol("0", kind, cats[0].rgb, **kw)}'
                f"</symbols></renderer-v2>")
    rows, syms = [], []
    for i, c in enumerate(cats):
        value = "" if c.value is None else str(c.value)
        rows.append(f'<category symbol="{i}" value={quoteattr(value)} '
                    f'label={quoteattr(c.label)} render="true"/>')
        syms.append(_symbol(str(i), kind, c.rgb, **kw))
    return (f'<renderer-v2 type="categorizedSymbol" attr={quoteattr(attr)} '
            f'symbollevels="0" forceraster="0" enableorderby="0">'
            f'<categories>{"".join(rows)}</categories><symbols>{"".join(syms)}</symbols>'
            f'<source-symbol>{_symbol("0", kind, (128, 128, 128), **kw)}</source-symbol>'
            f"</renderer-v2>")


def _labeling(field: str, kind: str) -> str:
    placement = {"fill": "1", "line": "2", "point": "0"}[kind]
    return (
        '<labeling type="simple"><settings calloutType="simple">'
        f'<text-style fieldName={quoteattr(field)} isExpression="0" fontSize="9" '
        'fontSizeUnit="Point" fontFamily="Sans Serif" fontWeight="75" '
        'textColor="40,40,40,255" textOpacity="1" multilineAlign="3">'
        '<text-buffer bufferDraw="1" bufferSize="1" bufferSizeUnits="MM" '
        'bufferColor="255,255,255,255" bufferOpacity="1"/></text-style>'
        '<text-format wrapChar="" autoWrapLength="0" plussign="0"/>'
        f'<placement placement="{placement}" dist="0" distUnits="MM" priority="5" '
        'overrunDistance="0"/>'
        '<rendering scaleVisibility="0" obstacle="1" drawLabels="1" fontLimitPixelSize="0" '
        'upsidedownLabels="0" limitNumLabels="0"/>'
        "</settings></labeling>"
    )


@dataclass(frozen=True)
class _Style:
    kind: str                       # "fill", "line" or "point"
    attr: str | None                # categorized by this field; single symbol when None
    categories: tuple[Category, ...]
    label: str | None = None        # field shown as a label
    dashed: bool = False
    no_fill: bool = False
    width: float = 0.6
    description: str = ""


_STYLES: dict[str, _Style] = {
    "ramps": _Style("fill", "status", tuple(
        Category(k, k.replace("_", " "), v) for k, v in STATUS_COLORS.items()),
        label="failed_features", width=0.3,
        description="Curb ramps by compliance status, labeled with the failed features"),
    "measure_lines": _Style("line", "pass", (
        Category(1, "pass", PASS_COLORS[1]), Category(0, "fail", PASS_COLORS[0]),
        Category(None, "not judged", PASS_COLORS[None])), width=0.5,
        description="CEM-5773ADE measurement lines by the pass flag of their feature"),
    "corners": _Style("point", None, (Category(None, "corner", (40, 40, 40)),),
                      label="name", description="Ramp corners P1-P6"),
    "detections": _Style("fill", None, (Category(None, "detection", (31, 120, 180)),),
                         dashed=True, no_fill=True, width=0.4,
                         description="Ramp detections (predicted boxes)"),
    "tiles": _Style("fill", "status", (
        Category("done", "done", (120, 120, 120)), Category("failed", "failed", (227, 26, 28))),
        no_fill=True, width=0.5, description="Processed tiles by status"),
}


def layer_qml(layer: str) -> str:
    """The QML style document of *layer* (one of the styled contract layers)."""
    s = _STYLES[layer]
    kw = {"dashed": s.dashed, "no_fill": s.no_fill, "width": s.width}
    labels = _labeling(s.label, s.kind) if s.label else ""
    return (
        "<!DOCTYPE qgis PUBLIC 'http://mrcc.com/qgis.dtd' 'SYSTEM'>\n"
        f'<qgis version="{_QGIS_VERSION}" styleCategories="Symbology|Labeling" '
        f'labelsEnabled="{1 if s.label else 0}">'
        f"{_renderer(s.kind, s.attr, list(s.categories), **kw)}{labels}"
        f"<layerGeometryType>{_GEOM_TYPE[s.kind]}</layerGeometryType></qgis>\n"
    )


def _sld_symbolizer(s: _Style, rgb) -> str:
    color = _hex(rgb)
    dash = '<se:SvgParameter name="stroke-dasharray">4 2</se:SvgParameter>' if s.dashed else ""
    edge = color if s.no_fill or s.kind == "line" else "#232323"
    stroke = (f'<se:Stroke><se:SvgParameter name="stroke">{edge}'
              f'</se:SvgParameter><se:SvgParameter name="stroke-width">{s.width * 3.78:.2f}'
              f"</se:SvgParameter>{dash}</se:Stroke>")
    fill = ("" if s.no_fill else
            f'<se:Fill><se:SvgParameter name="fill">{color}</se:SvgParameter>'
            '<se:SvgParameter name="fill-opacity">0.63</se:SvgParameter></se:Fill>')
    if s.kind == "fill":
        return f"<se:PolygonSymbolizer>{fill}{stroke}</se:PolygonSymbolizer>"
    if s.kind == "line":
        return f"<se:LineSymbolizer>{stroke}</se:LineSymbolizer>"
    return ('<se:PointSymbolizer><se:Graphic><se:Mark><se:WellKnownName>circle'
            f'</se:WellKnownName><se:Fill><se:SvgParameter name="fill">{color}'
            '</se:SvgParameter></se:Fill></se:Mark><se:Size>7</se:Size></se:Graphic>'
            "</se:PointSymbolizer>")


def layer_sld(layer: str) -> str:
    """The OGC SLD 1.1 equivalent of :func:`layer_qml` (symbology only)."""
    s = _STYLES[layer]
    rules = []
    for c in s.categories:
        if s.attr is None:
            flt = ""
        elif c.value is None:
            flt = (f"<ogc:Filter><ogc:PropertyIsNull><ogc:PropertyName>{escape(s.attr)}"
                   "</ogc:PropertyName></ogc:PropertyIsNull></ogc:Filter>")
        else:
            flt = (f"<ogc:Filter><ogc:PropertyIsEqualTo><ogc:PropertyName>{escape(s.attr)}"
                   f"</ogc:PropertyName><ogc:Literal>{escape(str(c.value))}</ogc:Literal>"
                   "</ogc:PropertyIsEqualTo></ogc:Filter>")
        rules.append(f"<se:Rule><se:Name>{escape(c.label)}</se:Name>{flt}"
                     f"{_sld_symbolizer(s, c.rgb)}</se:Rule>")
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<StyledLayerDescriptor xmlns="http://www.opengis.net/sld" '
        'xmlns:se="http://www.opengis.net/se" xmlns:ogc="http://www.opengis.net/ogc" '
        'xmlns:xlink="http://www.w3.org/1999/xlink" '
        'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" version="1.1.0">'
        f"<NamedLayer><se:Name>{escape(layer)}</se:Name><UserStyle>"
        f"<se:Name>{escape(layer)}</se:Name><se:FeatureTypeStyle>{''.join(rules)}"
        "</se:FeatureTypeStyle></UserStyle></NamedLayer></StyledLayerDescriptor>\n"
    )


_DDL = """CREATE TABLE IF NOT EXISTS layer_styles (
    id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,
    f_table_catalog TEXT(256), f_table_schema TEXT(256), f_table_name TEXT(256),
    f_geometry_column TEXT(256), styleName TEXT(30), styleQML TEXT, styleSLD TEXT,
    useAsDefault BOOLEAN, description TEXT, owner TEXT(30), ui TEXT(30),
    update_time DATETIME DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now')))"""


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


def write_styles(path: str | Path, layers: tuple[str, ...] | None = None,
                 geometry_column: str = "geom") -> None:
    """Write the default QGIS style of each styled layer into ``layer_styles``.

    The table is created as QGIS creates it (and registered in ``gpkg_contents`` as an
    attributes table); earlier default styles of the same layers are replaced.

    Parameters
    ----------
    path : str or Path
        An existing GeoPackage holding the layers.
    layers : tuple of str, optional
        Default: every styled layer (``ramps``, ``measure_lines``, ``corners``,
        ``detections``, ``tiles``).
    geometry_column : str
    """
    names = tuple(layers or _STYLES)
    try:
        con = sqlite3.connect(path, isolation_level=None)
    except sqlite3.Error as exc:
        raise GeoPackageError(f"{path}: cannot open as a GeoPackage: {exc}") from exc
    with transaction(con, path, "write the layer styles"):
        con.execute(_DDL)
        con.execute(
            "INSERT OR IGNORE INTO gpkg_contents (table_name, data_type, identifier, "
            "description, last_change) VALUES ('layer_styles', 'attributes', "
            "'layer_styles', 'QGIS layer styles', ?)", (_now(),))
        for name in names:
            s = _STYLES[name]
            con.execute("DELETE FROM layer_styles WHERE f_table_name = ? AND "
                        "f_geometry_column = ? AND styleName = ?",
                        (name, geometry_column, name))
            con.execute(
                "INSERT INTO layer_styles (f_table_catalog, f_table_schema, f_table_name, "
                "f_geometry_column, styleName, styleQML, styleSLD, useAsDefault, "
                "description, owner, ui, update_time) "
                "VALUES ('', '', ?, ?, ?, ?, ?, 1, ?, '', NULL, ?)",
                (name, geometry_column, name, layer_qml(name), layer_sld(name),
                 s.description, _now()))


def read_styles(path: str | Path) -> dict[str, str]:
    """The default QML style of each layer in *path* (``{}`` without ``layer_styles``)."""
    try:
        con = sqlite3.connect(f"file:{Path(path)}?mode=ro", uri=True)
        try:
            if con.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND "
                           "name = 'layer_styles'").fetchone() is None:
                return {}
            rows = con.execute("SELECT f_table_name, styleQML FROM layer_styles WHERE "
                               "useAsDefault ORDER BY id").fetchall()
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise GeoPackageError(f"{path}: cannot read the layer styles: {exc}") from exc
    return dict(rows)
