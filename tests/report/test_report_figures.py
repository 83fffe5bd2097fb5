"""The report's figures: drawn from the stored component raster when there is one, from
the corners when not; lines coloured by their values; the locator's neighbours."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from matplotlib.colors import to_hex

from rampgis.gis.read import read_ramps
from rampgis.report import open_inventory, read_ramp_figure, report_all, report_ramp
from rampgis.report.figures import (
    PASS_COLOURS,
    component_colours,
    locator_figure,
    scale_bar_length,
    topdown_figure,
)
from rampgis.report.fmt import format_limit, format_pass, format_se, format_value
from rampgis.rules import load_rules


@pytest.fixture(scope="module")
def inventory(small_gpkg):
    return open_inventory(small_gpkg)


def _ramp(inventory, status: str):
    ramps = inventory.ramps
    return inventory.record(ramps[ramps["status"] == status]["ramp_id"].iloc[0])


def test_topdown_is_drawn_from_the_stored_figure(inventory, small_gpkg):
    figures = pytest.importorskip("rampgis.gis.figures")
    rec = _ramp(inventory, "non_compliant")
    stored = figures.read_figure(small_gpkg, rec.ramp_id)
    assert stored is not None, "synthetic inventories store a figure per ramp"
    assert rec.figure is not None and rec.figure.png == stored.png
    fig = topdown_figure(rec)
    (ax,) = [a for a in fig.axes if a.images]
    (im,) = ax.images
    np.testing.assert_array_equal(np.asarray(im.get_array()), stored.image())
    xmin, ymin, xmax, ymax = stored.extent
    x0, y0 = rec.centre_xy
    np.testing.assert_allclose(im.get_extent(), (xmin - x0, xmax - x0, ymin - y0, ymax - y0))
    assert "points by component" in ax.get_title()
    assert component_colours() == dict(figures.COMPONENT_COLOURS)


def test_the_page_reads_figures_through_gis_figures(small_gpkg, monkeypatch, tmp_path,
                                                    pdf_pages):
    figures = pytest.importorskip("rampgis.gis.figures")
    rid = read_ramps(small_gpkg)["ramp_id"].iloc[0]
    fake = figures.render_figure(np.array([[0.0, 0.0], [3.0, 2.0]]), np.array([120, 121]),
                                 max_px=16)
    asked = []

    def read_figure(path, ramp_id):
        asked.append(ramp_id)
        return fake

    monkeypatch.setattr(figures, "read_figure", read_figure)
    rec = open_inventory(small_gpkg).record(rid)
    assert asked == [rid] and rec.figure is fake
    (im,) = [i for a in topdown_figure(rec).axes for i in a.images]
    np.testing.assert_array_equal(np.asarray(im.get_array()), fake.image())
    report_ramp(small_gpkg, rid, tmp_path / "r.pdf")
    assert "points by component (stored raster)" in pdf_pages(tmp_path / "r.pdf")[0]


def test_without_stored_points_the_figure_says_so(small_gpkg, monkeypatch, tmp_path,
                                                  pdf_pages):
    figures = pytest.importorskip("rampgis.gis.figures")
    monkeypatch.setattr(figures, "read_figure", lambda path, ramp_id: None)
    rec = open_inventory(small_gpkg).record(read_ramps(small_gpkg)["ramp_id"].iloc[0])
    assert rec.figure is None
    fig = topdown_figure(rec)
    ax = fig.axes[0]
    assert not ax.images
    assert "points not stored" in ax.get_title()
    # center ramp and both flares shaded from the corners
    assert len(ax.patches) == 3
    report_ramp(small_gpkg, rec.ramp_id, tmp_path / "r.pdf")
    (text,) = pdf_pages(tmp_path / "r.pdf")
    assert "points not stored" in text


def test_without_the_figures_module_the_report_still_works(small_gpkg, monkeypatch,
                                                           tmp_path, pdf_pages):
    monkeypatch.setitem(sys.modules, "rampgis.gis.figures", None)  # import fails
    rid = read_ramps(small_gpkg)["ramp_id"].iloc[0]
    assert read_ramp_figure(small_gpkg, rid) is None
    from rampgis.measure.plot import COMPONENT_COLOURS

    assert component_colours() == COMPONENT_COLOURS
    report_ramp(small_gpkg, rid, tmp_path / "r.pdf")
    pages = pdf_pages(tmp_path / "r.pdf")
    assert len(pages) == 1 and "points not stored" in pages[0]


def test_lines_are_coloured_by_their_value_against_the_limit(inventory):
    rec = _ramp(inventory, "non_compliant")
    rules = rec.rules
    fig = topdown_figure(rec)
    ax = fig.axes[0]
    drawn = {}
    for ln in ax.get_lines():
        xy = np.column_stack(ln.get_data())
        if len(xy) == 2:
            drawn[tuple(np.round(xy + rec.centre_xy, 2).ravel())] = to_hex(ln.get_color())
    red, green = PASS_COLOURS[False], PASS_COLOURS[True]
    n_red = 0
    for ml in rec.lines:
        rule = rules.features[ml.feature[0]]
        v = ml.value
        fails = v is not None and (abs(v) > rule.max if rule.max is not None else v < rule.min)
        colour = drawn[tuple(np.round(ml.xy, 2).ravel())]
        if fails:
            n_red += 1
            assert colour == red, ml.feature
        elif colour == red:  # a shared line (B/C, I/K, J/L) is red when either fails
            partners = [o for o in rec.lines if o is not ml and np.allclose(o.xy, ml.xy)]
            assert partners, ml.feature
        else:
            assert colour == green, ml.feature
    assert n_red > 0


def test_locator_shows_the_ramps_within_the_window(inventory, small_gpkg):
    ramps = read_ramps(small_gpkg)
    cx, cy = ramps.geometry.centroid.x.to_numpy(), ramps.geometry.centroid.y.to_numpy()
    for i, rid in enumerate(ramps["ramp_id"]):
        rec = inventory.record(rid)
        near = {r for j, r in enumerate(ramps["ramp_id"])
                if j != i and abs(cx[j] - cx[i]) <= 150 and abs(cy[j] - cy[i]) <= 150}
        assert {n.ramp_id for n in rec.neighbours} == near
    rec = inventory.record(ramps["ramp_id"].iloc[0])
    assert rec.neighbours, "the small inventory puts neighbours 120 m apart"
    fig = locator_figure(rec)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "50 m" in texts and "N" in texts
    assert f"{len(rec.neighbours)} other ramp" in fig.axes[0].get_title()


def test_report_all_of_chosen_ramps_without_combined(small_gpkg, tmp_path, pdf_pages):
    rid = read_ramps(small_gpkg)["ramp_id"].iloc[-1]
    paths = report_all(small_gpkg, tmp_path / "o", progress=False, combined=False,
                       ramp_ids=[rid])
    assert paths == [tmp_path / "o" / f"{rid}.pdf"]
    assert not (tmp_path / "o" / "all.pdf").exists()
    assert (tmp_path / "o" / "index.csv").read_text().count("\n") == 2


def test_formatting():
    cal, ada = load_rules("caltrans"), load_rules("ada2010")
    assert format_value("A1", 7.3914) == "7.39 %"
    assert format_value("K3", 49.0) == "49.00 in"
    assert format_value("N2", None) == "—"
    assert format_value("F1", -0.001) == "0.00 %"
    assert format_se(0.046) == "± 0.05" and format_se(None) == ""
    assert format_limit("A", cal) == "≤ 7.7 %" and format_limit("L", cal) == "≥ 49.75 in"
    assert format_limit("A", ada) == "≤ 8.33 %" and format_limit("H", ada) == "not regulated"
    assert [format_pass(True), format_pass(False), format_pass(None),
            format_pass(None, regulated=False)] == ["pass", "FAIL", "not judged", "n/a"]
    assert [scale_bar_length(s) for s in (300.0, 40.0, 1000.0)] == [50.0, 10.0, 250.0]
