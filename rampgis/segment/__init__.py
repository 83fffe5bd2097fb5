"""Ramp component segmentation: a label 120-125 per point of a ramp crop.

Modules (import them directly; only :mod:`~rampgis.ramp` is light, the others
need torch):

- :mod:`~rampgis.ramp` -- component codes and :class:`LabeledRamp`;
- :mod:`~rampgis.segment.image` -- the top-down ramp image with adaptive dilation;
- :mod:`~rampgis.segment.model` -- the U-Net with one mask head per component;
- :mod:`~rampgis.segment.loss` -- squared Dice + BCE;
- :mod:`~rampgis.segment.dataset`, :mod:`~rampgis.segment.train` -- training;
- :mod:`~rampgis.segment.infer` -- :func:`segment_points`, :func:`segment_tile`;
- :mod:`~rampgis.segment.metrics`, :mod:`~rampgis.segment.evaluate` -- Dice scores.
"""

from rampgis.ramp import RAMP_CODES, Component, LabeledRamp

__all__ = ["Component", "RAMP_CODES", "LabeledRamp"]
