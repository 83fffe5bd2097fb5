"""The built page in a real headless Chromium, offline: it loads without a JavaScript
error or a network request, draws every ramp, opens popups, filters, draws the routes."""

from __future__ import annotations

import sqlite3
import time

import pytest

pytest.importorskip("selenium", reason="selenium is not installed (pip install selenium)")

from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import Select  # noqa: E402

from rampgis.webmap import build_map  # noqa: E402
from rampgis.webmap.browser import js_errors, load_map, requested_urls  # noqa: E402

pytestmark = [pytest.mark.browser]


def _js(driver, script, *args):
    return driver.execute_script(script, *args)


def _ramp_paths(driver) -> int:
    return _js(driver, "return document.querySelectorAll('#map path.rg-ramp').length")


def test_loads_offline_without_errors_or_requests(browser, city_map, city_ramps):
    load_map(browser, city_map)
    assert js_errors(browser) == []
    urls = requested_urls(browser)
    assert all(u.startswith(("file:", "data:")) for u in urls), urls
    resources = _js(browser, "return performance.getEntriesByType('resource')"
                             ".map(function (e) { return e.name; })")
    assert all(u.startswith(("file:", "data:")) for u in resources), resources
    n = len(city_ramps)
    assert _js(browser, "return rampgisMap.count()") == n
    assert _js(browser, "return rampgisMap.total()") == n
    assert _ramp_paths(browser) == n
    assert sorted(_js(browser, "return rampgisMap.visibleIds()")) == sorted(city_ramps.ramp_id)
    # context without a base map: tile footprints, a scale bar and the legend
    assert _js(browser, "return document.querySelectorAll('path.rg-tile').length") > 0
    assert browser.find_element(By.CSS_SELECTOR, ".leaflet-control-scale").is_displayed()
    legend = browser.find_element(By.ID, "rg-status").text
    for label in ("compliant", "non-compliant", "review", "QC failed"):
        assert label in legend


def test_popup_holds_id_values_limits_and_figure(browser, city_map, city_ramps):
    load_map(browser, city_map)
    row = city_ramps[city_ramps.status == "non_compliant"].iloc[0]
    assert _js(browser, "return rampgisMap.openPopup(arguments[0])", row.ramp_id)
    time.sleep(0.3)
    text = _js(browser, "return rampgisMap.popupText()")
    assert row.ramp_id in text and "non-compliant" in text
    assert f"{row.A1:.2f} %" in text and f"±{row.A1_se:.2f}" in text
    assert "≤ 7.7 %" in text and "≥ 49.75 in" in text
    for f in row.failed_features.split(","):
        assert f"{f} fail" in text
    img = browser.find_element(By.CSS_SELECTOR, ".leaflet-popup-content img.fig")
    assert img.get_attribute("src").startswith("data:image/png;base64,")
    assert _js(browser, "return arguments[0].naturalWidth", img) > 0
    assert js_errors(browser) == []


def test_clicking_a_ramp_opens_its_popup(browser, city_map, city_ramps):
    load_map(browser, city_map)
    row = city_ramps.iloc[5]
    c = row.geometry.centroid
    import pyproj

    lon, lat = pyproj.Transformer.from_crs(city_ramps.crs, 4326, always_xy=True).transform(
        c.x, c.y)
    _js(browser, "rampgisMap.map.setView([arguments[0], arguments[1]], 21, {animate: false});"
                 "document.getElementById('panel').classList.add('collapsed');", lat, lon)
    time.sleep(0.3)
    map_el = browser.find_element(By.ID, "map")
    ActionChains(browser).move_to_element(map_el).click().perform()
    time.sleep(0.3)
    assert row.ramp_id in _js(browser, "return rampgisMap.popupText()")


def test_status_filter_hides_exactly_that_status(browser, city_map, city_ramps):
    load_map(browser, city_map)
    box = browser.find_element(By.CSS_SELECTOR, "#rg-status input[data-status=non_compliant]")
    box.click()
    keep = set(city_ramps.ramp_id[city_ramps.status != "non_compliant"])
    assert set(_js(browser, "return rampgisMap.visibleIds()")) == keep
    assert _js(browser, "return rampgisMap.count()") == len(keep) == _ramp_paths(browser)
    assert _js(browser, "return document.querySelectorAll("
                        "'path.rg-status-non_compliant').length") == 0
    box.click()
    assert _js(browser, "return rampgisMap.count()") == len(city_ramps)


def test_feature_filter(browser, city_map, city_ramps):
    load_map(browser, city_map)
    sel = Select(browser.find_element(By.ID, "rg-feature"))
    failed = city_ramps.failed_features.fillna("").str.split(",")
    for letter in ("E", "A", "G"):
        sel.select_by_value(letter)
        want = set(city_ramps.ramp_id[failed.apply(lambda f, x=letter: x in f)])
        assert want
        assert set(_js(browser, "return rampgisMap.visibleIds()")) == want
        assert _ramp_paths(browser) == len(want)
    sel.select_by_value("-")
    assert _ramp_paths(browser) == int((city_ramps.failed_features.fillna("") == "").sum())
    # both filters together: failed E and not non_compliant
    sel.select_by_value("E")
    browser.find_element(By.CSS_SELECTOR, "#rg-status input[data-status=non_compliant]").click()
    want = set(city_ramps.ramp_id[failed.apply(lambda f: "E" in f)
                                  & (city_ramps.status != "non_compliant")])
    assert set(_js(browser, "return rampgisMap.visibleIds()")) == want
    sel.select_by_value("")
    assert js_errors(browser) == []


def test_zoomed_in_outlines_and_figures(browser, city_map, city_ramps):
    load_map(browser, city_map)
    row = city_ramps.iloc[0]
    _js(browser, "rampgisMap.map.setView([arguments[0], arguments[1]], 20, {animate: false})",
        row.lat, row.lon)
    time.sleep(0.3)
    assert _js(browser, "return rampgisMap.count()") == len(city_ramps) == _ramp_paths(browser)
    assert _js(browser, "return document.querySelectorAll('img.rg-figure').length") >= 1
    assert js_errors(browser) == []


def test_visit_routes_by_day(browser, visits_map):
    load_map(browser, visits_map)
    assert js_errors(browser) == []
    assert _js(browser, "return rampgisMap.days()") == [1, 2]
    assert _js(browser, "return rampgisMap.routeCount()") == 2
    assert _js(browser, "return rampgisMap.visitCount()") == 8
    assert _js(browser, "return document.querySelectorAll('path.rg-route').length") == 2
    browser.find_element(By.CSS_SELECTOR, "#rg-days input[data-day='1']").click()
    assert _js(browser, "return rampgisMap.routeCount()") == 1
    assert _js(browser, "return rampgisMap.visitCount()") == 4
    assert "day 2: 4 ramps" in browser.find_element(By.ID, "rg-days").text


def test_hostile_text_stays_text(browser, city_gpkg, tmp_path):
    evil = "</script><script>window.pwned = 1</script><img src=x onerror=window.pwned=2>"
    con = sqlite3.connect(city_gpkg)
    for (name,) in con.execute("SELECT name FROM sqlite_master WHERE type = 'trigger' "
                               "AND tbl_name = 'ramps'").fetchall():
        con.execute(f'DROP TRIGGER "{name}"')
    rid = con.execute("SELECT ramp_id FROM ramps LIMIT 1").fetchone()[0]
    con.execute("UPDATE ramps SET qc_reasons = ? WHERE ramp_id = ?", (evil, rid))
    con.commit()
    con.close()
    out = build_map(city_gpkg, tmp_path / "evil.html", figures=False)
    load_map(browser, out)
    assert _js(browser, "return rampgisMap.openPopup(arguments[0])", rid)
    time.sleep(0.3)
    assert evil in _js(browser, "return rampgisMap.popupText()")
    assert _js(browser, "return window.pwned === undefined")
    assert _js(browser, "return rampgisMap.count()") == 60
    assert js_errors(browser) == []


def test_osm_basemap_page_still_works_offline(browser, city_gpkg_master, tmp_path):
    out = build_map(city_gpkg_master, tmp_path / "osm.html", basemap="osm", figures=False)
    load_map(browser, out)  # tiles fail to load offline: that is not a script error
    assert _js(browser, "return rampgisMap.errors") == []
    assert _js(browser, "return rampgisMap.count()") == 60
    assert _js(browser, "return document.querySelectorAll('.leaflet-tile').length") > 0


def test_empty_inventory_loads(browser, make_inventory, tmp_path):
    out = build_map(make_inventory(n_ramps=0), tmp_path / "empty.html")
    load_map(browser, out)
    assert js_errors(browser) == []
    assert _js(browser, "return rampgisMap.count()") == 0
    assert "showing 0 of 0 ramps" in browser.find_element(By.ID, "rg-summary").text
