"""Small deterministic planar ramps with known corners and slopes (no rampgis.synth).

The ramp frame is x = u (along the curb), y = v (up the ramp), origin at the middle of
the curb line; :func:`make_ramp` can rotate and shift the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from rampgis.units import m_to_inches


@dataclass(frozen=True)
class PlanarRamp:
    """Points, labels, corners (6, 3) and the exact form values of a planar ramp."""

    xyz: np.ndarray
    labels: np.ndarray
    corners: np.ndarray
    truth: dict[str, float] = field(default_factory=dict)


def make_ramp(
    seed: int = 0,
    *,
    width: float = 1.3,
    run: float = 1.5,
    running: float = 0.075,
    cross: float = 0.012,
    flare_l: float = 0.08,
    flare_r: float = 0.065,
    flare_len: float = 1.0,
    landing_depth: float = 1.4,
    landing_slope: float = 0.01,
    landing_cross: float = -0.006,
    beyond: float = 0.07,
    gutter_w: float = 0.6,
    gutter_along: float = 0.006,
    counter: float = 0.045,
    road: float = 0.02,
    dws_depth: float = 0.9,
    density: float = 1200.0,
    noise: float = 0.002,
    angle_deg: float = 0.0,
    shift=(0.0, 0.0, 0.0),
    road_room: float = 1.3,
    landing_room: float = 0.8,
) -> PlanarRamp:
    rng = np.random.default_rng(seed)
    hw = width / 2
    smin, smax = -hw - flare_len, hw + flare_len
    tmin, tmax = -gutter_w - road_room, run + landing_depth + landing_room
    n = rng.poisson(density * (smax - smin) * (tmax - tmin))
    s, t = rng.uniform(smin, smax, n), rng.uniform(tmin, tmax, n)
    z = np.empty(n)
    lab = np.full(n, 2, dtype=np.uint8)
    tb = run + landing_depth

    def landing(s_, t_):
        return running * run + landing_cross * s_ + landing_slope * (t_ - run)

    road_m = t < -gutter_w
    z[road_m] = gutter_along * s[road_m] + counter * gutter_w + road * (-t[road_m] - gutter_w)
    gut = (t >= -gutter_w) & (t < 0)
    z[gut] = gutter_along * s[gut] - counter * t[gut]
    lab[gut & (np.abs(s) <= hw)] = 125
    ramp_t = (t >= 0) & (t <= run)
    left = ramp_t & (s < -hw)
    z[left] = -cross * hw - flare_l * (s[left] + hw) + running * t[left]
    right = ramp_t & (s > hw)
    z[right] = cross * hw + flare_r * (s[right] - hw) + running * t[right]
    # flare triangles P5-P4-P1 and P3-P6-P2; beyond the hypotenuse: sidewalk (same plane)
    in_left = left & (s >= -hw - flare_len * (1 - t / run))
    in_right = right & (s <= hw + flare_len * (1 - t / run))
    lab[in_left], lab[in_right] = 122, 123
    center = ramp_t & (np.abs(s) <= hw)
    z[center] = cross * s[center] + running * t[center]
    lab[center] = 120
    lab[center & (t <= dws_depth) & (np.abs(s) <= hw - 0.02)] = 121
    land = (t > run) & (t <= tb)
    z[land] = landing(s[land], t[land])
    lab[land & (np.abs(s) <= hw + 0.3)] = 124
    far = t > tb
    z[far] = landing(s[far], tb) + beyond * (t[far] - tb)
    z += rng.normal(0.0, noise, n)

    cs = np.array([-hw, hw, hw, -hw, -hw - flare_len, hw + flare_len])
    ct = np.array([run, run, 0.0, 0.0, 0.0, 0.0])
    cz = np.array([
        -cross * hw + running * run, cross * hw + running * run, cross * hw, -cross * hw,
        -cross * hw + flare_l * flare_len, cross * hw + flare_r * flare_len,
    ])
    xyz = np.column_stack([s, t, z])
    corners = np.column_stack([cs, ct, cz])
    a = np.radians(angle_deg)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    xyz = xyz @ rot.T + np.asarray(shift)
    corners = corners @ rot.T + np.asarray(shift)
    w_in, ld_in = m_to_inches(width), m_to_inches(landing_depth)
    truth = {}
    for i in (1, 2, 3):
        truth |= {f"A{i}": running * 100, f"B{i}": abs(cross) * 100, f"C{i}": w_in,
                  f"G{i}": counter * 100, f"H{i}": road * 100, f"I{i}": abs(landing_cross) * 100,
                  f"J{i}": abs(landing_slope) * 100, f"K{i}": w_in, f"L{i}": ld_in}
    truth |= {"D1": flare_l * 100, "E1": flare_r * 100, "F1": abs(gutter_along) * 100,
              "F2": abs(gutter_along) * 100}
    truth |= {"M1": m_to_inches(width - 0.04), "M2": m_to_inches(width - 0.04),
              "N1": m_to_inches(dws_depth), "N2": m_to_inches(dws_depth)}
    return PlanarRamp(xyz=xyz, labels=lab, corners=corners, truth=truth)


@pytest.fixture(scope="session")
def planar_ramp() -> PlanarRamp:
    return make_ramp(seed=7)


@pytest.fixture(scope="session")
def ramp_maker():
    """The :func:`make_ramp` factory."""
    return make_ramp
