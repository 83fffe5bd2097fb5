"""Every real labeled crop gives a full record or a qc_failed one, and no implausible value.

A value of the landing, gutter or road is either inside physically plausible bounds or
``None`` with a reason. Runs the whole chain (geometry, measurement, verdict) on the
smaller crops to stay fast.
"""

from __future__ import annotations

import pytest

from rampgis.io import read_tile
from rampgis.measure.process import process_ramp
from rampgis.rules import SUBFEATURES
from rampgis.segment.labels import LabeledRamp

#: Plausible ranges (percent or inches) of what a ramp's surroundings can measure.
BOUNDS = {"F": (0.0, 15.0), "G": (0.0, 15.0), "H": (0.0, 15.0), "I": (0.0, 15.0),
          "J": (0.0, 15.0), "K": (30.0, 120.0), "L": (20.0, 250.0)}
#: Crops larger than this (bytes) are skipped to keep the test fast.
MAX_BYTES = 1_200_000


@pytest.fixture(scope="module")
def results(real_crops):
    small = [p for p in real_crops if p.stat().st_size <= MAX_BYTES]
    out = {}
    for path in small:
        ramp = LabeledRamp.from_tile(read_tile(path), ramp_id=path.stem)
        out[path.stem] = process_ramp(ramp)
    return out


@pytest.mark.real
def test_every_crop_gives_a_record_or_qc_reasons(results):
    assert results
    for name, res in results.items():
        assert res.record["status"] == res.verdict.status
        if res.verdict.status == "qc_failed":
            assert res.geometry.qc.reasons, name
        else:
            assert set(res.measurements.values) == set(SUBFEATURES), name


@pytest.mark.real
def test_landing_gutter_road_values_are_plausible_or_explained(results):
    bad = []
    for name, res in results.items():
        if res.measurements is None:
            continue
        m = res.measurements
        for key, value in m.values.items():
            if key[0] not in BOUNDS:
                continue
            lo, hi = BOUNDS[key[0]]
            if value is None:
                if not m.notes.get(key):
                    bad.append(f"{name} {key}: None without a reason")
            elif not lo <= value <= hi:
                bad.append(f"{name} {key} = {value:.1f} outside [{lo}, {hi}]")
    assert bad == []
