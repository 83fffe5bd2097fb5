"""One labeled ramp from points to its judged record: geometry, measurements, verdict.

This is what ``rampgis measure`` runs; it is the library call for one ramp crop.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from rampgis.geometry import GeometryParams, RampGeometry, analyze_ramp
from rampgis.measure.measurements import measure_ramp
from rampgis.measure.params import MeasureParams
from rampgis.measure.record import build_record
from rampgis.measure.result import Measurements
from rampgis.rules import RuleSet, Verdict, judge, load_rules
from rampgis.segment.labels import LabeledRamp

__all__ = ["RampResult", "process_ramp"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


@dataclass
class RampResult:
    """Everything known about one ramp after measuring it.

    ``measurements`` is ``None`` when quality control failed (nothing is measured on
    a ramp whose corners cannot be trusted).
    """

    ramp: LabeledRamp
    geometry: RampGeometry
    measurements: Measurements | None
    verdict: Verdict
    record: dict


def process_ramp(
    ramp: LabeledRamp,
    rules: RuleSet | str = "caltrans",
    *,
    params: MeasureParams = MeasureParams(),
    geometry_params: GeometryParams | None = None,
    refine_edges: bool = True,
) -> RampResult:
    """Analyse, measure and judge one labeled ramp.

    Parameters
    ----------
    ramp : LabeledRamp
    rules : RuleSet or str
        A rule set or its name / TOML path (:func:`rampgis.rules.load_rules`).
    params : MeasureParams
    geometry_params : GeometryParams, optional
        Passed to :func:`rampgis.geometry.analyze_ramp`.
    refine_edges : bool
        Re-find the center ramp's side edges on the points before measuring widths
        (:mod:`rampgis.measure.edges`). On by default here, where the corners come from
        :func:`~rampgis.geometry.analyze_ramp`: over 40 synthetic ramps it cut the
        width errors from 0.61 to 0.36 in (C) and 0.89 to 0.58 in (K), slopes unchanged.
    """
    rs = load_rules(rules) if isinstance(rules, str) else rules
    geom = analyze_ramp(ramp, geometry_params or GeometryParams())
    meas = None
    if geom.qc.passed:
        meas = measure_ramp(ramp.xyz_m, geom.corners_m, labels=ramp.labels, params=params,
                            refine_edges=refine_edges)
        verdict = judge(meas.values, rs, qc_pass=True, lower_bounds=meas.lower_bounds)
    else:
        log.info("%s: not measured, QC failed: %s", ramp.source, "; ".join(geom.qc.reasons))
        verdict = judge({}, rs, qc_pass=False, qc_reasons=geom.qc.reasons)
    record = build_record(ramp, geom, meas, verdict)
    return RampResult(ramp=ramp, geometry=geom, measurements=meas, verdict=verdict,
                      record=record)
