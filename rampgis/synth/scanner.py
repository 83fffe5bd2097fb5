"""A Trimble MX9-like mobile mapping scanner over a synthetic street scene.

The vehicle drives the scene's trajectories (road centrelines, offset into the right
lane) at ``speed_mps``. Two 360-degree profile scanners ride on it, their scan planes
yawed by ``+-head_yaw_deg`` from the cross-track plane so that their lines cross on the
ground in an X pattern, as on the MX9. Every profile fires rays at a fixed angular step;
each ray is intersected

* with the heightfield ``scene.height_m`` by vectorised ray marching on a raster of the
  heights (to bracket the first crossing) and bisection on the exact heightfield, which
  samples the vertical curb faces at the height discontinuities, and
* analytically with the obstacles (:mod:`rampgis.synth.obstacles`);

the first hit wins, so cars, poles, trees, pedestrians and building walls (the scene's
:attr:`~rampgis.synth.surfaces.StreetScene.buildings`, traced as prisms over the bare
ground) cast occlusion shadows. Density falls with range by construction, range noise
is added along the ray, and the 16-bit intensity follows a log-power model quantised to
8 bits x 257 like the real crops:

* received power is reflectance times ``cos(incidence) ** incidence_exponent``, with
  the incidence from the true normal of what was hit: the raster normal on smooth
  ground, finite differences of the exact surface on relief finer than the raster
  (warning-surface domes), the face normal on vertical faces (curbs, lips, the walls of
  joint grooves), the analytic normal on obstacles (random leaf orientations in tree
  crowns);
* the beam has a footprint (diameter ``beam_exit_diameter_m + beam_divergence_rad *
  range``, stretched by ``1 / cos(incidence)`` along the scan line): on concrete and
  the other paved surfaces off the road, the power is the footprint-weighted mean over
  three nodes along it (3-point Gauss-Hermite rule), each with its own material and
  incidence. A 12 mm joint is thus seen by every return whose footprint touches it, not
  only by the few rays that land in it; its groove wall faces the scanner and returns
  more power than the grazing pavement, so joints, the curb line and the warning
  surface's frame show as the bright lines of the real crops;
* residual range falloff after the scanner's range correction, and speckle.

Examples
--------
>>> cfg = ScannerConfig(second_pass=True)
>>> cfg.line_spacing_m
0.08
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rampgis.errors import InputDataError
from rampgis.synth.materials import Material
from rampgis.synth.obstacles import (
    OBSTACLE_CLASS,
    OBSTACLE_MATERIAL,
    OBSTACLE_REFLECTANCE,
    Obstacle,
    ObstacleKind,
)
from rampgis.synth.raycast import HeightRaster, HitDetail, intersect_heightfield
from rampgis.synth.scan_config import ScannerConfig, ScanResult
from rampgis.synth.trajectory import (
    GROUND_THETA_MAX,
    Profiles,
    distance_to_box,
    drive_profiles,
    ground_window,
    ragged_indices,
    ray_geometry,
)

__all__ = [
    "FOOTPRINT_MATERIALS",
    "FOOTPRINT_NODES",
    "CURB_FACE_MIN_M",
    "ScannerConfig",
    "ScanResult",
    "nearest_per_ray",
    "scan",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


# --------------------------------------------------------------------------- scanning

#: Ground materials whose returns are mixed over the beam footprint: paved and planted
#: surfaces off the road (the asphalt has no joints to show).
FOOTPRINT_MATERIALS: tuple[int, ...] = tuple(
    int(m)
    for m in (
        Material.CONCRETE,
        Material.CONCRETE_GUTTER,
        Material.DWS,
        Material.JOINT,
        Material.SOIL,
        Material.GRASS,
    )
)
#: A vertical face at least this tall is a curb face (``CURB_FACE``); lower ones are the
#: walls of joint grooves and lips (``JOINT``).
CURB_FACE_MIN_M = 0.015
#: Random footprint points per return, besides its centre.
FOOTPRINT_NODES = 2
_FD_STEP_M = 0.002  # finite-difference step of exact normals


@dataclass
class _ObstacleWindows:
    """The profiles that can see one obstacle and their angle index ranges."""

    obstacle: Obstacle
    profile: np.ndarray  # sorted profile indices
    i0: np.ndarray
    i1: np.ndarray

    def chunk(self, c0: int, c1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Profiles ``c0 <= p < c1`` (as chunk-local indices) and their ranges."""
        a, b = np.searchsorted(self.profile, (c0, c1))
        return self.profile[a:b] - c0, self.i0[a:b], self.i1[a:b]


def _obstacle_windows(prof: Profiles, obstacles, thetas, cfg) -> list[_ObstacleWindows]:
    step = np.deg2rad(cfg.angular_step_deg)
    out = []
    for ob in obstacles:
        near, i0, i1 = ob.ray_windows(
            prof.pos, prof.normal, prof.e_side, prof.roll, float(thetas[0]), step, len(thetas),
            cfg.max_range_m,
        )
        keep = i1 > i0
        if keep.any():
            out.append(_ObstacleWindows(ob, near[keep], i0[keep], i1[keep]))
    return out


def _obstacle_hits(pr: Profiles, c0: int, windows, thetas, cfg, rng):
    """Rays of the chunk that hit an obstacle: flat ray ids, distances, kinds, normals.

    Only the nearest obstacle hit of each ray is kept; ids are sorted.
    """
    n_a = len(thetas)
    ids, ts, kinds, normals = [], [], [], []
    for win in windows:
        near, i0, i1 = win.chunk(c0, c0 + len(pr))
        rows, ai = ragged_indices(i0, i1)
        if len(ai) == 0:
            continue
        pi = near[rows]
        o, d = ray_geometry(pr, pi, thetas[ai], cfg)
        t, nrm = win.obstacle.hit(o, d, rng=rng)
        hit = np.flatnonzero(t <= cfg.max_range_m)
        ids.append(pi[hit] * n_a + ai[hit])
        ts.append(t[hit])
        kinds.append(np.full(len(hit), int(win.obstacle.kind), np.uint8))
        normals.append(nrm[hit])
    if not ids:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.uint8), np.zeros((0, 3))
    ids_a, ts_a = np.concatenate(ids), np.concatenate(ts)
    sel = nearest_per_ray(ids_a, ts_a)
    return ids_a[sel], ts_a[sel], np.concatenate(kinds)[sel], np.concatenate(normals)[sel]


def nearest_per_ray(ray_ids: np.ndarray, t_m: np.ndarray) -> np.ndarray:
    """Indices of the nearest hit of each ray, sorted by ray id (empty input: empty).

    >>> nearest_per_ray(np.array([4, 2, 4]), np.array([1.0, 3.0, 0.5])).tolist()
    [1, 2]
    >>> nearest_per_ray(np.zeros(0, np.int64), np.zeros(0)).tolist()
    []
    """
    if len(ray_ids) == 0:
        return np.zeros(0, np.int64)
    order = np.lexsort((t_m, ray_ids))
    sorted_ids = ray_ids[order]
    first = np.flatnonzero(np.concatenate([[True], sorted_ids[1:] != sorted_ids[:-1]]))
    return order[first]


def _first_hits(g_ids, g_t, ob_ids, ob_t):
    """Merge ground and obstacle hits (both sorted by ray id): the nearer one wins.

    Returns ray ids, distances, the index into the ground arrays (-1 for obstacle
    hits) and the index into the obstacle arrays (-1 for ground hits).
    """
    g_idx = np.flatnonzero(np.isfinite(g_t))
    ids, t = g_ids[g_idx], g_t[g_idx]
    o_idx = np.full(len(ids), -1)
    if len(ob_ids) == 0:
        return ids, t, g_idx, o_idx
    pos = np.minimum(np.searchsorted(ids, ob_ids), max(len(ids) - 1, 0))
    match = (ids[pos] == ob_ids) if len(ids) else np.zeros(len(ob_ids), bool)
    om = np.flatnonzero(match)
    pm = pos[om]
    nearer = ob_t[om] < t[pm]
    t[pm[nearer]] = ob_t[om[nearer]]
    g_idx[pm[nearer]] = -1
    o_idx[pm[nearer]] = om[nearer]
    rest = np.flatnonzero(~match)
    return (
        np.concatenate([ids, ob_ids[rest]]),
        np.concatenate([t, ob_t[rest]]),
        np.concatenate([g_idx, np.full(len(rest), -1)]),
        np.concatenate([o_idx, rest]),
    )


def _power(reflectance, cos_inc, cfg) -> np.ndarray:
    """Received power (linear, relative to ``reflectance_ref`` at normal incidence)."""
    cos = np.clip(cos_inc, 0.02, 1.0)
    return (reflectance / cfg.reflectance_ref) * cos**cfg.incidence_exponent


def _intensity(
    power: np.ndarray,
    reflectance: np.ndarray,
    range_m: np.ndarray,
    cfg: ScannerConfig,
    rng: np.random.Generator,
) -> np.ndarray:
    """16-bit intensity from the received power and range (log model + speckle).

    *power* is relative to ``reflectance_ref`` at normal incidence (:func:`_power_db`);
    *reflectance* the footprint's mean reflectance, which sets the speckle.
    """
    p_db = 10.0 * np.log10(np.maximum(power, 1e-6)) - 10.0 * cfg.range_exponent * np.log10(
        np.maximum(range_m, 0.5) / cfg.range_ref_m
    )
    refl_db = 10.0 * np.log10(np.maximum(reflectance, 1e-4) / cfg.reflectance_ref)
    sigma = cfg.speckle_db + cfg.speckle_db_extra_dark * np.maximum(-refl_db, 0.0)
    p_db = p_db + sigma * rng.standard_normal(len(p_db))
    raw = cfg.intensity_ref + cfg.intensity_per_db * p_db
    q = 65535.0 / (2**cfg.intensity_bits - 1)
    norm = np.clip(np.rint(raw / q), 0, 2**cfg.intensity_bits - 1) * q / 65535.0
    if (cfg.intensity_gain, cfg.intensity_offset, cfg.intensity_gamma) != (1.0, 0.0, 1.0):
        norm = np.clip(cfg.intensity_gain * norm + cfg.intensity_offset, 0.0, 1.0)
        norm = norm**cfg.intensity_gamma
    return np.rint(norm * cfg.intensity_max).astype(np.uint16)


def _surface_of(scene):
    """``xy -> (z, material, label)`` of *scene*'s ground: its ``ground`` (the bare
    ground, walls traced separately), else its ``evaluate``, else its two functions."""
    for name in ("ground", "evaluate"):
        fn = getattr(scene, name, None)
        if callable(fn):
            return fn

    def surface(xy: np.ndarray):
        mat, lab = scene.surface_info(xy)
        return scene.height_m(xy), mat, lab

    return surface


def _default_reflectance() -> Mapping[int, float]:
    from rampgis.synth.surfaces import MATERIAL_REFLECTANCE  # scene model, imported when used

    return MATERIAL_REFLECTANCE


def scan(
    scene,
    config: ScannerConfig | None = None,
    *,
    rng: np.random.Generator,
    bounds_m: tuple[float, float, float, float] | None = None,
    obstacles: Sequence[Obstacle] = (),
    reflectance: Mapping[int, float] | None = None,
) -> ScanResult:
    """Scan *scene* with a two-head mobile mapping system driving its trajectories.

    Parameters
    ----------
    scene
        A street scene: ``trajectories``, ``bounds_m`` and its ground, as
        ``ground(xy)`` or ``evaluate(xy)`` (``-> (z, material, label)``) or
        ``height_m(xy)`` with ``surface_info(xy)``; optionally ``buildings``
        (:class:`~rampgis.synth.obstacles.Building` prisms standing on that ground).
    config
        Scanner parameters (default :class:`ScannerConfig`).
    rng
        The only source of randomness (trajectory phase, jitter, noise, speckle).
    bounds_m
        ``(xmin, ymin, xmax, ymax)``: keep returns with ``xmin <= x < xmax`` and
        ``ymin <= y < ymax`` (a tile). Default: the scene bounds.
    obstacles
        Occluders from :func:`~rampgis.synth.placement.place_obstacles`.
    reflectance
        Nominal reflectance per material code; default
        ``rampgis.synth.surfaces.MATERIAL_REFLECTANCE``.

    Returns
    -------
    ScanResult
        ``stats`` holds ``rays`` (rays traced against the ground) and ``profiles``.
    """
    cfg = config or ScannerConfig()
    bounds = tuple(float(v) for v in (bounds_m if bounds_m is not None else scene.bounds_m))
    if not (bounds[2] > bounds[0] and bounds[3] > bounds[1]):
        raise InputDataError(f"scan: empty bounds {bounds}")
    refl_map = dict(reflectance if reflectance is not None else _default_reflectance())
    lut = np.full(256, 0.2)
    for k, v in refl_map.items():
        lut[int(k)] = float(v)

    prof = drive_profiles(scene, cfg, bounds, rng)
    surface = _surface_of(scene)
    raster = HeightRaster.from_heights(lambda xy: surface(xy)[0], bounds, cfg.raster_cell_m)
    z_lo = float(raster.z.min())
    z_hi = float(raster.z.max())
    thetas = cfg.beam_thetas_rad()
    n_a = len(thetas)
    per_chunk = max(1, cfg.chunk_rays // int(np.sum(np.abs(thetas) <= GROUND_THETA_MAX)))
    # obstacles (and building walls) that can occlude or be seen in this tile
    occluders = [*obstacles, *getattr(scene, "buildings", ())]
    occluders = [
        o
        for o in occluders
        if distance_to_box(o.center[None, :2], bounds)[0] <= cfg.max_range_m + o.radius
    ]
    windows = _obstacle_windows(prof, occluders, thetas, cfg)
    parts: list[ScanResult] = []
    n_rays = 0
    xmin, ymin, xmax, ymax = bounds
    margin = 0.5
    for c0 in range(0, len(prof), per_chunk):
        pr = prof.take(slice(c0, c0 + per_chunk))
        # ground candidates: rays whose flat-ground guess lands in the tile (with a
        # margin) within range; first a per-profile angle window, then per ray
        i0, i1 = ground_window(pr, bounds, cfg, thetas, z_lo, z_hi)
        pi, ai = ragged_indices(i0, i1)
        o, d = ray_geometry(pr, pi, thetas[ai], cfg)
        down = -d[:, 2]
        ok = down > 1e-3
        safe_down = np.where(ok, down, 1.0)
        t_flat = np.where(ok, (o[:, 2] - z_lo) / safe_down, 1e3)
        h_guess = raster(o[:, :2] + np.minimum(t_flat, 1e3)[:, None] * d[:, :2])
        t_guess = np.where(ok, (o[:, 2] - h_guess) / safe_down, np.inf)
        g_xy = o[:, :2] + np.minimum(t_guess, 1e3)[:, None] * d[:, :2]
        cand = (
            ok
            & (t_guess <= cfg.max_range_m + 0.5)
            & (t_guess >= cfg.min_range_m - 0.5)
            & (g_xy[:, 0] >= xmin - margin)
            & (g_xy[:, 0] < xmax + margin)
            & (g_xy[:, 1] >= ymin - margin)
            & (g_xy[:, 1] < ymax + margin)
        )
        ob_ids, ob_t, ob_kind, ob_n = _obstacle_hits(pr, c0, windows, thetas, cfg, rng)
        flat_ids = pi * n_a + ai  # sorted, unique
        if len(ob_ids):
            # skip ground tracing for rays an obstacle stops well before the ground
            pos = np.minimum(np.searchsorted(ob_ids, flat_ids), len(ob_ids) - 1)
            blocked = (ob_ids[pos] == flat_ids) & (ob_t[pos] < t_guess - 1.0 / safe_down)
            cand &= ~blocked
        gi = np.flatnonzero(cand)
        n_rays += len(gi)
        t_g, mat_g, lab_g, det_g, step_g = intersect_heightfield(
            o[gi],
            d[gi],
            raster,
            surface,
            t_guess=t_guess[gi],
            march_steps=cfg.march_steps,
            bisection_steps=cfg.bisection_steps,
            details=True,
        )
        ids, t, g_idx, o_idx = _first_hits(flat_ids[gi], t_g, ob_ids, ob_t)
        keep = np.flatnonzero((t >= cfg.min_range_m) & (t <= cfg.max_range_m))
        ids, t, g_idx, o_idx = ids[keep], t[keep], g_idx[keep], o_idx[keep]
        rpi, rai = ids // n_a, ids % n_a
        on_ground = g_idx >= 0
        ro = np.empty((len(ids), 3))
        rd = np.empty((len(ids), 3))
        ro[on_ground] = o[gi[g_idx[on_ground]]]
        rd[on_ground] = d[gi[g_idx[on_ground]]]
        if not on_ground.all():
            off = ~on_ground
            ro[off], rd[off] = ray_geometry(pr, rpi[off], thetas[rai[off]], cfg)
        hit = ro + t[:, None] * rd
        inside = np.flatnonzero(
            (hit[:, 0] >= xmin) & (hit[:, 0] < xmax) & (hit[:, 1] >= ymin) & (hit[:, 1] < ymax)
        )
        if not len(inside):
            continue
        gsel, osel = g_idx[inside], o_idx[inside]
        ground = gsel >= 0
        gs, os_ = gsel[ground], osel[~ground]
        k = len(inside)
        hits = _Hits(
            pi=rpi[inside],
            ai=rai[inside],
            o=ro[inside],
            d=rd[inside],
            xyz=hit[inside],
            t=t[inside],
            kind=np.zeros(k, np.uint8),
            material=np.zeros(k, np.uint8),
            label=np.zeros(k, np.uint8),
            detail=np.zeros(k, np.uint8),
            step_m=np.zeros(k),
            normal=np.zeros((k, 3)),
        )
        hits.material[ground], hits.label[ground] = mat_g[gs], lab_g[gs]
        hits.detail[ground], hits.step_m[ground] = det_g[gs], step_g[gs]
        hits.kind[~ground], hits.normal[~ground] = ob_kind[os_], ob_n[os_]
        parts.append(_returns(cfg, pr, thetas, hits, raster, surface, lut, rng))
    result = ScanResult.concatenate(parts)
    result.stats.update({"rays": n_rays, "profiles": len(prof)})
    log.debug(
        "scan %s: %d profiles, %d ground rays, %d points", bounds, len(prof), n_rays, len(result)
    )
    return result


@dataclass
class _Hits:
    """Kept hits of one chunk (one row per ray)."""

    pi: np.ndarray  # profile index
    ai: np.ndarray  # angle index
    o: np.ndarray  # ray origin
    d: np.ndarray  # ray direction
    xyz: np.ndarray  # noise-free hit
    t: np.ndarray  # range
    kind: np.ndarray  # obstacle kind, 0: ground
    material: np.ndarray  # ground material
    label: np.ndarray  # ground label
    detail: np.ndarray  # ground HitDetail code
    step_m: np.ndarray  # height of the face of a FACE hit
    normal: np.ndarray  # obstacle normal (rows of ground hits unused)


def _face_cos(xy, d, raster, cfg) -> np.ndarray:
    """Incidence cosine on vertical faces at *xy*: the face normal is the raster's
    downhill direction where the raster resolves the step, else of unknown orientation
    (``face_cos_factor``)."""
    gx, gy = raster.gradient(xy)
    g = np.hypot(gx, gy)
    horiz = np.hypot(d[:, 0], d[:, 1])
    resolved = g > 0.5
    cos_res = np.abs(d[:, 0] * gx + d[:, 1] * gy) / np.maximum(g, 1e-9)
    return np.where(resolved, cos_res, cfg.face_cos_factor * horiz)


def _exact_cos(xyz, d, surface) -> np.ndarray:
    """Incidence cosine from finite differences of the exact surface at hits *xyz*."""
    e = _FD_STEP_M
    m = len(xyz)
    probe = np.concatenate([xyz[:, :2] + (e, 0.0), xyz[:, :2] + (0.0, e)])
    z = np.asarray(surface(probe)[0], dtype=float)
    gx = (z[:m] - xyz[:, 2]) / e
    gy = (z[m:] - xyz[:, 2]) / e
    return np.abs(-gx * d[:, 0] - gy * d[:, 1] + d[:, 2]) / np.sqrt(1.0 + gx * gx + gy * gy)


def _footprint_power(xyz, d, cos_c, power_c, range_m, raster, surface, lut, cfg, rng):
    """Power mixed over the beam footprint: the centre and ``FOOTPRINT_NODES`` random
    points of the Gaussian footprint (equal weights, a Monte Carlo estimate whose
    scatter adds to the speckle).

    The footprint is the beam's Gaussian spot (sigma = diameter / 4 across the beam)
    projected on the local plane: stretched by ``1 / cos(incidence)`` along the ray's
    horizontal direction. Returns the mixed power and the mixed reflectance.
    """
    m = len(xyz)
    k = FOOTPRINT_NODES
    horiz = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    ux, uy = d[:, 0] / horiz, d[:, 1] / horiz
    sigma = 0.25 * (cfg.beam_exit_diameter_m + cfg.beam_divergence_rad * range_m)
    along = rng.standard_normal((k, m)) * (sigma / np.maximum(cos_c, 0.1))
    across = rng.standard_normal((k, m)) * sigma
    nodes = np.empty((k * m, 2))
    nodes[:, 0] = (xyz[:, 0] + along * ux - across * uy).ravel()
    nodes[:, 1] = (xyz[:, 1] + along * uy + across * ux).ravel()
    z_n, mat_n, _ = surface(nodes)
    gx, gy = raster.gradient(xyz[:, :2])
    plane = xyz[:, 2] + along * (gx * ux + gy * uy) + across * (gy * ux - gx * uy)
    dz_n = np.asarray(z_n, dtype=float) - plane.ravel()
    mat_n = np.asarray(mat_n, dtype=np.uint8)
    refl_n = lut[mat_n]
    cos_n = np.tile(cos_c, k)
    horiz_n = np.tile(horiz, k)
    groove = (mat_n == Material.JOINT) & (np.abs(dz_n) < CURB_FACE_MIN_M)
    cos_n[groove] = cfg.face_cos_factor * horiz_n[groove]
    # a node beyond the centre and above its plane: that part of the beam meets a face
    face = (along.ravel() > 0) & (dz_n > CURB_FACE_MIN_M)
    if face.any():
        f = np.flatnonzero(face)
        cos_n[f] = _face_cos(nodes[f], np.tile(d, (k, 1))[f], raster, cfg)
        refl_n[f] = lut[Material.CURB_FACE]
    power_n = _power(refl_n, cos_n, cfg).reshape(k, m)
    power = (power_c + power_n.sum(axis=0)) / (k + 1)
    return power, refl_n.reshape(k, m).sum(axis=0)


def _returns(cfg, pr: Profiles, thetas, h: _Hits, raster, surface, lut, rng) -> ScanResult:
    """Classification, range noise and intensity of the kept hits of one chunk."""
    n = len(h.t)
    on_ground = h.kind == 0
    cls = h.label.copy()
    mat = h.material.copy()
    cos_inc = np.abs(np.einsum("ij,ij->i", h.normal, h.d))
    g = np.flatnonzero(on_ground)
    if len(g):
        nrm = raster.normals(h.xyz[g, :2])
        cos_inc[g] = np.abs(np.einsum("ij,ij->i", nrm, h.d[g]))
        relief = g[h.detail[g] == HitDetail.RELIEF]
        if len(relief):
            cos_inc[relief] = _exact_cos(h.xyz[relief], h.d[relief], surface)
        face = g[h.detail[g] == HitDetail.FACE]
        if len(face):
            mat[face] = np.where(h.step_m[face] >= CURB_FACE_MIN_M, Material.CURB_FACE,
                                 Material.JOINT)
            cos_inc[face] = _face_cos(h.xyz[face, :2], h.d[face], raster, cfg)
            small = h.step_m[face] < CURB_FACE_MIN_M
            horiz = np.hypot(h.d[face, 0], h.d[face, 1])
            cos_inc[face[small]] = cfg.face_cos_factor * horiz[small]
    refl = lut[mat]
    for k in ObstacleKind:
        sel = h.kind == int(k)
        if sel.any():
            cls[sel] = OBSTACLE_CLASS[k]
            mat[sel] = OBSTACLE_MATERIAL[k]
            refl[sel] = OBSTACLE_REFLECTANCE[k]
    power = _power(refl, cos_inc, cfg)
    refl_eff = refl.copy()
    if cfg.footprint and len(g):
        mix = g[np.isin(mat[g], FOOTPRINT_MATERIALS) & (h.detail[g] != HitDetail.FACE)]
        if len(mix):
            p_mix, refl_sum = _footprint_power(
                h.xyz[mix], h.d[mix], cos_inc[mix], power[mix], h.t[mix], raster, surface,
                lut, cfg, rng,
            )
            power[mix] = p_mix
            refl_eff[mix] = (refl[mix] + refl_sum) / (FOOTPRINT_NODES + 1)
    t_noisy = h.t + cfg.range_noise_m * rng.standard_normal(n)
    xyz = h.o + t_noisy[:, None] * h.d
    pass_id = pr.pass_id[h.pi]
    if cfg.second_pass:
        xyz[pass_id == 1] += np.asarray(cfg.second_pass_shift_m)
    inten = _intensity(power, refl_eff, h.t, cfg, rng)
    theta = thetas[h.ai]
    time_s = pr.time_s[h.pi]
    if cfg.pattern != "multibeam":  # a profiler's mirror turns through the profile
        time_s = time_s + (theta + np.pi) / (2 * np.pi) / cfg.profile_rate_hz
    return ScanResult(
        xyz_m=xyz,
        intensity=inten,
        classification=cls,
        material=mat,
        obstacle_kind=h.kind.astype(np.uint8),
        range_m=t_noisy.astype(np.float32),
        scan_angle_deg=np.rad2deg(theta).astype(np.float32),
        pass_id=pass_id,
        head_id=pr.head_id[h.pi],
        time_s=time_s,
    )
