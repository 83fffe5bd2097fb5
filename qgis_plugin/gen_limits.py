"""Regenerate ``rampgis_qgis/data/limits.json`` from the library's rule files.

The plugin never imports :mod:`rampgis`; it carries the limits of the shipped rule sets
(``rampgis/rules/*.toml``) as a small JSON file, used for the field aliases and the
attribute form of the ``ramps`` layer ("A1 running slope (%) ≤ 7.7"). Run this after a
rule file changes (a test fails while the JSON is stale)::

    python qgis_plugin/gen_limits.py
"""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
RULES_DIR = HERE.parent / "rampgis" / "rules"
OUT = HERE / "rampgis_qgis" / "data" / "limits.json"

#: Short names of the form's features (docs/design.md, "Corners and measurements").
FEATURE_NAMES: dict[str, str] = {
    "A": "running slope", "B": "cross slope", "C": "ramp width",
    "D": "left flare slope", "E": "right flare slope", "F": "gutter slope",
    "G": "gutter counter slope", "H": "road cross slope", "I": "landing cross slope",
    "J": "landing slope", "K": "landing width", "L": "landing depth",
    "M": "warning surface width", "N": "warning surface depth",
}


def rule_set(path: Path) -> dict:
    """One rule file as ``{name, title, tolerance_pct, features: {A: {...}}}``."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    feats = {}
    for letter, f in sorted(data.get("features", {}).items()):
        is_max = "max" in f
        feats[letter] = {
            "description": f.get("description", ""),
            "op": "<=" if is_max else ">=",
            "limit": float(f["max"] if is_max else f["min"]),
            "unit": "%" if is_max else "in",
            "optional": bool(f.get("optional", False)),
        }
    return {"name": data["name"], "title": data.get("title", data["name"]),
            "tolerance_pct": float(data.get("tolerance_pct", 0.0)), "features": feats}


def generate(rules_dir: Path = RULES_DIR) -> dict:
    """The JSON document for every ``*.toml`` in *rules_dir*."""
    sets = [rule_set(p) for p in sorted(rules_dir.glob("*.toml"))]
    return {"feature_names": FEATURE_NAMES, "rule_sets": {s["name"]: s for s in sets}}


def render(doc: dict) -> str:
    """The file's text (stable: sorted keys, two-space indent, final newline)."""
    return json.dumps(doc, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def main() -> int:
    """Write :data:`OUT`; print where."""
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(render(generate()), encoding="utf-8")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
