"""Designed (true) form values of a synthetic ramp, computed from its design.

:func:`ramp_truth` follows the CEM-5773ADE protocol of docs/design.md on the analytic
surfaces of :class:`~rampgis.synth.ramp_model.RampModel` - never on sampled points:

* corners P1 ... P6 from the design; outline P5-P4-P3-P6-P2-P1;
* A1-A3: running slope along v on the center ramp at 1/10, 5/10, 9/10 of its width
  counted from the right (P3) side (lines across the curb are numbered from the right,
  :data:`rampgis.measure.result.ACROSS_FEATURES`), from the bottom edge to the top
  edge; B1-B3: cross slope along u at 1/10, 5/10,
  9/10 of its length; C1-C3: width along the B lines;
* D1 / E1: flare slope along the curb line P4 -> P5 / P3 -> P6;
* F1-F2: gutter slope parallel to the curb, across the ramp width, at 1/3 and 2/3 of
  the gutter width from the curb line; G1-G3: gutter counter slope perpendicular to the
  curb at 1/10, 5/10, 9/10 of the ramp width, from the curb line to the gutter's
  road-side edge, or the 2 ft level from the curb line over the pan's edge onto the
  road where a pan narrower than the level reads steeper that way (G is the steeper
  of the two, as :mod:`rampgis.measure.gutter` measures it); H1-H3: road cross slope
  on the same lines continued :data:`ROAD_LINE_M` beyond the gutter;
* the landing spans the ramp width between the extended side edges, from the top edge
  to the slope break: I1-I3 cross slope along u at 1/10, 5/10, 9/10 of its depth,
  K1-K3 its width along those lines, J1-J3 slope along v at 1/10, 5/10, 9/10 of the
  ramp width, L1-L3 its depth along those lines;
* M1-M2 / N1-N2: warning-surface width along u at 1/3, 2/3 of its depth and depth along
  v at 1/3, 2/3 of its width (``None`` without one).

A slope is the least-squares line fit of the designed height (no dome relief, no joint
grooves) evaluated every few millimetres along its reference line against horizontal
distance: exact for planar designs, and the exact line fit of the noise-free surface
where the design is warped. Values are in form units: percent (unsigned) and inches.

>>> from rampgis.synth.design import sample_design
>>> import numpy as np
>>> d = sample_design(np.random.default_rng(7), noncompliant_rate=0.0)
>>> tr = ramp_truth(d)
>>> tr.compliant, round(tr.values["C2"], 6) == round(d.width_m / 0.0254, 6)
(True, True)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from rampgis.rules import RuleSet, Verdict, judge, load_rules
from rampgis.synth.design import RampDesign, to_params_json
from rampgis.synth.ramp_model import RampModel, Region
from rampgis.units import inches_to_m, m_to_inches, slope_to_pct

__all__ = [
    "CORNER_NAMES",
    "OUTLINE_ORDER",
    "ROAD_LINE_M",
    "RampTruth",
    "ramp_truth",
    "truth_record",
]

CORNER_NAMES: tuple[str, ...] = ("P1", "P2", "P3", "P4", "P5", "P6")
#: Corner order of the outline polygon.
OUTLINE_ORDER: tuple[str, ...] = ("P5", "P4", "P3", "P6", "P2", "P1")
#: Length of the H lines on the road beyond the gutter (3 ft).
ROAD_LINE_M = 0.9144
#: The inspector's level on the gutter (2 ft), laid from the curb line across the pan.
GUTTER_LEVEL_M = float(inches_to_m(24.0))
#: A level reaching this far beyond the pan's edge reads over the lip onto the road.
LEVEL_BEYOND_PAN_M = float(inches_to_m(1.0))
_FRACS3 = (0.1, 0.5, 0.9)
_FRACS2 = (1.0 / 3.0, 2.0 / 3.0)
_STEP_M = 0.002


@dataclass(frozen=True, eq=False)
class RampTruth:
    """The designed values of one ramp.

    Attributes
    ----------
    ramp_id : str
    design : RampDesign
    corners : dict[str, ndarray]
        P1 ... P6 as scene xyz (3,) metres.
    outline_xy : (6, 2) ndarray
        Outline polygon P5-P4-P3-P6-P2-P1.
    lines : dict[str, ndarray]
        Reference line of each sub-measurement, (2, 3) scene xyz end points.
    values : dict[str, float | None]
        Every sub-measurement of :data:`rampgis.rules.SUBFEATURES` in form units.
    compliant : bool
        Every feature within its exact limit.
    verdict : Verdict
        :func:`rampgis.rules.judge` of *values* (status may be ``review`` near a limit).
    """

    ramp_id: str
    design: RampDesign
    corners: dict[str, np.ndarray]
    outline_xy: np.ndarray
    lines: dict[str, np.ndarray]
    values: dict[str, float | None]
    compliant: bool
    verdict: Verdict = field(repr=False)


def _lsq_slope(x: np.ndarray, z: np.ndarray) -> float:
    """Least-squares slope of heights *z* against distances *x*."""
    xc = x - x.mean()
    return float(np.dot(xc, z - z.mean()) / np.dot(xc, xc))


def _line_slope(model: RampModel, region: Region, a_st, b_st) -> tuple[float, np.ndarray]:
    """Least-squares slope of the designed surface of *region* along a local segment."""
    a_st, b_st = np.asarray(a_st, float), np.asarray(b_st, float)
    length = float(np.hypot(*(b_st - a_st)))
    n = max(int(np.ceil(length / _STEP_M)) + 1, 3)
    w = np.linspace(0.0, 1.0, n)
    s = a_st[0] + w * (b_st[0] - a_st[0])
    t = a_st[1] + w * (b_st[1] - a_st[1])
    z = model.region_height(region, s, t)
    slope = _lsq_slope(w * length, z)
    xy = model.to_xy(s[[0, -1]], t[[0, -1]])
    ends = np.column_stack([xy, z[[0, -1]]])
    return slope, ends


def _level_slope(model: RampModel, s: float, length_m: float, gutter_m: float
                 ) -> tuple[float, np.ndarray]:
    """Least-squares slope of the designed pan and road under a level laid from the curb
    line at *s* straight out over *length_m* (past the pan's edge at *gutter_m*)."""
    n = max(int(np.ceil(length_m / _STEP_M)) + 1, 3)
    t = -np.linspace(0.0, length_m, n)
    ss = np.full(n, float(s))
    pan = t >= -gutter_m
    z = np.where(pan, model.region_height(Region.GUTTER_FRONT, ss, t),
                 model.region_height(Region.ROAD, ss, t))
    slope = _lsq_slope(-t, z)
    xy = model.to_xy(ss[[0, -1]], t[[0, -1]])
    return slope, np.column_stack([xy, z[[0, -1]]])


def _seg_ends(model: RampModel, region: Region, a_st, b_st) -> np.ndarray:
    s = np.array([a_st[0], b_st[0]], float)
    t = np.array([a_st[1], b_st[1]], float)
    return np.column_stack([model.to_xy(s, t), model.region_height(region, s, t)])


def ramp_truth(design: RampDesign, rules: RuleSet | str = "caltrans") -> RampTruth:
    """Designed corners, reference lines and form values of *design*.

    Parameters
    ----------
    design
        The ramp.
    rules
        Rule set (or its name) for the verdict; ``compliant`` uses its exact limits.
    """
    rs = load_rules(rules) if isinstance(rules, str) else rules
    m = RampModel.from_design(design)
    d, lr, ld = design, m.run_length_m, design.landing_depth_m
    w, g = d.width_m, d.gutter_width_m
    hw = w / 2
    vals: dict[str, float | None] = {}
    lines: dict[str, np.ndarray] = {}

    def slope(name: str, region: Region, a, b) -> None:
        sl, ends = _line_slope(m, region, a, b)
        vals[name] = abs(float(slope_to_pct(sl)))
        lines[name] = ends

    def length(name: str, region: Region, a, b, value_m: float) -> None:
        vals[name] = float(m_to_inches(value_m))
        lines[name] = _seg_ends(m, region, a, b)

    for k, f in enumerate(_FRACS3, start=1):
        s_k = hw - f * w
        slope(f"A{k}", Region.CENTER, (s_k, 0.0), (s_k, lr))
        slope(f"B{k}", Region.CENTER, (-hw, f * lr), (hw, f * lr))
        length(f"C{k}", Region.CENTER, (-hw, f * lr), (hw, f * lr), w)
    slope("D1", Region.FLARE_LEFT, m.corners_st["P4"], m.corners_st["P5"])
    slope("E1", Region.FLARE_RIGHT, m.corners_st["P3"], m.corners_st["P6"])
    for k, f in enumerate(_FRACS2, start=1):
        slope(f"F{k}", Region.GUTTER_FRONT, (-hw, -f * g), (hw, -f * g))
    for k, f in enumerate(_FRACS3, start=1):
        s_k = hw - f * w
        slope(f"G{k}", Region.GUTTER_FRONT, (s_k, 0.0), (s_k, -g))
        if GUTTER_LEVEL_M - g >= LEVEL_BEYOND_PAN_M:  # the 2 ft level reads over the lip
            level, ends = _level_slope(m, s_k, GUTTER_LEVEL_M, g)
            if abs(level) > vals[f"G{k}"] / 100.0:
                vals[f"G{k}"] = abs(float(slope_to_pct(level)))
                lines[f"G{k}"] = ends
        slope(f"H{k}", Region.ROAD, (s_k, -g), (s_k, -g - ROAD_LINE_M))
    land_w = min(w, d.landing_width_m)
    for k, f in enumerate(_FRACS3, start=1):
        t_k = lr + f * ld
        slope(f"I{k}", Region.LANDING, (-land_w / 2, t_k), (land_w / 2, t_k))
        s_k = hw - f * w
        slope(f"J{k}", Region.LANDING, (s_k, lr), (s_k, lr + ld))
    for k, f in enumerate(_FRACS3, start=1):
        t_k = lr + f * ld
        length(f"K{k}", Region.LANDING, (-land_w / 2, t_k), (land_w / 2, t_k), land_w)
    for k, f in enumerate(_FRACS3, start=1):
        s_k = hw - f * w
        length(f"L{k}", Region.LANDING, (s_k, lr), (s_k, lr + ld), ld)
    for k in (1, 2):
        vals[f"M{k}"] = None
        vals[f"N{k}"] = None
    if d.has_dws:
        dw, dd = d.dws_width_m, min(d.dws_depth_m, lr)
        for k, f in enumerate(_FRACS2, start=1):
            length(f"M{k}", Region.DWS, (-dw / 2, f * dd), (dw / 2, f * dd), dw)
            s_k = dw / 2 - f * dw
            length(f"N{k}", Region.DWS, (s_k, 0.0), (s_k, dd), dd)

    ordered = {k: vals[k] for k in sorted(vals, key=lambda n: (n[0], int(n[1:])))}
    verdict = judge(ordered, rs)
    compliant = not verdict.failed_features and not verdict.unmeasured_features
    corners = {n: m.corner_xyz(n) for n in CORNER_NAMES}
    outline = np.array([corners[n][:2] for n in OUTLINE_ORDER])
    return RampTruth(
        ramp_id=d.ramp_id, design=d, corners=corners, outline_xy=outline, lines=lines,
        values=ordered, compliant=bool(compliant), verdict=verdict,
    )


def truth_record(truth: RampTruth) -> dict:
    """A flat dict of *truth* for a GeoPackage row or a CSV line.

    Keys: ``ramp_id``, ``kind``, ``has_dws``, every sub-measurement (``A1`` ... ``N2``,
    ``None`` when absent), ``compliant``, ``status``, ``failed_features`` (``"A,C"``),
    ``P1_x`` ... ``P6_z`` (scene metres) and ``design_json`` (the design parameters).

    >>> from rampgis.synth.design import sample_design
    >>> rec = truth_record(ramp_truth(sample_design(np.random.default_rng(2))))
    >>> sorted(k for k in rec if k.startswith("P1_")), "design_json" in rec
    (['P1_x', 'P1_y', 'P1_z'], True)
    """
    rec: dict = {"ramp_id": truth.ramp_id, "kind": truth.design.kind,
                 "has_dws": truth.design.has_dws}
    rec.update(truth.values)
    rec["compliant"] = truth.compliant
    rec["status"] = truth.verdict.status
    rec["failed_features"] = ",".join(truth.verdict.failed_features)
    for name in CORNER_NAMES:
        for axis, val in zip("xyz", truth.corners[name], strict=True):
            rec[f"{name}_{axis}"] = float(val)
    rec["design_json"] = json.dumps(to_params_json(truth.design))
    return rec
