"""Training and test worlds: scanner models x street styles x sensor calibrations.

A detector that has seen one scanner and one kind of street fails on the others, so the
synthetic data varies what a real fleet varies. A :class:`World` names a scanner model
(:data:`SCANNER_MODELS`), a street style (:mod:`rampgis.synth.features`) and the ranges
its scans are drawn from: point density on the sidewalk, range noise, the intensity
calibration (gain, offset, gamma; 16-bit, raw 8-bit, or no intensity at all) and how
crowded the street is. :func:`sample_scan` draws one concrete scanner configuration and
obstacle layout from a world; :func:`generate_world_scene` writes a scene of it with
:func:`rampgis.synth.generate.generate_scene`.

Scanner models
--------------
``mx9_x_pair``
    Two profilers whose planes are yawed +-30 degrees (the Trimble MX9's X), 8-bit
    intensity scaled to 16 bits: the world the real Caltrans crops come from.
``perpendicular_pair``
    Two profilers yawed +-45 degrees, i.e. perpendicular planes (a Riegl VMX-style
    butterfly), finer angular step, 16-bit intensity.
``multibeam_32``
    One upright 32-beam spinning head (Velodyne HDL-32-style: beams 1.33 degrees
    apart from -30.67 degrees up, 10 Hz, 0.2 degrees azimuth step), lower on the car,
    noisier ranges, raw 8-bit intensity (0-255): ring patterns, dense next to the
    vehicle, sparse on the far sidewalk.

Point density is set through the vehicle speed and the angular (or azimuth) step: the
density of a profiler goes as ``profile_rate / (speed * angular_step)``, that of a
multi-beam head as ``1 / (speed * azimuth_step)``; :data:`REFERENCE_DENSITY_PTS_M2`
holds each model's density on a ramp at its reference settings (measured, see
``tests/synth/test_worlds.py``).

>>> sorted(SCANNER_MODELS)
['multibeam_32', 'mx9_x_pair', 'perpendicular_pair']
>>> cfg, layout, has_i = sample_scan(WORLDS["multibeam_32-downtown"], np.random.default_rng(0))
>>> cfg.pattern, 100 <= scan_density_pts_m2(cfg) <= 3000
('multibeam', True)
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field, replace

import numpy as np

from rampgis.errors import InputDataError
from rampgis.synth.placement import ObstacleLayout
from rampgis.synth.scan_config import ScannerConfig

__all__ = [
    "SCANNER_MODELS",
    "REFERENCE_DENSITY_PTS_M2",
    "World",
    "WORLDS",
    "scanner_model",
    "scan_density_pts_m2",
    "sample_scan",
    "world",
    "generate_world_scene",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: The scanner models at their reference settings.
SCANNER_MODELS: dict[str, ScannerConfig] = {
    "mx9_x_pair": ScannerConfig(),
    "perpendicular_pair": ScannerConfig(
        head_yaw_deg=45.0,
        profile_rate_hz=250.0,
        angular_step_deg=0.1,
        sensor_height_m=2.8,
        head_separation_m=0.8,
        range_noise_m=0.005,
        intensity_bits=16,
        intensity_per_db=900.0,
        speckle_db=0.7,
        beam_divergence_rad=0.0003,
    ),
    "multibeam_32": ScannerConfig(
        pattern="multibeam",
        profile_rate_hz=10.0,
        angular_step_deg=1.33,
        beam_count=32,
        beam_min_elev_deg=-30.67,
        azimuth_step_deg=0.2,
        sensor_height_m=2.1,
        lane_offset_m=1.6,
        max_range_m=50.0,
        range_noise_m=0.012,
        intensity_bits=8,
        intensity_max=255,
        intensity_per_db=1200.0,
        speckle_db=1.4,
        beam_exit_diameter_m=0.01,
        beam_divergence_rad=0.003,
    ),
}

#: Points per square metre on a ramp at each model's reference settings (10 m/s).
REFERENCE_DENSITY_PTS_M2: dict[str, float] = {
    "mx9_x_pair": 744.0,
    "perpendicular_pair": 1260.0,
    "multibeam_32": 1210.0,
}


def scanner_model(name: str) -> ScannerConfig:
    """The reference configuration of scanner model *name*."""
    try:
        return SCANNER_MODELS[name]
    except KeyError:
        raise InputDataError(
            f"unknown scanner model {name!r}; known: {', '.join(sorted(SCANNER_MODELS))}"
        ) from None


def _model_of(cfg: ScannerConfig) -> str:
    if cfg.pattern == "multibeam":
        return "multibeam_32"
    return "perpendicular_pair" if abs(cfg.head_yaw_deg - 45.0) < 5.0 else "mx9_x_pair"


def scan_density_pts_m2(cfg: ScannerConfig) -> float:
    """Expected ramp-point density of *cfg* (points/m^2), from its model's reference.

    >>> round(scan_density_pts_m2(SCANNER_MODELS["mx9_x_pair"].with_(speed_mps=20.0)))
    372
    """
    name = _model_of(cfg)
    ref = SCANNER_MODELS[name]
    if cfg.pattern == "multibeam":
        ratio = (ref.speed_mps * ref.azimuth_step_deg * ref.profile_rate_hz) / (
            cfg.speed_mps * cfg.azimuth_step_deg * cfg.profile_rate_hz
        )
    else:
        ratio = (cfg.profile_rate_hz * ref.speed_mps * ref.angular_step_deg) / (
            ref.profile_rate_hz * cfg.speed_mps * cfg.angular_step_deg
        )
    return REFERENCE_DENSITY_PTS_M2[name] * ratio


@dataclass(frozen=True)
class World:
    """One synthetic world: what a scanner and a street of it look like.

    Attributes
    ----------
    name
        ``"<scanner>-<style>"`` by convention.
    scanner
        Key of :data:`SCANNER_MODELS`.
    style
        Street style name (:data:`rampgis.synth.features.STREET_STYLES`).
    density_pts_m2
        Ramp-point density range, drawn log-uniform.
    range_noise_m
        Range-noise standard deviation range.
    intensity
        Probabilities of ``("16bit", "8bit", "none")``: the stored intensity is scaled to
        16 bits, raw 8-bit (0-255), or absent (all zero, as a file without intensity).
    gain, offset, gamma
        Ranges of the receiver calibration (:class:`ScannerConfig` ``intensity_*``).
    crowd
        Multiplier range of the car occupancy and pedestrian count.
    ramp_clearance_m
        Range of the clearance obstacles keep from a ramp outline (0: beside it).
    """

    name: str
    scanner: str
    style: str
    density_pts_m2: tuple[float, float] = (150.0, 2500.0)
    range_noise_m: tuple[float, float] = (0.002, 0.015)
    intensity: tuple[float, float, float] = (0.45, 0.45, 0.10)
    gain: tuple[float, float] = (0.7, 1.4)
    offset: tuple[float, float] = (-0.08, 0.08)
    gamma: tuple[float, float] = (0.6, 1.6)
    crowd: tuple[float, float] = (0.5, 1.6)
    ramp_clearance_m: tuple[float, float] = (0.1, 1.2)
    tags: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        scanner_model(self.scanner)
        lo, hi = self.density_pts_m2
        if not 0 < lo <= hi:
            raise InputDataError(f"world {self.name}: density range must be 0 < lo <= hi")
        if not math.isclose(sum(self.intensity), 1.0, abs_tol=1e-6) or min(self.intensity) < 0:
            raise InputDataError(f"world {self.name}: intensity probabilities must sum to 1")


def _worlds() -> dict[str, World]:
    out = {}
    for sc in SCANNER_MODELS:
        for st in ("suburban", "downtown", "residential"):
            out[f"{sc}-{st}"] = World(name=f"{sc}-{st}", scanner=sc, style=st)
        out[f"{sc}-ramp_free"] = World(name=f"{sc}-ramp_free", scanner=sc, style="ramp_free")
    return out


#: The named worlds: every scanner model with every street style (and ramp-free streets).
WORLDS: dict[str, World] = _worlds()


def world(name_or_world: str | World) -> World:
    """Resolve a world name (see :data:`WORLDS`)."""
    if isinstance(name_or_world, World):
        return name_or_world
    try:
        return WORLDS[name_or_world]
    except KeyError:
        raise InputDataError(
            f"unknown world {name_or_world!r}; known: {', '.join(sorted(WORLDS))}"
        ) from None


def sample_scan(
    w: World, rng: np.random.Generator
) -> tuple[ScannerConfig, ObstacleLayout, bool]:
    """Draw a concrete scanner configuration, obstacle layout and whether the file
    keeps its intensity, from world *w*.

    Density is reached through the speed (5-15 m/s) and the angular step of profilers
    (azimuth step of a multi-beam head)."""
    ref = scanner_model(w.scanner)
    lo, hi = w.density_pts_m2
    target = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    speed = float(rng.uniform(5.0, 15.0))
    base = replace(ref, speed_mps=speed)
    scale = scan_density_pts_m2(base) / target  # > 1: coarsen the step
    kind = rng.choice(3, p=np.asarray(w.intensity, dtype=float))
    changes: dict = dict(
        speed_mps=speed,
        range_noise_m=float(rng.uniform(*w.range_noise_m)),
        intensity_gain=float(rng.uniform(*w.gain)),
        intensity_offset=float(rng.uniform(*w.offset)),
        intensity_gamma=float(np.exp(rng.uniform(np.log(w.gamma[0]), np.log(w.gamma[1])))),
    )
    if ref.pattern == "multibeam":
        changes["azimuth_step_deg"] = ref.azimuth_step_deg * scale
    else:
        changes["angular_step_deg"] = ref.angular_step_deg * scale
    if kind == 0:
        changes.update(intensity_bits=max(ref.intensity_bits, 12), intensity_max=65535)
    elif kind == 1:
        changes.update(intensity_bits=8, intensity_max=255)
    cfg = replace(ref, **changes)
    crowd = float(rng.uniform(*w.crowd))
    default = ObstacleLayout()
    layout = replace(
        default,
        car_occupancy=float(min(0.95, default.car_occupancy * crowd)),
        pedestrians_per_100m=default.pedestrians_per_100m * crowd,
        ramp_clearance_m=float(rng.uniform(*w.ramp_clearance_m)),
    )
    return cfg, layout, bool(kind != 2)


def generate_world_scene(
    out_dir: str | os.PathLike,
    w: str | World,
    *,
    seed: int,
    n_tiles: int = 1,
    crs: str = "EPSG:32610",
    progress: bool = False,
    **kwargs,
):
    """Write one scene of world *w* (see :func:`rampgis.synth.generate.generate_scene`,
    which takes the other keywords: ``tile_size_m``, ``rotation_deg``, ``second_pass``);
    the scan settings drawn from the world are stored in its ``ramps.json``."""
    from rampgis.synth.generate import generate_scene

    w = world(w)
    cfg, layout, has_intensity = sample_scan(w, np.random.default_rng([int(seed), 0x3071D]))
    log.info("world %s seed %d: %.0f pts/m2 expected", w.name, seed, scan_density_pts_m2(cfg))
    return generate_scene(
        out_dir,
        n_tiles=n_tiles,
        seed=seed,
        crs=crs,
        scanner=cfg,
        style=w.style,
        obstacle_layout=layout,
        intensity=has_intensity,
        world=w.name,
        progress=progress,
        **kwargs,
    )
