"""Rule sets (TOML data) and the verdict of a ramp against one.

A rule set names, per feature letter (A ... N), a ``max`` (slopes, percent) or ``min``
(lengths, inches) and a tolerance margin ``tolerance_pct``: a value within
``T * tolerance_pct / 100`` of a limit ``T`` is too close to call from a scan.

The verdict is deliberately asymmetric, because a wrong *compliant* is the worst
error an inspection tool can make:

* ``qc_failed``: the ramp did not pass quality control (its reasons are kept);
* ``non_compliant``: some feature violates its limit by more than the margin;
* ``review``: some feature is within the margin of its limit (either side), or a
  required feature could not be measured, or (given standard errors) a value that
  passes clear of the margin lies within two standard errors of its limit;
* ``compliant``: every required feature measured and inside its limit by more than
  the margin (and, given standard errors, by more than two of them).

A standard error can only move a passing feature to ``review``: it never turns a
failure into a pass or a review.

Examples
--------
>>> rules = load_rules("caltrans")
>>> v = judge({"A1": 9.0, "A2": 8.8, "A3": 9.1}, rules)
>>> v.status, v.feature_pass["A"], v.failed_features
('non_compliant', False, ['A'])
"""

from __future__ import annotations

import enum
import math
import numbers
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from rampgis.errors import RuleSetError

__all__ = [
    "FEATURES",
    "SUBFEATURES",
    "Status",
    "FeatureRule",
    "RuleSet",
    "Verdict",
    "available_rule_sets",
    "load_rules",
    "judge",
    "feature_of",
    "SE_REVIEW_FACTOR",
]

#: Feature letters in form order.
FEATURES: tuple[str, ...] = tuple("ABCDEFGHIJKLMN")

#: Every sub-measurement field of the form, in order.
SUBFEATURES: tuple[str, ...] = (
    "A1", "A2", "A3", "B1", "B2", "B3", "C1", "C2", "C3", "D1", "E1", "F1", "F2",
    "G1", "G2", "G3", "H1", "H2", "H3", "I1", "I2", "I3", "J1", "J2", "J3",
    "K1", "K2", "K3", "L1", "L2", "L3", "M1", "M2", "N1", "N2",
)

_SUB_RE = re.compile(r"^([A-N])(\d)$")


class Status(enum.StrEnum):
    """Ramp status of DESIGN.md."""

    COMPLIANT = "compliant"
    NON_COMPLIANT = "non_compliant"
    REVIEW = "review"
    QC_FAILED = "qc_failed"


@dataclass(frozen=True)
class FeatureRule:
    """Limit of one feature: ``max`` for slopes (percent), ``min`` for lengths (inches)."""

    feature: str
    description: str
    max: float | None = None
    min: float | None = None
    optional: bool = False

    @property
    def limit(self) -> float:
        return self.max if self.max is not None else self.min  # type: ignore[return-value]

    @property
    def unit(self) -> str:
        return "pct" if self.max is not None else "in"


@dataclass(frozen=True)
class RuleSet:
    """A named set of feature limits with a tolerance margin (percent of each limit)."""

    name: str
    title: str
    tolerance_pct: float
    features: dict[str, FeatureRule]
    source: str = ""

    def margin(self, feature: str) -> float:
        """Half-width of the review band around the limit of *feature*."""
        return abs(self.features[feature].limit) * self.tolerance_pct / 100.0


@dataclass
class Verdict:
    """Outcome of :func:`judge`."""

    status: str
    rules: str
    feature_pass: dict[str, bool | None] = field(default_factory=dict)
    worst: dict[str, float | None] = field(default_factory=dict)
    failed_features: list[str] = field(default_factory=list)
    review_features: list[str] = field(default_factory=list)
    unmeasured_features: list[str] = field(default_factory=list)
    reasons: list[str] = field(default_factory=list)


def feature_of(name: str) -> str:
    """Feature letter of a sub-measurement name: ``"A2" -> "A"``."""
    m = _SUB_RE.match(name)
    if not m:
        raise RuleSetError(f"not a CEM-5773ADE sub-measurement name: {name!r}")
    return m.group(1)


def available_rule_sets() -> list[str]:
    """Names of the rule sets shipped with rampgis."""
    return sorted(
        p.name[: -len(".toml")]
        for p in resources.files("rampgis.rules").iterdir()
        if p.name.endswith(".toml")
    )


def _parse(data: dict, source: str) -> RuleSet:
    try:
        feats = {}
        for letter, spec in data.get("features", {}).items():
            if letter not in FEATURES:
                raise RuleSetError(f"{source}: unknown feature {letter!r}")
            has_max, has_min = "max" in spec, "min" in spec
            if has_max == has_min:
                raise RuleSetError(f"{source}: feature {letter} needs exactly one of max/min")
            feats[letter] = FeatureRule(
                feature=letter,
                description=str(spec.get("description", "")),
                max=float(spec["max"]) if has_max else None,
                min=float(spec["min"]) if has_min else None,
                optional=bool(spec.get("optional", False)),
            )
        tol = float(data.get("tolerance_pct", 0.0))
        if not 0.0 <= tol < 50.0:
            raise RuleSetError(f"{source}: tolerance_pct must be in [0, 50), got {tol}")
        return RuleSet(
            name=str(data["name"]),
            title=str(data.get("title", data["name"])),
            tolerance_pct=tol,
            features=feats,
            source=source,
        )
    except KeyError as exc:
        raise RuleSetError(f"{source}: missing key {exc}") from exc
    except (TypeError, ValueError) as exc:
        if isinstance(exc, RuleSetError):
            raise
        raise RuleSetError(f"{source}: {exc}") from exc


def load_rules(name_or_path: str | Path = "caltrans") -> RuleSet:
    """Load a shipped rule set by name (``caltrans``, ``ada2010``, ``prowag2023``) or a TOML file.

    Raises
    ------
    RuleSetError
        If the name is unknown or the file malformed.
    """
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.exists():
        try:
            data = tomllib.loads(p.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise RuleSetError(f"{p}: not valid TOML: {exc}") from exc
        return _parse(data, str(p))
    name = str(name_or_path).lower().replace("-", "").replace("_", "")
    aliases = {"caltranscem5773ade": "caltrans", "ada": "ada2010", "prowag": "prowag2023"}
    name = aliases.get(name, name)
    if name not in available_rule_sets():
        raise RuleSetError(
            f"unknown rule set {name_or_path!r}; choose one of "
            f"{', '.join(available_rule_sets())} or give a path to a .toml file"
        )
    text = resources.files("rampgis.rules").joinpath(f"{name}.toml").read_text()
    return _parse(tomllib.loads(text), f"rampgis/rules/{name}.toml")


def _finite(v) -> bool:
    return v is not None and isinstance(v, numbers.Real) and math.isfinite(float(v))


#: A passing value this many standard errors or fewer from its limit is ``review``.
SE_REVIEW_FACTOR = 2.0


def _clear(worst: float, rule: FeatureRule, rules: RuleSet) -> bool:
    """Whether *worst* passes *rule* by more than the margin."""
    inside = rule.limit - worst if rule.max is not None else worst - rule.limit
    return inside > rules.margin(rule.feature)


def _within_se(
    values: list[tuple[str, float]], ses: Mapping[str, float | None], rule: FeatureRule
) -> str | None:
    """Reason naming the first value (the nearest its limit) within
    :data:`SE_REVIEW_FACTOR` standard errors of *rule*'s limit, or ``None``."""
    close = []
    for key, val in values:
        se = ses.get(key)
        if not _finite(se) or float(se) < 0:
            continue
        x = abs(val) if rule.max is not None else val
        inside = rule.limit - x if rule.max is not None else x - rule.limit
        if inside <= SE_REVIEW_FACTOR * float(se):
            close.append((inside, key, x, float(se)))
    if not close:
        return None
    _, key, x, se = min(close)
    return (f"{key}={x:.2f} within {SE_REVIEW_FACTOR:g} standard errors "
            f"(SE {se:.2f}) of {rule.limit:g}")


def judge(
    measurements: Mapping[str, float | None],
    rules: RuleSet,
    *,
    qc_pass: bool = True,
    qc_reasons: Iterable[str] = (),
    lower_bounds: Mapping[str, float] | None = None,
    standard_errors: Mapping[str, float | None] | None = None,
) -> Verdict:
    """Judge form values (percent, inches) against *rules*.

    Parameters
    ----------
    measurements
        Sub-measurement name (``"A1"`` ...) to value in form units, or ``None`` /
        NaN when not measured. Slopes are taken unsigned.
    rules
        A :class:`RuleSet` from :func:`load_rules`.
    qc_pass, qc_reasons
        Quality-control outcome; a failed QC gives status ``qc_failed`` whatever the values.
    lower_bounds
        Sub-measurement name to a value the true one is known to reach (e.g. a landing
        that runs past the crop is at least as deep as the data shows). A missing value
        of a ``min`` feature whose bound clears the limit by more than the margin counts
        as that bound; any other missing value stays unmeasured. A bound never fails a
        feature and never helps a ``max`` feature.
    standard_errors
        Sub-measurement name to the standard error of its value (same unit), ``None``
        where not known. A feature that passes clear of the margin goes to ``review``
        when one of its measured values lies within :data:`SE_REVIEW_FACTOR` standard
        errors of the limit (the reason names the value, its standard error and the
        limit). It never changes a failing or reviewed feature; values taken from
        *lower_bounds* have none.
    """
    bounds = dict(lower_bounds or {})
    ses = dict(standard_errors or {})
    by_feature: dict[str, list[float | None]] = {}
    measured: dict[str, list[tuple[str, float]]] = {}
    for key, val in measurements.items():
        m = _SUB_RE.match(key)
        if not m:
            continue
        rule = rules.features.get(m.group(1))
        bound = bounds.get(key)
        if (
            not _finite(val)
            and rule is not None
            and rule.min is not None
            and _finite(bound)
            and float(bound) > rule.min + rules.margin(rule.feature)
        ):
            val = float(bound)
        elif _finite(val):
            measured.setdefault(m.group(1), []).append((key, float(val)))
        by_feature.setdefault(m.group(1), []).append(val)

    v = Verdict(status=Status.COMPLIANT.value, rules=rules.name)
    any_fail_beyond = False
    for letter, rule in rules.features.items():
        vals = by_feature.get(letter, [])
        finite = [abs(float(x)) if rule.max is not None else float(x) for x in vals if _finite(x)]
        worst = (max(finite) if rule.max is not None else min(finite)) if finite else None
        # A missing sub-measurement leaves a feature unmeasured, except that the values
        # measured of an optional one are still judged when they fail or are within the
        # margin: the missing value cannot make the worst one better.
        if worst is None or (
            len(finite) < len(vals) and (not rule.optional or _clear(worst, rule, rules))
        ):
            v.feature_pass[letter] = None
            v.worst[letter] = None
            if not rule.optional:
                v.unmeasured_features.append(letter)
                v.reasons.append(f"{letter} not measured")
            continue
        v.worst[letter] = worst
        ok = worst <= rule.max if rule.max is not None else worst >= rule.min  # type: ignore[operator]
        v.feature_pass[letter] = bool(ok)
        if not ok:
            v.failed_features.append(letter)
        if abs(worst - rule.limit) <= rules.margin(letter):
            v.review_features.append(letter)
            v.reasons.append(
                f"{letter}={worst:.2f} within {rules.tolerance_pct:g}% of {rule.limit:g}"
            )
        elif not ok:
            any_fail_beyond = True
        else:
            close = _within_se(measured.get(letter, []), ses, rule)
            if close:
                v.review_features.append(letter)
                v.reasons.append(close)
    qc_reasons = list(qc_reasons)
    if not qc_pass:
        v.status = Status.QC_FAILED.value
        v.reasons = qc_reasons + v.reasons
    elif any_fail_beyond:
        v.status = Status.NON_COMPLIANT.value
    elif v.review_features or v.unmeasured_features:
        v.status = Status.REVIEW.value
    return v
