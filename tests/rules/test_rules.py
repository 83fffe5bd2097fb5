"""Tests of :mod:`rampgis.rules`: shipped limits, both sides of every limit, loading errors.

The safety property of :func:`rampgis.rules.judge` is stated and tested by
:func:`test_safety_no_compliant_while_a_measured_value_violates` (and, exhaustively per
feature, by :func:`test_safety_every_feature_exhaustively`).
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.errors import RampgisError, RuleSetError
from rampgis.rules import (
    FEATURES,
    SUBFEATURES,
    FeatureRule,
    RuleSet,
    Status,
    Verdict,
    available_rule_sets,
    feature_of,
    judge,
    load_rules,
)

SHIPPED = ("ada2010", "caltrans", "prowag2023")

#: Every limit of every shipped rule set: feature -> (kind, limit, optional).
EXPECTED = {
    "caltrans": {
        "A": ("max", 7.7, False), "B": ("max", 1.7, False), "C": ("min", 49.75, False),
        "D": ("max", 9.2, False), "E": ("max", 9.2, False), "F": ("max", 1.7, False),
        "G": ("max", 5.2, False), "H": ("max", 5.2, False), "I": ("max", 1.7, False),
        "J": ("max", 1.7, False), "K": ("min", 49.75, False), "L": ("min", 49.75, False),
        "M": ("min", 47.75, True), "N": ("min", 35.75, True),
    },
    "ada2010": {
        "A": ("max", 8.33, False), "B": ("max", 2.08, False), "C": ("min", 36.0, False),
        "D": ("max", 10.0, False), "E": ("max", 10.0, False), "G": ("max", 5.0, False),
        "I": ("max", 2.08, False), "J": ("max", 2.08, False), "K": ("min", 36.0, False),
        "L": ("min", 36.0, False),
    },
    "prowag2023": {
        "A": ("max", 8.3, False), "B": ("max", 2.0, False), "C": ("min", 48.0, False),
        "D": ("max", 10.0, False), "E": ("max", 10.0, False), "G": ("max", 5.0, False),
        "I": ("max", 2.0, False), "J": ("max", 2.0, False), "K": ("min", 48.0, False),
        "L": ("min", 48.0, False), "N": ("min", 24.0, True),
    },
}

#: (rule set, feature) for every limit of every shipped rule set.
ALL_LIMITS = [(name, letter) for name in SHIPPED for letter in EXPECTED[name]]


def _subs(letter: str) -> list[str]:
    """Sub-measurement names of one feature letter, in form order."""
    return [s for s in SUBFEATURES if s[0] == letter]


def _clear_value(rule: FeatureRule, margin: float) -> float:
    """A value that passes *rule* by three margins (and by at least 1 unit)."""
    step = max(3.0 * margin, 1.0)
    return rule.max - step if rule.max is not None else rule.min + step


def _good(rules: RuleSet) -> dict[str, float]:
    """Every sub-measurement of the form, each clearly inside its limit where one exists."""
    values = {s: 99.0 for s in SUBFEATURES}  # features without a rule are never judged
    for letter, rule in rules.features.items():
        for s in _subs(letter):
            values[s] = _clear_value(rule, rules.margin(letter))
    return values


def _toml(tmp_path: Path, text: str, name: str = "custom.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def exact(tmp_path) -> RuleSet:
    """A rule set whose limits and margins are exact in binary: margin 10 on each limit."""
    return load_rules(_toml(tmp_path, (
        'name = "exact"\ntolerance_pct = 25\n'
        "[features.A]\nmax = 40\n"
        "[features.C]\nmin = 40\n"
        "[features.M]\nmin = 40\noptional = true\n"
    )))


# --------------------------------------------------------------------------- loading


def test_available_rule_sets():
    """The three shipped rule sets, sorted."""
    assert available_rule_sets() == ["ada2010", "caltrans", "prowag2023"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_limits_exact(name):
    """Every feature, limit, side (max/min) and optional flag of each shipped rule set."""
    rules = load_rules(name)
    assert rules.name == name
    assert rules.tolerance_pct == 5.0
    assert rules.source == f"rampgis/rules/{name}.toml"
    assert list(rules.features) == list(EXPECTED[name])
    for letter, (kind, limit, optional) in EXPECTED[name].items():
        rule = rules.features[letter]
        assert rule.feature == letter
        assert rule.optional is optional
        assert rule.description
        if kind == "max":
            assert rule.max == limit and rule.min is None and rule.unit == "pct"
        else:
            assert rule.min == limit and rule.max is None and rule.unit == "in"
        assert rule.limit == limit
        assert rules.margin(letter) == limit * 5.0 / 100.0


def test_shipped_titles():
    """Titles come from the files."""
    assert load_rules("caltrans").title == "Caltrans DOT CEM-5773ADE (2018 Standard Plans A88A)"
    assert load_rules("ada2010").title == "2010 ADA Standards, 405/406"
    assert load_rules("prowag2023").title == "PROWAG 2023, R304/R305"
    assert load_rules("caltrans").features["A"].description == "center ramp running slope"


def test_default_rule_set_is_caltrans():
    """``load_rules()`` is Caltrans."""
    assert load_rules().name == "caltrans"


@pytest.mark.parametrize(
    ("given_name", "expected"),
    [("caltrans", "caltrans"), ("Caltrans", "caltrans"), ("CALTRANS", "caltrans"),
     ("caltrans-cem5773ade", "caltrans"), ("Caltrans_CEM-5773ADE", "caltrans"),
     ("ada", "ada2010"), ("ADA", "ada2010"), ("ada-2010", "ada2010"), ("ada_2010", "ada2010"),
     ("prowag", "prowag2023"), ("PROWAG", "prowag2023"), ("prowag-2023", "prowag2023"),
     ("prowag2023", "prowag2023"), ("ada2010", "ada2010")],
)
def test_rule_set_names_and_aliases(given_name, expected):
    """Names are case-blind, ignore ``-`` and ``_``, and have short aliases."""
    rules = load_rules(given_name)
    assert rules.name == expected
    assert rules.source == f"rampgis/rules/{expected}.toml"


@pytest.mark.parametrize("name", ["nyc", "", "caltrans2", "ada2023"])
def test_unknown_rule_set(name):
    """An unknown name raises RuleSetError listing the shipped sets."""
    with pytest.raises(RuleSetError) as info:
        load_rules(name)
    assert str(info.value) == (
        f"unknown rule set {name!r}; choose one of ada2010, caltrans, prowag2023 "
        "or give a path to a .toml file"
    )
    assert isinstance(info.value, ValueError) and isinstance(info.value, RampgisError)


def test_missing_toml_path_is_an_unknown_name(tmp_path):
    """A .toml path that does not exist is taken as a name, and refused."""
    missing = tmp_path / "missing.toml"
    with pytest.raises(RuleSetError, match=re.escape(f"unknown rule set {missing!r}")):
        load_rules(missing)


def test_existing_non_toml_file_is_a_name(tmp_path):
    """Only files ending in .toml are read as rule sets."""
    p = _toml(tmp_path, 'name = "x"\n[features.A]\nmax = 1\n', name="rules.txt")
    with pytest.raises(RuleSetError, match="unknown rule set"):
        load_rules(p)


def test_custom_rule_file(tmp_path):
    """A file's fields land in the RuleSet; title, description and optional default."""
    p = _toml(tmp_path, 'name = "city"\ntolerance_pct = 0\n[features.A]\nmax = 8\n'
                        '[features.C]\nmin = 40\ndescription = "width"\noptional = true\n')
    rules = load_rules(p)
    assert rules == RuleSet(
        name="city", title="city", tolerance_pct=0.0, source=str(p),
        features={
            "A": FeatureRule(feature="A", description="", max=8.0),
            "C": FeatureRule(feature="C", description="width", min=40.0, optional=True),
        },
    )
    assert type(rules.features["A"].max) is float and type(rules.tolerance_pct) is float
    assert load_rules(str(p)) == rules
    assert judge({"A1": 7.9}, rules).status == Status.COMPLIANT


def test_custom_rule_file_title_and_missing_tolerance(tmp_path):
    """An explicit title is kept; without ``tolerance_pct`` the margin is 0."""
    p = _toml(tmp_path, 'name = "city"\ntitle = "City of X"\n[features.B]\nmax = 2\n')
    rules = load_rules(p)
    assert rules.title == "City of X" and rules.tolerance_pct == 0.0
    assert rules.margin("B") == 0.0
    assert judge({"B1": 2.0}, rules).status == Status.REVIEW  # exactly at a limit
    assert judge({"B1": 1.999}, rules).status == Status.COMPLIANT
    assert judge({"B1": 2.001}, rules).status == Status.NON_COMPLIANT


def test_rule_file_without_features(tmp_path):
    """A rule set without features judges every ramp compliant (nothing to violate)."""
    rules = load_rules(_toml(tmp_path, 'name = "empty"\n'))
    assert rules.features == {}
    assert judge({"A1": 50.0}, rules).status == Status.COMPLIANT


@pytest.mark.parametrize("tol", [0, 0.5, 49.99])
def test_tolerance_accepted(tmp_path, tol):
    """Tolerances in [0, 50) are accepted."""
    rules = load_rules(_toml(tmp_path, f'name = "x"\ntolerance_pct = {tol}\n'))
    assert rules.tolerance_pct == float(tol)


@pytest.mark.parametrize("tol", [50, 50.0, 75, -0.5, -1])
def test_tolerance_refused(tmp_path, tol):
    """Tolerances outside [0, 50) are refused with the value in the message."""
    p = _toml(tmp_path, f'name = "x"\ntolerance_pct = {tol}\n')
    with pytest.raises(RuleSetError) as info:
        load_rules(p)
    assert str(info.value) == f"{p}: tolerance_pct must be in [0, 50), got {float(tol)}"


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('name = "x"\n[features.A]\nmax = 1\nmin = 2\n',
         "feature A needs exactly one of max/min"),
        ('name = "x"\n[features.B]\ndescription = "no limit"\n',
         "feature B needs exactly one of max/min"),
        ('name = "x"\n[features.O]\nmax = 1\n', "unknown feature 'O'"),
        ('name = "x"\n[features.a]\nmax = 1\n', "unknown feature 'a'"),
        ('title = "no name"\n', "missing key 'name'"),
        ('name = "x"\n[features.A]\nmax = "steep"\n',
         "could not convert string to float: 'steep'"),
        ('name = "x"\ntolerance_pct = "five"\n', "could not convert string to float: 'five'"),
    ],
)
def test_malformed_rule_files(tmp_path, body, message):
    """Each malformed file raises RuleSetError prefixed by its path, once."""
    p = _toml(tmp_path, body)
    with pytest.raises(RuleSetError) as info:
        load_rules(p)
    assert str(info.value) == f"{p}: {message}"


def test_type_errors_become_rule_set_errors(tmp_path):
    """A limit of the wrong type is a RuleSetError, chained to the TypeError."""
    p = _toml(tmp_path, 'name = "x"\n[features.A]\nmax = [1, 2]\n')
    with pytest.raises(RuleSetError) as info:
        load_rules(p)
    assert str(info.value).startswith(f"{p}: float() argument must be")
    assert isinstance(info.value.__cause__, TypeError)


def test_invalid_toml(tmp_path):
    """Invalid TOML is a RuleSetError naming the file."""
    p = _toml(tmp_path, "name = \n")
    with pytest.raises(RuleSetError) as info:
        load_rules(p)
    assert str(info.value).startswith(f"{p}: not valid TOML: ")
    assert len(str(info.value)) > len(f"{p}: not valid TOML: ")


# --------------------------------------------------------------------------- pieces


def test_status_values():
    """The four statuses of DESIGN.md."""
    assert [s.value for s in Status] == ["compliant", "non_compliant", "review", "qc_failed"]


def test_features_and_subfeatures():
    """Letters A..N; sub-measurement names in form order, each of a known letter."""
    assert "".join(FEATURES) == "ABCDEFGHIJKLMN"
    assert len(SUBFEATURES) == 35 and len(set(SUBFEATURES)) == 35
    assert [feature_of(s) for s in SUBFEATURES] == [s[0] for s in SUBFEATURES]


@pytest.mark.parametrize(("name", "letter"), [("A1", "A"), ("B3", "B"), ("N2", "N"), ("L9", "L")])
def test_feature_of(name, letter):
    """The letter of a sub-measurement name."""
    assert feature_of(name) == letter


@pytest.mark.parametrize("name", ["A", "O1", "a1", "A12", "", "1A", " A1", "A1 ", "AA1"])
def test_feature_of_refuses(name):
    """Anything but one letter A..N and one digit is refused."""
    with pytest.raises(RuleSetError) as info:
        feature_of(name)
    assert str(info.value) == f"not a CEM-5773ADE sub-measurement name: {name!r}"


def test_feature_rule_limit_and_unit():
    """``limit`` and ``unit`` follow the side of the limit."""
    slope = FeatureRule("A", "slope", max=7.7)
    width = FeatureRule("C", "width", min=49.75)
    assert (slope.limit, slope.unit) == (7.7, "pct")
    assert (width.limit, width.unit) == (49.75, "in")
    zero = FeatureRule("B", "flat", max=0.0)
    assert (zero.limit, zero.unit) == (0.0, "pct")


def test_margin_is_absolute(tmp_path):
    """The margin is |limit| * tolerance / 100, also for a negative limit."""
    rules = load_rules(_toml(tmp_path, 'name = "x"\ntolerance_pct = 10\n'
                                       "[features.A]\nmax = -10\n[features.C]\nmin = 40\n"))
    assert rules.margin("A") == 1.0
    assert rules.margin("C") == 4.0


# --------------------------------------------------------------------------- judge, exact


def test_exact_max_limit_both_sides(exact):
    """Max feature, limit 40, margin 10: every side of the limit and of the margin."""
    base = {"C1": 100.0, "M1": 100.0}
    cases = [  # value, status, feature pass, in review
        (29.0, Status.COMPLIANT, True, False),
        (np.nextafter(30.0, 0.0), Status.COMPLIANT, True, False),
        (30.0, Status.REVIEW, True, True),  # margin edge, passing side
        (35.0, Status.REVIEW, True, True),
        (np.nextafter(40.0, 0.0), Status.REVIEW, True, True),
        (40.0, Status.REVIEW, True, True),  # at the limit: passes, too close to call
        (np.nextafter(40.0, 99.0), Status.REVIEW, False, True),
        (45.0, Status.REVIEW, False, True),
        (50.0, Status.REVIEW, False, True),  # margin edge, failing side
        (np.nextafter(50.0, 99.0), Status.NON_COMPLIANT, False, False),
        (51.0, Status.NON_COMPLIANT, False, False),
        (-51.0, Status.NON_COMPLIANT, False, False),  # slopes are unsigned
        (-45.0, Status.REVIEW, False, True),
        (-29.0, Status.COMPLIANT, True, False),
    ]
    for value, status, passed, review in cases:
        v = judge(base | {"A1": value}, exact)
        assert v.status == status, value
        assert v.feature_pass["A"] is passed, value
        assert v.worst["A"] == abs(value), value
        assert v.failed_features == ([] if passed else ["A"]), value
        assert v.review_features == (["A"] if review else []), value
        assert v.unmeasured_features == []
        if review:
            assert v.reasons == [f"A={abs(value):.2f} within 25% of 40"], value
        else:
            assert v.reasons == [], value


def test_exact_min_limit_both_sides(exact):
    """Min feature, limit 40, margin 10: every side of the limit and of the margin."""
    base = {"A1": 0.0, "M1": 100.0}
    cases = [
        (51.0, Status.COMPLIANT, True, False),
        (np.nextafter(50.0, 99.0), Status.COMPLIANT, True, False),
        (50.0, Status.REVIEW, True, True),
        (45.0, Status.REVIEW, True, True),
        (40.0, Status.REVIEW, True, True),
        (np.nextafter(40.0, 0.0), Status.REVIEW, False, True),
        (35.0, Status.REVIEW, False, True),
        (30.0, Status.REVIEW, False, True),
        (np.nextafter(30.0, 0.0), Status.NON_COMPLIANT, False, False),
        (29.0, Status.NON_COMPLIANT, False, False),
        (-60.0, Status.NON_COMPLIANT, False, False),  # lengths keep their sign
    ]
    for value, status, passed, review in cases:
        v = judge(base | {"C1": value}, exact)
        assert v.status == status, value
        assert v.feature_pass["C"] is passed, value
        assert v.worst["C"] == value, value
        assert v.failed_features == ([] if passed else ["C"]), value
        assert v.review_features == (["C"] if review else []), value


def test_exact_optional_feature_is_judged_when_measured(exact):
    """An optional feature is judged like any other once measured."""
    base = {"A1": 0.0, "C1": 100.0}
    assert judge(base | {"M1": 60.0}, exact).status == Status.COMPLIANT
    assert judge(base | {"M1": 45.0}, exact).status == Status.REVIEW
    v = judge(base | {"M1": 20.0, "M2": 60.0}, exact)
    assert v.status == Status.NON_COMPLIANT and v.failed_features == ["M"]
    assert v.worst["M"] == 20.0


def test_optional_feature_partly_measured(exact):
    """Values measured of an optional feature count when they fail or are near the limit."""
    base = {"A1": 0.0, "C1": 100.0}
    fine = judge(base | {"M1": 60.0, "M2": None}, exact)
    assert fine.status == Status.COMPLIANT
    assert fine.feature_pass["M"] is None and fine.worst["M"] is None
    assert fine.unmeasured_features == [] and fine.reasons == []
    bad = judge(base | {"M1": 20.0, "M2": None}, exact)
    assert bad.status == Status.NON_COMPLIANT and bad.failed_features == ["M"]
    assert bad.feature_pass["M"] is False and bad.worst["M"] == 20.0
    near = judge(base | {"M1": float("nan"), "M2": 45.0}, exact)
    assert near.status == Status.REVIEW and near.review_features == ["M"]
    assert near.feature_pass["M"] is True and near.worst["M"] == 45.0
    edge = judge(base | {"M1": None, "M2": 50.0}, exact)
    assert edge.status == Status.REVIEW and edge.review_features == ["M"]
    clear = judge(base | {"M1": None, "M2": np.nextafter(50.0, 99.0)}, exact)
    assert clear.status == Status.COMPLIANT and clear.feature_pass["M"] is None


def test_optional_max_feature_partly_measured(tmp_path):
    """The same for an optional slope (limit 40, margin 10), judged unsigned."""
    rules = load_rules(_toml(tmp_path, 'name = "x"\ntolerance_pct = 25\n'
                                       "[features.F]\nmax = 40\noptional = true\n"))
    cases = [  # F1, status, pass
        (20.0, Status.COMPLIANT, None),
        (np.nextafter(30.0, 0.0), Status.COMPLIANT, None),
        (30.0, Status.REVIEW, True),
        (40.0, Status.REVIEW, True),
        (45.0, Status.REVIEW, False),
        (-45.0, Status.REVIEW, False),
        (60.0, Status.NON_COMPLIANT, False),
        (-60.0, Status.NON_COMPLIANT, False),
    ]
    for value, status, passed in cases:
        v = judge({"F1": value, "F2": None}, rules)
        assert v.status == status, value
        assert v.feature_pass["F"] is passed, value
        assert v.worst["F"] == (None if passed is None else abs(value)), value
        assert v.unmeasured_features == [], value


def test_required_feature_partly_measured_stays_unmeasured(exact):
    """A required feature with a missing sub-measurement is unmeasured, whatever the rest."""
    for other in (100.0, 45.0, 5.0):
        v = judge({"A1": 0.0, "C1": other, "C2": None, "M1": 100.0}, exact)
        assert v.status == Status.REVIEW, other
        assert v.unmeasured_features == ["C"] and v.feature_pass["C"] is None
        assert v.worst["C"] is None and v.failed_features == []
        assert v.reasons == ["C not measured"]


# --------------------------------------------------------------------------- judge, shipped


@pytest.mark.parametrize(("name", "letter"), ALL_LIMITS)
def test_every_limit_both_sides(name, letter):
    """For every limit of every rule set: at, just inside, just outside, within/beyond margin."""
    rules = load_rules(name)
    rule = rules.features[letter]
    limit, margin = rule.limit, rules.margin(letter)
    assert margin > 0
    sign = 1.0 if rule.max is not None else -1.0  # +: towards failing
    out = np.inf if rule.max is not None else -np.inf
    cases = [  # value, status, pass
        (limit - sign * 1.5 * margin, Status.COMPLIANT, True),
        (limit - sign * 0.5 * margin, Status.REVIEW, True),
        (np.nextafter(limit, -out), Status.REVIEW, True),
        (limit, Status.REVIEW, True),
        (np.nextafter(limit, out), Status.REVIEW, False),
        (limit + sign * 0.5 * margin, Status.REVIEW, False),
        (limit + sign * 0.99 * margin, Status.REVIEW, False),
        (limit + sign * 1.01 * margin, Status.NON_COMPLIANT, False),
        (limit + sign * 1.5 * margin, Status.NON_COMPLIANT, False),
        (limit + sign * 10 * margin, Status.NON_COMPLIANT, False),
    ]
    for sub in _subs(letter):
        for value, status, passed in cases:
            v = judge(_good(rules) | {sub: float(value)}, rules)
            assert v.status == status, (sub, value)
            assert v.feature_pass[letter] is passed, (sub, value)
            assert v.worst[letter] == float(value), (sub, value)
            assert v.failed_features == ([] if passed else [letter]), (sub, value)
            assert v.review_features == ([letter] if status == Status.REVIEW else [])
            assert v.rules == name


@pytest.mark.parametrize(("name", "letter"), ALL_LIMITS)
def test_sign_of_values(name, letter):
    """Slopes are judged unsigned; lengths are not."""
    rules = load_rules(name)
    rule = rules.features[letter]
    sub = _subs(letter)[0]
    bad = 3 * rule.limit
    if rule.max is not None:
        v = judge(_good(rules) | {sub: -bad}, rules)
        assert v.status == Status.NON_COMPLIANT and v.worst[letter] == bad
        ok = judge(_good(rules) | {s: -0.5 * rule.limit for s in _subs(letter)}, rules)
        assert ok.status == Status.COMPLIANT and ok.worst[letter] == 0.5 * rule.limit
    else:
        v = judge(_good(rules) | {sub: -bad}, rules)
        assert v.status == Status.NON_COMPLIANT and v.worst[letter] == -bad


@pytest.mark.parametrize("name", SHIPPED)
def test_good_ramp_is_compliant(name):
    """Clear values everywhere: compliant, every feature passing, nothing reported."""
    rules = load_rules(name)
    v = judge(_good(rules), rules)
    assert isinstance(v, Verdict)
    assert v.status == Status.COMPLIANT and v.rules == name
    assert v.feature_pass == {letter: True for letter in EXPECTED[name]}
    assert v.failed_features == v.review_features == v.unmeasured_features == v.reasons == []
    assert set(v.worst) == set(EXPECTED[name])


def test_unregulated_features_are_never_judged():
    """ADA has no F, H, M, N: any value there, even absurd, leaves the ramp compliant."""
    rules = load_rules("ada2010")
    values = _good(rules) | {"F1": 50.0, "H2": -80.0, "M1": 0.0, "N2": None}
    v = judge(values, rules)
    assert v.status == Status.COMPLIANT
    assert not {"F", "H", "M", "N"} & set(v.feature_pass)


def test_worst_submeasurement_max_feature():
    """A slope feature is as bad as its largest |value|, wherever it is."""
    rules = load_rules("caltrans")
    for bad in ("A1", "A2", "A3"):
        values = _good(rules) | {"A1": 6.0, "A2": 5.0, "A3": 4.0} | {bad: 9.0}
        v = judge(values, rules)
        assert v.status == Status.NON_COMPLIANT and v.failed_features == ["A"]
        assert v.worst["A"] == 9.0 and v.feature_pass["A"] is False
    v = judge(_good(rules) | {"A1": 2.0, "A2": -6.5, "A3": 6.0}, rules)
    assert v.worst["A"] == 6.5 and v.status == Status.COMPLIANT


def test_worst_submeasurement_min_feature():
    """A length feature is as bad as its smallest value, wherever it is."""
    rules = load_rules("caltrans")
    for bad in ("C1", "C2", "C3"):
        values = _good(rules) | {"C1": 60.0, "C2": 70.0, "C3": 65.0} | {bad: 40.0}
        v = judge(values, rules)
        assert v.status == Status.NON_COMPLIANT and v.failed_features == ["C"]
        assert v.worst["C"] == 40.0 and v.feature_pass["C"] is False
    v = judge(_good(rules) | {"C1": 80.0, "C2": 55.0, "C3": 60.0}, rules)
    assert v.worst["C"] == 55.0 and v.status == Status.COMPLIANT


def test_verdict_lists_and_reasons_in_rule_order():
    """Failed, review and unmeasured features are listed in form order, with reasons."""
    rules = load_rules("caltrans")
    values = _good(rules) | {"A2": 9.0, "B1": 1.72, "C3": 30.0, "K1": 49.75, "L1": None,
                             "J2": float("nan")}
    v = judge(values, rules)
    assert v.status == Status.NON_COMPLIANT
    assert v.failed_features == ["A", "B", "C"]
    assert v.review_features == ["B", "K"]
    assert v.unmeasured_features == ["J", "L"]
    assert v.reasons == ["B=1.72 within 5% of 1.7", "J not measured",
                         "K=49.75 within 5% of 49.75", "L not measured"]
    assert v.feature_pass["J"] is None and v.feature_pass["L"] is None
    assert v.worst["J"] is None and v.worst["L"] is None
    assert v.feature_pass["K"] is True and v.feature_pass["B"] is False


def test_non_compliant_beats_review_and_unmeasured():
    """A failure beyond the margin decides, whatever else is near a limit or missing."""
    rules = load_rules("caltrans")
    v = judge(_good(rules) | {"A1": None, "B1": 1.7, "L2": 10.0}, rules)
    assert v.status == Status.NON_COMPLIANT
    assert v.failed_features == ["L"] and v.unmeasured_features == ["A"]
    assert v.review_features == ["B"]


def test_review_within_margin_both_sides():
    """Caltrans: 7.6 and 7.8 are within 5 % of 7.7; 48.0 fails 49.75 by under 2.4875 in."""
    rules = load_rules("caltrans")
    for a, passed in ((7.6, True), (7.8, False)):
        v = judge(_good(rules) | {"A1": a}, rules)
        assert v.status == Status.REVIEW and v.review_features == ["A"]
        assert v.feature_pass["A"] is passed
        assert v.reasons == [f"A={a:.2f} within 5% of 7.7"]
    v = judge(_good(rules) | {"C1": 48.0}, rules)
    assert v.status == Status.REVIEW and v.failed_features == ["C"]
    assert v.reasons == ["C=48.00 within 5% of 49.75"]


@pytest.mark.parametrize("missing", [None, float("nan"), float("inf"), float("-inf"), "7.0"])
def test_unmeasured_required_feature_is_review(missing):
    """None, NaN, infinities and non-numbers are not measurements."""
    rules = load_rules("caltrans")
    v = judge(_good(rules) | {"L1": missing}, rules)
    assert v.status == Status.REVIEW
    assert v.unmeasured_features == ["L"] and v.reasons == ["L not measured"]
    assert v.feature_pass["L"] is None and v.worst["L"] is None


def test_absent_features_are_unmeasured():
    """A feature with no value at all is unmeasured; optional ones are not reported."""
    rules = load_rules("caltrans")
    v = judge({}, rules)
    assert v.status == Status.REVIEW
    required = [f for f, (_, _, opt) in EXPECTED["caltrans"].items() if not opt]
    assert v.unmeasured_features == required
    assert v.reasons == [f"{f} not measured" for f in required]
    assert v.feature_pass == {f: None for f in FEATURES}
    assert v.worst == {f: None for f in FEATURES}


def test_optional_feature_unmeasured_is_fine():
    """Caltrans M and N may be missing."""
    rules = load_rules("caltrans")
    v = judge(_good(rules) | {"M1": None, "M2": None, "N1": None, "N2": None}, rules)
    assert v.status == Status.COMPLIANT
    assert v.unmeasured_features == [] and v.reasons == []
    assert v.feature_pass["M"] is None and v.feature_pass["N"] is None


def test_numeric_types_are_measurements():
    """ints, numpy floats and numpy ints are measured values like Python floats."""
    rules = load_rules("caltrans")
    for value in (9, np.float32(9.0), np.float64(9.0), np.int64(9)):
        v = judge(_good(rules) | {"A1": value}, rules)
        assert v.status == Status.NON_COMPLIANT and v.worst["A"] == 9.0, type(value)
    for value in (np.float32(10.0), np.int32(10)):
        v = judge(_good(rules) | {"M1": value, "M2": value}, rules)
        assert v.status == Status.NON_COMPLIANT and v.failed_features == ["M"], type(value)


def test_other_keys_are_ignored():
    """Keys that are not sub-measurement names are skipped, wherever they are."""
    rules = load_rules("caltrans")
    values = {"ramp_id": "x", "a1": 99.0, "A": 99.0, "A12": 99.0, "status": None}
    values |= _good(rules)
    v = judge(values, rules)
    assert v.status == Status.COMPLIANT and v.worst["A"] == _good(rules)["A1"]


def test_any_digit_counts_for_its_feature():
    """A sub-measurement name with any digit is a value of its feature."""
    rules = load_rules("caltrans")
    v = judge(_good(rules) | {"A9": 9.0}, rules)
    assert v.status == Status.NON_COMPLIANT and v.worst["A"] == 9.0


def test_qc_failed_wins():
    """QC failure gives qc_failed whatever the values; its reasons come first."""
    rules = load_rules("caltrans")
    v = judge(_good(rules), rules, qc_pass=False, qc_reasons=["density 80 pts/m2"])
    assert v.status == Status.QC_FAILED and v.reasons == ["density 80 pts/m2"]
    v = judge(_good(rules) | {"A1": 20.0, "L1": None}, rules, qc_pass=False,
              qc_reasons=iter(["a", "b"]))
    assert v.status == Status.QC_FAILED
    assert v.reasons == ["a", "b", "L not measured"]
    assert v.failed_features == ["A"]
    v = judge({}, rules, qc_pass=False)
    assert v.status == Status.QC_FAILED and v.reasons[0] == "A not measured"


def test_qc_reasons_ignored_when_qc_passes():
    """Reasons given with a passing QC are not reasons of the verdict."""
    rules = load_rules("caltrans")
    v = judge(_good(rules), rules, qc_pass=True, qc_reasons=["noise"])
    assert v.status == Status.COMPLIANT and v.reasons == []


# --------------------------------------------------------------------------- lower bounds


def test_lower_bound_passes_a_minimum_only_when_clear():
    """A bound stands in for a missing minimum only beyond limit + margin."""
    rules = load_rules("caltrans")
    values = _good(rules) | {"L2": None}
    assert judge(values, rules).status == Status.REVIEW
    clear = judge(values, rules, lower_bounds={"L2": 80.0})
    assert clear.status == Status.COMPLIANT and clear.feature_pass["L"] is True
    assert clear.worst["L"] == min(80.0, values["L1"])
    near = judge(values, rules, lower_bounds={"L2": 50.0})
    assert near.status == Status.REVIEW and near.unmeasured_features == ["L"]


def test_lower_bound_exact_edge(exact):
    """Limit 40, margin 10: a bound of exactly 50 is not enough, just above is."""
    base = {"A1": 0.0, "C1": None, "M1": 100.0}
    at = judge(base, exact, lower_bounds={"C1": 50.0})
    assert at.status == Status.REVIEW and at.unmeasured_features == ["C"]
    above = judge(base, exact, lower_bounds={"C1": np.nextafter(50.0, 99.0)})
    assert above.status == Status.COMPLIANT and above.worst["C"] == np.nextafter(50.0, 99.0)
    assert judge(base, exact, lower_bounds={"C1": 90}).worst["C"] == 90.0


def test_lower_bound_never_overrides_or_helps_a_maximum():
    """A bound replaces only a missing value of a min feature, and only a finite bound."""
    rules = load_rules("caltrans")
    v = judge(_good(rules) | {"A1": None}, rules, lower_bounds={"A1": 1.0})
    assert v.status == Status.REVIEW and v.unmeasured_features == ["A"]
    measured = judge(_good(rules) | {"L2": 30.0}, rules, lower_bounds={"L2": 80.0})
    assert measured.status == Status.NON_COMPLIANT and measured.worst["L"] == 30.0
    for bound in (None, float("nan"), float("inf"), "80"):
        v = judge(_good(rules) | {"L2": None}, rules, lower_bounds={"L2": bound})
        assert v.status == Status.REVIEW and v.unmeasured_features == ["L"], bound
    other = judge(_good(rules) | {"L2": None}, rules, lower_bounds={"L1": 80.0})
    assert other.status == Status.REVIEW


def test_lower_bound_for_unregulated_feature():
    """A bound for a feature the rule set lacks changes nothing."""
    rules = load_rules("ada2010")
    v = judge(_good(rules) | {"M1": None}, rules, lower_bounds={"M1": 80.0})
    assert v.status == Status.COMPLIANT and "M" not in v.feature_pass


# --------------------------------------------------------------------------- safety


def _rule_sets() -> list[RuleSet]:
    """The shipped rule sets plus one without tolerance (margin 0)."""
    shipped = [load_rules(name) for name in SHIPPED]
    cal = shipped[1]
    strict = RuleSet("strict", "strict", 0.0, dict(cal.features), "test")
    return [*shipped, strict]


RULE_SETS = _rule_sets()


def _violates(value, rule: FeatureRule) -> bool:
    """Whether a *measured* value (a finite real) violates *rule* by any amount."""
    x = float(value)
    return abs(x) > rule.max if rule.max is not None else x < rule.min


def _is_measured(value) -> bool:
    return (not isinstance(value, (str, bool)) and value is not None
            and isinstance(value, (int, float, np.floating, np.integer))
            and math.isfinite(float(value)))


#: How a drawn value sits relative to a limit (see :func:`_place`).
_POSITION = st.tuples(
    st.sampled_from(["clear", "clear", "limit", "ulp_out", "ulp_in", "edge_out", "edge_in",
                     "zero", "rel", "rel", "missing", "nan", "inf"]),
    st.floats(-3.0, 3.0),
    st.booleans(),
    st.sampled_from(["float", "float", "np64", "np32", "int"]),
)


def _place(position, rule: FeatureRule, margin: float):
    """The value *position* describes for *rule*: near its limit or margin, any numeric type.

    ``rel`` is ``t`` margins (at least 1 % of the limit) from the limit towards failing.
    """
    where, t, negate, kind = position
    if where in ("missing", "nan", "inf"):
        return {"missing": None, "nan": math.nan, "inf": math.inf}[where]
    limit = rule.limit
    out = math.inf if rule.max is not None else -math.inf
    sign = 1.0 if rule.max is not None else -1.0
    x = {
        "limit": limit,
        "ulp_out": math.nextafter(limit, out),
        "ulp_in": math.nextafter(limit, -out),
        "edge_out": limit + sign * margin,
        "edge_in": limit - sign * margin,
        "zero": 0.0,
        "clear": _clear_value(rule, margin),
        "rel": limit + sign * t * max(margin, abs(limit) * 0.01),
    }[where]
    if rule.max is not None and negate:
        x = -x
    if kind == "np64":
        return np.float64(x)
    if kind == "np32":
        return np.float32(x)
    if kind == "int":
        return int(round(x))
    return x


@st.composite
def _ramp(draw):
    """A rule set, clear values with some replaced near limits or missing, and lower bounds."""
    rules = draw(st.sampled_from(RULE_SETS))
    values: dict[str, object] = _good(rules)
    changed = draw(st.dictionaries(st.sampled_from(SUBFEATURES), _POSITION, max_size=8))
    for sub, position in changed.items():
        rule = rules.features.get(sub[0])
        if rule is None:  # not regulated: any value, never judged
            values[sub] = position[1] * 100.0
        else:
            values[sub] = _place(position, rule, rules.margin(sub[0]))
    for letter in draw(st.sets(st.sampled_from(sorted(rules.features)), max_size=2)):
        values[draw(st.sampled_from(_subs(letter)))] = None  # partly measured features
    bounds = draw(st.dictionaries(st.sampled_from(SUBFEATURES), st.floats(0, 200), max_size=4))
    return rules, values, bounds


@st.composite
def _ramp_with_a_violation(draw):
    """As :func:`_ramp`, with one measured value violating its limit by some amount."""
    rules, values, bounds = draw(st.one_of(_ramp(), st.sampled_from(RULE_SETS).map(
        lambda r: (r, _good(r), {}))))
    sub = draw(st.sampled_from(_subs(draw(st.sampled_from(sorted(rules.features))))))
    rule = rules.features[sub[0]]
    margin = rules.margin(sub[0])
    out = math.inf if rule.max is not None else -math.inf
    sign = 1.0 if rule.max is not None else -1.0
    where, f = draw(st.tuples(st.sampled_from(["ulp", "within", "beyond"]), st.floats(0.0, 1.0)))
    excess = {"ulp": 0.0, "within": f * margin, "beyond": (1.0 + 9.0 * f) * max(margin, 0.01)}
    x = math.nextafter(rule.limit + sign * excess[where], out)
    kind = draw(st.sampled_from(["float", "float", "np64", "np32", "int"]))
    if kind == "np64":
        x = np.float64(x)
    elif kind == "np32":
        x = np.float32(x)
        while not _violates(x, rule):  # float32 rounding may land back on the limit
            x = np.nextafter(x, np.float32(out))
    elif kind == "int":
        x = math.floor(rule.limit) + 1 if rule.max is not None else math.ceil(rule.limit) - 1
    if rule.max is not None and draw(st.booleans()):
        x = -x
    values[sub] = x
    siblings = [s for s in _subs(sub[0]) if s != sub]
    if siblings and draw(st.booleans()):  # the feature only partly measured
        values[draw(st.sampled_from(siblings))] = draw(st.sampled_from([None, math.nan]))
    assert _violates(x, rule)
    return rules, values, bounds, sub


def _assert_safe(verdict: Verdict, rules: RuleSet, values: dict) -> None:
    if verdict.status != Status.COMPLIANT:
        return
    for sub, value in values.items():
        rule = rules.features.get(sub[0])
        if rule is not None and _is_measured(value):
            assert not _violates(value, rule), (
                f"{rules.name}: compliant although {sub}={value!r} violates {rule}"
            )


@settings(max_examples=250, derandomize=True, deadline=None, database=None)
@given(_ramp_with_a_violation())
def test_safety_no_compliant_while_a_measured_value_violates(case):
    """Safety: no ramp is ever judged compliant while any measured value violates a limit.

    Over every rule set (the shipped ones and one without margin) and every feature:
    when a finite value measured for a feature of the rule set violates its limit by
    any amount (|slope| above a ``max``, length below a ``min``; by one ulp, within
    the tolerance margin or beyond it), the status is not ``compliant`` and the
    feature does not pass, whatever else is near a limit, missing (also of the same
    feature), of another numeric type, or given as a lower bound.
    """
    rules, values, bounds, sub = case
    verdict = judge(values, rules, lower_bounds=bounds)
    assert verdict.status != Status.COMPLIANT, (rules.name, sub, values[sub])
    assert verdict.feature_pass[sub[0]] is not True
    _assert_safe(verdict, rules, values)


@settings(max_examples=200, derandomize=True, deadline=None, database=None)
@given(_ramp())
def test_safety_random_ramps(case):
    """The safety property on ramps with values around every limit, violating or not."""
    rules, values, bounds = case
    _assert_safe(judge(values, rules, lower_bounds=bounds), rules, values)


@pytest.mark.parametrize("rules", RULE_SETS, ids=[r.name for r in RULE_SETS])
def test_safety_every_feature_exhaustively(rules):
    """The safety property for each sub-measurement, excess, numeric type and missing sibling."""
    for letter, rule in rules.features.items():
        margin = rules.margin(letter)
        out = math.inf if rule.max is not None else -math.inf
        sign = 1.0 if rule.max is not None else -1.0
        for sub in _subs(letter):
            siblings = [None] + [s for s in _subs(letter) if s != sub]
            for excess in (0.0, 0.5 * margin, margin, 2.0 * margin + 0.5):
                x = math.nextafter(rule.limit + sign * excess, out)
                x32 = np.float32(x)
                if not _violates(x32, rule):
                    x32 = np.nextafter(x32, np.float32(out))
                typed = [x, np.float64(x), x32]
                if rule.max is not None:
                    typed += [-x, math.floor(rule.limit) + 1]
                else:
                    typed += [math.ceil(rule.limit) - 1]
                for value in typed:
                    assert _violates(value, rule)
                    for sibling in siblings:
                        values = _good(rules) | {sub: value}
                        if sibling is not None:
                            values[sibling] = None
                        verdict = judge(values, rules)
                        assert verdict.status != Status.COMPLIANT, (letter, sub, value, sibling)
                        assert verdict.feature_pass[letter] is not True


@settings(max_examples=100, derandomize=True, deadline=None, database=None)
@given(_ramp())
def test_compliant_only_when_every_required_feature_is_clear(case):
    """Compliant means every required feature measured and clear of its limit by the margin."""
    rules, values, bounds = case
    verdict = judge(values, rules, lower_bounds=bounds)
    if verdict.status != Status.COMPLIANT:
        return
    for letter, rule in rules.features.items():
        worst = verdict.worst[letter]
        if worst is None:
            assert rule.optional
            continue
        assert verdict.feature_pass[letter] is True
        assert abs(worst - rule.limit) > rules.margin(letter)
