"""Loading an inventory: its layers, styled from layer_styles, grouped, with the form."""

from __future__ import annotations

import sqlite3


def test_inventory_loads_styled_in_a_group(data, project):
    from rampgis_qgis.loading import load_inventory

    layers = load_inventory(data.inventory, project)
    by_name = {layer.name(): layer for layer in layers}
    assert {"ramps", "corners", "measure_lines", "detections", "tiles"} <= set(by_name)
    con = sqlite3.connect(data.inventory)
    n_visits = con.execute("SELECT count(*) FROM field_visits").fetchone()[0]
    con.close()
    assert ("field_visits" in by_name) == (n_visits > 0)
    group = project.layerTreeRoot().findGroup(data.inventory.stem)
    assert group is not None
    assert [n.layer() for n in group.findLayers()] == layers
    ramps = by_name["ramps"]
    assert ramps.renderer().type() == "categorizedSymbol"
    assert ramps.renderer().classAttribute() == "status"
    assert {c.value() for c in ramps.renderer().categories()} >= {
        "compliant", "non_compliant", "review", "qc_failed"}
    assert by_name["measure_lines"].renderer().type() == "categorizedSymbol"


def test_ramps_form_shows_each_value_beside_its_limit(data, project):
    from rampgis_qgis.loading import load_inventory

    ramps = next(x for x in load_inventory(data.inventory, project) if x.name() == "ramps")
    fields = ramps.fields()
    alias = {f.name(): ramps.attributeDisplayName(i) for i, f in enumerate(fields)}
    assert alias["A1"] == "A1 running slope (%) ≤ 7.7"
    assert alias["C2"] == "C2 ramp width (in) ≥ 49.75"
    assert alias["M1"] == "M1 warning surface width (in) ≥ 47.75"
    assert alias["K_pass"].startswith("K passes")
    form = ramps.editFormConfig()
    tabs = {t.name(): t for t in form.tabs()}
    assert {"Ramp", "Measurements"} <= set(tabs)
    boxes = {c.name(): [f.name() for f in c.children()] for c in tabs["Measurements"].children()}
    assert boxes["A running slope (%) ≤ 7.7"][:3] == ["A1", "A2", "A3"]
    assert "A_pass" in boxes["A running slope (%) ≤ 7.7"]


def test_loading_again_replaces_the_group(data, project):
    from rampgis_qgis.loading import load_inventory

    load_inventory(data.inventory, project)
    load_inventory(data.inventory, project)
    root = project.layerTreeRoot()
    groups = [g for g in root.children() if g.name() == data.inventory.stem]
    assert len(groups) == 1
    assert len(project.mapLayersByName("ramps")) == 1


def test_not_a_geopackage_is_a_clear_error(tmp_path, project):
    import pytest
    from rampgis_qgis.loading import load_inventory

    bad = tmp_path / "bad.gpkg"
    bad.write_text("not sqlite")
    with pytest.raises(ValueError, match="not a GeoPackage"):
        load_inventory(bad, project)
    with pytest.raises(ValueError, match="no such file"):
        load_inventory(tmp_path / "missing.gpkg", project)
