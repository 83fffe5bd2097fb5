"""Training targets of the detector from a ramp instance raster and ramp boxes.

Boxes here are in *pixel* coordinates of the input patch, ``(col0, row0, col1, row1)``
with pixel corners at integers (so a single pixel ``(r, c)`` is the box
``(c, r, c + 1, r + 1)``), the same convention as :class:`rampgis.bev.grid.RasterGrid`.

Examples
--------
>>> lab = np.zeros((8, 8), np.int32)
>>> lab[2:4, 1:6] = 1
>>> instance_boxes(lab).tolist()
[[1.0, 2.0, 6.0, 4.0]]
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

__all__ = ["gaussian_sigma", "instance_boxes", "make_targets"]


def instance_boxes(labels: np.ndarray) -> np.ndarray:
    """Tight pixel-edge box of every instance id ``1..max`` present in *labels*.

    Parameters
    ----------
    labels
        ``(H, W)`` integer raster, 0 = background.

    Returns
    -------
    ndarray
        ``(n, 4)`` float boxes ``(col0, row0, col1, row1)`` in increasing id order
        (ids absent from the raster are skipped).
    """
    labels = np.asarray(labels)
    out = []
    for sl in ndimage.find_objects(labels.astype(np.int64)):
        if sl is None:
            continue
        rs, cs = sl
        out.append([cs.start, rs.start, cs.stop, rs.stop])
    return np.asarray(out, dtype=np.float64).reshape(-1, 4)


def gaussian_sigma(width_px, height_px) -> np.ndarray:
    """Heatmap sigma (output pixels) for boxes of the given size (output pixels).

    A sixth of the shorter side, at least one pixel: the peak stays inside the ramp and
    neighbouring ramps at a corner keep separate peaks.
    """
    return np.maximum(np.minimum(np.asarray(width_px), np.asarray(height_px)) / 6.0, 1.0)


def make_targets(
    mask: np.ndarray,
    boxes: np.ndarray,
    *,
    out_stride: int,
    pixel_size_m: float,
) -> dict[str, np.ndarray]:
    """Dense targets at ``out_stride`` of the input.

    Parameters
    ----------
    mask
        ``(H, W)`` ramp mask (bool or fraction) at input resolution; ``H`` and ``W``
        multiples of *out_stride*.
    boxes
        ``(n, 4)`` ramp boxes in input pixel coordinates (may reach outside the patch).
    out_stride
        Output stride of the network.
    pixel_size_m
        Input pixel size in metres (sizes are regressed in metres).

    Returns
    -------
    dict
        ``mask`` (h, w) float32 fraction of ramp pixels, ``heat`` (h, w) float32
        Gaussian heatmap (1 at each centre inside the patch), ``size`` (2, h, w) float32
        log width/height in metres, ``size_weight`` (h, w) float32 (1 at the centre pixel
        and its 8 neighbours of every box whose centre is inside).
    """
    mask = np.asarray(mask, dtype=np.float32)
    big_h, big_w = mask.shape
    s = int(out_stride)
    if big_h % s or big_w % s:
        raise ValueError(f"patch {mask.shape} is not a multiple of the stride {s}")
    h, w = big_h // s, big_w // s
    frac = mask.reshape(h, s, w, s).mean(axis=(1, 3))
    heat = np.zeros((h, w), np.float32)
    size = np.zeros((2, h, w), np.float32)
    weight = np.zeros((h, w), np.float32)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    rows = np.arange(h)[:, None] + 0.5
    cols = np.arange(w)[None, :] + 0.5
    for c0, r0, c1, r1 in boxes / s:
        cx, cy = (c0 + c1) / 2, (r0 + r1) / 2
        if not (0 <= cx < w and 0 <= cy < h):
            continue
        sig = float(gaussian_sigma(c1 - c0, r1 - r0))
        icx, icy = int(cx), int(cy)
        # peak exactly 1 at the centre pixel, Gaussian around it
        g = np.exp(-((cols - (icx + 0.5)) ** 2 + (rows - (icy + 0.5)) ** 2) / (2 * sig**2))
        heat = np.maximum(heat, g.astype(np.float32))
        ys = slice(max(icy - 1, 0), min(icy + 2, h))
        xs = slice(max(icx - 1, 0), min(icx + 2, w))
        size[0, ys, xs] = np.log(max((c1 - c0) * s * pixel_size_m, 1e-3))
        size[1, ys, xs] = np.log(max((r1 - r0) * s * pixel_size_m, 1e-3))
        weight[ys, xs] = 1.0
    return {"mask": frac, "heat": heat, "size": size, "size_weight": weight}
