"""Settings of the simulated scanner and the points it returns.

:class:`ScannerConfig` holds the MX9-like mobile mapping system (heads, rates, range,
noise, intensity and footprint model); :class:`ScanResult` the scanned points with
their labels, material, range, angle, pass and head. :func:`rampgis.synth.scanner.scan`
turns the one into the other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace

import numpy as np

from rampgis.errors import InputDataError

__all__ = ["PATTERNS", "ScannerConfig", "ScanResult"]

#: Scan patterns :class:`ScannerConfig` models.
PATTERNS: tuple[str, ...] = ("x_pair", "multibeam")


@dataclass(frozen=True)
class ScannerConfig:
    """Parameters of the simulated mobile mapping system (lengths in metres).

    Two scan patterns are modelled (``pattern``):

    ``"x_pair"``
        Two 360-degree profile scanners whose vertical scan planes are yawed by
        ``+-head_yaw_deg`` from the cross-track plane: the MX9's X (30 degrees) or a
        pair of perpendicular profilers (45 degrees, as on a Riegl VMX).
    ``"multibeam"``
        One upright head spinning about the vertical at ``profile_rate_hz`` with
        ``beam_count`` lasers fanned ``angular_step_deg`` apart from
        ``beam_min_elev_deg`` up (a Velodyne-style rig): every ``azimuth_step_deg`` all
        beams fire at once in the vertical half-plane of that azimuth, so the ground is
        covered by rings, dense close to the vehicle and sparse far from it.

    Attributes
    ----------
    pattern : {"x_pair", "multibeam"}
        Scan pattern (above).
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
    intensity_max : int
        Full scale of the stored intensity: 65535 (16-bit) or 255 (an 8-bit value
        stored as is, as many multi-beam rigs write it).
    intensity_gain, intensity_offset, intensity_gamma : float
        The receiver's calibration: the normalised intensity ``i`` in [0, 1] is stored
        as ``clip(gain * i + offset, 0, 1) ** gamma`` of full scale.
    beam_count : int
        Lasers of a ``"multibeam"`` head.
    beam_min_elev_deg : float
        Elevation of its lowest beam (negative: below the horizon).
    azimuth_step_deg : float
        Azimuth between two firings of a ``"multibeam"`` head.
    beam_exit_diameter_m, beam_divergence_rad : float
        Beam diameter at the exit and its full-angle divergence: the footprint
        diameter at range ``R`` is ``exit + divergence * R`` (1/e^2, before the
        ``1 / cos(incidence)`` stretch on the surface).
    footprint : bool
        Mix the power over the beam footprint (off: the centre ray only).
    face_cos_factor : float
        Mean ``|cos|`` between a joint-groove wall's normal and the ray's horizontal
        direction (the wall's orientation is not traced: ``2 / pi`` for walls of any
        orientation).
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

    pattern: str = "x_pair"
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
    intensity_max: int = 65535
    intensity_gain: float = 1.0
    intensity_offset: float = 0.0
    intensity_gamma: float = 1.0
    beam_count: int = 32
    beam_min_elev_deg: float = -30.67
    azimuth_step_deg: float = 0.2
    beam_exit_diameter_m: float = 0.007
    beam_divergence_rad: float = 0.0005
    footprint: bool = True
    face_cos_factor: float = 0.6366
    second_pass: bool = False
    second_pass_shift_m: tuple[float, float, float] = (0.004, -0.003, 0.006)
    raster_cell_m: float = 0.05
    march_steps: int = 16
    bisection_steps: int = 8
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
        if self.pattern not in PATTERNS:
            raise InputDataError(
                f"ScannerConfig.pattern must be one of {', '.join(PATTERNS)}, got {self.pattern!r}"
            )
        if not 1 <= self.intensity_max <= 65535:
            raise InputDataError("ScannerConfig.intensity_max must be 1-65535")
        if not (self.intensity_gain > 0 and self.intensity_gamma > 0):
            raise InputDataError("ScannerConfig: intensity_gain and intensity_gamma must be > 0")
        if self.pattern == "multibeam":
            if self.beam_count < 1 or not self.azimuth_step_deg > 0:
                raise InputDataError(
                    "ScannerConfig: a multibeam head needs beam_count >= 1, azimuth_step_deg > 0"
                )
            top = self.beam_min_elev_deg + (self.beam_count - 1) * self.angular_step_deg
            if not -90.0 < self.beam_min_elev_deg < 0.0 or top >= 90.0:
                raise InputDataError(
                    "ScannerConfig: multibeam elevations must lie in (-90, 90) degrees with "
                    "the lowest beam below the horizon"
                )
        if not 1 <= self.intensity_bits <= 16:
            raise InputDataError("ScannerConfig.intensity_bits must be 1-16")
        if self.march_steps < 2 or self.bisection_steps < 1 or self.chunk_rays < 1000:
            raise InputDataError(
                "ScannerConfig: march_steps >= 2, bisection_steps >= 1, chunk_rays >= 1000"
            )

    @property
    def line_spacing_m(self) -> float:
        """Distance driven between two profiles of one head (one revolution)."""
        return round(self.speed_mps / self.profile_rate_hz, 9)

    @property
    def firings_per_revolution(self) -> int:
        """Profiles per revolution of a head: 1 for a profiler, the azimuth steps of a
        multi-beam head."""
        if self.pattern == "multibeam":
            return max(1, int(round(360.0 / self.azimuth_step_deg)))
        return 1

    @property
    def profile_spacing_m(self) -> float:
        """Distance driven between two consecutive profiles of one head."""
        return self.line_spacing_m / self.firings_per_revolution

    def beam_thetas_rad(self) -> np.ndarray:
        """In-plane ray angles from the nadir (radians, positive towards ``e_side``),
        on one uniform lattice of step ``angular_step_deg``."""
        step = np.deg2rad(self.angular_step_deg)
        if self.pattern == "multibeam":
            start = np.deg2rad(90.0 + self.beam_min_elev_deg)
            return start + np.arange(self.beam_count) * step
        th_max = np.deg2rad(90.0 + self.max_elevation_deg)
        return np.arange(-np.floor(th_max / step), np.floor(th_max / step) + 1) * step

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
        Ground material code (``CURB_FACE`` or ``JOINT`` on vertical faces), ``WALL`` on
        building walls, ``200 + ObstacleKind`` on the other obstacles.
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
