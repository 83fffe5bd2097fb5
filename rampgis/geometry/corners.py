"""Corner points P1-P6 from the separators, the ramp hull and the flares.

P1..P4 are where the left / right separators cross the convex hull of the ramp
(center + flares) in plan view; P5 / P6 are the flare points farthest from their
separator. Ordering follows the paper and does not depend on the ramp's orientation:
separators are oriented with their normals along +u (left flare negative, right
flare positive), their normals rotated by +90 degrees give the ramp axis
``r = u_L + u_R`` (bottom -> top), and of the two crossings of a separator the one
farther along ``r`` is the top corner.

Corners are lifted to 3-D by the nearest point of the original cloud in plan view:
P1..P4 keep their computed ``x, y`` and take that point's ``z``; P5 / P6 are cloud
points already.

Examples
--------
>>> import numpy as np
>>> square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
>>> hull_crossings(square, Line2D(1.0, 0.0, -1.0)).tolist()   # along (b, -a) = (0, -1)
[[1.0, 1.0], [1.0, 0.0]]
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from rampgis.errors import GeometryError
from rampgis.geometry.edges import LEFT, RIGHT
from rampgis.geometry.lines import Line2D

__all__ = ["CORNER_NAMES", "convex_hull", "hull_crossings", "ramp_axis", "find_corners",
           "lift_corners"]

CORNER_NAMES = ("P1", "P2", "P3", "P4", "P5", "P6")


def convex_hull(xy: np.ndarray) -> np.ndarray:
    """Vertices ``(k, 2)`` of the convex hull, counter-clockwise.

    Raises
    ------
    GeometryError
        Fewer than 3 points or all collinear.
    """
    xy = np.asarray(xy, dtype=np.float64)[:, :2]
    if len(xy) < 3:
        raise GeometryError(f"a hull needs 3 points, got {len(xy)}")
    try:
        hull = ConvexHull(xy)
    except QhullError as exc:
        raise GeometryError("the ramp points are collinear; no outline") from exc
    return xy[hull.vertices]


def hull_crossings(polygon: np.ndarray, line: Line2D) -> np.ndarray:
    """The two points where ``line`` crosses a convex polygon, ordered along the line.

    Raises
    ------
    GeometryError
        If the line misses the polygon.
    """
    s = line.side(polygon)
    s_next = np.roll(s, -1)
    nxt = np.roll(polygon, -1, axis=0)
    cross = (s * s_next <= 0) & (s != s_next)
    if not cross.any():
        raise GeometryError("a separator does not cross the ramp outline")
    w = s[cross] / (s[cross] - s_next[cross])
    pts = polygon[cross] + w[:, None] * (nxt[cross] - polygon[cross])
    along = pts @ line.direction
    return pts[[int(np.argmin(along)), int(np.argmax(along))]]


def ramp_axis(separators: dict[str, Line2D]) -> np.ndarray:
    """Unit ramp axis ``r`` (bottom -> top): the separator normals rotated by +90 degrees.

    Raises
    ------
    GeometryError
        Without a flare separator, or when the two cancel.
    """
    ups = [np.array([-ln.b, ln.a]) for k, ln in separators.items() if k in ("left", "right")]
    if not ups:
        raise GeometryError("no flare separator; the ramp axis is unknown")
    v = np.sum(ups, axis=0)
    norm = float(np.linalg.norm(v))
    if norm < 1e-9:
        raise GeometryError("the flare separators point in opposite directions")
    return v / norm


def find_corners(
    xy: np.ndarray, comp: np.ndarray, separators: dict[str, Line2D]
) -> tuple[np.ndarray, list[str]]:
    """Plan-view corners ``(6, 2)`` (NaN rows where not found) and reasons.

    Parameters
    ----------
    xy : (n, 2)
        All points (plan view).
    comp : (n,) int
        Refined component index (0 center, 1 left, 2 right, -1 none).
    separators : dict
        ``"left"`` / ``"right"`` separators oriented as in :mod:`.edges`.
    """
    corners = np.full((6, 2), np.nan)
    reasons: list[str] = []
    try:
        hull = convex_hull(xy[comp >= 0])
        axis = ramp_axis(separators)
    except GeometryError as exc:
        return corners, [f"corners: {exc}"]
    slots = {"left": (0, 3, 4, LEFT), "right": (1, 2, 5, RIGHT)}
    for name, (top, bottom, outer, code) in slots.items():
        if name not in separators:
            reasons.append(f"corners {CORNER_NAMES[top]}, {CORNER_NAMES[bottom]}, "
                           f"{CORNER_NAMES[outer]}: no {name} separator")
            continue
        line = separators[name]
        try:
            p, q = hull_crossings(hull, line)
        except GeometryError as exc:
            reasons.append(f"{name} separator: {exc}")
            continue
        corners[top], corners[bottom] = (q, p) if (q - p) @ axis > 0 else (p, q)
        flare = np.flatnonzero(comp == code)
        if len(flare):
            corners[outer] = xy[flare[int(np.argmax(np.abs(line.side(xy[flare]))))]]
        else:
            reasons.append(f"corner {CORNER_NAMES[outer]}: the {name} flare has no points")
    return corners, reasons


def lift_corners(corners_xy: np.ndarray, xyz: np.ndarray, tree2d: cKDTree | None = None
                 ) -> np.ndarray:
    """3-D corners ``(6, 3)``: plan position kept, height of the nearest cloud point."""
    out = np.full((len(corners_xy), 3), np.nan)
    ok = np.isfinite(corners_xy).all(axis=1)
    if not ok.any():
        return out
    tree2d = cKDTree(xyz[:, :2]) if tree2d is None else tree2d
    _, nn = tree2d.query(corners_xy[ok])
    out[ok, :2] = corners_xy[ok]
    out[ok, 2] = xyz[nn, 2]
    return out
