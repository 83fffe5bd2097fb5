"""``rampgis assess`` on held-out unlabeled tiles: accuracy and speed per worker count.

Held-out synthetic scenes (new seeds, default 7001 and 7002, 2 tiles of 60 m each) are
generated, or taken with ``--data`` (a ``rampgis synth`` folder or a folder of them). For
every worker count (default 1 and 2) each scene's *unlabeled* tiles are assessed with
the shipped (or given) detector and segmenter by :func:`rampgis.pipeline.assess` into a
fresh GeoPackage, one run per scene (scenes share coordinates, so they are never mixed
in one run), and the ramps are matched to ``truth.gpkg`` by location
(:func:`rampgis.pipeline.demo.compare_with_truth`).

Printed:

* accuracy per worker count: ramp recall, extra detections, status equal to the truth's
  among QC-passed matched ramps (a found ``review`` never counts as equal), the same
  among those whose truth is decided (not ``review``: clear of every limit's margin, so
  a strictly equal status is possible), ramps called compliant whose truth is not,
  slope MAE (A, B, D-J, percent) and width MAE (C, K, inches) over matched measured
  ramps;
* speed per worker count: points, wall seconds (sum of the scenes' ``elapsed_s``),
  points/s and its ratio to the first worker count; peak resident memory of the largest
  worker process and of the writer process;
* the share of each stage in the summed stage time (``RunSummary.stage_s``).

Each worker count runs in a fresh process, so its peak memory is its own:
``getrusage(RUSAGE_CHILDREN).ru_maxrss`` there is the largest peak RSS of any one pool
worker it started (model load included); ``VmHWM`` of ``/proc/self/status`` is that of
the writer process (Linux; ``ru_maxrss`` of the process elsewhere).

Usage::

    python bench/bench_assess.py [--seeds 7001 7002] [--tiles 2] [--tile-size 60]
                                 [--workers 1 2] [--out DIR] [--data DIR]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SLOPE_LETTERS = tuple("ABDEFGHIJ")
WIDTH_LETTERS = ("C", "K")
MEASURED = ("compliant", "non_compliant", "review")


def _scenes(root: Path) -> list[Path]:
    if (root / "truth.gpkg").is_file():
        return [root]
    return sorted(p.parent for p in root.glob("*/truth.gpkg"))


def _fields(letters) -> list[str]:
    from rampgis.rules import SUBFEATURES

    return [k for k in SUBFEATURES if k[0] in letters]


def _own_peak_kib() -> int:
    """Peak RSS of this process (VmHWM: ``ru_maxrss`` would keep the spawning parent's)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _run_child(scenes: list[str], out_dir: str, workers: int, detector: str, segmenter: str,
               queue) -> None:
    """Assess every scene with *workers* processes; put the per-scene results on *queue*."""
    from rampgis.pipeline import assess

    runs = []
    for scene in scenes:
        tiles = sorted(str(p) for p in Path(scene).glob("tile_*_unlabeled.laz"))
        gpkg = Path(out_dir) / f"{Path(scene).name}_w{workers}.gpkg"
        s = assess(tiles, gpkg, workers=workers, weights_detector=detector,
                   weights_segmenter=segmenter, overwrite=True, progress=False)
        runs.append({"scene": scene, "gpkg": str(gpkg), "n_points": s.n_points,
                     "elapsed_s": s.elapsed_s, "stage_s": dict(s.stage_s),
                     "failed": dict(s.errors)})
    queue.put({
        "runs": runs,
        "rss_children_kib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss,
        "rss_self_kib": _own_peak_kib(),
    })


def _assess_in_fresh_process(scenes, out_dir, workers, detector, segmenter) -> dict:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_run_child,
                       args=([str(s) for s in scenes], str(out_dir), workers, detector,
                             segmenter, queue))
    t0 = time.perf_counter()
    proc.start()
    res = queue.get()
    proc.join()
    res["process_s"] = time.perf_counter() - t0
    if proc.exitcode:
        raise SystemExit(f"assess with {workers} worker(s) exited with {proc.exitcode}")
    return res


def _accuracy(runs: list[dict]) -> dict:
    import geopandas as gpd

    from rampgis.gis.read import read_ramps
    from rampgis.pipeline.demo import compare_with_truth

    slope_f, width_f = _fields(SLOPE_LETTERS), _fields(WIDTH_LETTERS)
    acc = {"truth": 0, "found": 0, "extra": 0, "qc_pass": 0, "equal": 0, "same": 0, "review": 0,
           "danger": 0, "violating": 0, "measured": 0, "no_outline": 0, "decided": 0,
           "decided_equal": 0}
    slope_err: list[float] = []
    width_err: list[float] = []
    for run in runs:
        ramps = read_ramps(run["gpkg"])
        # compare_with_truth places a ramp without an outline at its lon / lat
        acc["no_outline"] += int((ramps.geometry.isna() | ramps.geometry.is_empty).sum())
        truth = gpd.read_file(Path(run["scene"]) / "truth.gpkg", layer="truth_ramps")
        cmp = compare_with_truth(ramps, truth)
        acc["truth"] += cmp.n_truth
        acc["found"] += cmp.n_found
        acc["extra"] += cmp.n_extra
        by_id = {str(r): i for i, r in enumerate(ramps["ramp_id"])}
        t_by_id = {str(r): i for i, r in enumerate(truth["ramp_id"])}
        for rid, tid, status, tstatus in cmp.pairs:
            row = ramps.iloc[by_id[rid]]
            trow = truth.iloc[t_by_id[tid]]
            if status == "compliant" and tstatus != "compliant":
                acc["danger"] += 1
                # the truth beyond a limit by any amount (not only inside its margin)
                acc["violating"] += not bool(trow.get("compliant", False))
            if bool(row["qc_pass"]):
                acc["qc_pass"] += 1
                acc["review"] += status == "review"
                acc["equal"] += status != "review" and status == tstatus
                acc["same"] += status == tstatus
                # a truth clear of every limit's margin can be found strictly equal
                acc["decided"] += tstatus != "review"
                acc["decided_equal"] += tstatus != "review" and status == tstatus
            if status not in MEASURED:
                continue
            acc["measured"] += 1
            for fields, errs in ((slope_f, slope_err), (width_f, width_err)):
                for k in fields:
                    a, b = row.get(k), trow.get(k)
                    if a is None or b is None or not np.isfinite(a) or not np.isfinite(b):
                        continue
                    errs.append(abs(float(a) - float(b)))
    acc["slope_mae"] = float(np.mean(slope_err)) if slope_err else float("nan")
    acc["width_mae"] = float(np.mean(width_err)) if width_err else float("nan")
    acc["n_slope"], acc["n_width"] = len(slope_err), len(width_err)
    return acc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None,
                    help="a `rampgis synth` folder or a folder of them (default: generate)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[7001, 7002],
                    help="seeds of the generated scenes (models never saw them)")
    ap.add_argument("--tiles", type=int, default=2, help="tiles per generated scene")
    ap.add_argument("--tile-size", type=float, default=60.0, help="tile edge, metres")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", type=Path, default=None,
                    help="folder for generated scenes and outputs (default: a temporary one)")
    ap.add_argument("--detector", default="detector")
    ap.add_argument("--segmenter", default="segmenter")
    args = ap.parse_args()

    tmp = None
    if args.out is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_assess_")
        args.out = Path(tmp.name)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.data is not None:
        scenes = _scenes(args.data)
        if not scenes:
            sys.exit(f"{args.data}: no truth.gpkg there or one level down")
    else:
        from rampgis.synth.generate import generate_scene

        scenes = []
        t0 = time.perf_counter()
        for seed in args.seeds:
            d = args.out / f"s{seed}"
            generate_scene(d, n_tiles=args.tiles, seed=seed, tile_size_m=args.tile_size,
                           progress=False)
            scenes.append(d)
        print(f"generated {len(scenes)} scene(s) x {args.tiles} tile(s) of "
              f"{args.tile_size:g} m, seeds {' '.join(map(str, args.seeds))}, "
              f"in {time.perf_counter() - t0:.1f} s")
    n_tiles = sum(len(list(s.glob("tile_*_unlabeled.laz"))) for s in scenes)
    print(f"{len(scenes)} scene(s), {n_tiles} unlabeled tile(s), CPUs {mp.cpu_count()}, "
          f"detector {args.detector}, segmenter {args.segmenter}\n")

    results = []
    for w in args.workers:
        res = _assess_in_fresh_process(scenes, args.out, w, args.detector, args.segmenter)
        failed = {k: v for r in res["runs"] for k, v in r["failed"].items()}
        for src, err in failed.items():
            print(f"workers {w}: failed {src}: {err}")
        res["acc"] = _accuracy(res["runs"])
        res["workers"] = w
        results.append(res)

    print("accuracy against truth (matched by location)")
    print(f"{'workers':>7} {'recall':>12} {'extra':>5} {'QC pass':>7} {'status =':>10} "
          f"{'review':>6} {'same incl. review':>17} {'compl. but not':>14} "
          f"{'of them violating':>17} {'truth decided':>13} "
          f"{'slope MAE %':>14} {'width MAE in':>15}")
    for r in results:
        a = r["acc"]
        recall = a["found"] / max(a["truth"], 1)
        print(f"{r['workers']:>7} {a['found']:>3}/{a['truth']:<3} {recall:.2f} "
              f"{a['extra']:>5} {a['qc_pass']:>7} {a['equal']:>4}/{a['qc_pass']:<3}  "
              f"{a['review']:>6} {a['same']:>9}/{a['qc_pass']:<7} {a['danger']:>14} "
              f"{a['violating']:>17} {a['decided_equal']:>6}/{a['decided']:<6} "
              f"{a['slope_mae']:>7.2f} (n={a['n_slope']:<3}) "
              f"{a['width_mae']:>7.2f} (n={a['n_width']:<3})")
    for r in results:
        if r["acc"]["no_outline"]:
            print(f"  workers {r['workers']}: {r['acc']['no_outline']} ramp row(s) without an "
                  "outline, matched by their lon/lat point")
    print("  same incl. review: QC-passed matched ramps with the truth's status, review "
          "included")
    print("  compl. but not: called compliant, truth review or non_compliant; of them "
          "violating: the truth beyond a limit by any amount")
    print("  status =: QC-passed matched ramps whose status equals the truth's (found review "
          "never counts);\n  review: of those, found review; truth decided: of the QC-passed "
          "matched ramps whose truth is not review\n  (clear of every limit's margin), those "
          "found with the truth's status; MAE over matched measured ramps,\n  every "
          "sub-measurement both sides hold")

    print("\nspeed")
    print(f"{'workers':>7} {'points':>11} {'wall s':>8} {'points/s':>10} {'ratio':>6} "
          f"{'peak worker MiB':>15} {'peak writer MiB':>15}")
    base = None
    for r in results:
        pts = sum(x["n_points"] for x in r["runs"])
        wall = sum(x["elapsed_s"] for x in r["runs"])
        rate = pts / wall if wall > 0 else 0.0
        base = rate if base is None else base
        print(f"{r['workers']:>7} {pts:>11,} {wall:>8.1f} {rate:>10,.0f} "
              f"{rate / base if base else 0.0:>6.2f} {r['rss_children_kib'] / 1024:>15.0f} "
              f"{r['rss_self_kib'] / 1024:>15.0f}")
    print(f"  wall: sum over the {len(scenes)} scene runs of RunSummary.elapsed_s (pool start "
          "and model loads included);\n  ratio: points/s against the first row")

    from rampgis.pipeline.run import STAGES

    print("\nshare of summed stage time (RunSummary.stage_s, summed over tiles)")
    names = list(STAGES) + sorted({k for r in results for x in r["runs"] for k in x["stage_s"]}
                                  - set(STAGES))
    print(f"{'workers':>7} {'total s':>8} " + " ".join(f"{n:>8}" for n in names))
    for r in results:
        st = {n: sum(x["stage_s"].get(n, 0.0) for x in r["runs"]) for n in names}
        tot = sum(st.values())
        print(f"{r['workers']:>7} {tot:>8.1f} "
              + " ".join(f"{100 * st[n] / tot if tot else 0.0:>7.1f}%" for n in names))
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
