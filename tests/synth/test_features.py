"""Street styles and ground features: each changes the street where, and only where, it
should; the default style is the original street world; ramps keep their exact truth."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from rampgis.errors import InputDataError
from rampgis.synth.features import (
    PAINT_HEIGHT_M,
    AlleyEntrance,
    BusPad,
    CurbCut,
    Manhole,
    Marking,
    RaisedCrosswalk,
    TreeGrate,
)
from rampgis.synth.materials import MATERIAL_REFLECTANCE, Material
from rampgis.synth.styles import STREET_STYLES, StreetStyle, street_style
from rampgis.synth.surfaces import BLEND_BAND_M, _apron, build_street_scene


@functools.cache
def _scene(seed: int, style: str, bare: bool = False, rot: float = 0.0):
    sty = street_style(style)
    return build_street_scene(seed, rotation_deg=rot,
                              style=sty.without_features() if bare else sty)


def _with(cls, kind: str | None = None, styles=("downtown", "residential", "ramp_free")):
    """(scene, bare scene, feature) for the first seed whose scene has a *cls* feature."""
    for seed in range(8):
        for style in styles:
            sc = _scene(seed, style)
            for f in sc._features:
                if isinstance(f, cls) and (kind is None or f.kind == kind):
                    return sc, _scene(seed, style, bare=True), f
    raise AssertionError(f"no {cls.__name__} in any scene")


def _frame(origin, u, s, t) -> np.ndarray:
    o, u = np.asarray(origin, float), np.asarray(u, float)
    left = np.array([-u[1], u[0]])
    return o + np.asarray(s)[..., None] * u + np.asarray(t)[..., None] * left


def _both(sc, bare, xy):
    z1, m1, _ = sc.evaluate(xy, buildings=False)
    z0, m0, _ = bare.evaluate(xy, buildings=False)
    return z0, m0, z1, m1


def _grid(n: int = 160, lo: float = -5.0, hi: float = 65.0) -> np.ndarray:
    g = np.linspace(lo, hi, n)
    return np.column_stack([c.ravel() for c in np.meshgrid(g, g)])


# ------------------------------------------------------------------------ styles


def test_suburban_is_the_original_street_world():
    xy = _grid(200)
    for seed, rot in ((3, 0.0), (5, 33.0)):
        plain = build_street_scene(seed, rotation_deg=rot)
        sub = build_street_scene(seed, rotation_deg=rot, style="suburban")
        obj = build_street_scene(seed, rotation_deg=rot, style=StreetStyle("suburban"))
        assert plain.style == sub.style == "suburban" and not sub._features
        for other in (sub, obj):
            assert other.ramps == plain.ramps and other._driveways == plain._driveways
            for a, b in zip(plain.evaluate(xy), other.evaluate(xy), strict=True):
                np.testing.assert_array_equal(a, b)
    assert not STREET_STYLES["suburban"].has_features
    # pinned: the layout of seed 3 as drawn before styles existed
    sc = build_street_scene(3, rotation_deg=0.0)
    assert (len(sc.ramps), len(sc._driveways)) == (5, 5)
    np.testing.assert_allclose([b.strip_width_m for b in sc._blocks],
                               [1.016345, 1.00275, 1.662688, 1.613315], atol=1e-6)
    assert [b.interior for b in sc._blocks] == ["lawn", "lawn", "lawn", "building"]
    assert all(STREET_STYLES[s].has_features for s in ("downtown", "residential",
                                                        "ramp_free"))


def test_unknown_style_names_the_presets():
    with pytest.raises(InputDataError) as err:
        build_street_scene(1, style="rural")
    for name in STREET_STYLES:
        assert name in str(err.value)
    with pytest.raises(InputDataError):
        StreetStyle("bad", ramp_rate=1.5)
    assert street_style(STREET_STYLES["downtown"]) is STREET_STYLES["downtown"]


def test_new_materials_have_reflectances():
    assert MATERIAL_REFLECTANCE[Material.PAINT] == pytest.approx(0.6)
    assert MATERIAL_REFLECTANCE[Material.METAL] == pytest.approx(0.12)
    assert int(Material.WALL) == 9 and int(Material.PAINT) > 9


def test_styles_shape_the_blocks():
    down = [b for s in range(4) for b in _scene(s, "downtown")._blocks]
    assert all(b.strip_width_m == 0.0 and b.interior == "building" for b in down)
    assert all(b.sidewalk_width_m >= 3.0 for b in down)
    res = [b for s in range(4) for b in _scene(s, "residential")._blocks]
    assert any(b.strip_width_m == 0 for b in res) and any(b.strip_width_m > 0 for b in res)
    assert min(b.sidewalk_width_m for b in res) < 2.5


def test_ramp_free_scenes_have_no_ramps_but_features():
    for seed in range(4):
        sc = _scene(seed, "ramp_free")
        assert sc.ramps == [] and sc._models == [] and sc.style == "ramp_free"
        assert len(sc._features) > 5
    assert len(_scene(0, "downtown").ramps) > 0


@pytest.mark.parametrize("style", list(STREET_STYLES))
def test_ramps_keep_exact_truth_in_every_style(style):
    rng = np.random.default_rng(0)
    for seed in (3, 4):
        sc, bare = _scene(seed, style), _scene(seed, style, bare=True)
        assert sc.ramps == bare.ramps and sc._driveways == bare._driveways
        for model in sc._models:
            smin, tmin, smax, tmax = _apron(model)
            b = BLEND_BAND_M
            s = rng.uniform(smin - b, smax + b, 4000)
            t = rng.uniform(tmin - b, tmax + b, 4000)
            xy = model.to_xy(s, t)
            for a, c in zip(sc.evaluate(xy), bare.evaluate(xy), strict=True):
                np.testing.assert_array_equal(a, c)
        if style != "suburban":  # the features are there, and change the scene
            z0, m0, z1, m1 = _both(sc, bare, _grid())
            assert (m0 != m1).any()


def test_features_change_nothing_outside_their_boxes():
    for style in ("downtown", "residential", "ramp_free"):
        sc, bare = _scene(4, style), _scene(4, style, bare=True)
        xy = _grid(220, -40, 100)
        z0, m0, z1, m1 = _both(sc, bare, xy)
        inside = np.zeros(len(xy), bool)
        for f in sc._features:
            x0, y0, x1, y1 = f.bbox()
            inside |= (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (
                xy[:, 1] <= y1)
        changed = (z0 != z1) | (m0 != m1)
        assert changed.any() and not (changed & ~inside).any()


# ---------------------------------------------------------------------- features


@pytest.mark.parametrize("kind", ["crosswalk", "stop_bar", "bike_lane"])
def test_paint_is_two_mm_on_the_asphalt_only(kind):
    sc, bare, mark = _with(Marking, kind)
    rng = np.random.default_rng(1)
    for bar in mark.bars:
        s = rng.uniform(-bar.length_m / 2, bar.length_m / 2, 400) * 0.98
        t = rng.uniform(-bar.width_m / 2, bar.width_m / 2, 400) * 0.98
        z0, m0, z1, m1 = _both(sc, bare, _frame(bar.centre_xy, bar.u_dir, s, t))
        road = m0 == Material.ASPHALT
        assert road.mean() > 0.5
        assert (m1[road] == Material.PAINT).all()
        np.testing.assert_allclose(z1[road] - z0[road], PAINT_HEIGHT_M, atol=1e-9)
        np.testing.assert_array_equal(m1[~road], m0[~road])  # gutters stay bare
        # just beside the bar: bare road
        side = bar.width_m / 2 + 0.03
        zo0, mo0, zo1, mo1 = _both(sc, bare, _frame(bar.centre_xy, bar.u_dir, s * 0.5,
                                                     np.full(400, side)))
        other = mo1 != mo0  # a neighbouring marking or manhole may touch
        np.testing.assert_array_equal(zo1[~other], zo0[~other])
    if kind == "crosswalk":
        assert all(0.3 <= b.width_m <= 0.6 for b in mark.bars)
        assert len(mark.bars) >= 3
    if kind == "bike_lane":
        hw = sc.params.road_half_width_m
        c = np.asarray(mark.bars[0].centre_xy)
        off = min(np.abs(sc._xs - c[0]).min(), np.abs(sc._ys - c[1]).min())
        assert 1.4 <= hw - off <= 1.8  # 1.4-1.8 m out from the curb line


def test_raised_crosswalk_top_is_7_to_10_cm_above_the_road():
    sc, bare, tab = _with(RaisedCrosswalk)
    hw, gw = sc.params.road_half_width_m, sc.params.gutter_width_m
    t = np.linspace(-(hw - gw - 0.05), hw - gw - 0.05, 50)
    top = _frame(tab.centre_xy, tab.u_dir, np.zeros(50), t)
    z0, m0, z1, m1 = _both(sc, bare, top)
    rise = z1 - z0 - np.where(m1 == Material.PAINT, PAINT_HEIGHT_M, 0.0)
    np.testing.assert_allclose(rise, tab.height_m, atol=1e-9)
    assert 0.07 <= tab.height_m <= 0.10 and 1.5 <= tab.ramp_m <= 2.0
    assert (m1 == Material.PAINT).any()
    # next to it the road is untouched, on the ramps it is in between
    for s in (tab.length_m / 2 + 0.2, -tab.length_m / 2 - 0.2):
        zo0, _, zo1, _ = _both(sc, bare, _frame(tab.centre_xy, tab.u_dir, np.full(50, s), t))
        np.testing.assert_array_equal(zo0, zo1)
        assert (z1 - zo1).min() > 0.06  # top above the road next to it
    mid = _frame(tab.centre_xy, tab.u_dir, np.full(50, tab.top_m / 2 + tab.ramp_m / 2), t)
    za, ma, zb, mb = _both(sc, bare, mid)
    d = zb - za - np.where(mb == Material.PAINT, PAINT_HEIGHT_M, 0.0)
    np.testing.assert_allclose(d, tab.height_m / 2, atol=1e-9)
    # the full road width, gutters included
    edge = _frame(tab.centre_xy, tab.u_dir, np.zeros(1), np.array([hw - gw / 2]))
    ze0, me0, ze1, _ = _both(sc, bare, edge)
    assert me0[0] == Material.CONCRETE_GUTTER and ze1[0] - ze0[0] == pytest.approx(
        tab.height_m)


def test_alley_entrance_has_no_curb_step():
    sc, bare, al = _with(AlleyEntrance)
    p = sc.params
    s = np.linspace(-al.width_m / 2 + 0.1, al.width_m / 2 - 0.1, 40)
    walk = _frame(al.origin_xy, al.u_dir, s, np.full(40, 0.05))
    gutter = _frame(al.origin_xy, al.u_dir, s, np.full(40, -0.05))
    z0w, _, z1w, m1w = _both(sc, bare, walk)
    z0g, _, z1g, _ = _both(sc, bare, gutter)
    assert (z0w - z0g).min() > 0.12  # the bare street has its curb
    assert (np.abs(z1w - z1g)).max() < 0.05  # the alley has none
    # lowered to lip_m above the flow line across the whole depth
    for t in np.linspace(0.05, al.depth_m - 0.05, 6):
        xy = _frame(al.origin_xy, al.u_dir, s, np.full(40, t))
        z = sc.evaluate(xy, buildings=False)[0]
        flow = p.plane(xy[:, 0], xy[:, 1]) - p.flow_offset_m()
        np.testing.assert_allclose(z - flow, al.lip_m, atol=1e-9)
    assert 0.02 <= al.lip_m <= 0.04 and 5.0 <= al.width_m <= 8.0
    assert (m1w == Material.CONCRETE).all()


def test_tree_grate_pit_is_below_the_sidewalk():
    sc, bare, g = _with(TreeGrate)
    h = g.size_m / 2
    rng = np.random.default_rng(2)
    s, t = rng.uniform(-h, h, (2, 500)) * 0.98
    z0, m0, z1, m1 = _both(sc, bare, _frame(g.origin_xy, g.u_dir, s, t))
    assert np.isin(m0, (Material.CONCRETE, Material.JOINT)).all()
    assert np.isin(m1, (Material.METAL, Material.SOIL)).all()
    assert (z1 <= z0 - g.depth_m + 1e-9).all() and 0.03 <= g.depth_m <= 0.06
    assert 1.2 <= g.size_m <= 1.5
    ring = _frame(g.origin_xy, g.u_dir, s, np.full(500, h + 0.03))
    zr0, mr0, zr1, mr1 = _both(sc, bare, ring)
    np.testing.assert_array_equal(zr0, zr1)
    np.testing.assert_array_equal(mr0, mr1)
    assert next(b for b in sc._blocks if b.rho(*np.array([g.origin_xy]).T)[0][0] < 0
                ).strip_width_m == 0.0


def test_manhole_is_a_metal_disc_in_the_road():
    sc, bare, mh = _with(Manhole)
    ang = np.linspace(0, 2 * math.pi, 60, endpoint=False)
    c = np.asarray(mh.centre_xy)
    disc = c + 0.95 * mh.radius_m * np.column_stack([np.cos(ang), np.sin(ang)])
    z0, m0, z1, m1 = _both(sc, bare, np.vstack([disc, c]))
    assert (m0 == Material.ASPHALT).all() and (m1 == Material.METAL).all()
    np.testing.assert_allclose(z1 - z0, mh.dz_m, atol=1e-9)
    assert 0.003 <= abs(mh.dz_m) <= 0.008 and 0.3 <= mh.radius_m <= 0.45
    out = c + (mh.radius_m + 0.03) * np.column_stack([np.cos(ang), np.sin(ang)])
    zo0, mo0, zo1, mo1 = _both(sc, bare, out)
    np.testing.assert_array_equal(zo0, zo1)
    np.testing.assert_array_equal(mo0, mo1)


def test_bus_pad_is_concrete_flush_with_the_road():
    sc, bare, pad = _with(BusPad)
    gw = sc.params.gutter_width_m
    rng = np.random.default_rng(3)
    s = rng.uniform(-pad.length_m / 2, pad.length_m / 2, 500) * 0.98
    t = rng.uniform(-pad.width_m + 0.02, -gw - 0.02, 500)
    z0, m0, z1, m1 = _both(sc, bare, _frame(pad.origin_xy, pad.u_dir, s, t))
    assert (m1[m0 == Material.ASPHALT] == Material.CONCRETE).all()
    np.testing.assert_array_equal(z0, z1)
    out = _frame(pad.origin_xy, pad.u_dir, s, np.full(500, -pad.width_m - 0.03))
    assert (sc.evaluate(out)[1] != Material.CONCRETE).all()


def test_curb_cut_has_no_flares():
    sc, bare, cut = _with(CurbCut)
    p = sc.params
    beside = _frame(cut.origin_xy, cut.u_dir, np.array([cut.width_m / 2 + cut.wing_m + 0.05]),
                    np.array([0.1]))
    z0, _, z1, _ = _both(sc, bare, beside)
    assert z0[0] == z1[0] and cut.wing_m <= 0.05
    lip = _frame(cut.origin_xy, cut.u_dir, np.array([0.0]), np.array([1e-4]))
    z = sc.evaluate(lip)[0][0]
    flow = p.plane(lip[:, 0], lip[:, 1])[0] - p.flow_offset_m()
    assert z - flow == pytest.approx(cut.lip_m, abs=1e-3)
    assert bare.evaluate(lip)[0][0] - flow > 0.12


@pytest.mark.parametrize("rot", [37.0, 200.0])
def test_features_rotate_with_the_scene(rot):
    sc, _, _ = _with(RaisedCrosswalk)
    seed, style = sc.seed, sc.style
    turned = _scene(seed, style, rot=rot)
    rng = np.random.default_rng(4)
    pts = [rng.uniform(0, 60, (3000, 2))]
    for f in sc._features:  # and points on each feature
        x0, y0, x1, y1 = f.bbox()
        pts.append(np.column_stack([rng.uniform(x0, x1, 30), rng.uniform(y0, y1, 30)]))
    xy = np.vstack(pts)
    c = np.asarray(sc.centre_xy)
    r = math.radians(rot)
    rmat = np.array([[math.cos(r), -math.sin(r)], [math.sin(r), math.cos(r)]])
    z0, m0, l0 = sc.evaluate(xy, buildings=False)
    z1, m1, l1 = turned.evaluate((xy - c) @ rmat.T + c, buildings=False)
    assert np.isin(m0, (Material.PAINT, Material.METAL)).any()
    np.testing.assert_array_equal(m0, m1)
    np.testing.assert_array_equal(l0, l1)
    np.testing.assert_allclose(z0, z1, atol=1e-9)
