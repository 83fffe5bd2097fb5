"""The per-ramp top-down image the segmenter sees, and its label mask.

A ramp crop is projected onto a square 512 x 512 grid over its xy extent (local metres,
square pixels, :class:`~rampgis.bev.grid.RasterGrid`), densified with the paper's
*adaptive dilation* and reduced to 256 x 256. Every 3-D point keeps the row/column of
its 256-pixel, so a per-pixel prediction maps back to a label per point.

Channels of :attr:`RampImage.channels` (``float32``, ``(3, 256, 256)``, all in 0..1,
0 meaning "no data"):

0. **intensity** -- per-pixel mean return intensity, scaled linearly so the crop's 2nd..98th
   percentiles span 1..255, then divided by 255 (empty pixels 0). A crop without
   intensity gets a constant 128/255 on occupied pixels.
1. **detrended height** -- per-pixel mean of ``z`` minus the crop's robust least-squares
   plane, clipped to ``+-height_range_m`` (default 0.30 m: curb, gutter lip and ramp
   relief fit, a tree trunk saturates) and mapped to 1..255, divided by 255 (empty 0).
   Points more than ``max_above_m`` (default 0.8 m) above the plane -- canopy, car
   roofs, pedestrians -- are not drawn at all (their ``rendered`` flag is False).
2. **coverage** -- fraction of the four 512-pixels under each 256-pixel that held a point
   *before* dilation (0, .25, .5, .75, 1): tells the net where values are measured and
   where they were filled in.

Adaptive dilation (paper Eq. 1): the 512 image is split into 32 x 32 patches; a patch
with ``rho`` = occupied / all pixels gets a square kernel
``kappa = min(floor(1 / (2 rho)), kappa_max)``; ``kappa <= 1`` means no dilation. An
empty patch (``rho = 0``) gets ``kappa_max`` (the limit of the formula), so occlusion
holes are filled from their surroundings while patches far from any point stay empty.
A global dilation with kernel 2 follows. By default dilation only *fills empty pixels*
(``fill_only=True``): measured pixels keep their own value, which preserves edges --
the paper's stated aim; ``fill_only=False`` is plain grey dilation (max filter).

Examples
--------
>>> occ = np.zeros((64, 64), bool)
>>> occ[:32, :32] = True                     # rho = 1   -> kappa 0 (none)
>>> occ[:32, 32:][::4, ::4] = True           # rho 1/16  -> kappa 8
>>> occ[32:, :32][::16, ::16] = True         # rho 1/256 -> kappa 50 (capped)
>>> adaptive_kernel_sizes(occ).tolist()      # bottom-right patch empty -> kappa_max
[[0, 8], [50, 50]]
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from affine import Affine
from scipy import ndimage

from rampgis.bev.grid import RasterGrid, accumulate
from rampgis.errors import InputDataError
from rampgis.ramp import RAMP_CODES

__all__ = [
    "IMAGE_PX",
    "NET_PX",
    "CHANNELS",
    "RampImage",
    "adaptive_kernel_sizes",
    "adaptive_dilate",
    "robust_plane",
    "ramp_image",
    "label_mask",
    "codes_to_index",
    "reduce_image",
    "reduce_labels",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Side of the rasterised grid before dilation (the paper's 512).
IMAGE_PX = 512
#: Side of the image given to the model (the paper's 256).
NET_PX = 256
#: Names of the image channels, in order.
CHANNELS: tuple[str, ...] = ("intensity", "detrended_height", "coverage")


@dataclass(frozen=True)
class RampImage:
    """The segmenter's view of one crop.

    Attributes
    ----------
    channels : (3, 256, 256) float32
        See the module docstring; 0 = no data.
    grid512, grid256 : RasterGrid
        The 512 and 256 grids (local metres, no CRS) over the same square.
    point_rows, point_cols : (n,) int64
        256-pixel of every input point (always inside the grid).
    rendered : (n,) bool
        Points drawn into the image (False: more than ``max_above_m`` above the plane).
    filled512 : (512, 512) bool
        Pixels holding a value after dilation (the support of the image).
    """

    channels: np.ndarray
    grid512: RasterGrid
    grid256: RasterGrid
    point_rows: np.ndarray
    point_cols: np.ndarray
    rendered: np.ndarray
    filled512: np.ndarray


def adaptive_kernel_sizes(
    occupancy: np.ndarray, patch_px: int = 32, kappa_max: int = 50
) -> np.ndarray:
    """Dilation kernel per patch, ``min(floor(1 / (2 rho)), kappa_max)``.

    Parameters
    ----------
    occupancy : (H, W) bool
        Pixels holding at least one point; H and W multiples of *patch_px*.
    patch_px
        Patch side in pixels.
    kappa_max
        Upper bound of the kernel; also the kernel of empty patches.

    Returns
    -------
    (H // patch_px, W // patch_px) int64
    """
    occ = np.asarray(occupancy, dtype=bool)
    h, w = occ.shape
    if h % patch_px or w % patch_px:
        raise ValueError(f"image {h} x {w} is not a multiple of the {patch_px}-pixel patch")
    rho = occ.reshape(h // patch_px, patch_px, w // patch_px, patch_px).mean(axis=(1, 3))
    with np.errstate(divide="ignore"):
        k = np.floor(1.0 / (2.0 * rho))
    return np.where(rho > 0, np.minimum(k, kappa_max), kappa_max).astype(np.int64)


def adaptive_dilate(
    image: np.ndarray,
    occupancy: np.ndarray | None = None,
    *,
    patch_px: int = 32,
    kappa_max: int = 50,
    global_px: int = 2,
    fill_only: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-patch square grey dilation with the adaptive kernel, then a global one.

    Parameters
    ----------
    image : (H, W) or (C, H, W)
        Non-negative values, 0 = empty.
    occupancy : (H, W) bool, optional
        Measured pixels (default: any channel non-zero).
    patch_px, kappa_max
        See :func:`adaptive_kernel_sizes`.
    global_px
        Kernel of the final global dilation (the paper's 2; <= 1 for none).
    fill_only
        Only empty pixels take dilated values (default); ``False``: plain max filter.

    Returns
    -------
    (dilated, filled)
        Dilated image (same shape and dtype) and the (H, W) mask of non-empty pixels.

    Examples
    --------
    >>> img = np.zeros((32, 32)); img[16, 16] = 5.0      # rho 1/1024 -> kappa 50
    >>> out, filled = adaptive_dilate(img, global_px=1)
    >>> int(filled.sum()), float(out.max())              # the whole patch is reached
    (1024, 5.0)
    """
    img = np.asarray(image)
    squeeze = img.ndim == 2
    stack = img[None] if squeeze else img
    occ = (stack > 0).any(axis=0) if occupancy is None else np.asarray(occupancy, bool)
    kappa = adaptive_kernel_sizes(occ, patch_px, kappa_max)
    out = stack.copy()
    h, w = occ.shape
    for k in np.unique(kappa):
        if k <= 1:
            continue
        pr, pc = np.nonzero(kappa == k)
        half = int(k) // 2 + 1
        r0, r1 = max(0, pr.min() * patch_px - half), min(h, (pr.max() + 1) * patch_px + half)
        c0, c1 = max(0, pc.min() * patch_px - half), min(w, (pc.max() + 1) * patch_px + half)
        dil = ndimage.grey_dilation(stack[:, r0:r1, c0:c1], size=(1, int(k), int(k)))
        sel = np.repeat(np.repeat(kappa == k, patch_px, 0), patch_px, 1)[r0:r1, c0:c1]
        if fill_only:
            sel = sel & ~occ[r0:r1, c0:c1]
        out[:, r0:r1, c0:c1][:, sel] = dil[:, sel]
    if global_px > 1:
        dil = ndimage.grey_dilation(out, size=(1, global_px, global_px))
        if fill_only:
            empty = ~(out > 0).any(axis=0)
            out[:, empty] = dil[:, empty]
        else:
            out = dil
    filled = (out > 0).any(axis=0)
    return (out[0] if squeeze else out), filled


def robust_plane(xyz_m: np.ndarray, *, iterations: int = 4, keep: float = 0.7,
                 max_points: int = 20000, seed: int = 0) -> np.ndarray:
    """Trimmed least-squares plane ``z = a x + b y + c`` (coefficients ``(a, b, c)``).

    Each iteration refits on the *keep* fraction of points with the smallest absolute
    residual, so canopy, cars and curb faces do not tilt it. At most *max_points*
    (a seeded subsample) enter the fit.
    """
    xyz = np.asarray(xyz_m, dtype=np.float64)
    if len(xyz) > max_points:
        xyz = xyz[np.random.default_rng(seed).choice(len(xyz), max_points, replace=False)]
    a = np.column_stack([xyz[:, 0], xyz[:, 1], np.ones(len(xyz))])
    sel = np.ones(len(xyz), bool)
    coef = np.array([0.0, 0.0, float(np.median(xyz[:, 2]))])
    for _ in range(iterations):
        if sel.sum() >= 3:
            coef = np.linalg.lstsq(a[sel], xyz[sel, 2], rcond=None)[0]
        res = np.abs(xyz[:, 2] - a @ coef)
        sel = res <= np.quantile(res, keep)
    return coef


def _square_grid(x: np.ndarray, y: np.ndarray, px: int) -> RasterGrid:
    xmin, xmax, ymin, ymax = x.min(), x.max(), y.min(), y.max()
    side = max(xmax - xmin, ymax - ymin, 1e-3) * (1 + 1e-6)
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    return RasterGrid.from_bounds(cx - side / 2, cy - side / 2, cx + side / 2, cy + side / 2,
                                  shape=(px, px))


def _to_byte(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Map *values* linearly so lo..hi -> 1..255 (clipped)."""
    span = hi - lo if hi > lo else 1.0
    return 1.0 + 254.0 * np.clip((values - lo) / span, 0.0, 1.0)


def _down2(stack: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """2x2 mean of *stack* over the valid pixels of each block (0 where none)."""
    c, h, w = stack.shape
    v = valid.reshape(h // 2, 2, w // 2, 2).sum(axis=(1, 3))
    s = (stack * valid).reshape(c, h // 2, 2, w // 2, 2).sum(axis=(2, 4))
    return np.where(v > 0, s / np.maximum(v, 1), 0.0)


def ramp_image(
    xyz_m: np.ndarray,
    intensity: np.ndarray | None,
    *,
    image_px: int = IMAGE_PX,
    patch_px: int = 32,
    kappa_max: int = 50,
    height_range_m: float = 0.30,
    max_above_m: float = 0.8,
    fill_only: bool = True,
) -> RampImage:
    """Render one crop as the segmenter's 3-channel image (see the module docstring).

    Parameters
    ----------
    xyz_m : (n, 3)
        Points in metres (any local origin).
    intensity : (n,) or None
        Return intensity.
    image_px
        Side of the rasterised grid (512); the output is half of it.

    Raises
    ------
    InputDataError
        With fewer than 3 points, non-finite coordinates or a wrong intensity length.
    """
    xyz = np.asarray(xyz_m, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) < 3:
        raise InputDataError(f"a ramp image needs at least 3 points (n, 3), got {xyz.shape}")
    if not np.isfinite(xyz).all():
        raise InputDataError("a ramp image needs finite coordinates")
    if intensity is not None and len(intensity) != len(xyz):
        raise InputDataError(f"{len(intensity)} intensity values for {len(xyz)} points")
    if image_px % (2 * patch_px):
        raise ValueError(f"image_px must be a multiple of {2 * patch_px}")
    g512 = _square_grid(xyz[:, 0], xyz[:, 1], image_px)
    g256 = RasterGrid(g512.transform @ Affine.scale(2.0), image_px // 2, image_px // 2)
    coef = robust_plane(xyz)
    dz = xyz[:, 2] - (coef[0] * xyz[:, 0] + coef[1] * xyz[:, 1] + coef[2])
    rendered = dz <= max_above_m
    x, y = xyz[rendered, 0], xyz[rendered, 1]
    if intensity is None:
        ival = np.full(int(rendered.sum()), 128.0)
    else:
        inten = np.asarray(intensity, dtype=np.float64)[rendered]
        lo, hi = np.percentile(inten, [2, 98]) if len(inten) else (0.0, 1.0)
        ival = _to_byte(inten, lo, hi)
    hval = _to_byte(dz[rendered], -height_range_m, height_range_m)
    s_i, count = accumulate(g512, x, y, ival)
    s_h, _ = accumulate(g512, x, y, hval)
    occ = count > 0
    n = np.maximum(count, 1)
    stack = np.stack([np.where(occ, s_i / n, 0.0), np.where(occ, s_h / n, 0.0)])
    dil, filled = adaptive_dilate(stack, occ, patch_px=patch_px, kappa_max=kappa_max,
                                  fill_only=fill_only)
    down = _down2(dil, filled[None]) / 255.0
    cover = occ.reshape(image_px // 2, 2, image_px // 2, 2).mean(axis=(1, 3))
    channels = np.concatenate([down, cover[None]]).astype(np.float32)
    rows, cols, _ = g256.pixel_index(xyz[:, 0], xyz[:, 1])
    side = image_px // 2
    return RampImage(channels, g512, g256, np.clip(rows, 0, side - 1),
                     np.clip(cols, 0, side - 1), rendered, filled)


def codes_to_index(labels: np.ndarray) -> np.ndarray:
    """Class index per point: 0 for non-ramp codes, 1..6 for 120..125.

    >>> codes_to_index(np.array([2, 120, 125, 0, 123])).tolist()
    [0, 1, 6, 0, 4]
    """
    lut = np.zeros(256, dtype=np.uint8)
    lut[list(RAMP_CODES)] = np.arange(1, len(RAMP_CODES) + 1, dtype=np.uint8)
    return lut[np.asarray(labels, dtype=np.uint8)]


def label_mask(img: RampImage, xyz_m: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Rasterised training target: class index per 256-pixel (0 background, 1..6 = 120..125).

    The majority class of the rendered points of each 512-pixel, empty pixels of the
    dilated support filled from the nearest measured pixel, then the majority of each
    2 x 2 block. Pixels outside the image support are 0.

    Returns
    -------
    (256, 256) uint8
    """
    xyz = np.asarray(xyz_m, dtype=np.float64)
    cls = codes_to_index(labels).astype(np.int64)
    g = img.grid512
    rows, cols, inside = g.pixel_index(xyz[:, 0], xyz[:, 1])
    keep = inside & img.rendered
    nclass = len(RAMP_CODES) + 1
    flat = (rows[keep] * g.width + cols[keep]) * nclass + cls[keep]
    votes = np.bincount(flat, minlength=g.height * g.width * nclass).reshape(
        g.height, g.width, nclass)
    measured = votes.sum(axis=2) > 0
    major = votes.argmax(axis=2)
    if measured.any():
        _, (ir, ic) = ndimage.distance_transform_edt(~measured, return_indices=True)
        major = major[ir, ic]
    major = np.where(img.filled512, major, 0)
    h2, w2 = g.height // 2, g.width // 2
    blocks = major.reshape(h2, 2, w2, 2)
    counts = np.stack([(blocks == c).sum(axis=(1, 3)) for c in range(nclass)])
    return counts.argmax(axis=0).astype(np.uint8)


def reduce_image(channels: np.ndarray, px: int) -> np.ndarray:
    """Block-average ``(C, S, S)`` channels to ``(C, px, px)`` (S a multiple of px).

    Intensity and height (channels 0, 1) average over their non-empty pixels, so image
    edges do not darken; coverage (channel 2) is a plain mean.
    """
    c, s, _ = channels.shape
    if s == px:
        return channels
    if s % px:
        raise ValueError(f"cannot reduce a {s}-pixel image to {px}")
    f = s // px
    valid = channels[0] > 0
    v = valid.reshape(px, f, px, f).sum(axis=(1, 3))
    vals = (channels[:2] * valid).reshape(2, px, f, px, f).sum(axis=(2, 4))
    out = np.empty((c, px, px), dtype=np.float32)
    out[:2] = np.where(v > 0, vals / np.maximum(v, 1), 0.0)
    out[2:] = channels[2:].reshape(c - 2, px, f, px, f).mean(axis=(2, 4))
    return out


def reduce_labels(mask: np.ndarray, px: int) -> np.ndarray:
    """Majority class of each block of an ``(S, S)`` class-index mask, ``(px, px)``.

    >>> reduce_labels(np.array([[1, 1, 0, 0], [1, 2, 0, 3], [0] * 4, [0] * 4]), 2).tolist()
    [[1, 0], [0, 0]]
    """
    m = np.asarray(mask)
    s = m.shape[0]
    if s == px:
        return m.astype(np.uint8)
    f = s // px
    blocks = m.reshape(px, f, px, f)
    nclass = len(RAMP_CODES) + 1
    counts = np.stack([(blocks == c).sum(axis=(1, 3)) for c in range(nclass)])
    return counts.argmax(axis=0).astype(np.uint8)
