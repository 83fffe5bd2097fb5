"""Merging patch predictions in map space: a weighted mosaic on the tile grid, and NMS.

Overlapping patches cut from one tile grid lie on the same pixel lattice, so their dense
outputs are averaged pixel by pixel into a tile-wide mosaic (weights taper towards each
patch's border, where the network saw the least context). Boxes decoded once from the
mosaic are therefore already merged: a ramp seen by two patches gives one box.

Examples
--------
>>> from rampgis.bev.grid import RasterGrid
>>> tile = RasterGrid.from_bounds(0, 0, 8, 4, pixel_size=1.0)
>>> m = Mosaic(tile, {"p": 1})
>>> m.add(tile.window(0, 0, 4, 4), {"p": np.ones((4, 4))})
>>> m.add(tile.window(2, 0, 6, 4), {"p": np.zeros((4, 4))})
>>> m.result()["p"][1].round(2).tolist()
[1.0, 1.0, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0]
"""

from __future__ import annotations

import numpy as np

from rampgis.detect.metrics import box_iou

__all__ = ["Mosaic", "border_taper", "nms"]


def border_taper(shape: tuple[int, int], margin_px: int, floor: float = 0.05) -> np.ndarray:
    """Weights rising linearly from *floor* at a patch's edge to 1 at *margin_px* inside.

    Examples
    --------
    >>> border_taper((5, 5), 2, floor=0.0)[2].round(2).tolist()
    [0.25, 0.75, 1.0, 0.75, 0.25]
    """
    h, w = shape
    if margin_px <= 0:
        return np.ones(shape)

    def ramp(n: int) -> np.ndarray:
        i = np.arange(n) + 0.5
        d = np.minimum(i, n - i)
        return np.clip(d / margin_px, 0.0, 1.0)

    t = np.minimum(ramp(h)[:, None], ramp(w)[None, :])
    return floor + (1.0 - floor) * t


class Mosaic:
    """Weighted average of patch maps on a tile grid.

    Parameters
    ----------
    grid
        The tile :class:`~rampgis.bev.grid.RasterGrid`; patches must lie on its lattice.
    channels
        Map name -> number of channels (1 gives ``(H, W)`` maps, more ``(C, H, W)``).
    """

    def __init__(self, grid, channels: dict[str, int]) -> None:
        self.grid = grid
        self._sum = {k: np.zeros((c, *grid.shape)) for k, c in channels.items()}
        self._squeeze = {k: c == 1 for k, c in channels.items()}
        self._weight = np.zeros(grid.shape)

    def _offset(self, window) -> tuple[int, int]:
        g, w = self.grid.transform, window.transform
        if not np.isclose(w.a, g.a) or not np.isclose(w.e, g.e):
            raise ValueError("patch pixel size differs from the mosaic's")
        col = (w.c - g.c) / g.a
        row = (w.f - g.f) / g.e
        if abs(col - round(col)) > 1e-6 or abs(row - round(row)) > 1e-6:
            raise ValueError("patch is not on the mosaic's pixel lattice")
        return int(round(row)), int(round(col))

    def add(self, window, maps: dict[str, np.ndarray], weight: np.ndarray | None = None) -> None:
        """Add one patch's maps (each ``window.shape`` or ``(C, *window.shape)``)."""
        r0, c0 = self._offset(window)
        h, w = window.shape
        wt = np.ones((h, w)) if weight is None else np.asarray(weight, dtype=np.float64)
        rs = slice(max(r0, 0), min(r0 + h, self.grid.height))
        cs = slice(max(c0, 0), min(c0 + w, self.grid.width))
        if rs.start >= rs.stop or cs.start >= cs.stop:
            return
        prs = slice(rs.start - r0, rs.stop - r0)
        pcs = slice(cs.start - c0, cs.stop - c0)
        wcut = wt[prs, pcs]
        for k, acc in self._sum.items():
            v = np.asarray(maps[k], dtype=np.float64).reshape(acc.shape[0], h, w)
            acc[:, rs, cs] += v[:, prs, pcs] * wcut
        self._weight[rs, cs] += wcut

    def result(self) -> dict[str, np.ndarray]:
        """The averaged maps (0 where no patch contributed)."""
        wt = self._weight
        out = {}
        for k, acc in self._sum.items():
            avg = np.divide(acc, wt, out=np.zeros_like(acc), where=wt > 0)
            out[k] = avg[0] if self._squeeze[k] else avg
        return out


def nms(boxes: np.ndarray, scores: np.ndarray, *, iou_threshold: float = 0.3) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression, by descending score.

    Examples
    --------
    >>> nms(np.array([[0, 0, 2, 2], [0, 0, 2, 2.1], [5, 5, 6, 6]]), np.array([0.5, 0.9, 0.4]))
    array([1, 2])
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    order = np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable")
    iou = box_iou(boxes, boxes)
    keep: list[int] = []
    alive = np.ones(len(boxes), dtype=bool)
    for i in order:
        if not alive[i]:
            continue
        keep.append(int(i))
        alive &= iou[i] <= iou_threshold
    return np.asarray(keep, dtype=np.int64)
