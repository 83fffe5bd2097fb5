"""Parameters of the geometric refinement, corner detection and quality control.

Every length is metres; the paper's values (Ghafourian et al. 2025, section
"Dataset and Implementation Details") are given in feet and inches and converted here
once, with :mod:`rampgis.units`.

Examples
--------
>>> p = GeometryParams()
>>> round(p.plane_distance_m, 5), round(p.normal_ball_radius_m, 4)
(0.01524, 0.0762)
>>> GeometryParams(ocsvm_nu=0.5).ocsvm_nu
0.5
"""

from __future__ import annotations

from dataclasses import dataclass

from rampgis.units import feet_to_m, inches_to_m

__all__ = ["GeometryParams"]


@dataclass(frozen=True)
class GeometryParams:
    """Knobs of :func:`rampgis.geometry.analyze_ramp`.

    Attributes
    ----------
    ocsvm_nu : float
        One-class SVM slack ``nu`` (upper bound on the outlier fraction); 0.7 keeps
        roughly the 30 % most interior points of each component as its coreset.
    plane_distance_m : float
        Point-to-plane distance ``t`` under which a point is (re)assigned to the nearest
        component plane (paper: 0.05 ft). Also the tolerance of the half-space and
        quadrant checks, so that the noise on a shared edge does not erode it.
    normal_ball_radius_m : float
        Ball radius ``r`` of the local-normal consistency check (paper: 3 in).
    cos_crit : float
        Minimum ``|cos|`` between a local normal and its component normal (0.999).
    iforest_trees, iforest_contamination : int, float
        Isolation forest size and the fraction of each component it removes.
    dbscan_eps_m : float
        DBSCAN neighbourhood over the labelled points (paper: 2 ft).
    dbscan_min_samples : int
        DBSCAN core-point count (not given in the paper; scikit-learn's default).
    dbscan_voxel_m : float
        DBSCAN runs on voxel centroids weighted by their point counts (exact up to
        the voxel size, which is small against ``dbscan_eps_m``); 0 runs it on points.
    min_points_per_component : int
        A component with fewer points (input or refined) fails quality control.
    min_density_pts_m2 : float
        Surface density (coreset points per m² of their plane-projected convex hulls)
        below which a ramp fails quality control. The paper does not publish its
        threshold; 500 pts/m² leaves about 12 points in the 3 in ball of the local
        normal check and 300 points in a 0.6 m² patch for the reference line fits.
    max_edge_parallel_deg : float
        Largest angle between the top (P1-P2) and bottom (P4-P3) edges.
    max_corner_angle_dev_deg : float
        Largest deviation of a corner angle (P1..P4) from 90 degrees that passes even
        without batch statistics (the paper's 3-sigma test needs a batch).
    corner_angle_sigma : float
        Batch outlier threshold in standard deviations (paper: 3).
    max_coreset_points : int
        The OCSVM is fitted on at most this many points of a component, drawn
        deterministically with ``random_state``, and then evaluated on all its points;
        the fit is quadratic in its size, the evaluation linear.
    max_sblf_points : int
        SBLF scores at most this many points of each of its two sets (deterministic
        subsample; about one point per 14 cm² of a flare).
    max_sblf_candidates : int
        SBLF's candidate lines go through pairs of at most this many points of the
        candidate set (the run time is linear in it).
    local_normal_max_neighbours : int
        The local plane of step (E) uses at most this many nearest neighbours inside
        the ball (keeps the batched fit vectorised at any density).
    min_local_points : int
        A point whose biased ball holds fewer points than this keeps its label (no
        evidence either way; isolation forest and DBSCAN deal with sparse points).
    random_state : int
        Seed of every randomised step (subsampling, isolation forest).
    """

    ocsvm_nu: float = 0.7
    plane_distance_m: float = feet_to_m(0.05)
    normal_ball_radius_m: float = inches_to_m(3)
    cos_crit: float = 0.999
    iforest_trees: int = 100
    iforest_contamination: float = 0.02
    dbscan_eps_m: float = feet_to_m(2)
    dbscan_min_samples: int = 5
    dbscan_voxel_m: float = feet_to_m(2) / 8
    min_points_per_component: int = 30
    min_density_pts_m2: float = 500.0
    max_edge_parallel_deg: float = 10.0
    max_corner_angle_dev_deg: float = 45.0
    corner_angle_sigma: float = 3.0
    max_coreset_points: int = 1000
    max_sblf_points: int = 800
    max_sblf_candidates: int = 200
    local_normal_max_neighbours: int = 48
    min_local_points: int = 6
    random_state: int = 0
