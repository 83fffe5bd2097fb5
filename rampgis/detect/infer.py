"""Detecting ramps in a tile: overlapping BEV patches -> network -> map-space mosaic -> boxes.

The tile is cut into overlapping patches on one pixel lattice
(:func:`rampgis.bev.patches.patch_layout`, the model's patch edge and pixel size); each
patch's mask and heatmap (upsampled to the patch pixels) are averaged into a tile mosaic
with weights tapering to the patch borders (:class:`~rampgis.detect.merge.Mosaic`), and
boxes are decoded once from the mosaic, so a ramp seen by several patches gives one box.

A detection is the tight map-axis box of the center ramp, warning surface and flares, in the
tile CRS; :func:`crop_detection` cuts the points for segmentation and measurement from the
box grown 10 % per side and at least :data:`CROP_MIN_MARGIN_M` (so the landing is inside).
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from affine import Affine
from torch.nn import functional as F

from rampgis.bev.bins import column_bounds
from rampgis.bev.grid import RasterGrid
from rampgis.bev.ground import GroundModel
from rampgis.bev.onepass import only_non_ground, render_lattice
from rampgis.bev.patches import OVERLAP_M, PATCH_SIZE_M, iter_patches, patch_layout
from rampgis.bev.render import BevImage, render_tile
from rampgis.boxes import CROP_GROW_FRACTION, CROP_MIN_MARGIN_M, grow_box
from rampgis.detect.calibrate import Calibration
from rampgis.detect.decode import boxes_from_centres, boxes_from_mask, pixel_boxes_to_map
from rampgis.detect.merge import Mosaic, border_taper, nms
from rampgis.detect.model import RampNet, build_model
from rampgis.io import PointTile, crs_units, file_crs, read_boxes

__all__ = [
    "CROP_GROW_FRACTION",
    "CROP_MIN_MARGIN_M",
    "DETECTION_COLUMNS",
    "RAW_SCORE_THRESHOLD",
    "Detector",
    "crop_detection",
    "crop_detections",
    "detect_patches",
    "detect_tile",
    "detections_frame",
    "file_patches",
    "grow_box",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Logged (after the file name) when a tile has no usable intensity.
NO_INTENSITY_MESSAGE = "no intensity: detecting from height and density only"
#: Tiles with more points go through the bounded-memory two-pass streamer
#: (:func:`~rampgis.bev.patches.iter_patches`) instead of the one-read lattice.
MAX_ONE_READ_POINTS = 40_000_000
#: Patches per network batch.
BATCH_PATCHES = 16

#: Default threshold on raw scores, for weights without a calibration.
RAW_SCORE_THRESHOLD = 0.3

DETECTION_COLUMNS: tuple[str, ...] = ("det_id", "source", "score", "ramp_id")
"""Attribute columns of the ``detections`` layer (plus ``geometry``)."""


def crop_detection(
    path: str | os.PathLike,
    box,
    *,
    grow: float = CROP_GROW_FRACTION,
    min_margin_m: float = CROP_MIN_MARGIN_M,
    crs=None,
) -> PointTile:
    """The points of *path* inside the detection *box*, grown for segmentation and measuring.

    *box* is ``(xmin, ymin, xmax, ymax)`` in the file's CRS, or a shapely geometry (its
    bounds are used); it grows by *grow* of its extent per side and at least
    *min_margin_m* metres (see :data:`CROP_MIN_MARGIN_M`).
    """
    return crop_detections(path, [box], grow=grow, min_margin_m=min_margin_m, crs=crs)[0]


def crop_detections(
    path: str | os.PathLike,
    boxes,
    *,
    grow: float = CROP_GROW_FRACTION,
    min_margin_m: float = CROP_MIN_MARGIN_M,
    crs=None,
) -> list[PointTile]:
    """:func:`crop_detection` of several boxes of one file, in one pass over the file."""
    unit_m = crs_units(file_crs(path, crs=crs), warn=False).horizontal_unit_m
    grown = [
        grow_box(b.bounds if hasattr(b, "bounds") else b, grow, min_margin=min_margin_m / unit_m)
        for b in boxes
    ]
    return read_boxes(path, grown, crs=crs)


@dataclass
class Detector:
    """A loaded detector network and its input convention.

    Build with :meth:`load` (weights file or shipped kind) or directly from a model.
    """

    model: RampNet
    config: dict
    calibration: Calibration | None = None

    @classmethod
    def load(cls, weights: str | os.PathLike = "detector") -> Detector:
        """Load weights through :func:`rampgis.weights.load_weights` (sha256-checked),
        with the score calibration of their metadata when it has one."""
        from rampgis.weights import load_weights

        state, meta = load_weights(weights, kind="detector")
        model = build_model(meta["config"])
        model.load_state_dict(state)
        model.eval()
        cal = meta.get("calibration")
        return cls(model, dict(meta["config"]),
                   Calibration.from_json(cal) if cal is not None else None)

    @property
    def default_threshold(self) -> float:
        """The calibrated operating threshold, or :data:`RAW_SCORE_THRESHOLD` without a
        calibration."""
        if self.calibration is not None:
            return float(self.calibration.threshold)
        return RAW_SCORE_THRESHOLD

    def scores(self, raw: np.ndarray, *, calibrated: bool = True) -> np.ndarray:
        """Detection scores from the network's raw box scores (calibrated when it can)."""
        if calibrated and self.calibration is not None:
            return self.calibration(raw)
        return np.asarray(raw, dtype=np.float64)

    @property
    def pixel_size_m(self) -> float:
        """Model input pixel, metres."""
        return float(self.config["pixel_size_m"])

    @property
    def patch_px(self) -> int:
        """Model input patch edge, pixels."""
        return int(self.config["patch_px"])

    @property
    def patch_m(self) -> float:
        """Model input patch edge, metres."""
        return self.patch_px * self.pixel_size_m

    def overlap_m(self, overlap_m: float | None = None) -> float:
        """Patch overlap: *overlap_m*, or the BEV default scaled to the model's patch."""
        if overlap_m is None:
            return OVERLAP_M * self.patch_m / PATCH_SIZE_M
        return float(overlap_m)

    @property
    def bands(self) -> tuple[str, ...]:
        """Input bands, in order."""
        return tuple(self.config["bands"])

    def _forward(self, x: torch.Tensor, tta: int) -> dict[str, torch.Tensor]:
        """Sigmoid mask/heat and log size, averaged over *tta* dihedral transforms."""
        acc: dict[str, torch.Tensor] = {}
        for g in range(tta):
            k, flip = g % 4, g >= 4
            xt = torch.rot90(x, k, dims=(-2, -1))
            if flip:
                xt = torch.flip(xt, dims=(-1,))
            o = self.model(xt)
            for name, v in o.items():
                v = v if name == "size" else torch.sigmoid(v)
                if flip:
                    v = torch.flip(v, dims=(-1,))
                v = torch.rot90(v, -k, dims=(-2, -1))
                if name == "size" and k % 2:
                    v = v.flip(dims=(1,))  # a quarter turn swaps width and height
                acc[name] = acc[name] + v if name in acc else v
        return {name: v / tta for name, v in acc.items()}

    def predict(
        self, images: np.ndarray, *, batch_size: int = 8, tta: int = 1
    ) -> dict[str, np.ndarray]:
        """Probabilities ``mask``/``heat`` (N, H, W) and log ``size`` (N, 2, H, W) per patch.

        *images* are ``(N, C, H, W)`` uint8 bands; outputs are upsampled to the input pixels.
        *tta* in 1, 2, 4 or 8 averages the outputs over that many rotations by quarter turns
        (then mirrored), undone on the outputs.
        """
        if tta not in (1, 2, 4, 8):
            raise ValueError(f"tta must be 1, 2, 4 or 8, got {tta}")
        outs: dict[str, list[np.ndarray]] = {"mask": [], "heat": [], "size": []}
        with torch.inference_mode():
            for i in range(0, len(images), batch_size):
                x = torch.from_numpy(np.ascontiguousarray(images[i : i + batch_size]))
                o = self._forward(x.float() / 255.0, tta)
                size = x.shape[-2:]
                for k in outs:
                    v = F.interpolate(o[k], size=size, mode="bilinear", align_corners=False)
                    outs[k].append((v if k == "size" else v[:, 0]).numpy())
        return {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in outs.items()}


def _patches_of_tile(tile: PointTile, det: Detector, overlap_m: float) -> list[BevImage]:
    if len(tile) and only_non_ground(tile.classification):
        log.warning("%s: only vegetation, building or noise points; nothing to detect",
                    tile.source)
        return []
    # CRS bounds from the local ones (the conversion is monotone: the same numbers)
    lo_m, hi_m = column_bounds(tile.xyz_m[:, :2])
    lo, hi = tile.to_crs_xy(np.stack([lo_m, hi_m]))
    pad = 1e-6 + (hi - lo == 0) * 0.5 * det.patch_px * det.pixel_size_m / tile.horizontal_unit_m
    lay = patch_layout(
        (lo[0] - pad[0], lo[1] - pad[1], hi[0] + pad[0], hi[1] + pad[1]),
        unit_m=tile.horizontal_unit_m,
        crs=tile.crs,
        patch_size_m=det.patch_m,
        overlap_m=overlap_m,
        canvas_px=det.patch_px,
    )
    if "intensity" in det.bands and (tile.intensity is None or not tile.intensity.any()):
        log.warning("%s: %s", tile.source, NO_INTENSITY_MESSAGE)
    ground = GroundModel.from_points(tile.xyz_m, source=tile.source)
    full = render_tile(tile, lay.lattice, ground=ground, bands=det.bands)
    out = []
    for i in range(len(lay)):
        r, c = lay.offset(i)
        bands = full.bands[:, r : r + lay.canvas_px, c : c + lay.canvas_px]
        if bands.any():
            out.append(BevImage(bands.copy(), full.band_names, lay.patch_grid(i), tile.source,
                                {**full.meta, "patch": i}))
    return out


def _point_count(path) -> int | None:
    try:
        import laspy

        with laspy.open(str(path)) as reader:
            return int(reader.header.point_count)
    except Exception:  # unreadable: the reader below raises the proper error
        return None


def file_patches(
    path: str | os.PathLike,
    det: Detector,
    *,
    overlap_m: float | None = None,
    crs=None,
    laz_backend=None,
    timings: dict | None = None,
    max_one_read_points: int = MAX_ONE_READ_POINTS,
) -> tuple[list[BevImage], object]:
    """The non-empty BEV patches of a LAS/LAZ file for *det*, and the file's CRS.

    One read of the file (:func:`rampgis.bev.onepass.render_lattice`, which keeps the
    points' coordinates, 27 bytes a point), or the two-pass streamer (bounded memory)
    for tiles over *max_one_read_points* points. A tile of only vegetation
    / building / noise classes gives no patch; one without intensity logs
    :data:`NO_INTENSITY_MESSAGE`. Seconds per stage go into *timings* when given.
    """
    overlap_m = det.overlap_m(overlap_m)
    source = str(path)
    n = _point_count(path)
    if n is not None and n > max_one_read_points:
        patches = list(iter_patches(path, crs=crs, patch_size_m=det.patch_m,
                                    overlap_m=overlap_m, canvas_px=det.patch_px,
                                    bands=det.bands))
        return patches, (patches[0].crs if patches else None)
    render = render_lattice(path, crs=crs, patch_size_m=det.patch_m, overlap_m=overlap_m,
                            canvas_px=det.patch_px, bands=det.bands, laz_backend=laz_backend,
                            warn_no_intensity=False)
    if timings is not None:
        timings.update(render.timings)
    if render.reason is not None:
        log.warning("%s: %s; nothing to detect", source, render.reason)
        return [], render.crs
    if not render.has_intensity and "intensity" in det.bands:
        log.warning("%s: %s", source, NO_INTENSITY_MESSAGE)
    return render.patches(), render.crs


def _union_grid(patches: list[BevImage]) -> RasterGrid:
    g0 = patches[0].grid
    a, e = g0.transform.a, g0.transform.e
    xmin = min(p.grid.transform.c for p in patches)
    ymax = max(p.grid.transform.f for p in patches)
    xmax = max(p.grid.bounds[2] for p in patches)
    ymin = min(p.grid.bounds[1] for p in patches)
    w = int(round((xmax - xmin) / a))
    h = int(round((ymax - ymin) / -e))
    return RasterGrid(Affine(a, 0.0, xmin, 0.0, e, ymax), h, w, g0.crs)


def detect_patches(
    patches: list[BevImage],
    det: Detector,
    *,
    score_threshold: float | None = None,
    calibrated: bool = True,
    decoder: str = "mask",
    overlap_m: float | None = None,
    tta: int = 1,
    mask_threshold: float = 0.4,
    relative: float = 0.0,
    timings: dict | None = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Map boxes ``(n, 4)`` and scores of patches of one tile lattice, and the mosaic maps.

    Parameters as :func:`detect_tile`; *patches* are BEV images on one pixel lattice.
    Seconds of the ``network`` and of ``merge`` (mosaic and decoding) go into *timings*
    when given.
    """
    if decoder not in ("mask", "centre"):
        raise ValueError(f"decoder must be 'mask' or 'centre', got {decoder!r}")
    if not patches:
        return np.zeros((0, 4)), np.zeros(0), {}
    t0 = time.perf_counter()
    images = np.stack([p.bands for p in patches])
    pred = det.predict(images, tta=tta, batch_size=BATCH_PATCHES)
    t1 = time.perf_counter()
    grid = _union_grid(patches)
    mosaic = Mosaic(grid, {"mask": 1, "heat": 1, "size": 2})
    margin = int(round(0.5 * det.overlap_m(overlap_m) / det.pixel_size_m))
    taper = border_taper((det.patch_px, det.patch_px), margin)
    for i, p in enumerate(patches):
        mosaic.add(p.grid, {k: pred[k][i] for k in ("mask", "heat", "size")}, taper)
    maps = mosaic.result()
    if decoder == "mask":
        boxes_px, scores = boxes_from_mask(maps["mask"], maps["heat"],
                                           mask_threshold=mask_threshold, relative=relative)
    else:
        boxes_px, scores = boxes_from_centres(maps["heat"], maps["size"],
                                              pixel_size_m=det.pixel_size_m)
        keep = nms(boxes_px, scores, iou_threshold=0.3)
        boxes_px, scores = boxes_px[keep], scores[keep]
    scores = det.scores(scores, calibrated=calibrated)
    if score_threshold is None:
        score_threshold = det.default_threshold if calibrated else RAW_SCORE_THRESHOLD
    keep = scores >= score_threshold
    boxes = pixel_boxes_to_map(boxes_px[keep], grid)
    scores = scores[keep]
    order = np.argsort(-scores, kind="stable")
    if timings is not None:
        timings.update(network=t1 - t0, merge=time.perf_counter() - t1)
    return boxes[order], scores[order], {"grid": grid, **maps}


def detections_frame(boxes: np.ndarray, scores: np.ndarray, *, source: str, crs):
    """The ``detections`` GeoDataFrame of map boxes (contract columns, *crs*).

    ``det_id`` is ``<source stem>:<x>:<y>``, the box centre rounded to CRS units: stable
    across re-runs and unique across tiles of the same name in different folders.
    """
    import geopandas as gpd
    import pandas as pd
    import shapely

    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    stem = Path(source).stem
    geoms = shapely.box(boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3])
    cx, cy = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
    return gpd.GeoDataFrame(
        {
            "det_id": [f"{stem}:{x:.0f}:{y:.0f}" for x, y in zip(cx, cy, strict=True)],
            "source": [str(source)] * len(boxes),
            "score": np.asarray(scores, dtype=np.float64).reshape(-1),
            "ramp_id": pd.Series([None] * len(boxes), dtype=object),
        },
        geometry=list(geoms),
        crs=crs,
    )


def detect_tile(
    path_or_tile: str | os.PathLike | PointTile,
    *,
    weights: str | os.PathLike | Detector = "detector",
    score_threshold: float | None = None,
    calibrated: bool = True,
    crs=None,
    decoder: str = "mask",
    overlap_m: float | None = None,
    tta: int = 1,
    mask_threshold: float = 0.4,
    relative: float = 0.0,
    timings: dict | None = None,
    max_one_read_points: int = MAX_ONE_READ_POINTS,
):
    """Detect ramps in one tile.

    Parameters
    ----------
    path_or_tile
        A LAS/LAZ/COPC path (streamed patch by patch) or an in-memory :class:`PointTile`.
    weights
        Weights file, a shipped kind name (``"detector"``), or a loaded :class:`Detector`
        (reuse one across tiles).
    score_threshold
        Detections scoring lower are dropped; default the weights' calibrated threshold
        (chosen for precision 0.95 on held-out worlds), or 0.3 on raw scores.
    calibrated
        Report calibrated scores when the weights carry a calibration (``False``: the
        network's raw box scores, as calibration is fitted on).
    crs
        Overrides the file's CRS (paths only).
    decoder
        ``"mask"`` (mask components split by centre peaks, the default) or ``"centre"``
        (CenterNet centres + sizes, then NMS).
    overlap_m
        Overlap of neighbouring patches, metres (default a quarter of the patch, the BEV
        6.4 m of 25.6 m).
    tta
        Test-time augmentation: average the network over 1, 2, 4 or 8 quarter-turn
        rotations / mirrors of each patch.
    mask_threshold
        Ramp-probability level whose components give the boxes (``"mask"`` decoder;
        0.4 measured best on held-out synthetic tiles, see ``bench/bench_detect.py``).
    relative
        Box from the pixels at or above this fraction of each component's peak
        probability (``"mask"`` decoder; 0 = the whole component).
    timings
        When given, filled with seconds per stage (``read``, ``ground``, ``bands``,
        ``encode``, ``network``, ``merge``; files only for the first four).
    max_one_read_points
        Files with more points are streamed in two passes with bounded memory instead
        of read once (paths only; :func:`file_patches`).

    A file is read once (:func:`file_patches`). A tile without intensity is detected from
    its height and density (the intensity band repeats the height band, as in training)
    with a warning; a tile of only vegetation, building or noise classes gives no
    detection.

    Returns
    -------
    geopandas.GeoDataFrame
        Columns :data:`DETECTION_COLUMNS` and a box Polygon per detection in the tile CRS,
        by descending score.

    Raises
    ------
    LasReadError, CRSError, InputDataError, WeightsError
        Unreadable tile, missing CRS, no street-level points, bad weights.
    """
    det = weights if isinstance(weights, Detector) else Detector.load(weights)
    overlap_m = det.overlap_m(overlap_m)
    if isinstance(path_or_tile, PointTile):
        tile = path_or_tile
        patches = _patches_of_tile(tile, det, overlap_m)
        source, out_crs = tile.source, tile.crs
    else:
        source = str(path_or_tile)
        patches, out_crs = file_patches(path_or_tile, det, overlap_m=overlap_m, crs=crs,
                                        timings=timings,
                                        max_one_read_points=max_one_read_points)
    boxes, scores, _ = detect_patches(
        patches, det, score_threshold=score_threshold, calibrated=calibrated,
        decoder=decoder, overlap_m=overlap_m,
        tta=tta, mask_threshold=mask_threshold, relative=relative, timings=timings,
    )
    log.info("%s: %d detection(s) over %d patch(es)", source, len(boxes), len(patches))
    return detections_frame(boxes, scores, source=source, crs=out_crs)
