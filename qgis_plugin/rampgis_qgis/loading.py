"""Loading a rampgis GeoPackage into a project: its layers, styled, in a group of its own.

QGIS applies the default style that rampgis stores in the GeoPackage's ``layer_styles``
table when a layer is opened through OGR. The ``ramps`` layer also gets field aliases and
a drag-and-drop attribute form that show each value beside its limit under the run's
rule set (``rules`` field). No widget is created here; call it from the main thread.
"""

from __future__ import annotations

import os
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path

from .log import get_logger
from .logic.limits import MEASURE_FIELD, feature_title, field_alias, limits

__all__ = ["INVENTORY_LAYERS", "PLAN_LAYERS", "ALWAYS_LOAD", "gpkg_layers", "open_layer",
           "apply_ramps_form", "load_gpkg", "load_inventory"]

log = get_logger("rampgis_qgis.loading")

#: Layers of an inventory in the layer tree's order, top first (points and lines above
#: the outlines they belong to).
INVENTORY_LAYERS: tuple[str, ...] = ("field_visits", "field_routes", "corners",
                                     "measure_lines", "ramps", "detections", "tiles")
#: Layers written by ``rampgis plan``.
PLAN_LAYERS: tuple[str, ...] = ("field_visits", "field_routes")
#: Layers added even when empty (the others only when they hold a feature).
ALWAYS_LOAD: frozenset[str] = frozenset({"ramps", "corners", "measure_lines", "detections",
                                         "tiles"})

_RAMP_FIELDS = ("ramp_id", "status", "failed_features", "qc_pass", "qc_reasons", "rules",
                "source", "detection_score", "density_pts_m2", "lon", "lat",
                "rampgis_version", "processed_at")


def gpkg_layers(path: str | os.PathLike) -> dict[str, int]:
    """Feature tables of the GeoPackage at *path* with their row counts (sqlite3 only).

    Raises
    ------
    ValueError
        *path* is missing or not a GeoPackage.
    """
    p = Path(path).resolve()
    if not p.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        con = sqlite3.connect(p.as_uri() + "?mode=ro", uri=True)
        try:
            names = [r[0] for r in con.execute(
                "SELECT table_name FROM gpkg_contents WHERE data_type = 'features'")]
            out = {}
            for n in names:
                q = '"' + n.replace('"', '""') + '"'
                out[n] = int(con.execute(f"SELECT count(*) FROM {q}").fetchone()[0])
            return out
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise ValueError(f"{path} is not a GeoPackage ({exc})") from None


def open_layer(path: str | os.PathLike, name: str):
    """The layer *name* of the GeoPackage at *path*, with its default (stored) style."""
    from qgis.core import QgsVectorLayer

    layer = QgsVectorLayer(f"{os.fspath(path)}|layername={name}", name, "ogr")
    if not layer.isValid():
        raise ValueError(f"{path}: cannot open layer {name!r}")
    return layer


def _rules_of(layer) -> str | None:
    idx = layer.fields().indexOf("rules")
    if idx < 0:
        return None
    for feat in layer.getFeatures():
        value = feat[idx]
        if value not in (None, "") and str(value) != "NULL":
            return str(value)
    return None


def apply_ramps_form(layer, rules: str | None = None) -> None:
    """Aliases ("A1 running slope (%) ≤ 7.7") and a tabbed form on a ``ramps`` layer.

    *rules* defaults to the layer's own ``rules`` field (the run's rule set).
    """
    from qgis.core import QgsAttributeEditorContainer, QgsAttributeEditorField, QgsEditFormConfig

    rules = rules if rules is not None else _rules_of(layer)
    fields = layer.fields()
    names = [f.name() for f in fields]
    for i, name in enumerate(names):
        alias = field_alias(name, rules)
        if alias is not None:
            layer.setFieldAlias(i, alias)

    form = layer.editFormConfig()
    form.setLayout(QgsEditFormConfig.TabLayout)
    form.clearTabs()

    def add_field(container, name: str) -> None:
        container.addChildElement(QgsAttributeEditorField(name, names.index(name), container))

    ramp_tab = QgsAttributeEditorContainer("Ramp", None)
    ramp_tab.setIsGroupBox(False)
    for name in _RAMP_FIELDS:
        if name in names:
            add_field(ramp_tab, name)
    form.addTab(ramp_tab)

    meas_tab = QgsAttributeEditorContainer("Measurements", None)
    meas_tab.setIsGroupBox(False)
    meas_tab.setColumnCount(2)
    for letter in limits()["feature_names"]:
        values = [n for n in names if (m := MEASURE_FIELD.match(n)) and m["letter"] == letter
                  and not m["se"]]
        if not values:
            continue
        box = QgsAttributeEditorContainer(feature_title(letter, rules), meas_tab)
        box.setIsGroupBox(True)
        box.setColumnCount(1)
        for n in values:
            add_field(box, n)
        for n in values:
            if f"{n}_se" in names:
                add_field(box, f"{n}_se")
        if f"{letter}_pass" in names:
            add_field(box, f"{letter}_pass")
        meas_tab.addChildElement(box)
    form.addTab(meas_tab)

    other = [n for n in names if n not in _RAMP_FIELDS and not MEASURE_FIELD.match(n)
             and not n.endswith("_pass") and n != "fid"]
    if other:
        rest = QgsAttributeEditorContainer("Other", None)
        rest.setIsGroupBox(False)
        for n in other:
            add_field(rest, n)
        form.addTab(rest)
    layer.setEditFormConfig(form)


def _group(project, name: str, replace: bool):
    root = project.layerTreeRoot()
    old = root.findGroup(name)
    if old is not None and replace:
        for child in old.findLayers():
            project.removeMapLayer(child.layerId())
        root.removeChildNode(old)
        old = None
    return old if old is not None else root.insertGroup(0, name)


def load_gpkg(path: str | os.PathLike, project=None, *, layers: Sequence[str] = INVENTORY_LAYERS,
              always: Iterable[str] = ALWAYS_LOAD, group_name: str | None = None,
              replace: bool = True) -> list:
    """Add the layers *layers* of the GeoPackage at *path* to *project*, in a group.

    A layer that is missing from the file is skipped; one that is empty is skipped unless
    it is in *always*. The group is named after the file (its stem) unless *group_name*
    is given; with *replace* an existing group of that name is replaced.

    Returns
    -------
    list of QgsVectorLayer
        The layers added, in the tree's order (top first).
    """
    from qgis.core import QgsProject

    project = project if project is not None else QgsProject.instance()
    present = gpkg_layers(path)
    always = set(always)
    chosen = [n for n in layers if n in present and (present[n] > 0 or n in always)]
    group = _group(project, group_name or Path(path).stem, replace)
    added = []
    for name in chosen:
        layer = open_layer(path, name)
        if name == "ramps":
            apply_ramps_form(layer)
        project.addMapLayer(layer, False)
        group.addLayer(layer)
        added.append(layer)
    log.info("loaded %s: %s", path, ", ".join(n for n in chosen) or "no layer")
    return added


def load_inventory(path: str | os.PathLike, project=None, **kw) -> list:
    """:func:`load_gpkg` with the inventory's layers (``ramps`` ... ``tiles``, plans)."""
    return load_gpkg(path, project, **kw)
