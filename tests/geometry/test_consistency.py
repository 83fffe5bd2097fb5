"""Corners checked against the labeled center ramp (:mod:`rampgis.geometry.consistency`)
and QC judged again on new corners (:func:`rampgis.geometry.qc.rejudge`).

The scenes are hand-built: a rectangle of center ramp (120) between a left (122) and a
right (123) flare strip, a landing (124) above and a gutter (125) below, points uniform
in plan. Every threshold of :class:`ConsistencyLimits` is crossed from both sides with
corners built from the scene's true rectangle (shrunk, stretched, widened or shifted), so
the share each check measures is known in advance.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from rampgis.geometry.consistency import (
    LIMITS,
    ConsistencyLimits,
    label_consistency,
    labeled_width_m,
)
from rampgis.geometry.params import GeometryParams
from rampgis.geometry.qc import QCResult, judge, rejudge
from rampgis.units import inches_to_m

IN = inches_to_m(1.0)

COVERAGE = re.compile(r"^only (\d+)% of the labeled center ramp lies inside the corners "
                      r"\(>= 80% expected\): the corners cut into the ramp$")
PURITY = re.compile(r"^only (\d+)% of the points inside the corners are labeled center ramp "
                    r"\(>= 75% expected\)$")
RATIO = re.compile(r"^the corners are (\d\.\d\d) times as wide as the labeled center ramp "
                   r"\(0\.80-1\.20 expected\)$")
FLARE = re.compile(r"^(\d+)% of the (left|right) flare's labeled points lie inside the "
                   r"corners \(<= 25% expected\)$")


def scene(width=1.25, length=1.8, flare=1.0, landing=1.2, gutter=0.4, density=1500.0,
          seed=0):
    """Points (n, 3) and labels of the hand-built ramp; center = [0, W] x [0, L]."""
    rng = np.random.default_rng(seed)
    lo = np.array([-flare, -gutter])
    hi = np.array([width + flare, length + landing])
    n = rng.poisson(density * float(np.prod(hi - lo)))
    xy = rng.uniform(lo, hi, (n, 2))
    u, v = xy[:, 0], xy[:, 1]
    lab = np.full(n, 2, dtype=np.uint8)
    ramp = (v >= 0) & (v <= length)
    lab[ramp & (u < 0)] = 122
    lab[ramp & (u > width)] = 123
    lab[ramp & (u >= 0) & (u <= width)] = 120
    lab[(v > length) & (u >= 0) & (u <= width)] = 124
    lab[(v < 0) & (u >= 0) & (u <= width)] = 125
    xyz = np.column_stack([xy, 0.07 * np.clip(v, 0, length)])
    return xyz, lab


def rect(u0, u1, v0, v1) -> np.ndarray:
    """Corners (6, 3) P1 top-left, P2 top-right, P3 bottom-right, P4 bottom-left."""
    c = np.full((6, 3), np.nan)
    c[:4] = [[u0, v1, 0.0], [u1, v1, 0.0], [u1, v0, 0.0], [u0, v0, 0.0]]
    return c


W, L = 1.25, 1.8


@pytest.fixture(scope="module")
def base():
    return scene()


@pytest.fixture(scope="module")
def narrow_flares():
    return scene(flare=0.6, seed=1)


def _match(pattern, reasons):
    return [m for m in (pattern.match(r) for r in reasons) if m]


# ---------------------------------------------------------------- the true corners


def test_true_corners_give_no_reason(base):
    xyz, lab = base
    assert label_consistency(xyz, lab, rect(0, W, 0, L)) == []


def test_missing_corner_is_left_to_the_geometry_checks(base):
    xyz, lab = base
    c = rect(0, W, 0, L)
    c[1] = np.nan
    assert label_consistency(xyz, lab, c) == []


def test_corners_running_up_the_right_flare(base):
    """P2, P3 moved 0.8 m along u onto the right flare: the width ratio and the right
    flare are named (purity too: 0.8 m of flare beside 1.25 m of ramp)."""
    xyz, lab = base
    wide = rect(0, W + 0.8, 0, L)
    reasons = label_consistency(xyz, lab, wide)
    (ratio,) = _match(RATIO, reasons)
    assert float(ratio.group(1)) == pytest.approx((W + 0.8) / W, abs=0.02)
    (fl,) = _match(FLARE, reasons)
    assert fl.group(2) == "right" and int(fl.group(1)) == pytest.approx(80, abs=2)
    (pur,) = _match(PURITY, reasons)
    assert int(pur.group(1)) == pytest.approx(100 * W / (W + 0.8), abs=2)
    assert len(reasons) == 3, reasons
    assert not _match(COVERAGE, reasons)


# ---------------------------------------------------------------- coverage


@pytest.mark.parametrize(("share", "fails"), [(0.70, True), (0.90, False)])
def test_coverage_threshold(base, share, fails):
    """The corners shrunk along v to *share* of the labeled length (width kept)."""
    xyz, lab = base
    cut = (1 - share) * L / 2
    reasons = label_consistency(xyz, lab, rect(0, W, cut, L - cut))
    if fails:
        (m,) = _match(COVERAGE, reasons)
        assert int(m.group(1)) == pytest.approx(100 * share, abs=2)
        assert reasons == [m.string]
    else:
        assert reasons == []


def test_coverage_limit_comes_from_the_limits_argument(base):
    class Strict(ConsistencyLimits):
        min_coverage = 0.95

    xyz, lab = base
    cut = 0.05 * L
    corners = rect(0, W, cut, L - cut)  # 90 % covered
    assert label_consistency(xyz, lab, corners) == []
    reasons = label_consistency(xyz, lab, corners, Strict())
    assert len(reasons) == 1
    m = re.match(r"only (\d+)% of the labeled center ramp lies inside the corners "
                 r"\(>= 95% expected\)", reasons[0])
    assert m and int(m.group(1)) == pytest.approx(90, abs=2)


# ---------------------------------------------------------------- purity


@pytest.mark.parametrize(("purity", "fails"), [(0.70, True), (0.80, False)])
def test_purity_threshold(base, purity, fails):
    """The corners stretched up into the landing until *purity* of their points is
    center ramp (width and coverage unchanged)."""
    xyz, lab = base
    reasons = label_consistency(xyz, lab, rect(0, W, 0, L / purity))
    if fails:
        (m,) = _match(PURITY, reasons)
        assert int(m.group(1)) == pytest.approx(100 * purity, abs=2)
        assert reasons == [m.string]
    else:
        assert reasons == []


def test_purity_counts_unlabeled_ground(base):
    """Points of other codes (2) inside the corners lower the purity too."""
    xyz, lab = base
    lab = lab.copy()
    lab[lab == 124] = 2
    reasons = label_consistency(xyz, lab, rect(0, W, 0, L / 0.7))
    assert len(_match(PURITY, reasons)) == 1


# ---------------------------------------------------------------- width ratio


@pytest.mark.parametrize(("ratio", "fails"),
                         [(0.75, True), (0.85, False), (1.15, False), (1.30, True)])
def test_width_ratio_threshold(base, ratio, fails):
    """Corners widened / narrowed symmetrically about the ramp's middle."""
    xyz, lab = base
    pad = (ratio - 1) * W / 2
    reasons = label_consistency(xyz, lab, rect(-pad, W + pad, 0, L))
    got = _match(RATIO, reasons)
    if fails:
        assert len(got) == 1, reasons
        assert float(got[0].group(1)) == pytest.approx(ratio, abs=0.015)
    else:
        assert got == [], reasons
    if ratio > 1:  # only the ratio fails: flare shares (<= 19 %) and purity (>= 77 %) pass
        assert reasons == [r.string for r in got]
    if ratio == 0.75:  # narrowing also cuts into the ramp
        assert len(_match(COVERAGE, reasons)) == 1


def test_labeled_width_is_the_edge_of_the_uniform_spread():
    rng = np.random.default_rng(5)
    xy = rng.uniform([0, 0], [1.3, 2.0], (20000, 2))
    assert labeled_width_m(xy, np.array([1.0, 0.0])) == pytest.approx(1.3, abs=0.005)
    assert labeled_width_m(xy, np.array([0.0, 1.0])) == pytest.approx(2.0, abs=0.008)
    assert np.isnan(labeled_width_m(xy[:19], np.array([1.0, 0.0])))


# ---------------------------------------------------------------- flares outside


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize(("share", "fails"), [(0.20, False), (0.30, True)])
def test_flare_share_threshold(narrow_flares, side, share, fails):
    """One side moved *share* of the 0.6 m flare onto it (width ratio <= 1.15 passes)."""
    xyz, lab = narrow_flares
    grow = share * 0.6
    corners = rect(-grow, W, 0, L) if side == "left" else rect(0, W + grow, 0, L)
    reasons = label_consistency(xyz, lab, corners)
    if fails:
        (m,) = _match(FLARE, reasons)
        assert m.group(2) == side
        assert int(m.group(1)) == pytest.approx(100 * share, abs=4)
        assert reasons == [m.string]
    else:
        assert reasons == []


# ---------------------------------------------------------------- plausible size


@pytest.mark.parametrize(("width_in", "fails"),
                         [(30.0, True), (35.0, True), (37.0, False), (48.0, False),
                          (119.0, False), (121.0, True), (130.0, True)])
def test_plausible_width(width_in, fails):
    """A scene whose labeled center is *width_in* wide, outlined exactly: only the size
    check can fail."""
    w = width_in * IN
    xyz, lab = scene(width=w, density=800.0, seed=int(width_in))
    reasons = label_consistency(xyz, lab, rect(0, w, 0, L))
    if fails:
        assert reasons == [f"the corners' width {width_in:.1f} in is outside the plausible "
                           "36-120 in"]
    else:
        assert reasons == []


@pytest.mark.parametrize(("length_in", "fails"),
                         [(10.0, True), (13.0, False), (24.0, False), (239.0, False),
                          (250.0, True)])
def test_plausible_length(length_in, fails):
    ell = length_in * IN
    xyz, lab = scene(length=ell, landing=0.5, density=800.0, seed=int(length_in))
    reasons = label_consistency(xyz, lab, rect(0, W, 0, ell))
    if fails:
        assert reasons == [f"the corners' length {length_in:.1f} in is outside the "
                           "plausible 12-240 in"]
    else:
        assert reasons == []


def test_size_is_checked_without_center_labels():
    """Fewer than 20 center points: the label checks are skipped, the size is not."""
    xyz, lab = scene(density=300.0)
    lab = np.where(np.isin(lab, (120, 121)), 2, lab)
    assert label_consistency(xyz, lab, rect(0, W, 0, L)) == []
    assert label_consistency(xyz, lab, rect(0, 4.0, 0, L)) == [
        "the corners' width 157.5 in is outside the plausible 36-120 in"]


def test_default_limits_are_the_documented_ones():
    assert LIMITS.min_coverage == 0.80 and LIMITS.min_purity == 0.75
    assert LIMITS.width_ratio == (0.80, 1.20) and LIMITS.max_flare_inside == 0.25
    assert LIMITS.width_in == (36.0, 120.0) and LIMITS.length_in == (12.0, 240.0)


# ---------------------------------------------------------------- judge / rejudge

SQUARE = rect(0, W, 0, L)
SKEWED = SQUARE.copy()
SKEWED[1, :2] += 0.5  # P2 out and up: the sides and the top/bottom edges diverge
SIDES = "side edges P4-P1 and P3-P2 differ by "
ENDS = "top and bottom edges differ by "


def test_judge_keeps_the_earlier_reasons_as_prior():
    qc = judge(SQUARE[:4], 1000.0, reasons=["x"])
    assert isinstance(qc, QCResult)
    assert qc.prior_reasons == ["x"]
    assert qc.reasons == ["x"] and not qc.passed
    ok = judge(SQUARE[:4], 1000.0)
    assert ok.passed and ok.reasons == [] and ok.prior_reasons == []


def test_rejudge_keeps_prior_and_adds_extra_reasons():
    qc = judge(SQUARE[:4], 1000.0, reasons=["x"])
    again = rejudge(qc, SQUARE[:4], extra_reasons=["y", "z"])
    assert again.reasons == ["x", "y", "z"]
    assert not again.passed
    assert again.density_pts_m2 == 1000.0
    assert rejudge(judge(SQUARE[:4], 1000.0), SQUARE[:4]).passed


def test_rejudge_runs_the_corner_checks_on_the_new_corners():
    bad = judge(SKEWED[:4], 1000.0, reasons=["x"])
    assert bad.reasons[0] == "x" and len(bad.reasons) == 3
    assert bad.reasons[1].startswith(ENDS) and bad.reasons[2].startswith(SIDES)
    good = rejudge(bad, SQUARE[:4])
    assert good.reasons == ["x"]
    np.testing.assert_allclose(good.corner_angles_deg, 90.0)
    assert good.side_parallelism_deg == pytest.approx(0.0, abs=1e-9)
    worse = rejudge(judge(SQUARE[:4], 1000.0), SKEWED[:4], extra_reasons=["y"])
    assert worse.reasons[0] == "y" and len(worse.reasons) == 3
    assert worse.reasons[1].startswith(ENDS) and worse.reasons[2].startswith(SIDES)


def test_rejudge_keeps_the_density_verdict():
    qc = judge(SQUARE[:4], 216.0, GeometryParams())
    again = rejudge(qc, SQUARE[:4])
    assert again.reasons == ["surface density 216 pts/m2 is below 300 pts/m2"]
    assert again.density_pts_m2 == 216.0


def test_rejudge_twice_does_not_stack_the_extra_reasons():
    """The extra reasons are corner checks (label consistency of *those* corners): a
    second rejudge on other corners must not carry them as if they came before the
    corner checks (QCResult.prior_reasons: "refinement, fits")."""
    qc = judge(SQUARE[:4], 1000.0, reasons=["x"])
    once = rejudge(qc, SQUARE[:4], extra_reasons=["y"])
    assert once.prior_reasons == ["x"]
    assert rejudge(once, SQUARE[:4], extra_reasons=["y"]).reasons == ["x", "y"]
    assert rejudge(once, SQUARE[:4]).reasons == ["x"]
