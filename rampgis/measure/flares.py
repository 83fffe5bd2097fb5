"""Flare slopes D1 (left, P4 -> P5) and E1 (right, P3 -> P6) along the curb.

The reference line is the flare's bottom edge on the curb line: from P4 (P3) along the
curb, as far as P5 (P6) reaches along it (``params.along_frame``), or straight to P5
(P6) (the paper, default). A flare's outer corner is the least certain corner, and a line
pointing up the flare would add the running slope to the flare slope. Only the points
on the flare's side of the line are used (the other side is gutter, a different surface), and, when
labels are given, only the flare's own points (122 left, 123 right) if enough carry them.

Standard error: the line fit's (:attr:`rampgis.measure.lines.LineFit.slope_se`). The
outer corners P5 / P6 come from the geometry stage without an uncertainty, so the
line's direction error is not in it; end to end on synthetic ramps (outline settled
on the labels) 78-80 % of D and E lay within 2 SE of the truth, against 92-95 % on the
true corners.
"""

from __future__ import annotations

import numpy as np

from rampgis.measure.frame import RampFrame
from rampgis.measure.lines import PointIndex, RefLine
from rampgis.measure.params import MeasureParams
from rampgis.measure.result import Measurements
from rampgis.ramp import Component

__all__ = ["MIN_FLARE_M", "flare_reference_lines", "measure_flares"]

#: A flare whose outer corner reaches less than this along the curb is not measured.
MIN_FLARE_M = 0.1

_FLARES = (("D1", 4, 5, Component.LEFT_FLARE), ("E1", 3, 6, Component.RIGHT_FLARE))


def flare_reference_lines(
    frame: RampFrame, labels: np.ndarray | None, params: MeasureParams
) -> dict[str, RefLine]:
    """Reference lines ``"D1"`` and ``"E1"`` for the flares whose outer corner was found
    (and lies at least :data:`MIN_FLARE_M` beyond the center ramp along the curb)."""
    out = {}
    for name, inner, outer, code in _FLARES:
        if not frame.has(outer):
            continue
        a, b = frame.xy(inner), frame.xy(outer)
        outward = -1.0 if name == "D1" else 1.0  # left flare lies in -u, right in +u
        reach = float((b - a) @ frame.u_hat) * outward
        if reach < MIN_FLARE_M:
            continue
        if params.along_frame:
            b = a + outward * reach * frame.u_hat
        # the flare lies up the ramp (+v) from its bottom edge
        left_normal = np.array([-(b - a)[1], (b - a)[0]])
        side = 1 if left_normal @ frame.v_hat > 0 else -1
        pool = None
        if labels is not None:
            mask = labels == int(code)
            if mask.sum() >= params.min_points:
                pool = mask
        out[name] = RefLine(a, b, side=side, pool=pool)
    return out


def measure_flares(
    index: PointIndex,
    frame: RampFrame,
    params: MeasureParams,
    out: Measurements,
    labels: np.ndarray | None = None,
) -> None:
    """Measure D1 and E1 into *out*."""
    refs = flare_reference_lines(frame, labels, params)
    for name, _, outer, _ in _FLARES:
        if name not in refs:
            reason = (f"flare corner P{outer} not found" if not frame.has(outer) else
                      f"flare corner P{outer} does not lie beyond the center ramp along the "
                      "curb")
            out.missing([name], reason)
            continue
        out.measure(index, refs[name], params, slope=name)
