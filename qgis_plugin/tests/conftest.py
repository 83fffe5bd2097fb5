"""Fixtures of the plugin tests: the plugin on sys.path, the executable, test data.

The tests run in QGIS's Python and never import ``rampgis``: test data and expected
results come from the library run as a subprocess, with ``RAMPGIS_EXE`` (default: the
repository's ``.venv/bin/rampgis``) and the Python beside it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
PLUGIN_ROOT = HERE.parent
REPO = PLUGIN_ROOT.parent
if str(PLUGIN_ROOT) not in sys.path:
    sys.path.insert(0, str(PLUGIN_ROOT))

RAMPGIS_EXE = os.environ.setdefault("RAMPGIS_EXE", str(REPO / ".venv" / "bin" / "rampgis"))
RAMPGIS_PYTHON = os.environ.get("RAMPGIS_PYTHON", str(Path(RAMPGIS_EXE).parent / "python"))
#: Where each day of the plans starts (Davis, CA: the synthetic inventory's centre).
START_LONLAT = (-121.7405, 38.5449)


@dataclass
class Data:
    """Paths of the session's test data."""

    inventory: Path
    tile: Path
    n_truth: int


def run_lib(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """The library's Python on *args*; fails the test with its stderr when it fails."""
    proc = subprocess.run([RAMPGIS_PYTHON, *args], capture_output=True, text=True,
                          timeout=timeout)
    if proc.returncode != 0:
        pytest.fail(f"{' '.join(args)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return proc


class _Jobs:
    """The library making the test data in the background, started once per session."""

    def __init__(self, base: Path) -> None:
        self.base = base
        self.inventory = base / "inventory.gpkg"
        self.scene = base / "scene"
        self.procs = {what: subprocess.Popen(
            [RAMPGIS_PYTHON, str(HERE / "make_data.py"), what, str(where)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for what, where in (("inventory", self.inventory), ("tile", self.scene))}

    def wait(self, what: str) -> None:
        proc = self.procs[what]
        _, err = proc.communicate(timeout=300)
        if proc.returncode != 0:
            pytest.fail(f"making the test {what} failed:\n{err[-3000:]}")


@pytest.fixture(scope="session")
def _jobs(tmp_path_factory):
    if not Path(RAMPGIS_EXE).exists():
        pytest.skip(f"no rampgis executable at {RAMPGIS_EXE} (set RAMPGIS_EXE)")
    jobs = _Jobs(tmp_path_factory.mktemp("data"))
    yield jobs
    for proc in jobs.procs.values():
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.fixture(scope="session")
def data(_jobs) -> Data:
    """A synthetic inventory (20 ramps); the tile goes on being made meanwhile."""
    _jobs.wait("inventory")
    return Data(inventory=_jobs.inventory, tile=_jobs.scene / "tiles" / "tile_000.laz",
                n_truth=-1)


@pytest.fixture(scope="session")
def tile_data(_jobs, data) -> Data:
    """:func:`data` once the small labeled tile is there too."""
    _jobs.wait("tile")
    return Data(inventory=data.inventory, tile=data.tile,
                n_truth=int((_jobs.scene / "n_truth.txt").read_text()))


def pytest_collection_modifyitems(config, items) -> None:
    """Tests that need the tile last, so the tile is made while the others run."""
    items.sort(key=lambda item: "tile_data" in getattr(item, "fixturenames", ()))


@pytest.fixture(scope="session")
def plugin(qgis_app, qgis_iface, qgis_processing):
    """The plugin loaded as QGIS loads it: classFactory(iface), initGui (initProcessing)."""
    import rampgis_qgis

    plugin = rampgis_qgis.classFactory(qgis_iface)
    plugin.initGui()
    yield plugin
    plugin.unload()


@pytest.fixture
def provider(plugin):
    """The registered ``rampgis`` Processing provider."""
    from qgis.core import QgsApplication

    found = QgsApplication.processingRegistry().providerById("rampgis")
    assert found is not None
    return found


@pytest.fixture
def project(qgis_new_project):
    """An empty project (pytest-qgis clears QgsProject.instance())."""
    return qgis_new_project
