"""Boxes from the detector's dense outputs.

Two decoders over the same maps (probabilities, not logits):

- :func:`boxes_from_mask` (the default): connected components of the ramp mask, split
  between heatmap peaks when one component holds several ramps; the box is the tight
  extent of the component's pixels, scored by its highest heatmap value.
- :func:`boxes_from_centres` (CenterNet): one box per heatmap peak, sized by the size head.

Boxes are pixel coordinates ``(col0, row0, col1, row1)`` (pixel corners at integers);
:func:`pixel_boxes_to_map` turns them into map boxes on a :class:`RasterGrid`.

Examples
--------
>>> heat = np.zeros((20, 20)); heat[5, 8] = 0.9
>>> mask = np.zeros((20, 20)); mask[3:8, 4:13] = 0.8
>>> boxes, scores = boxes_from_mask(mask, heat)
>>> boxes.tolist(), scores.round(2).tolist()
([[4.0, 3.0, 13.0, 8.0]], [0.9])
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

__all__ = ["boxes_from_centres", "boxes_from_mask", "find_peaks", "pixel_boxes_to_map"]

_EIGHT = np.ones((3, 3), dtype=bool)


def find_peaks(
    heat: np.ndarray, *, threshold: float = 0.3, radius: int = 1, min_distance: float = 0.0
):
    """Local maxima of a heatmap (``(2r+1)²`` max filter) at or above *threshold*.

    Peaks closer than *min_distance* pixels to a higher kept peak are dropped, and so is
    all but one pixel of a flat top (equal neighbours).

    Returns
    -------
    (rows, cols, values)
        Sorted by descending value.
    """
    heat = np.asarray(heat, dtype=np.float64)
    peak = ndimage.maximum_filter(heat, size=2 * radius + 1, mode="constant", cval=-np.inf)
    rows, cols = np.nonzero((heat == peak) & (heat >= threshold))
    vals = heat[rows, cols]
    order = np.argsort(-vals, kind="stable")
    rows, cols, vals = rows[order], cols[order], vals[order]
    sep2 = max(float(min_distance), float(radius) + 0.5) ** 2
    keep: list[int] = []
    for i in range(len(rows)):
        if all((rows[i] - rows[j]) ** 2 + (cols[i] - cols[j]) ** 2 > sep2 for j in keep):
            keep.append(i)
    k = np.asarray(keep, dtype=np.int64)
    return rows[k], cols[k], vals[k]


def boxes_from_mask(
    mask: np.ndarray,
    heat: np.ndarray,
    *,
    mask_threshold: float = 0.5,
    peak_threshold: float = 0.3,
    min_area_px: int = 4,
    min_peak_distance: float = 5.0,
    relative: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Ramp boxes from mask components, split by heatmap peaks.

    Parameters
    ----------
    mask, heat
        ``(H, W)`` ramp probability and centre heatmap on the same grid.
    mask_threshold
        Pixels at or above it are ramp.
    peak_threshold
        Heatmap peaks at or above it split a component: each pixel goes to its nearest
        peak. A component without such a peak stays whole.
    min_area_px
        Components (or parts) with fewer pixels are dropped.
    min_peak_distance
        Peaks closer than this (pixels) to a higher one do not split (one ramp's heatmap
        may have two tops; two ramps' centres lie metres apart).
    relative
        Within each part, only pixels at or above ``relative`` times the part's highest
        probability span the box (0.5: a half-maximum contour, so a confident and a
        faint ramp are cut at the same relative level).

    Returns
    -------
    (boxes, scores)
        ``(n, 4)`` pixel boxes and ``(n,)`` scores (the part's highest heatmap value).
    """
    mask = np.asarray(mask, dtype=np.float64)
    heat = np.asarray(heat, dtype=np.float64)
    if mask.shape != heat.shape or mask.ndim != 2:
        raise ValueError(f"mask {mask.shape} and heat {heat.shape} must be equal 2-D shapes")
    lab, n = ndimage.label(mask >= mask_threshold, structure=_EIGHT)
    pr, pc, _ = find_peaks(heat, threshold=peak_threshold, min_distance=min_peak_distance)
    boxes, scores = [], []
    for k, sl in enumerate(ndimage.find_objects(lab), start=1):
        if sl is None:
            continue
        rr, cc = np.nonzero(lab[sl] == k)
        rr = rr + sl[0].start
        cc = cc + sl[1].start
        inside = lab[pr, pc] == k
        if inside.sum() >= 2:
            d2 = (rr[:, None] - pr[inside][None, :]) ** 2 + (cc[:, None] - pc[inside][None, :]) ** 2
            owner = np.argmin(d2, axis=1)
            groups = [owner == j for j in range(int(inside.sum()))]
        else:
            groups = [np.ones(len(rr), dtype=bool)]
        for g in groups:
            if g.sum() < min_area_px:
                continue
            r, c = rr[g], cc[g]
            if relative > 0:
                v = mask[r, c]
                strong = v >= relative * v.max()
                r, c = r[strong], c[strong]
            boxes.append([c.min(), r.min(), c.max() + 1, r.max() + 1])
            scores.append(heat[r, c].max())
    return np.asarray(boxes, np.float64).reshape(-1, 4), np.asarray(scores, np.float64)


def boxes_from_centres(
    heat: np.ndarray,
    size_m: np.ndarray,
    *,
    pixel_size_m: float,
    peak_threshold: float = 0.3,
    min_peak_distance: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """CenterNet decoding: a box of the predicted size around every heatmap peak.

    Parameters
    ----------
    heat
        ``(H, W)`` centre heatmap.
    size_m
        ``(2, H, W)`` log width and height in metres.
    pixel_size_m
        Pixel size of the maps in metres.

    Examples
    --------
    >>> heat = np.zeros((10, 10)); heat[4, 4] = 0.8
    >>> size = np.full((2, 10, 10), np.log(0.6))
    >>> boxes_from_centres(heat, size, pixel_size_m=0.2)[0].round(6).tolist()
    [[3.0, 3.0, 6.0, 6.0]]
    """
    rows, cols, vals = find_peaks(heat, threshold=peak_threshold, min_distance=min_peak_distance)
    w = np.exp(np.asarray(size_m)[0, rows, cols]) / pixel_size_m
    h = np.exp(np.asarray(size_m)[1, rows, cols]) / pixel_size_m
    cx, cy = cols + 0.5, rows + 0.5
    boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1)
    return boxes.reshape(-1, 4), vals


def pixel_boxes_to_map(boxes_px: np.ndarray, grid) -> np.ndarray:
    """Pixel boxes on *grid* to map boxes ``(xmin, ymin, xmax, ymax)`` in the grid's units.

    Examples
    --------
    >>> from rampgis.bev.grid import RasterGrid
    >>> g = RasterGrid.from_bounds(100.0, 200.0, 110.0, 210.0, pixel_size=0.5)
    >>> pixel_boxes_to_map(np.array([[0, 0, 2, 4]]), g).tolist()
    [[100.0, 208.0, 101.0, 210.0]]
    """
    b = np.asarray(boxes_px, dtype=np.float64).reshape(-1, 4)
    t = grid.transform
    x0 = t.c + t.a * b[:, 0]
    x1 = t.c + t.a * b[:, 2]
    y_top = t.f + t.e * b[:, 1]
    y_bot = t.f + t.e * b[:, 3]
    return np.stack([x0, y_bot, x1, y_top], axis=1)
