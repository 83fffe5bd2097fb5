"""Network building blocks shared by the detector and the segmenter."""

from rampgis.models.blocks import conv_block

__all__ = ["conv_block"]
