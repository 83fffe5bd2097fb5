"""Top-down figures of three real crops for the documentation: docs/figures/<crop>.png.

Run: ``python bench/make_figures.py [FOLDER] [--crops A B C]`` (folder as in
``bench_real_crops.py``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bench_real_crops import default_folder

from rampgis.io import read_tile
from rampgis.measure.plot import plot_ramp
from rampgis.measure.process import process_ramp
from rampgis.ramp import LabeledRamp

DEFAULT_CROPS = (
    "ChicoADA145_r1_Right_GND_0",
    "SF1_19_run3_1_Left_gnd_3_2",
    "woodlandADA_r11_Right_GND_3",
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", nargs="?", type=Path, default=default_folder())
    ap.add_argument("--crops", nargs="+", default=list(DEFAULT_CROPS))
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parents[1] / "docs" / "figures")
    args = ap.parse_args()
    for name in args.crops:
        path = args.folder / f"{name}.las"
        ramp = LabeledRamp.from_tile(read_tile(path), ramp_id=name)
        res = process_ramp(ramp)
        out = plot_ramp(ramp, res.geometry, res.measurements, args.out / f"{name}.png",
                        verdict=res.verdict)
        print(f"{name}: {res.verdict.status} -> {out}")


if __name__ == "__main__":
    main()
