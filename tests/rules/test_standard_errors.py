"""Verdicts with standard errors: :func:`rampgis.rules.judge` ``standard_errors``.

A value that passes clear of the rule set's margin but lies within
:data:`rampgis.rules.SE_REVIEW_FACTOR` (2) standard errors of its limit makes its
feature ``review``; a standard error never turns a failure into a pass or a review and
never changes a feature that is already failed or in review.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.rules import SE_REVIEW_FACTOR, SUBFEATURES, RuleSet, judge, load_rules


def _toml(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "exact.toml"
    p.write_text(text)
    return p


@pytest.fixture
def exact(tmp_path) -> RuleSet:
    """Limits and margins exact in binary: A max 40, C min 40, margin 10 each."""
    return load_rules(_toml(tmp_path, (
        'name = "exact"\ntolerance_pct = 25\n'
        "[features.A]\nmax = 40\n"
        "[features.C]\nmin = 40\n"
    )))


def _values(a: float = 20.0, c: float = 60.0) -> dict[str, float]:
    return {"A1": a, "A2": a, "A3": a, "C1": c, "C2": c, "C3": c}


def test_factor_is_two():
    assert SE_REVIEW_FACTOR == 2.0


def test_max_feature_within_two_se_is_review(exact):
    # A2 = 28 passes clear of the margin (40 - 10 = 30) and lies 12 below the limit
    v = judge(_values() | {"A2": 28.0}, exact, standard_errors={"A2": 6.0})
    assert v.status == "review"
    assert v.review_features == ["A"]
    assert v.feature_pass["A"] is True and v.failed_features == []
    (reason,) = v.reasons
    assert "A2" in reason and "28.00" in reason and "6.00" in reason and "40" in reason


def test_max_feature_beyond_two_se_stays_compliant(exact):
    v = judge(_values() | {"A2": 28.0}, exact, standard_errors={"A2": 5.99})
    assert v.status == "compliant" and v.review_features == [] and v.reasons == []


def test_min_feature_both_sides_of_two_se(exact):
    vals = _values() | {"C3": 52.0}  # 12 above the minimum, clear of the margin
    assert judge(vals, exact, standard_errors={"C3": 6.0}).status == "review"
    assert judge(vals, exact, standard_errors={"C3": 5.99}).status == "compliant"
    v = judge(vals, exact, standard_errors={"C3": 6.0})
    assert v.review_features == ["C"] and "C3" in v.reasons[0]


def test_negative_slopes_are_taken_unsigned(exact):
    vals = _values() | {"A1": -28.0}
    assert judge(vals, exact, standard_errors={"A1": 6.0}).status == "review"
    assert judge(vals, exact, standard_errors={"A1": 5.0}).status == "compliant"


def test_any_sub_measurement_counts_not_only_the_worst(exact):
    # the worst value (A1 = 29) has a small SE; A3 = 26 is 14 off with SE 8
    vals = _values() | {"A1": 29.0, "A3": 26.0}
    v = judge(vals, exact, standard_errors={"A1": 0.1, "A3": 8.0})
    assert v.status == "review" and "A3" in v.reasons[0]


def test_reason_names_the_value_nearest_its_limit(exact):
    vals = _values() | {"A1": 29.0, "A3": 26.0}
    v = judge(vals, exact, standard_errors={"A1": 6.0, "A3": 8.0})
    assert v.reasons[0].startswith("A1=29.00")


def test_without_standard_errors_nothing_changes(exact):
    vals = _values() | {"A2": 28.0}
    for ses in (None, {}, {"A2": None}, {"A2": math.nan}, {"A2": -6.0}, {"B1": 100.0},
                {"A2": "6"}):
        assert judge(vals, exact, standard_errors=ses).status == "compliant", ses


def test_failure_is_never_softened(exact):
    for a in (40.5, 55.0, 100.0):  # fails, within the margin or beyond it
        base = judge(_values(a=a), exact)
        for se in (0.0, 1.0, 50.0, 1e6):
            v = judge(_values(a=a), exact, standard_errors={k: se for k in ("A1", "A2", "A3")})
            assert v.status == base.status
            assert v.feature_pass == base.feature_pass
            assert v.failed_features == base.failed_features == ["A"]


def test_margin_review_keeps_its_reason(exact):
    # 35 is within the margin: review for the margin, and only that reason
    v = judge(_values(a=35.0), exact, standard_errors={"A1": 100.0})
    assert v.status == "review" and v.review_features == ["A"]
    assert len(v.reasons) == 1 and "within 25% of 40" in v.reasons[0]


def test_non_compliant_stays_non_compliant_with_review_elsewhere(exact):
    v = judge(_values(a=60.0, c=52.0), exact, standard_errors={"C1": 10.0})
    assert v.status == "non_compliant"
    assert v.failed_features == ["A"] and "C" in v.review_features


def test_lower_bound_values_have_no_standard_error(tmp_path):
    rules = load_rules(_toml(tmp_path, 'name = "l"\ntolerance_pct = 25\n'
                                        "[features.L]\nmin = 40\n"))
    vals = {"L1": None, "L2": 80.0, "L3": 80.0}
    v = judge(vals, rules, lower_bounds={"L1": 52.0}, standard_errors={"L1": 100.0})
    assert v.status == "compliant"


def test_qc_failed_wins(exact):
    v = judge(_values(a=28.0), exact, qc_pass=False, qc_reasons=["bad"],
              standard_errors={"A1": 10.0})
    assert v.status == "qc_failed" and v.reasons[0] == "bad"


@pytest.mark.parametrize("name", ["caltrans", "ada2010", "prowag2023"])
def test_shipped_rule_sets_pass_when_far(name):
    rules = load_rules(name)
    vals, ses = {}, {}
    for letter, rule in rules.features.items():
        for s in (s for s in SUBFEATURES if s[0] == letter):
            step = 3.0 * rules.margin(letter) + 1.0
            vals[s] = rule.max - step if rule.max is not None else rule.min + step
            ses[s] = 0.4 * step  # 2.5 SE clear
    assert judge(vals, rules, standard_errors=ses).status == "compliant"
    first = next(iter(ses))
    v = judge(vals, rules, standard_errors=ses | {first: ses[first] / 0.4 * 0.5})
    assert v.status == "review" and v.review_features == [first[0]]


def _clear_values(rules: RuleSet) -> dict[str, float]:
    vals = {}
    for letter, rule in rules.features.items():
        for s in (s for s in SUBFEATURES if s[0] == letter):
            step = 3.0 * rules.margin(letter) + 1.0
            vals[s] = rule.max - step if rule.max is not None else rule.min + step
    return vals


_value = st.one_of(st.none(), st.floats(-12, 12, allow_nan=False),
                   st.floats(40, 60, allow_nan=False))
_se = st.one_of(st.none(), st.floats(0, 50, allow_nan=False))


@settings(max_examples=300, deadline=None)
@given(st.lists(_value, min_size=6, max_size=6), st.lists(_se, min_size=6, max_size=6))
def test_standard_errors_only_add_review(vals, ses):
    """Property: with standard errors, a verdict is the same or ``compliant -> review``;
    pass / fail per feature and the failed features never change."""
    rules = load_rules("caltrans")
    names = ["A1", "A2", "A3", "C1", "C2", "C3"]
    m = _clear_values(rules) | dict(zip(names, vals, strict=True))
    base = judge(m, rules)
    got = judge(m, rules, standard_errors=dict(zip(names, ses, strict=True)))
    assert got.feature_pass == base.feature_pass
    assert got.failed_features == base.failed_features
    assert set(base.review_features) <= set(got.review_features)
    if base.status != "compliant":
        assert got.status == base.status
    else:
        assert got.status in ("compliant", "review")


def test_small_standard_errors_count(tmp_path):
    # a small limit: margin 1, A2 = 2.5 is 1.5 inside, 2 SE = 1.6
    rules = load_rules(_toml(tmp_path, 'name = "small"\ntolerance_pct = 25\n'
                                        "[features.A]\nmax = 4\n"))
    vals = {"A1": 1.0, "A2": 2.5, "A3": 1.0}
    assert judge(vals, rules, standard_errors={"A2": 0.8}).status == "review"
    assert judge(vals, rules, standard_errors={"A2": 0.7}).status == "compliant"


def test_min_feature_values_are_not_taken_unsigned(tmp_path):
    # a minimum below zero: C1 = -28 is 12 above it (clear of the margin 10)
    rules = load_rules(_toml(tmp_path, 'name = "neg"\ntolerance_pct = 25\n'
                                        "[features.C]\nmin = -40\n"))
    vals = {"C1": -28.0, "C2": 0.0, "C3": 0.0}
    v = judge(vals, rules, standard_errors={"C1": 6.0})
    assert v.status == "review" and v.reasons[0].startswith("C1=-28.00")
    assert judge(vals, rules, standard_errors={"C1": 5.9}).status == "compliant"
