"""Random training patches cut from :class:`~rampgis.detect.data.FineRaster` sources.

A patch is a square of ``patch_px`` pixels of ``pixel_m`` metres at any angle and
mirroring: each occupied fine pixel (jittered inside itself, so rotation leaves no moire)
is rotated into the patch frame and its count and sums are added with ``bincount``, then
encoded by :func:`rampgis.bev.render.encode_bands` exactly as inference renders a tile.
Augmentations: rotation, flips, density thinning (binomial, per point), scan patterns
(:class:`ScanPattern`: the rings of a spinning multi-beam head or the parallel profiles
of a line scanner, with empty ground between them, as another scanner leaves it),
intensity gain/offset/gamma, a height offset, empty occluder rectangles (scan shadows),
and pasted crops (real or synthetic ramps, or ramp-free ground) into a scene or alone on
an empty canvas ("islands", like a crop given as a tile).

Boxes are patch pixel coordinates ``(col0, row0, col1, row1)``; the mask is the convex
hull of each ramp's pixels (center ramp + warning + flares are one convex trapezoid), so
occluded parts of a ramp are still ramp and the mask's extent is the box.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.path import Path as MplPath
from scipy.spatial import ConvexHull, QhullError

from rampgis.bev.grid import RasterGrid
from rampgis.bev.render import BandSums, encode_bands
from rampgis.detect.data import FineRaster

__all__ = [
    "AugmentConfig",
    "PatchSample",
    "PatchSums",
    "ScanPattern",
    "cut_patch",
    "encode_patch",
    "paste",
    "random_scan_pattern",
]


@dataclass(frozen=True)
class AugmentConfig:
    """Ranges of the random augmentations (each drawn per patch)."""

    thin_range: tuple[float, float] = (0.15, 1.0)
    intensity_lo_range: tuple[float, float] = (-0.15, 0.15)
    intensity_hi_range: tuple[float, float] = (0.75, 1.3)
    gamma_range: tuple[float, float] = (0.6, 1.6)
    height_offset_m: float = 0.04
    max_occluders: int = 3
    occluder_m: tuple[float, float] = (0.4, 4.0)
    #: Probability that a patch is encoded as from a file without intensity (the
    #: intensity band then repeats the height band, as at inference).
    p_drop_intensity: float = 0.1
    #: Probability that a cut keeps only the points of a scan pattern
    #: (:func:`random_scan_pattern`): rings or parallel profiles.
    p_scan_pattern: float = 0.0
    #: Ring or profile spacing at the patch centre, metres (drawn log-uniform).
    pattern_spacing_m: tuple[float, float] = (0.15, 0.9)
    #: Fraction of each spacing that holds points.
    pattern_duty: tuple[float, float] = (0.25, 0.7)
    #: Probability that a patch's density is multiplied by a smooth random field
    #: (:func:`density_field`): density that swells and fades across the ground, as a
    #: scanner's overlapping passes and its range leave it. Heights and intensities keep
    #: their means.
    p_density_field: float = 0.0
    #: Standard deviation of the field's natural log.
    density_field_sigma: tuple[float, float] = (0.2, 0.7)
    #: Correlation length of the field, metres.
    density_field_m: tuple[float, float] = (0.6, 4.0)


@dataclass(frozen=True)
class ScanPattern:
    """Where a scanner's points fall: rings around a head, or parallel profiles.

    ``kind`` is ``"rings"`` (a spinning multi-beam head at ``origin_xy``; ring spacing
    grows in proportion to the distance, ``spacing_m`` at ``ref_range_m``) or
    ``"profiles"`` (lines across the direction ``angle_rad``, ``spacing_m`` apart).
    ``duty`` is the fraction of each spacing that holds points; ``phase`` shifts the
    pattern. Coordinates are those of the raster the patch is cut from (metres).
    """

    kind: str
    spacing_m: float
    duty: float
    phase: float = 0.0
    origin_xy: tuple[float, float] = (0.0, 0.0)
    ref_range_m: float = 10.0
    angle_rad: float = 0.0

    def keep(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether points at *x*, *y* (metres) lie on the pattern."""
        if self.kind == "rings":
            r = np.hypot(x - self.origin_xy[0], y - self.origin_xy[1])
            q = self.spacing_m / self.ref_range_m  # spacing / range, constant
            t = np.log(np.maximum(r, 0.5)) / np.log1p(q)
        elif self.kind == "profiles":
            t = (x * np.cos(self.angle_rad) + y * np.sin(self.angle_rad)) / self.spacing_m
        else:
            raise ValueError(f"unknown scan pattern {self.kind!r}: rings or profiles")
        return np.mod(t + self.phase, 1.0) < self.duty


def density_field(
    shape: tuple[int, int], rng: np.random.Generator, *, sigma: float, length_px: float
) -> np.ndarray:
    """A smooth positive random field of *shape* whose log has standard deviation *sigma*
    and correlation length about *length_px* pixels (Gaussian-filtered white noise).

    >>> f = density_field((64, 64), np.random.default_rng(0), sigma=0.5, length_px=5.0)
    >>> f.shape, bool(f.min() > 0), round(float(np.log(f).std()), 2)
    ((64, 64), True, 0.5)
    """
    from scipy.ndimage import gaussian_filter

    g = gaussian_filter(rng.standard_normal(shape), max(length_px, 0.5), mode="wrap")
    sd = g.std()
    return np.exp(sigma * (g - g.mean()) / (sd if sd > 0 else 1.0))


def random_scan_pattern(
    rng: np.random.Generator, centre_xy: tuple[float, float], aug: AugmentConfig
) -> ScanPattern | None:
    """A random :class:`ScanPattern` around *centre_xy*, or ``None`` (probability
    ``1 - aug.p_scan_pattern``).

    >>> aug = AugmentConfig(p_scan_pattern=1.0)
    >>> p = random_scan_pattern(np.random.default_rng(0), (5.0, 5.0), aug)
    >>> p.kind in ("rings", "profiles"), 0.15 <= p.spacing_m <= 0.9
    (True, True)
    """
    if aug.p_scan_pattern <= 0 or rng.random() >= aug.p_scan_pattern:
        return None
    lo, hi = aug.pattern_spacing_m
    spacing = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    duty = float(rng.uniform(*aug.pattern_duty))
    phase = float(rng.random())
    if rng.random() < 0.5:
        rng_m = float(rng.uniform(3.0, 15.0))
        phi = float(rng.uniform(0, 2 * np.pi))
        origin = (centre_xy[0] + rng_m * np.cos(phi), centre_xy[1] + rng_m * np.sin(phi))
        return ScanPattern("rings", spacing, duty, phase, origin_xy=origin, ref_range_m=rng_m)
    return ScanPattern("profiles", spacing, duty, phase, angle_rad=float(rng.uniform(0, np.pi)))


@dataclass
class PatchSums:
    """Counts and sums of one patch, its ramp mask and boxes (patch pixels)."""

    count: np.ndarray
    t_sum: np.ndarray
    h_sum: np.ndarray
    mask: np.ndarray
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    has_intensity: bool = True


@dataclass
class PatchSample:
    """One encoded training patch."""

    image: np.ndarray
    mask: np.ndarray
    boxes: np.ndarray


def _rotate(dx, dy, angle: float, flip: bool):
    c, s = np.cos(angle), np.sin(angle)
    u = c * dx + s * dy
    v = -s * dx + c * dy
    return (-u if flip else u), v


def _hull_mask(cols: np.ndarray, rows: np.ndarray, shape: tuple[int, int], pad: float):
    """Pixels of *shape* whose centres lie in the convex hull of the points (pixel units)."""
    out = np.zeros(shape, dtype=bool)
    c0 = max(int(np.floor(cols.min() - pad)), 0)
    c1 = min(int(np.ceil(cols.max() + pad)), shape[1])
    r0 = max(int(np.floor(rows.min() - pad)), 0)
    r1 = min(int(np.ceil(rows.max() + pad)), shape[0])
    if c0 >= c1 or r0 >= r1:
        return out
    pts = np.column_stack([cols, rows])
    try:
        hull = ConvexHull(pts)
        poly = pts[hull.vertices]
        centre = poly.mean(axis=0)
        d = poly - centre
        n = np.linalg.norm(d, axis=1, keepdims=True)
        poly = centre + d * (1 + pad / np.maximum(n, 1e-9))
    except (QhullError, ValueError):
        poly = np.array([[c0, r0], [c1, r0], [c1, r1], [c0, r1]], float)
    gc, gr = np.meshgrid(np.arange(c0, c1) + 0.5, np.arange(r0, r1) + 0.5)
    inside = MplPath(poly).contains_points(np.column_stack([gc.ravel(), gr.ravel()]))
    out[r0:r1, c0:c1] = inside.reshape(gc.shape)
    return out


def cut_patch(
    fine: FineRaster,
    center_xy: tuple[float, float],
    angle: float,
    flip: bool,
    *,
    patch_px: int,
    pixel_m: float,
    rng: np.random.Generator,
    thin: float = 1.0,
    halfplane: tuple[float, float, float] | None = None,
    pattern: ScanPattern | None = None,
) -> PatchSums:
    """Render the fine sums around *center_xy* (local m) into a rotated patch.

    The patch frame is the fine frame rotated by *angle* (radians, counter-clockwise) and
    mirrored in u when *flip*; row 0 is the top (+v). Points are thinned to the fraction
    *thin* (binomially). *halfplane* ``(nu, nv, d)`` keeps only what lies where
    ``nu * u + nv * v <= d`` (patch metres from its centre), as a tile edge cuts a ramp;
    the ramps' boxes and masks then cover their kept part only. *pattern* keeps only the
    points that fall on a :class:`ScanPattern` (the ramps' boxes and masks stay whole:
    a ramp seen in rings is still the whole ramp).
    """
    half = patch_px * pixel_m / 2
    reach = half * np.sqrt(2) + fine.pixel_m
    cx, cy = center_xy
    p = fine.pixel_m
    H, W = fine.shape
    c0 = max(int((cx - reach - fine.x0) / p), 0)
    c1 = min(int((cx + reach - fine.x0) / p) + 1, W)
    r0 = max(int((fine.y1 - (cy + reach)) / p), 0)
    r1 = min(int((fine.y1 - (cy - reach)) / p) + 1, H)
    shape = (patch_px, patch_px)
    empty = PatchSums(np.zeros(shape), np.zeros(shape), np.zeros(shape), np.zeros(shape, bool))
    empty.has_intensity = fine.has_intensity
    if c0 >= c1 or r0 >= r1:
        return empty
    cnt = fine.count[r0:r1, c0:c1]
    rr, cc = np.nonzero(cnt)
    n = cnt[rr, cc].astype(np.int64)
    tsum = fine.t_sum[r0:r1, c0:c1][rr, cc].astype(np.float64)
    hsum = fine.h_sum[r0:r1, c0:c1][rr, cc].astype(np.float64)
    inst = fine.inst[r0:r1, c0:c1][rr, cc]
    if thin < 1.0:
        kept = rng.binomial(n, thin)
        ratio = kept / np.maximum(n, 1)
        tsum, hsum, n = tsum * ratio, hsum * ratio, kept
    x = fine.x0 + (cc + c0 + rng.random(len(cc))) * p
    y = fine.y1 - (rr + r0 + rng.random(len(rr))) * p
    if pattern is not None:
        n = np.where(pattern.keep(x, y), n, 0)
    u, v = _rotate(x - cx, y - cy, angle, flip)
    col = (u + half) / pixel_m
    row = (half - v) / pixel_m
    ci, ri = np.floor(col).astype(np.int64), np.floor(row).astype(np.int64)
    ok = (ci >= 0) & (ci < patch_px) & (ri >= 0) & (ri < patch_px) & (n > 0)
    if halfplane is not None:
        ok &= halfplane[0] * u + halfplane[1] * v <= halfplane[2]
    flat = ri[ok] * patch_px + ci[ok]
    size = patch_px * patch_px
    out = PatchSums(
        np.bincount(flat, weights=n[ok], minlength=size).reshape(shape),
        np.bincount(flat, weights=tsum[ok], minlength=size).reshape(shape),
        np.bincount(flat, weights=hsum[ok], minlength=size).reshape(shape),
        np.zeros(shape, bool),
        has_intensity=fine.has_intensity,
    )
    boxes = []
    half_fine = 0.5 * p / pixel_m
    for k in np.unique(inst[inst > 0]):
        xs, ys = fine.instance_pixels(int(k))
        ku, kv = _rotate(xs - cx, ys - cy, angle, flip)
        if halfplane is not None:
            kept = halfplane[0] * ku + halfplane[1] * kv <= halfplane[2]
            if kept.sum() < 4:
                continue
            ku, kv = ku[kept], kv[kept]
        kc = (ku + half) / pixel_m
        kr = (half - kv) / pixel_m
        box = [kc.min() - half_fine, kr.min() - half_fine, kc.max() + half_fine,
               kr.max() + half_fine]
        if box[2] <= 0 or box[0] >= patch_px or box[3] <= 0 or box[1] >= patch_px:
            continue
        boxes.append(box)
        out.mask |= _hull_mask(kc, kr, shape, half_fine)
    out.boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    return out


def paste(base: PatchSums, piece: PatchSums) -> PatchSums:
    """*piece* over *base*: where the piece has points it replaces the base.

    Base ramps whose box the piece covers by more than a quarter are dropped from the
    targets (the caller should avoid such placements; this keeps the targets honest).
    """
    cover = piece.count > 0
    keep_boxes = []
    for b in base.boxes:
        c0, r0 = max(int(b[0]), 0), max(int(b[1]), 0)
        c1, r1 = int(np.ceil(b[2])), int(np.ceil(b[3]))
        area = max((c1 - c0) * (r1 - r0), 1)
        if cover[r0:r1, c0:c1].sum() / area <= 0.25:
            keep_boxes.append(b)
    mask = (base.mask & ~cover) | piece.mask
    return PatchSums(
        np.where(cover, piece.count, base.count),
        np.where(cover, piece.t_sum, base.t_sum),
        np.where(cover, piece.h_sum, base.h_sum),
        mask,
        np.asarray(keep_boxes + list(piece.boxes), np.float64).reshape(-1, 4),
        base.has_intensity and piece.has_intensity,
    )


def encode_patch(
    ps: PatchSums,
    rng: np.random.Generator,
    *,
    pixel_m: float,
    bands: tuple[str, ...] = ("intensity", "height", "density"),
    aug: AugmentConfig | None = None,
) -> PatchSample:
    """Occlude, jitter and encode patch sums as the uint8 bands inference sees.

    ``aug=None`` encodes without any jitter or occluder (intensity range (0, 1)).
    """
    count, t_sum, h_sum = ps.count.copy(), ps.t_sum.copy(), ps.h_sum.copy()
    n_px = count.shape[0]
    lo, hi, gamma = 0.0, 1.0, 1.0
    has_i = ps.has_intensity
    if aug is not None and aug.p_drop_intensity > 0 and rng.random() < aug.p_drop_intensity:
        has_i = False
    if aug is not None:
        for _ in range(rng.integers(0, aug.max_occluders + 1)):
            w, h = rng.uniform(*aug.occluder_m, size=2) / pixel_m
            c, r = rng.uniform(0, n_px, size=2)
            rs = slice(int(max(r - h / 2, 0)), int(min(r + h / 2, n_px)))
            cs = slice(int(max(c - w / 2, 0)), int(min(c + w / 2, n_px)))
            count[rs, cs] = 0
            t_sum[rs, cs] = 0
            h_sum[rs, cs] = 0
        lo = rng.uniform(*aug.intensity_lo_range)
        hi = rng.uniform(*aug.intensity_hi_range)
        gamma = float(np.exp(rng.uniform(*np.log(aug.gamma_range))))
        h_sum = h_sum + rng.uniform(-aug.height_offset_m, aug.height_offset_m) * count
        if aug.p_density_field > 0 and rng.random() < aug.p_density_field:
            f = density_field(count.shape, rng, sigma=float(rng.uniform(*aug.density_field_sigma)),
                              length_px=float(rng.uniform(*aug.density_field_m)) / pixel_m)
            new = np.rint(count * f)
            ratio = np.where(count > 0, new / np.maximum(count, 1e-9), 0.0)
            count, t_sum, h_sum = new, t_sum * ratio, h_sum * ratio
    grid = RasterGrid.from_bounds(0.0, 0.0, n_px * pixel_m, n_px * pixel_m, shape=count.shape)
    counts_i = np.rint(count).astype(np.int64)
    sums = BandSums(grid, counts_i, t_sum if has_i else None, h_sum)
    img = encode_bands(sums, intensity_range=(lo, hi), bands=bands).bands
    if gamma != 1.0 and "intensity" in bands and has_i:
        k = bands.index("intensity")
        band = img[k].astype(np.float64)
        nz = band > 0
        band[nz] = 1 + 254 * ((band[nz] - 1) / 254) ** gamma
        img[k] = np.rint(band).astype(np.uint8)
    return PatchSample(img, ps.mask.astype(np.float32), ps.boxes)
