"""Component segmenter: Dice per component on held-out ramps, beside the paper's table.

Scores the segmenter (per 3-D point and per 256-pixel, see
:mod:`rampgis.segment.evaluate`) on the held-out synthetic crops
(``<heldout>/s*/crops/*.laz``) and on the held-out part of the real-crop split
(:func:`rampgis.evaluate.splits.real_split`), prints one table per set beside the
paper's SAM numbers (tested on 61 real ramps), and the inference time per ramp on this
CPU (image + net + point labels, one thread). The real crops are never copied.

Run: ``python bench/bench_segment.py [--weights PATH] [--heldout DIR] [--real DIR]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from rampgis.evaluate.splits import default_real_dir, real_split_paths
from rampgis.ramp import RAMP_CODES
from rampgis.segment.evaluate import evaluate_crops, summarize
from rampgis.segment.infer import load_segmenter

PAPER = {120: 0.842, 121: 0.882, 122: 0.880, 123: 0.890, 124: 0.822, 125: 0.822,
         "mean": 0.857}
NAMES = {120: "center ramp", 121: "warning surface", 122: "left flare", 123: "right flare",
         124: "landing", 125: "gutter", "mean": "mean"}


def table(title: str, summary: dict) -> str:
    lines = [f"\n{title}  ({summary['n_crops']} crops, "
             f"{summary['seconds_per_crop'] * 1000:.0f} ms per ramp)",
             f"{'component':<16} {'point Dice':>10} {'pixel Dice':>10} {'paper (SAM)':>11}"]
    for key in (*RAMP_CODES, "mean"):
        p = summary["point_dice"][str(key)]
        q = summary["pixel_dice"][str(key)]
        lines.append(f"{NAMES[key]:<16} {p:>10.3f} {q:>10.3f} {PAPER[key]:>11.3f}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default="segmenter", help="weights file (default: shipped)")
    ap.add_argument("--heldout", type=Path, required=True,
                    help="folder of held-out `rampgis synth` outputs")
    ap.add_argument("--real", type=Path, default=default_real_dir(), help="real crops folder")
    ap.add_argument("--json", type=Path, help="also write the summaries here")
    ap.add_argument("--no-tta", action="store_true", help="no test-time flips / turns")
    ap.add_argument("--flare-sides", action="store_true",
                    help="decide left / right flare geometrically (assign_flare_sides)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    model = load_segmenter(args.weights)
    opts = {"tta": not args.no_tta, "flare_sides": args.flare_sides}
    print(f"options: {opts}")
    out: dict = {"options": opts}
    synth = sorted(args.heldout.glob("s*/crops/*.laz"))
    if synth:
        out["heldout_synthetic"] = summarize(evaluate_crops(model, synth, **opts))
        print(table("held-out synthetic crops", out["heldout_synthetic"]))
    _, held = real_split_paths(args.real)
    if held:
        scores = evaluate_crops(model, held, **opts)
        out["heldout_real"] = summarize(scores)
        print(table("held-out real crops", out["heldout_real"]))
        print("\nper real crop (point Dice):")
        for s in scores:
            vals = " ".join(f"{s.point[c]:.2f}" if np.isfinite(s.point[c]) else "  - "
                            for c in RAMP_CODES)
            print(f"  {s.name:<40} {vals}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
