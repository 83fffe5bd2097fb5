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

The G and H lines are laid the way an inspector lays the levels (the field protocol of
the method's paper: a 2 ft level on the gutter pan perpendicular to the curb, a 2 or
4 ft one on the road beyond it), see :func:`level_spans`:

* G (gutter counter slope) starts at the flow line (the low joint where the ramp's tail
  meets the pan, ``Break.start_m``) and spans ``params.gutter_level_m`` (24 in) of the
  pan, less where the pan ends first at a slope break at least ``params.min_pan_m`` (8 in) from
  the flow line, or where the data end. A break nearer the flow line is the pan's own
  shape: on real gutters the flow line is rounded and the pan warps, and a search that
  ended the pan there measured G on 4-7 in of it (woodlandADA_r12: 4 in, too few points
  for a line; r4: 7 in reading G1 7.1 % where the inspector's level read 3.5 % and the
  24 in level reads 5.7 %). With labels, a break inside the labeled pan (125) is its
  shape too (:func:`labeled_pan_ends`: r8's pan flattens from 5 % to 4 % 12 in out and
  its labels end at 20-23 in).
* Where the pan is narrower than the level, the level laid from the flow line bridges
  the lip onto the road, and that is what the inspector reads (r4: an 18 in pan, a
  steep lip, the sheet's 6.12 % against the pan's own 4.2 %). G is then the steeper of
  the pan's line and the level's (:func:`level_reference_lines`), with a note where the
  level's is taken: the pan's own slope is what the counter-slope limit is about, so a
  flatter road under the level never makes the gutter read flatter than its pan.
* Each G line starts at its own flow line (:func:`flow_line_starts`): the lowest point
  of its profile near the edge, where the heights fall to it from the search's start
  (an outline whose bottom edge sits up the ramp at one end; with the segmenter's labels
  on woodlandADA_r4, G1 read the ramp's tail, 16.7 %, and the segmenter-label G on the
  field sheet fell from 2.29 to 0.72 pp mean |d|).
* H (road cross slope) starts where the pan ends (past the lip when a break ended it,
  else at the end of the G level) and spans ``params.road_length_m`` (48 in) or to the
  end of the data; the road's own curvature does not end it (a straight level bridges
  it), and it is measured when the data hold at least half that length.

On the five Woodland ramps with a field sheet (human labels) the levels took G from
1.37 pp mean |d| over 9 values to 1.03 over 12, and H from 3.38 pp over 3 values (9 not
measured: "only 11-18 in of road before its next slope break") to 0.58 pp over 12; the
labeled pan ends and the level over a narrow pan's lip then G from 0.68 to 0.48 pp and
H from 0.52 to 0.33 pp (12 values each, lines numbered from the right flare).

F lines run parallel to the curb at ``params.gutter_fractions`` of the mean gutter
depth, between the center ramp's side edges extended (gutter slope along the curb).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rampgis.measure.frame import RampFrame
from rampgis.measure.landing import parallel_lines, with_labeled_ends
from rampgis.measure.lines import NotMeasurable, PointIndex, RefLine, refine_line
from rampgis.measure.params import MeasureParams, surface_params
from rampgis.measure.profile import (
    START_WINDOW_M,
    Extension,
    binned_medians,
    extend_edge,
    height_profile,
)
from rampgis.measure.result import Measurements
from rampgis.ramp import Component
from rampgis.units import inches_to_m, m_to_inches, slope_to_pct

__all__ = [
    "UNBROKEN_GUTTER_M",
    "LevelSpan",
    "level_spans",
    "LEVEL_BEYOND_PAN_M",
    "level_reference_lines",
    "gutter_names",
    "find_gutter",
    "labeled_pan_ends",
    "FLOW_LINE_FALL_M",
    "flow_line_starts",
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


def labeled_pan_ends(index: PointIndex, labels: np.ndarray | None, gutter: Extension
                     ) -> Extension:
    """The gutter whose searches end where the labeled pan (125) ends, where no slope
    break was found or the break comes before that end.

    The pan's own curvature is not its end: on real gutters the pan flattens towards
    its lip (woodlandADA_r8: 5 % over the first 12 in, 4 % over the next 9 in, the
    labels ending at 20-23 in), and a break search sensitive enough for a 1 % lip
    ended that pan at 12 in, where the inspector's level spans the whole pan. A break
    beyond the labels' end is kept (labels drawn short of the lip). Where the labels
    end the road begins, unless the kept break's road starts further out.

    >>> from rampgis.measure.lines import PointIndex
    >>> from rampgis.measure.profile import Break, Extension
    >>> rng = np.random.default_rng(0)
    >>> xy = rng.uniform([-0.5, -1.5], [0.5, 0.0], (4000, 2))
    >>> lab = np.where(xy[:, 1] > -0.55, 125, 0)
    >>> index = PointIndex.build(np.column_stack([xy, np.zeros(len(xy))]))
    >>> near = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    >>> br = Break(d_m=0.3, z_m=0.0, found=True, slope_before=0.05, end_m=1.5,
    ...            start_m=0.0, next_start_m=0.31, next_end_m=1.5)
    >>> ext = Extension(near, np.array([0.0, -1.0]), (0.5,), (br,))
    >>> out = labeled_pan_ends(index, lab, ext).breaks[0]
    >>> round(out.d_m, 2), round(out.next_start_m, 2), out.found
    (0.55, 0.55, True)
    """
    return with_labeled_ends(index, labels, gutter, int(Component.GUTTER))[0]


#: Fall from a search's start to a lower point before the pan that moves its flow line.
FLOW_LINE_FALL_M = inches_to_m(0.25)
#: Bins of the profile in which the flow line (the lowest bin) is looked for.
FLOW_BIN_M = inches_to_m(1.0)


def flow_line_starts(index: PointIndex, gutter: Extension, params: MeasureParams
                     ) -> Extension:
    """Each search of the gutter starting at its own flow line: the lowest point of its
    profile (1 in median bins) within :data:`START_WINDOW_M` of its start and short of the
    pan's end, where the heights fall at least :data:`FLOW_LINE_FALL_M` to it.

    The level is laid from the flow line. One search across the whole ramp width places
    the start for all three lines, and where the bottom edge sits up the ramp at one end
    (an outline from a segmenter's labels: woodlandADA_r4, 11 in up at the right flare),
    the line there started on the ramp's tail and read G1 16.7 % falling. A pan that
    rises from its start is left as it is.
    """
    breaks = []
    for i, br in enumerate(gutter.breaks):
        prof = height_profile(index, gutter.origin(i), gutter.outward, params)
        stop = br.start_m + START_WINDOW_M
        if br.found and br.d_m - br.start_m >= params.min_pan_m:  # a pan's end, not its shape
            stop = min(stop, br.d_m - params.min_pan_m)
        sel = (prof.d >= br.start_m) & (prof.d <= stop)
        if sel.sum() < params.min_points:
            breaks.append(br)
            continue
        centres, med, counts = binned_medians(prof.d[sel], prof.z[sel], FLOW_BIN_M)
        ok = np.flatnonzero(counts >= 3)
        if len(ok) < 3:
            breaks.append(br)
            continue
        k = ok[int(np.argmin(med[ok]))]
        if k != ok[0] and med[ok[0]] - med[k] >= FLOW_LINE_FALL_M:
            br = dataclasses.replace(br, start_m=float(centres[k]))
        breaks.append(br)
    return dataclasses.replace(gutter, breaks=tuple(breaks))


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
    for i, span in enumerate(level_spans(gutter, params)):
        bound = bottom if span.g_start_m == 0.0 else None
        out[f"G{i + 1}"] = RefLine(gutter.origin(i) + span.g_start_m * gutter.outward,
                                   gutter.origin(i) + span.g_end_m * gutter.outward,
                                   start_bound=bound)
    return out


@dataclass(frozen=True)
class LevelSpan:
    """Where the levels lie on one gutter search (metres from the bottom edge, outward).

    Attributes
    ----------
    g_start_m, g_end_m : float
        The gutter counter-slope line G.
    h_start_m, h_end_m : float
        The road cross-slope line H (``h_end_m <= h_start_m`` where no road is left).
    pan_ended : bool
        Whether a slope break ended the pan (rather than the level's length or the data).
    level_end_m : float
        Where the 2 ft level laid from the flow line ends (its length, or the data's
        end): beyond ``g_end_m`` where the pan is narrower than the level.
    """

    g_start_m: float
    g_end_m: float
    h_start_m: float
    h_end_m: float
    pan_ended: bool
    level_end_m: float = float("nan")


def level_spans(gutter: Extension, params: MeasureParams) -> list[LevelSpan]:
    """The G and H levels of each gutter search (see the module notes).

    >>> from rampgis.measure.profile import Break, Extension
    >>> near = np.array([[0.0, 0.0, 0.0], [1.2, 0.0, 0.0]])
    >>> def spans(br):
    ...     ext = Extension(near, np.array([0.0, -1.0]), (0.5,), (br,))
    ...     s = level_spans(ext, MeasureParams())[0]
    ...     return [round(m_to_inches(v), 1) for v in (s.g_start_m, s.g_end_m, s.h_start_m,
    ...                                             s.h_end_m)], s.pan_ended

    A pan ending at a break 20 in out (lip 1 in), the road beyond it:

    >>> spans(Break(d_m=0.6, z_m=0.0, found=True, slope_before=0.05, end_m=3.0,
    ...             start_m=0.1, next_start_m=0.625, next_end_m=1.0))
    ([3.9, 23.6, 24.6, 72.6], True)

    A break 4 in from the flow line is the pan's own shape; the 24 in level spans it
    and the road level begins where it ends:

    >>> spans(Break(d_m=0.2, z_m=0.0, found=True, slope_before=0.1, end_m=3.0,
    ...             start_m=0.1, next_start_m=0.2, next_end_m=0.5))
    ([3.9, 27.9, 27.9, 75.9], False)

    A pan wider than the level: 24 in of it, the road from the lip:

    >>> spans(Break(d_m=0.8, z_m=0.0, found=True, slope_before=0.05, end_m=1.5,
    ...             start_m=0.1, next_start_m=0.82, next_end_m=1.5))
    ([3.9, 27.9, 32.3, 59.1], True)
    """
    out = []
    for br in gutter.breaks:
        g0 = br.start_m
        data_end = br.end_m if np.isfinite(br.end_m) else br.d_m
        pan = br.d_m - g0
        pan_ended = bool(br.found and pan >= params.min_pan_m)
        if pan_ended:  # a pan wider than the level: the level's length of it
            g1 = min(br.d_m, g0 + params.gutter_level_m, data_end)
            h0 = br.next_start_m if np.isfinite(br.next_start_m) else br.d_m
        else:
            g1 = min(g0 + params.gutter_level_m, data_end)
            h0 = g1
        h1 = min(h0 + params.road_length_m, data_end)
        level = min(g0 + params.gutter_level_m, data_end)
        out.append(LevelSpan(float(g0), float(g1), float(h0), float(h1), pan_ended,
                             float(level)))
    return out


#: The level must reach this far beyond the pan's end to be read apart from the pan.
LEVEL_BEYOND_PAN_M = inches_to_m(1.0)


def level_reference_lines(frame: RampFrame, gutter: Extension, params: MeasureParams
                          ) -> dict[str, RefLine]:
    """The 2 ft levels ``"G1"``.. laid from the flow line where they reach beyond a pan
    narrower than the level (over its lip onto the road)."""
    out = {}
    bottom = frame.edge(4, 3)
    for i, span in enumerate(level_spans(gutter, params)):
        if span.level_end_m - span.g_end_m >= LEVEL_BEYOND_PAN_M:
            o = gutter.origin(i)
            out[f"G{i + 1}"] = RefLine(o + span.g_start_m * gutter.outward,
                                       o + span.level_end_m * gutter.outward,
                                       start_bound=bottom if span.g_start_m == 0.0 else None)
    return out


def road_reference_lines(
    gutter: Extension, params: MeasureParams
) -> tuple[dict[str, RefLine], dict[str, str]]:
    """Reference lines ``"H1"``.. into the road, and reasons for those that do not fit."""
    lines, reasons = {}, {}
    for i, span in enumerate(level_spans(gutter, params)):
        name = f"H{i + 1}"
        room = span.h_end_m - span.h_start_m
        if room < 0.5 * params.road_length_m:
            reasons[name] = (f"only {m_to_inches(max(room, 0.0)):.0f} in of road surface beyond "
                             f"the gutter in the data")
            continue
        o = gutter.origin(i)
        lines[name] = RefLine(o + span.h_start_m * gutter.outward,
                              o + span.h_end_m * gutter.outward)
    return lines, reasons


def measure_gutter(
    index: PointIndex, frame: RampFrame, params: MeasureParams, out: Measurements,
    labels: np.ndarray | None = None,
) -> Extension | None:
    """Find the gutter and measure F, G and H into *out*; with *labels* the pan ends
    no nearer than its labels end (:func:`labeled_pan_ends`)."""
    gutter = find_gutter(index, frame, params)
    if gutter is None:
        out.missing(gutter_names(params),
                    "too few points beyond the bottom edge P4-P3: the crop does not cover the "
                    "gutter")
        return None
    gutter = flow_line_starts(index, labeled_pan_ends(index, labels, gutter), params)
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
    _read_levels(index, frame, gutter, line_params, params, out)
    lines, reasons = road_reference_lines(gutter, params)
    for name, reason in reasons.items():
        out.missing([name], reason)
    for name, ref in lines.items():
        if out.measure(index, ref, line_params, slope=name) is not None and caveat:
            out.notes[name] = caveat
    return gutter


def _read_levels(index: PointIndex, frame: RampFrame, gutter: Extension,
                 line_params: MeasureParams, params: MeasureParams, out: Measurements) -> None:
    """Where the 2 ft level laid from the flow line reaches beyond a narrow pan, G is the
    steeper of the pan's slope and the level's: the level is what the inspector reads
    (it bridges the lip), the pan's own slope is what the counter-slope limit is about,
    so neither may read a gutter flatter than it is."""
    for name, ref in level_reference_lines(frame, gutter, params).items():
        try:
            fit = refine_line(index, ref, line_params)
        except NotMeasurable:
            continue
        value = slope_to_pct(fit.slope)
        pan = out.values.get(name)
        if pan is not None and abs(value) <= abs(pan):
            continue
        se = None if fit.slope_se is None else slope_to_pct(fit.slope_se)
        reach = m_to_inches(ref.length_m)
        note = (f"the {reach:.0f} in level from the flow line, over the pan's lip, reads "
                f"steeper than the pan" + ("" if pan is None else f" ({abs(pan):.2f} %)"))
        out.put(name, value, fit, note, se=se)
