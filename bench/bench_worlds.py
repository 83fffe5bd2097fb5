"""Detection across worlds: leave-one-world-out training, calibration, PR curves.

Worlds (:mod:`rampgis.synth.worlds`) vary the scanner model (MX9-like X pair,
perpendicular profilers, a 32-beam spinning head), point density, range noise, intensity
calibration (16-bit, raw 8-bit, none) and the street style (suburban, downtown,
residential, ramp-free). Steps, each a subcommand:

``data ROOT``
    Write the scenes: ``train/`` (every world), ``cal/`` (calibration split),
    ``test/`` (held-out seeds of every world), ``free/`` (ramp-free tiles at about
    100 pts/m^2 and 2 000-3 000 pts/m^2 from every scanner). Parallel over ``--jobs``.
``train ROOT --model NAME``
    Train ``all`` (every world) or a leave-out model: ``no-<scanner>``, ``no-<style>``
    or both, ``no-multibeam_32+downtown`` (those worlds are left out of train and cal;
    the test table then splits into seen worlds, unseen scanner, unseen style, both).
``calibrate ROOT --model NAME``
    Fit the isotonic calibration and threshold on ``cal/`` (worlds the model trained on)
    and store them in the weights' JSON.
``eval ROOT --model NAME [--model ...]``
    Per-world table (recall, precision at the calibrated threshold, AP@0.5), the left-out
    world of each leave-one-out model, false boxes per km^2 of ramp-free streets, and
    the PR curves per world as a PNG.

Run: ``python bench/bench_worlds.py data /tmp/worlds --jobs 2`` and so on; nothing here
is a test.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rampgis.synth.worlds import SCANNER_MODELS, WORLDS, World, generate_world_scene

STYLES = ("suburban", "downtown", "residential", "ramp_free")
SPLITS = {"train": (20000, 3), "cal": (30000, 1), "test": (40000, 2)}
FREE_DENSITIES = {"sparse": (90.0, 110.0), "dense": (2000.0, 3000.0)}
#: Ramps sparser than this (120-123 points per m^2 of their box; the sparsest of the 26
#: real crops has about 100) are "difficult": counted apart, neither found nor missed.
MIN_DENSITY = 50.0


def _recipes():
    from rampgis.detect.augment import AugmentConfig

    return {
        # the shipped detector's recipe
        "v1": AugmentConfig(p_drop_intensity=0.1),
        # v1 and another scanner's look: points on rings or parallel profiles only, and a
        # density that swells and fades across the patch
        "v2": AugmentConfig(p_drop_intensity=0.1, p_scan_pattern=0.3, p_density_field=0.3),
    }


def _jobs_for(root: Path) -> list[tuple[str, World, int]]:
    jobs = []
    names = sorted(WORLDS)
    for split, (base, n) in SPLITS.items():
        for wi, name in enumerate(names):
            w = WORLDS[name]
            count = max(1, n // 2) if w.style == "ramp_free" else n
            for k in range(count):
                seed = base + 100 * wi + k
                jobs.append((str(root / split / f"{name}-s{seed}"), w, seed))
    for si, sc in enumerate(sorted(SCANNER_MODELS)):
        for di, (tag, dens) in enumerate(FREE_DENSITIES.items()):
            w = World(name=f"{sc}-ramp_free-{tag}", scanner=sc, style="ramp_free",
                      density_pts_m2=dens, intensity=(0.5, 0.5, 0.0))
            for k in range(1):
                seed = 50000 + 100 * si + 10 * di + k
                jobs.append((str(root / "free" / f"{w.name}-s{seed}"), w, seed))
    return jobs


def _one(job) -> tuple[str, int, float]:
    out, w, seed = job
    if (Path(out) / "ramps.json").exists():
        return out, -1, 0.0
    t0 = time.perf_counter()
    res = generate_world_scene(out, w, seed=seed, n_tiles=1, crs="EPSG:32610")
    return out, res.n_points, time.perf_counter() - t0


def cmd_data(args) -> None:
    root = Path(args.root)
    jobs = _jobs_for(root)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        for out, n, dt in pool.map(_one, jobs):
            print(f"{out}: {n} points, {dt:.1f} s" if n >= 0 else f"{out}: exists", flush=True)
    print(f"{len(jobs)} scenes in {time.perf_counter() - t0:.0f} s")


def _unseen(model: str) -> set[str]:
    """Scanner models and styles a model never trained on: ``all`` none, ``no-A+B`` A and
    B, ``old`` (the detector trained on the default generator only) every scanner but
    the MX9 pair and every style but suburban."""
    model = model.split("@", 1)[0]  # a recipe's suffix (no-x@v2) names no world
    if model.startswith("all"):  # all, or a variant of it (all-v1 ...)
        return set()
    if model == "old":
        return (set(SCANNER_MODELS) | set(STYLES)) - {"mx9_x_pair", "suburban"}
    what = set(model.removeprefix("no-").split("+"))
    known = set(SCANNER_MODELS) | set(STYLES)
    if not model.startswith("no-") or not what <= known:
        raise SystemExit(f"unknown model {model!r}: all, old or no-<scanner|style>[+<...>]")
    return what


def _left_out(model: str) -> tuple[str, ...]:
    """World names a model never saw (a world is unseen when its scanner or style is)."""
    what = _unseen(model)
    return tuple(sorted(n for n, w in WORLDS.items() if {w.scanner, w.style} & what))


def _dirs(root: Path, split: str, exclude: tuple[str, ...]) -> list[Path]:
    out = []
    for d in sorted((root / split).iterdir()):
        world = d.name.rsplit("-s", 1)[0]
        if world not in exclude:
            out.append(d)
    return out


def _weights(root: Path, model: str) -> Path:
    return root / "models" / f"detector-{model}.pt"


def cmd_prerender(args) -> None:
    """Pre-render the train scenes into the shared cache (part *k* of *n*)."""
    from rampgis.detect.sampler import load_sources
    from rampgis.evaluate.splits import default_real_dir

    root = Path(args.root)
    dirs = _dirs(root, "train", ())[args.part::args.of]
    real = default_real_dir() if args.part == 0 else None
    load_sources(dirs, real_dir=real, cache_dir=root / "cache", pixel_m=0.1, progress=True)


def cmd_train(args) -> None:
    import torch

    from rampgis.detect.sampler import SamplerConfig
    from rampgis.detect.train import train_detector
    from rampgis.evaluate.splits import default_real_dir

    torch.set_num_threads(args.threads)
    recipes = _recipes()
    root = Path(args.root)
    dirs = _dirs(root, "train", _left_out(args.model))
    out = _weights(root, args.model)
    print(f"train {args.model}: {len(dirs)} scenes -> {out}", flush=True)
    real = default_real_dir() if args.real else None
    sampler = SamplerConfig(augment=recipes[args.recipe])
    m = train_detector(data_dirs=dirs, real_dir=real, out_path=out, seed=args.seed,
                       steps=args.steps, cache_dir=root / "cache", progress=True,
                       sampler=sampler)
    print(json.dumps(m.get("final_loss", {})), m.get("wall_s"))
    record_worlds(out, dirs)


def record_worlds(weights: Path, dirs: list[Path]) -> None:
    """Add the training worlds (from each scene's ramps.json) to the weights' metadata."""
    from rampgis.weights import read_metadata, update_metadata

    worlds = sorted({json.loads((d / "ramps.json").read_text()).get("world") or "default"
                     for d in dirs})
    training = dict(read_metadata(weights)["training"])
    training["worlds"] = {
        "names": worlds,
        "scanner_models": sorted({WORLDS[w].scanner for w in worlds if w in WORLDS}),
        "street_styles": sorted({WORLDS[w].style for w in worlds if w in WORLDS}),
        "scenes": len(dirs),
        "generator": "bench/bench_worlds.py data (rampgis.synth.worlds), seeds "
                     f"{SPLITS['train'][0]}+",
    }
    update_metadata(weights, {"training": training})


def _detector(path: Path):
    from rampgis.detect.infer import Detector

    return Detector.load(path)


def _cached_run(root: Path, model: str, split: str, dirs: list[Path]):
    """Raw detections of *model* on the tiles of *dirs* (cached as .npz per model/split)."""
    from rampgis.evaluate.detection import (
        TileDetections,
        detect_scene,
        scene_tiles,
        truth_boxes,
    )

    cache = root / "runs" / f"{model}-{split}.json"
    tiles = [t for d in dirs for t in scene_tiles(d)]
    want = {str(t) for t in tiles}
    rows = json.loads(cache.read_text()) if cache.exists() else []
    if not want <= {r["tile"] for r in rows}:
        det = _detector(_weights(root, model))
        t0 = time.perf_counter()
        items = detect_scene(tiles, det, progress=True)
        print(f"  {model} on {split}: {len(tiles)} tiles in {time.perf_counter() - t0:.0f} s")
        rows = [{"tile": str(i.tile), "world": i.world, "boxes": i.boxes.tolist(),
                 "scores": i.scores.tolist(), "truth": i.truth.tolist(),
                 "whole": i.whole.tolist(), "area_km2": i.area_km2,
                 "density": i.density.tolist()} for i in items]
        cache.parent.mkdir(parents=True, exist_ok=True)
        cache.write_text(json.dumps(rows))
    out = []
    for r in rows:
        if r["tile"] not in want:
            continue
        if "density" not in r:  # runs cached before densities were kept
            labeled = Path(r["tile"].replace("_unlabeled", ""))
            r["density"] = truth_boxes(labeled, density=True)[3].tolist()
        out.append(TileDetections(Path(r["tile"]), r["world"],
                                  np.array(r["boxes"]).reshape(-1, 4), np.array(r["scores"]),
                                  np.array(r["truth"]).reshape(-1, 4),
                                  np.array(r["whole"], bool), r["area_km2"],
                                  np.array(r["density"], float)))
    return out


def cmd_calibrate(args) -> None:
    from rampgis.detect.calibrate import fit_calibration
    from rampgis.evaluate.detection import matched_scores
    from rampgis.weights import set_calibration

    root = Path(args.root)
    left = _left_out(args.model)
    dirs = _dirs(root, "cal", left)
    items = _cached_run(root, args.model, "cal", dirs)
    s, tp, n = matched_scores(items, args.min_density)
    cal = fit_calibration(s, tp, target_precision=args.precision,
                          info={"split": "cal", "worlds": sorted({i.world for i in items}),
                                "n_truth": n, "tiles": len(items),
                                "min_density_pts_m2": args.min_density})
    set_calibration(_weights(root, args.model), cal.to_json())
    print(f"{args.model}: {len(s)} detections, {n} truth; threshold {cal.threshold:.3f} "
          f"(raw {np.interp(cal.threshold, cal.calibrated, cal.raw):.3f})")


def _fmt(m) -> str:
    return (f"{m.tp + m.fn:>5} {m.tp + m.fp:>5} {m.recall:>7.3f} {m.precision:>7.3f} "
            f"{m.ap:>7.3f}")


def cmd_eval(args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rampgis.detect.calibrate import Calibration, precision_recall_curve
    from rampgis.evaluate.detection import false_boxes_per_km2, matched_scores, pooled_metrics
    from rampgis.weights import read_metadata

    root = Path(args.root)
    summary = {}
    ncols = min(2, len(args.model))
    nrows = -(-len(args.model) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6 * ncols, 5 * nrows), squeeze=False)
    for ax in axes.flat[len(args.model):]:
        ax.set_visible(False)
    for ax, model in zip(axes.flat, args.model, strict=False):
        meta = read_metadata(_weights(root, model))
        cal = Calibration.from_json(meta["calibration"]) if "calibration" in meta else None
        thr = cal.threshold if cal else 0.3
        left = _left_out(model)
        items = _cached_run(root, model, "test", _dirs(root, "test", ()))
        free = _cached_run(root, model, "free", [d for d in sorted((root / "free").iterdir())])
        print(f"\n{model}: threshold {thr:.3f} ({'calibrated' if cal else 'raw'}); "
              f"never saw: {', '.join(left) or '-'}")
        print(f"ramps >= {args.min_density:.0f} pts/m^2 (sparser ones: 'incl.' rows)")
        print(f"{'world':<36} {'truth':>5} {'dets':>5} {'recall':>7} {'prec':>7} {'AP@0.5':>7}")
        rows = {}
        for w in sorted({i.world for i in items}):
            sub = [i for i in items if i.world == w]
            if not sum(len(i.truth) for i in sub):
                continue
            m = pooled_metrics(sub, threshold=thr, calibration=cal,
                               min_density_pts_m2=args.min_density)
            rows[w] = m.as_dict()
            mark = " *" if w in left else ""
            print(f"{w + mark:<36} {_fmt(m)}")
            s, tp, n = matched_scores(sub, args.min_density)
            if cal is not None:
                s = cal(s)
            p, r, _ = precision_recall_curve(s, tp, n)
            ax.plot(r, p, lw=2.0 if w in left else 0.8, label=w + mark)
        what = _unseen(model)

        def category(name: str | None, left=left, what=what) -> str:
            w = WORLDS.get(name or "")
            if w is None or name not in left:
                return "seen worlds"
            new_sc, new_st = w.scanner in what, w.style in what
            return ("never seen: scanner + style" if new_sc and new_st
                    else "never seen: scanner" if new_sc else "never seen: style")

        groups: dict[str, list] = {}
        for i in items:
            groups.setdefault(category(i.world), []).append(i)
        if left:
            groups["never seen: all"] = [i for i in items if i.world in left]
        for g, sub in groups.items():
            if sub and sum(len(i.truth) for i in sub):
                m = pooled_metrics(sub, threshold=thr, calibration=cal,
                                   min_density_pts_m2=args.min_density)
                rows[g] = m.as_dict()
                print(f"{'= ' + g:<36} {_fmt(m)}")
                m = pooled_metrics(sub, threshold=thr, calibration=cal)
                rows[g + " (all densities)"] = m.as_dict()
                print(f"{'  incl. < ' + str(int(args.min_density)) + ' pts/m2':<36} {_fmt(m)}")
        fpk = {}
        for tag in FREE_DENSITIES:
            sub = [i for i in free if f"-{tag}-" in i.tile.parent.name]
            fpk[tag] = false_boxes_per_km2(sub, thr, cal)
            print(f"false boxes per km^2, ramp-free streets, {tag}: {fpk[tag]:.1f} "
                  f"({sum(len(i.scores) for i in sub)} raw boxes >= 0.05 on {len(sub)} tiles)")
        fpk["test_ramp_free"] = false_boxes_per_km2(items, thr, cal)
        summary[model] = {"threshold": thr, "worlds": rows, "false_per_km2": fpk,
                          "left_out": list(left)}
        ax.set(title=f"{model} (thick: never seen)", xlabel="recall", ylabel="precision",
               xlim=(0, 1.02), ylim=(0, 1.02))
        ax.legend(fontsize=6, loc="lower left")
    out_png = Path(args.png)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    print(f"\nPR curves: {out_png}")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=1) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("data", help="write the world scenes")
    p.add_argument("root")
    p.add_argument("--jobs", type=int, default=2)
    p.set_defaults(func=cmd_data)
    p = sub.add_parser("prerender", help="fill the raster cache (run parts in parallel)")
    p.add_argument("root")
    p.add_argument("--part", type=int, default=0)
    p.add_argument("--of", type=int, default=1)
    p.set_defaults(func=cmd_prerender)
    p = sub.add_parser("train", help="train one model")
    p.add_argument("root")
    p.add_argument("--model", default="all")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--real", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--recipe", choices=("v1", "v2"), default="v1",
                   help="augmentations (v2: v1 plus scan patterns and density fields); "
                        "name the model NAME@v2 to keep both")
    p.set_defaults(func=cmd_train)
    p = sub.add_parser("calibrate", help="fit the calibration of one model")
    p.add_argument("root")
    p.add_argument("--model", default="all")
    p.add_argument("--precision", type=float, default=0.95)
    p.add_argument("--min-density", type=float, default=MIN_DENSITY)
    p.set_defaults(func=cmd_calibrate)
    p = sub.add_parser("eval", help="evaluate models per world")
    p.add_argument("root")
    p.add_argument("--model", action="append", required=True)
    p.add_argument("--png", default="worlds_pr.png")
    p.add_argument("--json", default=None)
    p.add_argument("--min-density", type=float, default=MIN_DENSITY)
    p.set_defaults(func=cmd_eval)
    args = ap.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
