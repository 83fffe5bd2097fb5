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

the first hit wins, so cars, poles, trees and pedestrians cast occlusion shadows.
Density falls with range by construction, range noise is added along the ray, and the
16-bit intensity follows a log-reflectance model (material reflectance, incidence angle,
residual range falloff, speckle) quantised to 8 bits x 257 like the real crops.

Examples
--------
>>> cfg = ScannerConfig(second_pass=True)
>>> cfg.line_spacing_m
0.08
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace

import numpy as np

from rampgis.errors import InputDataError
from rampgis.synth.obstacles import (
    OBSTACLE_CLASS,
    OBSTACLE_MATERIAL,
    OBSTACLE_REFLECTANCE,
    Obstacle,
    ObstacleKind,
)
from rampgis.synth.raycast import HeightRaster, intersect_heightfield
from rampgis.synth.trajectory import (
    GROUND_THETA_MAX,
    Profiles,
    distance_to_box,
    drive_profiles,
    ground_window,
    ragged_indices,
    ray_geometry,
)

__all__ = ["ScannerConfig", "ScanResult", "scan"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


@dataclass(frozen=True)
class ScannerConfig:
    """Parameters of the simulated mobile mapping system (lengths in metres).

    Attributes
    ----------
    speed_mps : float
        Vehicle speed.
    profile_rate_hz : float
        Profiles (mirror revolutions) per second of each head.
    angular_step_deg : float
        Angle between consecutive rays of one profile.
    sensor_height_m : float
        Height of the scanner heads above the road.
    head_yaw_deg : float
        Each head's scan plane is turned by +- this angle from the cross-track plane
        (the MX9's X pattern).
    head_separation_m : float
        Lateral distance between the two heads.
    lane_offset_m : float
        Distance of the vehicle path to the right of the road centreline.
    min_range_m, max_range_m : float
        Ranges outside these give no return.
    max_elevation_deg : float
        Rays up to this elevation above the horizon are traced (they can only hit
        obstacles: poles, tree crowns).
    range_noise_m : float
        Standard deviation of the range error along the ray.
    roll_jitter_deg : float
        Amplitude of the slow vehicle roll (makes scan lines wave slightly).
    intensity_ref : float
        16-bit intensity of a surface of reflectance ``reflectance_ref`` hit at normal
        incidence from ``range_ref_m``.
    reflectance_ref : float
        Reflectance that maps to ``intensity_ref``.
    intensity_per_db : float
        16-bit intensity units per dB of received power (the scanner's log scale).
    incidence_exponent : float
        Received power goes as ``cos(incidence) ** incidence_exponent``.
    range_exponent : float
        Residual power falloff ``range ** -range_exponent`` after the scanner's range
        correction.
    range_ref_m : float
        Range at which the range term is 0 dB.
    speckle_db : float
        Standard deviation of the per-return speckle, dB.
    speckle_db_extra_dark : float
        Extra speckle (dB) per dB a surface is darker than ``reflectance_ref``
        (dark aggregate surfaces such as asphalt are more heterogeneous).
    intensity_bits : int
        Effective resolution of the intensity (8: values are multiples of 257).
    obstacle_cos_incidence : float
        Incidence cosine assumed for obstacle returns (their normals are not traced).
    second_pass : bool
        Drive every trajectory a second time in the other direction (other lane).
    second_pass_shift_m : tuple of float
        Misregistration of the second pass (GNSS/IMU drift between passes).
    raster_cell_m : float
        Cell of the height raster used to bracket ray-ground crossings.
    march_steps, bisection_steps : int
        Ray-marching samples per bracket and bisection iterations on the exact heights.
    chunk_rays : int
        Rays traced at once (bounds memory: about 200 bytes per ray).
    """

    speed_mps: float = 10.0
    profile_rate_hz: float = 125.0
    angular_step_deg: float = 0.1
    sensor_height_m: float = 2.6
    head_yaw_deg: float = 30.0
    head_separation_m: float = 0.5
    lane_offset_m: float = 1.8
    min_range_m: float = 1.5
    max_range_m: float = 40.0
    max_elevation_deg: float = 60.0
    range_noise_m: float = 0.003
    roll_jitter_deg: float = 0.03
    intensity_ref: float = 20250.0
    reflectance_ref: float = 0.35
    intensity_per_db: float = 600.0
    incidence_exponent: float = 0.35
    range_exponent: float = 0.35
    range_ref_m: float = 8.0
    speckle_db: float = 0.9
    speckle_db_extra_dark: float = 0.6
    intensity_bits: int = 8
    obstacle_cos_incidence: float = 0.7
    second_pass: bool = False
    second_pass_shift_m: tuple[float, float, float] = (0.004, -0.003, 0.006)
    raster_cell_m: float = 0.05
    march_steps: int = 16
    bisection_steps: int = 10
    chunk_rays: int = 250_000

    def __post_init__(self) -> None:
        positive = (
            "speed_mps",
            "profile_rate_hz",
            "angular_step_deg",
            "sensor_height_m",
            "max_range_m",
            "raster_cell_m",
            "intensity_per_db",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputDataError(
                    f"ScannerConfig.{name} must be positive, got {getattr(self, name)}"
                )
        if not 0 <= self.min_range_m < self.max_range_m:
            raise InputDataError("ScannerConfig: need 0 <= min_range_m < max_range_m")
        if not 1 <= self.intensity_bits <= 16:
            raise InputDataError("ScannerConfig.intensity_bits must be 1-16")
        if self.march_steps < 2 or self.bisection_steps < 1 or self.chunk_rays < 1000:
            raise InputDataError(
                "ScannerConfig: march_steps >= 2, bisection_steps >= 1, chunk_rays >= 1000"
            )

    @property
    def line_spacing_m(self) -> float:
        """Distance driven between two profiles of one head."""
        return round(self.speed_mps / self.profile_rate_hz, 9)

    def with_(self, **changes) -> ScannerConfig:
        """A copy with some fields changed."""
        return replace(self, **changes)


@dataclass
class ScanResult:
    """The returns of one scan (one row per point).

    Attributes
    ----------
    xyz_m : (n, 3) float64
        Point coordinates in scene metres.
    intensity : (n,) uint16
    classification : (n,) uint8
        ``scene.surface_info`` labels on the ground (2, or 120-125 on ramps) and
        :data:`~rampgis.synth.obstacles.OBSTACLE_CLASS` codes on obstacles.
    material : (n,) uint8
        Ground material code, or ``200 + ObstacleKind`` on obstacles.
    obstacle_kind : (n,) uint8
        0 on the ground, else the :class:`~rampgis.synth.obstacles.ObstacleKind`.
    range_m : (n,) float32
    scan_angle_deg : (n,) float32
        Ray angle in the scan plane from the nadir (positive to the right).
    pass_id, head_id : (n,) uint8
    time_s : (n,) float64
        Time of the return since the start of its pass.
    """

    xyz_m: np.ndarray
    intensity: np.ndarray
    classification: np.ndarray
    material: np.ndarray
    obstacle_kind: np.ndarray
    range_m: np.ndarray
    scan_angle_deg: np.ndarray
    pass_id: np.ndarray
    head_id: np.ndarray
    time_s: np.ndarray
    stats: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.xyz_m)

    def subset(self, mask: np.ndarray) -> ScanResult:
        """The points selected by a boolean mask or index array."""
        kw = {f.name: getattr(self, f.name)[mask] for f in fields(self) if f.name != "stats"}
        return ScanResult(**kw, stats=dict(self.stats))

    @classmethod
    def concatenate(cls, parts: Sequence[ScanResult]) -> ScanResult:
        """One result from several (empty input gives an empty result)."""
        if not parts:
            return cls.empty()
        kw = {
            f.name: np.concatenate([getattr(p, f.name) for p in parts])
            for f in fields(cls)
            if f.name != "stats"
        }
        stats: dict = {}
        for p in parts:
            for k, v in p.stats.items():
                stats[k] = stats.get(k, 0) + v
        return cls(**kw, stats=stats)

    @classmethod
    def empty(cls) -> ScanResult:
        """A result with no points."""
        return cls(
            xyz_m=np.zeros((0, 3)),
            intensity=np.zeros(0, np.uint16),
            classification=np.zeros(0, np.uint8),
            material=np.zeros(0, np.uint8),
            obstacle_kind=np.zeros(0, np.uint8),
            range_m=np.zeros(0, np.float32),
            scan_angle_deg=np.zeros(0, np.float32),
            pass_id=np.zeros(0, np.uint8),
            head_id=np.zeros(0, np.uint8),
            time_s=np.zeros(0),
        )


# --------------------------------------------------------------------------- scanning


def _first_hits(g_ids, g_t, ob_ids, ob_t, ob_kind):
    """Merge ground and obstacle hits (both sorted by ray id): the nearer one wins.

    Returns ray ids, distances, obstacle kinds (0: ground) and, for ground hits, the
    index into the ground arrays (-1 for obstacle hits).
    """
    g_idx = np.flatnonzero(np.isfinite(g_t))
    ids, t = g_ids[g_idx], g_t[g_idx]
    kind = np.zeros(len(ids), np.uint8)
    if len(ob_ids) == 0:
        return ids, t, kind, g_idx
    pos = np.minimum(np.searchsorted(ids, ob_ids), max(len(ids) - 1, 0))
    match = (ids[pos] == ob_ids) if len(ids) else np.zeros(len(ob_ids), bool)
    pm = pos[match]
    nearer = ob_t[match] < t[pm]
    t[pm[nearer]] = ob_t[match][nearer]
    kind[pm[nearer]] = ob_kind[match][nearer]
    g_idx[pm[nearer]] = -1
    rest = ~match
    return (
        np.concatenate([ids, ob_ids[rest]]),
        np.concatenate([t, ob_t[rest]]),
        np.concatenate([kind, ob_kind[rest]]),
        np.concatenate([g_idx, np.full(int(rest.sum()), -1)]),
    )


def _obstacle_hits(
    prof: Profiles,
    obstacles: Sequence[Obstacle],
    thetas: np.ndarray,
    cfg: ScannerConfig,
    rng: np.random.Generator,
):
    """Rays of the chunk that hit an obstacle: flat ray ids, distances, kinds."""
    n_a = len(thetas)
    step = np.deg2rad(cfg.angular_step_deg)
    ids, ts, kinds = [], [], []
    for ob in obstacles:
        c, r = ob.center, ob.radius
        rel = c[None, :] - prof.pos
        dist_plane = np.einsum("ij,ij->i", rel, prof.normal)
        reach = np.linalg.norm(rel, axis=1) - r
        near = np.flatnonzero((np.abs(dist_plane) < r) & (reach < cfg.max_range_m))
        if len(near) == 0:
            continue
        rel_n = rel[near]
        a = -rel_n[:, 2]  # along e_down
        b = np.einsum("ij,ij->i", rel_n, prof.e_side[near])
        phi = np.arctan2(b, a) - prof.roll[near]
        rho = np.hypot(a, b)
        slice_r = np.sqrt(np.maximum(r * r - dist_plane[near] ** 2, 0.0))
        half = np.where(
            rho > slice_r, np.arcsin(np.minimum(slice_r / np.maximum(rho, 1e-9), 1.0)), np.pi
        )
        i0 = np.clip(np.floor((phi - half - thetas[0]) / step).astype(np.int64) - 1, 0, n_a)
        i1 = np.clip(np.ceil((phi + half - thetas[0]) / step).astype(np.int64) + 2, 0, n_a)
        rows, ai = ragged_indices(i0, i1)
        if len(ai) == 0:
            continue
        pi = near[rows]
        o, d = ray_geometry(prof, pi, thetas[ai], cfg)
        t = ob.intersect(o, d, rng=rng)
        hit = np.isfinite(t) & (t <= cfg.max_range_m)
        ids.append(pi[hit] * n_a + ai[hit])
        ts.append(t[hit])
        kinds.append(np.full(int(hit.sum()), int(ob.kind), np.uint8))
    if not ids:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.uint8)
    ids_a, ts_a, kinds_a = np.concatenate(ids), np.concatenate(ts), np.concatenate(kinds)
    order = np.lexsort((ts_a, ids_a))
    ids_a, ts_a, kinds_a = ids_a[order], ts_a[order], kinds_a[order]
    first = np.concatenate([[True], ids_a[1:] != ids_a[:-1]]) if len(ids_a) else np.zeros(0, bool)
    return ids_a[first], ts_a[first], kinds_a[first]


def _intensity(
    reflectance: np.ndarray,
    cos_inc: np.ndarray,
    range_m: np.ndarray,
    cfg: ScannerConfig,
    rng: np.random.Generator,
) -> np.ndarray:
    """16-bit intensity from reflectance, incidence and range (log model + speckle)."""
    refl_db = 10.0 * np.log10(np.maximum(reflectance, 1e-4) / cfg.reflectance_ref)
    p_db = (
        refl_db
        + 10.0 * cfg.incidence_exponent * np.log10(np.clip(cos_inc, 0.02, 1.0))
        - 10.0 * cfg.range_exponent * np.log10(np.maximum(range_m, 0.5) / cfg.range_ref_m)
    )
    sigma = cfg.speckle_db + cfg.speckle_db_extra_dark * np.maximum(-refl_db, 0.0)
    p_db = p_db + sigma * rng.standard_normal(len(p_db))
    raw = cfg.intensity_ref + cfg.intensity_per_db * p_db
    q = 65535.0 / (2**cfg.intensity_bits - 1)
    return (np.clip(np.rint(raw / q), 0, 2**cfg.intensity_bits - 1) * q).round().astype(np.uint16)


def _surface_of(scene):
    """``xy -> (z, material, label)`` of *scene*, in one call when it offers ``evaluate``."""
    evaluate = getattr(scene, "evaluate", None)
    if callable(evaluate):
        return evaluate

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
        A street scene: ``trajectories``, ``height_m(xy)``, ``surface_info(xy)``,
        ``bounds_m``.
    config
        Scanner parameters (default :class:`ScannerConfig`).
    rng
        The only source of randomness (trajectory phase, jitter, noise, speckle).
    bounds_m
        ``(xmin, ymin, xmax, ymax)``: keep returns with ``xmin <= x < xmax`` and
        ``ymin <= y < ymax`` (a tile). Default: the scene bounds.
    obstacles
        Occluders from :func:`~rampgis.synth.obstacles.place_obstacles`.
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
    raster = HeightRaster.from_heights(scene.height_m, bounds, cfg.raster_cell_m)
    z_lo = float(raster.z.min())
    step = np.deg2rad(cfg.angular_step_deg)
    th_max = np.deg2rad(90.0 + cfg.max_elevation_deg)
    thetas = np.arange(-np.floor(th_max / step), np.floor(th_max / step) + 1) * step
    n_a = len(thetas)
    per_chunk = max(1, cfg.chunk_rays // int(np.sum(np.abs(thetas) <= GROUND_THETA_MAX)))
    # obstacles that can occlude or be seen in this tile
    obs = [
        o
        for o in obstacles
        if distance_to_box(o.center[None, :2], bounds)[0] <= cfg.max_range_m + o.radius
    ]
    parts: list[ScanResult] = []
    n_rays = 0
    xmin, ymin, xmax, ymax = bounds
    z_hi = float(raster.z.max())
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
        margin = 0.5
        cand = (
            ok
            & (t_guess <= cfg.max_range_m + 0.5)
            & (t_guess >= cfg.min_range_m - 0.5)
            & (g_xy[:, 0] >= xmin - margin)
            & (g_xy[:, 0] < xmax + margin)
            & (g_xy[:, 1] >= ymin - margin)
            & (g_xy[:, 1] < ymax + margin)
        )
        ob_ids, ob_t, ob_kind = _obstacle_hits(pr, obs, thetas, cfg, rng)
        flat_ids = pi * n_a + ai  # sorted, unique
        if len(ob_ids):
            # skip ground tracing for rays an obstacle stops well before the ground
            pos = np.minimum(np.searchsorted(ob_ids, flat_ids), len(ob_ids) - 1)
            blocked = (ob_ids[pos] == flat_ids) & (ob_t[pos] < t_guess - 1.0 / safe_down)
            cand &= ~blocked
        gi = np.flatnonzero(cand)
        n_rays += len(gi)
        t_g, mat_g, lab_g = intersect_heightfield(
            o[gi],
            d[gi],
            raster,
            surface,
            march_steps=cfg.march_steps,
            bisection_steps=cfg.bisection_steps,
        )
        ids, t, kind, g_idx = _first_hits(flat_ids[gi], t_g, ob_ids, ob_t, ob_kind)
        keep = (t >= cfg.min_range_m) & (t <= cfg.max_range_m)
        ids, t, kind, g_idx = ids[keep], t[keep], kind[keep], g_idx[keep]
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
        inside = (hit[:, 0] >= xmin) & (hit[:, 0] < xmax) & (hit[:, 1] >= ymin) & (hit[:, 1] < ymax)
        if not inside.any():
            continue
        sel = np.flatnonzero(inside)
        gsel = g_idx[sel]
        on_ground = gsel >= 0
        mat = np.zeros(len(sel), np.uint8)
        lab = np.zeros(len(sel), np.uint8)
        mat[on_ground] = mat_g[gsel[on_ground]]
        lab[on_ground] = lab_g[gsel[on_ground]]
        hits = _Hits(rpi[sel], rai[sel], ro[sel], rd[sel], hit[sel], t[sel], kind[sel], mat, lab)
        parts.append(_returns(cfg, pr, thetas, hits, raster, lut, rng))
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


def _returns(cfg, pr: Profiles, thetas, h: _Hits, raster, lut, rng) -> ScanResult:
    """Classification, range noise and intensity of the kept hits of one chunk."""
    n = len(h.t)
    on_ground = h.kind == 0
    cls = h.label.copy()
    mat = h.material.copy()
    refl = lut[mat]
    cos_inc = np.full(n, cfg.obstacle_cos_incidence)
    if on_ground.any():
        nrm = raster.normals(h.xyz[on_ground, :2])
        cos_inc[on_ground] = np.abs(np.einsum("ij,ij->i", nrm, h.d[on_ground]))
    for k in ObstacleKind:
        sel = h.kind == int(k)
        cls[sel] = OBSTACLE_CLASS[k]
        mat[sel] = OBSTACLE_MATERIAL[k]
        refl[sel] = OBSTACLE_REFLECTANCE[k]
    t_noisy = h.t + cfg.range_noise_m * rng.standard_normal(n)
    xyz = h.o + t_noisy[:, None] * h.d
    pass_id = pr.pass_id[h.pi]
    if cfg.second_pass:
        xyz[pass_id == 1] += np.asarray(cfg.second_pass_shift_m)
    inten = _intensity(refl, cos_inc, h.t, cfg, rng)
    theta = thetas[h.ai]
    time_s = pr.time_s[h.pi] + (theta + np.pi) / (2 * np.pi) / cfg.profile_rate_hz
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
