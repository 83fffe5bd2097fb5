"""Parametric curb-ramp designs: one :class:`RampDesign` per synthetic ramp.

A design fixes every dimension and slope of one perpendicular (Caltrans Standard Plan
A88A cases A, D, E: a center ramp between two flares) or diagonal ramp (the same model,
placed at a curb return), together with the gutter, road and sidewalk around it. All
lengths are metres and all slopes fractions (rise over horizontal run).

The ramp frame (docs/design.md): ``origin_xy_m`` is the midpoint of the ramp's bottom edge on
the curb line, ``u_dir`` runs along the curb left -> right as seen from the street facing
the ramp, ``v_dir = (-u_y, u_x)`` points away from the street, z is up. A point is
``origin + s * u + t * v`` with local coordinates ``(s, t)``.

Signs: ``cross_slope``, ``landing_cross_slope`` and ``gutter_slope_along`` are the rise
per metre along ``+u``; ``running_slope``, ``landing_slope``, ``sidewalk_slope`` and
``beyond_slope`` the rise per metre along ``+v``; ``gutter_counter_slope`` and
``road_cross_slope`` the rise per metre going away from the curb into the street
(``-v``), which is positive on a crowned road.

Examples
--------
>>> import numpy as np
>>> d = sample_design(np.random.default_rng(0), ramp_id="r0")
>>> d.kind in ("perpendicular", "diagonal"), d.v_dir == (-d.u_dir[1], d.u_dir[0])
(True, True)
>>> round(d.curb_height_m / 0.0254, 1) >= 5.5
True
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rampgis.errors import InputDataError
from rampgis.units import inches_to_m

__all__ = [
    "RAMP_KINDS",
    "VIOLATION_WEIGHTS",
    "RampDesign",
    "sample_design",
    "to_params_json",
    "design_from_params",
]

#: Kinds of ramp the generator builds.
RAMP_KINDS: tuple[str, ...] = ("perpendicular", "diagonal")

#: Relative frequency of the feature groups a non-compliant draw violates.
VIOLATION_WEIGHTS: dict[str, float] = {
    "A": 0.24,  # running slope
    "B": 0.14,  # cross slope
    "C": 0.14,  # width
    "D": 0.08,  # left flare
    "E": 0.08,  # right flare
    "F": 0.05,  # gutter along the curb
    "G": 0.05,  # gutter counter slope
    "H": 0.04,  # road cross slope
    "I": 0.05,  # landing cross slope
    "J": 0.05,  # landing slope
    "L": 0.08,  # landing depth
}

# Slope ranges (fractions) as (compliant, violating) pairs; compliant ranges stay inside
# the Caltrans limits of rampgis/rules/caltrans.toml, violating ones clearly outside.
_RANGES: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "running_slope": ((0.050, 0.0765), (0.079, 0.110)),
    "cross_slope": ((0.0, 0.0165), (0.018, 0.032)),
    "flare_slope": ((0.050, 0.091), (0.094, 0.120)),
    "landing_slope": ((0.0, 0.0165), (0.018, 0.030)),
    "landing_cross_slope": ((0.0, 0.0165), (0.018, 0.032)),
    "gutter_slope_along": ((0.0, 0.0165), (0.018, 0.035)),
    "gutter_counter_slope": ((0.020, 0.051), (0.054, 0.085)),
    "road_cross_slope": ((0.010, 0.051), (0.054, 0.070)),
}
# Length ranges in inches as (compliant, violating) pairs.
_RANGES_IN: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "width": ((50.0, 60.0), (45.0, 49.5)),
    "landing_depth": ((50.5, 110.0), (36.0, 49.0)),
}


def _vec2(v, what: str, *, unit: bool) -> tuple[float, float]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (2,) or not np.isfinite(a).all():
        raise InputDataError(f"RampDesign.{what} must be a finite 2-vector, got {v!r}")
    if not unit:
        return (float(a[0]), float(a[1]))
    n = float(np.hypot(a[0], a[1]))
    if n < 1e-9:
        raise InputDataError(f"RampDesign.{what} must not be the zero vector")
    return (float(a[0]) / n, float(a[1]) / n)


@dataclass(frozen=True)
class RampDesign:
    """Every designed dimension of one curb ramp and its surroundings (metres, fractions).

    Derived geometry (run length, flare lengths, corners) lives in
    :class:`rampgis.synth.ramp_model.RampModel`; the designed form values in
    :func:`rampgis.synth.truth.ramp_truth`.

    Attributes
    ----------
    ramp_id : str
    kind : {"perpendicular", "diagonal"}
    origin_xy_m : (float, float)
        Midpoint of the bottom edge on the curb line, scene metres.
    u_dir : (float, float)
        Unit vector along the curb, left -> right seen from the street (normalised here).
    width_m : float
        Center-ramp width (bottom and top edges).
    running_slope, cross_slope : float
        Center-ramp slope along ``+v`` and along ``+u``.
    flare_slope_left, flare_slope_right : float
        Positive slope of each flare along the curb line, P4 -> P5 and P3 -> P6.
    curb_height_m : float
        Curb reveal above the flow line at the origin.
    landing_depth_m, landing_width_m : float
        Depth (along v, from the top edge to the slope break) and width (along u,
        centred on the ramp, at least ``width_m``) of the top landing.
    landing_slope, landing_cross_slope : float
    gutter_width_m, gutter_slope_along, gutter_counter_slope, road_cross_slope : float
        Gutter pan in front of the curb (F, G) and the road beyond it (H).
    sidewalk_slope : float
        Sidewalk slope along ``+v`` beside the ramp (its slope along u is the gutter's).
    beyond_slope : float
        Slope along ``+v`` of the strip beyond the landing's slope break.
    beyond_material : {"soil", "concrete"}
        Surface beyond the break: a planter strip or a steeper walk.
    has_dws : bool
    dws_depth_m, dws_width_m : float
        Detectable warning surface at the bottom of the center ramp, centred on it.
    warp_amplitude_m : float
        Peak non-planarity of the center ramp and landing (zero on their edges).
    flare_bulge_left_m, flare_bulge_right_m : float
        Outward bulge (along u) of each flare's curved outer edge at mid-length.
    joint_spacing_m : float
        Spacing of the transverse sidewalk joints.
    origin_z_m : float
        Elevation of the flow line (gutter at the curb line) at the origin.
    """

    ramp_id: str
    kind: str
    origin_xy_m: tuple[float, float]
    u_dir: tuple[float, float]
    width_m: float
    running_slope: float
    cross_slope: float
    flare_slope_left: float
    flare_slope_right: float
    curb_height_m: float
    landing_depth_m: float
    landing_width_m: float
    landing_slope: float
    landing_cross_slope: float
    gutter_width_m: float
    gutter_slope_along: float
    gutter_counter_slope: float
    road_cross_slope: float
    sidewalk_slope: float
    beyond_slope: float
    beyond_material: str
    has_dws: bool
    dws_depth_m: float
    dws_width_m: float
    warp_amplitude_m: float = 0.0
    flare_bulge_left_m: float = 0.0
    flare_bulge_right_m: float = 0.0
    joint_spacing_m: float = 1.5
    origin_z_m: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "origin_xy_m", _vec2(self.origin_xy_m, "origin_xy_m", unit=False))
        set_(self, "u_dir", _vec2(self.u_dir, "u_dir", unit=True))
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if isinstance(val, float | int) and not isinstance(val, bool):
                if not math.isfinite(val):
                    raise InputDataError(f"RampDesign.{f.name} must be finite, got {val}")
                set_(self, f.name, float(val))
        set_(self, "has_dws", bool(self.has_dws))
        problems = []
        if self.kind not in RAMP_KINDS:
            problems.append(f"kind must be one of {RAMP_KINDS}, got {self.kind!r}")
        if self.beyond_material not in ("soil", "concrete"):
            problems.append(f"beyond_material must be 'soil' or 'concrete', got "
                            f"{self.beyond_material!r}")
        for name in ("width_m", "curb_height_m", "landing_depth_m", "gutter_width_m",
                     "joint_spacing_m"):
            if getattr(self, name) <= 0:
                problems.append(f"{name} must be > 0")
        if self.landing_width_m < self.width_m:
            problems.append("landing_width_m must be at least width_m")
        if self.running_slope - self.sidewalk_slope < 0.01:
            problems.append("running_slope must exceed sidewalk_slope by at least 0.01 "
                            "(the ramp must climb to the sidewalk)")
        if self.flare_slope_left + self.gutter_slope_along < 0.005:
            problems.append("flare_slope_left + gutter_slope_along must be >= 0.005")
        if self.flare_slope_right - self.gutter_slope_along < 0.005:
            problems.append("flare_slope_right - gutter_slope_along must be >= 0.005")
        if self.has_dws and not (0 < self.dws_width_m <= self.width_m + 1e-9):
            problems.append("dws_width_m must be in (0, width_m]")
        if self.has_dws and self.dws_depth_m <= 0:
            problems.append("dws_depth_m must be > 0")
        if min(self.flare_bulge_left_m, self.flare_bulge_right_m, self.warp_amplitude_m) < 0:
            problems.append("bulges and warp amplitude must be >= 0")
        if problems:
            raise InputDataError(f"ramp design {self.ramp_id!r}: " + "; ".join(problems))

    @property
    def v_dir(self) -> tuple[float, float]:
        """Unit vector away from the street: ``u`` turned 90 degrees counter-clockwise."""
        return (-self.u_dir[1], self.u_dir[0])


def _draw(rng: np.random.Generator, key: str, violate: bool, *, signed: bool) -> float:
    lo, hi = _RANGES[key][1 if violate else 0]
    val = float(rng.uniform(lo, hi))
    if signed and rng.random() < 0.5:
        val = -val
    return val


def _draw_in(rng: np.random.Generator, key: str, violate: bool) -> float:
    lo, hi = _RANGES_IN[key][1 if violate else 0]
    return float(inches_to_m(rng.uniform(lo, hi)))


def sample_design(
    rng: np.random.Generator,
    *,
    kind: str | None = None,
    ramp_id: str = "ramp",
    origin_xy_m: tuple[float, float] = (0.0, 0.0),
    u_dir: tuple[float, float] = (1.0, 0.0),
    origin_z_m: float = 0.0,
    noncompliant_rate: float = 1.0 / 3.0,
    overrides: Mapping[str, Any] | None = None,
) -> RampDesign:
    """Draw a random ramp design, compliant or clearly violating some Caltrans limits.

    With probability *noncompliant_rate* the draw picks one or two feature groups
    (weights :data:`VIOLATION_WEIGHTS`) and draws them from ranges clearly outside the
    Caltrans limit; every other value comes from a range inside the limits (ranges in
    the module source: running slope 5-7.65 % or 7.9-11 %, cross slope 0-1.65 % or
    1.8-3.2 %, width 50-60 in or 45-49.5 in, flare slopes 5-9.1 % or 9.4-12 %, landing
    depth 50.5-110 in or 36-49 in, curb 5.5-6.5 in). A compliant draw can still come out
    non-compliant after *overrides* or a warp; the truth decides.

    Parameters
    ----------
    rng
        The only source of randomness; the same generator state gives the same design.
    kind
        ``"perpendicular"`` or ``"diagonal"``; drawn (70 / 30) when ``None``.
    ramp_id, origin_xy_m, u_dir, origin_z_m
        Placement (see :class:`RampDesign`).
    noncompliant_rate
        Probability of a deliberately non-compliant draw.
    overrides
        Field values replacing the drawn ones after drawing (so the random stream does
        not depend on them), e.g. the street's gutter and road slopes.

    Returns
    -------
    RampDesign
    """
    if kind is not None and kind not in RAMP_KINDS:
        raise InputDataError(f"kind must be one of {RAMP_KINDS} or None, got {kind!r}")
    if not 0.0 <= noncompliant_rate <= 1.0:
        raise InputDataError(f"noncompliant_rate must be in [0, 1], got {noncompliant_rate}")
    drawn_kind = "perpendicular" if rng.random() < 0.7 else "diagonal"
    violate: set[str] = set()
    if rng.random() < noncompliant_rate:
        groups = list(VIOLATION_WEIGHTS)
        p = np.array([VIOLATION_WEIGHTS[g] for g in groups])
        k = 1 if rng.random() < 0.7 else 2
        violate = {str(g) for g in rng.choice(groups, size=k, replace=False, p=p / p.sum())}

    width = _draw_in(rng, "width", "C" in violate)
    running = _draw(rng, "running_slope", "A" in violate, signed=False)
    cross = _draw(rng, "cross_slope", "B" in violate, signed=True)
    flare_l = _draw(rng, "flare_slope", "D" in violate, signed=False)
    flare_r = _draw(rng, "flare_slope", "E" in violate, signed=False)
    curb = float(inches_to_m(np.clip(rng.normal(6.0, 0.2), 5.5, 6.5)))
    landing_depth = _draw_in(rng, "landing_depth", "L" in violate)
    landing_width = width + float(rng.uniform(0.3, 1.5))
    landing_slope = abs(_draw(rng, "landing_slope", "J" in violate, signed=False))
    if rng.random() < 0.15:
        landing_slope = -landing_slope
    landing_cross = _draw(rng, "landing_cross_slope", "I" in violate, signed=True)
    gutter_w = float(rng.uniform(0.45, 0.75))
    f_along = _draw(rng, "gutter_slope_along", "F" in violate, signed=True)
    g_counter = _draw(rng, "gutter_counter_slope", "G" in violate, signed=False)
    h_road = _draw(rng, "road_cross_slope", "H" in violate, signed=False)
    sidewalk = float(np.clip(abs(landing_slope) + rng.normal(0.0, 0.004), 0.003, 0.02))
    jump = float(rng.uniform(0.03, 0.08))
    beyond = landing_slope + (jump if rng.random() < 0.7 else -jump)
    beyond_material = "soil" if rng.random() < 0.6 else "concrete"
    has_dws = bool(rng.random() < 0.75)
    dws_depth = float(inches_to_m(rng.uniform(35.9, 37.0)))
    dws_width = max(width - float(inches_to_m(rng.uniform(0.0, 2.0))), 0.5 * width)
    warp = float(rng.uniform(0.002, 0.006)) if rng.random() < 0.3 else 0.0
    bulge_l = float(rng.uniform(0.03, 0.15)) if rng.random() < 0.3 else 0.0
    bulge_r = float(rng.uniform(0.03, 0.15)) if rng.random() < 0.3 else 0.0
    joints = float(rng.uniform(1.2, 1.8))

    kw: dict[str, Any] = dict(
        ramp_id=ramp_id, kind=kind or drawn_kind, origin_xy_m=origin_xy_m, u_dir=u_dir,
        width_m=width, running_slope=running, cross_slope=cross,
        flare_slope_left=flare_l, flare_slope_right=flare_r, curb_height_m=curb,
        landing_depth_m=landing_depth, landing_width_m=landing_width,
        landing_slope=landing_slope, landing_cross_slope=landing_cross,
        gutter_width_m=gutter_w, gutter_slope_along=f_along,
        gutter_counter_slope=g_counter, road_cross_slope=h_road, sidewalk_slope=sidewalk,
        beyond_slope=beyond, beyond_material=beyond_material, has_dws=has_dws,
        dws_depth_m=dws_depth, dws_width_m=dws_width, warp_amplitude_m=warp,
        flare_bulge_left_m=bulge_l, flare_bulge_right_m=bulge_r, joint_spacing_m=joints,
        origin_z_m=origin_z_m,
    )
    if overrides:
        unknown = set(overrides) - set(kw)
        if unknown:
            raise InputDataError(f"unknown RampDesign fields in overrides: {sorted(unknown)}")
        kw.update(overrides)
        overridden = set(overrides)
    else:
        overridden = set()
    # Keep the flares buildable whatever the gutter grade (see the RampDesign checks).
    f_along = float(kw["gutter_slope_along"])
    if "flare_slope_left" not in overridden:
        kw["flare_slope_left"] = max(kw["flare_slope_left"], 0.01 - f_along)
    if "flare_slope_right" not in overridden:
        kw["flare_slope_right"] = max(kw["flare_slope_right"], 0.01 + f_along)
    if "sidewalk_slope" not in overridden:
        kw["sidewalk_slope"] = min(kw["sidewalk_slope"], kw["running_slope"] - 0.03)
    if "landing_width_m" not in overridden:
        kw["landing_width_m"] = max(kw["landing_width_m"], kw["width_m"])
    if "dws_width_m" not in overridden:
        kw["dws_width_m"] = min(kw["dws_width_m"], kw["width_m"])
    d = RampDesign(**kw)
    return d


def to_params_json(design: RampDesign) -> dict:
    """The design as a JSON-serialisable dict (plain floats, lists, str, bool).

    >>> import json, numpy as np
    >>> d = sample_design(np.random.default_rng(1))
    >>> design_from_params(json.loads(json.dumps(to_params_json(d)))) == d
    True
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(design):
        val = getattr(design, f.name)
        out[f.name] = list(val) if isinstance(val, tuple) else val
    return out


def design_from_params(params: Mapping[str, Any]) -> RampDesign:
    """Inverse of :func:`to_params_json`."""
    names = {f.name for f in dataclasses.fields(RampDesign)}
    unknown = set(params) - names
    if unknown:
        raise InputDataError(f"unknown ramp design parameters: {sorted(unknown)}")
    kw = dict(params)
    for key in ("origin_xy_m", "u_dir"):
        if key in kw:
            kw[key] = tuple(kw[key])
    return RampDesign(**kw)
