"""Learned ramp detection on BEV patches: a compact U-Net with CenterNet-style heads.

:func:`detect_tile` turns a tile into map-space boxes (the ``detections`` layer,
:func:`write_detections`); :func:`train_detector` trains the network from scratch on
``rampgis synth`` scenes and the train split of the real crops; :mod:`.metrics` scores
boxes (IoU, precision/recall, VOC AP@0.5).

Design (measured with ``bench/bench_detect.py``): one small U-Net (16-64 channels, 0.23 M
parameters, 25.6 m patches at 20 cm) predicts a ramp mask, a CenterNet centre heatmap and
box sizes. Boxes come from the mask (components split by centre peaks, extent at
probability 0.4), merged across patches by averaging the maps in map space. On held-out
synthetic tiles and the real crops the mask boxes were tighter (mean IoU 0.77 / 0.70)
than CenterNet's regressed sizes (0.76 / 0.61), and found as many ramps or more.
"""

from rampgis.detect.gpkg import DETECTIONS_LAYER, read_detections, write_detections
from rampgis.detect.infer import (
    DETECTION_COLUMNS,
    Detector,
    crop_detection,
    crop_detections,
    detect_patches,
    detect_tile,
    detections_frame,
    grow_box,
)
from rampgis.detect.metrics import average_precision, box_iou, evaluate_boxes, evaluate_many
from rampgis.detect.model import DEFAULT_CONFIG, RampNet, build_model
from rampgis.detect.train import train_detector, train_on_sources

__all__ = [
    "DEFAULT_CONFIG",
    "DETECTIONS_LAYER",
    "DETECTION_COLUMNS",
    "Detector",
    "RampNet",
    "average_precision",
    "box_iou",
    "build_model",
    "crop_detection",
    "crop_detections",
    "detect_patches",
    "detect_tile",
    "detections_frame",
    "evaluate_boxes",
    "evaluate_many",
    "grow_box",
    "read_detections",
    "train_detector",
    "train_on_sources",
    "write_detections",
]
