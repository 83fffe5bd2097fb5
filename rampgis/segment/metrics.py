"""Dice scores of component labels (per 3-D point or per pixel).

``Dice = 2 |P & T| / (|P| + |T|)`` for the predicted and true sets of one component.
A component absent from both prediction and truth has no score (``nan``), so averages
skip it, as the paper's per-asset averages do.

>>> t = np.array([120, 120, 122, 2, 2])
>>> p = np.array([120, 2, 122, 2, 122])
>>> d = component_dice(p, t, codes=(120, 122, 123))
>>> [round(d[c], 3) for c in (120, 122)], bool(np.isnan(d[123]))
([0.667, 0.667], True)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from rampgis.ramp import RAMP_CODES

__all__ = ["dice", "component_dice", "mean_dice"]


def dice(pred: np.ndarray, truth: np.ndarray) -> float:
    """Dice of two boolean masks of the same shape (``nan`` when both are empty).

    >>> dice(np.array([1, 1, 0], bool), np.array([1, 0, 0], bool))
    0.6666666666666666
    """
    p = np.asarray(pred, dtype=bool)
    t = np.asarray(truth, dtype=bool)
    if p.shape != t.shape:
        raise ValueError(f"shapes differ: {p.shape} vs {t.shape}")
    total = int(p.sum()) + int(t.sum())
    if total == 0:
        return float("nan")
    return 2.0 * int((p & t).sum()) / total


def component_dice(pred_labels: np.ndarray, true_labels: np.ndarray,
                   codes: Sequence[int] = RAMP_CODES) -> dict[int, float]:
    """Dice per component code between two label arrays (points or pixels)."""
    p = np.asarray(pred_labels)
    t = np.asarray(true_labels)
    return {int(c): dice(p == c, t == c) for c in codes}


def mean_dice(scores: Iterable[dict[int, float]],
              codes: Sequence[int] = RAMP_CODES) -> dict[int | str, float]:
    """Per-code mean over ramps (ignoring ``nan``) and ``"mean"``, the mean of the codes.

    >>> mean_dice([{120: 1.0, 121: float("nan")}, {120: 0.5, 121: 0.8}], codes=(120, 121))
    {120: 0.75, 121: 0.8, 'mean': 0.775}
    """
    rows = list(scores)
    out: dict[int | str, float] = {}
    for c in codes:
        vals = np.array([r.get(int(c), np.nan) for r in rows], dtype=np.float64)
        vals = vals[np.isfinite(vals)]
        out[int(c)] = float(vals.mean()) if len(vals) else float("nan")
    per = np.array([out[int(c)] for c in codes])
    per = per[np.isfinite(per)]
    out["mean"] = float(per.mean()) if len(per) else float("nan")
    return out
