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
from collections.abc import Mapping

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


def _sides(index, frame, params, labels, out: Measurements, edge_se: dict
           ) -> tuple[tuple, tuple]:
    """Side edges for the widths; a note for each kept from the corners. *edge_se*
    takes the refined edges' standard errors (the corners' stay where kept)."""
    edges = side_edges(index, frame, params, labels)
    for name, e in edges.items():
        if not e.refined:
            out.notes[f"{name} edge"] = f"widths end on the corners' edge: {e.reason}"
        else:
            edge_se[name] = e.se_m
    return edges["left"].line, edges["right"].line


def _median_slope(out: Measurements, letter: str) -> float | None:
    """Median of the measured values of feature *letter*, as a fraction."""
    vals = [abs(v) for k, v in out.values.items() if k[0] == letter and v is not None]
    return float(np.median(vals)) / 100.0 if vals else None


def _direction_se(out: Measurements, turn_se: Mapping[str, float], params: MeasureParams
                  ) -> None:
    """Add to each slope's standard error what the uncertain direction of its line adds.

    A line turned by a small angle ``da`` reads the surface's slope across it times
    ``da`` on top of the slope along it. The lines' directions come from the edges:
    an A line joins points on the bottom and top edges placed from the side edges (it
    turns with the sides' common direction), a B line at fraction ``f`` of the sides
    joins points placed from the bottom (weight ``1 - f``) and top (``f``) edges; I and
    J lines run along / across the top edge, F, G and H along / across the bottom edge
    (the curb line). The slope across is the median of the other family measured on
    the same surface (B for A, A for B, J for I, I for J, G for F, F for G and H), the
    turn's standard error that of the edges' directions (*turn_se*, metres per metre).
    Edges without one add nothing: the slope's standard error is then its fit's.
    """
    side = turn_se.get("left") if "right" in turn_se else None
    top, bottom = turn_se.get("top"), turn_se.get("bottom")

    def widen(letter: str, across: str, turn_of) -> None:
        cross = _median_slope(out, across)
        if cross is None:
            return
        for name in [k for k in out.values if k[0] == letter]:
            turn = turn_of(name)
            if turn is not None:
                out.widen_se(name, cross * turn)

    def b_turn(name: str) -> float | None:
        i = int(name[1:]) - 1
        if top is None or bottom is None or i >= len(params.fractions):
            return None
        f = params.fractions[i]
        return float(np.hypot(f * top, (1.0 - f) * bottom))

    widen("A", "B", lambda _: side)
    widen("B", "A", b_turn)
    for letter, across in (("I", "J"), ("J", "I")):
        widen(letter, across, lambda _: top)
    for letter, across in (("F", "G"), ("G", "F"), ("H", "F")):
        widen(letter, across, lambda _: bottom)


def measure_ramp(
    xyz_m: np.ndarray,
    corners_m: np.ndarray,
    *,
    labels: np.ndarray | None = None,
    params: MeasureParams = MeasureParams(),
    refine_edges: bool = False,
    edge_se_m: Mapping[str, float] | None = None,
    edge_turn_se: Mapping[str, float] | None = None,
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
    edge_se_m : mapping, optional
        Standard error (metres) of the corners' edges ``"left"`` (P4-P1), ``"right"``
        (P3-P2), ``"top"`` (P1-P2), ``"bottom"`` (P4-P3) across themselves at their
        middles, e.g. :attr:`rampgis.measure.outline.Outline.edge_se_m`. Widths and
        depths that end on an edge without one have no standard error.
    edge_turn_se : mapping, optional
        Standard error of those edges' directions (metres across per metre along),
        e.g. :attr:`rampgis.measure.outline.Outline.edge_turn_se`.

    Returns
    -------
    Measurements
        ``values`` has every name of :data:`rampgis.rules.SUBFEATURES`, ``None`` with a
        reason in ``notes`` where it could not be measured; ``standard_errors`` the
        standard error of each where the method gives one (slopes from their line
        fits; widths and depths from the edges they end on; the warning surface from
        the spread of its labeled points).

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
    edge_se = {k: float(v) for k, v in (edge_se_m or {}).items() if v is not None}
    turn_se = {k: float(v) for k, v in (edge_turn_se or {}).items() if v is not None}
    sides = _sides(index, frame, params, lab, out, edge_se) if refine_edges else None
    measure_center(index, frame, params, out, sides, edge_se_m=edge_se)
    measure_flares(index, frame, params, out, lab, inner_se_m=edge_se.get("bottom"))
    measure_gutter(index, frame, params, out,
                   labels=lab if params.gutter_ends_from_labels else None)
    measure_landing(index, frame, params, out, sides,
                    labels=lab if params.landing_ends_from_labels else None, edge_se_m=edge_se,
                    edge_turn_se=turn_se)
    measure_dws(index.xyz, frame, params, out, lab)
    _direction_se(out, turn_se, params)
    out.number_from_right()
    unexplained = [k for k in out.unmeasured() if k not in out.notes]
    if unexplained:  # every module gives a reason; this guards the invariant
        out.missing(unexplained, "not measured")
    log.debug("measured %d of %d values", len(SUBFEATURES) - len(out.unmeasured()),
              len(SUBFEATURES))
    return out
