"""Every CEM-5773ADE measurement of one ramp from its points and six corners.

:func:`measure_ramp` is a pure function of the points, the corners and optionally the
labels: it does not need the geometry stage, so it can be run on hand-picked corners
or tested on its own.

Examples
--------
A planar 6 % ramp, 1.3 m wide and 2 m long, with no flare corners:

>>> import numpy as np
>>> g = np.stack(np.meshgrid(np.arange(-1, 2.3, 0.02), np.arange(0, 2, 0.02)), -1)
>>> xy = g.reshape(-1, 2)
>>> xyz = np.column_stack([xy, 0.06 * xy[:, 1]])
>>> c = np.array([[0, 2, .12], [1.3, 2, .12], [1.3, 0, 0], [0, 0, 0],
...               [np.nan] * 3, [np.nan] * 3])
>>> m = measure_ramp(xyz, c)
>>> round(m.values["A2"], 3), round(m.values["B2"], 3), round(m.values["C2"], 2)
(6.0, 0.0, 51.18)
>>> m.values["D1"] is None, m.notes["D1"]
(True, 'flare corner P5 not found')
"""

from __future__ import annotations

import logging

import numpy as np

from rampgis.errors import InputDataError
from rampgis.measure.center import measure_center
from rampgis.measure.dws import measure_dws
from rampgis.measure.edges import side_edges
from rampgis.measure.flares import measure_flares
from rampgis.measure.frame import RampFrame
from rampgis.measure.gutter import measure_gutter
from rampgis.measure.landing import measure_landing
from rampgis.measure.lines import NotMeasurable, PointIndex
from rampgis.measure.params import MeasureParams
from rampgis.measure.result import Measurements
from rampgis.rules import SUBFEATURES

__all__ = ["measure_ramp"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


def _check_labels(labels, n: int) -> np.ndarray | None:
    if labels is None:
        return None
    lab = np.asarray(labels)
    if lab.shape != (n,):
        raise InputDataError(f"labels must have one value per point ({n}), got {lab.shape}")
    return lab.astype(np.int64, copy=False)


def _sides(index, frame, params, labels, out: Measurements) -> tuple[tuple, tuple]:
    """Side edges for the widths; a note for each kept from the corners."""
    edges = side_edges(index, frame, params, labels)
    for name, e in edges.items():
        if not e.refined:
            out.notes[f"{name} edge"] = f"widths end on the corners' edge: {e.reason}"
    return edges["left"].line, edges["right"].line


def measure_ramp(
    xyz_m: np.ndarray,
    corners_m: np.ndarray,
    *,
    labels: np.ndarray | None = None,
    params: MeasureParams = MeasureParams(),
    refine_edges: bool = False,
) -> Measurements:
    """Measure a ramp the way form CEM-5773ADE asks.

    Parameters
    ----------
    xyz_m : (n, 3) array
        Points of the crop, local metres (all of them: landing, gutter and road are
        found geometrically beyond the center ramp's edges).
    corners_m : (6, 3) array
        P1..P6 in local metres (rows of NaN for corners not found).
    labels : (n,) array, optional
        Component codes: restrict the flare lines to 122 / 123 points and give the
        warning surface (121). Without labels M and N are not measured.
    params : MeasureParams
    refine_edges : bool
        ``True``: the widths C and K end on the side edges found again on the points
        (:mod:`rampgis.measure.edges`) where they move the corners' edge significantly;
        ``False`` (default, until the refinement stops degrading good corners, see
        that module): on the corners' edges P4-P1 and P3-P2.

    Returns
    -------
    Measurements
        ``values`` has every name of :data:`rampgis.rules.SUBFEATURES`, ``None`` with a
        reason in ``notes`` where it could not be measured.

    Raises
    ------
    InputDataError
        If the points or corners have the wrong shape, or points are not finite.
    """
    index = PointIndex.build(xyz_m)
    lab = _check_labels(labels, len(index.xyz))
    out = Measurements.empty(SUBFEATURES)
    try:
        frame = RampFrame.from_corners(corners_m)
    except NotMeasurable as exc:
        out.missing(SUBFEATURES, str(exc))
        return out
    sides = _sides(index, frame, params, lab, out) if refine_edges else None
    measure_center(index, frame, params, out, sides)
    measure_flares(index, frame, params, out, lab)
    measure_gutter(index, frame, params, out)
    measure_landing(index, frame, params, out, sides, labels=lab)
    measure_dws(index.xyz, frame, params, out, lab)
    unexplained = [k for k in out.unmeasured() if k not in out.notes]
    if unexplained:  # every module gives a reason; this guards the invariant
        out.missing(unexplained, "not measured")
    log.debug("measured %d of %d values", len(SUBFEATURES) - len(out.unmeasured()),
              len(SUBFEATURES))
    return out
