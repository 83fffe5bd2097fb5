"""Ramps from a classification that already holds the component codes.

Each ramp is a cluster, in plan, of its center-ramp, warning-surface and flare points
(codes 120-123). The points are first reduced to occupied cells of a fine plan grid, so
DBSCAN works on a few thousand cells instead of every point, then each point takes its
cell's cluster.
"""

from __future__ import annotations

import logging

import numpy as np

from rampgis.ramp import Component

__all__ = [
    "CLUSTER_CODES",
    "CLUSTER_EPS_M",
    "CLUSTER_CELL_M",
    "MIN_RAMP_AREA_M2",
    "cluster_ramp_points",
    "ramp_boxes",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Codes that make a ramp's cluster (the landing and gutter join ramps that touch).
CLUSTER_CODES: tuple[int, ...] = (
    int(Component.CENTER), int(Component.WARNING),
    int(Component.LEFT_FLARE), int(Component.RIGHT_FLARE),
)

#: Neighbourhood of the plan DBSCAN, metres.
CLUSTER_EPS_M = 1.0

#: Plan cell the points are reduced to before clustering, metres.
CLUSTER_CELL_M = 0.25

#: Clusters covering less plan area than this are dropped as stray labels, square metres.
MIN_RAMP_AREA_M2 = 0.5


def cluster_ramp_points(
    xy_m: np.ndarray,
    classification: np.ndarray,
    *,
    eps_m: float = CLUSTER_EPS_M,
    cell_m: float = CLUSTER_CELL_M,
    min_area_m2: float = MIN_RAMP_AREA_M2,
) -> np.ndarray:
    """A ramp number per point (``-1``: not a ramp point, or in a dropped cluster).

    Parameters
    ----------
    xy_m : (n, 2) float
        Plan coordinates, metres.
    classification : (n,) int
        LAS classification; points with :data:`CLUSTER_CODES` are clustered.
    eps_m, cell_m, min_area_m2
        DBSCAN neighbourhood, plan cell and least cluster area.

    Returns
    -------
    (n,) int
        Ramps numbered 0, 1, ... by ascending (x, y) of their cluster's lowest cell.
    """
    from sklearn.cluster import DBSCAN

    xy_m = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    out = np.full(len(xy_m), -1, dtype=np.int64)
    sel = np.flatnonzero(np.isin(classification, CLUSTER_CODES))
    if not len(sel):
        return out
    cells = np.floor(xy_m[sel] / cell_m).astype(np.int64)
    uniq, inverse = np.unique(cells, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    labels = DBSCAN(eps=eps_m / cell_m, min_samples=1).fit_predict(uniq.astype(np.float64))
    min_cells = max(1, int(np.ceil(min_area_m2 / cell_m**2)))
    counts = np.bincount(labels)
    kept = [k for k in range(len(counts)) if counts[k] >= min_cells]
    # number the clusters by their first cell (np.unique sorts cells by x then y)
    first = {k: int(np.flatnonzero(labels == k)[0]) for k in kept}
    order = sorted(kept, key=lambda k: first[k])
    remap = np.full(len(counts), -1, dtype=np.int64)
    remap[order] = np.arange(len(order))
    out[sel] = remap[labels[inverse]]
    dropped = len(counts) - len(kept)
    if dropped:
        log.debug("%d cluster(s) of ramp codes smaller than %.2f m2 dropped", dropped, min_area_m2)
    return out


def ramp_boxes(xy: np.ndarray, ramp_of_point: np.ndarray) -> np.ndarray:
    """The plan bounds ``(k, 4)`` ``(xmin, ymin, xmax, ymax)`` of each ramp number."""
    k = int(ramp_of_point.max()) + 1 if len(ramp_of_point) else 0
    boxes = np.zeros((max(k, 0), 4))
    for i in range(k):
        p = xy[ramp_of_point == i]
        boxes[i] = (p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max())
    return boxes
