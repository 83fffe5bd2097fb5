"""`rampgis detect` speed per stage: the one-read path against the old two-pass path.

Both run in this process on the same tile with one torch thread and (by default) the
single-threaded LAZ decoder, so points/s is per core:

* ``old``: the previous ``detect_tile`` for files, kept here as the baseline: two passes over
  the file through :func:`rampgis.io.iter_chunks` (ground + extent + intensity sample, then
  street band + band sums per chunk), patches encoded window by window
  (:func:`rampgis.bev.patches.iter_patches`), network in batches of 8;
* ``new``: :func:`rampgis.detect.detect_tile` (one read of x/y/z/intensity/classification,
  :func:`rampgis.bev.onepass.render_lattice`, patches as windows of one encoded lattice).

Rows: seconds per stage of the fastest of ``--repeat`` runs, its wall total and process
CPU time, then points/s by wall and by CPU time (the machine may be shared). Stages: read
(LAZ decoding and scaling), ground, bands (heights, street band, band sums),
encode (uint8 bands / patches), network, merge (mosaic + decoding). The old path's read is
the sum of its two passes. It also checks that both paths give the same boxes and scores.

    rampgis synth /tmp/spd --tiles 1 --seed 905
    python bench/bench_detect_speed.py /tmp/spd/tile_000_unlabeled.laz [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time

import laspy
import numpy as np
import torch

from rampgis.bev.ground import GroundAccumulator, street_level_mask
from rampgis.bev.patches import _Sample, patch_layout
from rampgis.bev.render import (
    BandSums,
    accumulate_into,
    encode_bands,
    intensity_scale,
    street_points,
)
from rampgis.detect import Detector, detect_patches, detect_tile
from rampgis.io import iter_chunks

STAGES = ("read", "ground", "bands", "encode", "network", "merge")


def _timed_chunks(path, timings, **kw):
    it = iter_chunks(path, **kw)
    while True:
        t0 = time.perf_counter()
        chunk = next(it, None)
        timings["read"] += time.perf_counter() - t0
        if chunk is None:
            return
        yield chunk


def old_detect(path, det: Detector) -> tuple[np.ndarray, np.ndarray, dict]:
    """The previous file path of ``detect_tile`` (``iter_patches`` + ``detect_patches``).

    A copy of :func:`rampgis.bev.patches.iter_patches` for one canvas (a 60 m tile has one)
    with a timer per stage.
    """
    tm = dict.fromkeys(STAGES, 0.0)
    overlap_m = det.overlap_m()
    ground_acc = GroundAccumulator(cell_m=1.0, source=str(path))
    sample = _Sample(1_000_000, np.random.default_rng(0))
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    first = None
    for chunk in _timed_chunks(path, tm):
        first = first or chunk
        t0 = time.perf_counter()
        ground_acc.update(chunk.xyz_m)
        corners = chunk.to_crs_coords(np.stack([chunk.xyz_m.min(axis=0), chunk.xyz_m.max(axis=0)]))
        lo, hi = np.minimum(lo, corners[0, :2]), np.maximum(hi, corners[1, :2])
        sample.update(chunk.xyz_m, chunk.intensity)
        tm["ground"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    ground = ground_acc.finish()
    street = street_level_mask(ground.height_above(sample.xyz))
    inten = None if sample.intensity is None else sample.intensity[street]
    has_intensity = inten is not None and bool(inten.any())
    irange = intensity_scale(inten) if has_intensity else None
    layout = patch_layout((lo[0], lo[1], hi[0], hi[1]), unit_m=first.horizontal_unit_m,
                          crs=first.crs, patch_size_m=det.patch_m, overlap_m=overlap_m,
                          canvas_px=det.patch_px)
    sums = BandSums.zeros(layout.lattice, intensity=has_intensity, height=True)
    tm["ground"] += time.perf_counter() - t0
    for chunk in _timed_chunks(path, tm, origin=first.origin, warn_units=False):
        t0 = time.perf_counter()
        xy, h, ci = street_points(chunk, ground)
        accumulate_into(sums, xy[:, 0], xy[:, 1], intensity=ci if has_intensity else None,
                        height_m=h)
        tm["bands"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    patches = []
    for i in range(len(layout)):
        r, c = layout.offset(i)
        window = sums.window(r, c, layout.patch_grid(i))
        if window.n_points:
            patches.append(encode_bands(window, intensity_range=irange, bands=det.bands,
                                        unit_m=layout.unit_m, source=str(path)))
    tm["encode"] += time.perf_counter() - t0
    boxes, scores, _ = detect_patches(patches, det, timings=tm)
    return boxes, scores, tm


def new_detect(path, det: Detector) -> tuple[np.ndarray, np.ndarray, dict]:
    tm: dict = {}
    frame = detect_tile(path, weights=det, timings=tm)
    b = frame.geometry.bounds.to_numpy()
    return b, frame["score"].to_numpy(), {k: tm.get(k, 0.0) for k in STAGES}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tile", help="a LAS/LAZ tile, e.g. a `rampgis synth` *_unlabeled.laz")
    ap.add_argument("--weights", default="detector")
    ap.add_argument("--repeat", type=int, default=3, help="runs per path; the fastest is kept")
    ap.add_argument("--parallel-laz", action="store_true",
                    help="let laspy decode LAZ with its multi-threaded backend (not per core)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if not args.parallel_laz:  # the single-threaded decoder for both paths
        laspy.LazBackend.detect_available = staticmethod(lambda: (laspy.LazBackend.Lazrs,))
    det = Detector.load(args.weights)
    with laspy.open(args.tile) as r:
        n = int(r.header.point_count)
    print(f"{args.tile}: {n:,} points, torch threads {torch.get_num_threads()}, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, LAZ decoder "
          f"{'parallel' if args.parallel_laz else 'single-threaded'}")
    best: dict = {}
    out: dict = {}
    for _ in range(args.repeat):
        for name, fn in (("old", old_detect), ("new", new_detect)):
            t0, c0 = time.perf_counter(), time.process_time()
            boxes, scores, tm = fn(args.tile, det)
            total = time.perf_counter() - t0
            tm["cpu"] = time.process_time() - c0
            if name not in best or total < best[name][0]:
                best[name] = (total, tm)
            out[name] = (boxes, scores)
    print(f"\n{'stage':<10}{'old s':>9}{'new s':>9}{'ratio':>8}")
    for st in (*STAGES, "total", "cpu"):
        a = best["old"][0] if st == "total" else best["old"][1][st]
        b = best["new"][0] if st == "total" else best["new"][1][st]
        print(f"{st:<10}{a:>9.3f}{b:>9.3f}{a / b if b else float('nan'):>8.2f}")
    po, pn = n / best["old"][0], n / best["new"][0]
    print(f"{'points/s':<10}{po / 1e6:>8.2f}M{pn / 1e6:>8.2f}M{pn / po:>8.2f}  (wall)")
    po, pn = n / best["old"][1]["cpu"], n / best["new"][1]["cpu"]
    print(f"{'pts/cpu-s':<10}{po / 1e6:>8.2f}M{pn / 1e6:>8.2f}M{pn / po:>8.2f}  (CPU)")
    (bo, so), (bn, sn) = out["old"], out["new"]
    same = len(bo) == len(bn)
    db = float(np.abs(bo - bn).max()) if same and len(bo) else 0.0
    ds = float(np.abs(so - sn).max()) if same and len(so) else 0.0
    print(f"\ndetections: old {len(bo)}, new {len(bn)}; max |box diff| {db:.3g} CRS units, "
          f"max |score diff| {ds:.3g}")


if __name__ == "__main__":
    main()
