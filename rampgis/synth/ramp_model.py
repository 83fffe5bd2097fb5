"""Analytic surfaces of one curb ramp and its surroundings, in the ramp frame.

:class:`RampModel` turns a :class:`~rampgis.synth.design.RampDesign` into a height
field over the whole plane, with a material and a label per location. Local
coordinates ``(s, t)`` are metres along ``u`` and ``v`` from the design origin (the
bottom-edge midpoint on the curb line); heights are absolute (``origin_z_m`` added).

Regions (``t`` < 0 is the street side):

* road, ``t < -gutter_width``: ``F s + G g + H (-t - g)``;
* gutter pan, ``-g <= t < 0``: ``F s - G t`` (labelled 125 across the ramp width);
* center ramp, ``|s| <= W/2, 0 <= t <= Lr``: ``b s + a t`` plus the warp; its bottom
  ``dws_depth`` by ``dws_width`` is the detectable warning surface (dome relief);
* flares: triangles P5-P4-P1 and P3-P6-P2, planes through their corners (slope
  ``-dl`` / ``dr`` along u and ``a`` along v), the outer edge optionally bulged;
* landing, ``|s| <= Wl/2, Lr < t <= Lr + Ld``: ``z_top + I s + J (t - Lr)`` plus warp;
* beyond the slope break, ``t > Lr + Ld``: the landing's end line continued at
  ``beyond_slope`` (planter soil or steeper walk);
* sidewalk elsewhere: ``h + F s + c t``, a curb step of ``h`` above the gutter.

The run length ``Lr = h / (a - c)`` puts the top-edge midpoint on the sidewalk plane;
flare lengths follow from the flare slopes along the curb line.

Micro relief (``relief=True``): truncated domes 5 mm high on a 60 mm grid on the
warning surface, and joint grooves (12 mm wide, 8 mm deep, material ``JOINT``) on the
visual edges of the components and across the sidewalk every ``joint_spacing_m``.
The designed ("truth") surfaces are those without micro relief.

>>> from rampgis.synth.design import sample_design
>>> import numpy as np
>>> m = RampModel.from_design(sample_design(np.random.default_rng(3)))
>>> s5, _ = m.corners_st["P5"]
>>> z = m.height_local(np.array([s5 - 0.5]), np.array([0.01]), relief=False)[0]
>>> bool(abs(z - m.design.origin_z_m - m.design.curb_height_m) < 0.02)
True
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from rampgis.synth.design import RampDesign
from rampgis.synth.materials import GROUND, Material

__all__ = [
    "Region",
    "REGION_LABEL",
    "REGION_MATERIAL",
    "RampModel",
    "JOINT_WIDTH_M",
    "JOINT_DEPTH_M",
    "DOME_HEIGHT_M",
    "DOME_SPACING_M",
]

JOINT_WIDTH_M = 0.012
JOINT_DEPTH_M = 0.008
DOME_HEIGHT_M = 0.0051  # 0.2 in
DOME_SPACING_M = 0.060  # 2.35 in centre to centre
DOME_BASE_RADIUS_M = 0.0115  # 0.9 in base diameter
DOME_TOP_RADIUS_M = 0.0057  # 0.45 in top diameter


class Region(enum.IntEnum):
    """Surface region of the ramp model."""

    ROAD = 0
    GUTTER = 1
    GUTTER_FRONT = 2
    SIDEWALK = 3
    CENTER = 4
    DWS = 5
    FLARE_LEFT = 6
    FLARE_RIGHT = 7
    LANDING = 8
    BEYOND = 9


#: Label (component code or ASPRS ground) of each region.
REGION_LABEL: dict[Region, int] = {
    Region.ROAD: GROUND,
    Region.GUTTER: GROUND,
    Region.GUTTER_FRONT: 125,
    Region.SIDEWALK: GROUND,
    Region.CENTER: 120,
    Region.DWS: 121,
    Region.FLARE_LEFT: 122,
    Region.FLARE_RIGHT: 123,
    Region.LANDING: 124,
    Region.BEYOND: GROUND,
}

#: Material of each region (``BEYOND`` depends on the design).
REGION_MATERIAL: dict[Region, Material] = {
    Region.ROAD: Material.ASPHALT,
    Region.GUTTER: Material.CONCRETE_GUTTER,
    Region.GUTTER_FRONT: Material.CONCRETE_GUTTER,
    Region.SIDEWALK: Material.CONCRETE,
    Region.CENTER: Material.CONCRETE,
    Region.DWS: Material.DWS,
    Region.FLARE_LEFT: Material.CONCRETE,
    Region.FLARE_RIGHT: Material.CONCRETE,
    Region.LANDING: Material.CONCRETE,
    Region.BEYOND: Material.SOIL,
}


def _warp_shape(xi: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """A skewed bump on the unit square, zero on its edges, 1 at its centre."""
    return np.sin(np.pi * xi) * np.sin(np.pi * eta) * (1.0 + 0.8 * (xi - eta))


@dataclass(frozen=True, eq=False)
class RampModel:
    """Derived geometry and analytic surfaces of one :class:`RampDesign`.

    Attributes
    ----------
    design : RampDesign
    run_length_m : float
        Center-ramp length ``Lr`` along v.
    flare_length_left_m, flare_length_right_m : float
        Flare lengths along the curb line (P4 -> P5, P3 -> P6).
    corners_st : dict[str, (float, float)]
        Corners P1 ... P6 in local coordinates.
    corners_z : dict[str, float]
        Their designed elevations (absolute).
    """

    design: RampDesign
    run_length_m: float
    flare_length_left_m: float
    flare_length_right_m: float
    corners_st: dict[str, tuple[float, float]] = field(repr=False)
    corners_z: dict[str, float] = field(repr=False)

    @classmethod
    def from_design(cls, design: RampDesign) -> RampModel:
        d = design
        h, w, a, b, f = (d.curb_height_m, d.width_m, d.running_slope, d.cross_slope,
                         d.gutter_slope_along)
        lr = h / (a - d.sidewalk_slope)
        fl = (h + (b - f) * w / 2) / (d.flare_slope_left + f)
        fr = (h + (f - b) * w / 2) / (d.flare_slope_right - f)
        st = {
            "P1": (-w / 2, lr), "P2": (w / 2, lr), "P3": (w / 2, 0.0), "P4": (-w / 2, 0.0),
            "P5": (-w / 2 - fl, 0.0), "P6": (w / 2 + fr, 0.0),
        }
        z0 = d.origin_z_m
        zc = {
            "P1": z0 - b * w / 2 + a * lr, "P2": z0 + b * w / 2 + a * lr,
            "P3": z0 + b * w / 2, "P4": z0 - b * w / 2,
            "P5": z0 + h + f * st["P5"][0], "P6": z0 + h + f * st["P6"][0],
        }
        return cls(d, lr, fl, fr, st, zc)

    # -- frames --------------------------------------------------------------------

    @property
    def break_t_m(self) -> float:
        """Local t of the landing's slope break."""
        return self.run_length_m + self.design.landing_depth_m

    def to_local(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scene xy (n, 2) to local ``(s, t)``."""
        xy = np.asarray(xy, dtype=np.float64)
        ox, oy = self.design.origin_xy_m
        ux, uy = self.design.u_dir
        dx, dy = xy[:, 0] - ox, xy[:, 1] - oy
        return dx * ux + dy * uy, -dx * uy + dy * ux

    def to_xy(self, s, t) -> np.ndarray:
        """Local ``(s, t)`` to scene xy (n, 2)."""
        s, t = np.asarray(s, dtype=np.float64), np.asarray(t, dtype=np.float64)
        ox, oy = self.design.origin_xy_m
        ux, uy = self.design.u_dir
        return np.stack([ox + s * ux - t * uy, oy + s * uy + t * ux], axis=-1)

    def corner_xyz(self, name: str) -> np.ndarray:
        """Corner *name* (``"P1"`` ... ``"P6"``) as scene xyz (3,)."""
        s, t = self.corners_st[name]
        x, y = self.to_xy(s, t)
        return np.array([x, y, self.corners_z[name]])

    def local_extent(self, margin_m: float = 0.0) -> tuple[float, float, float, float]:
        """``(smin, tmin, smax, tmax)`` of outline, landing and gutter grown by *margin_m*."""
        d = self.design
        smin = min(self.corners_st["P5"][0] - d.flare_bulge_left_m, -d.landing_width_m / 2)
        smax = max(self.corners_st["P6"][0] + d.flare_bulge_right_m, d.landing_width_m / 2)
        return (smin - margin_m, -d.gutter_width_m - margin_m, smax + margin_m,
                self.break_t_m + margin_m)

    # -- regions -------------------------------------------------------------------

    def flare_outer_s(self, t: np.ndarray, side: str) -> np.ndarray:
        """Local s of the (possibly bulged) outer flare edge at *t* (0 <= t <= Lr)."""
        d, lr = self.design, self.run_length_m
        eta = np.clip(t / lr, 0.0, 1.0)
        if side == "left":
            s5 = self.corners_st["P5"][0]
            return s5 + (-d.width_m / 2 - s5) * eta - d.flare_bulge_left_m * np.sin(np.pi * eta)
        s6 = self.corners_st["P6"][0]
        return s6 + (d.width_m / 2 - s6) * eta + d.flare_bulge_right_m * np.sin(np.pi * eta)

    def regions(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Region code (uint8, :class:`Region`) of each local location."""
        d, lr = self.design, self.run_length_m
        s, t = np.asarray(s, dtype=np.float64), np.asarray(t, dtype=np.float64)
        hw = d.width_m / 2
        out = np.full(s.shape, Region.SIDEWALK, dtype=np.uint8)
        out[t < 0] = Region.GUTTER
        out[(t < 0) & (np.abs(s) <= hw)] = Region.GUTTER_FRONT
        out[t < -d.gutter_width_m] = Region.ROAD
        ramp_t = (t >= 0) & (t <= lr)
        out[ramp_t & (np.abs(s) <= hw)] = Region.CENTER
        if d.has_dws:
            out[(t >= 0) & (t <= min(d.dws_depth_m, lr)) & (np.abs(s) <= d.dws_width_m / 2)] = (
                Region.DWS
            )
        left = ramp_t & (s < -hw) & (s >= self.flare_outer_s(t, "left"))
        out[left] = Region.FLARE_LEFT
        right = ramp_t & (s > hw) & (s <= self.flare_outer_s(t, "right"))
        out[right] = Region.FLARE_RIGHT
        out[(t > lr) & (t <= self.break_t_m) & (np.abs(s) <= d.landing_width_m / 2)] = (
            Region.LANDING
        )
        out[t > self.break_t_m] = Region.BEYOND
        return out

    # -- heights -------------------------------------------------------------------

    def region_height(self, region: Region | int, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Designed height (absolute, no micro relief) of the surface of *region*.

        The surface is evaluated wherever asked (planes extend beyond their region),
        which is what the truth's reference lines need.
        """
        d, lr = self.design, self.run_length_m
        s, t = np.asarray(s, dtype=np.float64), np.asarray(t, dtype=np.float64)
        g, f = d.gutter_width_m, d.gutter_slope_along
        r = Region(int(region))
        if r is Region.ROAD:
            z = f * s + d.gutter_counter_slope * g + d.road_cross_slope * (-t - g)
        elif r in (Region.GUTTER, Region.GUTTER_FRONT):
            z = f * s - d.gutter_counter_slope * t
        elif r is Region.SIDEWALK:
            z = d.curb_height_m + f * s + d.sidewalk_slope * t
        elif r in (Region.CENTER, Region.DWS):
            z = d.cross_slope * s + d.running_slope * t
            if d.warp_amplitude_m:
                xi = np.clip(s / d.width_m + 0.5, 0.0, 1.0)
                eta = np.clip(t / lr, 0.0, 1.0)
                z = z + d.warp_amplitude_m * _warp_shape(xi, eta)
        elif r is Region.FLARE_LEFT:
            z = (self.corners_z["P4"] - d.origin_z_m - d.flare_slope_left * (s + d.width_m / 2)
                 + d.running_slope * t)
        elif r is Region.FLARE_RIGHT:
            z = (self.corners_z["P3"] - d.origin_z_m + d.flare_slope_right * (s - d.width_m / 2)
                 + d.running_slope * t)
        elif r is Region.LANDING:
            z = self._landing_plane(s, t)
            if d.warp_amplitude_m:
                xi = np.clip(s / d.landing_width_m + 0.5, 0.0, 1.0)
                eta = np.clip((t - lr) / d.landing_depth_m, 0.0, 1.0)
                z = z - 0.5 * d.warp_amplitude_m * _warp_shape(xi, eta)
        else:
            z = (self._landing_plane(s, np.full_like(t, self.break_t_m))
                 + d.beyond_slope * (t - self.break_t_m))
        return z + d.origin_z_m

    def _landing_plane(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        d, lr = self.design, self.run_length_m
        return d.running_slope * lr + d.landing_cross_slope * s + d.landing_slope * (t - lr)

    def evaluate(
        self, s: np.ndarray, t: np.ndarray, *, relief: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Height (absolute), material (uint8) and label (uint8) at local locations."""
        s, t = np.asarray(s, dtype=np.float64), np.asarray(t, dtype=np.float64)
        reg = self.regions(s, t)
        z = np.empty(s.shape, dtype=np.float64)
        mat = np.empty(s.shape, dtype=np.uint8)
        lab = np.empty(s.shape, dtype=np.uint8)
        for r in np.unique(reg):
            m = reg == r
            z[m] = self.region_height(r, s[m], t[m])
            mat[m] = REGION_MATERIAL[Region(int(r))]
            lab[m] = REGION_LABEL[Region(int(r))]
        if self.design.beyond_material == "concrete":
            mat[reg == Region.BEYOND] = Material.CONCRETE
        if relief:
            if self.design.has_dws:
                m = reg == Region.DWS
                z[m] += self._domes(s[m], t[m])
            j = self.joint_mask(s, t, reg)
            z[j] -= JOINT_DEPTH_M
            mat[j] = Material.JOINT
        return z, mat, lab

    def _domes(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        p = DOME_SPACING_M
        ds = np.mod(s + self.design.dws_width_m / 2, p) - p / 2
        dt = np.mod(t, p) - p / 2
        r = np.hypot(ds, dt)
        frac = (DOME_BASE_RADIUS_M - r) / (DOME_BASE_RADIUS_M - DOME_TOP_RADIUS_M)
        return DOME_HEIGHT_M * np.clip(frac, 0.0, 1.0)

    def joint_mask(self, s: np.ndarray, t: np.ndarray, reg: np.ndarray | None = None) -> np.ndarray:
        """Locations inside a joint groove (concrete surfaces only)."""
        d, lr, tb = self.design, self.run_length_m, self.break_t_m
        if reg is None:
            reg = self.regions(s, t)
        e = JOINT_WIDTH_M / 2
        hw, hl = d.width_m / 2, d.landing_width_m / 2
        near = np.zeros(s.shape, dtype=bool)
        walk = (t >= 0) & (t <= lr)
        near |= walk & ((np.abs(s + hw) < e) | (np.abs(s - hw) < e))
        near |= (np.abs(t - lr) < e) & (np.abs(s) <= hl)
        land = (t >= lr) & (t <= tb)
        near |= land & ((np.abs(s + hl) < e) | (np.abs(s - hl) < e))
        if d.beyond_material == "concrete":
            near |= np.abs(t - tb) < e
        near |= walk & (np.abs(s - self.flare_outer_s(t, "left")) < e)
        near |= walk & (np.abs(s - self.flare_outer_s(t, "right")) < e)
        # Transverse sidewalk joints, every joint_spacing_m outwards from the flare tips.
        sp = d.joint_spacing_m
        s5, s6 = self.corners_st["P5"][0], self.corners_st["P6"][0]
        off = np.where(s < s5, s5 - s, np.where(s > s6, s - s6, np.nan))
        with np.errstate(invalid="ignore"):
            ph = np.mod(off, sp)
            near |= (t >= 0) & (t <= tb) & ((ph < e) | (ph > sp - e)) & (off > sp / 2)
        concrete = np.isin(reg, (Region.SIDEWALK, Region.CENTER, Region.FLARE_LEFT,
                                 Region.FLARE_RIGHT, Region.LANDING, Region.BEYOND))
        if d.beyond_material != "concrete":
            concrete &= reg != Region.BEYOND
        return near & concrete

    def height_local(self, s: np.ndarray, t: np.ndarray, *, relief: bool = True) -> np.ndarray:
        """Absolute height at local locations."""
        return self.evaluate(s, t, relief=relief)[0]

    def height_m(self, xy: np.ndarray, *, relief: bool = True) -> np.ndarray:
        """Absolute height at scene xy (n, 2)."""
        return self.evaluate(*self.to_local(xy), relief=relief)[0]

    def surface_info(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(material, label)`` at scene xy (n, 2)."""
        _, mat, lab = self.evaluate(*self.to_local(xy))
        return mat, lab

    def curb_face(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bottom and top heights (absolute) of the step at the curb line ``t = 0``.

        Where there is no curb (across the center ramp) the two are nearly equal: only
        the small lip ``(cross_slope - gutter_slope_along) * s`` remains.
        """
        s = np.asarray(s, dtype=np.float64)
        zero = np.zeros_like(s)
        bottom = self.region_height(Region.GUTTER, s, zero)
        top = self.evaluate(s, zero, relief=False)[0]
        return bottom, top
