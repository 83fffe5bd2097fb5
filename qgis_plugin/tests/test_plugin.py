"""The plugin loads as QGIS loads it and registers its provider and algorithms."""

from __future__ import annotations

import configparser
import sys

from conftest import PLUGIN_ROOT

ALGORITHMS = {"rampgis:assess", "rampgis:selectramps", "rampgis:planvisits",
              "rampgis:openreport"}


def test_metadata_has_what_qgis_needs():
    cp = configparser.ConfigParser(interpolation=None)
    cp.read(PLUGIN_ROOT / "rampgis_qgis" / "metadata.txt", encoding="utf-8")
    meta = dict(cp["general"])
    for key in ("name", "version", "qgisminimumversion", "description", "author", "email",
                "homepage", "license", "about", "repository", "tracker"):
        assert meta.get(key), key
    assert meta["qgisminimumversion"] == "3.22"
    assert meta["hasprocessingprovider"] == "yes"


def test_class_factory_and_init_gui_register_the_provider(plugin, qgis_iface):
    from qgis.core import QgsApplication

    registry = QgsApplication.processingRegistry()
    provider = registry.providerById("rampgis")
    assert provider is not None and provider is plugin.provider
    assert {a.id() for a in provider.algorithms()} == ALGORITHMS
    for alg_id in ALGORITHMS:
        alg = registry.createAlgorithmById(alg_id)
        assert alg is not None and alg.displayName() and alg.shortHelpString()
    assert plugin.actions, "the settings menu entry"
    assert plugin.iface is qgis_iface


def test_unload_removes_the_provider_and_init_processing_restores_it(plugin):
    from qgis.core import QgsApplication

    registry = QgsApplication.processingRegistry()
    plugin.unload()
    try:
        assert registry.providerById("rampgis") is None and not plugin.actions
    finally:
        plugin.initGui()
    assert registry.providerById("rampgis") is plugin.provider is not None


def test_a_second_registration_is_refused_quietly(plugin):
    import rampgis_qgis

    other = rampgis_qgis.classFactory(None)
    other.initProcessing()
    assert other.provider is None
    other.unload()
    from qgis.core import QgsApplication

    assert QgsApplication.processingRegistry().providerById("rampgis") is plugin.provider


def test_provider_fixture_registers_four_algorithms(provider):
    assert {a.id() for a in provider.algorithms()} == ALGORITHMS
    assert provider.versionInfo() and provider.longName().startswith("rampgis")


def test_algorithms_can_go_in_models_and_batches(provider):
    from qgis.core import QgsProcessingAlgorithm

    for alg in provider.algorithms():
        assert not alg.flags() & QgsProcessingAlgorithm.FlagHideFromModeler
        assert alg.createInstance() is not alg


def test_the_plugin_never_imports_rampgis(provider):
    import rampgis_qgis.algorithms.assess  # noqa: F401
    import rampgis_qgis.algorithms.plan  # noqa: F401
    import rampgis_qgis.algorithms.report  # noqa: F401
    import rampgis_qgis.algorithms.select  # noqa: F401
    import rampgis_qgis.loading  # noqa: F401

    assert not [m for m in sys.modules if m == "rampgis" or m.startswith("rampgis.")]
    for path in (PLUGIN_ROOT / "rampgis_qgis").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert "import rampgis\n" not in text and "from rampgis " not in text \
            and "from rampgis." not in text, path
