"""Widths C and K on side edges refined on the points (``refine_edges=True``).

Seeded synthetic crops (:func:`rampgis.synth.sample_ramp_crop`, 1500 pts/m2, 3 mm
noise) against their analytic truth, measured from corners that are off the way a
plane intersection puts them off:

* every corner P1-P4 moved along the curb by a seeded N(0, 0.8 in): the sides are
  shifted and turned, the landing width K (on the sides carried up past the ramp)
  errs most;
* one whole side moved 1.5 in (left outward, right inward);
* the true corners: the refinement keeps good corners.

Measured with the current code over seeds 0-9 of the first case: mean |error| of
C 0.38 in, K 0.39 in with the refinement, 0.75 in and 1.78 in without it (worst 0.99 in
against 1.88 / 5.23 in). The bounds sit between.
"""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.measure import measure_ramp
from rampgis.synth import sample_ramp_crop
from rampgis.synth.truth import CORNER_NAMES
from rampgis.units import inches_to_m

IN = inches_to_m(1.0)
SEEDS = tuple(range(10))
#: Seeds of the one-side and true-corner cases.
FEW = SEEDS[:4]
#: Standard deviation of the corner offsets along the curb (inches).
SIGMA_IN = 0.8
C_NAMES = ("C1", "C2", "C3")
K_NAMES = ("K1", "K2", "K3")


def true_corners(truth) -> np.ndarray:
    """(6, 3) corners P1..P6 of the design."""
    return np.array([truth.corners[k] for k in CORNER_NAMES], dtype=np.float64)


def curb_axis(corners: np.ndarray) -> np.ndarray:
    """Unit plan direction P4 -> P3 (along the curb, left to right)."""
    u = corners[2, :2] - corners[3, :2]
    return u / np.hypot(*u)


def errors(m, truth, names) -> np.ndarray:
    """Measured minus true values (inches) of *names*; every one must be measured."""
    missing = [k for k in names if m.values[k] is None]
    assert not missing, {k: m.notes.get(k) for k in missing}
    return np.array([m.values[k] - truth.values[k] for k in names])


@pytest.fixture(scope="module")
def crops():
    """Seed -> (LabeledRamp, RampTruth)."""
    return {s: sample_ramp_crop(seed=s) for s in SEEDS}


@pytest.fixture(scope="module")
def perturbed(crops):
    """``{"refined": {"C": errors, "K": errors}, "corners": {...}}`` (inches) over the
    seeds, each measured on corners P1-P4 moved along the curb by N(0, SIGMA_IN)."""
    out = {"refined": {"C": [], "K": []}, "corners": {"C": [], "K": []}}
    for seed in SEEDS:
        ramp, truth = crops[seed]
        c = true_corners(truth)
        offsets = np.random.default_rng(500 + seed).normal(0.0, SIGMA_IN * IN, 4)
        c[:4, :2] += offsets[:, None] * curb_axis(c)
        for key, refine in (("refined", True), ("corners", False)):
            m = measure_ramp(ramp.xyz_m, c, labels=ramp.labels, refine_edges=refine)
            out[key]["C"].append(errors(m, truth, C_NAMES))
            out[key]["K"].append(errors(m, truth, K_NAMES))
    return {k: {f: np.concatenate(v) for f, v in d.items()} for k, d in out.items()}


@pytest.mark.parametrize(("family", "mean_in", "max_in"), [("C", 0.45, 1.2), ("K", 0.45, 1.2)])
def test_refined_widths_from_perturbed_corners(perturbed, family, mean_in, max_in):
    """Mean |error| 0.38 (C) / 0.39 (K) in, worst 0.99 in; without the refinement
    0.75 / 1.78 in, worst 1.88 / 5.23 in."""
    err = np.abs(perturbed["refined"][family])
    assert err.mean() <= mean_in, f"{family} mean |error| {err.mean():.3f} in"
    assert err.max() <= max_in, f"{family} worst |error| {err.max():.2f} in"


@pytest.mark.parametrize(("family", "ratio"), [("C", 0.7), ("K", 0.4)])
def test_refinement_cuts_the_width_error(perturbed, family, ratio):
    """The refined mean |error| is 0.51 (C) and 0.22 (K) of the corners' one."""
    refined = np.abs(perturbed["refined"][family]).mean()
    kept = np.abs(perturbed["corners"][family]).mean()
    assert kept > 0.55, f"{family}: the corners' mean |error| {kept:.2f} in is too small"
    assert refined <= ratio * kept, f"{family}: {refined:.3f} in refined, {kept:.3f} in not"


def test_a_side_moved_1p5_in_is_found_again(crops):
    """One side 1.5 in off (the other true), on seeds 0-3: the corners' width errs by
    1.5 in; the refined C2 and K2 by 0.01-0.26 in in 6 of the 8 cases. In the other 2
    (seed 2, whose stations span 39 % of the edge, 40 % needed) the corners' edge is
    kept, and a note says so."""
    within, kept = [], []
    for seed in FEW:
        ramp, truth = crops[seed]
        for side, rows in (("left", [0, 3]), ("right", [1, 2])):  # outward, inward
            c = true_corners(truth)
            c[rows, :2] -= 1.5 * IN * curb_axis(c)
            m = measure_ramp(ramp.xyz_m, c, labels=ramp.labels, refine_edges=True)
            err = errors(m, truth, ("C2", "K2"))
            if np.abs(err).max() <= 0.4:
                within.append((seed, side))
            else:
                kept.append((seed, side))
                assert m.notes.get(f"{side} edge", "").startswith(
                    "widths end on the corners' edge"), (seed, side, np.round(err, 2), m.notes)
    assert len(within) >= 6, f"refined within 0.4 in: {within}; not: {kept}"


@pytest.mark.parametrize("seed", FEW)
def test_true_corners_are_kept(crops, seed):
    """On the true corners the refinement moves the widths by at most 0.08 in (seeds
    0-11): it does not trade good corners for the stations' noise."""
    ramp, truth = crops[seed]
    m = measure_ramp(ramp.xyz_m, true_corners(truth), labels=ramp.labels, refine_edges=True)
    err = np.concatenate([errors(m, truth, C_NAMES), errors(m, truth, K_NAMES)])
    assert np.abs(err).max() <= 0.2, f"C, K errors {np.round(err, 2)} in"
