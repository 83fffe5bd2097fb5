"""The per-tile task: read, find ramps, crop from the mosaic, label, measure and judge.

:func:`process_tile` is a plain picklable function of (tile path, :class:`TileIndex`,
:class:`RunOptions`); the process pool and a Dask cluster run the same function. It
never raises for a bad tile: the tile comes back as a failed :class:`TileResult` with
its error. Models and rule sets are loaded once per worker process, on first use.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rampgis.boxes import CROP_GROW_FRACTION, CROP_MIN_MARGIN_M, grow_box
from rampgis.errors import InputDataError, RampgisError
from rampgis.io.crs import crs_units
from rampgis.io.tile import in_box
from rampgis.pipeline.labels import (
    CLUSTER_CODES,
    CLUSTER_EPS_M,
    cluster_ramp_points,
    ramp_boxes,
)
from rampgis.pipeline.tiles import TileIndex, TileInfo

__all__ = [
    "RunOptions",
    "process_tile",
    "failed_result",
    "ramp_id_at",
    "geohash",
    "mosaic_crops",
    "warm_worker",
    "clear_cache",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Models and rule sets loaded in this process, keyed by (kind, name).
_CACHE: dict[tuple[str, str], object] = {}

_GEOHASH = "0123456789bcdefghjkmnpqrstuvwxyz"

#: Largest plan extent a ramp cluster is followed to across tiles, metres.
_MAX_RAMP_EXTENT_M = 30.0


#: Default :attr:`RunOptions.max_points_in_memory`. A tile held whole peaks at about
#: 100 bytes a point in a worker (31.9 M points: 3.3 GB, streamed 0.94 GB and 10 % faster;
#: 4.8 M points: 0.8 GB held, 0.9 GB streamed and 30 % slower), so 12 M keeps a worker
#: under 2 GB.
MAX_IN_MEMORY_POINTS = 12_000_000


@dataclass(frozen=True)
class RunOptions:
    """Settings of one run, shared by every tile task (picklable).

    Attributes
    ----------
    rules : str
        Rule set name or TOML path.
    crs : str or None
        Overrides every file's CRS.
    labels_from_classification : bool
        Take ramps from classification codes 120-125 instead of the models.
    weights_detector, weights_segmenter : str
        Weights files or the shipped kinds.
    score_threshold : float or None
        Detections scoring lower are dropped (``None``: the detector's calibrated
        threshold).
    grow, min_margin_m : float
        Crop growth per side (fraction of the box, and at least this many metres); the
        defaults are :data:`rampgis.boxes.CROP_GROW_FRACTION` and
        :data:`~rampgis.boxes.CROP_MIN_MARGIN_M`.
    cluster_eps_m : float
        Plan DBSCAN neighbourhood of the labeled ramp points.
    geohash_precision : int
        Characters of the ``ramp_id`` geohash.
    max_points_in_memory : int
        A tile with more points (header count) is never loaded whole: detection streams
        it (:func:`rampgis.detect.detect_tile` on the path) and the crops are read box by
        box (:func:`rampgis.io.read_boxes`), so a worker's memory is bounded by the
        rasters and the crops. Smaller tiles are read once and kept (faster: one
        decompression). Not for ``labels_from_classification``, whose ramps are found
        from the whole tile's labels.
    """

    rules: str = "caltrans"
    crs: str | None = None
    labels_from_classification: bool = False
    weights_detector: str = "detector"
    weights_segmenter: str = "segmenter"
    score_threshold: float | None = None
    grow: float = CROP_GROW_FRACTION
    min_margin_m: float = CROP_MIN_MARGIN_M
    cluster_eps_m: float = CLUSTER_EPS_M
    geohash_precision: int = 10
    max_points_in_memory: int = MAX_IN_MEMORY_POINTS


def clear_cache() -> None:
    """Forget the models and rule sets loaded in this process."""
    _CACHE.clear()


def _cached(kind: str, name: str, load):
    key = (kind, str(name))
    if key not in _CACHE:
        _CACHE[key] = load(name)
    return _CACHE[key]


def _rules(options: RunOptions):
    from rampgis.rules import load_rules

    return _cached("rules", options.rules, load_rules)


def _detector(options: RunOptions):
    from rampgis.detect import Detector

    return _cached("detector", options.weights_detector, Detector.load)


def _segmenter(options: RunOptions):
    from rampgis.segment.infer import load_segmenter

    return _cached("segmenter", options.weights_segmenter, load_segmenter)


def warm_worker(options: RunOptions) -> float:
    """Import and load in this process what :func:`process_tile` needs (modules, rule
    set, models), so that a pool worker started early is ready when its first tile
    comes. Returns the seconds it took; a failure is left to the tile tasks to report.
    """
    t0 = time.perf_counter()
    try:
        import rampgis.io  # noqa: F401
        import rampgis.measure.process  # noqa: F401
        import rampgis.ramp  # noqa: F401

        _rules(options)
        if not options.labels_from_classification:
            import rampgis.segment.infer  # noqa: F401

            _detector(options)
            _segmenter(options)
    except Exception as exc:  # the first tile meets the same error and reports it
        log.debug("worker warm-up failed: %s", exc)
    return time.perf_counter() - t0


# ----------------------------------------------------------------------------- ids


def geohash(lon: float, lat: float, precision: int = 10) -> str:
    """The geohash of a WGS84 location.

    >>> geohash(-122.4194, 37.7749, 9)
    '9q8yyk8yt'
    """
    lo, hi = [-180.0, 180.0], [-90.0, 90.0]
    bits, out, ch, even = 0, [], 0, True
    while len(out) < precision:
        rng, v = (lo, lon) if even else (hi, lat)
        mid = (rng[0] + rng[1]) / 2
        if v >= mid:
            ch = (ch << 1) | 1
            rng[0] = mid
        else:
            ch <<= 1
            rng[1] = mid
        even = not even
        bits += 1
        if bits == 5:
            out.append(_GEOHASH[ch])
            bits, ch = 0, 0
    return "".join(out)


def ramp_id_at(x: float, y: float, crs, precision: int = 10) -> str:
    """``ramp_id`` of a ramp whose box centre is ``(x, y)`` in *crs*: its WGS84 geohash."""
    import pyproj

    horiz = crs.to_2d() if hasattr(crs, "to_2d") else crs
    tr = _cached("transformer", horiz.to_wkt(),
                 lambda _: pyproj.Transformer.from_crs(horiz, "EPSG:4326", always_xy=True))
    lon, lat = tr.transform(float(x), float(y))
    return geohash(lon, lat, precision)


# ----------------------------------------------------------------------------- crops


def _box_inside(box: Sequence[float], bounds: Sequence[float]) -> bool:
    return (box[0] >= bounds[0] and box[1] >= bounds[1]
            and box[2] <= bounds[2] and box[3] <= bounds[3])


def _concat(parts: list, like):
    from rampgis.io import PointTile

    parts = [p for p in parts if len(p)] or [like.subset(np.zeros(len(like), dtype=bool))]
    inten = None if any(p.intensity is None for p in parts) else np.concatenate(
        [p.intensity for p in parts])
    rgb = None if any(p.rgb is None for p in parts) else np.concatenate([p.rgb for p in parts])
    return PointTile(
        xyz_m=np.concatenate([p.xyz_m for p in parts]), intensity=inten,
        classification=np.concatenate([p.classification for p in parts]), crs=like.crs,
        origin=like.origin, horizontal_unit_m=like.horizontal_unit_m,
        vertical_unit_m=like.vertical_unit_m, source=like.source, rgb=rgb,
    )


def mosaic_crops(tile, info: TileInfo, index: TileIndex, boxes: Sequence[Sequence[float]],
                 options: RunOptions, *, xy=None) -> list:
    """The points inside each box (CRS units), from this tile and every tile it touches.

    *tile* is this tile's :class:`~rampgis.io.PointTile` (already in memory), or ``None``
    for a tile too large to hold: its boxes are then read from its file like the
    neighbours'. Other tiles are read once each for all boxes that reach them, sharing
    this tile's local origin. Where footprints overlap each location's points come from
    one tile (:meth:`TileIndex.keep_mask`). A box inside this tile's footprint is cut
    from this tile alone.
    """
    if not boxes:
        return []
    if tile is None:
        own = _read_boxes_at(info, boxes, None, options)
        like = own[0]
    else:
        own = ([tile.subset(in_box(xy, box)) for box in boxes] if xy is not None
               else [tile.subset(i) for i in tile.box_indices(boxes)])
        like = tile
    parts: list[list] = [[] for _ in boxes]
    reads: dict[str, list[int]] = {}
    for k, box in enumerate(boxes):
        mine = own[k]
        if _box_inside(box, info.bounds):
            parts[k].append(mine)
            continue
        keep = index.keep_mask(info.source, mine.to_crs_xy(mine.xyz_m))
        parts[k].append(mine.subset(keep))
        for other in index.intersecting(box):
            if other.source != info.source:
                reads.setdefault(other.source, []).append(k)
    for source, ks in reads.items():
        other = index[source]
        try:
            got = _read_boxes_at(other, [boxes[k] for k in ks], like.origin, options)
        except (RampgisError, OSError) as exc:
            log.warning("%s: neighbour %s not read for a crop across the edge (%s)",
                        info.source, other.source, exc)
            continue
        for k, part in zip(ks, got, strict=True):
            keep = index.keep_mask(other.source, part.to_crs_xy(part.xyz_m))
            parts[k].append(part.subset(keep))
    return [_concat(p, like) for p in parts]


def _read_boxes_at(info: TileInfo, boxes, origin, options: RunOptions) -> list:
    """Points of *info*'s file inside each box, on the local *origin* (empty boxes allowed)."""
    from rampgis.io import read_boxes

    return read_boxes(info.path, boxes, crs=options.crs, origin=origin, allow_empty=True,
                      warn_units=False)


def _grown(box, options: RunOptions, unit_m: float) -> tuple[float, float, float, float]:
    """*box* (CRS units of *unit_m* metres) grown for its crop as a detection's is."""
    return grow_box(box, options.grow, min_margin=options.min_margin_m / unit_m)


# ----------------------------------------------------------------------------- finding


@dataclass
class _Candidate:
    box: tuple[float, float, float, float]
    score: float | None = None
    det_id: str | None = None
    detection_box: tuple[float, float, float, float] | None = None


def _labeled_candidates(tile, info, index, options, stage_s) -> list[_Candidate]:
    """Ramps of a labeled tile: clusters of codes 120-123, followed across tile edges."""
    t0 = time.perf_counter()
    xy = tile.to_crs_xy(tile.xyz_m)
    unit = tile.horizontal_unit_m
    eps = options.cluster_eps_m / unit
    ramp_of = cluster_ramp_points(tile.xyz_m[:, :2], tile.classification,
                                  eps_m=options.cluster_eps_m)
    out = []
    for box in ramp_boxes(xy, ramp_of):
        reach = (box[0] - eps, box[1] - eps, box[2] + eps, box[3] + eps)
        if not _box_inside(reach, info.bounds) and len(index.intersecting(reach)) > 1:
            box = _follow_across(tile, info, index, box, options, xy)
        out.append(_Candidate(tuple(float(v) for v in box)))
    stage_s["cluster"] = stage_s.get("cluster", 0.0) + time.perf_counter() - t0
    return out


def _follow_across(tile, info, index, box, options, xy):
    """The full extent of a labeled ramp cluster that runs past this tile's footprint."""
    unit = tile.horizontal_unit_m
    margin = max(4.0, 2.0 * options.cluster_eps_m) / unit
    seed = box
    for _ in range(4):
        window = (box[0] - margin, box[1] - margin, box[2] + margin, box[3] + margin)
        crop = mosaic_crops(tile, info, index, [window], options, xy=xy)[0]
        cxy = crop.to_crs_xy(crop.xyz_m)
        ramp_of = cluster_ramp_points(crop.xyz_m[:, :2], crop.classification,
                                      eps_m=options.cluster_eps_m)
        inside = in_box(cxy, seed) & (ramp_of >= 0)
        if not inside.any():
            return box
        k = int(np.bincount(ramp_of[inside]).argmax())
        p = cxy[ramp_of == k]
        new = (p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max())
        reach = (new[0] - options.cluster_eps_m / unit, new[1] - options.cluster_eps_m / unit,
                 new[2] + options.cluster_eps_m / unit, new[3] + options.cluster_eps_m / unit)
        box = new
        if _box_inside(reach, window) or max(new[2] - new[0], new[3] - new[1]) * unit > (
                _MAX_RAMP_EXTENT_M):
            break
    return box


def _detected_candidates(tile_or_path, options, stage_s) -> list[_Candidate]:
    """Detections of an in-memory tile, or of a file streamed patch by patch."""
    from rampgis.detect import detect_tile

    t0 = time.perf_counter()
    # crs and max_one_read_points apply to paths only; an in-memory tile ignores them
    frame = detect_tile(tile_or_path, weights=_detector(options),
                        score_threshold=options.score_threshold, crs=options.crs,
                        max_one_read_points=options.max_points_in_memory)
    stage_s["detect"] = stage_s.get("detect", 0.0) + time.perf_counter() - t0
    out = []
    for det_id, score, geom in zip(frame["det_id"], frame["score"], frame.geometry, strict=True):
        b = tuple(float(v) for v in geom.bounds)
        out.append(_Candidate(b, float(score), str(det_id), b))
    return out


def _only_this_ramp(crop, box, options):
    """The crop with other ramps' 120-123 labels cleared to 1 (unclassified)."""
    ramp_of = cluster_ramp_points(crop.xyz_m[:, :2], crop.classification,
                                  eps_m=options.cluster_eps_m)
    if ramp_of.max(initial=-1) < 1:
        return crop
    cxy = crop.to_crs_xy(crop.xyz_m)
    inside = in_box(cxy, box) & (ramp_of >= 0)
    if not inside.any():
        return crop
    k = int(np.bincount(ramp_of[inside]).argmax())
    other = np.isin(crop.classification, CLUSTER_CODES) & (ramp_of != k)
    cls = crop.classification.copy()
    cls[other] = 1
    crop.classification = cls
    return crop


# ----------------------------------------------------------------------------- task


def failed_result(info_or_source, error: str, *, elapsed_s: float = 0.0, n_points: int = 0,
                  stage_s: dict | None = None):
    """A failed :class:`~rampgis.gis.schema.TileResult` for a tile."""
    from rampgis.gis.schema import TileResult

    if isinstance(info_or_source, TileInfo):
        source, footprint = info_or_source.source, info_or_source.footprint()
    else:
        source, footprint = str(info_or_source), None
    return TileResult(source=source, n_points=int(n_points), footprint=footprint,
                      status="failed", error=error, elapsed_s=float(elapsed_s), ramps=[],
                      detections=[], stage_s=dict(stage_s or {}))


def process_tile(path: str, index: TileIndex, options: RunOptions):
    """Find, measure and judge every ramp this tile owns.

    Parameters
    ----------
    path : str
        The tile, as listed in *index*.
    index : TileIndex
        All tiles of the run (for crops across edges and ownership).
    options : RunOptions

    Returns
    -------
    rampgis.gis.schema.TileResult
        ``status="done"`` with the tile's ramps and detections, or ``"failed"`` with the
        error (this function does not raise for a bad tile).
    """
    t0 = time.perf_counter()
    stage_s: dict[str, float] = {}
    info = next((t for t in index.tiles if t.path == str(path)), None)
    if info is None:
        return failed_result(str(path), f"{path}: not in the run's tile index")
    if not info.ok:
        return failed_result(info, info.error or f"{path}: unreadable header")
    try:
        result = _process(info, index, options, stage_s)
        result.elapsed_s = time.perf_counter() - t0
        return result
    except (RampgisError, OSError, ValueError, MemoryError) as exc:
        msg = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
        log.warning("%s: failed (%s)", info.source, msg)
        return failed_result(info, msg, elapsed_s=time.perf_counter() - t0, stage_s=stage_s)
    except Exception as exc:  # one tile never stops the run
        log.exception("%s: unexpected error", info.source)
        return failed_result(info, f"{path}: unexpected {type(exc).__name__}: {exc}",
                             elapsed_s=time.perf_counter() - t0, stage_s=stage_s)


def _process(info: TileInfo, index: TileIndex, options: RunOptions, stage_s: dict):
    from rampgis.gis.schema import RampRow, TileResult
    from rampgis.io import read_tile
    from rampgis.measure.process import process_ramp
    from rampgis.ramp import LabeledRamp

    rules = _rules(options)
    streamed = (not options.labels_from_classification
                and info.n_points > options.max_points_in_memory)
    if streamed:  # never the whole tile in memory: stream detection, read the crops
        log.info("%s: %d points, more than %d: streamed", info.source, info.n_points,
                 options.max_points_in_memory)
        tile = None
        cands = _detected_candidates(info.path, options, stage_s)
        unit = crs_units(index.crs).horizontal_unit_m
    else:
        t = time.perf_counter()
        tile = read_tile(info.path, crs=options.crs)
        stage_s["read"] = time.perf_counter() - t
        if len(tile) == 0:
            raise InputDataError(f"{info.path}: the file holds no points")
        if options.labels_from_classification:
            cands = _labeled_candidates(tile, info, index, options, stage_s)
        else:
            cands = _detected_candidates(tile, options, stage_s)
        unit = tile.horizontal_unit_m
    crs = index.crs
    owned, detections = [], []
    for c in cands:
        cx, cy = (c.box[0] + c.box[2]) / 2, (c.box[1] + c.box[3]) / 2
        if index.owner(cx, cy) != info.source:
            log.debug("%s: ramp at (%.1f, %.1f) belongs to %s", info.source, cx, cy,
                      index.owner(cx, cy))
            continue
        owned.append((c, ramp_id_at(cx, cy, crs, options.geohash_precision)))
    t = time.perf_counter()
    crops = mosaic_crops(tile, info, index, [_grown(c.box, options, unit) for c, _ in owned],
                         options)
    stage_s["crop"] = stage_s.get("crop", 0.0) + time.perf_counter() - t
    rows = []
    for (c, rid), crop in zip(owned, crops, strict=True):
        det = None
        if c.det_id is not None:
            import shapely

            det = {"det_id": c.det_id, "score": c.score, "ramp_id": None,
                   "geometry": shapely.box(*c.detection_box)}
            detections.append(det)
        try:
            if options.labels_from_classification:
                crop = _only_this_ramp(crop, c.box, options)
            else:
                from rampgis.segment.infer import segment_tile

                t = time.perf_counter()
                crop = segment_tile(crop, model=_segmenter(options))
                stage_s["segment"] = stage_s.get("segment", 0.0) + time.perf_counter() - t
            t = time.perf_counter()
            ramp = LabeledRamp.from_tile(crop, ramp_id=rid)
            # the segmenter's labels are priors: the planes' corners when they pass QC
            outline = True if options.labels_from_classification else "auto"
            result = process_ramp(ramp, rules, outline_from_labels=outline)
            stage_s["measure"] = stage_s.get("measure", 0.0) + time.perf_counter() - t
        except RampgisError as exc:
            log.warning("%s: ramp %s not measured (%s)", info.source, rid, exc)
            continue
        if det is not None:
            det["ramp_id"] = rid
        rows.append(RampRow(ramp_id=rid, source=info.source, detection_score=c.score,
                            result=result, det_id=c.det_id))
    log.info("%s: %d ramp(s) measured of %d found", info.source, len(rows), len(cands))
    n_points = info.n_points if tile is None else len(tile)
    return TileResult(source=info.source, n_points=n_points, footprint=info.footprint(),
                      status="done", error=None, elapsed_s=0.0, ramps=rows,
                      detections=detections, stage_s=stage_s)
