"""Accuracy on a few synthetic crops (rampgis.synth) with their true corners.

Looser than the benchmark's targets (bench/bench_measure_accuracy.py), but failing
bounds: a regression in any measurement shows here.
"""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.measure import measure_ramp
from rampgis.rules import judge, load_rules
from rampgis.synth import sample_ramp_crop
from rampgis.synth.truth import CORNER_NAMES

BOUNDS = {"slope": 0.3, "length": 0.6, "depth": 2.5, "dws": 1.0}  # percent, inches


def _bound(name: str) -> float:
    if name[0] == "L":
        return BOUNDS["depth"]
    if name[0] in "MN":
        return BOUNDS["dws"]
    return BOUNDS["length"] if name[0] in "CK" else BOUNDS["slope"]


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_true_corners_measure_close_to_the_design(seed):
    ramp, truth = sample_ramp_crop(seed=seed, density_pts_m2=1200.0)
    corners = np.array([truth.corners[n] for n in CORNER_NAMES])
    m = measure_ramp(ramp.xyz_m, corners, labels=ramp.labels)
    bad = {k: (m.values[k], round(tv, 3)) for k, tv in truth.values.items()
           if tv is not None and (m.values[k] is None or abs(m.values[k] - tv) > _bound(k))}
    assert bad == {}
    rules = load_rules("caltrans")
    verdict = judge(m.values, rules)
    if truth.verdict.status == "non_compliant":
        assert verdict.status != "compliant"
