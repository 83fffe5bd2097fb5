"""Detection metrics on axis-aligned boxes: IoU, greedy matching, precision/recall, AP.

Boxes are ``(xmin, ymin, xmax, ymax)`` rows of an ``(n, 4)`` array in any one unit.
Matching follows PASCAL VOC: detections sorted by descending score each take the unmatched
truth box of highest IoU, a true positive when that IoU reaches the threshold; AP is the
all-point interpolated area under the precision-recall curve (VOC 2010+).

Examples
--------
>>> truth = [[0, 0, 2, 2], [10, 10, 12, 12]]
>>> dets = [[0, 0, 2, 2.2], [5, 5, 6, 6]]
>>> m = evaluate_boxes(dets, [0.9, 0.8], truth)
>>> m.tp, m.fp, m.fn, round(m.precision, 2), round(m.recall, 2), round(m.ap, 2)
(1, 1, 1, 0.5, 0.5, 0.5)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "DetectionMetrics",
    "average_precision",
    "box_iou",
    "evaluate_boxes",
    "evaluate_many",
    "match_detections",
]


def _boxes(boxes) -> np.ndarray:
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if np.any(b[:, 2] < b[:, 0]) or np.any(b[:, 3] < b[:, 1]):
        raise ValueError("boxes must be (xmin, ymin, xmax, ymax) with xmax >= xmin, ymax >= ymin")
    return b


def box_iou(a, b) -> np.ndarray:
    """Pairwise intersection over union of two box sets.

    Parameters
    ----------
    a, b
        ``(n, 4)`` and ``(m, 4)`` boxes ``(xmin, ymin, xmax, ymax)``.

    Returns
    -------
    ndarray
        ``(n, m)`` IoU in [0, 1]; 0 where both boxes have zero area.

    Examples
    --------
    >>> box_iou([[0, 0, 2, 2]], [[1, 0, 3, 2], [4, 4, 5, 5]]).round(3).tolist()
    [[0.333, 0.0]]
    """
    a, b = _boxes(a), _boxes(b)
    ix = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    iy = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    inter = np.clip(ix, 0, None) * np.clip(iy, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def match_detections(
    boxes, scores, truth, *, iou_threshold: float = 0.5
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Greedy VOC matching of detections to truth boxes.

    Returns
    -------
    (order, is_tp, matched_truth)
        *order* sorts the detections by descending score (stable); *is_tp* (bool) and
        *matched_truth* (truth index or -1) are given in that order.
    """
    boxes, truth = _boxes(boxes), _boxes(truth)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    if len(scores) != len(boxes):
        raise ValueError(f"{len(boxes)} boxes but {len(scores)} scores")
    order = np.argsort(-scores, kind="stable")
    iou = box_iou(boxes[order], truth)
    taken = np.zeros(len(truth), dtype=bool)
    is_tp = np.zeros(len(order), dtype=bool)
    matched = np.full(len(order), -1, dtype=np.int64)
    for k in range(len(order)):
        if not len(truth):
            break
        cand = np.where(taken, -1.0, iou[k])
        j = int(np.argmax(cand))
        if cand[j] >= iou_threshold:
            taken[j] = True
            is_tp[k] = True
            matched[k] = j
    return order, is_tp, matched


def average_precision(is_tp, n_truth: int) -> float:
    """All-point interpolated AP from a score-sorted true-positive flag list.

    Examples
    --------
    >>> average_precision([True, False, True], 2)
    0.8333333333333333
    >>> average_precision([], 0)
    nan
    """
    is_tp = np.asarray(is_tp, dtype=bool)
    if n_truth == 0:
        return float("nan")
    if is_tp.size == 0:
        return 0.0
    tp = np.cumsum(is_tp)
    fp = np.cumsum(~is_tp)
    recall = tp / n_truth
    precision = tp / (tp + fp)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    step = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[step + 1] - mrec[step]) * mpre[step + 1]))


@dataclass(frozen=True)
class DetectionMetrics:
    """Counts and rates of one evaluation at one IoU threshold."""

    tp: int
    fp: int
    fn: int
    precision: float
    recall: float
    ap: float
    mean_iou_tp: float

    def as_dict(self) -> dict:
        """Plain dict (JSON-ready)."""
        return asdict(self)


def _metrics(is_tp: np.ndarray, ious: np.ndarray, n_truth: int) -> DetectionMetrics:
    tp = int(is_tp.sum())
    fp = int((~is_tp).sum())
    return DetectionMetrics(
        tp=tp,
        fp=fp,
        fn=int(n_truth - tp),
        precision=tp / (tp + fp) if tp + fp else float("nan"),
        recall=tp / n_truth if n_truth else float("nan"),
        ap=average_precision(is_tp, n_truth),
        mean_iou_tp=float(ious[is_tp].mean()) if tp else float("nan"),
    )


def evaluate_boxes(boxes, scores, truth, *, iou_threshold: float = 0.5) -> DetectionMetrics:
    """Precision, recall and AP of one image's (or tile's) detections against its truth."""
    return evaluate_many([(boxes, scores, truth)], iou_threshold=iou_threshold)


def evaluate_many(items, *, iou_threshold: float = 0.5) -> DetectionMetrics:
    """Metrics pooled over images: detections of all images ranked together (VOC).

    Parameters
    ----------
    items
        Iterable of ``(boxes, scores, truth)`` per image.
    """
    flags, scores_all, ious, n_truth = [], [], [], 0
    for boxes, scores, truth in items:
        boxes, truth = _boxes(boxes), _boxes(truth)
        order, is_tp, matched = match_detections(
            boxes, scores, truth, iou_threshold=iou_threshold
        )
        iou = box_iou(boxes[order], truth)
        best = iou.max(axis=1) if iou.size else np.zeros(len(order))
        flags.append(is_tp)
        scores_all.append(np.asarray(scores, dtype=np.float64).reshape(-1)[order])
        ious.append(best)
        n_truth += len(truth)
    if not flags:
        return _metrics(np.zeros(0, bool), np.zeros(0), 0)
    flags_a, scores_a, ious_a = map(np.concatenate, (flags, scores_all, ious))
    rank = np.argsort(-scores_a, kind="stable")
    return _metrics(flags_a[rank], ious_a[rank], n_truth)
