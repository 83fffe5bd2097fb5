"""Score calibration: monotone, keeps the ranking, threshold reaches the precision."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.detect.calibrate import Calibration, fit_calibration, precision_recall_curve
from rampgis.detect.metrics import average_precision
from rampgis.errors import InputDataError


def _data(seed: int, n: int = 400):
    rng = np.random.default_rng(seed)
    y = rng.random(n) < 0.4
    s = np.clip(np.where(y, rng.normal(0.6, 0.12, n), rng.normal(0.38, 0.1, n)), 0.0, 1.0)
    return s, y


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_calibration_is_strictly_monotone_and_keeps_ap(seed):
    s, y = _data(seed)
    cal = fit_calibration(s, y)
    grid = np.linspace(-0.5, 1.5, 2001)
    assert np.all(np.diff(cal(grid)) > 0)
    order = np.argsort(-s, kind="stable")
    c = cal(s)
    order_c = np.argsort(-c, kind="stable")
    assert average_precision(y[order], int(y.sum())) == pytest.approx(
        average_precision(y[order_c], int(y.sum())))


def test_threshold_gives_the_target_precision_and_is_the_lowest_such():
    s, y = _data(1, 2000)
    for target in (0.9, 0.95):
        cal = fit_calibration(s, y, target_precision=target)
        c = cal(s)
        kept = c >= cal.threshold
        assert y[kept].mean() >= target
        # one detection lower and the precision of the kept set falls below the target
        below = c[c < cal.threshold]
        if len(below):
            k2 = c >= below.max()
            assert y[k2].mean() < target or k2.sum() == kept.sum()
        assert kept.sum() > 50


def test_calibrated_scores_track_the_true_rate():
    s, y = _data(2, 5000)
    cal = fit_calibration(s, y)
    c = cal(s)
    for lo, hi in ((0.1, 0.3), (0.4, 0.6), (0.7, 0.9)):
        m = (c >= lo) & (c < hi)
        if m.sum() > 100:
            assert y[m].mean() == pytest.approx(c[m].mean(), abs=0.06)


def test_json_round_trip_and_bad_input():
    s, y = _data(3)
    cal = fit_calibration(s, y, info={"worlds": ["a"]})
    back = Calibration.from_json(cal.to_json())
    np.testing.assert_allclose(back(s), cal(s))
    assert back.threshold == cal.threshold and back.info["worlds"] == ["a"]
    with pytest.raises(InputDataError, match="true and false"):
        fit_calibration([0.1, 0.2], [True, True])
    with pytest.raises(InputDataError, match="finite"):
        fit_calibration([0.1, np.nan], [True, False])
    with pytest.raises(InputDataError, match="increasing"):
        Calibration(raw=(0.0, 0.5, 0.4), calibrated=(0.1, 0.2, 0.3), threshold=0.5)
    with pytest.raises(InputDataError, match="bad calibration"):
        Calibration.from_json({"raw": [0, 1]})


def test_precision_recall_curve_by_hand():
    p, r, sc = precision_recall_curve([0.2, 0.9, 0.5, 0.7], [False, True, False, True], 3)
    assert sc.tolist() == [0.9, 0.7, 0.5, 0.2]
    assert p.tolist() == [1.0, 1.0, 2 / 3, 0.5]
    assert r.tolist() == pytest.approx([1 / 3, 2 / 3, 2 / 3, 2 / 3])


def test_few_false_boxes_under_many_true_ones_do_not_pull_the_threshold_down():
    # 50 true boxes at 0.5-0.9, two false ones at 0.26 and 0.30: keeping all 52 would
    # still be 96 % precise, but the false ones are never even odds
    rng = np.random.default_rng(4)
    s = np.r_[rng.uniform(0.5, 0.9, 50), 0.26, 0.30]
    y = np.r_[np.ones(50, bool), False, False]
    cal = fit_calibration(s, y, target_precision=0.95)
    assert cal.threshold >= 0.5
    kept = cal(s) >= cal.threshold
    assert kept[:50].all() and not kept[50:].any()
    loose = fit_calibration(s, y, target_precision=0.95, min_probability=0.0)
    assert (loose(s) >= loose.threshold).sum() == 52
