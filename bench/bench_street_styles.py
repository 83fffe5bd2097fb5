"""Time :meth:`StreetScene.evaluate` on 1e6 points for each street style.

The ground features of the non-default styles are applied per street cell with a
bounding-box prefilter; this prints the evaluate time of each preset next to
``"suburban"`` (no features) and the ratio. Run as
``python bench/bench_street_styles.py [n_points] [seed]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from rampgis.synth.styles import STREET_STYLES
from rampgis.synth.surfaces import build_street_scene


def main(n: int = 1_000_000, seed: int = 3, repeat: int = 3) -> dict[str, float]:
    xy = np.random.default_rng(0).uniform(0.0, 60.0, (n, 2))
    out: dict[str, float] = {}
    for name in STREET_STYLES:
        scene = build_street_scene(seed, style=name)
        scene.evaluate(xy[:1000])
        best = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            scene.evaluate(xy)
            best = min(best, time.perf_counter() - t0)
        out[name] = best
        print(f"{name:12s} {len(scene._features):3d} features  evaluate({n:.0e} pts) "
              f"{best:.3f} s  x{best / out['suburban']:.2f} of suburban")
    return out


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:]]
    main(*args)
