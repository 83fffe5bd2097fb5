"""Synthetic street scenes: a few intersections with curb ramps, as analytic surfaces.

:func:`build_street_scene` lays out a grid of crowned streets (possibly rotated), city
blocks with chamfered curb returns, gutters, 6-in curbs, sloped sidewalks, planter or
lawn strips, buildings, driveways, and curb ramps at the corners near the centre: two
perpendicular ramps on the straight curbs of a corner, or one diagonal ramp on a long
curb return. Each ramp is a :class:`~rampgis.synth.design.RampDesign` whose gutter,
road and sidewalk slopes are those of the street where it sits; inside its *apron*
(outline, landing, gutter and road lines grown by 0.5 m) the ramp's own analytic
surfaces (:class:`~rampgis.synth.ramp_model.RampModel`) hold exactly, blended into
the street over a 0.6 m band. Its truth is therefore exactly
:func:`rampgis.synth.truth.ramp_truth` of its design. Two joints a built ramp has and
the ramp model leaves out are grooved in as well (the same 12 mm x 8 mm section as the
model's joints): the seam between the gutter pan and the ramp along its bottom edge, and
the frame around the warning surface. The truth uses the designed surfaces, without
any joint.

Building walls are the vertical faces of the building footprints (:attr:`StreetScene.buildings`,
analytic prisms): :meth:`StreetScene.evaluate` gives the roofs by default (a surface
model) and the bare ground at the wall base with ``buildings=False`` (what a scanner
that traces the walls as prisms needs).

The scene for a rotation ``r`` is the scene for rotation 0 rotated by ``r`` about the
bounds' centre: the same ramps (ids, designs moved rigidly), the same truth values.

>>> scene = build_street_scene(3, rotation_deg=0.0)
>>> len(scene.ramps) > 0, scene.bounds_m
(True, (0.0, 0.0, 60.0, 60.0))
>>> z = scene.height_m(np.array([[30.0, 30.0]]))
>>> z.shape
(1,)
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from rampgis.errors import InputDataError
from rampgis.synth.design import RampDesign, sample_design
from rampgis.synth.features import GroundFeature, place_features
from rampgis.synth.materials import MATERIAL_REFLECTANCE, Material
from rampgis.synth.obstacles import Building
from rampgis.synth.ramp_model import JOINT_DEPTH_M, JOINT_WIDTH_M, RampModel, Region
from rampgis.synth.street import Block, Driveway, StreetParams, block_polygon
from rampgis.synth.styles import StreetStyle, street_style
from rampgis.synth.truth import ROAD_LINE_M

__all__ = [
    "Material",
    "MATERIAL_REFLECTANCE",
    "APRON_MARGIN_M",
    "BLEND_BAND_M",
    "StreetScene",
    "build_street_scene",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Growth of a ramp's apron (where its own surfaces hold exactly) around its parts.
APRON_MARGIN_M = 0.5
#: Width of the band over which a ramp's apron blends into the street.
BLEND_BAND_M = 0.6


def _apron_bbox(model: RampModel) -> tuple[float, float, float, float]:
    """Scene-frame box of a ramp's apron grown by the blend band."""
    smin, tmin, smax, tmax = _apron(model)
    b = BLEND_BAND_M
    xy = model.to_xy(np.array([smin - b, smax + b, smax + b, smin - b]),
                     np.array([tmin - b, tmin - b, tmax + b, tmax + b]))
    return (float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()),
            float(xy[:, 1].max()))


def _rot(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s], [s, c]])


def _apron(model: RampModel) -> tuple[float, float, float, float]:
    """Local ``(smin, tmin, smax, tmax)`` where the ramp's surfaces hold exactly."""
    smin, _, smax, _ = model.local_extent(APRON_MARGIN_M)
    d = model.design
    return (smin, -d.gutter_width_m - ROAD_LINE_M - 0.3, smax, model.break_t_m + 1.0)


@dataclass(frozen=True, eq=False)
class StreetScene:
    """A synthetic street scene in a local frame (x east, y north, metres).

    Attributes
    ----------
    seed : int
    rotation_deg : float
        Rotation of the layout about the bounds' centre, counter-clockwise.
    bounds_m : (xmin, ymin, xmax, ymax)
    tiles : list of (xmin, ymin, xmax, ymax)
        ``n_tiles`` square cells covering the bounds.
    ramps : list[RampDesign]
        The curb ramps, in the scene frame.
    trajectories : list of (k, 2) arrays
        Street centrelines inside the bounds (a scanner drives them).
    curb_lines : list of (k, 2) arrays
        Street-side edges of the curbs (curb-line polylines) inside the bounds.
    params : StreetParams
        The street cross-section, in the layout frame.
    buildings : list[Building]
        The building prisms (walls), in the scene frame.
    style : str
        Name of the :class:`~rampgis.synth.styles.StreetStyle` it was built with.
    """

    seed: int
    rotation_deg: float
    bounds_m: tuple[float, float, float, float]
    tiles: list[tuple[float, float, float, float]]
    ramps: list[RampDesign]
    trajectories: list[np.ndarray]
    curb_lines: list[np.ndarray]
    params: StreetParams
    buildings: list[Building] = field(repr=False)
    _xs: np.ndarray = field(repr=False)
    _ys: np.ndarray = field(repr=False)
    _blocks: list[Block] = field(repr=False)
    _driveways: list[Driveway] = field(repr=False)
    _models: list[RampModel] = field(repr=False)
    style: str = "suburban"
    _features: list[GroundFeature] = field(default_factory=list, repr=False)

    @property
    def centre_xy(self) -> tuple[float, float]:
        xmin, ymin, xmax, ymax = self.bounds_m
        return ((xmin + xmax) / 2, (ymin + ymax) / 2)

    def to_layout(self, xy: np.ndarray) -> np.ndarray:
        """Scene xy (n, 2) to the unrotated layout frame."""
        xy = np.asarray(xy, dtype=np.float64)
        if self.rotation_deg == 0.0:
            return xy
        (cx, cy), r = self.centre_xy, math.radians(self.rotation_deg)
        cos, sin = math.cos(r), math.sin(r)
        dx, dy = xy[:, 0] - cx, xy[:, 1] - cy
        return np.column_stack([cx + cos * dx + sin * dy, cy - sin * dx + cos * dy])

    def evaluate(
        self, xy: np.ndarray, *, buildings: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Height (m), material (uint8) and label (uint8) at scene xy (n, 2).

        ``buildings=False`` gives the ground under the buildings (at their wall base)
        instead of their roofs.
        """
        xy = np.asarray(xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise InputDataError(f"xy must be an (n, 2) array, got shape {xy.shape}")
        lay = self.to_layout(xy)
        x, y = lay[:, 0], lay[:, 1]
        n = len(xy)
        z = np.empty(n)
        mat = np.empty(n, dtype=np.uint8)
        lab = np.empty(n, dtype=np.uint8)
        ix = np.clip(np.searchsorted(self._xs, x) - 1, 0, len(self._xs) - 2)
        iy = np.clip(np.searchsorted(self._ys, y) - 1, 0, len(self._ys) - 2)
        cell = ix * (len(self._ys) - 1) + iy
        by_cell = self._features_by_cell()
        for cid in np.flatnonzero(np.bincount(cell)):
            sel = np.flatnonzero(cell == cid)
            xc, yc = x[sel], y[sel]
            zc, mc, lc = self._blocks[int(cid)].evaluate(xc, yc, self.params,
                                                         buildings=buildings)
            for (bx0, by0, bx1, by1), feat in by_cell.get(int(cid), ()):
                m = np.flatnonzero((xc >= bx0) & (xc <= bx1) & (yc >= by0) & (yc <= by1))
                if m.size:
                    zz, mm = zc[m], mc[m]
                    feat.override(xc[m], yc[m], zz, mm, self.params)
                    zc[m], mc[m] = zz, mm
            z[sel], mat[sel], lab[sel] = zc, mc, lc
        for dw in self._driveways:
            ox, oy = dw.origin_xy
            r = dw.width_m / 2 + dw.wing_m + dw.depth_m
            m = np.flatnonzero((np.abs(x - ox) <= r) & (np.abs(y - oy) <= r))
            if m.size:
                zz, mm = z[m], mat[m]
                dw.override(x[m], y[m], zz, mm, self.params)
                z[m], mat[m] = zz, mm
        for model in self._models:
            bx0, by0, bx1, by1 = _apron_bbox(model)
            cand = np.flatnonzero((xy[:, 0] >= bx0) & (xy[:, 0] <= bx1) & (xy[:, 1] >= by0)
                                  & (xy[:, 1] <= by1))
            if not cand.size:
                continue
            s, t = model.to_local(xy[cand])
            smin, tmin, smax, tmax = _apron(model)
            gap = np.maximum(np.maximum(smin - s, s - smax), np.maximum(tmin - t, t - tmax))
            inside = gap < BLEND_BAND_M
            m = cand[inside]
            if not m.size:
                continue
            s_in, t_in = s[inside], t[inside]
            zr, mr, lr = model.evaluate(s_in, t_in)
            extra = _extra_joints(model, s_in, t_in, mr)
            zr[extra] -= JOINT_DEPTH_M
            mr[extra] = Material.JOINT
            w = np.clip(1.0 - gap[inside] / BLEND_BAND_M, 0.0, 1.0)
            z[m] = w * zr + (1.0 - w) * z[m]
            core = w >= 0.5
            mat[m[core]], lab[m[core]] = mr[core], lr[core]
        return z, mat, lab

    def _features_by_cell(self) -> dict[int, list]:
        """``{cell id: [(bbox, feature), ...]}`` of the cells each feature's box meets."""
        out: dict[int, list] = {}
        nx, ny = len(self._xs) - 1, len(self._ys) - 1
        for feat in self._features:
            box = feat.bbox()
            i0, i1 = np.clip(np.searchsorted(self._xs, [box[0], box[2]]) - 1, 0, nx - 1)
            j0, j1 = np.clip(np.searchsorted(self._ys, [box[1], box[3]]) - 1, 0, ny - 1)
            for i in range(int(i0), int(i1) + 1):
                for j in range(int(j0), int(j1) + 1):
                    out.setdefault(i * ny + j, []).append((box, feat))
        return out

    def height_m(self, xy: np.ndarray, *, buildings: bool = True) -> np.ndarray:
        """Height (metres) at scene xy (n, 2), dome relief and joints included; roofs
        over buildings unless ``buildings=False``."""
        return self.evaluate(xy, buildings=buildings)[0]

    def ground(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`evaluate` without the buildings (the walls are :attr:`buildings`)."""
        return self.evaluate(xy, buildings=False)

    def surface_info(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(material, label)`` at scene xy: :class:`Material` codes and 120-125 / 2 / 6.

        On a height step (curb, wall) the value is that of the surface on the side the
        point falls; vertical faces are the caller's to recognise.
        """
        _, mat, lab = self.evaluate(xy)
        return mat, lab


def _extra_joints(model: RampModel, s: np.ndarray, t: np.ndarray, mat: np.ndarray) -> np.ndarray:
    """Joints of a built ramp that the ramp model leaves out, at local ``(s, t)``.

    The seam between the gutter pan and the ramp (the first ``JOINT_WIDTH_M`` of the
    ramp above the bottom edge) and the frame around the warning surface (a band of
    ``JOINT_WIDTH_M`` on the concrete around it); only on concrete and warning surface,
    away from the model's own joints.
    """
    d, w = model.design, JOINT_WIDTH_M
    hw = d.width_m / 2
    ok = np.isin(mat, (Material.CONCRETE, Material.DWS))
    seam = (t >= 0.0) & (t < w) & (np.abs(s) <= hw)
    if not d.has_dws:
        return ok & seam
    depth = min(d.dws_depth_m, model.run_length_m)
    hd = d.dws_width_m / 2
    side = (np.abs(s) > hd) & (np.abs(s) <= hd + w) & (t >= 0.0) & (t <= depth + w)
    top = (t > depth) & (t <= depth + w) & (np.abs(s) <= hd + w)
    frame = (side | top) & (model.regions(s, t) == Region.CENTER)
    return ok & (seam | frame)


def _building(block: Block, p: StreetParams, rot: np.ndarray, centre: np.ndarray):
    """The :class:`Building` prism of *block* in the scene frame, or ``None``."""
    poly = block.building_polygon()
    if poly is None:
        return None
    scene_poly = (poly - centre) @ rot.T + centre
    # the wall base is a plane: fit it through three scene points
    probe = scene_poly[:3] if len(scene_poly) >= 3 else np.array([[0, 0], [1, 0], [0, 1.0]])
    lay = (probe - centre) @ rot + centre
    z = block.wall_base_z(lay[:, 0], lay[:, 1], p)
    coef = np.linalg.solve(np.column_stack([np.ones(3), probe]), z)
    return Building(polygon=scene_poly, base=tuple(float(c) for c in coef),
                    height_m=block.building_height_m)


def _tile_layout(n_tiles: int) -> tuple[int, int]:
    rows = max(r for r in range(1, int(math.isqrt(n_tiles)) + 1) if n_tiles % r == 0)
    return rows, n_tiles // rows


def _positions(rng: np.random.Generator, centre: float, reach: float) -> np.ndarray:
    pos = [centre + float(rng.uniform(-8.0, 8.0))]
    while pos[-1] < centre + reach:
        pos.append(pos[-1] + float(rng.uniform(55.0, 90.0)))
    while pos[0] > centre - reach:
        pos.insert(0, pos[0] - float(rng.uniform(55.0, 90.0)))
    return np.array(pos)


def _corner_dirs(rect: list, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions into and out of corner *k* along the CCW rectangle."""
    c, prev, nxt = (np.array(rect[i % 4], dtype=np.float64) for i in (k, k - 1, k + 1))
    din, dout = c - prev, nxt - c
    return din / np.hypot(*din), dout / np.hypot(*dout)


def _street_design(
    d0: RampDesign, p: StreetParams, u: np.ndarray, crowned: bool, rng: np.random.Generator
) -> RampDesign:
    """*d0* with the gutter, road and sidewalk slopes of the street it faces (layout frame).

    On a straight curb the road in front is crowned (falls at ``Hc`` towards the
    gutter); on a long curb return at an intersection it is flat (the crown is capped).
    """
    v = np.array([-u[1], u[0]])
    grad = np.array([p.grade_x, p.grade_y])
    pv = float(grad @ v)
    hc = p.crown_slope if crowned else 0.0
    f = float(grad @ u)
    ov = {
        "u_dir": (float(u[0]), float(u[1])),
        "gutter_width_m": p.gutter_width_m,
        "gutter_slope_along": f,
        "gutter_counter_slope": p.gutter_slope - p.crown_slope + hc - pv,
        "road_cross_slope": hc - pv,
        "sidewalk_slope": p.sidewalk_slope + pv,
        "curb_height_m": p.curb_height_m,
        "flare_slope_left": max(d0.flare_slope_left, 0.01 - f),
        "flare_slope_right": max(d0.flare_slope_right, 0.01 + f),
    }
    pad = float(rng.uniform(0.0, 0.02))
    if d0.running_slope < ov["sidewalk_slope"] + 0.03:
        ov["running_slope"] = ov["sidewalk_slope"] + 0.03 + pad
    return dataclasses.replace(d0, **ov)


def _apron_polygon(model: RampModel, grow: float) -> shapely.Polygon:
    smin, tmin, smax, tmax = _apron(model)
    ring = model.to_xy(np.array([smin - grow, smax + grow, smax + grow, smin - grow]),
                       np.array([tmin - grow, tmin - grow, tmax + grow, tmax + grow]))
    return shapely.Polygon(ring)


def _corner_ramps(
    rng: np.random.Generator, p: StreetParams, rect: list, k: int, active: bool
) -> tuple[float, list[RampDesign]]:
    """Chamfer leg of corner *k* and its ramps (layout frame, ids unset)."""
    diagonal = rng.random() < 0.35
    if not active:
        return float(rng.uniform(1.5, 3.0)), []
    corner = np.array(rect[k], dtype=np.float64)
    din, dout = _corner_dirs(rect, k)
    if diagonal:
        u = (dout + din) / np.hypot(*(dout + din))
        d = _street_design(sample_design(rng, kind="diagonal", ramp_id="tmp"), p, u, False,
                           rng)
        smin, _, smax, _ = _apron(RampModel.from_design(d))
        pad = BLEND_BAND_M + 0.2
        chamfer = (smax - smin) + 2 * pad
        leg = chamfer / math.sqrt(2.0)
        start = corner - leg * din
        origin = start + u * (pad - smin)
        return leg, [dataclasses.replace(d, origin_xy_m=tuple(origin))]
    leg = float(rng.uniform(1.5, 3.0))
    # Edge into the corner (walk back along -din) and edge out of it (along dout).
    pair = []
    for e, u in ((-din, din), (dout, dout)):
        d = _street_design(sample_design(rng, kind="perpendicular", ramp_id="tmp"), p, u,
                           True, rng)
        pair.append((e, u, d, RampModel.from_design(d)))
    out = []
    for idx, (e, u, d, m) in enumerate(pair):
        other = pair[1 - idx][3]
        smin, _, smax, _ = _apron(m)
        side = -smin if float(e @ u) > 0 else smax
        clear = max(leg + BLEND_BAND_M + 0.3, _apron(other)[3] + 2 * BLEND_BAND_M + 0.2)
        origin = corner + e * (clear + side)
        out.append(dataclasses.replace(d, origin_xy_m=tuple(origin)))
    return leg, out


def _driveways(
    rng: np.random.Generator, poly: np.ndarray, aprons: list[shapely.Polygon], reach: float,
    centre: np.ndarray, per_edge: tuple[int, int] = (0, 2),
) -> list[Driveway]:
    """Curb cuts on the long straight edges of a block, clear of every ramp apron."""
    out = []
    keep_out = shapely.union_all(aprons) if aprons else None
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        length = float(np.hypot(*(b - a)))
        count = int(rng.integers(per_edge[0], per_edge[1] + 1))
        for _ in range(count):
            pos = float(rng.uniform(4.0, max(length - 4.0, 4.0)))
            width, depth = float(rng.uniform(3.0, 5.5)), float(rng.uniform(0.6, 1.0))
            if length < 14.0:
                continue
            u = (b - a) / length
            origin = a + u * pos
            dw = Driveway(origin_xy=tuple(origin), u_dir=tuple(u), width_m=width,
                          depth_m=depth)
            if np.hypot(*(origin - centre)) > reach:
                continue
            half = width / 2 + dw.wing_m
            if pos - half < 3.0 or pos + half > length - 3.0:
                continue
            if keep_out is not None and shapely.distance(
                    keep_out, shapely.Point(*origin)) < half + depth + 2.0:
                continue
            out.append(dw)
    return out


def _clip_lines(lines: list[np.ndarray], bounds) -> list[np.ndarray]:
    box = shapely.box(*bounds)
    out = []
    for line in lines:
        geom = shapely.intersection(shapely.LineString(line), box)
        parts = getattr(geom, "geoms", [geom])
        for part in parts:
            if isinstance(part, shapely.LineString) and not part.is_empty and part.length > 1:
                out.append(np.asarray(shapely.segmentize(part, 2.0).coords, dtype=np.float64))
    return out


def build_street_scene(
    seed: int,
    *,
    n_tiles: int = 1,
    tile_size_m: float = 60.0,
    rotation_deg: float | None = None,
    style: str | StreetStyle = "suburban",
) -> StreetScene:
    """Build the street scene of *seed*.

    Parameters
    ----------
    seed
        Everything (layout, ramps, rotation when not given) derives from it.
    n_tiles
        Number of ``tile_size_m`` square tiles; they are laid out in the most square
        grid that divides ``n_tiles`` and cover the bounds exactly.
    tile_size_m
        Tile side, at least 30 m.
    rotation_deg
        Counter-clockwise rotation of the street grid; drawn from the seed when ``None``.
    style
        A :class:`~rampgis.synth.styles.StreetStyle` or the name of a preset of
        :data:`~rampgis.synth.styles.STREET_STYLES`. ``"suburban"`` is the original
        street world (the same scenes as before styles existed).

    Notes
    -----
    Ramps are placed only where their apron stays inside the circle inscribed in the
    bounds, so every rotation of a seed has the same ramps. The style's own draws
    (planter on/off, which corners carry ramps) come from a generator of their own and
    the features' from another (:func:`~rampgis.synth.features.place_features`), so a
    style and the same style :meth:`~rampgis.synth.styles.StreetStyle.without_features`
    have the same blocks and ramps. Features stay clear of the ramp aprons and their
    blend band: ramp truth is exact in every style.
    """
    if n_tiles < 1 or not tile_size_m >= 30.0:
        raise InputDataError("n_tiles must be >= 1 and tile_size_m >= 30")
    rows, cols = _tile_layout(int(n_tiles))
    ts = float(tile_size_m)
    bounds = (0.0, 0.0, cols * ts, rows * ts)
    tiles = [(c * ts, r * ts, (c + 1) * ts, (r + 1) * ts) for r in range(rows)
             for c in range(cols)]
    if rotation_deg is None:
        rotation_deg = float(np.random.default_rng([seed, 1]).uniform(0.0, 360.0))
    sty = street_style(style)
    rng = np.random.default_rng([seed, 0])
    srng = np.random.default_rng([seed, 8])  # the style's choices
    centre = np.array([bounds[2] / 2, bounds[3] / 2])
    r_in = min(bounds[2], bounds[3]) / 2
    reach = math.hypot(bounds[2], bounds[3]) / 2 + 10.0
    p = StreetParams(
        road_half_width_m=float(rng.uniform(4.5, 7.0)),
        gutter_width_m=float(rng.uniform(0.45, 0.75)),
        gutter_slope=float(rng.uniform(0.025, 0.055)),
        crown_slope=float(rng.uniform(0.015, 0.035)),
        curb_height_m=float(np.clip(rng.normal(0.1524, 0.005), 0.14, 0.165)),
        sidewalk_slope=float(rng.uniform(0.005, 0.015)),
        grade_x=float(rng.uniform(-1.0, 1.0) * rng.choice([0.012, 0.025])),
        grade_y=float(rng.uniform(-1.0, 1.0) * rng.choice([0.012, 0.025])),
        base_z_m=float(rng.uniform(5.0, 50.0)),
        centre_xy=(float(centre[0]), float(centre[1])),
    )
    xs, ys = _positions(rng, centre[0], reach), _positions(rng, centre[1], reach)
    hw = p.road_half_width_m
    rot = _rot(rotation_deg)

    blocks: list[Block] = []
    ramps: list[RampDesign] = []
    models: list[RampModel] = []
    driveways: list[Driveway] = []
    all_aprons: list[shapely.Polygon] = []
    for i in range(len(xs) - 1):
        for j in range(len(ys) - 1):
            x0, y0, x1, y1 = xs[i] + hw, ys[j] + hw, xs[i + 1] - hw, ys[j + 1] - hw
            rect = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
            legs, aprons, need_walk = [], [], 0.0
            for k in range(4):
                active = bool(np.hypot(*(np.array(rect[k]) - centre)) <= r_in - 12.0)
                if active and sty.ramp_rate < 1.0:
                    active = bool(srng.random() < sty.ramp_rate)
                leg, designs = _corner_ramps(rng, p, rect, k, active)
                legs.append(leg)
                for d in designs:
                    m_lay = RampModel.from_design(d)
                    apron = _apron_polygon(m_lay, 0.0)
                    far = np.hypot(*(np.asarray(apron.exterior.coords) - centre).T).max()
                    if far > r_in - 0.5:
                        continue
                    aprons.append(apron)
                    all_aprons.append(apron)
                    need_walk = max(need_walk, _apron(m_lay)[3] + BLEND_BAND_M + 0.3)
                    origin = rot @ (np.asarray(d.origin_xy_m) - centre) + centre
                    scene_d = dataclasses.replace(
                        d, ramp_id=f"s{seed}-r{len(ramps):02d}",
                        origin_xy_m=(float(origin[0]), float(origin[1])),
                        u_dir=tuple(rot @ np.asarray(d.u_dir)),
                        origin_z_m=float(p.plane(*d.origin_xy_m)) - p.flow_offset_m(),
                    )
                    ramps.append(scene_d)
                    models.append(RampModel.from_design(scene_d))
            poly = block_polygon(x0, y0, x1, y1, legs)
            walk = max(float(rng.uniform(*sty.sidewalk_width_m)), need_walk)
            strip = float(rng.uniform(*sty.strip_width_m))
            if sty.planter_rate < 1.0 and not srng.random() < sty.planter_rate:
                strip = 0.0
            blocks.append(Block(
                polygon=poly, cell=(xs[i], ys[j], xs[i + 1], ys[j + 1]),
                sidewalk_width_m=walk,
                strip_width_m=strip,
                strip_slope=float(rng.uniform(-0.02, 0.06)),
                strip_material=Material.SOIL if rng.random() < 0.5 else Material.GRASS,
                interior="building" if rng.random() < sty.building_rate else "lawn",
                building_height_m=float(rng.uniform(4.0, 9.0)),
                joint_spacing_m=float(rng.uniform(1.2, 1.8)),
                crown_cap_m=hw,
            ))
            driveways.extend(_driveways(rng, poly, aprons, reach, centre,
                                        sty.driveways_per_edge))
    features = place_features(
        np.random.default_rng([seed, 7]), sty, p, blocks, xs, ys, all_aprons, driveways,
        centre=centre, reach=reach, blend_m=BLEND_BAND_M)

    def scene_line(a: np.ndarray) -> np.ndarray:
        return (np.asarray(a) - centre) @ rot.T + centre

    lines = [np.array([[xs[0], y], [xs[-1], y]]) for y in ys]
    lines += [np.array([[x, ys[0]], [x, ys[-1]]]) for x in xs]
    trajectories = _clip_lines([scene_line(ln) for ln in lines], bounds)
    curbs = _clip_lines([scene_line(np.vstack([b.polygon, b.polygon[:1]])) for b in blocks],
                        bounds)
    buildings = [b for b in (_building(bl, p, rot, centre) for bl in blocks) if b is not None]
    log.debug("scene %d (%s): %d blocks, %d ramps, %d driveways, %d features, %d buildings",
              seed, sty.name, len(blocks), len(ramps), len(driveways), len(features),
              len(buildings))
    return StreetScene(
        seed=int(seed), rotation_deg=float(rotation_deg), bounds_m=bounds, tiles=tiles,
        ramps=ramps, trajectories=trajectories, curb_lines=curbs, params=p,
        buildings=buildings, _xs=xs, _ys=ys,
        _blocks=blocks, _driveways=driveways, _models=models, style=sty.name,
        _features=features,
    )
