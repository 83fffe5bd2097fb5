"""Accuracy of the CEM-5773ADE measurements on synthetic labeled ramps.

For each seed: ``sample_ramp_crop`` (realistic density and noise, dome relief, joints,
curb faces) -> corners (the TRUE corners, and end to end from ``analyze_ramp``) ->
``measure_ramp`` -> ``judge``. Prints the mean absolute error per feature against the
designed truth, the verdict agreement and two counts of wrong *compliant* verdicts:
``danger`` (called compliant while the truth violates a limit by more than the rule set's
tolerance) and ``violating`` (called compliant while the truth violates a limit by any
amount, however small).

Variants (``--variants``) compare measurement options on the true corners in the same
process: the paper's neighbourhood / line model / break monitor against the defaults.

Run: ``python bench/bench_measure_accuracy.py --seeds 60``
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

from rampgis.measure import MeasureParams, measure_ramp
from rampgis.rules import FEATURES, SUBFEATURES, judge, load_rules
from rampgis.synth import sample_ramp_crop
from rampgis.synth.truth import CORNER_NAMES

#: The paper's protocol taken literally: 300 nearest points, free SVD line with
#: drop-only 1/4 in rejection, corner-to-corner lines, consecutive-slope monitor.
PAPER = MeasureParams(n_nearest=300, line_fit="svd", along_frame=False, break_method="paper")

VARIANTS = {
    "default": MeasureParams(),
    "paper protocol": PAPER,
    "300 nearest": MeasureParams(n_nearest=300),
    "svd line": MeasureParams(line_fit="svd"),
    "strip neighbourhood": MeasureParams(neighbourhood="strip"),
    "along the frame": MeasureParams(along_frame=True),
    "paper break": MeasureParams(break_method="paper"),
}


def true_corners(truth) -> np.ndarray:
    return np.array([truth.corners[n] for n in CORNER_NAMES], dtype=np.float64)


def geometry_corners(ramp):
    """Corners as ``process_ramp`` has them: the geometry's, settled on the labels."""
    from rampgis.geometry import analyze_ramp
    from rampgis.measure.process import settle_outline

    geom, _ = settle_outline(ramp, analyze_ramp(ramp))
    return geom.corners_m, geom.qc.passed, list(geom.qc.reasons)


def dangerous(verdict, truth, rules, *, beyond_margin: bool = True) -> bool:
    """Called compliant while some truth feature is beyond its limit (by more than the
    rule set's margin, or with ``beyond_margin=False`` by any amount)."""
    if verdict.status != "compliant":
        return False
    for letter, rule in rules.features.items():
        worst = truth.verdict.worst.get(letter)
        if worst is None:
            continue
        margin = rules.margin(letter) if beyond_margin else 0.0
        if (rule.max is not None and worst > rule.max + margin) or (
            rule.min is not None and worst < rule.min - margin
        ):
            return True
    return False


_GEOMETRY_CACHE: dict[int, tuple] = {}


def run(seeds, params, corners_from: str, rules, density: float = 1500.0):
    err = {k: [] for k in SUBFEATURES}
    missing = {k: 0 for k in SUBFEATURES}
    agree = danger = violating = qc_failed = 0
    t_meas = t_geom = 0.0
    for seed in seeds:
        ramp, truth = sample_ramp_crop(seed=seed, density_pts_m2=density)
        qc_pass, reasons = True, []
        t0 = time.perf_counter()
        if corners_from == "true":
            corners = true_corners(truth)
        else:
            key = (seed, density)
            if key not in _GEOMETRY_CACHE:
                _GEOMETRY_CACHE[key] = geometry_corners(ramp)
            corners, qc_pass, reasons = _GEOMETRY_CACHE[key]
        t1 = time.perf_counter()
        # end to end measures as process_ramp does (outline settled on the labels)
        m = measure_ramp(ramp.xyz_m, corners, labels=ramp.labels, params=params)
        t2 = time.perf_counter()
        t_geom += t1 - t0
        t_meas += t2 - t1
        v = judge(m.values, rules, qc_pass=qc_pass, qc_reasons=reasons,
                  lower_bounds=m.lower_bounds)
        qc_failed += v.status == "qc_failed"
        agree += v.status == truth.verdict.status
        danger += dangerous(v, truth, rules)
        violating += dangerous(v, truth, rules, beyond_margin=False)
        for k in SUBFEATURES:
            tv, mv = truth.values.get(k), m.values.get(k)
            if tv is None:
                continue
            if mv is None:
                missing[k] += 1
            else:
                err[k].append(abs(mv - tv))
    n = len(seeds)
    return dict(err=err, missing=missing, agree=agree / n, danger=danger, violating=violating,
                qc_failed=qc_failed,
                t_meas=t_meas / n, t_geom=t_geom / n)


def feature_table(results: dict[str, dict]) -> None:
    names = list(results)
    print(f"{'feature':8s} " + " ".join(f"{n[:22]:>22s}" for n in names))
    for letter in FEATURES:
        subs = [k for k in SUBFEATURES if k[0] == letter]
        cells = []
        for n in names:
            errs = [e for k in subs for e in results[n]["err"][k]]
            miss = sum(results[n]["missing"][k] for k in subs)
            mae = float(np.mean(errs)) if errs else math.nan
            p95 = float(np.percentile(errs, 95)) if errs else math.nan
            cells.append(f"{mae:7.3f} p95 {p95:6.2f} m{miss:<3d}")
        unit = "in" if letter in "CKLMN" else "pct"
        print(f"{letter + ' ' + unit:8s} " + " ".join(f"{c:>22s}" for c in cells))
    for key, fmt in (("agree", "{:22.1%}"), ("danger", "{:22d}"),
                     ("violating", "{:22d}"), ("qc_failed", "{:22d}"),
                     ("t_meas", "{:21.3f}s")):
        print(f"{key:8s} " + " ".join(fmt.format(results[n][key]) for n in names))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=60)
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--variants", action="store_true", help="compare measurement options")
    ap.add_argument("--no-geometry", action="store_true", help="true corners only")
    ap.add_argument("--density", type=float, default=1500.0,
                    help="points per m2 of the variants' crops")
    args = ap.parse_args()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    rules = load_rules("caltrans")
    print(f"{len(seeds)} synthetic ramps (1500 pts/m2, 3 mm noise), rules {rules.name}; "
          "cells: MAE, 95th percentile of |error|, m = count not measured\n")
    results = {"true corners": run(seeds, MeasureParams(), "true", rules)}
    if not args.no_geometry:
        results["end to end"] = run(seeds, MeasureParams(), "geometry", rules)
        results["end to end, paper"] = run(seeds, PAPER, "geometry", rules)
    feature_table(results)
    print("(end-to-end timing of the geometry stage, per ramp: "
          f"{results.get('end to end', {}).get('t_geom', float('nan')):.2f} s)")
    if args.variants:
        print(f"\nmeasurement variants on the true corners ({args.density:g} pts/m2):")
        var = {name: run(seeds, p, "true", rules, args.density) for name, p in VARIANTS.items()}
        feature_table(var)
        for name, p in VARIANTS.items():
            diff = {f.name: getattr(p, f.name) for f in dataclasses.fields(p)
                    if getattr(p, f.name) != getattr(MeasureParams(), f.name)}
            print(f"  {name}: {diff or 'defaults'}")


if __name__ == "__main__":
    main()
