"""Detection against the truth of synthetic scenes: truth boxes, per-tile runs, pooled
metrics, matched scores for calibration, false boxes per km^2 of ramp-free street.

A truth box is the extent of a ramp's 120-123 points in the labeled tile (what a
detection box is meant to be). A ramp cut by the tile edge is a *fragment*: a detection
of it is neither rewarded nor punished (VOC "difficult").
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rampgis.detect.metrics import DetectionMetrics, box_iou, evaluate_many, match_detections

__all__ = [
    "TileDetections",
    "truth_boxes",
    "scene_tiles",
    "detect_scene",
    "pooled_metrics",
    "matched_scores",
    "false_boxes_per_km2",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Ramps with fewer 120-123 points in a tile are not counted.
MIN_TRUTH_POINTS = 50


@dataclass
class TileDetections:
    """Raw-score detections of one unlabeled tile and its truth."""

    tile: Path
    world: str | None
    boxes: np.ndarray
    scores: np.ndarray
    truth: np.ndarray
    whole: np.ndarray
    area_km2: float
    density: np.ndarray | None = None

    def kept(self, min_density_pts_m2: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(boxes, scores, truth)`` with detections of fragments dropped and only whole
        ramps as truth; ramps sparser than *min_density_pts_m2* (120-123 points per m^2
        of their box) are treated like fragments ("difficult": neither found nor
        missed)."""
        use = self.whole.copy()
        if min_density_pts_m2 > 0 and self.density is not None:
            use &= self.density >= min_density_pts_m2
        frag = self.truth[~use]
        boxes, scores = self.boxes, self.scores
        if len(frag) and len(boxes):
            keep = box_iou(boxes, frag).max(axis=1) < 0.5
            boxes, scores = boxes[keep], scores[keep]
        return boxes, scores, self.truth[use]


def truth_boxes(labeled: str | os.PathLike, min_points: int = MIN_TRUTH_POINTS, *,
                density: bool = False):
    """Per-ramp 120-123 extents (CRS) of a labeled tile, whether each ramp is whole, the
    tile's area (km^2) and, with *density*, each ramp's points per m^2 of its box."""
    from rampgis.detect.data import DETECT_CODES, ramp_instances
    from rampgis.io import read_tile

    labeled = Path(labeled)
    tile = read_tile(labeled)
    xy = tile.to_crs_xy(tile.xyz_m)
    is_ramp = np.isin(tile.classification, DETECT_CODES)
    outlines, bounds = [], np.zeros((0, 4))
    truth_gpkg = labeled.parent / "truth.gpkg"
    if truth_gpkg.exists():
        import geopandas as gpd

        frame = gpd.read_file(truth_gpkg)
        outlines = [np.asarray(g.exterior.coords) for g in frame.geometry]
        bounds = np.array([g.bounds for g in frame.geometry]).reshape(-1, 4)
    def _out(boxes, whole, area, dens):
        return (boxes, whole, area, dens) if density else (boxes, whole, area)

    if not len(xy):
        return _out(np.zeros((0, 4)), np.zeros(0, bool), 0.0, np.zeros(0))
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    area_km2 = float(np.prod(hi - lo) * tile.horizontal_unit_m**2 / 1e6)
    pts = xy[is_ramp]
    if not len(pts):
        return _out(np.zeros((0, 4)), np.zeros(0, bool), area_km2, np.zeros(0))
    ids = ramp_instances(pts, outlines or None)
    boxes, whole, dens = [], [], []
    for k in np.unique(ids):
        p = pts[ids == k]
        if len(p) >= min_points:
            boxes.append([*p.min(axis=0), *p.max(axis=0)])
            ext = np.maximum(p.max(axis=0) - p.min(axis=0), 1e-9) * tile.horizontal_unit_m
            dens.append(len(p) / float(ext[0] * ext[1]))
            b = bounds[k - 1] if len(bounds) else np.r_[lo, hi]
            whole.append(bool(b[0] >= lo[0] and b[1] >= lo[1] and b[2] <= hi[0]
                              and b[3] <= hi[1]))
    return _out(np.asarray(boxes).reshape(-1, 4), np.asarray(whole, bool), area_km2,
                np.asarray(dens, float))


def scene_tiles(root: str | os.PathLike) -> list[Path]:
    """Unlabeled tiles of ``rampgis synth`` folders under *root* (itself or one level)."""
    root = Path(root)
    found = sorted(root.glob("tile_*_unlabeled.laz")) + sorted(
        root.glob("*/tile_*_unlabeled.laz"))
    return found


def _world_of(tile: Path) -> str | None:
    meta = tile.parent / "ramps.json"
    if meta.exists():
        try:
            return json.loads(meta.read_text()).get("world")
        except (OSError, ValueError):
            return None
    return None


def detect_scene(tiles, detector, *, score_floor: float = 0.05, progress: bool = False,
                 **detect_kw) -> list[TileDetections]:
    """Detect every unlabeled tile at a low threshold (raw scores) with its truth."""
    from tqdm.auto import tqdm

    from rampgis.detect.infer import detect_tile

    out = []
    for t in tqdm(list(tiles), desc="detect", unit="tile", disable=not progress):
        t = Path(t)
        labeled = t.with_name(t.name.replace("_unlabeled", ""))
        truth, whole, area, dens = truth_boxes(labeled, density=True)
        frame = detect_tile(t, weights=detector, score_threshold=score_floor,
                            calibrated=False, **detect_kw)
        boxes = np.array([g.bounds for g in frame.geometry]).reshape(-1, 4)
        out.append(TileDetections(t, _world_of(t), boxes, frame["score"].to_numpy(float),
                                  truth, whole, area, dens))
    return out


def pooled_metrics(items: list[TileDetections], *, threshold: float | None = None,
                   calibration=None, min_density_pts_m2: float = 0.0) -> DetectionMetrics:
    """Pooled VOC metrics of whole ramps; AP over all scores, recall/precision at
    *threshold* (on calibrated scores when *calibration* is given)."""
    runs = []
    for it in items:
        b, s, t = it.kept(min_density_pts_m2)
        if calibration is not None:
            s = calibration(s)
        runs.append((b, s, t))
    ap = evaluate_many(runs).ap
    if threshold is not None:
        runs = [(b[s >= threshold], s[s >= threshold], t) for b, s, t in runs]
    m = evaluate_many(runs)
    return type(m)(**{**m.as_dict(), "ap": ap})


def matched_scores(items: list[TileDetections], min_density_pts_m2: float = 0.0
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """Raw scores, true-positive flags and truth count of all kept detections."""
    scores, flags, n = [], [], 0
    for it in items:
        b, s, t = it.kept(min_density_pts_m2)
        order, is_tp, _ = match_detections(b, s, t)
        scores.append(s[order])
        flags.append(is_tp)
        n += len(t)
    if not scores:
        return np.zeros(0), np.zeros(0, bool), 0
    return np.concatenate(scores), np.concatenate(flags), n


def false_boxes_per_km2(items: list[TileDetections], threshold: float, calibration=None) -> float:
    """Detections at or above *threshold* per km^2 of tiles without any ramp."""
    n, area = 0, 0.0
    for it in items:
        if len(it.truth):
            continue
        s = calibration(it.scores) if calibration is not None else it.scores
        n += int((s >= threshold).sum())
        area += it.area_km2
    return n / area if area > 0 else float("nan")
