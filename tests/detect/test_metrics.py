"""Box IoU, VOC matching and AP on constructed boxes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.detect.metrics import (
    average_precision,
    box_iou,
    evaluate_boxes,
    evaluate_many,
    match_detections,
)

coord = st.floats(-100, 100, allow_nan=False)
size = st.floats(0.1, 50, allow_nan=False)


@st.composite
def boxes(draw):
    x, y, w, h = draw(coord), draw(coord), draw(size), draw(size)
    return [x, y, x + w, y + h]


def test_iou_values():
    iou = box_iou([[0, 0, 2, 2]], [[0, 0, 2, 2], [1, 1, 3, 3], [2, 0, 4, 2], [0, 0, 1, 1]])
    np.testing.assert_allclose(iou[0], [1.0, 1 / 7, 0.0, 0.25])


def test_iou_rejects_unordered_boxes():
    with pytest.raises(ValueError):
        box_iou([[2, 0, 0, 2]], [[0, 0, 1, 1]])


@settings(max_examples=60, deadline=None)
@given(boxes(), boxes(), st.floats(-50, 50), st.floats(-50, 50))
def test_iou_symmetric_bounded_translation_invariant(a, b, dx, dy):
    ab = box_iou([a], [b])[0, 0]
    assert 0.0 <= ab <= 1.0 + 1e-12
    assert ab == pytest.approx(box_iou([b], [a])[0, 0])
    shift = np.array([dx, dy, dx, dy])
    moved = box_iou([np.add(a, shift)], [np.add(b, shift)])[0, 0]
    assert moved == pytest.approx(ab, abs=1e-6)
    assert box_iou([a], [a])[0, 0] == pytest.approx(1.0)


def test_matching_greedy_by_score_one_truth_once():
    truth = [[0, 0, 10, 10]]
    dets = [[0, 0, 10, 9], [0, 0, 10, 10]]
    order, is_tp, matched = match_detections(dets, [0.9, 0.5], truth)
    assert order.tolist() == [0, 1]
    assert is_tp.tolist() == [True, False]  # the duplicate is a false positive
    assert matched.tolist() == [0, -1]


def test_perfect_and_empty_cases():
    truth = [[0, 0, 1, 1], [5, 5, 6, 6]]
    m = evaluate_boxes(truth, [0.8, 0.7], truth)
    assert (m.tp, m.fp, m.fn, m.precision, m.recall, m.ap) == (2, 0, 0, 1.0, 1.0, 1.0)
    none = evaluate_boxes(np.zeros((0, 4)), [], truth)
    assert none.recall == 0.0 and none.ap == 0.0 and np.isnan(none.precision)
    assert np.isnan(evaluate_boxes(truth, [0.5, 0.4], np.zeros((0, 4))).ap)


def test_ap_voc_all_point_interpolation():
    # ranks: TP, FP, TP, FP with 3 truths -> precision envelope 1 then 2/3 to recall 2/3
    ap = average_precision([True, False, True, False], 3)
    assert ap == pytest.approx(1 / 3 * 1.0 + 1 / 3 * 2 / 3)


def test_iou_threshold_decides():
    truth = [[0, 0, 4, 4]]
    det = [[0, 0, 4, 2.2]]  # IoU 0.55
    assert evaluate_boxes(det, [1.0], truth, iou_threshold=0.5).tp == 1
    assert evaluate_boxes(det, [1.0], truth, iou_threshold=0.6).tp == 0


def test_pooled_ranking_across_images():
    a = ([[0, 0, 1, 1]], [0.9], [[0, 0, 1, 1]])
    b = ([[3, 3, 4, 4]], [0.95], [[10, 10, 11, 11]])  # high-score false positive
    m = evaluate_many([a, b])
    assert (m.tp, m.fp, m.fn) == (1, 1, 1)
    assert m.ap == pytest.approx(0.5 * 0.5)
