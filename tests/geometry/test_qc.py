"""Quality control of a recovered ramp (:mod:`rampgis.geometry.qc`).

Every check of :func:`judge` is crossed from both sides of its threshold, with the
default :class:`GeometryParams` (so that a changed default is caught) and with a
threshold set exactly to the measured value (so that ``>`` and ``>=`` differ). The
quadrilaterals are built analytically in the order P1 (top left), P2 (top right),
P3 (bottom right), P4 (bottom left), so their angles are known in advance; the density
inputs are regular grids whose convex-hull areas are exact.
"""

from __future__ import annotations

import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from rampgis.geometry.params import GeometryParams
from rampgis.geometry.planes import Plane
from rampgis.geometry.qc import (
    CornerAngleStats,
    QCResult,
    _line_angle_deg,
    _plane_basis,
    corner_angles,
    edge_parallelism,
    judge,
    rejudge,
    side_parallelism,
    surface_density,
)
from rampgis.synth.crop import sample_ramp_crop

W, L = 1.25, 1.8  # center-ramp width and length of the test quadrilaterals, metres
DENSE = 1000.0  # a density that passes the default threshold

# ---------------------------------------------------------------------------------------
# quadrilaterals with known geometry


def rectangle(width: float = W, length: float = L) -> np.ndarray:
    """Square-cornered center ramp ``(4, 2)``: P1, P2 on top, P3, P4 at the bottom."""
    return np.array([[0.0, length], [width, length], [width, 0.0], [0.0, 0.0]])


def top_tilted(theta_deg: float) -> np.ndarray:
    """The rectangle with P2 raised so that the top edge turns by ``theta_deg``.

    The sides stay parallel (both vertical); the bottom stays horizontal.
    """
    q = rectangle()
    q[1, 1] = L + W * math.tan(math.radians(theta_deg))
    return q


def side_tilted(phi_deg: float) -> np.ndarray:
    """The rectangle with P2 pushed right so that the side P3-P2 turns by ``phi_deg``.

    Top and bottom stay horizontal (parallel).
    """
    q = rectangle()
    q[1, 0] = W + L * math.tan(math.radians(phi_deg))
    return q


def parallelogram(alpha_deg: float) -> np.ndarray:
    """A sheared rectangle with angle ``alpha_deg`` at P4 and P2 (180 - alpha at P1, P3).

    Both pairs of opposite edges stay parallel, so only the corner-angle check can fail.
    """
    shift = L / math.tan(math.radians(alpha_deg))
    return np.array([[shift, L], [shift + W, L], [W, 0.0], [0.0, 0.0]])


def with_z(quad: np.ndarray, z: float | np.ndarray = 0.0) -> np.ndarray:
    """Corners ``(n, 3)`` from plan corners ``(n, 2)``."""
    quad = np.asarray(quad, dtype=np.float64)
    return np.column_stack([quad, np.broadcast_to(z, len(quad))])


# ---------------------------------------------------------------------------------------
# thresholds


def test_default_thresholds_are_the_documented_ones() -> None:
    p = GeometryParams()
    assert p.min_density_pts_m2 == 300.0
    assert p.max_edge_parallel_deg == 10.0
    assert p.max_side_parallel_deg == 8.0
    assert p.max_corner_angle_dev_deg == 45.0
    assert p.corner_angle_sigma == 3.0


# ---------------------------------------------------------------------------------------
# QCResult


def test_qcresult_defaults_are_unknown_values() -> None:
    r = QCResult(passed=True)
    assert r.passed is True
    assert r.reasons == [] and r.prior_reasons == []
    assert math.isnan(r.density_pts_m2)
    assert r.corner_angles_deg.shape == (4,) and np.isnan(r.corner_angles_deg).all()
    assert math.isnan(r.edge_parallelism_deg)
    assert math.isnan(r.side_parallelism_deg)
    # the mutable defaults are not shared between instances
    other = QCResult(passed=False)
    r.reasons.append("x")
    r.prior_reasons.append("y")
    r.corner_angles_deg[0] = 1.0
    assert other.reasons == [] and other.prior_reasons == []
    assert np.isnan(other.corner_angles_deg).all()


# ---------------------------------------------------------------------------------------
# corner angles, parallelism


def test_corner_angles_of_a_square_are_exactly_90() -> None:
    assert corner_angles(rectangle()).tolist() == [90.0, 90.0, 90.0, 90.0]


def test_corner_angles_of_a_rotated_square_round_to_exactly_90() -> None:
    c, s = math.cos(0.3), math.sin(0.3)
    quad = rectangle(1.0, 1.0) @ np.array([[c, s], [-s, c]]) + np.array([1e3, 2e3])
    assert corner_angles(quad).tolist() == [90.0, 90.0, 90.0, 90.0]


def test_corner_angles_of_a_trapezoid_follow_the_vertex_order() -> None:
    # P3 moved right: 135 deg at P2, 45 deg at P3
    quad = np.array([[0.0, 1.0], [1.0, 1.0], [2.0, 0.0], [0.0, 0.0]])
    assert corner_angles(quad).tolist() == [90.0, 135.0, 45.0, 90.0]


def test_corner_angles_are_rounded_to_1e_10_deg() -> None:
    # angle at P2 of the triangle-like quad is 180 - atan(2) = 116.565051177...
    quad = np.array([[0.0, 2.0], [1.0, 2.0], [2.0, 0.0], [0.0, 0.0]])
    angles = corner_angles(quad)
    exact = [90.0, 180.0 - math.degrees(math.atan(2.0)), math.degrees(math.atan(2.0)), 90.0]
    np.testing.assert_allclose(angles, exact, atol=1e-10)
    assert angles[1] == round(exact[1], 10) and angles[1] != round(exact[1], 11)
    assert angles[2] == round(exact[2], 10)


def test_corner_angles_use_plan_coordinates_and_first_four_rows() -> None:
    quad = with_z(np.array([[0.0, 1.0], [1.0, 1.0], [2.0, 0.0], [0.0, 0.0]]),
                  np.array([5.0, -3.0, 2.0, 7.0]))
    corners = np.vstack([quad, [[9.0, 9.0, 9.0], [-4.0, 3.0, 0.0]]])  # P5, P6
    angles = corner_angles(corners)
    assert angles.shape == (4,)
    assert angles.tolist() == [90.0, 135.0, 45.0, 90.0]


@pytest.mark.parametrize(("sign", "expected"), [(1.0, 0.0), (-1.0, 180.0)])
def test_corner_angles_clip_rounding_past_plus_minus_one(sign: float, expected: float) -> None:
    # P1 and P3 on one line through P2: the cosine rounds to just past +-1
    d = np.array([0.1, 0.2]) * 0.1
    quad = np.array([d, [0.0, 0.0], sign * d, [5.0, -5.0]])
    a, b = quad[0] - quad[1], quad[2] - quad[1]
    raw = float(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
    assert abs(raw) > 1.0  # the case the clip exists for
    angles = corner_angles(quad)
    assert angles[1] == expected
    assert np.isfinite(angles).all()


def test_corner_angles_are_nan_next_to_a_missing_corner() -> None:
    quad = rectangle()
    quad[1] = np.nan
    angles = corner_angles(quad)
    assert np.isnan(angles[:3]).all()
    assert angles[3] == 90.0


def test_angles_of_single_precision_corners_are_computed_in_double() -> None:
    quad32 = np.array([[0.0, 2.0], [1.0, 2.1], [2.0, 0.0], [0.1, 0.0]], dtype=np.float32)
    quad64 = quad32.astype(np.float64)
    assert corner_angles(quad32).dtype == np.float64
    np.testing.assert_array_equal(corner_angles(quad32), corner_angles(quad64))
    assert edge_parallelism(quad32) == edge_parallelism(quad64)
    assert side_parallelism(quad32) == side_parallelism(quad64)


def test_corner_angles_at_a_zero_length_edge_are_nan_without_warnings() -> None:
    quad = rectangle()
    quad[1] = quad[0]  # P1 == P2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        angles = corner_angles(quad)
    assert np.isnan(angles[:2]).all()
    assert angles[2:].tolist() == pytest.approx(
        [90.0 - math.degrees(math.atan2(W, L)), 90.0])


@pytest.mark.parametrize("theta", [0.0, 3.0, 9.9, 10.1, 25.0])
def test_edge_parallelism_measures_the_top_against_the_bottom(theta: float) -> None:
    quad = top_tilted(theta)
    assert edge_parallelism(quad) == pytest.approx(theta, abs=1e-9)
    assert side_parallelism(quad) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("phi", [0.0, 3.0, 7.9, 8.1, 25.0])
def test_side_parallelism_measures_the_sides(phi: float) -> None:
    quad = side_tilted(phi)
    assert side_parallelism(quad) == pytest.approx(phi, abs=1e-9)
    assert edge_parallelism(quad) == pytest.approx(0.0, abs=1e-9)


def test_parallelism_is_an_undirected_line_angle() -> None:
    # the bottom runs P4 -> P3, the top P1 -> P2; reversing an edge changes nothing
    quad = np.array([[1.25, 1.8], [0.0, 1.8 + 1.25 * math.tan(math.radians(-4.0))],
                     [1.25, 0.0], [0.0, 0.0]])
    assert edge_parallelism(quad) == pytest.approx(4.0, abs=1e-9)
    assert 0.0 <= side_parallelism(quad) <= 90.0


def test_parallelism_uses_plan_coordinates_and_first_four_rows() -> None:
    quad = with_z(top_tilted(6.0), np.array([0.0, 3.0, -2.0, 1.0]))
    corners = np.vstack([quad, [[50.0, -7.0, 0.0], [-9.0, 3.0, 0.0]]])
    assert edge_parallelism(corners) == pytest.approx(6.0, abs=1e-9)
    corners = np.vstack([with_z(side_tilted(5.0), np.array([4.0, 0.0, 1.0, -3.0])),
                         [[50.0, -7.0, 0.0], [-9.0, 3.0, 0.0]]])
    assert side_parallelism(corners) == pytest.approx(5.0, abs=1e-9)


def test_line_angle_of_perpendicular_and_antiparallel_lines() -> None:
    assert _line_angle_deg(np.array([1.0, 0.0]), np.array([0.0, 1.0])) == 90.0
    assert _line_angle_deg(np.array([1.0, 0.0]), np.array([-3.0, 0.0])) == 0.0
    # unit vectors are ordinary input, not a degenerate case
    assert _line_angle_deg(np.array([1.0, 0.0]), np.array([0.6, 0.8])) == pytest.approx(
        math.degrees(math.acos(0.6)), abs=1e-12)
    assert _line_angle_deg(np.array([0.6, 0.8]), np.array([1.0, 0.0])) == pytest.approx(
        math.degrees(math.acos(0.6)), abs=1e-12)


def test_line_angle_of_nearly_parallel_lines_is_zero_not_nan() -> None:
    a = np.array([0.1, 0.2]) * 0.1
    assert abs(float(a @ a)) / (np.linalg.norm(a) ** 2) > 1.0  # the case min() is for
    assert _line_angle_deg(a, a) == 0.0


@pytest.mark.parametrize(("a", "b"), [
    ([0.0, 0.0], [1.0, 0.0]),
    ([1.0, 0.0], [0.0, 0.0]),
    ([np.nan, 0.0], [1.0, 0.0]),
    ([1.0, 0.0], [np.nan, 1.0]),
    ([np.inf, 0.0], [1.0, 0.0]),
    ([1.0, 0.0], [0.0, -np.inf]),
])
def test_line_angle_of_a_degenerate_vector_is_nan_without_warnings(a, b) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = _line_angle_deg(np.array(a), np.array(b))
    assert isinstance(out, float) and math.isnan(out)


# ---------------------------------------------------------------------------------------
# surface density


def grid(nx: int, ny: int, sx: float, sy: float, x0: float = 0.0, y0: float = 0.0,
         slope_x: float = 0.0) -> np.ndarray:
    """``nx * ny`` points on a regular grid over ``[x0, x0+sx] x [y0, y0+sy]``.

    ``z = slope_x * x``.
    """
    x, y = np.meshgrid(np.linspace(x0, x0 + sx, nx), np.linspace(y0, y0 + sy, ny))
    x, y = x.ravel(), y.ravel()
    return np.column_stack([x, y, slope_x * x])


def masks(*sizes: int) -> list[np.ndarray]:
    """Consecutive boolean masks of the given sizes over the concatenated points."""
    total, start, out = sum(sizes), 0, []
    for n in sizes:
        m = np.zeros(total, dtype=bool)
        m[start:start + n] = True
        out.append(m)
        start += n
    return out


FLAT = Plane(normal=np.array([0.0, 0.0, 1.0]), point=np.array([0.5, 0.5, 0.0]))


def test_density_of_a_unit_square_grid() -> None:
    xyz = grid(11, 11, 1.0, 1.0)
    d = surface_density(xyz, {120: np.ones(len(xyz), bool)}, {120: FLAT})
    assert d == pytest.approx(121.0, rel=1e-12)


def test_density_projects_on_the_plane_not_on_the_xy_plane() -> None:
    # z = 0.5 x over the unit square: the surface is sqrt(1.25) m2, its plan 1 m2
    xyz = grid(11, 11, 1.0, 1.0, slope_x=0.5)
    plane = Plane(normal=np.array([-0.5, 0.0, 1.0]), point=np.array([0.0, 0.0, 0.0]))
    d = surface_density(xyz, {1: np.ones(len(xyz), bool)}, {1: plane})
    assert d == pytest.approx(121.0 / math.sqrt(1.25), rel=1e-12)


def test_density_of_a_plane_far_from_the_origin() -> None:
    xyz = grid(11, 11, 1.0, 2.0, x0=6.0e5, y0=4.2e6) + np.array([0.0, 0.0, 30.0])
    plane = Plane(normal=np.array([0.0, 0.0, 1.0]), point=np.array([6.0e5, 4.2e6, 30.0]))
    d = surface_density(xyz, {1: np.ones(len(xyz), bool)}, {1: plane})
    assert d == pytest.approx(121.0 / 2.0, rel=1e-9)


def test_density_keeps_full_precision_at_projected_crs_coordinates() -> None:
    # a tilted plane near the origin and the same plane at UTM-like coordinates
    local = grid(11, 11, 1.0, 1.0, slope_x=0.3)
    normal = np.array([-0.3, 0.0, 1.0])
    near = surface_density(local, {1: np.ones(len(local), bool)},
                           {1: Plane(normal=normal, point=np.array([0.5, 0.5, 0.15]))})
    offset = np.array([612_345.0, 4_212_345.0, 30.0])
    far = surface_density(local + offset, {1: np.ones(len(local), bool)},
                          {1: Plane(normal=normal, point=np.array([0.5, 0.5, 0.15]) + offset)})
    assert near == pytest.approx(121.0 / math.sqrt(1.09), rel=1e-13)
    assert far == pytest.approx(near, rel=1e-12)


def test_density_sums_points_and_areas_over_components() -> None:
    a = grid(11, 11, 1.0, 1.0)              # 121 points on 1 m2
    b = grid(5, 5, 2.0, 2.0, x0=3.0)        # 25 points on 4 m2
    xyz = np.vstack([a, b])
    ma, mb = masks(len(a), len(b))
    d = surface_density(xyz, {"a": ma, "b": mb}, {"a": FLAT, "b": FLAT})
    assert d == pytest.approx((121 + 25) / 5.0, rel=1e-12)


def test_density_skips_coresets_without_a_plane() -> None:
    orphan = grid(3, 3, 10.0, 10.0, x0=-20.0)  # no plane: neither points nor area
    a = grid(11, 11, 1.0, 1.0)
    b = grid(5, 5, 2.0, 2.0, x0=3.0)
    xyz = np.vstack([orphan, a, b])
    mo, ma, mb = masks(len(orphan), len(a), len(b))
    d = surface_density(xyz, {"o": mo, "a": ma, "b": mb}, {"a": FLAT, "b": FLAT})
    assert d == pytest.approx((121 + 25) / 5.0, rel=1e-12)


def test_density_counts_points_of_coresets_without_area() -> None:
    pair = np.array([[5.0, 5.0, 0.0], [5.5, 5.0, 0.0]])  # < 3 points
    line = np.column_stack([np.linspace(7, 8, 6), np.full(6, 7.0), np.zeros(6)])  # collinear
    a = grid(11, 11, 1.0, 1.0)
    b = grid(5, 5, 2.0, 2.0, x0=3.0)
    xyz = np.vstack([pair, line, a, b])
    mp, ml, ma, mb = masks(len(pair), len(line), len(a), len(b))
    planes = {k: FLAT for k in "plab"}
    d = surface_density(xyz, {"p": mp, "l": ml, "a": ma, "b": mb}, planes)
    assert d == pytest.approx((2 + 6 + 121 + 25) / 5.0, rel=1e-12)


def test_density_of_three_points_is_their_triangle() -> None:
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # 0.5 m2
    b = grid(5, 5, 2.0, 2.0, x0=3.0)
    xyz = np.vstack([tri, b])
    mt, mb = masks(3, len(b))
    d = surface_density(xyz, {"t": mt, "b": mb}, {"t": FLAT, "b": FLAT})
    assert d == pytest.approx((3 + 25) / 4.5, rel=1e-12)
    # alone: an area below 1 m2 is still an area
    d = surface_density(tri, {"t": np.ones(3, bool)}, {"t": FLAT})
    assert d == pytest.approx(6.0, rel=1e-12)


def test_density_without_any_area_is_nan() -> None:
    pair = np.array([[5.0, 5.0, 0.0], [5.5, 5.0, 0.0]])
    line = np.column_stack([np.linspace(7, 8, 6), np.full(6, 7.0), np.zeros(6)])
    xyz = np.vstack([pair, line])
    mp, ml = masks(2, 6)
    assert math.isnan(surface_density(xyz, {"p": mp, "l": ml}, {"p": FLAT, "l": FLAT}))
    assert math.isnan(surface_density(xyz, {}, {}))
    assert math.isnan(surface_density(xyz, {"p": mp}, {}))


def test_density_of_a_random_sample_is_close_to_its_rate() -> None:
    rng = np.random.default_rng(7)
    n = rng.poisson(800.0 * 2.0)
    uv = rng.uniform([0.0, 0.0], [1.0, 2.0], (n, 2))
    xyz = np.column_stack([uv, 0.08 * uv[:, 1] + rng.normal(0.0, 0.003, n)])
    plane = Plane(normal=np.array([0.0, -0.08, 1.0]), point=np.array([0.5, 1.0, 0.08]))
    d = surface_density(xyz, {0: np.ones(n, bool)}, {0: plane})
    assert 800.0 < d < 880.0  # the hull is a little smaller than the sampled rectangle


def right_handed_in_plane(normal: np.ndarray) -> np.ndarray:
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    basis = _plane_basis(n)
    assert basis.shape == (3, 2)
    np.testing.assert_allclose(basis.T @ basis, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(n @ basis, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.cross(basis[:, 0], basis[:, 1]), n, atol=1e-12)
    return basis


@pytest.mark.parametrize("normal", [
    [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0], [1.0, 1.0, 0.0], [0.9, 0.0, math.sqrt(0.19)], [0.3, -0.2, 0.9],
])
def test_plane_basis_is_orthonormal_in_plane_and_right_handed(normal) -> None:
    right_handed_in_plane(np.array(normal))


def test_plane_basis_helper_axis_is_x_unless_the_normal_is_near_x() -> None:
    np.testing.assert_allclose(_plane_basis(np.array([0.0, 0.0, 1.0])),
                               [[0.0, -1.0], [1.0, 0.0], [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(_plane_basis(np.array([0.0, 1.0, 0.0])),
                               [[0.0, -1.0], [0.0, 0.0], [-1.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(_plane_basis(np.array([1.0, 0.0, 0.0])),
                               [[0.0, 0.0], [0.0, -1.0], [1.0, 0.0]], atol=1e-15)
    nz = math.sqrt(0.19)
    below = np.array([0.9 - 1e-9, 0.0, math.sqrt(1 - (0.9 - 1e-9) ** 2)])
    np.testing.assert_allclose(_plane_basis(below)[:, 0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(_plane_basis(np.array([0.9, 0.0, nz]))[:, 0],
                               [-nz, 0.0, 0.9], atol=1e-12)
    np.testing.assert_allclose(_plane_basis(np.array([-0.9, 0.0, nz]))[:, 0],
                               [-nz, 0.0, -0.9], atol=1e-12)


# ---------------------------------------------------------------------------------------
# judge: every check from both sides


def test_square_dense_ramp_passes_with_all_values_recorded() -> None:
    corners = with_z(rectangle(), 0.1)
    qc = judge(corners, DENSE)
    assert qc.passed is True
    assert qc.reasons == [] and qc.prior_reasons == []
    assert qc.density_pts_m2 == DENSE and isinstance(qc.density_pts_m2, float)
    assert qc.corner_angles_deg.tolist() == [90.0] * 4
    assert qc.edge_parallelism_deg == 0.0
    assert qc.side_parallelism_deg == 0.0


def test_density_threshold_default_300() -> None:
    corners = with_z(rectangle())
    assert judge(corners, 300.0).passed is True
    assert judge(corners, 300.0).reasons == []
    qc = judge(corners, 299.4)
    assert qc.passed is False
    assert qc.reasons == ["surface density 299 pts/m2 is below 300 pts/m2"]
    qc = judge(corners, 201.0)
    assert qc.reasons == ["surface density 201 pts/m2 is below 300 pts/m2"]
    assert qc.density_pts_m2 == 201.0


def test_density_threshold_follows_params() -> None:
    corners = with_z(rectangle())
    p = GeometryParams(min_density_pts_m2=200.0)
    assert judge(corners, 200.0, p).passed is True
    assert judge(corners, 201.0, p).passed is True
    qc = judge(corners, 199.6, p)
    assert qc.passed is False
    assert qc.reasons == ["surface density 200 pts/m2 is below 200 pts/m2"]


@pytest.mark.parametrize("density", [float("nan"), float("inf"), -float("inf")])
def test_unknown_density_fails(density: float) -> None:
    qc = judge(with_z(rectangle()), density)
    assert qc.passed is False
    assert qc.reasons == ["surface density unknown (no coreset area)"]
    assert qc.density_pts_m2 == density or math.isnan(qc.density_pts_m2)


def test_missing_corners_are_named() -> None:
    corners = np.vstack([with_z(rectangle()), [[-1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]])
    corners[1, 2] = np.nan
    corners[5] = np.nan
    qc = judge(corners, DENSE)
    assert qc.passed is False
    assert qc.reasons == ["corner P2 not found", "corner P6 not found"]
    # a missing height is a missing corner; the plan checks still run on the plan corners
    assert qc.corner_angles_deg.tolist() == [90.0] * 4
    assert qc.edge_parallelism_deg == 0.0 and qc.side_parallelism_deg == 0.0
    corners[2, :2] = np.nan
    qc = judge(corners, DENSE)
    assert qc.reasons == ["corner P2 not found", "corner P3 not found", "corner P6 not found"]
    assert np.isnan(qc.corner_angles_deg[1:]).all() and qc.corner_angles_deg[0] == 90.0
    assert math.isnan(qc.edge_parallelism_deg)
    assert math.isnan(qc.side_parallelism_deg)


def test_corners_given_as_lists_with_none_for_missing_values() -> None:
    corners = with_z(rectangle()).tolist()
    corners[2] = [None, None, None]
    qc = judge(corners, DENSE)
    assert qc.reasons == ["corner P3 not found"]
    assert np.isnan(qc.corner_angles_deg[1:]).all() and qc.corner_angles_deg[0] == 90.0


COLLAPSED = "corners P1-P4 do not form a quadrilateral (coincident corners)"


def test_zero_length_ramp_fails() -> None:
    # the top edge fell onto the bottom edge: P1 == P4, P2 == P3
    quad = with_z(np.array([[0.0, 0.0], [W, 0.0], [W, 0.0], [0.0, 0.0]]))
    qc = judge(quad, DENSE)
    assert qc.passed is False
    assert qc.reasons == [COLLAPSED]
    assert np.isnan(qc.corner_angles_deg).all()
    assert qc.edge_parallelism_deg == 0.0 and math.isnan(qc.side_parallelism_deg)


def test_four_corners_on_one_point_fail() -> None:
    qc = judge(np.full((4, 3), 0.5), DENSE)
    assert qc.passed is False
    assert qc.reasons == [COLLAPSED]


def test_collapse_is_judged_in_plan_on_the_first_four_corners() -> None:
    corners = np.vstack([with_z(np.array([[0.0, 0.0], [W, L], [W, 0.0], [0.0, 0.0]])),
                         [[np.nan] * 3, [2.0, 0.0, 0.0]]])
    corners[0, 2] = np.nan  # P1 has no height but its plan position coincides with P4
    p = GeometryParams(max_corner_angle_dev_deg=90.0, max_edge_parallel_deg=90.0,
                       max_side_parallel_deg=90.0)
    qc = judge(corners, DENSE, p)
    assert qc.reasons == ["corner P1 not found", "corner P5 not found", COLLAPSED]


def test_collapse_comes_after_the_range_check_and_before_the_batch() -> None:
    quad = with_z(np.array([[0.0, 1.0], [1.0, 1.0], [2.05, 0.0], [2.05, 0.0]]))
    stats = CornerAngleStats(mean_deg=(90.0,) * 4, std_deg=(1.0,) * 4, count=9)
    p = GeometryParams(max_corner_angle_dev_deg=40.0, max_edge_parallel_deg=90.0,
                       max_side_parallel_deg=90.0)
    qc = judge(quad, DENSE, p, batch_stats=stats)
    assert qc.reasons == [
        "corner angle at P1 is 26.0 deg, more than 40 deg from square",
        "corner angle at P2 is 136.4 deg, more than 40 deg from square",
        COLLAPSED,
        "corner angle at P1 is 26.0 deg, more than 3 sigma from the batch mean 90.0 +- 1.0 deg",
        "corner angle at P2 is 136.4 deg, more than 3 sigma from the batch mean 90.0 +- 1.0 deg",
    ]


def test_missing_p5_p6_rows_of_a_six_corner_array_do_not_affect_the_quad() -> None:
    corners = np.vstack([with_z(top_tilted(11.0)), [[-1.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]])
    qc = judge(corners, DENSE)
    assert qc.reasons == ["corner P6 not found",
                          "top and bottom edges differ by 11.0 deg (> 10 deg)"]


def test_top_bottom_parallelism_default_10_deg() -> None:
    qc = judge(with_z(top_tilted(9.9)), DENSE)
    assert qc.passed is True and qc.reasons == []
    assert qc.edge_parallelism_deg == pytest.approx(9.9, abs=1e-9)
    qc = judge(with_z(top_tilted(10.1)), DENSE)
    assert qc.passed is False
    assert qc.reasons == ["top and bottom edges differ by 10.1 deg (> 10 deg)"]
    assert qc.edge_parallelism_deg == pytest.approx(10.1, abs=1e-9)


def test_top_bottom_parallelism_threshold_is_exclusive_and_follows_params() -> None:
    quad = with_z(top_tilted(4.0))
    par = edge_parallelism(quad)
    assert judge(quad, DENSE, GeometryParams(max_edge_parallel_deg=par)).passed is True
    qc = judge(quad, DENSE, GeometryParams(max_edge_parallel_deg=3.5))
    assert qc.reasons == ["top and bottom edges differ by 4.0 deg (> 3.5 deg)"]


def test_side_parallelism_default_8_deg() -> None:
    qc = judge(with_z(side_tilted(7.9)), DENSE)
    assert qc.passed is True and qc.reasons == []
    assert qc.side_parallelism_deg == pytest.approx(7.9, abs=1e-9)
    qc = judge(with_z(side_tilted(8.1)), DENSE)
    assert qc.passed is False
    assert qc.reasons == ["side edges P4-P1 and P3-P2 differ by 8.1 deg (> 8 deg)"]
    assert qc.side_parallelism_deg == pytest.approx(8.1, abs=1e-9)


def test_side_parallelism_threshold_is_exclusive_and_follows_params() -> None:
    quad = with_z(side_tilted(3.0))
    side = side_parallelism(quad)
    assert judge(quad, DENSE, GeometryParams(max_side_parallel_deg=side)).passed is True
    qc = judge(quad, DENSE, GeometryParams(max_side_parallel_deg=2.5))
    assert qc.reasons == ["side edges P4-P1 and P3-P2 differ by 3.0 deg (> 2.5 deg)"]


def test_corner_angle_range_default_45_deg() -> None:
    # 45 / 135 deg are exactly on the limit and pass
    qc = judge(with_z(parallelogram(45.0)), DENSE)
    assert qc.corner_angles_deg.tolist() == [135.0, 45.0, 135.0, 45.0]
    assert qc.passed is True and qc.reasons == []
    assert judge(with_z(parallelogram(45.2)), DENSE).passed is True
    qc = judge(with_z(parallelogram(44.8)), DENSE)
    assert qc.passed is False
    assert qc.reasons == [
        "corner angle at P1 is 135.2 deg, more than 45 deg from square",
        "corner angle at P2 is 44.8 deg, more than 45 deg from square",
        "corner angle at P3 is 135.2 deg, more than 45 deg from square",
        "corner angle at P4 is 44.8 deg, more than 45 deg from square",
    ]


def test_corner_angle_range_is_exclusive_and_follows_params() -> None:
    quad = with_z(parallelogram(80.0))
    dev = float(abs(corner_angles(quad)[0] - 90.0))
    assert judge(quad, DENSE, GeometryParams(max_corner_angle_dev_deg=dev)).passed is True
    qc = judge(quad, DENSE, GeometryParams(max_corner_angle_dev_deg=9.5))
    assert qc.reasons == [
        "corner angle at P1 is 100.0 deg, more than 9.5 deg from square",
        "corner angle at P2 is 80.0 deg, more than 9.5 deg from square",
        "corner angle at P3 is 100.0 deg, more than 9.5 deg from square",
        "corner angle at P4 is 80.0 deg, more than 9.5 deg from square",
    ]


def test_single_bad_corner_is_named_by_its_index() -> None:
    # only P3 moved: 135 at P2, 45 at P3 pass; a bit further fails at P2 and P3 only
    quad = np.array([[0.0, 1.0], [1.0, 1.0], [2.05, 0.0], [0.0, 0.0]])
    p = GeometryParams(max_edge_parallel_deg=90.0, max_side_parallel_deg=90.0)
    qc = judge(with_z(quad), DENSE, p)
    assert qc.reasons == [
        "corner angle at P2 is 136.4 deg, more than 45 deg from square",
        "corner angle at P3 is 43.6 deg, more than 45 deg from square",
    ]


def test_reasons_keep_their_order_and_earlier_failures_come_first() -> None:
    corners = np.vstack([with_z(top_tilted(12.0)), [[np.nan] * 3, [1.0, 2.0, 0.0]]])
    earlier = ["too few points in the left flare"]
    qc = judge(corners, 250.0, reasons=earlier)
    assert qc.reasons == [
        "too few points in the left flare",
        "corner P5 not found",
        "surface density 250 pts/m2 is below 300 pts/m2",
        "top and bottom edges differ by 12.0 deg (> 10 deg)",
    ]
    assert qc.prior_reasons == earlier
    assert qc.passed is False
    assert earlier == ["too few points in the left flare"]  # the caller's list is untouched
    assert qc.prior_reasons is not earlier


def test_earlier_reasons_alone_fail_the_ramp() -> None:
    qc = judge(with_z(rectangle()), DENSE, reasons=["plane fit failed"])
    assert qc.passed is False
    assert qc.reasons == ["plane fit failed"]
    assert qc.prior_reasons == ["plane fit failed"]


def test_all_geometry_checks_together() -> None:
    # a kite: no pair of edges parallel, extreme corners
    quad = np.array([[0.0, 2.0], [3.0, 3.0], [0.6, 0.0], [0.2, 0.1]])
    qc = judge(with_z(quad), DENSE)
    angles = corner_angles(quad)
    par, side = edge_parallelism(quad), side_parallelism(quad)
    expected = [f"corner angle at P{k + 1} is {a:.1f} deg, more than 45 deg from square"
                for k, a in enumerate(angles) if abs(a - 90.0) > 45.0]
    expected += [f"top and bottom edges differ by {par:.1f} deg (> 10 deg)",
                 f"side edges P4-P1 and P3-P2 differ by {side:.1f} deg (> 8 deg)"]
    assert len(expected) >= 3
    assert qc.reasons == expected
    assert qc.edge_parallelism_deg == par and qc.side_parallelism_deg == side
    np.testing.assert_array_equal(qc.corner_angles_deg, angles)


# ---------------------------------------------------------------------------------------
# batch statistics


STATS = CornerAngleStats(mean_deg=(90.0, 91.0, 89.0, 90.0), std_deg=(2.0, 1.0, 1.0, 0.5),
                         count=12)


def test_outlier_reasons_both_sides_of_3_sigma() -> None:
    inside = np.array([96.0, 88.0, 86.0, 91.5])  # exactly 3 sigma each: pass
    assert STATS.outlier_reasons(inside) == []
    outside = np.array([96.1, 87.9, 92.05, 88.4])
    assert STATS.outlier_reasons(outside) == [
        "corner angle at P1 is 96.1 deg, more than 3 sigma from the batch mean 90.0 +- 2.0 deg",
        "corner angle at P2 is 87.9 deg, more than 3 sigma from the batch mean 91.0 +- 1.0 deg",
        "corner angle at P3 is 92.0 deg, more than 3 sigma from the batch mean 89.0 +- 1.0 deg",
        "corner angle at P4 is 88.4 deg, more than 3 sigma from the batch mean 90.0 +- 0.5 deg",
    ]


def test_outlier_reasons_sigma_argument() -> None:
    angles = np.array([93.0, 91.0, 89.0, 90.0])  # 1.5 sigma at P1
    assert STATS.outlier_reasons(angles, sigma=1.5) == []
    assert STATS.outlier_reasons(angles, sigma=1.4) == [
        "corner angle at P1 is 93.0 deg, more than 1.4 sigma from the batch mean 90.0 +- 2.0 deg"
    ]


def test_outlier_reasons_skip_missing_angles() -> None:
    assert STATS.outlier_reasons(np.array([np.nan, 91.0, np.nan, 90.0])) == []
    assert STATS.outlier_reasons(np.array([np.nan, 95.0, np.nan, 90.0])) == [
        "corner angle at P2 is 95.0 deg, more than 3 sigma from the batch mean 91.0 +- 1.0 deg"
    ]


def test_outlier_reasons_need_four_angles() -> None:
    with pytest.raises(ValueError):
        STATS.outlier_reasons(np.array([90.0, 91.0, 89.0]))


def test_judge_adds_batch_outliers_with_the_params_sigma() -> None:
    stats = CornerAngleStats(mean_deg=(88.0,) * 4, std_deg=(0.5,) * 4, count=5)
    corners = with_z(rectangle())
    assert judge(corners, DENSE).passed is True  # no batch: no outlier check
    qc = judge(corners, DENSE, batch_stats=stats)
    assert qc.passed is False
    assert qc.reasons == [
        f"corner angle at P{k} is 90.0 deg, more than 3 sigma from the batch mean "
        f"88.0 +- 0.5 deg" for k in (1, 2, 3, 4)
    ]
    assert judge(corners, DENSE, GeometryParams(corner_angle_sigma=4.0),
                 batch_stats=stats).passed is True
    qc = judge(corners, DENSE, GeometryParams(corner_angle_sigma=3.9), batch_stats=stats)
    assert len(qc.reasons) == 4 and "3.9 sigma" in qc.reasons[0]


def test_batch_outliers_come_after_the_range_check_and_before_parallelism() -> None:
    quad = with_z(np.array([[0.0, 1.0], [1.0, 1.0], [2.05, 0.0], [0.0, 0.0]]))
    stats = CornerAngleStats(mean_deg=(90.0,) * 4, std_deg=(1.0,) * 4, count=9)
    qc = judge(quad, DENSE, batch_stats=stats)
    assert qc.reasons == [
        "corner angle at P2 is 136.4 deg, more than 45 deg from square",
        "corner angle at P3 is 43.6 deg, more than 45 deg from square",
        "corner angle at P2 is 136.4 deg, more than 3 sigma from the batch mean 90.0 +- 1.0 deg",
        "corner angle at P3 is 43.6 deg, more than 3 sigma from the batch mean 90.0 +- 1.0 deg",
        "side edges P4-P1 and P3-P2 differ by 46.4 deg (> 8 deg)",
    ]


def geometry_with_angles(angles) -> SimpleNamespace:
    """A stand-in ``RampGeometry``: only ``qc.corner_angles_deg`` is read."""
    angles = np.asarray(angles)
    if angles.dtype != np.float32:
        angles = angles.astype(np.float64)
    return SimpleNamespace(qc=QCResult(passed=True, corner_angles_deg=angles))


def test_stats_from_geometries() -> None:
    geoms = [geometry_with_angles(a) for a in
             ([90.0, 92.0, 88.0, 90.0], [91.0, 90.0, 86.0, 94.0], [np.nan, 1.0, 2.0, 3.0],
              [89.0, 91.0, 87.0, 89.0])]
    s = CornerAngleStats.from_geometries(geoms)
    assert s.count == 3
    assert s.mean_deg == pytest.approx((90.0, 91.0, 87.0, 91.0))
    assert s.std_deg == pytest.approx((1.0, 1.0, 1.0, math.sqrt(7.0)))  # ddof = 1
    assert all(isinstance(v, float) for v in s.mean_deg + s.std_deg)
    assert isinstance(s.count, int)


def test_stats_from_records_with_none_for_missing_angles() -> None:
    records = [SimpleNamespace(qc=SimpleNamespace(corner_angles_deg=a)) for a in
               ([90.0, 92.0, 88.0, 90.0], [None, 90.0, 90.0, 90.0], [92.0, 90.0, 90.0, 88.0])]
    s = CornerAngleStats.from_geometries(records)
    assert s.count == 2
    assert s.mean_deg == pytest.approx((91.0, 91.0, 89.0, 89.0))


def test_stats_are_computed_in_double_precision() -> None:
    rng = np.random.default_rng(3)
    angles = (90.0 + rng.normal(0.0, 1.5, (25, 4))).astype(np.float32)
    s32 = CornerAngleStats.from_geometries([geometry_with_angles(a) for a in angles])
    a64 = angles.astype(np.float64)
    assert s32.mean_deg == tuple(float(v) for v in a64.mean(axis=0))
    assert s32.std_deg == tuple(float(v) for v in a64.std(axis=0, ddof=1))


def test_stats_from_exactly_two_geometries() -> None:
    s = CornerAngleStats.from_geometries([geometry_with_angles([90.0, 90.0, 90.0, 90.0]),
                                          geometry_with_angles([92.0, 88.0, 90.0, 91.0])])
    assert s.count == 2
    assert s.mean_deg == pytest.approx((91.0, 89.0, 90.0, 90.5))
    assert s.std_deg == pytest.approx((math.sqrt(2), math.sqrt(2), 0.0, math.sqrt(0.5)))


def test_stats_need_two_complete_geometries() -> None:
    geoms = [geometry_with_angles([90.0, 90.0, 90.0, 90.0]),
             geometry_with_angles([90.0, np.nan, 90.0, 90.0])]
    with pytest.raises(ValueError, match=r"^corner-angle statistics need at least 2 ramps "
                                         r"with 4 corners, got 1$"):
        CornerAngleStats.from_geometries(geoms)
    with pytest.raises(ValueError, match="got 0$"):
        CornerAngleStats.from_geometries([])


def test_stats_dict_round_trip() -> None:
    d = STATS.to_dict()
    assert d == {"mean_deg": [90.0, 91.0, 89.0, 90.0], "std_deg": [2.0, 1.0, 1.0, 0.5],
                 "count": 12}
    back = CornerAngleStats.from_dict({"mean_deg": [90, 91, 89, 90], "std_deg": [2, 1, 1, 0.5],
                                       "count": 12.0})
    assert back == STATS
    assert all(isinstance(v, float) for v in back.mean_deg + back.std_deg)
    assert isinstance(back.count, int) and isinstance(back.mean_deg, tuple)


# ---------------------------------------------------------------------------------------
# rejudge


def test_rejudge_keeps_density_and_prior_reasons_and_adds_extras() -> None:
    first = judge(with_z(top_tilted(15.0)), 250.0, reasons=["plane fit of the landing failed"])
    assert first.reasons == ["plane fit of the landing failed",
                             "surface density 250 pts/m2 is below 300 pts/m2",
                             "top and bottom edges differ by 15.0 deg (> 10 deg)"]
    again = rejudge(first, with_z(side_tilted(9.0)), extra_reasons=["corners cut the ramp"])
    assert again.reasons == ["plane fit of the landing failed", "corners cut the ramp",
                             "surface density 250 pts/m2 is below 300 pts/m2",
                             "side edges P4-P1 and P3-P2 differ by 9.0 deg (> 8 deg)"]
    assert again.prior_reasons == ["plane fit of the landing failed"]
    assert again.density_pts_m2 == 250.0
    assert again.side_parallelism_deg == pytest.approx(9.0)
    assert again.edge_parallelism_deg == pytest.approx(0.0, abs=1e-12)
    # judged a third time the extras of the second do not stack
    third = rejudge(again, with_z(rectangle()))
    assert third.reasons == ["plane fit of the landing failed",
                             "surface density 250 pts/m2 is below 300 pts/m2"]
    assert third.prior_reasons == ["plane fit of the landing failed"]


def test_rejudge_can_pass_new_corners() -> None:
    first = judge(with_z(top_tilted(15.0)), DENSE)
    assert first.passed is False
    again = rejudge(first, with_z(rectangle()))
    assert again.passed is True and again.reasons == [] and again.prior_reasons == []
    assert again.density_pts_m2 == DENSE


def test_rejudge_uses_params_and_batch_stats() -> None:
    first = judge(with_z(rectangle()), DENSE)
    p = GeometryParams(max_side_parallel_deg=2.0)
    again = rejudge(first, with_z(side_tilted(3.0)), p)
    assert again.reasons == ["side edges P4-P1 and P3-P2 differ by 3.0 deg (> 2 deg)"]
    stats = CornerAngleStats(mean_deg=(80.0,) * 4, std_deg=(1.0,) * 4, count=4)
    again = rejudge(first, with_z(rectangle()), batch_stats=stats)
    assert len(again.reasons) == 4 and again.reasons[0].startswith("corner angle at P1 is 90.0")
    extras = ["x"]
    again = rejudge(first, with_z(rectangle()), extra_reasons=extras)
    assert again.reasons == ["x"] and again.prior_reasons == [] and extras == ["x"]


# ---------------------------------------------------------------------------------------
# a synthetic ramp


def test_designed_corners_of_a_synthetic_ramp_pass_and_a_turned_top_fails(corners_of) -> None:
    _, truth = sample_ramp_crop(seed=2, density_pts_m2=600.0)
    corners = corners_of(truth)
    qc = judge(corners, DENSE)
    assert qc.passed is True, qc.reasons
    assert np.all(np.abs(qc.corner_angles_deg - 90.0) < 1.0)
    # turn the top edge about P1 by 12 degrees in plan
    p1, p2 = corners[0, :2], corners[1, :2]
    c, s = math.cos(math.radians(12.0)), math.sin(math.radians(12.0))
    turned = corners.copy()
    turned[1, :2] = p1 + np.array([[c, -s], [s, c]]) @ (p2 - p1)
    qc = judge(turned, DENSE)
    assert qc.passed is False
    assert any(r.startswith("top and bottom edges differ by 12.") for r in qc.reasons)
