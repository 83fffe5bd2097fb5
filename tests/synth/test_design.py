"""Ramp designs: the random draw, validation and the JSON round trip."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rampgis.errors import InputDataError
from rampgis.synth.design import (
    RampDesign,
    design_from_params,
    sample_design,
    to_params_json,
)
from rampgis.synth.truth import ramp_truth


def test_same_generator_state_gives_same_design():
    a = sample_design(np.random.default_rng(11), ramp_id="x")
    b = sample_design(np.random.default_rng(11), ramp_id="x")
    c = sample_design(np.random.default_rng(12), ramp_id="x")
    assert a == b
    assert a != c


def test_noncompliant_fraction_over_300_draws():
    rng = np.random.default_rng(2024)
    truths = [ramp_truth(sample_design(rng, ramp_id=f"r{i}")) for i in range(300)]
    frac = 1.0 - np.mean([t.compliant for t in truths])
    assert 0.20 <= frac <= 0.45, frac
    failed = {f for t in truths for f in t.verdict.failed_features}
    # Violations are spread over the features, not all on the running slope.
    assert {"A", "B", "C", "L"} <= failed


def test_compliant_draws_are_compliant():
    rng = np.random.default_rng(5)
    designs = [sample_design(rng, noncompliant_rate=0.0) for _ in range(40)]
    planar = [dataclasses.replace(d, warp_amplitude_m=0.0) for d in designs]
    assert all(ramp_truth(d).compliant for d in planar)


def test_kind_and_overrides():
    rng = np.random.default_rng(3)
    d = sample_design(rng, kind="diagonal", overrides={"gutter_slope_along": 0.01,
                                                       "has_dws": False})
    assert d.kind == "diagonal" and d.gutter_slope_along == 0.01 and not d.has_dws
    with pytest.raises(InputDataError, match="unknown"):
        sample_design(rng, overrides={"widht_m": 1.2})
    with pytest.raises(InputDataError, match="kind"):
        sample_design(rng, kind="parallel")


def test_u_dir_is_normalised_and_v_is_left_turn():
    d = dataclasses.replace(sample_design(np.random.default_rng(0)), u_dir=(3.0, 4.0))
    assert d.u_dir == pytest.approx((0.6, 0.8))
    assert d.v_dir == pytest.approx((-0.8, 0.6))


@pytest.mark.parametrize(
    "change, match",
    [
        ({"width_m": -1.0}, "width_m"),
        ({"running_slope": 0.01}, "running_slope"),
        ({"u_dir": (0.0, 0.0)}, "zero vector"),
        ({"landing_width_m": 0.5}, "landing_width_m"),
        ({"kind": "weird"}, "kind"),
        ({"curb_height_m": float("nan")}, "finite"),
    ],
)
def test_invalid_designs_raise(change, match):
    d = sample_design(np.random.default_rng(1))
    with pytest.raises(InputDataError, match=match):
        dataclasses.replace(d, **change)


def test_params_json_round_trip():
    d = sample_design(np.random.default_rng(9), origin_xy_m=(3.5, -2.0), u_dir=(0.0, 1.0))
    params = json.loads(json.dumps(to_params_json(d)))
    assert isinstance(params["origin_xy_m"], list)
    assert design_from_params(params) == d
    assert isinstance(d, RampDesign)
