"""One labeled ramp from points to its judged record: geometry, measurements, verdict.

This is what ``rampgis measure`` runs; it is the library call for one ramp crop.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from rampgis.geometry import GeometryParams, RampGeometry, analyze_ramp
from rampgis.geometry.consistency import label_consistency
from rampgis.geometry.qc import rejudge
from rampgis.measure.measurements import measure_ramp
from rampgis.measure.outline import Outline, label_outline
from rampgis.measure.params import MeasureParams
from rampgis.measure.record import build_record
from rampgis.measure.result import Measurements
from rampgis.ramp import LabeledRamp
from rampgis.rules import RuleSet, Verdict, judge, load_rules

__all__ = ["RampResult", "settle_outline", "process_ramp"]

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
    outline: Outline | None = None


def settle_outline(
    ramp: LabeledRamp, geom: RampGeometry, params: GeometryParams | None = None,
    *, outline_from_labels: bool = True,
) -> tuple[RampGeometry, Outline | None]:
    """The geometry with P1-P4 on the labeled edges and QC judged again on them.

    With *outline_from_labels* the center ramp's edges move to where its labeled points
    end (:func:`rampgis.measure.outline.label_outline`); either way the corners are
    checked against the labels (:func:`rampgis.geometry.consistency.label_consistency`:
    coverage, purity, width ratio, flares outside, plausible size) and every failure
    joins ``qc.reasons``.
    """
    gp = params or GeometryParams()
    corners = geom.corners_m
    outline = None
    if outline_from_labels and np.isfinite(corners[:4]).all():
        outline = label_outline(ramp.xyz_m, ramp.labels, corners)
        corners = outline.corners_m
    extra = label_consistency(ramp.xyz_m, ramp.labels, corners)
    qc = rejudge(geom.qc, corners, gp, extra_reasons=extra)
    return dataclasses.replace(geom, corners_m=corners, qc=qc), outline


def process_ramp(
    ramp: LabeledRamp,
    rules: RuleSet | str = "caltrans",
    *,
    params: MeasureParams = MeasureParams(),
    geometry_params: GeometryParams | None = None,
    refine_edges: bool = False,
    outline_from_labels: bool | str = True,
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
        width errors from 0.61 to 0.36 in (C) and 0.89 to 0.58 in (K), slopes unchanged;
        off by default since the outline is settled on the labels (it searches only
        4 in around the corners' edge).

        The verdict uses the measurements' standard errors (a passing value within two
        of its limit is ``review``, :func:`rampgis.rules.judge`); the widths and depths
        get theirs from the settled outline's edges.
    outline_from_labels : bool or "auto"
        Settle P1-P4 on the labeled center ramp's edges before QC and measuring
        (:func:`settle_outline`); ``False`` keeps the geometry's corners (QC still
        checks them against the labels). ``"auto"``, for labels a model predicted: the
        geometry's corners (the planes' fold lines) when they pass QC, checked against
        the labels, else the labels' edges. Human labels mark the edges an annotator
        meant, so settling on them is best (synthetic ramps, true labels: C 0.08 in MAE
        against 0.6 in from the geometry); a segmenter's labels are priors whose edges
        wander by inches (six held-out synthetic scenes: C 2.0 in settled, 0.4 in from
        the geometry), and on real crops the geometry's corners alone mostly fail QC,
        so they fall back to the labels. ``record["outline"]`` says which was used.
    """
    rs = load_rules(rules) if isinstance(rules, str) else rules
    geom = analyze_ramp(ramp, geometry_params or GeometryParams())
    if outline_from_labels == "auto":
        # a model's landing or gutter labels may stop short: slope breaks end them
        params = dataclasses.replace(params, landing_ends_from_labels=False,
                                     gutter_ends_from_labels=False)
        own, _ = settle_outline(ramp, geom, geometry_params, outline_from_labels=False)
        if own.qc.passed:
            geom, outline, used = own, None, "geometry"
        else:
            geom, outline = settle_outline(ramp, geom, geometry_params)
            used = "labels"
    elif isinstance(outline_from_labels, bool):
        geom, outline = settle_outline(ramp, geom, geometry_params,
                                       outline_from_labels=outline_from_labels)
        used = "labels" if outline_from_labels else "geometry"
    else:
        raise ValueError(f"outline_from_labels must be True, False or 'auto', got "
                         f"{outline_from_labels!r}")
    meas = None
    if geom.qc.passed:
        meas = measure_ramp(
            ramp.xyz_m, geom.corners_m, labels=ramp.labels, params=params,
            refine_edges=refine_edges,
            edge_se_m=outline.edge_se_m if outline is not None else None,
            edge_turn_se=outline.edge_turn_se if outline is not None else None)
        verdict = judge(meas.values, rs, qc_pass=True, lower_bounds=meas.lower_bounds,
                        standard_errors=meas.standard_errors)
    else:
        log.info("%s: not measured, QC failed: %s", ramp.source, "; ".join(geom.qc.reasons))
        verdict = judge({}, rs, qc_pass=False, qc_reasons=geom.qc.reasons)
    record = build_record(ramp, geom, meas, verdict)
    record["outline"] = used
    return RampResult(ramp=ramp, geometry=geom, measurements=meas, verdict=verdict,
                      record=record, outline=outline)
