"""Center ramp: running slopes A1-A3, cross slopes B1-B3 and widths C1-C3.

The paper's construction: each edge of the center ramp is divided into ten; the points
at 1/10, 5/10 and 9/10 are joined to the corresponding points on the opposite edge.
A lines run from the bottom edge P4-P3 to the top edge P1-P2 (slope along v); B lines
from the left edge P4-P1 to the right edge P3-P2 (slope along u). A width C is the
length of its B line between the two side edges.

With ``params.along_frame`` each line passes through the midpoint of its two
fraction points but runs exactly along v (A) or u (B) of the ramp frame, between the
edges: for a rectangular ramp the same line, and for imperfect corners one that
cannot pick up the running slope in a cross slope.

Standard errors: a slope's is its line fit's (:attr:`rampgis.measure.lines.LineFit.slope_se`);
a width's comes from the two side edges it ends on (*edge_se_m*: each edge's standard
error across itself, metres), combined in quadrature. The side edges are parallel
(:mod:`rampgis.measure.outline`, :func:`rampgis.measure.edges.parallel_sides`), so the
width is the same all along them and the uncertainty of their common direction cancels
in it; only their offsets count. Corners given without standard errors (hand-picked, or
plane intersections) give widths without one: the width's uncertainty is then that of
the corners, which this module does not know.
"""

from __future__ import annotations

from collections.abc import Mapping

from rampgis.measure.frame import RampFrame, intersect
from rampgis.measure.lines import PointIndex, RefLine
from rampgis.measure.params import MeasureParams
from rampgis.measure.result import Measurements

__all__ = ["center_reference_lines", "measure_center"]


def center_reference_lines(
    frame: RampFrame, params: MeasureParams, sides: tuple[tuple, tuple] | None = None
) -> dict[str, RefLine]:
    """Reference lines ``"A1"``.. and ``"B1"``.. of the center ramp (before refinement).

    *sides*: the left and right edges as plan lines ``(point, direction)`` on which the
    B lines (and so the widths C) end; default the corners' edges P4-P1 and P3-P2.
    """
    bottom, top = frame.edge(4, 3), frame.edge(1, 2)
    left, right = sides if sides is not None else (frame.edge(4, 1), frame.edge(3, 2))
    out = {}
    for i, f in enumerate(params.fractions, start=1):
        a0, a1 = frame.edge_point(4, 3, f), frame.edge_point(1, 2, f)
        b0, b1 = frame.edge_point(4, 1, f), frame.edge_point(3, 2, f)
        if params.along_frame:
            am, bm = 0.5 * (a0 + a1), 0.5 * (b0 + b1)
            a0, a1 = intersect(am, frame.v_hat, *bottom), intersect(am, frame.v_hat, *top)
            b0, b1 = intersect(bm, frame.u_hat, *left), intersect(bm, frame.u_hat, *right)
        elif sides is not None:
            b0, b1 = intersect(b0, b1 - b0, *left), intersect(b0, b1 - b0, *right)
        out[f"A{i}"] = RefLine(a0, a1, start_bound=bottom, end_bound=top)
        out[f"B{i}"] = RefLine(b0, b1, start_bound=left, end_bound=right)
    return out


def measure_center(
    index: PointIndex, frame: RampFrame, params: MeasureParams, out: Measurements,
    sides: tuple[tuple, tuple] | None = None,
    edge_se_m: Mapping[str, float | None] | None = None,
) -> None:
    """Measure A, B and C into *out* (*sides*: see :func:`center_reference_lines`;
    *edge_se_m*: ``"left"`` / ``"right"`` side edges' standard errors in metres, see
    the module docstring)."""
    se = edge_se_m or {}
    ends = (se.get("left"), se.get("right"))
    for name, ref in center_reference_lines(frame, params, sides).items():
        if name[0] == "A":
            out.measure(index, ref, params, slope=name)
        else:
            out.measure(index, ref, params, slope=name, length="C" + name[1:],
                        end_se_m=ends)
