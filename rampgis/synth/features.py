"""Ground features of a synthetic street besides curbs, driveways and ramps.

Each feature is a frozen dataclass in the *layout frame* of :mod:`rampgis.synth.street`
with the contract of :meth:`rampgis.synth.street.Driveway.override`:
``override(x, y, z, mat, p)`` changes the height and material arrays in place for the
points inside it, and ``bbox()`` gives a cheap layout-frame box ``(xmin, ymin, xmax,
ymax)`` outside which it changes nothing (the candidate test of
:meth:`rampgis.synth.surfaces.StreetScene.evaluate`). Local frames are those of the
driveways and ramps: ``u`` along the curb (counter-clockwise around the block), ``v``
into the block; road features use ``u`` along the road.

* :class:`Marking` - road paint (``Material.PAINT``, +2 mm): crosswalk bars, stop bars,
  bike-lane lines, each a set of :class:`PaintBar` rectangles painting only asphalt;
* :class:`Manhole` - a cast-iron disc in the road, a few mm proud or sunk;
* :class:`TreeGrate` - a square cast-iron grate over a soil pit, 3-6 cm below the walk;
* :class:`BusPad` - a concrete rectangle in the asphalt along the curb;
* :class:`RaisedCrosswalk` - the road raised 7-10 cm over its full width, with approach
  ramps and painted bars on top;
* :class:`CurbCut` - a :class:`~rampgis.synth.street.Driveway` without flares;
* :class:`AlleyEntrance` - a depressed curb: the whole sidewalk (and strip) lowered to
  2-4 cm above the flow line.

:func:`place_features` lays them out for a :class:`~rampgis.synth.styles.StreetStyle`,
clear of every ramp apron (grown by the blend band, so ramp truth stays exact), of the
driveways and of each other. The styles themselves live in :mod:`rampgis.synth.styles`
(re-exported here: :class:`StreetStyle`, :data:`STREET_STYLES`, :func:`street_style`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import shapely

from rampgis.synth.materials import Material
from rampgis.synth.street import Block, Driveway, StreetParams
from rampgis.synth.styles import STREET_STYLES, StreetStyle, street_style

__all__ = [
    "StreetStyle",
    "STREET_STYLES",
    "street_style",
    "PAINT_HEIGHT_M",
    "GroundFeature",
    "PaintBar",
    "Marking",
    "Manhole",
    "TreeGrate",
    "BusPad",
    "RaisedCrosswalk",
    "CurbCut",
    "AlleyEntrance",
    "driveway_polygon",
    "place_features",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Thickness of road paint above the surface it covers.
PAINT_HEIGHT_M = 0.002
_ROAD = np.array([Material.ASPHALT, Material.CONCRETE_GUTTER, Material.PAINT], np.uint8)
_WALK = np.array([Material.CONCRETE, Material.JOINT], np.uint8)

Box = tuple[float, float, float, float]


class GroundFeature(Protocol):
    """What :meth:`StreetScene.evaluate` needs of a feature."""

    def bbox(self) -> Box: ...

    def override(self, x: np.ndarray, y: np.ndarray, z: np.ndarray, mat: np.ndarray,
                 p: StreetParams) -> None: ...


def _local(x: np.ndarray, y: np.ndarray, origin: tuple[float, float],
           u: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates along *u* and to its left, from *origin*."""
    dx, dy = x - origin[0], y - origin[1]
    return dx * u[0] + dy * u[1], -dx * u[1] + dy * u[0]


def _corners(origin, u, s0: float, s1: float, t0: float, t1: float) -> np.ndarray:
    """(4, 2) corners of the local box ``[s0, s1] x [t0, t1]``."""
    o, u = np.asarray(origin, float), np.asarray(u, float)
    left = np.array([-u[1], u[0]])
    s = np.array([s0, s1, s1, s0])
    t = np.array([t0, t0, t1, t1])
    return o + s[:, None] * u + t[:, None] * left


def _bbox(pts: np.ndarray) -> Box:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


@dataclass(frozen=True)
class PaintBar:
    """A painted rectangle: centre, unit direction of its length, length and width."""

    centre_xy: tuple[float, float]
    u_dir: tuple[float, float]
    length_m: float
    width_m: float

    def corners(self) -> np.ndarray:
        a, b = self.length_m / 2, self.width_m / 2
        return _corners(self.centre_xy, self.u_dir, -a, a, -b, b)

    def mask(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        s, t = _local(x, y, self.centre_xy, self.u_dir)
        return (np.abs(s) <= self.length_m / 2) & (np.abs(t) <= self.width_m / 2)


def _paint(bars: tuple[PaintBar, ...], x, y, z, mat) -> None:
    m = np.zeros(x.shape, bool)
    for bar in bars:
        m |= bar.mask(x, y)
    m &= mat == Material.ASPHALT
    z[m] += PAINT_HEIGHT_M
    mat[m] = Material.PAINT


@dataclass(frozen=True)
class Marking:
    """Road paint: ``kind`` is ``"crosswalk"``, ``"stop_bar"`` or ``"bike_lane"``.

    Only asphalt takes paint (gutters, manholes and bus pads stay bare).
    """

    kind: str
    bars: tuple[PaintBar, ...]

    def bbox(self) -> Box:
        return _bbox(np.vstack([b.corners() for b in self.bars]))

    def override(self, x, y, z, mat, p: StreetParams) -> None:
        """Paint the asphalt points inside any bar (+2 mm, ``Material.PAINT``)."""
        _paint(self.bars, x, y, z, mat)


@dataclass(frozen=True)
class Manhole:
    """A cast-iron cover in the road, ``dz_m`` proud (+) or sunk (-) of the asphalt."""

    centre_xy: tuple[float, float]
    radius_m: float
    dz_m: float

    def bbox(self) -> Box:
        (cx, cy), r = self.centre_xy, self.radius_m
        return (cx - r, cy - r, cx + r, cy + r)

    def override(self, x, y, z, mat, p: StreetParams) -> None:
        m = np.hypot(x - self.centre_xy[0], y - self.centre_xy[1]) <= self.radius_m
        m &= np.isin(mat, (Material.ASPHALT, Material.PAINT))
        z[m] += self.dz_m
        mat[m] = Material.METAL


@dataclass(frozen=True)
class TreeGrate:
    """A square cast-iron tree grate ``depth_m`` below the sidewalk, with a soil opening.

    ``origin_xy`` is its centre, ``u_dir`` the curb direction.
    """

    origin_xy: tuple[float, float]
    u_dir: tuple[float, float]
    size_m: float
    depth_m: float
    opening_m: float = 0.3  # radius of the soil opening round the trunk

    def bbox(self) -> Box:
        h = self.size_m / 2
        return _bbox(_corners(self.origin_xy, self.u_dir, -h, h, -h, h))

    def override(self, x, y, z, mat, p: StreetParams) -> None:
        s, t = _local(x, y, self.origin_xy, self.u_dir)
        h = self.size_m / 2
        m = (np.abs(s) <= h) & (np.abs(t) <= h) & np.isin(mat, _WALK)
        z[m] -= self.depth_m
        soil = m & (np.hypot(s, t) <= self.opening_m)
        mat[m] = Material.METAL
        mat[soil] = Material.SOIL
        z[soil] -= 0.02


@dataclass(frozen=True)
class BusPad:
    """A concrete pad in the asphalt: ``length_m`` along the curb, ``width_m`` out.

    ``origin_xy`` is the middle of its curb-side edge (on the curb line), ``u_dir``
    the curb direction (the block on its left): the pad lies at ``v`` in
    ``[-width_m, 0]``. Flush with the road.
    """

    origin_xy: tuple[float, float]
    u_dir: tuple[float, float]
    length_m: float = 12.0
    width_m: float = 3.0

    def corners(self) -> np.ndarray:
        a = self.length_m / 2
        return _corners(self.origin_xy, self.u_dir, -a, a, -self.width_m, 0.0)

    def bbox(self) -> Box:
        return _bbox(self.corners())

    def override(self, x, y, z, mat, p: StreetParams) -> None:
        s, t = _local(x, y, self.origin_xy, self.u_dir)
        m = (np.abs(s) <= self.length_m / 2) & (t >= -self.width_m) & (t < 0.0)
        mat[m & (mat == Material.ASPHALT)] = Material.CONCRETE


@dataclass(frozen=True)
class RaisedCrosswalk:
    """A speed table: the road raised ``height_m`` across ``half_width_m`` either side
    of ``centre_xy`` (the street centreline), a flat top ``top_m`` long along the road
    (``u_dir``) and ``ramp_m`` approach ramps; painted ``bars`` on the top."""

    centre_xy: tuple[float, float]
    u_dir: tuple[float, float]
    half_width_m: float
    top_m: float
    ramp_m: float
    height_m: float
    bars: tuple[PaintBar, ...] = ()

    @property
    def length_m(self) -> float:
        return self.top_m + 2 * self.ramp_m

    def corners(self) -> np.ndarray:
        a, w = self.length_m / 2, self.half_width_m
        return _corners(self.centre_xy, self.u_dir, -a, a, -w, w)

    def bbox(self) -> Box:
        return _bbox(self.corners())

    def rise(self, s: np.ndarray) -> np.ndarray:
        """Height added at *s* along the road (0 outside, ``height_m`` on the top)."""
        a = self.length_m / 2
        return self.height_m * np.clip((a - np.abs(s)) / self.ramp_m, 0.0, 1.0)

    def override(self, x, y, z, mat, p: StreetParams) -> None:
        s, t = _local(x, y, self.centre_xy, self.u_dir)
        m = (np.abs(s) < self.length_m / 2) & (np.abs(t) <= self.half_width_m)
        m &= np.isin(mat, _ROAD)
        z[m] += self.rise(s[m])
        _paint(self.bars, x, y, z, mat)


@dataclass(frozen=True)
class CurbCut(Driveway):
    """A curb cut without flares (a hard negative: a ramp-like cut, no side flares)."""

    wing_m: float = 0.05

    def bbox(self) -> Box:
        return _bbox(driveway_polygon(self))


@dataclass(frozen=True)
class AlleyEntrance:
    """A depressed curb: the sidewalk lowered to ``lip_m`` above the flow line.

    Frame as a driveway (``origin_xy`` on the curb line, ``u_dir`` along it, ``v`` into
    the block); lowered over ``|u| <= width_m / 2`` and ``0 <= v < depth_m`` (the
    sidewalk and strip depth), blending back to the sidewalk over ``wing_m`` either
    side. The lowered part of a strip becomes asphalt (the alley throat).
    """

    origin_xy: tuple[float, float]
    u_dir: tuple[float, float]
    width_m: float
    depth_m: float
    lip_m: float = 0.03
    wing_m: float = 1.0

    def corners(self) -> np.ndarray:
        a = self.width_m / 2 + self.wing_m
        return _corners(self.origin_xy, self.u_dir, -a, a, 0.0, self.depth_m)

    def bbox(self) -> Box:
        return _bbox(self.corners())

    def override(self, x, y, z, mat, p: StreetParams) -> None:
        s, t = _local(x, y, self.origin_xy, self.u_dir)
        m = (np.abs(s) <= self.width_m / 2 + self.wing_m) & (t >= 0) & (t < self.depth_m)
        m &= mat != Material.WALL
        if not m.any():
            return
        low = p.plane(x[m], y[m]) - p.flow_offset_m() + self.lip_m
        beta = np.clip((np.abs(s[m]) - self.width_m / 2) / self.wing_m, 0.0, 1.0)
        z[m] = (1.0 - beta) * low + beta * z[m]
        mm = mat[m]
        core = beta < 1.0
        mm[core & (mm == Material.JOINT)] = Material.CONCRETE
        mm[core & np.isin(mm, (Material.SOIL, Material.GRASS))] = Material.ASPHALT
        mat[m] = mm


def driveway_polygon(dw: Driveway) -> np.ndarray:
    """(4, 2) corners of the part of the sidewalk a driveway (or curb cut) changes."""
    a = dw.width_m / 2 + dw.wing_m
    return _corners(dw.origin_xy, dw.u_dir, -a, a, 0.0, dw.depth_m)


# -------------------------------------------------------------------- placement

#: Clearance of a feature from a ramp apron beyond the blend band.
_RAMP_CLEAR_M = 0.3
#: Positions tried for a feature before it is dropped.
_TRIES = 6


class _Space:
    """Where features may go: outside the ramp aprons and the features placed so far."""

    def __init__(self, aprons: list[shapely.Polygon], blend_m: float, centre, reach):
        self.keep_out = shapely.union_all(aprons) if aprons else None
        self.clear = blend_m + _RAMP_CLEAR_M
        self.taken: list[shapely.Polygon] = []
        self.centre, self.reach = np.asarray(centre, float), float(reach)

    def free(self, pts: np.ndarray, gap: float = 0.3) -> bool:
        if np.hypot(*(pts.mean(axis=0) - self.centre)) > self.reach:
            return False
        poly = shapely.Polygon(pts)
        if self.keep_out is not None and shapely.distance(self.keep_out, poly) < self.clear:
            return False
        return not any(shapely.distance(o, poly) < gap for o in self.taken)

    def take(self, pts: np.ndarray) -> None:
        self.taken.append(shapely.Polygon(pts))

    def clip_bar(self, a: np.ndarray, b: np.ndarray, width: float,
                 avoid: list[shapely.Polygon]) -> list[PaintBar]:
        """The bars left of the segment *a*-*b* outside the aprons and *avoid*."""
        line = shapely.LineString([a, b])
        blocks = list(avoid)
        if self.keep_out is not None:
            blocks.append(self.keep_out.buffer(self.clear + width / 2))
        if blocks:
            line = shapely.difference(line, shapely.union_all(blocks))
        out = []
        for part in getattr(line, "geoms", [line]):
            if part.is_empty or part.length < 0.3:
                continue
            c = np.asarray(part.coords)
            p0, p1 = c[0], c[-1]
            u = (p1 - p0) / np.hypot(*(p1 - p0))
            mid = (p0 + p1) / 2
            out.append(PaintBar((float(mid[0]), float(mid[1])), (float(u[0]), float(u[1])),
                                float(part.length), float(width)))
        return out


def _count(rng: np.random.Generator, lo_hi: tuple[int, int]) -> int:
    lo, hi = lo_hi
    return int(rng.integers(lo, hi + 1)) if hi > 0 else 0


def _straight_edges(block: Block, min_len: float = 12.0):
    """(start, unit u, outward normal, length) of the long straight curb edges."""
    a, d, n = block.edges()
    b = np.roll(block.polygon, -1, axis=0)
    for k in range(len(a)):
        length = float(np.hypot(*(b[k] - a[k])))
        if length >= min_len and min(abs(d[k, 0]), abs(d[k, 1])) < 1e-9:
            yield a[k], d[k], n[k], length


def _tup(v: np.ndarray) -> tuple[float, float]:
    return (float(v[0]), float(v[1]))


def _cross_bars(c: np.ndarray, e: np.ndarray, a0: float, a1: float, half: float,
                bar_w: float, gap: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Segments of bars along *e* from ``a0`` to ``a1``, spaced across ``[-half, half]``."""
    r = np.array([-e[1], e[0]])
    n = max(int((2 * half + gap) // (bar_w + gap)), 1)
    span = n * bar_w + (n - 1) * gap
    qs = -span / 2 + bar_w / 2 + np.arange(n) * (bar_w + gap)
    return [(c + e * a0 + r * q, c + e * a1 + r * q) for q in qs]


def _place_table(space: _Space, c: np.ndarray, i: int, j: int, e: np.ndarray, xs, ys,
                 p: StreetParams, dims: tuple, solid: list, tables: list) -> bool:
    """Put a raised crosswalk on leg *e* of crossing *c* at the first clear spot."""
    top, ramp, height, bar_w, gap = dims
    hw, gw = p.road_half_width_m, p.gutter_width_m
    length = top + 2 * ramp
    axis = 0 if e[0] else 1
    nxt = (xs, ys)[axis]
    k = (i, j)[axis] + int(np.sign(e[0] + e[1]))
    if not 0 <= k < len(nxt):
        return False
    room = abs(nxt[k] - c[axis]) - hw - 3.0
    start = hw + 1.0 + length / 2
    for along in np.arange(start, start + 25.0, 0.5):
        if along + length / 2 > room:
            break
        mid = c + e * along
        pts = RaisedCrosswalk(_tup(mid), _tup(e), hw, top, ramp, height).corners()
        if not space.free(pts):
            continue
        segs = _cross_bars(mid, e, -top / 2 + 0.2, top / 2 - 0.2, hw - gw - 0.2, bar_w, gap)
        bars = tuple(PaintBar(_tup((a + b) / 2), _tup(e), top - 0.4, bar_w) for a, b in segs)
        solid.append(RaisedCrosswalk(_tup(mid), _tup(e), hw, top, ramp, height, bars))
        space.take(pts)
        tables.append(shapely.Polygon(pts))
        return True
    return False


def place_features(
    rng: np.random.Generator,
    style: StreetStyle,
    p: StreetParams,
    blocks: list[Block],
    xs: np.ndarray,
    ys: np.ndarray,
    aprons: list[shapely.Polygon],
    driveways: list[Driveway],
    *,
    centre: np.ndarray,
    reach: float,
    blend_m: float,
) -> list[GroundFeature]:
    """The ground features of a street world of *style* (layout frame).

    Parameters
    ----------
    rng
        The features' own generator (the layout's stream is left untouched).
    style, p, blocks, xs, ys
        The style, street cross-section, blocks and street centreline positions.
    aprons
        The ramp aprons (layout frame); features keep ``blend_m + 0.3`` m from them.
    driveways
        The driveways already placed; features keep clear of them.
    centre, reach
        Features lie within *reach* of *centre*.
    blend_m
        The ramps' blend band.

    Returns
    -------
    list
        In the order :meth:`StreetScene.evaluate` applies them (paint last).
    """
    if not style.has_features:
        return []
    space = _Space(aprons, blend_m, centre, reach)
    for dw in driveways:
        space.take(driveway_polygon(dw))
    hw, gw = p.road_half_width_m, p.gutter_width_m
    solid: list = []
    marks: list[Marking] = []
    tables: list[shapely.Polygon] = []
    axes = [np.array(e, float) for e in ((1, 0), (0, 1), (-1, 0), (0, -1))]
    crossings = [(np.array([x, y]), i, j) for i, x in enumerate(xs) for j, y in enumerate(ys)]

    # raised crosswalks, first: they need a clear stretch of road over its full width
    for c, i, j in crossings:
        if not rng.random() < style.raised_crosswalk_rate:
            continue
        top, ramp = float(rng.uniform(3.0, 4.0)), float(rng.uniform(1.5, 2.0))
        height = float(rng.uniform(0.07, 0.10))
        bar_w, gap = float(rng.uniform(0.3, 0.6)), float(rng.uniform(0.3, 0.6))
        for e in (axes[q] for q in rng.permutation(4)):
            if _place_table(space, c, i, j, e, xs, ys, p, (top, ramp, height, bar_w, gap),
                            solid, tables):
                break

    for block in blocks:
        edges = list(_straight_edges(block))
        if not edges:
            continue
        sw = block.sidewalk_width_m
        for a, u, n, length in edges:
            left = -n
            # tree grates in the sidewalk where there is no strip
            for _ in range(_count(rng, style.tree_grates_per_edge)):
                size = float(rng.uniform(1.2, 1.5))
                depth = float(rng.uniform(0.03, 0.06))
                if block.strip_width_m > 0 or sw < size + 0.45 + 1.2:
                    continue
                for _try in range(_TRIES):
                    pos = float(rng.uniform(3.0, max(length - 3.0, 3.0)))
                    ctr = a + u * pos + left * (0.45 + size / 2)
                    pts = _corners(ctr, u, -size / 2, size / 2, -size / 2, size / 2)
                    if space.free(pts):
                        solid.append(TreeGrate(_tup(ctr), _tup(u), size, depth))
                        space.take(pts)
                        break
            # flareless curb cuts
            for _ in range(_count(rng, style.curb_cuts_per_edge)):
                width, depth = float(rng.uniform(1.0, 2.5)), float(rng.uniform(0.6, 1.0))
                for _try in range(_TRIES):
                    pos = float(rng.uniform(4.0, max(length - 4.0, 4.0)))
                    cut = CurbCut(origin_xy=_tup(a + u * pos), u_dir=_tup(u), width_m=width,
                                  depth_m=min(depth, sw - 0.1))
                    pts = driveway_polygon(cut)
                    if space.free(pts, gap=1.0):
                        solid.append(cut)
                        space.take(pts)
                        break
            # bike-lane line ~1.5 m out from the curb
            if rng.random() < style.bike_lane_rate:
                off = float(rng.uniform(1.4, 1.8))
                if off + 0.5 < hw:
                    bars = space.clip_bar(a + u * 3.0 + n * off, a + u * (length - 3.0) + n * off,
                                          0.15, tables)
                    if bars:
                        marks.append(Marking("bike_lane", tuple(bars)))
        # per block: manholes, bus pads, alley entrances
        for _ in range(_count(rng, style.manholes_per_block)):
            r = float(rng.uniform(0.3, 0.45))
            dz = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.003, 0.008))
            lo, hi = gw + r + 0.4, hw - r - 0.3
            for _try in range(_TRIES if hi > lo else 0):
                a, u, n, length = edges[int(rng.integers(len(edges)))]
                pos = float(rng.uniform(2.0, max(length - 2.0, 2.0)))
                ctr = a + u * pos + n * float(rng.uniform(lo, hi))
                pts = _corners(ctr, u, -r, r, -r, r)
                if space.free(pts):
                    solid.append(Manhole(_tup(ctr), r, dz))
                    space.take(pts)
                    break
        for _ in range(_count(rng, style.bus_pads_per_block)):
            for _try in range(_TRIES if 3.0 + 0.5 < hw else 0):
                a, u, n, length = edges[int(rng.integers(len(edges)))]
                pos = float(rng.uniform(7.0, max(length - 7.0, 7.0)))
                pad = BusPad(_tup(a + u * pos), _tup(u), 12.0, 3.0)
                if length >= 14.0 and space.free(pad.corners()):
                    solid.append(pad)
                    space.take(pad.corners())
                    break
        for _ in range(_count(rng, style.alleys_per_block)):
            width, wing = float(rng.uniform(5.0, 8.0)), float(rng.uniform(0.8, 1.5))
            lip = float(rng.uniform(0.02, 0.04))
            half = width / 2 + wing
            for _try in range(_TRIES):
                a, u, n, length = edges[int(rng.integers(len(edges)))]
                pos = float(rng.uniform(2.0 + half, max(length - 2.0 - half, 2.0 + half)))
                al = AlleyEntrance(_tup(a + u * pos), _tup(u), width,
                                   sw + block.strip_width_m, lip, wing)
                pts = al.corners()
                if pos + half <= length - 2.0 and space.free(pts, gap=1.0):
                    solid.append(al)
                    space.take(pts)
                    break

    # crosswalk stripes and stop bars on the legs of the intersections
    for c, _, _ in crossings:
        if np.hypot(*(c - space.centre)) > space.reach:
            continue
        for e in axes:
            r = np.array([-e[1], e[0]])
            back = float(rng.uniform(0.5, 1.5))
            width = float(rng.uniform(2.5, 3.5))
            bar_w, gap = float(rng.uniform(0.3, 0.6)), float(rng.uniform(0.3, 0.6))
            a0 = hw + back
            if rng.random() < style.crosswalk_rate:
                bars = []
                for s0, s1 in _cross_bars(c, e, a0, a0 + width, hw - gw - 0.1, bar_w, gap):
                    bars += space.clip_bar(s0, s1, bar_w, tables)
                if bars:
                    marks.append(Marking("crosswalk", tuple(bars)))
                a0 += width + 1.2
            sb_w = float(rng.uniform(0.3, 0.6))
            if rng.random() < style.stop_bar_rate:
                # across the approach lane (right-hand traffic comes in along -e)
                bars = space.clip_bar(c + e * (a0 + sb_w / 2) + r * 0.15,
                                      c + e * (a0 + sb_w / 2) + r * (hw - gw - 0.1), sb_w,
                                      tables)
                if bars:
                    marks.append(Marking("stop_bar", tuple(bars)))
    log.debug("%d ground features, %d markings (%s)", len(solid), len(marks), style.name)
    return solid + marks
