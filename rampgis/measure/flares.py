"""Flare slopes D1 (left, P4 -> P5) and E1 (right, P3 -> P6) along the curb.

The reference line is the flare's bottom edge on the curb line: from P4 (P3) along the
curb, as far as P5 (P6) reaches along it (``params.along_frame``), or straight to P5
(P6) (the paper, default). A flare's outer corner is the least certain corner, and a line
pointing up the flare would add the running slope to the flare slope. Only the points
on the flare's side of the line are used (the other side is gutter, a different surface), and, when
labels are given, only the flare's own points (122 left, 123 right) if enough carry them.

Standard error: the line fit's (:attr:`rampgis.measure.lines.LineFit.slope_se`) and
what the uncertain direction of the line adds (:func:`direction_se`): the flare rises
up the ramp as well as along the curb, so a line turned by ``da`` reads its slope
across (the fit's :attr:`~rampgis.measure.lines.LineFit.cross_slope`, about the running
slope) times ``da``. The turn comes from the two ends' positions across the line: the
inner corner P4 / P3 from the bottom edge's standard error where the outline gives one,
the outer corner P5 / P6 (an extreme labeled point) from the point spacing ``s`` as
``s / sqrt(12)``, the standard deviation of a position known to one spacing. End to
end on 40 synthetic ramps (outline settled on the labels) the D and E errors follow
that term (correlation 0.76), and the truth lies within 2 SE for 0.78-0.80 of them with
the fit's error alone, 0.95 with the direction's.
"""

from __future__ import annotations

import numpy as np

from rampgis.measure.frame import RampFrame
from rampgis.measure.lines import PointIndex, RefLine
from rampgis.measure.params import MeasureParams
from rampgis.measure.result import Measurements
from rampgis.ramp import Component

__all__ = ["MIN_FLARE_M", "direction_se", "flare_reference_lines", "measure_flares"]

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


def direction_se(fit, ref: RefLine, params: MeasureParams,
                 inner_se_m: float | None = None) -> float | None:
    """The slope error (fraction) a flare line's uncertain direction adds (module notes).

    ``None`` when the fit has no slope across (the ``"svd"`` line model) or no points.

    >>> from rampgis.measure.lines import LineFit
    >>> fit = LineFit(np.zeros((2, 3)), 0.07, 1.5, n_points=600, n_iter=2,
    ...               half_width_m=0.1, cross_slope=-0.08)
    >>> ref = RefLine((0.0, 0.0), (1.5, 0.0), side=1)
    >>> round(direction_se(fit, ref, MeasureParams()) * 100, 3)  # percent
    0.034
    >>> round(direction_se(fit, ref, MeasureParams(), inner_se_m=0.01) * 100, 3)
    0.058
    """
    if fit.cross_slope is None or fit.n_points < 1 or not fit.half_width_m > 0:
        return None
    run = max(ref.length_m - 2 * params.end_trim_m, 1e-3)
    area = fit.half_width_m * run * (1 if ref.side else 2)
    spacing = float(np.sqrt(area / fit.n_points))
    outer = spacing / np.sqrt(12.0)
    inner = outer if inner_se_m is None else float(inner_se_m)
    return abs(fit.cross_slope) * float(np.hypot(inner, outer)) / ref.length_m


def measure_flares(
    index: PointIndex,
    frame: RampFrame,
    params: MeasureParams,
    out: Measurements,
    labels: np.ndarray | None = None,
    inner_se_m: float | None = None,
) -> None:
    """Measure D1 and E1 into *out*; *inner_se_m*: standard error of the inner corners'
    position across the flare lines (the bottom edge's, metres), ``None`` if unknown."""
    refs = flare_reference_lines(frame, labels, params)
    for name, _, outer, _ in _FLARES:
        if name not in refs:
            reason = (f"flare corner P{outer} not found" if not frame.has(outer) else
                      f"flare corner P{outer} does not lie beyond the center ramp along the "
                      "curb")
            out.missing([name], reason)
            continue
        fit = out.measure(index, refs[name], params, slope=name)
        if fit is not None:
            extra = direction_se(fit, refs[name], params, inner_se_m)
            if extra is not None:
                out.widen_se(name, extra)
