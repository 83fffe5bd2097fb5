"""Dice metric and the Dice + BCE loss on constructed cases."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis.extra.numpy import arrays

from rampgis.segment.loss import dice_bce_loss, squared_dice_loss
from rampgis.segment.metrics import component_dice, dice, mean_dice


def test_dice_constructed():
    a = np.zeros(10, bool)
    a[:4] = True
    b = np.zeros(10, bool)
    b[2:8] = True
    assert dice(a, b) == pytest.approx(2 * 2 / (4 + 6))
    assert dice(a, a) == 1.0
    assert dice(a, ~a) == 0.0
    assert np.isnan(dice(np.zeros(3, bool), np.zeros(3, bool)))
    with pytest.raises(ValueError):
        dice(a, b[:5])


@settings(max_examples=40, deadline=None)
@given(arrays(bool, 30), arrays(bool, 30))
def test_dice_symmetric_and_bounded(p, t):
    d = dice(p, t)
    if p.any() or t.any():
        assert 0.0 <= d <= 1.0 and d == pytest.approx(dice(t, p))
    else:
        assert np.isnan(d)


def test_component_and_mean_dice():
    truth = np.array([120, 120, 121, 121, 2, 2])
    pred = np.array([120, 120, 121, 2, 2, 125])
    d = component_dice(pred, truth)
    assert d[120] == 1.0 and d[121] == pytest.approx(2 / 3) and d[125] == 0.0
    assert np.isnan(d[122])
    m = mean_dice([d, {120: 0.0}])
    assert m[120] == 0.5 and m[121] == pytest.approx(2 / 3)
    assert m["mean"] == pytest.approx(np.mean([0.5, 2 / 3, 0.0]))


def _target():
    y = torch.zeros(2, 6, 16, 16)
    y[:, 0, :8] = 1
    y[:, 3, 8:, :4] = 1
    return y


def test_loss_near_zero_for_perfect_prediction_and_larger_for_wrong():
    y = _target()
    perfect = dice_bce_loss(30 * (2 * y - 1), y)
    half = dice_bce_loss(torch.zeros_like(y), y)
    wrong = dice_bce_loss(-30 * (2 * y - 1), y)
    assert float(perfect) < 1e-4
    assert float(perfect) < float(half) < float(wrong)


def test_dice_uses_squared_prediction():
    # p = 0.5 everywhere on a full target: 1 - 2*0.5*N / (0.25*N + N)
    y = torch.ones(1, 1, 4, 4)
    loss = squared_dice_loss(torch.zeros_like(y), y, eps=0.0)
    assert float(loss) == pytest.approx(1 - 1.0 / 1.25)


def test_loss_has_finite_gradients():
    y = _target()
    logits = torch.zeros_like(y, requires_grad=True)
    dice_bce_loss(logits, y).backward()
    assert torch.isfinite(logits.grad).all() and logits.grad.abs().sum() > 0
