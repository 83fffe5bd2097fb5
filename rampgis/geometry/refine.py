"""Geometry-informed component refinement (the paper's Algorithm 1, steps A-F).

Each step is a pure function over a component index array ``comp`` (one value per
point: 0 center ramp with the warning surface, 1 left flare, 2 right flare, -1
unassigned) and returns a new array; :func:`refine_components` chains them.

(A) :func:`extract_coresets`      OCSVM interior points per component
(B) :func:`reassign_to_planes`    nearest coreset plane within ``t`` (all points)
(C) :func:`cross_filter`          each component on the right side of the others' planes
(D) :func:`quadrant_filter`       right side of the bottom edge, above the edge plane
(E) :func:`local_normal_filter`   local normal parallel to the component normal
(F) :func:`isolation_filter` + :func:`largest_cluster_filter`

Deviations from the paper, all documented where they act: the half-space and
quadrant checks tolerate ``t`` on the wrong side (noise on the shared edges is not
eroded); DBSCAN runs on small voxel centroids weighted by their counts.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree
from sklearn.cluster import DBSCAN
from sklearn.ensemble import IsolationForest

from rampgis.errors import GeometryError
from rampgis.geometry.coreset import ocsvm_coreset
from rampgis.geometry.edges import CENTER, LEFT, RIGHT, edge_line, side_separators
from rampgis.geometry.edges import sblf_kwargs as _sblf_kwargs
from rampgis.geometry.lines import Line2D
from rampgis.geometry.params import GeometryParams
from rampgis.geometry.planes import Plane, batched_normals, fit_plane_robust
from rampgis.ramp import Component

__all__ = [
    "COMPONENT_NAMES",
    "component_index",
    "extract_coresets",
    "fit_planes",
    "reassign_to_planes",
    "cross_filter",
    "quadrant_filter",
    "local_normal_filter",
    "isolation_filter",
    "largest_cluster_filter",
    "Refinement",
    "refine_components",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Component index -> name used in ``RampGeometry.planes`` and in reasons.
COMPONENT_NAMES = {CENTER: "center", LEFT: "left", RIGHT: "right"}
_HUMAN = {CENTER: "center ramp", LEFT: "left flare", RIGHT: "right flare"}


def component_index(labels: np.ndarray) -> np.ndarray:
    """Map LAS codes to component indices (121, the warning surface, joins 120).

    >>> component_index(np.array([120, 121, 122, 123, 124, 2])).tolist()
    [0, 0, 1, 2, -1, -1]
    """
    labels = np.asarray(labels)
    comp = np.full(labels.shape, -1, dtype=np.int8)
    comp[np.isin(labels, (Component.CENTER, Component.WARNING))] = CENTER
    comp[labels == Component.LEFT_FLARE] = LEFT
    comp[labels == Component.RIGHT_FLARE] = RIGHT
    return comp


def extract_coresets(
    xyz: np.ndarray, comp: np.ndarray, params: GeometryParams = GeometryParams()
) -> tuple[dict[int, np.ndarray], list[str]]:
    """(A) Coreset masks (over all points) of the components with enough points."""
    cores: dict[int, np.ndarray] = {}
    reasons: list[str] = []
    for k in (CENTER, LEFT, RIGHT):
        idx = np.flatnonzero(comp == k)
        if len(idx) < params.min_points_per_component:
            reasons.append(f"{_HUMAN[k]}: {len(idx)} labelled points "
                           f"(< {params.min_points_per_component})")
            continue
        try:
            inner = ocsvm_coreset(xyz[idx], nu=params.ocsvm_nu,
                                  max_points=params.max_coreset_points,
                                  random_state=params.random_state)
        except GeometryError as exc:
            reasons.append(f"{_HUMAN[k]}: {exc}")
            continue
        mask = np.zeros(len(xyz), dtype=bool)
        mask[idx[inner]] = True
        if mask.sum() < 3:
            reasons.append(f"{_HUMAN[k]}: the coreset has {int(mask.sum())} points")
            continue
        cores[k] = mask
    return cores, reasons


def fit_planes(
    xyz: np.ndarray, masks: dict[int, np.ndarray]
) -> tuple[dict[int, Plane], list[str]]:
    """Robust planes through the points selected by each mask."""
    planes: dict[int, Plane] = {}
    reasons: list[str] = []
    for k, mask in masks.items():
        try:
            planes[k] = fit_plane_robust(xyz[mask])
        except GeometryError as exc:
            reasons.append(f"{_HUMAN[k]} plane: {exc}")
    return planes, reasons


def reassign_to_planes(xyz: np.ndarray, planes: dict[int, Plane], t: float) -> np.ndarray:
    """(B) Every point to its nearest plane when closer than ``t``, else unassigned."""
    comp = np.full(len(xyz), -1, dtype=np.int8)
    if not planes:
        return comp
    keys = np.array(sorted(planes))
    dist = np.abs(np.stack([planes[k].distance(xyz) for k in keys], axis=1))
    nearest = np.argmin(dist, axis=1)
    close = dist[np.arange(len(xyz)), nearest] < t
    comp[close] = keys[nearest[close]]
    return comp


def _wrong_side(
    pts: np.ndarray, origin: np.ndarray, normal: np.ndarray, ref: np.ndarray, tol: float
) -> np.ndarray:
    """Points more than *tol* across the plane (*origin*, *normal*) from the point *ref*.

    All ``False`` when *ref* lies on the plane (no side to keep).
    """
    side = float((ref - origin) @ normal)
    if side == 0.0:
        return np.zeros(len(pts), dtype=bool)
    return ((pts - origin) @ normal) * np.sign(side) < -tol


def cross_filter(
    xyz: np.ndarray,
    comp: np.ndarray,
    planes: dict[int, Plane],
    centroids: dict[int, np.ndarray],
    tol: float = 0.0,
) -> np.ndarray:
    """(C) Unassign points of ``i`` on the wrong side of plane ``j`` (all ``i != j``).

    The side is measured along ``j``'s normal from ``j``'s coreset centroid and compared
    with the side of ``i``'s coreset centroid; points less than ``tol`` on the wrong
    side are kept.
    """
    out = comp.copy()
    for i in planes:
        members = np.flatnonzero(comp == i)
        for j in planes:
            if i == j or not len(members):
                continue
            bad = _wrong_side(xyz[members], centroids[j], planes[j].normal, centroids[i], tol)
            out[members[bad]] = -1
    return out


def quadrant_filter(
    xyz: np.ndarray,
    comp: np.ndarray,
    bottom: Line2D,
    center_plane: Plane,
    center_centroid: np.ndarray,
    tol: float = 0.0,
) -> np.ndarray:
    """(D) Keep labels only in the quadrant of the center centroid.

    The quadrants are cut by the vertical plane through the bottom edge and by the
    plane through the 3-D bottom edge (the edge lifted onto the center plane) that is
    perpendicular to it. Points less than ``tol`` into a wrong half-space are kept.
    """
    out = comp.copy()
    lab = np.flatnonzero(comp >= 0)
    n1 = np.array([bottom.a, bottom.b, 0.0])
    e0 = np.r_[bottom.project(center_centroid[:2]), 0.0]
    e0[2] = center_plane.z_at(e0[None, :2])[0]
    d2 = bottom.direction
    d3 = np.r_[d2, float(center_plane.gradient @ d2)]
    n2 = np.cross(d3, n1)
    n2 /= np.linalg.norm(n2)
    for n in (n1, n2):
        out[lab[_wrong_side(xyz[lab], e0, n, center_centroid, tol)]] = -1
    return out


def local_normal_filter(
    xyz: np.ndarray,
    comp: np.ndarray,
    planes: dict[int, Plane],
    centroids: dict[int, np.ndarray],
    params: GeometryParams = GeometryParams(),
    *,
    tree: cKDTree | None = None,
) -> np.ndarray:
    """(E) Unassign points whose local plane is not parallel to their component's.

    The local plane of a point is fitted to the points of the whole cloud within
    ``normal_ball_radius_m`` (at most ``local_normal_max_neighbours`` nearest) that are
    at least as close to the component's coreset centroid as the point itself (the
    paper's bias toward the interior). Points with fewer than ``min_local_points``
    such neighbours keep their label.
    """
    out = comp.copy()
    lab = np.flatnonzero(comp >= 0)
    if not len(lab):
        return out
    tree = cKDTree(xyz) if tree is None else tree
    k = min(params.local_normal_max_neighbours, len(xyz))
    dist, nb = tree.query(xyz[lab], k=k, distance_upper_bound=params.normal_ball_radius_m)
    dist, nb = dist.reshape(len(lab), k), nb.reshape(len(lab), k)
    valid = np.isfinite(dist)
    nb = np.where(valid, nb, 0)
    cent = np.stack([centroids.get(int(c), np.full(3, np.nan)) for c in range(3)])
    own = cent[comp[lab]]
    r_self = np.linalg.norm(xyz[lab] - own, axis=1)
    r_nb = np.linalg.norm(xyz[nb] - own[:, None, :], axis=2)
    valid &= r_nb <= r_self[:, None]
    normals, counts = batched_normals(xyz, nb, valid)
    comp_n = np.stack([planes[int(c)].normal if int(c) in planes else np.full(3, np.nan)
                       for c in range(3)])[comp[lab]]
    cos = np.abs(np.einsum("ij,ij->i", normals, comp_n))
    judged = (counts >= params.min_local_points) & np.isfinite(cos)
    out[lab[judged & (cos < params.cos_crit)]] = -1
    return out


def _canonical_frame(pts: np.ndarray) -> np.ndarray:
    """Points centred and rotated to their principal axes, each axis signed so that its
    largest absolute coordinate is positive: the isolation forest's axis-aligned splits
    then do not depend on the ramp's orientation in the CRS."""
    x = pts - pts.mean(axis=0)
    _, _, vt = np.linalg.svd(x, full_matrices=False)
    y = x @ vt.T
    sign = np.sign(y[np.argmax(np.abs(y), axis=0), np.arange(y.shape[1])])
    return y * np.where(sign == 0, 1.0, sign)


def isolation_filter(
    xyz: np.ndarray, comp: np.ndarray, params: GeometryParams = GeometryParams()
) -> np.ndarray:
    """(F1) Unassign each component's isolation-forest outliers (in its principal frame)."""
    out = comp.copy()
    for k in (CENTER, LEFT, RIGHT):
        idx = np.flatnonzero(comp == k)
        if len(idx) < 2:
            continue
        x = _canonical_frame(xyz[idx])
        forest = IsolationForest(
            n_estimators=params.iforest_trees, contamination="auto",
            random_state=params.random_state,
        ).fit(x)
        # the outliers of IsolationForest(contamination=c).fit_predict: the same trees
        # (the seed alone draws them), its offset the c-th percentile of the same scores,
        # which fit_predict computes twice (in fit for the offset, again in predict)
        score = forest.score_samples(x)
        offset = np.percentile(score, 100.0 * params.iforest_contamination)
        out[idx[(score - offset) < 0]] = -1
    return out


def largest_cluster_filter(
    xyz: np.ndarray, comp: np.ndarray, params: GeometryParams = GeometryParams()
) -> np.ndarray:
    """(F2) DBSCAN over all labelled points; unassign all but the largest cluster.

    With ``dbscan_voxel_m > 0`` the clustering runs on voxel centroids weighted by
    their point counts (``sample_weight``), exact up to the voxel size.
    """
    out = comp.copy()
    lab = np.flatnonzero(comp >= 0)
    if not len(lab):
        return out
    pts = xyz[lab]
    if params.dbscan_voxel_m > 0:
        keys = np.floor((pts - pts.min(axis=0)) / params.dbscan_voxel_m).astype(np.int64)
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.ravel()
        centres = np.zeros((len(counts), 3))
        np.add.at(centres, inverse, pts)
        centres /= counts[:, None]
    else:
        inverse, counts, centres = np.arange(len(pts)), np.ones(len(pts), int), pts
    cl = DBSCAN(eps=params.dbscan_eps_m, min_samples=params.dbscan_min_samples).fit(
        centres, sample_weight=counts
    ).labels_
    if (cl < 0).all():
        out[lab] = -1
        return out
    weight = np.bincount(cl[cl >= 0], weights=counts[cl >= 0])
    keep = cl[inverse] == int(np.argmax(weight))
    out[lab[~keep]] = -1
    return out


@dataclass
class Refinement:
    """Output of :func:`refine_components`.

    Attributes
    ----------
    comp : (n,) int8
        Refined component index per point.
    coresets : dict
        Component index -> coreset mask (step A).
    coreset_planes : dict
        Component index -> plane fitted to the coreset (step B).
    centroids : dict
        Component index -> coreset centroid.
    bottom : Line2D or None
        The bottom edge used by the quadrant check (step D).
    stages : dict
        Name -> ``comp`` after that step (for plots and tests).
    reasons : list of str
        Why a step was skipped or a component lost.
    """

    comp: np.ndarray
    coresets: dict[int, np.ndarray]
    coreset_planes: dict[int, Plane]
    centroids: dict[int, np.ndarray]
    bottom: Line2D | None = None
    stages: dict[str, np.ndarray] = field(default_factory=dict)
    reasons: list[str] = field(default_factory=list)


def refine_components(
    xyz: np.ndarray,
    comp: np.ndarray,
    params: GeometryParams = GeometryParams(),
    *,
    tree: cKDTree | None = None,
    coresets: tuple[dict[int, np.ndarray], dict[int, Plane], list[str]] | None = None,
    bottom: Line2D | None = None,
) -> Refinement:
    """Algorithm 1: refine the visual components into geometric ones.

    Parameters
    ----------
    coresets : (masks, planes, reasons), optional
        Steps (A) and the coreset planes, when already computed.
    bottom : Line2D, optional
        Bottom edge for the quadrant check (step D); found by SBLF when not given.

    Never raises for bad geometry: a step that cannot run is skipped and says why in
    ``reasons``.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    t = params.plane_distance_m
    if coresets is None:
        cores, reasons = extract_coresets(xyz, comp, params)
        planes, more = fit_planes(xyz, cores)
        reasons += more
    else:
        cores, planes, reasons = coresets[0], coresets[1], list(coresets[2])
    centroids = {k: xyz[cores[k]].mean(axis=0) for k in planes}
    stages: dict[str, np.ndarray] = {"input": comp.copy()}
    cur = reassign_to_planes(xyz, planes, t)
    stages["planes"] = cur
    cur = cross_filter(xyz, cur, planes, centroids, tol=t)
    stages["half_spaces"] = cur
    if CENTER in planes:
        if bottom is None:
            seps, _ = side_separators(xyz[:, :2], cur, **_sblf_kwargs(params))
            try:
                bottom = edge_line(xyz, cur, seps, "bottom", **_sblf_kwargs(params))
            except GeometryError as exc:
                reasons.append(f"quadrant check skipped: {exc}")
        if bottom is not None:
            cur = quadrant_filter(xyz, cur, bottom, planes[CENTER], centroids[CENTER], tol=t)
    else:
        reasons.append("quadrant check skipped: no center ramp plane")
    stages["quadrant"] = cur
    tree = cKDTree(xyz) if tree is None else tree
    cur = local_normal_filter(xyz, cur, planes, centroids, params, tree=tree)
    stages["local_normals"] = cur
    cur = isolation_filter(xyz, cur, params)
    stages["iforest"] = cur
    cur = largest_cluster_filter(xyz, cur, params)
    stages["dbscan"] = cur
    for k in (CENTER, LEFT, RIGHT):
        log.debug("%s: %d -> %d points", _HUMAN[k], int((comp == k).sum()),
                  int((cur == k).sum()))
    return Refinement(cur, cores, planes, centroids, bottom, stages, reasons)
