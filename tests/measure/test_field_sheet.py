"""Agreement with an inspector's field sheet on the 5 Woodland ramps (``real``).

Each ramp is measured once, with its hand labels, the way ``rampgis measure`` does
(:func:`rampgis.measure.process.process_ramp`), and every sub-measurement is compared
with the same one on the sheet (A1 with A1). Measured with the current code on the 4
ramps that pass QC (differences d = ours - sheet, pp or in):

======  ==  =========  ======    ======  ==  =========  ======
family  n   mean |d|   max |d|   family  n   mean |d|   max |d|
======  ==  =========  ======    ======  ==  =========  ======
A       12  0.31       0.80      H       12  0.33       1.25
B       12  0.33       1.02      I       12  0.23       0.59
C       12  0.61       0.95      J       12  0.24       1.20
D        4  1.24       4.61      K       12  0.85       1.47
E        3  1.12       2.59      L       12  5.05       45.14
F        8  0.35       0.74      M        8  1.96       4.20
G       12  0.48       1.65      N        8  0.86       1.78
======  ==  =========  ======    ======  ==  =========  ======

C and K together 0.73 in, A and B together 0.32 pp. The flare lines run along the
flare's front edge (D 2.12 and E 1.83 pp when they ran to the outer corner; the worst,
4.61 pp, is r7, whose sheet reads like our D and E swapped); the lines across the curb
are numbered from the right flare (A 0.44, G 1.03, H 0.58, J 0.37 pp numbered from the
left; L's worst, r12's left side, ends where its labeled landing ends, 65 in, against
110.5 in on the sheet). ``n`` counts the pairs with both
values (the sheet leaves none blank; E on three). G and H are laid as the inspector's
levels (:mod:`rampgis.measure.gutter`); before, G was measured on 9 values (1.37 pp)
and H on 3 (3.38 pp); before the pan ended where its labels end and the level was read
over a narrow pan's lip, G 0.68 pp (r8 1.2-1.4 pp steep on a 12 in piece of its pan)
and H 0.52 pp. The bounds sit a little above; the counts may not drop.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rampgis.rules import SUBFEATURES, judge, load_rules

from .test_outline import SPARSE, real_measured_dir

#: Family -> (bound on the mean |d|, bound on the worst |d|, fewest pairs measured).
BOUNDS = {
    "A": (0.36, 0.95, 12), "B": (0.40, 1.20, 12), "C": (0.70, 1.10, 12),
    "D": (1.40, 4.90, 4), "E": (1.30, 2.90, 3), "F": (0.40, 0.85, 8),
    "G": (0.55, 1.80, 12), "H": (0.40, 1.40, 12), "I": (0.30, 0.70, 12),
    "J": (0.30, 1.35, 12), "K": (0.95, 1.70, 12), "L": (5.60, 47.0, 12),
    "M": (2.20, 4.70, 8), "N": (1.00, 2.00, 8),
}
#: Families pooled as the form reads them: widths (in), center slopes (pp).
POOLED = {"CK": 0.80, "AB": 0.37}

#: (ramp, feature) the sheet fails and the measurement passes: all within the rule
#: set's margin of the limit (the ramp goes to review on them) ...
MISSED = {
    ("woodlandADA_r8_Left_GND_16", "C"), ("woodlandADA_r8_Left_GND_16", "K"),
    ("woodlandADA_r7_Left_GND_36", "C"), ("woodlandADA_r7_Left_GND_36", "K"),
    ("woodlandADA_r7_Left_GND_36", "M"), ("woodlandADA_r7_Left_GND_36", "F"),
    ("woodlandADA_r12_Right_GND_4", "G"),  # 5.00 %, sheet 5.24 % (limit 5.2 %)
    # ... but this one, passed clear of the margin: the cross slope B (1.15 %,
    # sheet 2.18 %)
    ("woodlandADA_r7_Left_GND_36", "B"),
}
MISSED_CLEAR = {("woodlandADA_r7_Left_GND_36", "B")}
#: (ramp, feature) the measurement fails and the sheet passes.
FALSE_ALARMS = {
    ("woodlandADA_r7_Left_GND_36", "I"), ("woodlandADA_r7_Left_GND_36", "J"),
}
#: Ramp statuses of the measurement (the sheet's: review for r8, non_compliant else).
STATUS = {
    "woodlandADA_r8_Left_GND_16": "review",
    "woodlandADA_r7_Left_GND_36": "non_compliant",
    "woodlandADA_r12_Right_GND_4": "non_compliant",
    "woodlandADA_r4_Right_GND_8": "non_compliant",
    SPARSE: "qc_failed",
}


@pytest.fixture(scope="module")
def sheet():
    """Ramp name -> (RampResult, the sheet's row as a dict, the sheet's Verdict)."""
    folder = real_measured_dir()
    if folder is None:
        pytest.skip("real_measured/manual_measurements.csv not found")
    from rampgis.evaluate.compare_inputs import load_field_sheet
    from rampgis.io import read_tile
    from rampgis.measure.process import process_ramp
    from rampgis.ramp import LabeledRamp

    rules = load_rules("caltrans")
    field = load_field_sheet(folder / "manual_measurements.csv")
    out = {}
    for name in field.index:
        path = folder / name
        ramp = LabeledRamp.from_tile(read_tile(path), ramp_id=Path(name).stem)
        row = {k: float(v) for k, v in field.loc[name].items() if k in SUBFEATURES}
        out[Path(name).stem] = (process_ramp(ramp, rules), row, judge(row, rules))
    assert len(out) == 5
    return out


def differences(sheet, family: str) -> list[float]:
    """ours - sheet of every sub-measurement of *family* both have, over the ramps."""
    d = []
    for res, row, _ in sheet.values():
        if res.measurements is None:
            continue
        for key, value in res.measurements.values.items():
            if key[0] in family and value is not None and np.isfinite(row.get(key, np.nan)):
                d.append(value - row[key])
    return d


@pytest.mark.real
def test_field_ramps_status(sheet):
    """The statuses of :data:`STATUS`; only the sparse ramp fails QC."""
    got = {name: res.verdict.status for name, (res, _, _) in sheet.items()}
    assert got == STATUS
    for name, (res, _, _) in sheet.items():
        assert (res.measurements is None) == (name == SPARSE), name


@pytest.mark.real
@pytest.mark.parametrize("family", sorted(BOUNDS))
def test_agreement_per_family(sheet, family):
    mean_max, worst_max, n_min = BOUNDS[family]
    d = np.abs(differences(sheet, family))
    assert len(d) >= n_min, f"{family}: {len(d)} pairs measured, {n_min} before"
    assert d.mean() <= mean_max, f"{family}: mean |d| {d.mean():.3f}, |d| {np.round(d, 2)}"
    assert d.max() <= worst_max, f"{family}: worst |d| {d.max():.2f}, |d| {np.round(d, 2)}"


@pytest.mark.real
@pytest.mark.parametrize("families", sorted(POOLED))
def test_agreement_pooled(sheet, families):
    d = np.abs(differences(sheet, families))
    assert len(d) == 24
    assert d.mean() <= POOLED[families], f"{families}: mean |d| {d.mean():.3f}"


def _disagreements(sheet):
    """(missed, missed clear of the margin, false alarms): sets of (ramp, feature)."""
    rules = load_rules("caltrans")
    missed, clear, alarms = set(), set(), set()
    for name, (res, _, field) in sheet.items():
        if res.measurements is None:
            continue
        ours = res.verdict
        for letter in rules.features:
            mine, theirs = ours.feature_pass.get(letter), field.feature_pass.get(letter)
            if mine is True and theirs is False:
                missed.add((name, letter))
                if letter not in ours.review_features:
                    clear.add((name, letter))
            elif mine is False and theirs is True:
                alarms.add((name, letter))
    return missed, clear, alarms


@pytest.mark.real
def test_no_new_field_failure_judged_compliant(sheet):
    """A feature the sheet fails is passed only where it is passed now (:data:`MISSED`,
    of them clear of the margin only :data:`MISSED_CLEAR`); no ramp the sheet finds
    non-compliant is called compliant."""
    missed, clear, _ = _disagreements(sheet)
    assert missed <= MISSED, sorted(missed - MISSED)
    assert clear <= MISSED_CLEAR, sorted(clear - MISSED_CLEAR)
    for name, (res, _, field) in sheet.items():
        if field.status == "non_compliant":
            assert res.verdict.status != "compliant", name


@pytest.mark.real
def test_no_new_false_alarm(sheet):
    """A feature the sheet passes is failed only where it is failed now."""
    _, _, alarms = _disagreements(sheet)
    assert alarms <= FALSE_ALARMS, sorted(alarms - FALSE_ALARMS)
