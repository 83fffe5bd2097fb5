"""Ramp detector accuracy and speed: held-out synthetic tiles and the 26 real crops.

Synthetic: every ``tile_*_unlabeled.laz`` under ``--heldout`` (seeds never trained on);
truth = the tight box of each ramp's 120-123 points in the *labeled* twin tile (ramps split
by the scene's truth.gpkg outlines; a ramp cut by the tile edge counts with its part in the
tile; parts under ``--min-points`` points are ignored). Two views: all parts, and whole
ramps only (outline inside the tile) with detections of cut parts ignored (VOC
"difficult"). Recall / precision at the operating threshold, VOC AP@0.5 over all
detections with score >= 0.05.

Real: each crop is given to the detector as a standalone tile; truth = the box of its
120-123 points. Found = a detection with IoU >= 0.5; false boxes = the other detections.
Held-out and train-split crops (rampgis.evaluate.splits.real_split) are listed apart.

Decoders: ``mask`` (mask components split by centre peaks) and ``centre`` (CenterNet
centres + sizes), each optionally with test-time augmentation (``:8`` = 8 dihedral
transforms), a mask threshold and a relative (fraction of the peak) level
(``mask:8:0.2:0.5``).

Speed: network time per 128-px patch (batch of 8) and end-to-end time per tile (read,
ground, render, network, merge, decode; the first decoder) on this CPU, one torch thread.

    python bench/bench_detect.py --heldout data/heldout [--weights detector.pt]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from rampgis.bev.patches import iter_patches
from rampgis.detect import Detector, detect_patches
from rampgis.detect.data import DETECT_CODES
from rampgis.detect.metrics import box_iou, evaluate_many
from rampgis.evaluate.detection import truth_boxes
from rampgis.evaluate.splits import default_real_dir, real_split
from rampgis.io import read_tile

AP_FLOOR = 0.05


def _truth_boxes(labeled: Path, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-ramp 120-123 extents (CRS) of a labeled tile, and whether each ramp is whole
    (its truth outline inside the tile; otherwise the tile edge cuts it: a fragment)."""
    boxes, whole, *_ = truth_boxes(labeled, min_points)
    return boxes, whole


def _ignore_fragments(boxes, scores, truth, whole):
    """VOC 'difficult' handling: detections matching a fragment are dropped, not counted."""
    frag = truth[~whole]
    if not len(frag) or not len(boxes):
        return boxes, scores, truth[whole]
    keep = box_iou(boxes, frag).max(axis=1) < 0.5
    return boxes[keep], scores[keep], truth[whole]


def _patches(path: Path, det: Detector) -> list:
    return list(iter_patches(path, patch_size_m=det.patch_m, overlap_m=det.overlap_m(),
                             canvas_px=det.patch_px, bands=det.bands))


def _row(name, m):
    return (f"{name:<34} {m.tp + m.fn:>5} {m.tp + m.fp:>5} {m.recall:>7.3f} {m.precision:>7.3f} "
            f"{m.ap:>7.3f} {m.mean_iou_tp:>6.3f}")


def _run(patches, det, cfg: str, thr: float):
    """Boxes of one decoder configuration ``decoder[:tta[:mask_threshold[:relative]]]``."""
    parts = cfg.split(":")
    decoder = parts[0]
    tta = int(parts[1]) if len(parts) > 1 else 1
    mthr = float(parts[2]) if len(parts) > 2 else 0.4
    rel = float(parts[3]) if len(parts) > 3 else 0.0
    boxes, raw, maps = detect_patches(patches, det, score_threshold=AP_FLOOR,
                                      calibrated=False, decoder=decoder, tta=tta,
                                      mask_threshold=mthr, relative=rel)
    scores = det.scores(raw)  # calibrated when the weights carry a calibration
    keep = scores >= thr
    return boxes[keep], scores[keep], maps


def bench_synthetic(det, heldout: Path, thr: float, min_points: int, decoders) -> dict:
    tiles = sorted(p for p in heldout.glob("s*/tile_*_unlabeled.laz"))
    per = {d: {"all": [], "whole": []} for d in decoders}
    times = []
    n_whole = n_frag = 0
    for p in tiles:
        labeled = p.with_name(p.name.replace("_unlabeled", ""))
        truth, whole = _truth_boxes(labeled, min_points)
        n_whole += int(whole.sum())
        n_frag += int((~whole).sum())
        t0 = time.perf_counter()
        patches = _patches(p, det)
        for d in decoders:
            boxes, scores, _ = _run(patches, det, d, -np.inf)
            if d == decoders[0]:
                times.append((time.perf_counter() - t0, len(patches)))
            per[d]["all"].append((boxes, scores, truth))
            per[d]["whole"].append(_ignore_fragments(boxes, scores, truth, whole))
        print(f"  {p.parent.name}/{p.name}: {len(truth)} ramps ({int((~whole).sum())} cut by "
              f"the tile edge), {len(patches)} patches, {times[-1][0]:.1f} s", flush=True)
    print(f"\nSynthetic held-out tiles ({len(tiles)}): {n_whole} whole ramps + {n_frag} parts "
          f"cut by a tile edge (>= {min_points} points); truth = extent of 120-123 points; "
          f"operating threshold {thr:.3f}, AP over raw score >= {AP_FLOOR}")
    print(f"{'decoder[:tta[:thr]] / truth':<34} {'truth':>5} {'dets':>5} {'recall':>7} "
          f"{'prec':>7} {'AP@0.5':>7} {'mIoU':>6}")
    out = {}
    for d in decoders:
        for kind in ("all", "whole"):
            items = per[d][kind]
            ap = evaluate_many(items).ap
            at = [(b[s >= thr], s[s >= thr], t) for b, s, t in items]
            m = evaluate_many(at)
            m = type(m)(**{**m.as_dict(), "ap": ap})
            label = "all parts" if kind == "all" else "whole ramps (cut = ignore)"
            print(_row(f"{d} / {label}", m))
            out[f"{d}/{kind}"] = m.as_dict()
    tile_s = np.array([t for t, _ in times])
    out["tile_s_mean"] = float(tile_s.mean()) if len(tile_s) else float("nan")
    out["patches_per_tile"] = float(np.mean([n for _, n in times])) if times else float("nan")
    return out


def bench_real(det, real_dirs: list[Path], thr: float, decoders) -> dict:
    paths = sorted(p for d in real_dirs for p in d.glob("*.las"))
    trained = set(real_split(sorted(real_dirs[0].glob("*.las")))[0])
    rows = {d: [] for d in decoders}
    for p in paths:
        tile = read_tile(p)
        xy = tile.to_crs_coords(tile.xyz_m)[:, :2]
        pts = xy[np.isin(tile.classification, DETECT_CODES)]
        truth = np.array([[*pts.min(axis=0), *pts.max(axis=0)]])
        patches = _patches(p, det)
        for d in decoders:
            boxes, scores, _ = _run(patches, det, d, thr)
            iou = box_iou(boxes, truth)[:, 0] if len(boxes) else np.zeros(0)
            found = bool((iou >= 0.5).any())
            n_false = int(len(boxes) - (1 if found else 0))
            rows[d].append({"crop": p.stem, "heldout": p.stem not in trained, "found": found,
                            "best_iou": float(iou.max()) if len(iou) else 0.0,
                            "n_det": len(boxes), "false": n_false,
                            "score": float(scores.max()) if len(scores) else 0.0})
    out = {}
    for d in decoders:
        print(f"\nReal crops as standalone tiles, decoder {d}, threshold {thr}")
        print(f"{'crop':<38} {'split':<8} {'found':>5} {'bestIoU':>7} {'dets':>4} {'false':>5}")
        for split in (True, False):
            for r in rows[d]:
                if r["heldout"] == split:
                    print(f"{r['crop']:<38} {'heldout' if split else 'train':<8} "
                          f"{'yes' if r['found'] else 'no':>5} {r['best_iou']:>7.3f} "
                          f"{r['n_det']:>4} {r['false']:>5}")
        summary = {}
        for name, sel in (("heldout", True), ("train", False), ("all", None)):
            rs = [r for r in rows[d] if sel is None or r["heldout"] == sel]
            summary[name] = {
                "n": len(rs),
                "found_frac": float(np.mean([r["found"] for r in rs])),
                "false_per_crop": float(np.mean([r["false"] for r in rs])),
                "mean_best_iou": float(np.mean([r["best_iou"] for r in rs])),
            }
        print(f"{'split':<10} {'n':>3} {'found@0.5':>10} {'false/crop':>10} {'mean IoU':>9}")
        for name, s in summary.items():
            print(f"{name:<10} {s['n']:>3} {s['found_frac']:>10.3f} {s['false_per_crop']:>10.2f} "
                  f"{s['mean_best_iou']:>9.3f}")
        out[d] = {"summary": summary, "crops": rows[d]}
    return out


def bench_speed(det, n: int = 64) -> dict:
    x = np.random.default_rng(0).integers(0, 256, (n, 3, det.patch_px, det.patch_px),
                                          dtype=np.uint8)
    det.predict(x[:8])  # warm-up
    out = {}
    for tta in (1, 8):
        t0 = time.perf_counter()
        det.predict(x, batch_size=8, tta=tta)
        per_patch = (time.perf_counter() - t0) / n
        print(f"network: {per_patch * 1000:.1f} ms per {det.patch_px}-px patch "
              f"({det.patch_m:.1f} m at {det.pixel_size_m * 100:.0f} cm), tta {tta}, batch 8, "
              f"{torch.get_num_threads()} thread(s)")
        out[f"ms_per_patch_tta{tta}"] = per_patch * 1000
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default="detector")
    ap.add_argument("--heldout", type=Path, required=True,
                    help="folder of held-out `rampgis synth` scenes")
    ap.add_argument("--real", type=Path, action="append", default=None,
                    help="folders of real labeled crops (default: $RAMPGIS_REAL_DATA or "
                    "../shared/data/real_ramps, and real_measured beside it)")
    ap.add_argument("--score-threshold", type=float, default=None,
                    help="operating threshold (default: the weights' calibrated one, else 0.3)")
    ap.add_argument("--min-points", type=int, default=200)
    ap.add_argument("--decoders", default="mask:1:0.4,centre:1,mask:8:0.4,centre:8",
                    help="Comma list of decoder[:tta[:mask_threshold]], first = timed.")
    ap.add_argument("--json", type=Path, default=None, help="Write the results here.")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    det = Detector.load(args.weights)
    if args.score_threshold is None:
        args.score_threshold = det.default_threshold
    if args.real is None:
        base = default_real_dir()
        args.real = [d for d in (base, base.parent / "real_measured") if d.is_dir()]
    decoders = tuple(args.decoders.split(","))
    res = {"speed": bench_speed(det)}
    if args.heldout.is_dir():
        res["synthetic"] = bench_synthetic(det, args.heldout, args.score_threshold,
                                           args.min_points, decoders)
        print(f"end-to-end: {res['synthetic']['tile_s_mean']:.1f} s per 60-m tile "
              f"({res['synthetic']['patches_per_tile']:.0f} patches)")
    if args.real and all(d.is_dir() for d in args.real):
        res["real"] = bench_real(det, args.real, args.score_threshold, decoders)
    if args.json:
        args.json.write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
