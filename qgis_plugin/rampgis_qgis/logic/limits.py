"""Limits of the rule sets (``data/limits.json``) and the labels built from them.

The JSON is generated from ``rampgis/rules/*.toml`` by ``qgis_plugin/gen_limits.py``; the
labels put each value beside its limit in the ramps layer's attribute form:
``"A1 running slope (%) ≤ 7.7"``.
"""

from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path

__all__ = ["LIMITS_PATH", "DEFAULT_RULES", "limits", "rule_set", "field_alias",
           "feature_title", "MEASURE_FIELD"]

LIMITS_PATH = Path(__file__).resolve().parent.parent / "data" / "limits.json"
DEFAULT_RULES = "caltrans"

#: ``A1`` ... ``N2`` (a value), with optional ``_se``; ``A_pass`` (a feature's result).
MEASURE_FIELD = re.compile(r"^(?P<letter>[A-N])(?P<index>\d)(?P<se>_se)?$")
_PASS_FIELD = re.compile(r"^(?P<letter>[A-N])_pass$")
_OPS = {"<=": "≤", ">=": "≥"}


@lru_cache(maxsize=1)
def limits() -> dict:
    """The whole JSON document (``feature_names``, ``rule_sets``)."""
    return json.loads(LIMITS_PATH.read_text(encoding="utf-8"))


def rule_set(name: str | None) -> dict:
    """The rule set *name* (a shipped name, or a ``.toml`` path whose stem is one);
    Caltrans when unknown."""
    sets = limits()["rule_sets"]
    key = Path(str(name or DEFAULT_RULES)).stem.lower()
    return sets.get(key, sets[DEFAULT_RULES])


def _limit_text(rule: dict | None) -> str:
    if rule is None:
        return "not judged"
    return f"{_OPS[rule['op']]} {rule['limit']:g}"


def _unit(letter: str, rule: dict | None) -> str:
    if rule is not None:
        return rule["unit"]
    return "in" if letter in "CKLMN" else "%"


def feature_title(letter: str, rules: str | None = None) -> str:
    """``"A running slope (%) ≤ 7.7"``: a feature's name, unit and limit."""
    rule = rule_set(rules)["features"].get(letter)
    name = limits()["feature_names"].get(letter, letter)
    return f"{letter} {name} ({_unit(letter, rule)}) {_limit_text(rule)}"


def field_alias(field: str, rules: str | None = None) -> str | None:
    """The alias of a ramps field under *rules*, ``None`` for fields without one.

    >>> field_alias("A1")
    'A1 running slope (%) ≤ 7.7'
    >>> field_alias("C2_se")
    'C2 standard error (in)'
    >>> field_alias("K_pass")
    'K passes (landing width ≥ 49.75 in)'
    >>> field_alias("F1", "ada2010")
    'F1 gutter slope (%) not judged'
    """
    m = MEASURE_FIELD.match(field)
    rs = rule_set(rules)
    if m is not None:
        letter = m["letter"]
        rule = rs["features"].get(letter)
        if m["se"]:
            return f"{letter}{m['index']} standard error ({_unit(letter, rule)})"
        name = limits()["feature_names"].get(letter, letter)
        return f"{letter}{m['index']} {name} ({_unit(letter, rule)}) {_limit_text(rule)}"
    p = _PASS_FIELD.match(field)
    if p is not None:
        letter = p["letter"]
        rule = rs["features"].get(letter)
        name = limits()["feature_names"].get(letter, letter)
        if rule is None:
            return f"{letter} passes ({name}: not judged by {rs['name']})"
        return f"{letter} passes ({name} {_limit_text(rule)} {rule['unit']})"
    return None
