"""The algorithms work as children of a graphical model (and so in batches of it)."""

from __future__ import annotations

import csv
import json

from conftest import HERE, run_lib


def test_select_ramps_inside_a_model(data, provider, project, tmp_path):
    import processing
    from qgis.core import (
        QgsProcessingModelAlgorithm,
        QgsProcessingModelChildAlgorithm,
        QgsProcessingModelChildParameterSource,
        QgsProcessingModelOutput,
        QgsProcessingModelParameter,
        QgsProcessingParameterVectorLayer,
        QgsVectorLayer,
    )

    model = QgsProcessingModelAlgorithm("non compliant on A", "rampgis tests")
    model.addModelParameter(QgsProcessingParameterVectorLayer("ramps", "ramps"),
                            QgsProcessingModelParameter("ramps"))
    child = QgsProcessingModelChildAlgorithm("rampgis:selectramps")
    child.setChildId("select")
    child.addParameterSources("INPUT", [
        QgsProcessingModelChildParameterSource.fromModelParameter("ramps")])
    child.addParameterSources("STATUS", [
        QgsProcessingModelChildParameterSource.fromStaticValue([1])])
    child.addParameterSources("FEATURES", [
        QgsProcessingModelChildParameterSource.fromStaticValue([0])])
    for name in ("ALL_FEATURES", "SELECT_ON_INPUT"):  # the modeler fills in defaults
        child.addParameterSources(name, [
            QgsProcessingModelChildParameterSource.fromStaticValue(False)])
    out = QgsProcessingModelOutput("selected", "selected")
    out.setChildId("select")
    out.setChildOutputName("OUTPUT")
    child.setModelOutputs({"selected": out})
    model.addChildAlgorithm(child)
    model.updateDestinationParameters()
    ok, issues = model.validate()
    assert ok, issues

    layer = QgsVectorLayer(f"{data.inventory}|layername=ramps", "ramps", "ogr")
    res = processing.run(model, {"ramps": layer, "select:selected": "memory:"})
    got = sorted(f["ramp_id"] for f in res["select:selected"].getFeatures())

    csv_path = tmp_path / "q.csv"
    cases = tmp_path / "cases.json"
    cases.write_text(json.dumps({"q": ["query", str(data.inventory), "--status",
                                       "non_compliant", "--feature", "A", "-o",
                                       str(csv_path)]}))
    run_lib(str(HERE / "lib_queries.py"), str(cases))
    with open(csv_path, newline="", encoding="utf-8") as fh:
        expected = sorted(row["ramp_id"] for row in csv.DictReader(fh))
    assert got == expected and got
