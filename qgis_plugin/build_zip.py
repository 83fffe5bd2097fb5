"""Build the installable plugin zip: ``dist/rampgis_qgis-<version>.zip``.

The zip holds the folder ``rampgis_qgis/`` at its root (what QGIS's "Install from ZIP"
expects), without tests, caches or compiled files; the version is ``metadata.txt``'s.
Plain Python (stdlib only)::

    python qgis_plugin/build_zip.py            # -> dist/rampgis_qgis-0.1.0.zip
    python qgis_plugin/build_zip.py -o /tmp/d  # another folder
"""

from __future__ import annotations

import argparse
import configparser
import sys
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
PLUGIN_DIR = HERE / "rampgis_qgis"
DEFAULT_DIST = HERE.parent / "dist"

_SKIP_DIRS = {"__pycache__", "tests", ".pytest_cache", ".ruff_cache", ".mypy_cache"}
_SKIP_SUFFIXES = {".pyc", ".pyo", ".orig", ".rej", ".swp"}


def plugin_version(plugin_dir: Path = PLUGIN_DIR) -> str:
    """``version`` of ``[general]`` in the plugin's ``metadata.txt``."""
    cp = configparser.ConfigParser(interpolation=None)
    if not cp.read(plugin_dir / "metadata.txt", encoding="utf-8"):
        raise SystemExit(f"no metadata.txt in {plugin_dir}")
    return cp.get("general", "version").strip()


def plugin_files(plugin_dir: Path = PLUGIN_DIR) -> list[Path]:
    """The files that go into the zip, sorted."""
    out = []
    for p in sorted(plugin_dir.rglob("*")):
        rel = p.relative_to(plugin_dir)
        if not p.is_file() or any(part in _SKIP_DIRS or part.startswith(".")
                                  for part in rel.parts):
            continue
        if p.suffix in _SKIP_SUFFIXES:
            continue
        out.append(p)
    return out


def build(dist: Path = DEFAULT_DIST, plugin_dir: Path = PLUGIN_DIR) -> Path:
    """Write the zip into *dist* and return its path."""
    dist.mkdir(parents=True, exist_ok=True)
    out = dist / f"{plugin_dir.name}-{plugin_version(plugin_dir)}.zip"
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for p in plugin_files(plugin_dir):
            arc = Path(plugin_dir.name) / p.relative_to(plugin_dir)
            info = zipfile.ZipInfo(arc.as_posix(), date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, p.read_bytes())
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line: ``-o DIST``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", type=Path, default=DEFAULT_DIST, help="output folder")
    args = ap.parse_args(argv)
    print(build(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
