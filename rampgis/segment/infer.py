"""Label the 3-D points of a ramp crop with the trained segmenter.

Each point takes the prediction of its 256-pixel of the ramp image
(:func:`~rampgis.segment.image.ramp_image`): the component whose head has the largest
sigmoid there, when that exceeds *threshold* (0.5). By default the sigmoids are the
mean over the eight flips / quarter turns of the image (test-time augmentation).
Optionally (``flare_sides=True``) the two flare heads are read as one "flare" whose
side -- left or right of the center ramp as seen from the street -- is decided
geometrically from the predicted gutter / warning / center / landing layout
(:func:`assign_flare_sides`); that lifted a briefly trained net's held-out flare Dice a
lot (0.31 / 0.47 -> 0.64 / 0.70 on real crops) but not the shipped one's, so it is off by
default. Other points -- and points not drawn
in the image (more than 0.8 m above the ground plane: canopy, cars) -- are not ramp: a
:class:`~rampgis.io.PointTile` keeps its own non-ramp code (ground stays 2; a former
ramp code or 0 becomes 1, unclassified); bare coordinates get 1.
"""

from __future__ import annotations

import logging
import os

import numpy as np
import torch
from torch.nn import functional as F

from rampgis.errors import InputDataError
from rampgis.io import PointTile
from rampgis.ramp import RAMP_CODES, Component
from rampgis.segment.image import RampImage, ramp_image, reduce_image
from rampgis.segment.model import RampSegmenter, build_segmenter

__all__ = [
    "UNCLASSIFIED",
    "load_segmenter",
    "predict_probabilities",
    "pixel_labels",
    "predict_pixel_labels",
    "assign_flare_sides",
    "segment_points",
    "segment_tile",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: ASPRS "unclassified", given to points no head claims.
UNCLASSIFIED = 1


def load_segmenter(weights: str | os.PathLike = "segmenter") -> RampSegmenter:
    """The segmenter in eval mode, from a weights file or ``"segmenter"`` (the shipped one).

    Raises
    ------
    rampgis.errors.WeightsError
        Missing, altered or incompatible weights.
    """
    from rampgis.errors import WeightsError
    from rampgis.weights import load_weights

    state, meta = load_weights(weights, kind="segmenter")
    model = build_segmenter(meta.get("config"))
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise WeightsError(f"{weights}: does not fit the segmenter in its config ({exc})") from exc
    return model.eval()


def _mirror_perm(codes: list[int]) -> list[int]:
    """Head order after a mirror: left and right flares exchange."""
    swap = {int(Component.LEFT_FLARE): int(Component.RIGHT_FLARE),
            int(Component.RIGHT_FLARE): int(Component.LEFT_FLARE)}
    return [codes.index(swap.get(c, c)) for c in codes]


@torch.no_grad()
def predict_probabilities(model: RampSegmenter, image: RampImage, *,
                          tta: bool = True) -> np.ndarray:
    """Sigmoid of each head on the 256 grid, ``(len(model.codes), 256, 256)`` float32.

    With *tta* the mean over the eight flips / quarter turns of the image (each
    prediction turned back; on mirrored ones the two flare heads exchange roles).
    """
    chans = reduce_image(image.channels, model.input_px)
    x = torch.from_numpy(np.ascontiguousarray(chans))[None]
    model.eval()
    if tta:
        views = [torch.rot90(x, k, (2, 3)) for k in range(4)]
        views += [torch.flip(v, (3,)) for v in views]
        out = torch.sigmoid(model(torch.cat(views)))
        perm = _mirror_perm(model.codes)
        probs = torch.zeros_like(out[:1])
        for i in range(8):
            p = out[i:i + 1]
            if i >= 4:
                p = torch.flip(p, (3,))[:, perm]
            probs += torch.rot90(p, -(i % 4), (2, 3)) / 8.0
    else:
        probs = torch.sigmoid(model(x))
    size = image.channels.shape[-2:]
    probs = F.interpolate(probs, size=size, mode="bilinear", align_corners=False)
    return probs[0].numpy()


def assign_flare_sides(codes_map: np.ndarray) -> np.ndarray:
    """Relabel flare pixels left / right by their side of the center ramp.

    The running direction v (curb -> landing) is the mean of the vectors between the
    centroids of the components in their curb-to-landing order (gutter 125, warning 121,
    center 120, landing 124); "right" is ``v x z`` (as seen from the street facing the
    ramp). Flare pixels (122 or 123) left of the center ramp's centroid become 122, the
    others 123. Without a center ramp or an order to read v from, the map is returned
    unchanged.

    >>> m = np.zeros((5, 5), np.uint8)
    >>> m[4, :], m[1:4, 2], m[0, 2] = 125, 120, 124     # curb at the bottom row
    >>> m[2, 0], m[2, 4] = 123, 122                      # flares labeled the wrong way
    >>> assign_flare_sides(m)[2, [0, 4]].tolist()
    [122, 123]
    """
    m = np.asarray(codes_map)
    rows, cols = np.indices(m.shape)
    cent = {}
    for code in (125, 121, 120, 124):
        sel = m == code
        if sel.any():
            cent[code] = np.array([cols[sel].mean(), -rows[sel].mean()])  # x right, y up
    flare = (m == Component.LEFT_FLARE) | (m == Component.RIGHT_FLARE)
    if Component.CENTER not in cent or len(cent) < 2 or not flare.any():
        return m.copy()
    order = [c for c in (125, 121, 120, 124) if c in cent]
    v = sum((cent[b] - cent[a]) for i, a in enumerate(order) for b in order[i + 1:])
    norm = float(np.hypot(*v))
    if norm == 0:
        return m.copy()
    v = v / norm
    right = np.array([v[1], -v[0]])                  # v x z in the (x, y) plane
    ref = cent[Component.CENTER]
    side = (cols - ref[0]) * right[0] + (-rows - ref[1]) * right[1]
    out = m.copy()
    out[flare & (side < 0)] = Component.LEFT_FLARE
    out[flare & (side >= 0)] = Component.RIGHT_FLARE
    return out


def pixel_labels(probs: np.ndarray, codes=RAMP_CODES, threshold: float = 0.5,
                 background: int = 0) -> np.ndarray:
    """Component code per pixel (argmax head over *threshold*) or *background*.

    >>> p = np.zeros((2, 1, 2), np.float32); p[0, 0, 0] = 0.9; p[1, 0, 0] = 0.6
    >>> pixel_labels(p, codes=(120, 121)).tolist()
    [[120, 0]]
    """
    best = probs.argmax(axis=0)
    code = np.asarray(codes, dtype=np.uint8)[best]
    return np.where(probs.max(axis=0) > threshold, code, np.uint8(background)).astype(np.uint8)


def predict_pixel_labels(model: RampSegmenter, image: RampImage, *, threshold: float = 0.5,
                         tta: bool = True, flare_sides: bool = False) -> np.ndarray:
    """Component code (or 0) per 256-pixel: heads, threshold, optional flare sides.

    With *flare_sides* the two flare heads act as one "flare" head (their probabilities
    summed, at most 1: the net may hesitate over the side, not over "flare") and
    :func:`assign_flare_sides` decides the side.
    """
    probs = predict_probabilities(model, image, tta=tta)
    if flare_sides and {122, 123} <= set(model.codes):
        left, right = model.codes.index(122), model.codes.index(123)
        probs = probs.copy()
        probs[left] = np.minimum(probs[left] + probs[right], 1.0)
        probs[right] = 0.0
    pix = pixel_labels(probs, model.codes, threshold)
    return assign_flare_sides(pix) if flare_sides else pix


def _fallback(classification: np.ndarray | None, n: int) -> np.ndarray:
    if classification is None:
        return np.full(n, UNCLASSIFIED, np.uint8)
    c = np.asarray(classification, dtype=np.uint8)
    return np.where(np.isin(c, RAMP_CODES) | (c == 0), np.uint8(UNCLASSIFIED), c).astype(np.uint8)


def segment_points(
    tile_or_xyz: PointTile | np.ndarray,
    intensity: np.ndarray | None = None,
    *,
    weights: str | os.PathLike = "segmenter",
    model: RampSegmenter | None = None,
    threshold: float = 0.5,
    tta: bool = True,
    flare_sides: bool = False,
) -> np.ndarray:
    """Component code (120-125) or non-ramp code per point of one ramp crop.

    Parameters
    ----------
    tile_or_xyz
        A :class:`PointTile` (its intensity is used) or ``(n, 3)`` metres.
    intensity
        Per-point intensity for bare coordinates (ignored for a tile).
    weights
        Weights file or ``"segmenter"`` (shipped), used when *model* is not given.
    model
        An already loaded :class:`RampSegmenter` (many crops: load once).
    threshold
        Minimum sigmoid for a point to take a component.
    tta
        Average the eight flips / quarter turns (:func:`predict_probabilities`).
    flare_sides
        Decide left / right flare by the side of the center ramp
        (:func:`assign_flare_sides`) instead of by the two heads.

    Returns
    -------
    (n,) uint8
    """
    if isinstance(tile_or_xyz, PointTile):
        xyz, inten, cls = tile_or_xyz.xyz_m, tile_or_xyz.intensity, tile_or_xyz.classification
    else:
        xyz, inten, cls = np.asarray(tile_or_xyz, dtype=np.float64), intensity, None
        if inten is not None and len(inten) != len(xyz):
            raise InputDataError(f"{len(inten)} intensities for {len(xyz)} points")
    model = load_segmenter(weights) if model is None else model
    image = ramp_image(xyz, inten)
    pix = predict_pixel_labels(model, image, threshold=threshold, tta=tta,
                               flare_sides=flare_sides)
    out = _fallback(cls, len(xyz))
    lab = pix[image.point_rows, image.point_cols]
    take = image.rendered & (lab != 0)
    out[take] = lab[take]
    log.debug("segmented %d points: %d on the ramp", len(xyz), int(take.sum()))
    return out


def segment_tile(
    tile: PointTile,
    *,
    weights: str | os.PathLike = "segmenter",
    model: RampSegmenter | None = None,
    threshold: float = 0.5,
    tta: bool = True,
    flare_sides: bool = False,
) -> PointTile:
    """A copy of *tile* with component codes written into its classification.

    Arguments as in :func:`segment_points`.
    """
    labels = segment_points(tile, weights=weights, model=model, threshold=threshold,
                            tta=tta, flare_sides=flare_sides)
    return PointTile(
        xyz_m=tile.xyz_m, intensity=tile.intensity, classification=labels, crs=tile.crs,
        origin=tile.origin, horizontal_unit_m=tile.horizontal_unit_m,
        vertical_unit_m=tile.vertical_unit_m, source=tile.source, rgb=tile.rgb,
        extra=dict(tile.extra),
    )
