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
        threshold. Evidence (``bench/bench_geometry.py --density-table 10``: synthetic
        crops, 3 mm noise, plane-edge corners, end-to-end ``measure_ramp`` MAE against
        the designed values; slopes in percent points, lengths in inches)::

            pts/m2    A     B     D     E     I     J     C     K     L   P1-P4 err in
              100  0.08  0.30  0.16  0.20    -     -   1.15    -     -     1.61
              200  0.05  0.17  0.10  0.10  0.07  0.10  1.05  1.65  3.01   1.18
              300  0.02  0.10  0.09  0.08  0.07  0.04  0.96  1.86  4.71   1.09
              500  0.03  0.08  0.06  0.07  0.06  0.04  1.28  1.46  0.82   1.07
             1000  0.02  0.08  0.07  0.08  0.05  0.03  0.62  0.60  0.74   0.69
             1500  0.02  0.08  0.07  0.06  0.04  0.04  0.71  1.04  0.65   0.62

        That table is of the geometry's own corners. As ``process_ramp`` measures
        labeled ramps (outline settled on the labels, the side edges refined by the
        flare labels down to 4 points a strip, G and H as levels), 57 synthetic ramps at
        300 pts/m² (seeds 5000-5059) gave slopes within 0.24 pct points MAE, C 0.57-0.65
        in, K 0.56-0.62 in, L 1.8-1.9 in (1.4 in once the top edge too was refined by the
        landing labels, seeds 5000-5029), the truth within 2 SE for 0.91 of slopes, 0.85
        of widths and 0.76 of lengths (0.85), and no ramp called compliant whose truth is not;
        at 400 pts/m² C 0.31 in and L 1.46 in. 300 pts/m² is the floor (it was 500, set
        when the settled widths were still 1-2.3 in narrow below 500 and L off by 3-5 in):
        below it the field-sheet ramp woodlandADA_r10 (216 pts/m²) reads A2 6.73 % where
        the inspector measured 8.31 %.
    max_edge_parallel_deg : float
        Largest angle between the top (P1-P2) and bottom (P4-P3) edges.
    max_side_parallel_deg : float
        Largest angle between the side edges (P4-P1, P3-P2); not a check of the paper.
        The center ramp's width is constant by design; on synthetic ramps the fitted
        sides stay within a few degrees, while a side that ran into a flare on a real
        crop (ALA61_run9) diverged by about 14 degrees and gave widths of 67-82 in.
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
    corner_method : {"planes", "paper"}
        ``"planes"`` (default): every edge is the boundary between two fitted planes
        (:mod:`rampgis.geometry.plane_corners`); ``"paper"``: SBLF separators crossed
        with the convex hull of the refined components, P5 / P6 the flare points
        farthest from the separators (the paper's method, kept for comparison).
    edge_band_m : float
        Half-width of the band of points around an edge in which the planes on its
        two sides are compared (``"planes"`` only).
    edge_guard_m : float
        Points nearer than this to an edge are not used to fit the planes beside it.
    edge_inset_m : float
        Edges are fitted this far in from their corners, where a third surface begins.
    edge_max_cost_gap : float
        A side edge is the intersection of the center and flare planes when that line
        explains the band's points within this cost of the best break line (squared
        residuals in units of the planes' scales); else the break line.
    """

    ocsvm_nu: float = 0.7
    plane_distance_m: float = feet_to_m(0.05)
    normal_ball_radius_m: float = inches_to_m(3)
    cos_crit: float = 0.999
    iforest_trees: int = 32
    iforest_contamination: float = 0.02
    dbscan_eps_m: float = feet_to_m(2)
    dbscan_min_samples: int = 5
    dbscan_voxel_m: float = feet_to_m(2) / 8
    min_points_per_component: int = 30
    min_density_pts_m2: float = 300.0
    max_edge_parallel_deg: float = 10.0
    max_side_parallel_deg: float = 8.0
    max_corner_angle_dev_deg: float = 45.0
    corner_angle_sigma: float = 3.0
    max_coreset_points: int = 1000
    max_sblf_points: int = 800
    max_sblf_candidates: int = 200
    local_normal_max_neighbours: int = 48
    min_local_points: int = 6
    random_state: int = 0
    corner_method: str = "planes"
    edge_band_m: float = 0.25
    edge_guard_m: float = 0.05
    edge_inset_m: float = 0.08
    edge_max_cost_gap: float = 30.0

    def __post_init__(self) -> None:
        if self.corner_method not in ("planes", "paper"):
            raise ValueError(f"corner_method must be 'planes' or 'paper', got "
                             f"{self.corner_method!r}")
