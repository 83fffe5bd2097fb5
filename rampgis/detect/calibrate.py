"""Detector scores that mean something: isotonic calibration and the operating threshold.

The network's box score (mean heat/mask inside the box) ranks detections but is not a
probability, and its scale shifts with the world a tile comes from. :func:`fit_calibration`
fits, on detections of held-out tiles matched to the truth (IoU >= 0.5), an isotonic
regression of "is a true ramp" on the raw score (scikit-learn's
:class:`~sklearn.isotonic.IsotonicRegression`), made strictly increasing so it never
reorders two detections (the AP is unchanged), and picks the operating threshold: the
lowest calibrated score at which the detections kept reach the target precision on that
split, and never below even odds (a calibrated 0.5). :class:`Calibration` stores the
piecewise-linear map as two short lists (it goes into the weights' JSON metadata) and
applies it with :func:`numpy.interp`.

>>> cal = fit_calibration([0.1, 0.2, 0.3, 0.6, 0.7, 0.9], [0, 0, 1, 0, 1, 1],
...                       target_precision=0.9)
>>> bool(np.all(np.diff(cal(np.linspace(0, 1, 11))) > 0))
True
>>> cal.threshold >= float(cal(0.6))
True
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rampgis.errors import InputDataError

__all__ = [
    "Calibration",
    "RANK_SLOPE",
    "calibrate_weights",
    "fit_calibration",
    "precision_recall_curve",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Slope added to the isotonic steps so the map is strictly increasing (keeps the ranking).
RANK_SLOPE = 1e-3


@dataclass(frozen=True)
class Calibration:
    """A monotone map from raw detector scores to calibrated scores, and a threshold.

    Attributes
    ----------
    raw, calibrated
        Knots of the piecewise-linear map (raw increasing, calibrated strictly increasing);
        scores outside ``[raw[0], raw[-1]]`` are extrapolated with slope :data:`RANK_SLOPE`.
    threshold
        Calibrated score from which a detection is kept by default.
    target_precision
        Precision the threshold was chosen for, on the calibration split.
    info
        Provenance: detections and truth counts of the split, its worlds.
    """

    raw: tuple[float, ...]
    calibrated: tuple[float, ...]
    threshold: float
    target_precision: float = 0.95
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        r, c = np.asarray(self.raw, float), np.asarray(self.calibrated, float)
        if r.ndim != 1 or len(r) < 2 or len(r) != len(c):
            raise InputDataError("calibration needs at least two knots of equal length")
        if not (np.all(np.diff(r) > 0) and np.all(np.diff(c) > 0)):
            raise InputDataError("calibration knots must be strictly increasing")

    def __call__(self, scores) -> np.ndarray:
        """Calibrated scores of raw *scores* (array in, array out)."""
        s = np.asarray(scores, dtype=np.float64)
        r, c = np.asarray(self.raw), np.asarray(self.calibrated)
        out = np.interp(s, r, c)
        out = np.where(s < r[0], c[0] + RANK_SLOPE * (s - r[0]), out)
        return np.where(s > r[-1], c[-1] + RANK_SLOPE * (s - r[-1]), out)

    def to_json(self) -> dict:
        """Plain-JSON form (for the weights' metadata)."""
        return {
            "method": "isotonic (scikit-learn), strictly increasing",
            "raw": [float(v) for v in self.raw],
            "calibrated": [float(v) for v in self.calibrated],
            "threshold": float(self.threshold),
            "target_precision": float(self.target_precision),
            "info": dict(self.info),
        }

    @classmethod
    def from_json(cls, obj: dict) -> Calibration:
        """Inverse of :meth:`to_json`."""
        try:
            return cls(raw=tuple(obj["raw"]), calibrated=tuple(obj["calibrated"]),
                       threshold=float(obj["threshold"]),
                       target_precision=float(obj.get("target_precision", 0.95)),
                       info=dict(obj.get("info", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputDataError(f"bad calibration metadata: {exc}") from None


def precision_recall_curve(
    scores: Sequence[float], is_tp: Sequence[bool], n_truth: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Precision, recall and score at each detection, best score first.

    >>> p, r, s = precision_recall_curve([0.9, 0.5, 0.7], [True, False, True], 2)
    >>> p.tolist(), r.tolist(), s.tolist()
    ([1.0, 1.0, 0.6666666666666666], [0.5, 1.0, 1.0], [0.9, 0.7, 0.5])
    """
    s = np.asarray(scores, dtype=np.float64)
    t = np.asarray(is_tp, dtype=bool)
    order = np.argsort(-s, kind="stable")
    tp = np.cumsum(t[order])
    k = np.arange(1, len(s) + 1)
    recall = tp / n_truth if n_truth else np.zeros(len(s))
    return tp / k, recall, s[order]


def fit_calibration(
    scores: Sequence[float],
    is_tp: Sequence[bool],
    *,
    target_precision: float = 0.95,
    min_probability: float = 0.5,
    info: dict | None = None,
) -> Calibration:
    """Fit the isotonic map and the threshold on matched held-out detections.

    Parameters
    ----------
    scores
        Raw scores of every detection (at a low threshold) on the calibration tiles.
    is_tp
        Whether each matched a truth ramp (IoU >= 0.5, each truth at most once).
    target_precision
        The threshold is the lowest calibrated score whose kept detections reach it...
    min_probability
        ... and never below this calibrated score (a detection is kept only when it is at
        least this likely to be a ramp): on a small split a few false boxes below many
        true ones would otherwise pull the threshold down to them.

    Raises
    ------
    InputDataError
        Fewer than two detections, or no true or no false one.
    """
    from sklearn.isotonic import IsotonicRegression

    s = np.asarray(scores, dtype=np.float64).ravel()
    y = np.asarray(is_tp, dtype=bool).ravel()
    if len(s) != len(y) or len(s) < 2 or not np.isfinite(s).all():
        raise InputDataError("calibration needs >= 2 finite scores with a label each")
    if y.all() or not y.any():
        raise InputDataError("calibration needs true and false detections")
    iso = IsotonicRegression(y_min=0.0, y_max=1.0, increasing=True, out_of_bounds="clip")
    iso.fit(s, y.astype(float))
    knots = np.unique(np.r_[iso.X_thresholds_, s.min(), s.max()])
    cal = iso.predict(knots)
    cal = (1.0 - RANK_SLOPE) * cal + RANK_SLOPE * (knots - knots[0]) / max(
        knots[-1] - knots[0], 1e-12)
    cal = np.maximum.accumulate(cal + np.arange(len(cal)) * 1e-12)
    provisional = Calibration(tuple(knots), tuple(cal), threshold=1.0,
                              target_precision=target_precision)
    c_scores = provisional(s)
    prec, _, c_sorted = precision_recall_curve(c_scores, y, int(y.sum()))
    ok = np.flatnonzero(prec >= target_precision)
    if len(ok):  # the lowest threshold whose kept detections reach the target
        threshold = max(float(c_sorted[int(ok.max())]), float(min_probability))
    else:
        threshold = float(c_sorted[0])
        log.warning("calibration: precision %.2f is never reached; threshold at the top score",
                    target_precision)
    meta = {"n_detections": int(len(s)), "n_true": int(y.sum()),
            "min_probability": float(min_probability), **(info or {})}
    return Calibration(tuple(float(v) for v in knots), tuple(float(v) for v in cal),
                       threshold=threshold, target_precision=float(target_precision), info=meta)


def calibrate_weights(
    weights: str | os.PathLike,
    data_dirs,
    *,
    target_precision: float = 0.95,
    score_floor: float = 0.05,
    progress: bool = False,
) -> Calibration:
    """Fit the calibration of a detector weights file on held-out labeled scenes and
    store it in the file's JSON metadata (the ``.pt`` and its sha256 are unchanged).

    Parameters
    ----------
    weights
        A detector ``.pt`` file (not the shipped kind name: recalibrate a copy).
    data_dirs
        ``rampgis synth`` folders (or folders of them) the model never trained on; each
        unlabeled tile is detected at *score_floor* and matched to its labeled twin.
    target_precision
        Precision the default threshold is chosen for.

    Raises
    ------
    InputDataError
        No tiles, or no true or no false detection on them.
    WeightsError
        Unreadable weights or metadata.
    """
    from rampgis.detect.infer import Detector
    from rampgis.evaluate.detection import detect_scene, matched_scores, scene_tiles
    from rampgis.weights import set_calibration

    path = Path(weights)
    tiles = [t for d in data_dirs for t in scene_tiles(d)]
    if not tiles:
        raise InputDataError(
            f"no tile_*_unlabeled.laz under {', '.join(map(str, data_dirs))}; give "
            "`rampgis synth` folders"
        )
    det = Detector.load(path)
    items = detect_scene(tiles, det, score_floor=score_floor, progress=progress)
    scores, is_tp, n_truth = matched_scores(items)
    info = {"tiles": len(tiles), "n_truth": int(n_truth),
            "worlds": sorted({i.world for i in items if i.world}),
            "score_floor": float(score_floor)}
    cal = fit_calibration(scores, is_tp, target_precision=target_precision, info=info)
    set_calibration(path, cal.to_json())
    log.info("%s: calibrated on %d tiles (%d detections); threshold %.3f", path, len(tiles),
             len(scores), cal.threshold)
    return cal
