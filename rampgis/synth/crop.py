"""Labeled point crops of one synthetic ramp, sampled from its analytic surfaces.

No scanner: points are drawn uniformly over the crop's map-axis box (and the vertical
curb faces), their heights and labels come from
:class:`~rampgis.synth.ramp_model.RampModel`, and Gaussian range noise is added to z.
This is the quick, exactly-known input of the geometry and measurement benchmarks.

>>> crop, truth = sample_ramp_crop(seed=5, density_pts_m2=200.0)
>>> bool(np.isin(crop.labels, (120, 122, 123)).any()), crop.tile.crs.to_epsg()
(True, 32610)
"""

from __future__ import annotations

import logging

import numpy as np
import pyproj

from rampgis.errors import InputDataError
from rampgis.io import PointTile, crs_units, parse_crs
from rampgis.ramp import LabeledRamp
from rampgis.synth.design import RampDesign, sample_design
from rampgis.synth.materials import GROUND, Material, reflectance_of
from rampgis.synth.ramp_model import RampModel
from rampgis.synth.truth import RampTruth, ramp_truth

__all__ = ["INTENSITY_SCALE", "sample_ramp_crop", "crop_bounds_xy"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: 16-bit intensity of a reflectance of 1.0 (before noise).
INTENSITY_SCALE = 60000.0
_INTENSITY_NOISE = 0.08  # relative


def crop_bounds_xy(model: RampModel, margin_m: float) -> tuple[float, float, float, float]:
    """Map-axis box ``(xmin, ymin, xmax, ymax)`` of outline + landing + gutter + margin."""
    smin, tmin, smax, tmax = model.local_extent(margin_m)
    xy = model.to_xy(np.array([smin, smax, smax, smin]), np.array([tmin, tmin, tmax, tmax]))
    return (float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()),
            float(xy[:, 1].max()))


def _units(crs: pyproj.CRS | None) -> tuple[float, float]:
    """Metres per CRS unit; synthetic heights use the horizontal unit without a vertical CRS."""
    if crs is None:
        return 1.0, 1.0
    if crs.is_compound:
        u = crs_units(crs, warn=False)
        return u.horizontal_unit_m, u.vertical_unit_m
    h = float(crs.axis_info[0].unit_conversion_factor)
    return h, h


def _curb_face_points(
    model: RampModel, bounds, density: float, noise_m: float, rng: np.random.Generator
) -> np.ndarray:
    """Points on the vertical step at the curb line ``t = 0`` inside *bounds*, xyz (k, 3)."""
    xmin, ymin, xmax, ymax = bounds
    corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
    s_c, _ = model.to_local(corners)
    s_lo, s_hi = float(s_c.min()), float(s_c.max())
    grid = np.linspace(s_lo, s_hi, 512)
    bot, top = model.curb_face(grid)
    h_max = float(np.max(top - bot, initial=0.0))
    if h_max <= 0.005:
        return np.empty((0, 3))
    n = rng.poisson(density * (s_hi - s_lo) * h_max)
    s = rng.uniform(s_lo, s_hi, n)
    zf = rng.uniform(0.0, h_max, n)
    bot, top = model.curb_face(s)
    keep = zf < top - bot
    s, z = s[keep], bot[keep] + zf[keep]
    t = rng.normal(0.0, noise_m, s.size) if noise_m > 0 else np.zeros(s.size)
    xy = model.to_xy(s, t)
    inside = (xy[:, 0] >= xmin) & (xy[:, 0] <= xmax) & (xy[:, 1] >= ymin) & (xy[:, 1] <= ymax)
    return np.column_stack([xy, z])[inside]


def sample_ramp_crop(
    design: RampDesign | None = None,
    *,
    seed: int,
    density_pts_m2: float = 1500.0,
    noise_m: float = 0.003,
    margin_m: float = 1.5,
    rng: np.random.Generator | None = None,
    crs: str | int | pyproj.CRS | None = "EPSG:32610",
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    relief: bool = True,
    curb_faces: bool = True,
) -> tuple[LabeledRamp, RampTruth]:
    """A labeled crop around one ramp and its designed truth.

    Parameters
    ----------
    design
        The ramp; drawn with :func:`~rampgis.synth.design.sample_design` from the
        generator when ``None`` (ramp id ``"synth-<seed>"``).
    seed
        Seed of the generator when *rng* is not given.
    density_pts_m2
        Points per horizontal square metre (and per square metre of curb face).
    noise_m
        Standard deviation of the Gaussian range noise, added to z (to the horizontal
        position on curb faces).
    margin_m
        Growth of the box around outline, landing and gutter on every side.
    rng
        Generator to use instead of ``default_rng(seed)``.
    crs
        CRS written on the tile (``None`` for none). With a feet CRS (EPSG:2226) the
        tile's ``horizontal_unit_m`` / ``vertical_unit_m`` say so; ``xyz_m`` stays metres.
    origin
        Local origin of the tile in CRS units.
    relief
        Include dome relief and joint grooves (``False``: the designed surfaces only).
    curb_faces
        Also sample the vertical curb faces.

    Returns
    -------
    (LabeledRamp, RampTruth)
        Points in the design's scene frame, the same frame as the truth's corners.
    """
    if not density_pts_m2 > 0 or not np.isfinite(density_pts_m2):
        raise InputDataError(f"density_pts_m2 must be a positive number, got {density_pts_m2}")
    if noise_m < 0 or margin_m < 0:
        raise InputDataError("noise_m and margin_m must be >= 0")
    rng = np.random.default_rng(seed) if rng is None else rng
    if design is None:
        design = sample_design(rng, ramp_id=f"synth-{seed}")
    model = RampModel.from_design(design)
    bounds = crop_bounds_xy(model, margin_m)
    xmin, ymin, xmax, ymax = bounds
    n = int(rng.poisson(density_pts_m2 * (xmax - xmin) * (ymax - ymin)))
    xy = np.column_stack([rng.uniform(xmin, xmax, n), rng.uniform(ymin, ymax, n)])
    z, mat, lab = model.evaluate(*model.to_local(xy), relief=relief)
    xyz = np.column_stack([xy, z])
    if curb_faces:
        face = _curb_face_points(model, bounds, density_pts_m2, noise_m, rng)
        xyz = np.vstack([xyz, face])
        mat = np.concatenate([mat, np.full(len(face), Material.CURB_FACE, np.uint8)])
        lab = np.concatenate([lab, np.full(len(face), GROUND, np.uint8)])
        n_face = len(face)
    else:
        n_face = 0
    if noise_m > 0:
        xyz[: len(xyz) - n_face, 2] += rng.normal(0.0, noise_m, len(xyz) - n_face)
    refl = reflectance_of(mat) * (1.0 + rng.normal(0.0, _INTENSITY_NOISE, len(mat)))
    intensity = np.clip(np.rint(refl * INTENSITY_SCALE), 0, 65535).astype(np.uint16)

    crs_obj = None if crs is None else parse_crs(crs, what="crs")
    h_m, v_m = _units(crs_obj)
    tile = PointTile(
        xyz_m=xyz, intensity=intensity, classification=lab, crs=crs_obj,
        origin=np.asarray(origin, dtype=np.float64), horizontal_unit_m=h_m,
        vertical_unit_m=v_m, source=f"synth:{design.ramp_id}",
    )
    log.debug("sampled %d points (%d on curb faces) for %s", len(xyz), n_face, design.ramp_id)
    return LabeledRamp.from_tile(tile, ramp_id=design.ramp_id), ramp_truth(design)
