"""The installable zip: rampgis_qgis/ at its root, no tests or caches, version in the name."""

from __future__ import annotations

import configparser
import subprocess
import sys
import zipfile

from conftest import PLUGIN_ROOT


def test_build_zip(tmp_path):
    (PLUGIN_ROOT / "rampgis_qgis" / "__pycache__").mkdir(exist_ok=True)
    proc = subprocess.run([sys.executable, str(PLUGIN_ROOT / "build_zip.py"), "-o",
                           str(tmp_path)], capture_output=True, text=True, check=True)
    cp = configparser.ConfigParser(interpolation=None)
    cp.read(PLUGIN_ROOT / "rampgis_qgis" / "metadata.txt", encoding="utf-8")
    version = cp.get("general", "version")
    out = tmp_path / f"rampgis_qgis-{version}.zip"
    assert proc.stdout.strip() == str(out) and out.is_file()
    with zipfile.ZipFile(out) as zf:
        names = zf.namelist()
        assert zf.testzip() is None
        meta = zf.read("rampgis_qgis/metadata.txt").decode()
    assert all(n.startswith("rampgis_qgis/") for n in names)
    for needed in ("rampgis_qgis/__init__.py", "rampgis_qgis/metadata.txt",
                   "rampgis_qgis/plugin.py", "rampgis_qgis/provider.py",
                   "rampgis_qgis/logic/selection.py", "rampgis_qgis/data/limits.json",
                   "rampgis_qgis/algorithms/assess.py", "rampgis_qgis/icon.svg"):
        assert needed in names, needed
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")
                or "/tests/" in n or "conftest" in n]
    assert f"version={version}" in meta
