"""From a labelled ramp to its geometry: refined components, planes, edges, corners, QC.

:func:`analyze_ramp` chains the refinement (:mod:`.refine`), the separators and edges
(:mod:`.edges`), the corners (:mod:`.corners`) and quality control (:mod:`.qc`). Bad
geometry never raises: the result's ``qc.passed`` is False and ``qc.reasons`` says why.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from rampgis.errors import GeometryError
from rampgis.geometry.corners import find_corners, lift_corners
from rampgis.geometry.edges import CENTER, LEFT, RIGHT, edge_line, side_separators
from rampgis.geometry.edges import sblf_kwargs as _sblf_kwargs
from rampgis.geometry.lines import Line2D
from rampgis.geometry.params import GeometryParams
from rampgis.geometry.plane_corners import plane_outline
from rampgis.geometry.planes import Plane
from rampgis.geometry.qc import CornerAngleStats, QCResult, judge, surface_density
from rampgis.geometry.refine import (
    COMPONENT_NAMES,
    component_index,
    extract_coresets,
    fit_planes,
    refine_components,
)
from rampgis.ramp import Component, LabeledRamp

__all__ = ["RampGeometry", "analyze_ramp", "requalify", "geometry_from_points"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_OUT_CODE = {CENTER: int(Component.CENTER), LEFT: int(Component.LEFT_FLARE),
             RIGHT: int(Component.RIGHT_FLARE)}


@dataclass
class RampGeometry:
    """The recovered geometry of one ramp (local metres of the ramp's tile).

    Attributes
    ----------
    labels : (n,) uint8
        Refined code per input point: 120 center ramp (warning surface joined), 122
        left flare, 123 right flare, 0 unassigned.
    planes : dict[str, Plane]
        ``"center"``, ``"left"``, ``"right"``: robust planes through the refined
        components (a key is absent when the component could not be fitted).
    separators : dict[str, Line2D]
        ``"left"``, ``"right"`` (normals along +u: left flare negative, right flare
        positive) and ``"bottom"``, ``"top"`` (normals along +v: the ramp is positive of
        the bottom edge, negative of the top edge); absent when not found.
    corners_m : (6, 3) float64
        P1..P6 (NaN rows when not found).
    u_hat, v_hat : (2,) float64
        The ramp frame in plan view: u along the curb left -> right seen from the
        street, v from the curb up to the landing (NaN when unknown).
    has_warning : bool
        Whether the input carried a detectable warning surface (121).
    qc : QCResult
        The quality-control verdict.
    coreset_masks : dict[str, ndarray]
        Component name -> boolean coreset mask over the input points (for plots).
    """

    labels: np.ndarray
    planes: dict[str, Plane]
    separators: dict[str, Line2D]
    corners_m: np.ndarray
    u_hat: np.ndarray
    v_hat: np.ndarray
    has_warning: bool
    qc: QCResult
    coreset_masks: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def corners_named(self) -> dict[str, np.ndarray]:
        """``{"P1": xyz, ...}`` for the corners that were found."""
        return {f"P{k + 1}": row for k, row in enumerate(self.corners_m)
                if np.isfinite(row).all()}


def _frame(separators: dict[str, Line2D], center: Plane | None
           ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Ramp axis from the separators, else the uphill direction of the center plane."""
    ups = [np.array([-ln.b, ln.a]) for k, ln in separators.items() if k in ("left", "right")]
    uphill = None
    if center is not None and center.slope > 1e-6:
        uphill = center.gradient / center.slope
    reasons: list[str] = []
    v = np.sum(ups, axis=0) if ups else None
    if v is None or np.linalg.norm(v) < 1e-9:
        if uphill is None:
            nan = np.full(2, np.nan)
            return nan, nan, ["ramp frame unknown: no separator and no sloped center plane"]
        v = uphill
    v = v / np.linalg.norm(v)
    if uphill is not None and ups and float(v @ uphill) < 0.0:
        reasons.append("the ramp axis from the flare separators points downhill on the "
                       "center ramp (are the left/right flare labels swapped?)")
    return np.array([v[1], -v[0]]), v, reasons


def _paper_corners(xyz: np.ndarray, comp: np.ndarray, params: GeometryParams
                   ) -> tuple[dict[str, Line2D], np.ndarray, list[str]]:
    """The paper's separators (SBLF), edges and hull corners."""
    separators, reasons = side_separators(xyz[:, :2], comp, **_sblf_kwargs(params))
    for which in ("bottom", "top"):
        try:
            separators[which] = edge_line(xyz, comp, separators, which,
                                          **_sblf_kwargs(params))
        except GeometryError as exc:
            reasons.append(str(exc))
    corners_xy, more = find_corners(xyz[:, :2], comp, separators)
    return separators, corners_xy, reasons + more


def geometry_from_points(
    xyz: np.ndarray,
    labels: np.ndarray,
    params: GeometryParams = GeometryParams(),
    *,
    batch_stats: CornerAngleStats | None = None,
) -> RampGeometry:
    """:func:`analyze_ramp` on bare arrays (points ``(n, 3)`` in metres, LAS codes)."""
    xyz = np.asarray(xyz, dtype=np.float64)
    labels = np.asarray(labels)
    has_warning = bool((labels == Component.WARNING).any())
    tree = cKDTree(xyz)
    comp_in = component_index(labels)
    outline = None
    pre = None
    if params.corner_method == "planes":
        cores, reasons0 = extract_coresets(xyz, comp_in, params)
        core_planes, more = fit_planes(xyz, cores)
        pre = (cores, core_planes, reasons0 + more)
        outline = plane_outline(
            xyz, labels, comp_in, core_planes, band_m=params.edge_band_m,
            guard_m=params.edge_guard_m, inset_m=params.edge_inset_m,
            max_cost_gap=params.edge_max_cost_gap, min_points=params.min_points_per_component,
            max_points=params.max_sblf_points, random_state=params.random_state)
    ref = refine_components(xyz, comp_in, params, tree=tree, coresets=pre,
                            bottom=outline.separators.get("bottom") if outline else None)
    comp, reasons = ref.comp, list(ref.reasons)
    for k, name in COMPONENT_NAMES.items():
        n_k = int((comp == k).sum())
        if k in ref.coreset_planes and n_k < params.min_points_per_component:
            reasons.append(f"{name} component has {n_k} points after refinement "
                           f"(< {params.min_points_per_component})")
    planes_k, more = fit_planes(xyz, {k: comp == k for k in COMPONENT_NAMES
                                      if (comp == k).sum() >= 3})
    reasons += more
    planes = {COMPONENT_NAMES[k]: p for k, p in planes_k.items()}
    if outline is not None and not outline.reasons:
        separators, corners_xy = dict(outline.separators), outline.corners_xy
    else:
        if outline is not None:
            reasons += [f"{r} (the paper's corners are used)" for r in outline.reasons]
        separators, corners_xy, more = _paper_corners(xyz, comp, params)
        reasons += more
        if outline is not None:
            found = np.isfinite(outline.corners_xy).all(axis=1)
            corners_xy[found] = outline.corners_xy[found]
    corners = lift_corners(corners_xy, xyz)
    u_hat, v_hat, more = _frame(separators, planes.get("center"))
    reasons += more
    density = surface_density(xyz, ref.coresets, ref.coreset_planes)
    qc = judge(corners, density, params, batch_stats=batch_stats, reasons=reasons)
    out_labels = np.zeros(len(xyz), dtype=np.uint8)
    for k, code in _OUT_CODE.items():
        out_labels[comp == k] = code
    return RampGeometry(
        labels=out_labels,
        planes=planes,
        separators=separators,
        corners_m=corners,
        u_hat=u_hat,
        v_hat=v_hat,
        has_warning=has_warning,
        qc=qc,
        coreset_masks={COMPONENT_NAMES[k]: m for k, m in ref.coresets.items()},
    )


def analyze_ramp(
    ramp: LabeledRamp,
    params: GeometryParams = GeometryParams(),
    *,
    batch_stats: CornerAngleStats | None = None,
) -> RampGeometry:
    """Recover the geometry of a labelled ramp (the paper's steps 5-6 and QC).

    Parameters
    ----------
    ramp : LabeledRamp
        Points in local metres with a component code per point (120-125; 121 joins
        the center ramp; 124/125 and ASPRS codes are treated as unassigned ground).
    params : GeometryParams
        Refinement and QC parameters.
    batch_stats : CornerAngleStats, optional
        Corner-angle statistics of a batch; adds the paper's 3-sigma test.

    Returns
    -------
    RampGeometry
        Never raises for bad geometry: too few points, a missing flare, collinear
        points or degenerate planes give ``qc.passed == False`` with reasons and NaN
        corners where unknown. Invalid input is rejected earlier, by
        :meth:`LabeledRamp.from_tile`.
    """
    geom = geometry_from_points(ramp.xyz_m, ramp.labels, params, batch_stats=batch_stats)
    if not geom.qc.passed:
        log.info("%s: QC failed: %s", ramp.source, "; ".join(geom.qc.reasons))
    return geom


def requalify(
    geometry: RampGeometry,
    batch_stats: CornerAngleStats,
    params: GeometryParams = GeometryParams(),
) -> RampGeometry:
    """The same geometry judged again, now with batch corner-angle statistics.

    The earlier reasons are kept; the batch outliers are added.
    """
    reasons = geometry.qc.reasons + batch_stats.outlier_reasons(
        geometry.qc.corner_angles_deg, params.corner_angle_sigma)
    qc = dataclasses.replace(geometry.qc, passed=not reasons, reasons=reasons)
    return dataclasses.replace(geometry, qc=qc)
