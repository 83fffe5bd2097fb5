"""Corners P1-P6 from edges between planes (``GeometryParams.corner_method="planes"``).

An improvement over the paper's corners (:mod:`rampgis.geometry.corners`, separators by
SBLF, P1-P4 where they cross the convex hull of the reassigned components). The hull
follows the reassignment, and the reassignment follows the plane distance ``t``: a
landing 2-5 % flatter than the ramp stays within ``t`` = 0.05 ft of the ramp's plane for
30-75 cm beyond the true top edge, so the hull (and P1, P2) move up the landing; at
the bottom the gutter does the same. Here every edge is the geometric boundary
between two planar surfaces (:func:`rampgis.geometry.planar.fit_edge`):

* left / right edges: the center plane against each flare plane, started from the
  intersection of the component coreset planes;
* top edge: the center plane against the landing (started from the landing's labelled
  points, code 124, or else from the points above the ramp off its plane);
* bottom edge: the center plane against the gutter (code 125, or the points below);
* P1..P4: intersections of these four lines;
* P5 / P6: the bottom edge line (the curb line) crossed by the flare's outer edge,
  the intersection of the flare plane with the sidewalk plane beside it.

Labels are used only to start: the coreset planes (interior points, the paper's
premise) and the rough position of the landing and gutter. Where an edge cannot be
found the paper's line is used instead and a reason says so (the ramp fails QC).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from rampgis.errors import GeometryError
from rampgis.geometry.corners import ramp_axis
from rampgis.geometry.edges import CENTER, LEFT, RIGHT, subsample
from rampgis.geometry.lines import Line2D
from rampgis.geometry.planar import EdgeFit, edge_between, intersection_line
from rampgis.geometry.planes import Plane, fit_plane_robust
from rampgis.geometry.sblf import separator_line
from rampgis.ramp import Component

__all__ = ["PlaneOutline", "plane_outline"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_SIDE_NAMES = {LEFT: "left", RIGHT: "right"}


@dataclass
class PlaneOutline:
    """Output of :func:`plane_outline`.

    Attributes
    ----------
    separators : dict[str, Line2D]
        ``"left"``, ``"right"``, ``"bottom"``, ``"top"`` with the orientation of
        :mod:`rampgis.geometry.edges`.
    corners_xy : (6, 2)
        P1..P6 in plan view (NaN rows where not found).
    edges : dict[str, EdgeFit]
        The edge fits (``"left"``, ``"right"``, ``"bottom"``, ``"top"``,
        ``"left_outer"``, ``"right_outer"``).
    reasons : list of str
        Edges that could not be found (their fallbacks are in ``separators``).
    """

    separators: dict[str, Line2D]
    corners_xy: np.ndarray
    edges: dict[str, EdgeFit] = field(default_factory=dict)
    reasons: list[str] = field(default_factory=list)


def _side_init(xy, comp, planes, code, max_points, random_state) -> Line2D:
    """Center/flare boundary from the coreset planes, else the SBLF separator."""
    flare_c = xy[comp == code].mean(axis=0)
    try:
        line = intersection_line(planes[CENTER], planes[code])
    except GeometryError:
        c = subsample(np.flatnonzero(comp == CENTER), max_points, random_state)
        f = subsample(np.flatnonzero(comp == code), max_points, random_state)
        a, b = (f, c) if code == LEFT else (c, f)
        line = separator_line(xy[a], xy[b], max_candidates=200, random_state=random_state)
    s = line.side(flare_c)
    if (code == LEFT and s > 0) or (code == RIGHT and s < 0):
        line = line.flipped()
    return line


def _between(line: Line2D, first: Line2D, second: Line2D, inset: float) -> tuple[float, float]:
    """Segment of ``line`` between two crossing lines, ``inset`` in from each (coordinates
    along ``line.direction``)."""
    d = line.direction
    a = float(line.intersect(first) @ d)
    b = float(line.intersect(second) @ d)
    lo, hi = min(a, b) + inset, max(a, b) - inset
    if hi <= lo:
        raise GeometryError("the edges leave no room between the corners")
    return lo, hi


def _fit_or(xyz: np.ndarray, idx: np.ndarray, fallback: Plane | None, min_points: int
            ) -> Plane | None:
    if len(idx) >= min_points:
        try:
            return fit_plane_robust(xyz[idx])
        except GeometryError:
            return fallback
    return fallback


#: neighbours of each edge (all edges are oriented with the center ramp positive)
_NEIGHBOURS = {"left": ("bottom", "top"), "right": ("bottom", "top"),
               "bottom": ("left", "right"), "top": ("left", "right")}
#: largest turn of an edge in the first / each later round (the start is within a few
#: degrees: sides from the coreset planes, top and bottom square to them)
_FIRST_TURN_DEG, _TURN_DEG = 6.0, 2.0
#: the flares meet the ramp (their intersection is the edge); a landing or gutter may not
_PREFER = {"left": "auto", "right": "auto", "bottom": "break", "top": "break"}


def _curb_line(xyz, labels, planes, center, lines, gutter, band_m, guard_m, min_points
               ) -> tuple[Line2D, EdgeFit]:
    """The bottom edge refitted along the whole curb line, flare tip to flare tip.

    Along the flares the ramp stands a curb's height above the gutter, so the break
    line is far better defined there than across the center ramp alone; the curb line
    is straight, so its direction (and P5, P6 far along it) follows from the flares.
    """
    xy = xyz[:, :2]
    bottom = lines["bottom"]
    d = bottom.direction
    along = xy @ d
    ext = []
    for code in (Component.LEFT_FLARE, Component.RIGHT_FLARE):
        a = along[labels == code]
        if len(a) < min_points:
            raise GeometryError("a flare has too few labelled points")
        ext.append(np.quantile(a, [0.02, 0.98]))
    lo, hi = float(min(e[0] for e in ext)), float(max(e[1] for e in ext))
    s = bottom.side(xy)
    pick = np.flatnonzero((s < -guard_m) & (s > -guard_m - band_m) & (along >= lo)
                          & (along <= hi))
    gutter = _fit_or(xyz, pick, gutter, min_points)
    fit = edge_between(xyz, bottom, (lo, hi), [center, planes[LEFT], planes[RIGHT]], gutter,
                       band_m=band_m, prefer="break", max_turn_deg=5.0)
    return fit.line, fit


def _outer_corner(xyz, labels, planes, lines, corners, code, cfg) -> tuple[np.ndarray, EdgeFit]:
    """P5 (left) or P6 (right): the flare's outer edge crossed with the bottom line."""
    xy = xyz[:, :2]
    name = _SIDE_NAMES[code]
    sep, bottom = lines[name], lines["bottom"]
    top_corner = corners[0] if code == LEFT else corners[1]
    flare = np.flatnonzero(labels == (Component.LEFT_FLARE if code == LEFT
                                      else Component.RIGHT_FLARE))
    if len(flare) < cfg["min_points"]:
        raise GeometryError(f"{len(flare)} labelled points")
    dist = np.abs(sep.side(xy[flare]))
    far = xy[flare[int(np.argmin(np.abs(dist - np.quantile(dist, 0.995))))]]
    line = Line2D.through(top_corner, far)
    flare_mean = xy[flare].mean(axis=0)
    # the curb face and the gutter are below the bottom line: keep them out
    above = np.flatnonzero(bottom.side(xy) > cfg["curb_clearance_m"])
    pts = xyz[above]
    g, band = cfg["guard_m"], cfg["band_m"]
    walk = None
    fit = None
    for _ in range(2):
        # the segment is re-expressed along each refitted line: positions along a turned
        # direction shift by (distance from the origin) x sin(turn)
        if line.side(flare_mean) < 0:
            line = line.flipped()
        d = line.direction
        x0 = float(line.intersect(bottom) @ d)
        x1 = float(top_corner @ d)
        seg = (min(x0, 0.5 * (x0 + x1)), max(x0, 0.5 * (x0 + x1)))
        s = line.side(pts[:, :2])
        along = pts[:, :2] @ d
        in_seg = (along >= seg[0]) & (along <= seg[1])
        walk = _fit_or(pts, np.flatnonzero(in_seg & (s < -g) & (s > -g - band)), walk,
                       cfg["min_points"])
        if walk is None:
            raise GeometryError("too few points beside the flare")
        fit = edge_between(pts, line, seg, planes[code], walk, band_m=band,
                           prefer="intersection")
        line = fit.line
    return line.intersect(bottom), fit


def plane_outline(
    xyz: np.ndarray,
    labels: np.ndarray,
    comp: np.ndarray,
    planes: dict[int, Plane],
    *,
    band_m: float = 0.25,
    guard_m: float = 0.05,
    inset_m: float = 0.08,
    curb_clearance_m: float = 0.03,
    iterations: int = 3,
    max_cost_gap: float = 30.0,
    min_points: int = 20,
    max_points: int = 800,
    random_state: int = 0,
) -> PlaneOutline:
    """Edges and corners of the ramp from the boundaries between its planes.

    Parameters
    ----------
    xyz : (n, 3)
        All points of the crop (metres).
    labels : (n,)
        Input LAS codes (120-125; used to start the edges).
    comp : (n,)
        Component index per point (0 center, 1 left, 2 right, -1 none), for the
        starting separators and the flare sides.
    planes : dict
        Component index -> plane of its coreset (center and both flares needed).
    band_m : float
        Half-width of the band of points around an edge.
    guard_m : float
        Points nearer than this to an edge are left out of the plane fits.
    inset_m : float
        Each edge is fitted this far in from the corners (where a third surface begins).
    curb_clearance_m : float
        Points less than this above the bottom line are not used for the flares'
        outer edges (the curb face).
    iterations : int
        Rounds of (planes near the edges, edges).
    max_cost_gap : float
        Intersection-versus-break-line test of :func:`~rampgis.geometry.planar.edge_between`.
    min_points : int
        Fewest points for a plane fit near an edge.
    max_points, random_state : int
        Subsampling of the SBLF fallback separators.

    Returns
    -------
    PlaneOutline
        Never raises for bad geometry.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    labels = np.asarray(labels)
    xy = xyz[:, :2]
    corners = np.full((6, 2), np.nan)
    out = PlaneOutline(separators={}, corners_xy=corners)
    if CENTER not in planes:
        out.reasons.append("plane corners: no center ramp plane")
        return out
    for code in (LEFT, RIGHT):
        if code not in planes or (comp == code).sum() < 2:
            out.reasons.append(f"plane corners: no {_SIDE_NAMES[code]} flare plane")
            continue
        try:
            out.separators[_SIDE_NAMES[code]] = _side_init(xy, comp, planes, code,
                                                           max_points, random_state)
        except GeometryError as exc:
            out.reasons.append(f"{_SIDE_NAMES[code]} edge: {exc}")
    if len(out.separators) < 2:
        return out
    try:
        v_hat = ramp_axis(out.separators)
    except GeometryError as exc:
        out.reasons.append(f"plane corners: {exc}")
        return out
    # every edge oriented with the center ramp on its positive side
    t_c = xy[np.isin(labels, (Component.CENTER, Component.WARNING))] @ v_hat
    t0, t1 = float(np.quantile(t_c, 0.01)), float(np.quantile(t_c, 0.99))
    lines = {"left": out.separators["left"], "right": out.separators["right"].flipped(),
             "bottom": Line2D(v_hat[0], v_hat[1], -t0),
             "top": Line2D(-v_hat[0], -v_hat[1], t1)}
    outer: dict[str, Plane | None] = {"left": planes[LEFT], "right": planes[RIGHT],
                                      "bottom": None, "top": None}
    for name, code in (("bottom", Component.GUTTER), ("top", Component.LANDING)):
        ln = lines[name]
        s = ln.side(xy)
        region = np.flatnonzero((s < 0) & (s > -2.0 * band_m)
                                & (lines["left"].side(xy) > 0) & (lines["right"].side(xy) > 0))
        outer[name] = _fit_or(xyz, region[labels[region] == code], None, min_points)
        if outer[name] is None:
            off = np.abs(planes[CENTER].distance(xyz[region])) > 3 * max(
                planes[CENTER].rms_m, 0.002)
            outer[name] = _fit_or(xyz, region[off], None, min_points)
        if outer[name] is None:
            out.reasons.append(f"{name} edge: too few points beyond the center ramp")
            return out
    center = planes[CENTER]
    for it in range(iterations):
        band = 2.0 * band_m if it == 0 else band_m
        if it > 0:
            sides = np.stack([ln.side(xy) for ln in lines.values()])
            inner = sides.min(axis=0)
            center = _fit_or(xyz, np.flatnonzero((inner > guard_m) & (inner < guard_m + band_m)),
                             center, min_points)
        for name, ln in list(lines.items()):
            try:
                seg = _between(ln, *(lines[k] for k in _NEIGHBOURS[name]), inset_m)
                if it > 0 and name in ("bottom", "top"):
                    along = xy @ ln.direction
                    s = ln.side(xy)
                    pick = np.flatnonzero((s < -guard_m) & (s > -guard_m - band_m)
                                          & (along >= seg[0]) & (along <= seg[1]))
                    outer[name] = _fit_or(xyz, pick, outer[name], min_points)
                fit = edge_between(xyz, ln, seg, center, outer[name], band_m=band,
                                   max_cost_gap=max_cost_gap, prefer=_PREFER[name],
                                   max_turn_deg=_FIRST_TURN_DEG if it == 0 else _TURN_DEG)
            except GeometryError as exc:
                out.reasons.append(f"{name} edge: {exc}")
                return out
            lines[name] = fit.line
            out.edges[name] = fit
    try:
        lines["bottom"], out.edges["curb"] = _curb_line(xyz, labels, planes, center, lines,
                                                        outer["bottom"], band_m, guard_m,
                                                        min_points)
    except GeometryError as exc:
        log.debug("curb line not refined: %s", exc)
    seps = {"left": lines["left"], "right": lines["right"].flipped(),
            "bottom": lines["bottom"], "top": lines["top"].flipped()}
    out.separators = seps
    try:
        corners[0] = seps["left"].intersect(seps["top"])
        corners[1] = seps["right"].intersect(seps["top"])
        corners[2] = seps["right"].intersect(seps["bottom"])
        corners[3] = seps["left"].intersect(seps["bottom"])
    except GeometryError as exc:
        out.reasons.append(f"plane corners: {exc}")
        return out
    cfg = {"band_m": band_m, "guard_m": guard_m, "curb_clearance_m": curb_clearance_m,
           "min_points": min_points}
    for code, slot in ((LEFT, 4), (RIGHT, 5)):
        name = _SIDE_NAMES[code]
        try:
            corners[slot], out.edges[f"{name}_outer"] = _outer_corner(
                xyz, labels, planes, seps, corners, code, cfg)
        except GeometryError as exc:
            out.reasons.append(f"{name} flare outer edge: {exc}")
    return out
