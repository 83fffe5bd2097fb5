"""The standard errors of the measurements cover the analytic truth of synthetic ramps.

On seeded synthetic labeled ramps (:func:`rampgis.synth.sample_ramp_crop`, 1 500
pts/m2, 3 mm noise, warps, dome relief) the fraction of sub-measurements with
``|measured - truth| <= 2 SE`` is counted per family: slopes (A B D-J, percent),
widths (C K M, inches) and lengths (L N, inches). A calibrated standard error gives
about 95 %; the band asserted, 0.85-0.995, catches an SE off by a third either way
at these sample sizes. The slopes and the warning surface are measured on the true
corners (as ``bench/bench_measure_accuracy.py`` does); the widths and depths that end
on the ramp's edges need the edges' own standard errors, so they are measured end to
end (:func:`rampgis.measure.process.process_ramp`: geometry, outline settled on the
labels, measurement), where the slopes are checked as well.

Fraction within 2 SE measured with the current code (n values):

=========  ==============================  ==============================
family     true corners                    end to end
=========  ==============================  ==============================
slopes     0.949 (1320, seeds 1000-1059)   0.934 (880, seeds 1000-1039)
widths     M 0.922 (90)                    C K M 0.970 (298)
lengths    N 0.956 (90)                    L N 0.915 (177)
=========  ==============================  ==============================

and on the seeds below: true corners slopes 0.959 (440), M N 0.967 (60); end to end
slopes 0.959 (220), widths 0.975 (80), lengths 0.940 (50). End to end the flare
slopes D and E covered least (0.78-0.80 over 40 seeds) until their lines' direction
error entered their standard error (0.94 now, :func:`rampgis.measure.flares.direction_se`);
the running slope A 0.91, the depth L 0.91.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rampgis.measure import measure_ramp
from rampgis.measure.process import process_ramp
from rampgis.measure.result import SLOPE_FEATURES
from rampgis.rules import SUBFEATURES
from rampgis.synth import sample_ramp_crop
from rampgis.synth.truth import CORNER_NAMES

FAMILIES = {"slopes": "".join(SLOPE_FEATURES), "widths": "CKM", "lengths": "LN"}
#: Accepted coverage of the 2-SE interval, and the fewest samples a family needs.
BAND = (0.85, 0.995)
MIN_SAMPLES = {"slopes": 200, "widths": 40, "lengths": 30}
TRUE_SEEDS = range(1000, 1020)
E2E_SEEDS = range(1000, 1010)


def _true_corners(truth) -> np.ndarray:
    return np.array([truth.corners[n] for n in CORNER_NAMES], dtype=np.float64)


def _pairs(meas, truth) -> list[tuple[str, float, float]]:
    """(name, measured - truth, SE) of every value measured with a standard error."""
    out = []
    for k in SUBFEATURES:
        tv, mv, se = truth.values.get(k), meas.values.get(k), meas.standard_errors.get(k)
        if tv is not None and mv is not None and se is not None:
            out.append((k, mv - tv, se))
    return out


def _coverage(pairs, letters: str) -> tuple[float, int]:
    sel = [(d, se) for k, d, se in pairs if k[0] in letters]
    if not sel:
        return float("nan"), 0
    return float(np.mean([abs(d) <= 2.0 * se for d, se in sel])), len(sel)


@pytest.fixture(scope="module")
def true_corner_pairs():
    pairs = []
    for seed in TRUE_SEEDS:
        ramp, truth = sample_ramp_crop(seed=seed)
        m = measure_ramp(ramp.xyz_m, _true_corners(truth), labels=ramp.labels)
        pairs += _pairs(m, truth)
    return pairs


@pytest.fixture(scope="module")
def end_to_end():
    """Seed -> (RampResult, truth) for the end-to-end seeds."""
    out = {}
    for seed in E2E_SEEDS:
        ramp, truth = sample_ramp_crop(seed=seed)
        out[seed] = (process_ramp(ramp), truth)
    return out


@pytest.fixture(scope="module")
def end_to_end_pairs(end_to_end):
    pairs = []
    for res, truth in end_to_end.values():
        if res.measurements is not None:
            pairs += _pairs(res.measurements, truth)
    return pairs


def test_true_corners_slope_coverage(true_corner_pairs):
    cov, n = _coverage(true_corner_pairs, FAMILIES["slopes"])
    assert n >= MIN_SAMPLES["slopes"]
    assert BAND[0] <= cov <= BAND[1], f"slopes: {cov:.3f} of {n} within 2 SE"


def test_true_corners_warning_surface_coverage(true_corner_pairs):
    """M (width) and N (depth) rest on the labels alone: measured on true corners."""
    cov, n = _coverage(true_corner_pairs, "MN")
    assert n >= 40
    assert BAND[0] <= cov <= BAND[1], f"M, N: {cov:.3f} of {n} within 2 SE"


def test_true_corners_give_no_edge_standard_errors(true_corner_pairs):
    """Corners given without standard errors give widths C, K and depths L without
    one: their uncertainty is the corners', which the measurement does not know."""
    assert not [k for k, _, _ in true_corner_pairs if k[0] in "CKL"]


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_end_to_end_coverage(end_to_end_pairs, family):
    cov, n = _coverage(end_to_end_pairs, FAMILIES[family])
    assert n >= MIN_SAMPLES[family], f"{family}: only {n} values with a standard error"
    assert BAND[0] <= cov <= BAND[1], f"{family}: {cov:.3f} of {n} within 2 SE"


def test_end_to_end_every_measured_value_has_one(end_to_end):
    """Every measured value of a ramp measured end to end has a standard error, but
    for depths whose landing starts past the top edge."""
    for res, _ in end_to_end.values():
        m = res.measurements
        if m is None:
            continue
        for k, v in m.values.items():
            if v is None:
                assert m.standard_errors[k] is None, k
            elif k[0] != "L":
                assert m.standard_errors[k] is not None and m.standard_errors[k] > 0, k


def test_record_carries_the_standard_errors(end_to_end):
    """``record["standard_errors"]`` in the values' units, strict JSON, null where the
    value is null."""
    res, _ = end_to_end[E2E_SEEDS[0]]
    rec = json.loads(json.dumps(res.record, allow_nan=False))
    ses = rec["standard_errors"]
    assert sorted(ses) == sorted(SUBFEATURES)
    for k in SUBFEATURES:
        if rec["measurements"][k] is None:
            assert ses[k] is None
        elif ses[k] is not None:
            assert ses[k] == pytest.approx(res.measurements.standard_errors[k], abs=1e-4)
    assert any(v is not None for v in ses.values())


def test_verdict_uses_the_standard_errors(end_to_end):
    """A compliant verdict has every measured value more than 2 SE inside its limit."""
    from rampgis.rules import load_rules

    rules = load_rules("caltrans")
    for res, _ in end_to_end.values():
        if res.verdict.status != "compliant":
            continue
        m = res.measurements
        for k, v in m.values.items():
            rule = rules.features.get(k[0])
            se = m.standard_errors.get(k)
            if rule is None or v is None or se is None:
                continue
            inside = rule.limit - abs(v) if rule.max is not None else v - rule.limit
            assert inside > 2 * se, k


def _family_se(meas, letters: str) -> float:
    ses = [meas.standard_errors[k] for k in meas.values
           if k[0] in letters and meas.standard_errors.get(k) is not None]
    assert ses, letters
    return float(np.mean(ses))


SEED = 1001


def _true_measure(density: float = 1500.0, noise: float = 0.003):
    ramp, truth = sample_ramp_crop(seed=SEED, density_pts_m2=density, noise_m=noise)
    return measure_ramp(ramp.xyz_m, _true_corners(truth), labels=ramp.labels)


def test_slope_se_grows_with_noise():
    se = [_family_se(_true_measure(noise=n), FAMILIES["slopes"])
          for n in (0.0015, 0.003, 0.006)]
    assert se[0] < se[1] < se[2], se
    assert 1.5 < se[1] / se[0] < 3.0, se  # about proportional (the 1/4 in cut adds)


def test_se_shrinks_with_density(end_to_end):
    """The warning surface's extent rests on more points, the edges of the widths on
    fuller strips; a slope's line rests on a fixed number of nearest points, so its
    SE does not grow (and barely shrinks)."""
    sparse, dense = _true_measure(density=750.0), _true_measure(density=3000.0)
    assert _family_se(dense, "MN") < 0.6 * _family_se(sparse, "MN")
    assert _family_se(dense, FAMILIES["slopes"]) <= _family_se(sparse, FAMILIES["slopes"])
    ramp, _ = sample_ramp_crop(seed=SEED, density_pts_m2=750.0)
    res_sparse = process_ramp(ramp)
    res_mid, _ = end_to_end[SEED]
    assert res_sparse.measurements is not None and res_mid.measurements is not None
    assert _family_se(res_mid.measurements, "CK") < _family_se(res_sparse.measurements, "CK")


FLARE_SEEDS = range(1010, 1030)


@pytest.fixture(scope="module")
def flare_pairs(end_to_end_pairs):
    """D1 / E1 pairs end to end over 30 seeds (the fixture's 10 and 20 more)."""
    pairs = [p for p in end_to_end_pairs if p[0] in ("D1", "E1")]
    for seed in FLARE_SEEDS:
        ramp, truth = sample_ramp_crop(seed=seed)
        res = process_ramp(ramp)
        if res.measurements is not None:
            pairs += [p for p in _pairs(res.measurements, truth) if p[0] in ("D1", "E1")]
    return pairs


def test_flare_slopes_carry_their_lines_direction_error(flare_pairs):
    """End to end the flare lines' direction (their outer corners P5 / P6 and the
    bottom edge) is uncertain; with only the fit's error 0.78-0.80 of D and E lay
    within 2 SE over 40 seeds, with the direction's 0.94."""
    cov, n = _coverage(flare_pairs, "DE")
    assert n >= 50
    assert BAND[0] <= cov <= BAND[1], f"D/E coverage {cov:.3f} over {n}"
