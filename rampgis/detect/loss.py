"""Losses of the detector: mask BCE + soft Dice, CenterNet focal heatmap loss, size L1."""

from __future__ import annotations

import torch
from torch.nn import functional as F

__all__ = ["centernet_focal_loss", "detection_loss", "soft_dice_loss"]


def centernet_focal_loss(
    logits: torch.Tensor, target: torch.Tensor, *, alpha: float = 2.0, beta: float = 4.0
) -> torch.Tensor:
    """Penalty-reduced pixel focal loss of CenterNet, normalised by the number of peaks.

    Pixels with target 1 are positives; the others are down-weighted by
    ``(1 - target) ** beta`` near a peak.
    """
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target.ge(0.999).float()
    neg = 1.0 - pos
    pos_loss = -torch.log(p) * (1 - p) ** alpha * pos
    neg_loss = -torch.log(1 - p) * p**alpha * (1 - target) ** beta * neg
    n_pos = pos.sum().clamp(min=1.0)
    return (pos_loss.sum() + neg_loss.sum()) / n_pos


def soft_dice_loss(logits: torch.Tensor, target: torch.Tensor, eps: float = 1.0) -> torch.Tensor:
    """Batch soft Dice loss with squared predictions in the denominator (V-Net)."""
    p = torch.sigmoid(logits)
    inter = (p * target).sum()
    return 1.0 - (2 * inter + eps) / ((p * p).sum() + target.sum() + eps)


def detection_loss(
    out: dict[str, torch.Tensor],
    target: dict[str, torch.Tensor],
    *,
    weights: dict[str, float] | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Total loss and its parts.

    Parameters
    ----------
    out
        Network outputs ``mask`` (B,1,h,w), ``heat`` (B,1,h,w), ``size`` (B,2,h,w).
    target
        ``mask`` (B,h,w), ``heat`` (B,h,w), ``size`` (B,2,h,w), ``size_weight`` (B,h,w).
    weights
        Multipliers of the parts ``mask``, ``dice``, ``heat``, ``size`` (default 1, 1, 1,
        0.5).
    """
    w = {"mask": 1.0, "dice": 1.0, "heat": 1.0, "size": 0.5} | (weights or {})
    m_logit = out["mask"][:, 0]
    parts = {
        "mask": F.binary_cross_entropy_with_logits(m_logit, target["mask"]),
        "dice": soft_dice_loss(m_logit, target["mask"]),
        "heat": centernet_focal_loss(out["heat"][:, 0], target["heat"]),
    }
    sw = target["size_weight"].unsqueeze(1)
    l1 = (F.smooth_l1_loss(out["size"], target["size"], reduction="none", beta=0.1) * sw).sum()
    parts["size"] = l1 / (2 * sw.sum()).clamp(min=1.0)
    total = sum(w[k] * v for k, v in parts.items())
    return total, {k: float(v.detach()) for k, v in parts.items()}
