"""Dice of the segmenter on labeled crops, per 3-D point and per 256-pixel.

Per point: the labels of :func:`~rampgis.segment.infer.segment_points` against the
crop's own labels. Per pixel: the thresholded head map of the 256 image against the
rasterised label mask (:func:`~rampgis.segment.image.label_mask`) on the image support.
Both are averaged per component over the crops where the component is present in truth
or prediction (:func:`~rampgis.segment.metrics.mean_dice`).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rampgis.ramp import RAMP_CODES
from rampgis.segment.image import label_mask, ramp_image
from rampgis.segment.infer import predict_pixel_labels
from rampgis.segment.metrics import component_dice, mean_dice
from rampgis.segment.model import RampSegmenter

__all__ = ["CropScore", "score_crop", "evaluate_crops", "summarize"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_INDEX_TO_CODE = np.array((0, *RAMP_CODES), dtype=np.uint8)


@dataclass
class CropScore:
    """Dice per component of one crop, per point and per pixel, and the inference time."""

    name: str
    point: dict[int, float] = field(default_factory=dict)
    pixel: dict[int, float] = field(default_factory=dict)
    seconds: float = 0.0


def score_crop(model: RampSegmenter, path: str | os.PathLike, threshold: float = 0.5,
               **options) -> CropScore:
    """Segment one labeled crop file and score it against its labels.

    *options* (``tta``, ``flare_sides``) go to
    :func:`~rampgis.segment.infer.predict_pixel_labels`.
    """
    from rampgis.io import read_tile

    tile = read_tile(path)
    xyz, truth = tile.xyz_m, tile.classification
    t0 = time.perf_counter()
    image = ramp_image(xyz, tile.intensity)
    pix = predict_pixel_labels(model, image, threshold=threshold, **options)
    lab = pix[image.point_rows, image.point_cols]
    pred = np.where(image.rendered, lab, 0)
    seconds = time.perf_counter() - t0
    true_pix = _INDEX_TO_CODE[label_mask(image, xyz, truth)]
    side = image.grid256.height
    support = image.filled512.reshape(side, 2, side, 2).any(axis=(1, 3))
    pix = np.where(support, pix, 0)
    return CropScore(Path(path).stem, component_dice(pred, truth),
                     component_dice(pix, true_pix), seconds)


def evaluate_crops(model: RampSegmenter, paths: Sequence[str | os.PathLike],
                   threshold: float = 0.5, **options) -> list[CropScore]:
    """:func:`score_crop` of every path (model in eval mode)."""
    model.eval()
    return [score_crop(model, p, threshold, **options) for p in paths]


def summarize(scores: Sequence[CropScore]) -> dict:
    """Mean Dice per component (point and pixel), mean time per crop, number of crops."""
    return {
        "n_crops": len(scores),
        "point_dice": {str(k): v for k, v in mean_dice(s.point for s in scores).items()},
        "pixel_dice": {str(k): v for k, v in mean_dice(s.pixel for s in scores).items()},
        "seconds_per_crop": float(np.mean([s.seconds for s in scores])) if scores else 0.0,
    }
