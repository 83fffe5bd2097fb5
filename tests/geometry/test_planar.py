"""Edges between planes: intersection lines, break lines and their choice."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.errors import GeometryError
from rampgis.geometry.lines import Line2D
from rampgis.geometry.planar import break_line, edge_between, intersection_line
from rampgis.geometry.planes import Plane


def _two_surfaces(rng, step=0.0, n=6000, noise=0.003, edge_y=0.3):
    """Ramp (8 %) below ``y = edge_y``, landing (1 %) above, ``step`` metres higher."""
    xy = rng.uniform(-0.8, 0.8, (n, 2)) + [0.0, edge_y]
    ramp = 0.08 * xy[:, 1]
    land = 0.08 * edge_y + 0.01 * (xy[:, 1] - edge_y) + step
    z = np.where(xy[:, 1] < edge_y, ramp, land) + rng.normal(0, noise, n)
    a = Plane(np.array([0.0, -0.08, 1.0]), np.zeros(3), rms_m=noise)
    b = Plane(np.array([0.0, -0.01, 1.0]), np.array([0.0, edge_y, 0.08 * edge_y + step]),
              rms_m=noise)
    return np.c_[xy, z], a, b


def test_intersection_line_and_parallel_planes():
    a = Plane(np.array([0.0, -0.08, 1.0]), np.zeros(3))
    b = Plane(np.array([0.0, -0.01, 1.0]), np.array([0.0, 0.3, 0.024]))
    ln = intersection_line(a, b)
    assert abs(ln.side(np.array([5.0, 0.3]))) < 1e-12
    assert ln.side(np.array([0.0, 1.0])) > 0  # a above b beyond the edge
    with pytest.raises(GeometryError, match="parallel"):
        intersection_line(a, Plane(np.array([0.0, -0.081, 1.0]), np.ones(3)))


def test_break_line_finds_a_step_the_intersection_misses(rng):
    xyz, a, b = _two_surfaces(rng, step=0.01)
    init = Line2D(0.0, -1.0, 0.25)  # ramp (A) on the positive side, 5 cm off
    fit = edge_between(xyz, init, (-0.7, 0.7), a, b, band_m=0.3)
    assert fit.method == "break"
    assert abs(fit.line.side(np.array([0.0, 0.3]))) < 0.01
    assert fit.line.angle_to(Line2D(0.0, 1.0, 0.0)) < 1.0
    assert fit.step_m == pytest.approx(0.01, abs=5e-4)


def test_continuous_edge_takes_the_intersection(rng):
    xyz, a, b = _two_surfaces(rng, step=0.0)
    fit = edge_between(xyz, Line2D(0.0, -1.0, 0.35), (-0.7, 0.7), a, b, band_m=0.3)
    assert fit.method == "intersection"
    assert abs(fit.line.side(np.array([0.0, 0.3]))) < 1e-9
    assert edge_between(xyz, Line2D(0.0, -1.0, 0.35), (-0.7, 0.7), a, b, band_m=0.3,
                        prefer="break").method == "break"


@settings(max_examples=5, deadline=None, derandomize=True)
@given(st.floats(0.0, 2 * np.pi), st.floats(-20, 20))
def test_break_line_moves_with_the_points(theta, dx):
    rng = np.random.default_rng(3)
    xy = rng.uniform(-1, 1, (2000, 2))
    cost_a = (xy[:, 1] < 0.1).astype(float)  # A belongs above y = 0.1
    cost_b = 1.0 - cost_a
    init = Line2D(0.0, 1.0, 0.0)
    ref = break_line(xy, cost_a, cost_b, init, max_shift_m=0.5)
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    moved = xy @ rot.T + [dx, 0.0]
    n = rot @ init.normal
    init_m = Line2D(n[0], n[1], -float(n @ [dx, 0.0]))
    got = break_line(moved, cost_a, cost_b, init_m, max_shift_m=0.5)
    probe = np.array([[0.3, 0.1], [-0.6, 0.1]])
    assert np.allclose(got.side(probe @ rot.T + [dx, 0.0]), ref.side(probe), atol=1e-6)
    assert abs(ref.side(np.array([0.0, 0.1]))) < 0.01
