"""How a report writes values, standard errors, limits and verdicts (one place, so the page,
the figures and the index agree).

Slopes are written in percent and lengths in inches with two decimals; a value the
GeoPackage holds as NULL is :data:`NOT_MEASURED`.

Examples
--------
>>> format_value("A1", 7.3914), format_value("C2", 49.0), format_value("M1", None)
('7.39 %', '49.00 in', '—')
>>> from rampgis.rules import load_rules
>>> rules = load_rules("caltrans")
>>> format_limit("A", rules), format_limit("C", rules), format_se(0.0143)
('≤ 7.7 %', '≥ 49.75 in', '± 0.01')
>>> format_limit("F", load_rules("ada2010"))
'not regulated'
"""

from __future__ import annotations

import logging

from rampgis.measure.result import unit_of
from rampgis.rules import RuleSet

__all__ = [
    "NOT_MEASURED",
    "NOT_REGULATED",
    "FEATURE_NAMES",
    "unit_symbol",
    "format_value",
    "format_se",
    "format_limit",
    "format_pass",
    "format_number",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: What a NULL value (not measured) reads as.
NOT_MEASURED = "—"
#: The limit of a feature the rule set does not regulate.
NOT_REGULATED = "not regulated"

#: Short name of each feature of form CEM-5773ADE (docs/design.md).
FEATURE_NAMES: dict[str, str] = {
    "A": "running slope",
    "B": "cross slope",
    "C": "ramp width",
    "D": "left flare slope",
    "E": "right flare slope",
    "F": "gutter slope",
    "G": "gutter counter slope",
    "H": "road cross slope",
    "I": "landing cross slope",
    "J": "landing slope",
    "K": "landing width",
    "L": "landing depth",
    "M": "warning surface width",
    "N": "warning surface depth",
}


def unit_symbol(name: str) -> str:
    """``"%"`` for a slope sub-measurement or feature letter, ``"in"`` for a length."""
    return "%" if unit_of(name) == "pct" else "in"


def format_number(value: float, decimals: int = 2) -> str:
    """*value* with *decimals* decimals (``-0.00`` written ``0.00``)."""
    text = f"{value:.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def format_value(name: str, value: float | None) -> str:
    """A form value with its unit, :data:`NOT_MEASURED` for ``None``."""
    if value is None:
        return NOT_MEASURED
    return f"{format_number(value)} {unit_symbol(name)}"


def format_se(se: float | None) -> str:
    """A standard error as ``± 0.05`` (same unit as its value), ``""`` when unknown."""
    return "" if se is None else f"± {format_number(se)}"


def format_limit(feature: str, rules: RuleSet) -> str:
    """The limit of *feature* in *rules*: ``≤ 7.7 %``, ``≥ 49.75 in`` or ``not regulated``."""
    rule = rules.features.get(feature)
    if rule is None:
        return NOT_REGULATED
    op = "≤" if rule.max is not None else "≥"
    return f"{op} {rule.limit:g} {unit_symbol(feature)}"


def format_pass(passed: bool | None, regulated: bool = True) -> str:
    """``pass``, ``FAIL``, ``not judged`` (no verdict) or ``n/a`` (not regulated)."""
    if not regulated:
        return "n/a"
    if passed is None:
        return "not judged"
    return "pass" if passed else "FAIL"
