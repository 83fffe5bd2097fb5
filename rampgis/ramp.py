"""Ramp component codes and the :class:`LabeledRamp` (one ramp's points with labels)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from rampgis.errors import InputDataError, NoRampLabelsError
from rampgis.io.tile import PointTile

__all__ = ["Component", "RAMP_CODES", "LabeledRamp"]


class Component(enum.IntEnum):
    """LAS classification codes of the ramp components (docs/design.md)."""

    CENTER = 120
    WARNING = 121
    LEFT_FLARE = 122
    RIGHT_FLARE = 123
    LANDING = 124
    GUTTER = 125


RAMP_CODES: tuple[int, ...] = tuple(int(c) for c in Component)


@dataclass
class LabeledRamp:
    """Points of one ramp crop with a component label per point.

    ``labels`` holds the codes of :class:`Component` on ramp points and ASPRS codes
    (0, 1, 2, ...) elsewhere. Left/right are as seen from the street facing the ramp.
    """

    tile: PointTile
    ramp_id: str = ""

    @property
    def xyz_m(self) -> np.ndarray:
        return self.tile.xyz_m

    @property
    def labels(self) -> np.ndarray:
        return self.tile.classification

    @property
    def source(self) -> str:
        return self.tile.source

    @classmethod
    def from_tile(cls, tile: PointTile, ramp_id: str = "") -> LabeledRamp:
        """Wrap a tile whose classification holds component codes.

        Raises
        ------
        NoRampLabelsError
            If no point carries a code 120-125.
        InputDataError
            If coordinates are not finite.
        """
        if len(tile) == 0:
            raise InputDataError(f"{tile.source}: the crop has no points")
        if not np.isfinite(tile.xyz_m).all():
            raise InputDataError(
                f"{tile.source}: {int((~np.isfinite(tile.xyz_m)).any(axis=1).sum())} points "
                "have NaN or infinite coordinates; drop them before measuring"
            )
        if not np.isin(tile.classification, RAMP_CODES).any():
            raise NoRampLabelsError(
                f"{tile.source}: no point carries a ramp component code (120-125); "
                "label the crop or run the segmenter first"
            )
        return cls(tile=tile, ramp_id=ramp_id)
