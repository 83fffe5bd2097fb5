"""The paper's segmentation loss: squared Dice plus binary cross-entropy, equal weights.

For a batch of logits ``(N, C, H, W)`` and binary targets of the same shape::

    L = mean_{n,c} [1 - (2 sum p y + eps) / (sum (p^2 + y) + eps)] + mean BCE(p, y)

with ``p = sigmoid(logit)``. The prediction is squared in the denominator (V-Net's
squared Dice); ``eps = 1e-5``. The paper adds eps to the denominator only; here it is
added to the numerator too, so an empty target with an empty prediction costs 0 instead
of 1 (for non-empty targets the two differ by ~1e-5). BCE is computed from the logits
(numerically stable, the same value as on the sigmoid outputs).

>>> import torch
>>> y = torch.zeros(1, 2, 8, 8); y[0, 0, :4] = 1
>>> good = dice_bce_loss(20 * (2 * y - 1), y)
>>> bad = dice_bce_loss(-20 * (2 * y - 1), y)
>>> float(good) < 1e-4 < 1.0 < float(bad)
True
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

__all__ = ["squared_dice_loss", "dice_bce_loss"]


def squared_dice_loss(logits: torch.Tensor, target: torch.Tensor,
                      eps: float = 1e-5) -> torch.Tensor:
    """Mean over samples and channels of ``1 - squared Dice`` of ``sigmoid(logits)``."""
    p = torch.sigmoid(logits)
    dims = tuple(range(2, logits.ndim))
    num = 2.0 * (p * target).sum(dims) + eps
    den = (p * p).sum(dims) + target.sum(dims) + eps
    return (1.0 - num / den).mean()


def dice_bce_loss(logits: torch.Tensor, target: torch.Tensor, eps: float = 1e-5) -> torch.Tensor:
    """Equal-weight sum of :func:`squared_dice_loss` and pixelwise BCE (mean)."""
    target = target.to(logits.dtype)
    bce = F.binary_cross_entropy_with_logits(logits, target)
    return squared_dice_loss(logits, target, eps) + bce
