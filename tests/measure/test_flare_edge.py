"""Flare lines along the flare's own front edge (``MeasureParams.flare_line``).

At a curb return the flare's front edge turns up the ramp from the center ramp's bottom
edge and the outer corner P5 lies below it. The inspector lays the level along that
edge; a line straight to P5 reads the flare's slope along the bottom edge instead.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rampgis.errors import InputDataError
from rampgis.measure import MeasureParams, measure_ramp
from rampgis.measure.flares import EDGE_MAX_TURN_DEG, front_edge

FLARE_L, RUNNING = 0.08, 0.075


def turned_flare(ramp_maker, turn_deg: float, angle_deg: float = 0.0, seed: int = 3):
    """A planar ramp whose left flare's front edge turns *turn_deg* up the ramp from P4;
    the flare points in front of it become curb face (label 2, dropped 5 cm)."""
    r = ramp_maker(seed, flare_l=FLARE_L, running=RUNNING, flare_len=1.2)
    s, t = r.xyz[:, 0], r.xyz[:, 1]
    hw = 1.3 / 2
    front = (r.labels == 122) & (t < math.tan(math.radians(turn_deg)) * (-s - hw))
    xyz, lab = r.xyz.copy(), r.labels.copy()
    lab[front] = 2
    xyz[front, 2] -= 0.05
    a = math.radians(angle_deg)
    rot = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    return xyz @ rot.T, lab, r.corners @ rot.T


def along_edge_pct(turn_deg: float) -> float:
    """Slope of the left flare plane along a line turned *turn_deg* up the ramp."""
    a = math.radians(turn_deg)
    return 100 * (FLARE_L * math.cos(a) + RUNNING * math.sin(a))


@pytest.mark.parametrize("angle_deg", [0.0, 37.0, 200.0])
def test_line_follows_the_turned_front_edge(ramp_maker, angle_deg):
    xyz, lab, corners = turned_flare(ramp_maker, 10.0, angle_deg)
    edge = measure_ramp(xyz, corners, labels=lab)
    corner = measure_ramp(xyz, corners, labels=lab, params=MeasureParams(flare_line="corners"))
    assert edge.values["D1"] == pytest.approx(along_edge_pct(10.0), abs=0.12)
    assert corner.values["D1"] == pytest.approx(FLARE_L * 100, abs=0.12)
    # the right flare's front edge runs along the curb: both agree there
    assert edge.values["E1"] == pytest.approx(corner.values["E1"], abs=0.05)


def test_untouched_flare_reads_the_same_both_ways(planar_ramp):
    r = planar_ramp
    edge = measure_ramp(r.xyz, r.corners, labels=r.labels)
    corner = measure_ramp(r.xyz, r.corners, labels=r.labels,
                          params=MeasureParams(flare_line="corners"))
    for name in ("D1", "E1"):
        assert abs(edge.values[name] - r.truth[name]) < 2 * edge.standard_errors[name]
        assert edge.values[name] == pytest.approx(r.truth[name], abs=0.12)
        assert edge.values[name] == pytest.approx(corner.values[name], abs=0.08)


def test_without_labels_the_line_runs_to_the_corner(ramp_maker):
    xyz, lab, corners = turned_flare(ramp_maker, 10.0)
    m = measure_ramp(xyz, corners)
    assert m.values["D1"] == pytest.approx(FLARE_L * 100, abs=0.15)


def test_edge_standard_error_covers_the_direction(ramp_maker):
    xyz, lab, corners = turned_flare(ramp_maker, 10.0)
    m = measure_ramp(xyz, corners, labels=lab)
    se = m.standard_errors["D1"]
    assert se is not None and 0 < se < 0.3
    assert abs(m.values["D1"] - along_edge_pct(10.0)) < 2 * se + 0.05


def _wedge(turn_deg: float, length: float = 1.2, n: int = 6000, seed: int = 0):
    rng = np.random.default_rng(seed)
    s, t = rng.uniform(0, length, n), rng.uniform(-0.6, 0.8, n)
    keep = t >= math.tan(math.radians(turn_deg)) * s
    return np.column_stack([s[keep], t[keep]])


@pytest.mark.parametrize("turn_deg", [-12.0, 0.0, 6.0, 20.0])
def test_front_edge_direction(turn_deg):
    xy = _wedge(turn_deg)
    e = front_edge(xy, (0.0, 0.0), (1.2, 0.0), side=1)
    got = math.degrees(math.atan2(e.direction[1], e.direction[0]))
    assert got == pytest.approx(turn_deg, abs=0.4)
    assert e.n_bins >= 20 and e.turn_se < 0.01


def test_front_edge_mirrored_side_and_stray_labels():
    xy = _wedge(8.0)
    stray = np.array([[0.3, -0.2], [0.62, -0.15]])  # two labels spilled onto the gutter
    mirrored = np.column_stack([xy[:, 0], -xy[:, 1]])
    e = front_edge(np.vstack([mirrored, stray * [1, -1]]), (0.0, 0.0), (1.2, 0.0), side=-1)
    got = math.degrees(math.atan2(e.direction[1], e.direction[0]))
    assert got == pytest.approx(-8.0, abs=0.4)


def test_front_edge_refuses_what_it_cannot_fit():
    assert front_edge(_wedge(EDGE_MAX_TURN_DEG + 5), (0, 0), (1.2, 0), side=1) is None
    assert front_edge(_wedge(5.0, length=0.3), (0, 0), (0.3, 0), side=1) is None  # 6 bins
    assert front_edge(np.empty((0, 2)), (0, 0), (1.2, 0), side=1) is None
    assert front_edge(_wedge(5.0), (0, 0), (0, 0), side=1) is None


def test_flare_line_must_be_known():
    with pytest.raises(InputDataError, match="flare_line"):
        MeasureParams(flare_line="diagonal")
