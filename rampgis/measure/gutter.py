"""Gutter in front of the ramp (F1-F2, G1-G3) and the road beyond it (H1-H3).

The gutter is found like the landing (:mod:`rampgis.measure.landing`), by a search
perpendicular to the bottom edge P4-P3 (the curb line), away from the ramp, to the slope
break between gutter and road. A gutter pan has the same depth all along the curb and
its break with the road can be gentle (1 %), so one search over a corridor as wide as
the ramp places it (three narrow ones, as for the landing, scatter by up to a foot). Where a search
finds no break (gutter and road in one plane, or the data ends first) the gutter is
taken as :data:`UNBROKEN_GUTTER_M` deep, or to the end of the data when that is
nearer; its slopes are then those of the pavement there, which is what a level laid on
it reads, and the values carry a note.

G lines run from the three positions to their break (gutter counter slope), H lines
continue ``params.road_length_m`` beyond it (road cross slope), F lines run parallel to
the curb at ``params.gutter_fractions`` of the mean gutter depth, between the center
ramp's side edges extended (gutter slope along the curb).
"""

from __future__ import annotations

import numpy as np

from rampgis.measure.frame import RampFrame
from rampgis.measure.landing import parallel_lines
from rampgis.measure.lines import NotMeasurable, PointIndex, RefLine
from rampgis.measure.params import MeasureParams, surface_params
from rampgis.measure.profile import Extension, extend_edge
from rampgis.measure.result import Measurements
from rampgis.units import inches_to_m, m_to_inches

__all__ = [
    "UNBROKEN_GUTTER_M",
    "gutter_names",
    "find_gutter",
    "gutter_reference_lines",
    "road_reference_lines",
    "measure_gutter",
]

#: Gutter depth assumed where no slope break separates gutter and road (a 24 in pan).
UNBROKEN_GUTTER_M = inches_to_m(24.0)


def gutter_names(params: MeasureParams) -> list[str]:
    """Form names the gutter and road fill."""
    f = [f"F{i}" for i in range(1, len(params.gutter_fractions) + 1)]
    n = range(1, len(params.fractions) + 1)
    return f + [f"{k}{i}" for k in "GH" for i in n]


def find_gutter(index: PointIndex, frame: RampFrame, params: MeasureParams) -> Extension | None:
    """The gutter beyond the bottom edge P4-P3, or ``None`` without points there."""
    return extend_edge(index, frame.corner(4), frame.corner(3), frame.outward_bottom(), params,
                       min_change=params.gutter_slope_break, common=params.gutter_common,
                       unbroken_depth_m=UNBROKEN_GUTTER_M, surface="gutter")


def gutter_reference_lines(
    frame: RampFrame, gutter: Extension, params: MeasureParams
) -> dict[str, RefLine]:
    """Reference lines ``"F1"``.. (along the curb) and ``"G1"``.. (across the gutter)."""
    out = {}
    sides = ((1, 4), (2, 3))
    for i, ref in enumerate(parallel_lines(frame, gutter, params.gutter_fractions, sides),
                            start=1):
        out[f"F{i}"] = ref
    bottom = frame.edge(4, 3)
    for i, br in enumerate(gutter.breaks):
        bound = bottom if br.start_m == 0.0 else None
        out[f"G{i + 1}"] = RefLine(gutter.start_point(i), gutter.far_point(i),
                                   start_bound=bound)
    return out


def road_reference_lines(
    gutter: Extension, params: MeasureParams
) -> tuple[dict[str, RefLine], dict[str, str]]:
    """Reference lines ``"H1"``.. into the road, and reasons for those that do not fit."""
    lines, reasons = {}, {}
    for i, br in enumerate(gutter.breaks):
        name = f"H{i + 1}"
        start_m = br.next_start_m if np.isfinite(br.next_start_m) else br.d_m
        end_m = br.next_end_m if np.isfinite(br.next_end_m) else br.end_m
        room = end_m - start_m
        if room < 0.5 * params.road_length_m:
            what = ("before its next slope break" if end_m < br.end_m - params.step_m
                    else "in the data")
            reasons[name] = (f"only {m_to_inches(max(room, 0.0)):.0f} in of road surface beyond "
                             f"the gutter {what}")
            continue
        start = gutter.origin(i) + start_m * gutter.outward
        lines[name] = RefLine(start, start + min(room, params.road_length_m) * gutter.outward)
    return lines, reasons


def measure_gutter(
    index: PointIndex, frame: RampFrame, params: MeasureParams, out: Measurements
) -> Extension | None:
    """Find the gutter and measure F, G and H into *out*."""
    gutter = find_gutter(index, frame, params)
    if gutter is None:
        out.missing(gutter_names(params),
                    "too few points beyond the bottom edge P4-P3: the crop does not cover the "
                    "gutter")
        return None
    out.regions["gutter"] = gutter.quad
    try:
        refs = gutter_reference_lines(frame, gutter, params)
    except NotMeasurable as exc:
        out.missing(gutter_names(params), str(exc))
        return gutter
    caveat = None
    if gutter.truncated:
        caveat = (f"no slope break between gutter and road on every search: the gutter is "
                  f"taken as up to {m_to_inches(UNBROKEN_GUTTER_M):.0f} in deep there")
    line_params = surface_params(params)
    for name, ref in refs.items():
        if out.measure(index, ref, line_params, slope=name) is not None and caveat:
            out.notes[name] = caveat
    lines, reasons = road_reference_lines(gutter, params)
    for name, reason in reasons.items():
        out.missing([name], reason)
    for name, ref in lines.items():
        if out.measure(index, ref, line_params, slope=name) is not None and caveat:
            out.notes[name] = caveat
    return gutter
