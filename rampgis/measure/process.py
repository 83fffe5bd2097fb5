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
from rampgis.measure.outline import Outline, label_outline, side_offsets_m, side_turns
from rampgis.measure.params import MeasureParams
from rampgis.measure.record import build_record
from rampgis.measure.result import Measurements
from rampgis.ramp import LabeledRamp
from rampgis.rules import RuleSet, Verdict, judge, load_rules

__all__ = ["MODEL_OUTLINE_MAX_ANGLE_DEV_DEG", "RampResult", "disagreement_se_m", "process_ramp",
           "settle_outline"]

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


#: Largest deviation of a corner from square of an outline drawn from predicted labels.
#: A ramp is a rectangle: the 22 real crops that pass QC on their hand labels have
#: corners within 8.9 deg of square, 105 truth-labeled synthetic ones within 9.7 deg, so
#: a predicted outline further off is the model's misshape (on a world test tile two
#: such outlines, 11 and 22 deg off, read widths 11 and 16 in too wide and passed the
#: 45 deg limit).
MODEL_OUTLINE_MAX_ANGLE_DEV_DEG = 10.0


def _labels_outline(ramp: LabeledRamp, geom: RampGeometry, gp: GeometryParams
                    ) -> tuple[RampGeometry, Outline | None]:
    """:func:`settle_outline` on predicted labels, corners held to
    :data:`MODEL_OUTLINE_MAX_ANGLE_DEV_DEG`."""
    tight = dataclasses.replace(gp, max_corner_angle_dev_deg=min(
        gp.max_corner_angle_dev_deg, MODEL_OUTLINE_MAX_ANGLE_DEV_DEG))
    return settle_outline(ramp, geom, tight)


def _auto_outline(ramp: LabeledRamp, geom: RampGeometry, gp: GeometryParams
                  ) -> tuple[RampGeometry, Outline | None, str]:
    """The outline for predicted labels: ``(geometry, outline, "geometry" | "labels")``.

    The planes' corners when they pass QC against the labels, else the labels' edges.
    With the planes' corners, the labels' own outline, when it passes QC too, is a
    second estimate of each side: the widths' standard errors come from how far apart
    the two put it (:func:`disagreement_se_m`), and the sides' direction one from how
    far the two sides' directions differ (the running slopes' lines turn with the
    sides). On 7 real crops whose planes pass QC on the segmenter's labels the planes'
    C1 was -0.3 to +7.0 in off the hand-labeled width, where on synthetic ramps they
    are right; a width the two outlines disagree on is uncertain, and one near a limit
    goes to review instead of passing on the planes' word.
    """
    own, _ = settle_outline(ramp, geom, gp, outline_from_labels=False)
    if not own.qc.passed:
        lab, outline = _labels_outline(ramp, geom, gp)
        return lab, outline, "labels"
    lab, lab_outline = _labels_outline(ramp, geom, gp)
    outline = None
    if lab.qc.passed and lab_outline is not None:
        se = disagreement_se_m(own.corners_m, lab.corners_m, lab_outline)
        if se:
            # the sides' directions too: the running slopes' lines turn with them
            # (:func:`rampgis.measure.measurements.measure_ramp` widens A's errors)
            turn = {k: float(v / np.sqrt(2.0)) for k, v in
                    side_turns(own.corners_m, lab.corners_m).items()
                    if k in se and np.isfinite(v)}
            outline = Outline(corners_m=own.corners_m, moved=False, edge_se_m=se,
                              edge_turn_se=turn,
                              notes={k: "standard error from the labels' outline"
                                     for k in se})
    return own, outline, "geometry"


def disagreement_se_m(corners_m: np.ndarray, other_m: np.ndarray,
                      other: Outline | None = None) -> dict[str, float]:
    """Standard errors (metres) of the side edges of *corners_m* from a second outline.

    Two estimates of one edge that lie ``d`` apart: each is taken to err by
    ``d / sqrt(2)`` (the spread of either of two independent estimates whose difference
    is ``d``). Only the sides the second outline took from its labels count (all, when
    *other* is not given).

    >>> a = np.array([[0, 1.5, 0], [1.2, 1.5, 0], [1.2, 0, 0], [0, 0, 0.0]])
    >>> b = a.copy(); b[[1, 2], 0] += 0.05
    >>> {k: round(v, 4) for k, v in disagreement_se_m(a, b).items()}
    {'left': 0.0, 'right': 0.0354}
    """
    off = side_offsets_m(corners_m, other_m)
    shown = set(off) if other is None else set(other.edges)
    return {k: float(v / np.sqrt(2.0)) for k, v in off.items()
            if k in shown and np.isfinite(v)}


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
        geom, outline, used = _auto_outline(ramp, geom, geometry_params or GeometryParams())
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
