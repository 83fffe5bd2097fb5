"""Quality control of a recovered ramp geometry (the paper's "Quality Assurance").

* Surface density: the coreset points of each component projected on their plane,
  divided by the summed areas of the projections' convex hulls (points / m²).
* Corner angles at P1..P4 (interior angles of the center-ramp quadrilateral), judged
  against batch statistics (3 sigma, :class:`CornerAngleStats`) and, always, against a
  loose absolute range.
* Parallelism of the top (P1-P2) and bottom (P4-P3) edges.
* Found corners that do not span a quadrilateral (two of them coincide in plan).

Every failure is a reason string in :class:`QCResult`; none is dropped.

Examples
--------
>>> import numpy as np
>>> quad = np.array([[0, 1.0], [1, 1.0], [1, 0.0], [0, 0.0]])
>>> corner_angles(quad).tolist()
[90.0, 90.0, 90.0, 90.0]
>>> round(edge_parallelism(np.array([[0, 1.0], [1, 1.1], [1, 0.0], [0, 0.0]])), 2)
5.71
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from rampgis.geometry.params import GeometryParams
from rampgis.geometry.planes import Plane

__all__ = [
    "QCResult",
    "CornerAngleStats",
    "surface_density",
    "corner_angles",
    "edge_parallelism",
    "side_parallelism",
    "judge",
    "rejudge",
]


@dataclass
class QCResult:
    """The quality-control verdict of one ramp.

    Attributes
    ----------
    passed : bool
        True when ``reasons`` is empty.
    reasons : list of str
        One human-readable sentence per failed check.
    density_pts_m2 : float
        Surface density of the coresets (NaN when unknown).
    corner_angles_deg : (4,) float
        Interior angles at P1..P4 (NaN where a corner is missing).
    edge_parallelism_deg : float
        Angle between the top and bottom edges (NaN when unknown).
    side_parallelism_deg : float
        Angle between the side edges P4-P1 and P3-P2 (NaN when unknown).
    prior_reasons : list of str
        The reasons that came before the corner checks (refinement, fits): kept when
        the corners are judged again (:func:`rejudge`).
    """

    passed: bool
    reasons: list[str] = field(default_factory=list)
    density_pts_m2: float = float("nan")
    corner_angles_deg: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    edge_parallelism_deg: float = float("nan")
    side_parallelism_deg: float = float("nan")
    prior_reasons: list[str] = field(default_factory=list)


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """Two orthonormal in-plane axes ``(3, 2)``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(normal, e1)], axis=1)


def surface_density(xyz: np.ndarray, coresets: dict, planes: dict[object, Plane]) -> float:
    """Points per m² of the coresets on their planes (the paper's definition).

    ``coresets`` and ``planes`` share keys; a coreset whose projection has no area
    (fewer than 3 points, collinear) adds its points but no area. NaN without area.
    """
    count, area = 0, 0.0
    for k, mask in coresets.items():
        if k not in planes:
            continue
        pts = xyz[mask]
        count += len(pts)
        if len(pts) < 3:
            continue
        uv = (pts - planes[k].point) @ _plane_basis(planes[k].normal)
        try:
            area += float(ConvexHull(uv).volume)
        except QhullError:
            continue
    return count / area if area > 0 else float("nan")


def corner_angles(quad_xy: np.ndarray) -> np.ndarray:
    """Interior angles (degrees) at the vertices of the quadrilateral P1-P2-P3-P4."""
    q = np.asarray(quad_xy, dtype=np.float64)[:4, :2]
    prev, nxt = np.roll(q, 1, axis=0), np.roll(q, -1, axis=0)
    a, b = prev - q, nxt - q
    with np.errstate(invalid="ignore"):  # a zero-length edge: 0 / 0, NaN at its corners
        cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1)
                                             * np.linalg.norm(b, axis=1))
        return np.round(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))), 10)


def _line_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (degrees, 0-90) between the lines along vectors *a* and *b*."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if not (np.isfinite(na) and np.isfinite(nb)) or na == 0 or nb == 0:
        return float("nan")
    cos = abs(float(a @ b)) / (na * nb)
    return float(np.degrees(np.arccos(min(cos, 1.0))))


def edge_parallelism(quad_xy: np.ndarray) -> float:
    """Angle (degrees, 0-90) between the top edge P1-P2 and the bottom edge P4-P3."""
    q = np.asarray(quad_xy, dtype=np.float64)[:4, :2]
    return _line_angle_deg(q[1] - q[0], q[2] - q[3])


def side_parallelism(quad_xy: np.ndarray) -> float:
    """Angle (degrees, 0-90) between the side edges P4-P1 and P3-P2.

    The center ramp of cases A, D and E has a constant width, so its sides are
    parallel by design; sides that diverge mean a separator ran into a flare, and every
    width measured between them would be wrong.

    >>> round(side_parallelism(np.array([[0, 1.0], [1, 1.0], [1, 0.0], [0, 0.0]])), 2)
    0.0
    """
    q = np.asarray(quad_xy, dtype=np.float64)[:4, :2]
    return _line_angle_deg(q[0] - q[3], q[1] - q[2])


@dataclass(frozen=True)
class CornerAngleStats:
    """Mean and standard deviation of the corner angles P1..P4 over a batch of ramps.

    Build it once over a survey (:meth:`from_geometries`), store it (:meth:`to_dict`),
    and judge single ramps later (``analyze_ramp(..., batch_stats=stats)``).

    >>> s = CornerAngleStats(mean_deg=(90.0,) * 4, std_deg=(2.0,) * 4, count=20)
    >>> s.outlier_reasons(np.array([91.0, 97.0, 90.0, 89.0]))
    ['corner angle at P2 is 97.0 deg, more than 3 sigma from the batch mean 90.0 +- 2.0 deg']
    >>> CornerAngleStats.from_dict(s.to_dict()) == s
    True
    """

    mean_deg: tuple[float, float, float, float]
    std_deg: tuple[float, float, float, float]
    count: int

    @classmethod
    def from_geometries(cls, geometries: list) -> CornerAngleStats:
        """Statistics over the ramps (``RampGeometry``) whose four angles are known."""
        angles = np.array([g.qc.corner_angles_deg for g in geometries], dtype=np.float64)
        angles = angles.reshape(-1, 4)
        angles = angles[np.isfinite(angles).all(axis=1)]
        if len(angles) < 2:
            raise ValueError(
                f"corner-angle statistics need at least 2 ramps with 4 corners, "
                f"got {len(angles)}"
            )
        return cls(tuple(float(v) for v in angles.mean(axis=0)),
                   tuple(float(v) for v in angles.std(axis=0, ddof=1)), int(len(angles)))

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        return {"mean_deg": list(self.mean_deg), "std_deg": list(self.std_deg),
                "count": self.count}

    @classmethod
    def from_dict(cls, d: dict) -> CornerAngleStats:
        """Inverse of :meth:`to_dict`."""
        return cls(tuple(float(v) for v in d["mean_deg"]),
                   tuple(float(v) for v in d["std_deg"]), int(d["count"]))

    def outlier_reasons(self, angles_deg: np.ndarray, sigma: float = 3.0) -> list[str]:
        """One reason per corner angle more than ``sigma`` deviations from the mean."""
        out = []
        for k, (a, m, s) in enumerate(zip(angles_deg, self.mean_deg, self.std_deg,
                                          strict=True)):
            if np.isfinite(a) and abs(a - m) > sigma * s:
                out.append(f"corner angle at P{k + 1} is {a:.1f} deg, more than "
                           f"{sigma:g} sigma from the batch mean {m:.1f} +- {s:.1f} deg")
        return out


def judge(
    corners_m: np.ndarray,
    density_pts_m2: float,
    params: GeometryParams = GeometryParams(),
    *,
    batch_stats: CornerAngleStats | None = None,
    reasons: list[str] | None = None,
) -> QCResult:
    """Run the checks on the corners and density; ``reasons`` are earlier failures."""
    out = list(reasons or [])
    corners_m = np.asarray(corners_m, dtype=np.float64)
    for k, row in enumerate(corners_m):
        if not np.isfinite(row).all():
            out.append(f"corner P{k + 1} not found")
    if not np.isfinite(density_pts_m2):
        out.append("surface density unknown (no coreset area)")
    elif density_pts_m2 < params.min_density_pts_m2:
        out.append(f"surface density {density_pts_m2:.0f} pts/m2 is below "
                   f"{params.min_density_pts_m2:.0f} pts/m2")
    angles = corner_angles(corners_m[:4])
    for k, a in enumerate(angles):
        if np.isfinite(a) and abs(a - 90.0) > params.max_corner_angle_dev_deg:
            out.append(f"corner angle at P{k + 1} is {a:.1f} deg, more than "
                       f"{params.max_corner_angle_dev_deg:g} deg from square")
    if np.isfinite(corners_m[:4, :2]).all() and not np.isfinite(angles).all():
        out.append("corners P1-P4 do not form a quadrilateral (coincident corners)")
    if batch_stats is not None:
        out += batch_stats.outlier_reasons(angles, params.corner_angle_sigma)
    par = edge_parallelism(corners_m[:4])
    if np.isfinite(par) and par > params.max_edge_parallel_deg:
        out.append(f"top and bottom edges differ by {par:.1f} deg "
                   f"(> {params.max_edge_parallel_deg:g} deg)")
    side = side_parallelism(corners_m[:4])
    if np.isfinite(side) and side > params.max_side_parallel_deg:
        out.append(f"side edges P4-P1 and P3-P2 differ by {side:.1f} deg "
                   f"(> {params.max_side_parallel_deg:g} deg)")
    return QCResult(passed=not out, reasons=out, density_pts_m2=float(density_pts_m2),
                    corner_angles_deg=angles, edge_parallelism_deg=par,
                    side_parallelism_deg=side, prior_reasons=list(reasons or []))


def rejudge(
    qc: QCResult,
    corners_m: np.ndarray,
    params: GeometryParams = GeometryParams(),
    *,
    extra_reasons: list[str] | None = None,
    batch_stats: CornerAngleStats | None = None,
) -> QCResult:
    """The corner checks run again on new corners (the density and the reasons from
    before the corner checks are kept; *extra_reasons* are added)."""
    out = judge(corners_m, qc.density_pts_m2, params, batch_stats=batch_stats,
                reasons=list(qc.prior_reasons) + list(extra_reasons or []))
    out.prior_reasons = list(qc.prior_reasons)  # judging again never stacks the extras
    return out
