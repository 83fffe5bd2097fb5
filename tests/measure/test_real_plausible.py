"""The real labeled crops end to end (geometry, measurement, verdict): QC outcome per
crop, QC reasons that match the data, plausible values where measured.

Runs :func:`rampgis.measure.process.process_ramp` on the crops up to
:data:`MAX_BYTES` (14 of the 21, to stay fast):

* which crops pass QC, and with which reasons the others fail, is pinned per crop in
  :data:`QC` (numbers masked), so a change in either direction shows;
* the surface density is recomputed here from the labels (center-ramp points over
  the plan area of their convex hull, 0-8 % below the geometry's coreset density):
  well below the threshold a crop fails with the density reason, well above it it
  does not;
* every value of a crop that passes QC is inside a physical range, or ``None`` with a
  reason and only where it is ``None`` now (:data:`UNMEASURED`); the widths C, K and
  M agree with each other.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from rampgis.geometry import GeometryParams
from rampgis.io import read_tile
from rampgis.measure.process import process_ramp
from rampgis.ramp import LabeledRamp
from rampgis.rules import SUBFEATURES

#: Crops larger than this (bytes) are skipped to keep the test fast.
MAX_BYTES = 2_100_000

_DENSITY = "surface density # pts/m2 is below # pts/m2"
#: QC reasons per crop, numbers masked (``()``: QC passes).
QC: dict[str, tuple[str, ...]] = {
    "ALA61_run1_Left_gnd_0": (),  # 342 pts/m2: kept since the floor is 300
    "ChicoADA144_r3_Left_GND_2": (_DENSITY,),
    # the paper's corners on a sparse crop (434 pts/m2): with 100 isolation trees they
    # also cut into the ramp and broke its parallelism; with 32 only the top edge's
    # search fails
    "GLE32_Run1a_Left_gnd_2_0": (
        "top edge: too few points beyond the center ramp (the paper's corners are used)",
    ),
    "NAP121_7_Left_gnd_0": (_DENSITY,),
    "SF1_19_run3_1_Left_gnd_3_2": (),
    "SF1_19_run3_1_Left_gnd_3_6": (),
    "SF1_19_run3_1_Right_gnd_2_1": (),  # 317 pts/m2
    "SF1_19_run3_1_Right_gnd_3_5": (),
    "wdlndADA070324_r3_Right_GND_sp_4_4": (),
    "wdlndADA070324_r6_Left_GND_sp_2_10": (),  # 361 pts/m2
    "wdlndADA070324_r9_Right_GND_6": (),
    "woodlandADA_r12_Left_GND_22": (),
    "woodlandADA_r4_Right_GND_60": (),
    "woodlandADA_r6_Left_GND_26": (),
}
#: Values not measured now on crops that pass QC (the gutter of r4_60 is too narrow).
UNMEASURED = {"woodlandADA_r4_Right_GND_60": {"G1", "G2", "G3"}}

#: Physical ranges (percent or inches) by family.
SLOPE_MAX = 15.0
RANGES = {"C": (36.0, 120.0), "K": (36.0, 120.0), "M": (24.0, 120.0), "L": (20.0, 250.0),
          "N": (12.0, 60.0)} | {f: (0.0, SLOPE_MAX) for f in "ABDEFGHIJ"}
#: Density (pts/m2) recomputed here below this fraction of the threshold: the crop
#: fails with the density reason; above its inverse: it does not.
DENSITY_MARGIN = 0.9
#: Range of the geometry's density over the one recomputed here.
DENSITY_RATIO = (0.95, 1.15)


def mask_numbers(reason: str) -> str:
    """*reason* with every number not part of a name (P4, m2) replaced by ``#``."""
    return re.sub(r"(?<![A-Za-z\d.])\d+(\.\d+)?", "#", reason)


def label_density(ramp: LabeledRamp) -> float:
    """Center-ramp points (120, 121) over the plan area of their convex hull (pts/m2)."""
    xy = ramp.xyz_m[np.isin(ramp.labels, (120, 121)), :2]
    return len(xy) / ConvexHull(xy).volume


@pytest.fixture(scope="module")
def results(real_crops):
    """Crop name -> (RampResult, density recomputed from the labels)."""
    out = {}
    for path in real_crops:
        if path.stat().st_size > MAX_BYTES:
            continue
        ramp = LabeledRamp.from_tile(read_tile(path), ramp_id=path.stem)
        out[path.stem] = (process_ramp(ramp), label_density(ramp))
    return out


@pytest.fixture(scope="module")
def passing(results):
    """Name -> RampResult of the crops that pass QC."""
    return {n: res for n, (res, _) in results.items() if res.geometry.qc.passed}


@pytest.mark.real
def test_qc_outcome_per_crop(results):
    """The crops of :data:`QC` (11 of 14 pass), each with its reasons."""
    got = {n: tuple(mask_numbers(r) for r in res.geometry.qc.reasons)
           for n, (res, _) in results.items()}
    diff = {n: got.get(n) for n in set(got) | set(QC) if got.get(n) != QC.get(n)}
    assert diff == {}, f"{sum(not r for r in got.values())} crops pass QC; changed: {diff}"
    for name, (res, _) in results.items():
        assert (res.verdict.status == "qc_failed") == bool(QC[name]), name
        assert (res.measurements is None) == bool(QC[name]), name


@pytest.mark.real
def test_density_reason_matches_the_data(results):
    """Recomputed densities: 135-417 pts/m2 on the 7 sparsest crops (reported 145-434;
    with the threshold at 300 those below 270 must fail on density, those above 333
    must not), 499-1073 on the others; reported / recomputed 1.00-1.08."""
    threshold = GeometryParams().min_density_pts_m2
    bad = []
    for name, (res, dens) in results.items():
        reported = res.geometry.qc.density_pts_m2
        said = [r for r in res.geometry.qc.reasons if mask_numbers(r) == _DENSITY]
        lo, hi = DENSITY_RATIO
        if not lo <= reported / dens <= hi:
            bad.append(f"{name}: QC density {reported:.0f}, from the labels {dens:.0f}")
        if dens < DENSITY_MARGIN * threshold:
            if said != [f"surface density {reported:.0f} pts/m2 is below {threshold:.0f} pts/m2"]:
                bad.append(f"{name}: {dens:.0f} pts/m2 but reasons {res.geometry.qc.reasons}")
        elif dens > threshold / DENSITY_MARGIN and said:
            bad.append(f"{name}: {dens:.0f} pts/m2 but {said}")
    assert bad == []


@pytest.mark.real
def test_measured_values_are_plausible(passing):
    """Every value of a crop that passes QC lies in :data:`RANGES`, or is ``None`` with
    a reason where it is ``None`` now."""
    assert len(passing) == 11
    bad = []
    for name, res in passing.items():
        m = res.measurements
        assert set(m.values) == set(SUBFEATURES), name
        missing = {k for k, v in m.values.items() if v is None}
        if missing - UNMEASURED.get(name, set()):
            bad.append(f"{name}: {sorted(missing)} not measured")
        for key, value in m.values.items():
            if value is None:
                if not m.notes.get(key):
                    bad.append(f"{name} {key}: None without a reason")
                continue
            lo, hi = RANGES[key[0]]
            if not lo <= value <= hi:
                bad.append(f"{name} {key} = {value:.2f} outside [{lo}, {hi}]")
    assert bad == []


@pytest.mark.real
def test_widths_agree(passing):
    """C1-C3 within 0.5 in of each other, K_i within 0.5 in of C_i, the warning surface
    M at most 2 in wider than the ramp (now: C spread <= 0.07 in, |K - C| <= 0.08 in,
    M - max C <= 1.23 in)."""
    bad = []
    for name, res in passing.items():
        v = res.measurements.values
        c = np.array([v[f"C{i}"] for i in (1, 2, 3)])
        k = np.array([v[f"K{i}"] for i in (1, 2, 3)])
        if np.ptp(c) > 0.5:
            bad.append(f"{name}: C {np.round(c, 2)}")
        if np.abs(k - c).max() > 0.5:
            bad.append(f"{name}: K {np.round(k, 2)} vs C {np.round(c, 2)}")
        for key in ("M1", "M2"):
            if v[key] is not None and v[key] > c.max() + 2.0:
                bad.append(f"{name}: {key} {v[key]:.2f} vs C {np.round(c, 2)}")
    assert bad == []
