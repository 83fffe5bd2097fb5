import pytest

from rampgis.errors import RuleSetError
from rampgis.rules import SUBFEATURES, Status, available_rule_sets, judge, load_rules


def _good():
    v = {k: 1.0 for k in SUBFEATURES}
    for k in ("A1", "A2", "A3"):
        v[k] = 6.0
    for k in ("C1", "C2", "C3", "K1", "K2", "K3", "L1", "L2", "L3", "M1", "M2"):
        v[k] = 60.0
    for k in ("D1", "E1"):
        v[k] = 7.0
    v["N1"] = v["N2"] = 40.0
    return v


def test_shipped_rule_sets():
    assert available_rule_sets() == ["ada2010", "caltrans", "prowag2023"]
    cal = load_rules("caltrans")
    assert cal.features["A"].max == 7.7 and cal.features["C"].min == 49.75
    assert load_rules("ADA").name == "ada2010"


def test_compliant_and_worst_submeasurement():
    rules = load_rules("caltrans")
    assert judge(_good(), rules).status == Status.COMPLIANT
    v = _good()
    v["A2"] = 9.0  # one bad sub-measurement fails the feature
    verdict = judge(v, rules)
    assert verdict.status == Status.NON_COMPLIANT and verdict.failed_features == ["A"]
    assert verdict.worst["A"] == 9.0


def test_signed_slopes_are_unsigned():
    v = _good()
    v["B1"] = -2.5
    assert judge(v, load_rules("caltrans")).feature_pass["B"] is False


def test_review_band_both_sides():
    rules = load_rules("caltrans")
    for a in (7.6, 7.8):  # within 5 % of 7.7 on either side
        v = _good()
        v["A1"] = a
        verdict = judge(v, rules)
        assert verdict.status == Status.REVIEW, a
        assert "A" in verdict.review_features
    v = _good()
    v["C1"] = 48.0  # fails 49.75 by less than 2.49 in
    assert judge(v, rules).status == Status.REVIEW


def test_unmeasured_required_feature_is_review_not_compliant():
    v = _good()
    v["L1"] = None
    verdict = judge(v, load_rules("caltrans"))
    assert verdict.status == Status.REVIEW and "L" in verdict.unmeasured_features
    v["L1"] = float("nan")
    assert judge(v, load_rules("caltrans")).status == Status.REVIEW


def test_optional_feature_unmeasured_is_fine():
    v = _good()
    v["M1"] = v["M2"] = v["N1"] = v["N2"] = None
    assert judge(v, load_rules("caltrans")).status == Status.COMPLIANT


def test_qc_failed_wins():
    verdict = judge(
        _good(), load_rules("caltrans"), qc_pass=False, qc_reasons=["density 80 pts/m2"]
    )
    assert verdict.status == Status.QC_FAILED and verdict.reasons[0].startswith("density")


def test_unknown_and_malformed(tmp_path):
    with pytest.raises(RuleSetError, match="unknown rule set"):
        load_rules("nyc")
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[features.A]\nmax = 1\nmin = 2\n')
    with pytest.raises(RuleSetError, match="exactly one of max/min"):
        load_rules(bad)
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    with pytest.raises(RuleSetError, match="not valid TOML"):
        load_rules(broken)


def test_custom_rule_file(tmp_path):
    p = tmp_path / "city.toml"
    p.write_text('name = "city"\ntolerance_pct = 0\n[features.A]\nmax = 8.0\n')
    rules = load_rules(p)
    assert judge({"A1": 7.9}, rules).status == Status.COMPLIANT


def test_lower_bound_passes_a_minimum_only_when_clear():
    rules = load_rules("caltrans")
    v = _good()
    v["L2"] = None
    assert judge(v, rules).status == Status.REVIEW
    clear = judge(v, rules, lower_bounds={"L2": 80.0})
    assert clear.status == Status.COMPLIANT and clear.feature_pass["L"] is True
    # a bound near the limit says nothing: still review, never compliant
    assert judge(v, rules, lower_bounds={"L2": 50.0}).status == Status.REVIEW
    # a bound never helps a maximum
    v = _good()
    v["A1"] = None
    assert judge(v, rules, lower_bounds={"A1": 1.0}).status == Status.REVIEW
