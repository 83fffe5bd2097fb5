"""The outline P1-P4 settled on the labeled center ramp, end to end.

* :func:`rampgis.measure.outline.edge_line` / :func:`label_outline` on hand-built and
  synthetic ramps (corners within 1 in of the design from corners 10 cm off);
* :func:`rampgis.measure.process.process_ramp`: corners that ran up a flare fail QC
  with the label-consistency reasons when the outline is kept, and are re-settled on
  the labels (widths C within 1 in) when it is not; widths C1-C3 within 0.6 in of the
  design, also with every label shifted 3 in sideways;
* :func:`rampgis.measure.landing.labeled_landing_end`: the landing ends where its labels
  end inside the data, not where they run out with the data;
* the 5 Woodland ramps with an inspector's field sheet (``@pytest.mark.real``).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

import rampgis.measure.process as process
from rampgis.evaluate.splits import default_real_dir
from rampgis.geometry import GeometryParams, analyze_ramp
from rampgis.geometry.consistency import label_consistency
from rampgis.measure.frame import RampFrame
from rampgis.measure.landing import LABEL_END_MARGIN_M, find_landing, labeled_landing_end
from rampgis.measure.lines import PointIndex
from rampgis.measure.measurements import measure_ramp
from rampgis.measure.outline import Outline, edge_line, label_outline
from rampgis.measure.params import MeasureParams
from rampgis.measure.process import settle_outline
from rampgis.measure.profile import Break, Extension
from rampgis.synth.crop import sample_ramp_crop
from rampgis.synth.truth import CORNER_NAMES
from rampgis.units import inches_to_m

IN = inches_to_m(1.0)
SEEDS = (0, 1, 2)
DENSITY = 1500.0
WIDTHS = ("C1", "C2", "C3")


def truth_corners(truth) -> np.ndarray:
    return np.array([truth.corners[k] for k in CORNER_NAMES], dtype=np.float64)


def u_axis(corners: np.ndarray) -> np.ndarray:
    u = corners[2, :2] - corners[3, :2]
    return u / np.hypot(*u)


def width_errors(res, truth, names=WIDTHS) -> np.ndarray:
    assert res.measurements is not None, res.geometry.qc.reasons
    return np.array([res.measurements.values[k] - truth.values[k] for k in names])


@pytest.fixture(scope="module")
def crops():
    """Seed -> (LabeledRamp, RampTruth) of small synthetic crops."""
    return {s: sample_ramp_crop(seed=s, density_pts_m2=DENSITY) for s in SEEDS}


@pytest.fixture(scope="module")
def processed(crops):
    """Seed -> process_ramp result (outline settled on the labels, the default)."""
    return {s: process.process_ramp(ramp) for s, (ramp, _) in crops.items()}


# ---------------------------------------------------------------- edge_line


def test_edge_line_upper_and_lower_edges_of_a_tilted_band():
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 2, 12000)
    lo_edge, hi_edge = 0.1 + 0.05 * a, 1.3 + 0.05 * a  # both edges tilted by 0.05
    c = lo_edge + rng.uniform(0, 1, a.size) * (hi_edge - lo_edge)
    (c_hi, se_hi) = edge_line(a, c, (0.2, 1.8), upper=True)
    (c_lo, se_lo) = edge_line(a, c, (0.2, 1.8), upper=False)
    assert c_hi[1] == pytest.approx(0.05, abs=0.01) and c_lo[1] == pytest.approx(0.05, abs=0.01)
    assert c_hi[0] + c_hi[1] == pytest.approx(1.35, abs=0.01)   # at mid-span a = 1
    assert c_lo[0] + c_lo[1] == pytest.approx(0.15, abs=0.01)
    assert 0 < se_hi < 0.005 and 0 < se_lo < 0.005


def test_edge_line_needs_three_strips_of_twelve_points():
    rng = np.random.default_rng(2)
    a, c = rng.uniform(0, 0.3, 20), rng.uniform(0, 1, 20)
    assert edge_line(a, c, (0.0, 0.31), upper=True) is None   # 3 strips, too few points
    assert edge_line(a, c, (0.0, 0.05), upper=True) is None   # no whole strip
    a, c = rng.uniform(0, 0.31, 600), rng.uniform(0, 1, 600)
    assert edge_line(a, c, (0.0, 0.31), upper=True) is not None
    assert edge_line(a, c, (0.0, 0.29), upper=True) is None   # 2 strips only


def _edge_draws(density, draws, seed, with_other):
    """Mean error (m) of the upper edge 1.3 of uniform points at *density*, with the
    points of the neighbouring label beyond it (1.3-1.8) or without."""
    rng = np.random.default_rng(seed)
    err = []
    for _ in range(draws):
        n = rng.poisson(density * 1.8 * 1.5)
        a, c = rng.uniform(0, 1.5, n), rng.uniform(0, 1.8, n)
        inside = c <= 1.3
        other = (a[~inside], c[~inside]) if with_other else (None, None)
        coef, _ = edge_line(a[inside], c[inside], (0.15, 1.35), True, *other)
        err.append(coef[0] + coef[1] * 0.75 - 1.3)
    return float(np.mean(err))


def test_edge_line_is_unbiased_at_scan_density():
    """At 1000 pts/m2 (about 130 points per 10 cm strip of a 1.3 m ramp), averaged over
    40 draws, the edge from both labels is within 2 mm of the boundary.

    One label alone sits inside by about one point spacing: the 2 % quantile of n
    uniform points lies ``(1-2p)/(n+1)`` of the spread further in than for the
    population, and the edge ``spread/(n+1)``, i.e. ``1 / (density * STRIP_M)`` = 1 cm
    at 1000 pts/m2; the neighbour's edge sits outside by as much."""
    one_sided = _edge_draws(1000.0, 40, 3, with_other=False)
    assert one_sided == pytest.approx(-0.01, abs=0.003)
    assert abs(_edge_draws(1000.0, 40, 3, with_other=True)) < 0.002


# ---------------------------------------------------------------- label_outline


def _box_scene(seed=3, n=40000):
    rng = np.random.default_rng(seed)
    xy = rng.uniform([-0.8, -0.5], [2.0, 3.0], (n, 2))
    inside = (xy[:, 0] > 0) & (xy[:, 0] < 1.25) & (xy[:, 1] > 0) & (xy[:, 1] < 1.8)
    lab = np.where(inside, 120, np.where(xy[:, 1] > 1.8, 124, 122)).astype(np.uint8)
    return np.column_stack([xy, 0.07 * xy[:, 1]]), lab


BOX = np.array([[0.0, 1.8], [1.25, 1.8], [1.25, 0.0], [0.0, 0.0]])
ROUGH = np.array([[-0.2, 2.0, 0], [1.6, 2.0, 0], [1.6, 0.1, 0], [-0.2, 0.1, 0],
                  [np.nan] * 3, [np.nan] * 3])


def test_label_outline_on_a_hand_built_box():
    xyz, lab = _box_scene()
    out = label_outline(xyz, lab, ROUGH)
    assert isinstance(out, Outline) and out.moved and out.notes == {}
    assert set(out.edges) == {"left", "right", "bottom", "top"}
    assert np.abs(out.corners_m[:4, :2] - BOX).max() < 0.015
    # heights are those of the points there (z = 0.07 v), P5 / P6 untouched
    np.testing.assert_allclose(out.corners_m[:4, 2], 0.07 * BOX[:, 1], atol=0.01)
    assert np.isnan(out.corners_m[4:]).all()
    # the two sides share one direction
    assert out.edges["left"][1] == pytest.approx(out.edges["right"][1], abs=1e-12)


def test_label_outline_keeps_an_edge_the_labels_do_not_show():
    """Only warning-surface labels (121): the top edge comes from the center ramp
    (120) alone, so it is kept from the input corners, with a note."""
    xyz, lab = _box_scene()
    lab = np.where(lab == 120, 121, lab).astype(np.uint8)
    out = label_outline(xyz, lab, ROUGH)
    assert out.moved and set(out.edges) == {"left", "right", "bottom"}
    assert out.notes == {"top": "the labels do not show this edge: the geometry's edge is kept"}
    assert out.corners_m[0, 1] == pytest.approx(2.0, abs=1e-9)  # the rough top edge
    assert out.corners_m[2, 0] == pytest.approx(1.25, abs=0.015)


def test_label_outline_without_center_labels_keeps_the_corners():
    """No center-ramp label at all: every edge is the input corners' edge, so the
    corners come back where they were (to rounding)."""
    xyz, lab = _box_scene(n=20000)
    lab = np.where(lab == 120, 2, lab).astype(np.uint8)
    out = label_outline(xyz, lab, ROUGH)
    assert not out.moved and out.edges == {}
    assert set(out.notes) == {"left", "right", "bottom", "top"}
    np.testing.assert_allclose(out.corners_m[:4, :2], ROUGH[:4, :2], atol=1e-6)


def test_label_outline_without_a_frame_returns_the_corners():
    xyz, lab = _box_scene(n=5000)
    bad = ROUGH.copy()
    bad[1] = np.nan
    out = label_outline(xyz, lab, bad)
    assert not out.moved and "P2" in out.notes["all"]
    np.testing.assert_array_equal(np.isnan(out.corners_m), np.isnan(bad))


@pytest.mark.parametrize("seed", SEEDS)
def test_label_outline_corners_within_an_inch_from_perturbed_corners(crops, seed):
    ramp, truth = crops[seed]
    tc = truth_corners(truth)
    rng = np.random.default_rng(100 + seed)
    ang = rng.uniform(0, 2 * np.pi, 4)
    start = tc.copy()
    start[:4, :2] += 0.10 * np.column_stack([np.cos(ang), np.sin(ang)])
    out = label_outline(ramp.xyz_m, ramp.labels, start)
    assert out.moved and out.notes == {}
    err_in = np.hypot(*(out.corners_m[:4, :2] - tc[:4, :2]).T) / IN
    assert err_in.max() <= 1.0, f"P1-P4 errors {np.round(err_in, 2)} in"
    np.testing.assert_array_equal(out.corners_m[4:], start[4:])


# ---------------------------------------------------------------- process_ramp


@pytest.mark.parametrize("seed", SEEDS)
def test_process_ramp_widths_within_0p6_in(processed, crops, seed):
    _, truth = crops[seed]
    res = processed[seed]
    assert res.geometry.qc.passed, res.geometry.qc.reasons
    assert res.outline is not None and res.outline.moved
    err = width_errors(res, truth)
    assert np.abs(err).max() <= 0.6, f"C1-C3 errors {np.round(err, 2)} in"


def test_process_ramp_widths_are_not_biased(processed, crops):
    """Mean signed C error over the seeds within 0.25 in (about -0.4 in when each edge
    comes from the center labels alone, see test_edge_line_is_unbiased_at_scan_density;
    about +0.1 in with both labels' sides)."""
    err = np.concatenate([width_errors(processed[s], crops[s][1]) for s in SEEDS])
    assert abs(err.mean()) <= 0.25, f"mean C error {err.mean():+.2f} in"


@pytest.fixture(scope="module")
def broken(crops):
    """Seed 0 with the geometry's P2, P3 moved 0.8 m along u onto the right flare."""
    ramp, truth = crops[0]
    geom = analyze_ramp(ramp, GeometryParams())
    assert geom.qc.passed, geom.qc.reasons
    c = geom.corners_m.copy()
    c[[1, 2], :2] += 0.8 * u_axis(c)
    return ramp, truth, geom, dataclasses.replace(geom, corners_m=c)


def test_corners_on_the_right_flare_are_inconsistent(broken):
    ramp, truth, _, bad = broken
    reasons = label_consistency(ramp.xyz_m, ramp.labels, bad.corners_m)
    assert any(re.fullmatch(r"the corners are 1\.\d\d times as wide as the labeled center "
                            r"ramp \(0\.80-1\.20 expected\)", r) for r in reasons), reasons
    assert any(re.fullmatch(r"\d+% of the right flare's labeled points lie inside the "
                            r"corners \(<= 25% expected\)", r) for r in reasons), reasons
    assert not any("left flare" in r for r in reasons)
    assert label_consistency(ramp.xyz_m, ramp.labels, truth_corners(truth)) == []


def test_process_ramp_fails_qc_on_flare_corners_kept(broken, monkeypatch):
    ramp, _, _, bad = broken
    monkeypatch.setattr(process, "analyze_ramp", lambda r, p: bad)
    res = process.process_ramp(ramp, outline_from_labels=False)
    expected = label_consistency(ramp.xyz_m, ramp.labels, bad.corners_m)
    assert expected
    assert res.geometry.qc.passed is False
    assert res.geometry.qc.reasons == expected
    assert res.verdict.status == "qc_failed" and res.record["status"] == "qc_failed"
    assert res.measurements is None and res.outline is None
    np.testing.assert_array_equal(res.geometry.corners_m, bad.corners_m)


def test_process_ramp_resettles_flare_corners_on_the_labels(broken, monkeypatch):
    ramp, truth, _, bad = broken
    monkeypatch.setattr(process, "analyze_ramp", lambda r, p: bad)
    res = process.process_ramp(ramp, outline_from_labels=True)
    assert res.geometry.qc.passed, res.geometry.qc.reasons
    assert res.verdict.status != "qc_failed"
    assert res.outline is not None and res.outline.moved
    err = width_errors(res, truth)
    assert np.abs(err).max() <= 1.0, f"C1-C3 errors {np.round(err, 2)} in"
    corner_err = np.hypot(*(res.geometry.corners_m[:4, :2] - truth_corners(truth)[:4, :2]).T)
    assert corner_err.max() <= 1.5 * IN


def test_settle_outline_keeps_the_geometry_prior_reasons(broken):
    ramp, _, geom, _ = broken
    qc = dataclasses.replace(geom.qc, passed=False, reasons=["refinement failed"],
                             prior_reasons=["refinement failed"])
    settled, outline = settle_outline(ramp, dataclasses.replace(geom, qc=qc))
    assert outline is not None and outline.moved
    assert settled.qc.reasons == ["refinement failed"]
    np.testing.assert_array_equal(settled.corners_m, outline.corners_m)


# ---------------------------------------------------------------- labels shifted 3 in


def shifted_labels(ramp, shift_m: float):
    """The ramp with every label moved *shift_m* along +u: each point takes the label of
    the point nearest to it moved back by *shift_m*."""
    u = u_axis(truth_corners(ramp[1]))
    xy = ramp[0].xyz_m[:, :2]
    _, nn = cKDTree(xy).query(xy - shift_m * u)
    tile = dataclasses.replace(ramp[0].tile, classification=ramp[0].labels[nn])
    return dataclasses.replace(ramp[0], tile=tile, ramp_id="shifted"), u


@pytest.mark.parametrize("seed", SEEDS)
def test_widths_survive_labels_shifted_3_in(crops, processed, seed):
    ramp, truth = crops[seed]
    moved, u = shifted_labels(crops[seed], 3 * IN)
    res = process.process_ramp(moved)
    assert res.geometry.qc.passed, res.geometry.qc.reasons
    # the outline followed the labels ...
    du = (res.geometry.corners_m[:4, :2] - processed[seed].geometry.corners_m[:4, :2]) @ u
    assert du.mean() == pytest.approx(3 * IN, abs=0.5 * IN)
    # ... and the width, a difference of two edges that both moved, did not change
    err = width_errors(res, truth)
    assert np.abs(err).max() <= 0.6, f"C1-C3 errors {np.round(err, 2)} in"


# ---------------------------------------------------------------- labeled_landing_end


def landing_scene(depth_m, data_m, seed=0, density=1500.0):
    """Points beyond a top edge y = 0 from x = 0 to 1.3, labeled landing (124) up to
    *depth_m*, ground (2) up to *data_m* where the data ends; and the Extension of a
    search that found no slope break."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-0.5, -0.3]), np.array([1.8, data_m])
    n = rng.poisson(density * float(np.prod(hi - lo)))
    xy = rng.uniform(lo, hi, (n, 2))
    lab = np.where(xy[:, 1] < 0, 120,
                   np.where(xy[:, 1] <= depth_m, 124, 2)).astype(np.uint8)
    xyz = np.column_stack([xy, 0.01 * xy[:, 1]])
    br = Break(d_m=data_m, z_m=0.0, found=False, slope_before=0.01, end_m=data_m)
    ext = Extension(near=np.array([[0.0, 0.0, 0.0], [1.3, 0.0, 0.0]]),
                    outward=np.array([0.0, 1.0]), fractions=(0.1, 0.5, 0.9),
                    breaks=(br, br, br))
    return PointIndex.build(xyz), lab, ext


@pytest.mark.parametrize("seed", [0, 1])
def test_labeled_landing_end_inside_the_data(seed):
    index, lab, ext = landing_scene(depth_m=1.4, data_m=2.4, seed=seed)
    ends = np.array([labeled_landing_end(index, lab, ext, i) for i in range(3)])
    assert np.abs(ends - 1.4).max() <= 1 * IN, f"ends {np.round(ends / IN, 2)} in"


def test_labeled_landing_end_none_when_labels_run_with_the_data():
    index, lab, ext = landing_scene(depth_m=3.0, data_m=2.4)  # labeled to the end
    assert [labeled_landing_end(index, lab, ext, i) for i in range(3)] == [None] * 3


def test_labeled_landing_end_margin():
    """Labels ending 1 in before the data end: the crop's end (None); 6 in before: the
    landing's end."""
    assert LABEL_END_MARGIN_M == pytest.approx(3 * IN)
    index, lab, ext = landing_scene(depth_m=2.4 - 1 * IN, data_m=2.4)
    assert labeled_landing_end(index, lab, ext, 1) is None
    index, lab, ext = landing_scene(depth_m=2.4 - 6 * IN, data_m=2.4)
    end = labeled_landing_end(index, lab, ext, 1)
    assert end is not None and 2.4 - 9 * IN <= end <= 2.4 - 3 * IN


def test_labeled_landing_end_needs_ten_landing_points():
    index, lab, ext = landing_scene(depth_m=1.4, data_m=2.4)
    none = np.where(lab == 124, 2, lab).astype(np.uint8)
    assert labeled_landing_end(index, none, ext, 0) is None


def test_labeled_landing_end_is_not_biased():
    """Mean signed error over 3 J lines x 4 seeds within 0.3 in (a bare 99 % quantile
    of the landing points sits about 1.6 % of the depth short: 0.9 in on 55 in)."""
    err = []
    for seed in range(4):
        index, lab, ext = landing_scene(depth_m=1.4, data_m=2.4, seed=seed)
        err += [labeled_landing_end(index, lab, ext, i) - 1.4 for i in range(3)]
    assert abs(np.mean(err)) / IN <= 0.3, f"mean error {np.mean(err) / IN:+.2f} in"


def test_landing_depth_from_labels_without_a_slope_break(ramp_maker):
    """A landing that continues at its own slope past its labels (no slope break): the
    depth L is where the labels end (with the note); without labels it is not known."""
    r = ramp_maker(seed=0, beyond=0.01)
    index, frame = PointIndex.build(r.xyz), RampFrame.from_corners(r.corners)
    ext = find_landing(index, frame, MeasureParams())
    assert ext is not None and not any(b.found for b in ext.breaks)
    m = measure_ramp(r.xyz, r.corners, labels=r.labels)
    for k in ("L1", "L2", "L3"):
        assert m.values[k] == pytest.approx(r.truth[k], abs=1.5), k
        assert m.notes[k] == "ends where the labeled landing ends"
    m0 = measure_ramp(r.xyz, r.corners)
    assert [m0.values[k] for k in ("L1", "L2", "L3")] == [None] * 3
    assert m0.notes["L1"].startswith("the landing runs past the crop")


# ---------------------------------------------------------------- real ramps, field sheet


def real_measured_dir() -> Path | None:
    candidates = [default_real_dir().parent / "real_measured",
                  Path(__file__).resolve().parents[2].parent / "shared" / "data"
                  / "real_measured"]
    return next((c for c in candidates if (c / "manual_measurements.csv").is_file()), None)


#: The one measured ramp scanned too sparsely to measure.
SPARSE = "woodlandADA_r10_Left_GND_13"


@pytest.fixture(scope="module")
def field_results():
    folder = real_measured_dir()
    if folder is None:
        pytest.skip("real_measured/manual_measurements.csv not found")
    from rampgis.evaluate.compare_inputs import load_field_sheet
    from rampgis.io import read_tile
    from rampgis.ramp import LabeledRamp

    field = load_field_sheet(folder / "manual_measurements.csv")
    out = {}
    for name in field.index:
        path = folder / name
        ramp = LabeledRamp.from_tile(read_tile(path), ramp_id=path.stem)
        out[path.stem] = (process.process_ramp(ramp), field.loc[name])
    assert len(out) == 5
    return out


@pytest.mark.real
def test_field_ramps_widths_and_slopes(field_results):
    """Measured with the current code (outline from both labels' sides): per-ramp mean
    |d| of C1-C3, K1-K3 0.63-0.91 in, worst |d| of C2 0.94 in, A1-A3 mean |d| 0.44 pp;
    the bounds sit a little above (the brief's ceilings: 2.0 in, 3 in, 0.6 pp)."""
    passed = {k for k, (res, _) in field_results.items() if res.geometry.qc.passed}
    assert passed == set(field_results) - {SPARSE}
    d_a = []
    for name in sorted(passed):
        res, row = field_results[name]
        v = res.measurements.values
        d = np.array([v[k] - row[k] for k in ("C1", "C2", "C3", "K1", "K2", "K3")])
        assert np.isfinite(d).all(), name
        assert np.abs(d).mean() <= 1.2, f"{name}: C/K errors {np.round(d, 2)} in"
        assert abs(v["C2"] - row["C2"]) <= 1.5, f"{name}: C2 {v['C2']:.2f} vs {row['C2']}"
        d_a += [v[k] - row[k] for k in ("A1", "A2", "A3")]
    assert np.isfinite(d_a).all()
    assert np.abs(d_a).mean() <= 0.55, f"A errors {np.round(d_a, 2)} pp"


@pytest.mark.real
def test_sparse_field_ramp_fails_qc_on_density(field_results):
    res, _ = field_results[SPARSE]
    assert res.verdict.status == "qc_failed" and res.measurements is None
    dens = [m for m in (re.fullmatch(r"surface density (\d+) pts/m2 is below 300 pts/m2", r)
                        for r in res.geometry.qc.reasons) if m]
    assert len(dens) == 1, res.geometry.qc.reasons
    assert 180 <= int(dens[0].group(1)) <= 260


@pytest.mark.parametrize("density", [400.0, 600.0])
def test_settled_widths_are_not_biased_on_sparse_crops(density):
    """On 400-600 pts/m2 crops the neighbouring labels still refine each edge: the
    settled widths were 1-2 in too narrow when only 12 or more neighbour points in a
    strip were used (the center labels alone sit inside by part of the spacing)."""
    err, depth = [], []
    for seed in (5000, 5001, 5002, 5003):
        ramp, truth = sample_ramp_crop(seed=seed, density_pts_m2=density)
        res = process.process_ramp(ramp, geometry_params=GeometryParams(
            min_density_pts_m2=100.0))
        err.extend(width_errors(res, truth))
        depth.extend(res.measurements.values[k] - truth.values[k] for k in ("L1", "L2", "L3")
                     if res.measurements.values.get(k) is not None)
    err, depth = np.asarray(err), np.asarray(depth)
    assert abs(err.mean()) <= 0.5, f"mean C error {err.mean():+.2f} in at {density:.0f} pts/m2"
    assert np.abs(err).max() <= 1.5, np.round(err, 2)
    # the top edge, refined by the landing labels the same way: L was 1.6 in long at 300
    assert len(depth) >= 6 and abs(depth.mean()) <= 1.0, np.round(depth, 2)
