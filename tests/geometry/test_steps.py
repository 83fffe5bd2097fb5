"""The refinement steps, planes, coreset, isolation forest, corners and QC helpers."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.svm import OneClassSVM

from rampgis.errors import GeometryError
from rampgis.geometry.coreset import _decision, ocsvm_coreset, rbf_gamma
from rampgis.geometry.corners import find_corners, hull_crossings, ramp_axis
from rampgis.geometry.lines import Line2D
from rampgis.geometry.params import GeometryParams
from rampgis.geometry.planes import Plane, batched_normals, fit_plane, fit_plane_robust
from rampgis.geometry.qc import (
    CornerAngleStats,
    corner_angles,
    edge_parallelism,
    judge,
    surface_density,
)
from rampgis.geometry.refine import (
    component_index,
    cross_filter,
    isolation_filter,
    largest_cluster_filter,
    local_normal_filter,
    quadrant_filter,
    reassign_to_planes,
)


def _plane_pts(rng, n, slope_x=0.0, slope_y=0.08, z0=0.0, box=(0, 1, 0, 1), noise=0.0):
    x = rng.uniform(box[0], box[1], n)
    y = rng.uniform(box[2], box[3], n)
    return np.c_[x, y, z0 + slope_x * x + slope_y * y + rng.normal(0, noise, n) if noise
                 else z0 + slope_x * x + slope_y * y]


def test_plane_fit_exact_and_robust(rng):
    pts = _plane_pts(rng, 300)
    p = fit_plane(pts)
    assert p.normal[2] > 0 and p.rms_m < 1e-12
    assert np.isclose(p.slope, 0.08)
    bad = np.r_[pts, _plane_pts(rng, 30, z0=0.3)]
    assert abs(fit_plane_robust(bad).slope - 0.08) < 1e-3
    assert abs(fit_plane(bad).slope - 0.08) > 1e-3
    with pytest.raises(GeometryError):
        fit_plane(np.c_[np.arange(5.0), np.arange(5.0), np.zeros(5)])
    with pytest.raises(GeometryError):
        Plane(normal=np.array([1.0, 0.0, 0.0]), point=np.zeros(3))


def test_batched_normals_match_svd(rng):
    pts = _plane_pts(rng, 50, slope_x=0.1)
    nb = np.arange(50)[None, :].repeat(2, 0)
    valid = np.ones_like(nb, dtype=bool)
    valid[1, 2:] = False
    normals, counts = batched_normals(pts, nb, valid)
    assert abs(abs(normals[0] @ fit_plane(pts).normal) - 1) < 1e-12
    assert counts.tolist() == [50, 2] and np.isnan(normals[1]).all()


def test_coreset_is_interior_and_decision_matches_sklearn(rng):
    xyz = _plane_pts(rng, 900, box=(0, 1.2, 0, 1.2))
    core = ocsvm_coreset(xyz, max_points=500)
    assert 0.2 < core.mean() < 0.45
    centre = xyz[:, :2].mean(axis=0)
    r = np.linalg.norm(xyz[:, :2] - centre, axis=1)
    assert r[core].mean() < r[~core].mean()
    x = xyz - xyz.mean(axis=0)
    g = rbf_gamma(x)
    m = OneClassSVM(nu=0.7, gamma=g).fit(x)
    assert np.allclose(_decision(m, x, g), m.decision_function(x), atol=1e-4)


def test_isolation_filter_unassigns_far_points(rng):
    x = np.r_[rng.normal(0, 1, (400, 3)), [[9.0, 9.0, 9.0], [-9.0, 8.0, 0.0]]]
    comp = np.zeros(len(x), dtype=int)  # all center ramp
    out = isolation_filter(x, comp, GeometryParams(iforest_contamination=0.01))
    assert (out[-2:] == -1).all()
    assert (out == -1).sum() == int(np.ceil(0.01 * len(x)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_isolation_filter_is_sklearns_fit_predict(seed):
    """Scored once, the outliers are those of IsolationForest(contamination=c).fit_predict
    (which scores the points twice) in each component's principal frame."""
    from sklearn.ensemble import IsolationForest

    from rampgis.geometry.refine import _canonical_frame

    rng = np.random.default_rng(seed)
    n = 1500
    xyz = rng.normal(size=(n, 3)) * [3.0, 2.0, 0.05]
    comp = rng.integers(-1, 3, n)
    params = GeometryParams(random_state=seed + 7, iforest_contamination=0.03)
    got = isolation_filter(xyz, comp, params)
    want = comp.copy()
    for k in (0, 1, 2):
        idx = np.flatnonzero(comp == k)
        forest = IsolationForest(n_estimators=params.iforest_trees,
                                 contamination=params.iforest_contamination,
                                 random_state=params.random_state)
        want[idx[forest.fit_predict(_canonical_frame(xyz[idx])) == -1]] = -1
    assert np.array_equal(got, want)
    assert 0.02 * n < (got == -1).sum() - (comp == -1).sum() < 0.04 * n


def test_component_index_joins_warning_surface():
    assert component_index(np.array([121, 120, 123, 122, 125, 0])).tolist() == [0, 0, 2, 1, -1, -1]


def test_reassign_and_cross_filter(rng):
    center = Plane(np.array([0, -0.08, 1.0]), np.zeros(3))
    flare = Plane(np.array([0.09, 0.0, 1.0]), np.zeros(3))
    pts = np.array([[0.5, 0.5, 0.04], [0.5, 0.5, 0.2], [-0.5, 0.5, 0.045]])
    comp = reassign_to_planes(pts, {0: center, 1: flare}, t=0.015)
    assert comp.tolist() == [0, -1, 1]
    # a point of component 0 far on the wrong side of plane 1 is removed
    centroids = {0: np.array([0.5, 0.5, 0.04]), 1: np.array([-0.5, 0.5, 0.045])}
    pts2 = np.array([[0.5, 0.5, 0.04], [-3.0, 0.5, -0.24]])
    out = cross_filter(pts2, np.array([0, 0], np.int8), {0: center, 1: flare}, centroids)
    assert out.tolist() == [0, -1]


def test_quadrant_filter_keeps_ramp_side():
    bottom = Line2D(0.0, 1.0, 0.0)  # y = 0, ramp at y > 0
    plane = Plane(np.array([0, -0.08, 1.0]), np.zeros(3))
    c = np.array([0.0, 0.7, 0.056])
    pts = np.array([[0.0, 0.5, 0.04], [0.0, -0.5, -0.04], [0.0, 0.5, -0.2]])
    out = quadrant_filter(pts, np.zeros(3, np.int8), bottom, plane, c, tol=0.01)
    assert out.tolist() == [0, -1, -1]


def test_local_normal_filter_drops_tilted_patch(rng):
    flat = _plane_pts(rng, 3000, slope_y=0.0, box=(0, 1, 0, 1))
    tilted = _plane_pts(rng, 600, slope_y=0.2, box=(1.0, 1.3, 0, 1))
    tilted[:, 2] -= 0.2 * 0.5
    xyz = np.r_[flat, tilted]
    comp = np.zeros(len(xyz), np.int8)
    plane = fit_plane(flat)
    out = local_normal_filter(xyz, comp, {0: plane}, {0: flat.mean(axis=0)}, GeometryParams())
    assert (out[:3000] == 0).mean() > 0.95
    assert (out[3000:] == -1).mean() > 0.8


def test_largest_cluster(rng):
    a = _plane_pts(rng, 500, box=(0, 1, 0, 1))
    b = _plane_pts(rng, 50, box=(4, 4.3, 0, 0.3))
    out = largest_cluster_filter(np.r_[a, b], np.zeros(550, np.int8), GeometryParams())
    assert (out[:500] == 0).all() and (out[500:] == -1).all()


def test_corner_ordering_is_orientation_free():
    # a unit-square center with triangular flares, rotated
    for theta in np.radians([0, 37, 160, 270]):
        rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
        g = np.stack(np.meshgrid(np.linspace(-2, 2, 81), np.linspace(0, 1, 21)), -1).reshape(-1, 2)
        comp = np.full(len(g), -1, np.int8)
        comp[np.abs(g[:, 0]) <= 0.5] = 0
        left = (g[:, 0] < -0.5) & (g[:, 1] <= 1 - (-0.5 - g[:, 0]) / 1.5)
        right = (g[:, 0] > 0.5) & (g[:, 1] <= 1 - (g[:, 0] - 0.5) / 1.5)
        comp[left], comp[right] = 1, 2
        xy = g @ rot.T
        seps = {"left": Line2D.through(rot @ [-0.5, 0], rot @ [-0.5, 1]).flipped(),
                "right": Line2D.through(rot @ [0.5, 0], rot @ [0.5, 1]).flipped()}
        assert np.allclose(ramp_axis(seps), rot @ [0, 1])
        corners, reasons = find_corners(xy, comp, seps)
        assert not reasons
        expect = np.array([[-0.5, 1], [0.5, 1], [0.5, 0], [-0.5, 0], [-2, 0], [2, 0]]) @ rot.T
        assert np.allclose(corners, expect, atol=1e-9)


def test_hull_crossings_miss():
    with pytest.raises(GeometryError):
        hull_crossings(np.array([[0.0, 0], [1, 0], [0, 1]]), Line2D(1.0, 0.0, -5.0))


def test_qc_helpers():
    quad = np.array([[0, 1.0], [1, 1.0], [1, 0.0], [0, 0.0]])
    assert corner_angles(quad).tolist() == [90.0] * 4
    assert edge_parallelism(quad) == 0.0
    xyz = np.c_[np.stack(np.meshgrid(np.arange(0, 1.0001, 0.1), np.arange(0, 1.0001, 0.1)),
                         -1).reshape(-1, 2), np.zeros(121)]
    d = surface_density(xyz, {0: np.ones(121, bool)}, {0: fit_plane(xyz)})
    assert np.isclose(d, 121.0)
    corners = np.c_[np.r_[quad, [[-1, 0], [2, 0]]], np.zeros(6)]
    qc = judge(corners, 1000.0)
    assert qc.passed and qc.reasons == []
    low = judge(corners, 100.0, reasons=["earlier"])
    assert not low.passed and low.reasons[0] == "earlier" and "density" in low.reasons[1]
    missing = corners.copy()
    missing[4] = np.nan
    assert "corner P5 not found" in judge(missing, 1000.0).reasons


def test_corner_angle_stats_roundtrip_and_outliers():
    s = CornerAngleStats((90.0, 90.0, 90.0, 90.0), (1.0, 1.0, 1.0, 1.0), 10)
    assert CornerAngleStats.from_dict(s.to_dict()) == s
    assert s.outlier_reasons(np.array([90.0, 90.0, 95.0, 90.0]))[0].startswith("corner angle at P3")
    assert s.outlier_reasons(np.array([92.0, 90.0, 88.0, np.nan])) == []


def test_side_parallelism_flags_diverging_sides():
    from rampgis.geometry.qc import judge as qc_judge
    from rampgis.geometry.qc import side_parallelism

    square = np.array([[0, 1.5, 0], [1.3, 1.5, 0], [1.3, 0, 0], [0, 0, 0],
                       [-1, 0, 0], [2.3, 0, 0]], dtype=float)
    assert side_parallelism(square[:4, :2]) == 0.0
    assert qc_judge(square, 1000.0).passed
    splayed = square.copy()
    splayed[0, 0] -= 0.35  # P1 pushed into the left flare: ~13 deg
    assert 12.0 < side_parallelism(splayed[:4, :2]) < 14.0
    qc = qc_judge(splayed, 1000.0)
    assert not qc.passed and any("side edges" in r for r in qc.reasons)
