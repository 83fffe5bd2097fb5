"""``rampgis map``: page size, build time and load time in headless Chromium, by size.

For each size (default 100 and 5 000 ramps) a synthetic inventory
(:func:`rampgis.synth.inventory.synthetic_inventory`, a street grid near Davis, CA,
EPSG:32610, 120 m blocks, the area just large enough for the ramps; the template ramps
are measured once) is mapped twice, with and without the top-down figures
(``--no-figures``), by :func:`rampgis.webmap.build_map`. Each page is opened offline in
headless Chromium (:mod:`rampgis.webmap.browser`) ``--repeat`` times and the time from
navigation start to ``window.rampgisMap.ready`` is taken (median), with the time of the
first popup (opening it parses the figures on first use) and of a status-filter toggle.

Usage::

    python bench/bench_map.py [--sizes 100 5000] [--repeat 3] [--workdir DIR]
                              [--screenshot docs/webmap.png]

``--workdir`` keeps the inventories (reused on the next run; the 5 000-ramp one takes
several minutes to write, every figure is rendered from the template's points).
``--screenshot`` writes a 1280 x 800 picture of the first size's map with a popup open.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

BLOCK_M = 120.0


def extent_for(n: int) -> float:
    """Side (m) of a grid whose intersection corners hold *n* ramps (4 a crossing)."""
    k = max(2, math.ceil(math.sqrt(n / 4.0)))
    return BLOCK_M * (k + 1)


def make_inventories(sizes, workdir: Path) -> dict[int, Path]:

    from rampgis.synth.inventory import (
        synthetic_inventory,
        template_results,
    )

    paths, templates = {}, None
    for n in sizes:
        p = workdir / f"inventory_{n}.gpkg"
        if not p.is_file():
            if templates is None:
                templates = template_results("EPSG:32610")
            t = time.perf_counter()
            tmp = p.with_suffix(".part.gpkg")
            synthetic_inventory(tmp, n_ramps=n, seed=0, block_m=BLOCK_M,
                                extent_m=extent_for(n), templates=templates)
            tmp.rename(p)
            print(f"inventory of {n} ramps: {time.perf_counter() - t:.0f} s -> {p}", flush=True)
        paths[n] = p
    return paths


def measure(driver, page: Path, repeat: int, first_id: str) -> dict[str, float]:
    from rampgis.webmap.browser import js_errors, load_map

    loads, popups, filters = [], [], []
    for _ in range(repeat):
        loads.append(load_map(driver, page, timeout_s=300))
        t = driver.execute_script(
            "var t = performance.now(); rampgisMap.openPopup(arguments[0]);"
            "return performance.now() - t;", first_id)
        popups.append(float(t))
        t = driver.execute_script(
            "var t = performance.now(); rampgisMap.setStatus('non_compliant', false);"
            "rampgisMap.setStatus('non_compliant', true); return performance.now() - t;")
        filters.append(float(t))
        errs = js_errors(driver)
        if errs:
            raise RuntimeError(f"{page}: JavaScript errors: {errs}")
    return {"load_ms": statistics.median(loads), "popup_ms": statistics.median(popups),
            "filter_ms": statistics.median(filters)}


def screenshot(driver, page: Path, out: Path, ramp_id: str) -> None:
    from rampgis.webmap.browser import load_map

    load_map(driver, page)
    driver.execute_script("rampgisMap.openPopup(arguments[0]);", ramp_id)
    time.sleep(0.8)
    out.parent.mkdir(parents=True, exist_ok=True)
    driver.save_screenshot(str(out))
    print(f"screenshot -> {out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 5000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workdir", type=Path, default=None)
    ap.add_argument("--screenshot", type=Path, default=None)
    args = ap.parse_args()

    from rampgis.gis.read import read_ramps
    from rampgis.webmap import build_map
    from rampgis.webmap.browser import browser_available, chromium_driver

    why = browser_available()
    if why:
        raise SystemExit(f"cannot run the browser benchmark: {why}")
    with tempfile.TemporaryDirectory() as tmp:
        work = args.workdir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        inventories = make_inventories(args.sizes, work)
        driver = chromium_driver(1280, 800)
        rows = []
        try:
            for n, gpkg in inventories.items():
                ramps = read_ramps(gpkg, columns=["ramp_id", "status"])
                pick = ramps[ramps.status == "non_compliant"].ramp_id.iloc[0]
                for figures in (True, False):
                    page = work / f"map_{n}_{'fig' if figures else 'nofig'}.html"
                    t = time.perf_counter()
                    build_map(gpkg, page, figures=figures)
                    build_s = time.perf_counter() - t
                    res = measure(driver, page, args.repeat, pick)
                    rows.append((n, figures, page.stat().st_size / 1e6, build_s, res))
                    print(f"  {n} ramps, figures {figures}: done", flush=True)
                    if args.screenshot and figures and n == args.sizes[0]:
                        screenshot(driver, page, args.screenshot, pick)
        finally:
            driver.quit()
    print()
    print("| ramps | figures | HTML MB | build s | load to ready ms | first popup ms "
          "| status filter on+off ms |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for n, figures, mb, build_s, res in rows:
        print(f"| {n} | {'yes' if figures else 'no'} | {mb:.1f} | {build_s:.1f} | "
              f"{res['load_ms']:.0f} | {res['popup_ms']:.0f} | {res['filter_ms']:.0f} |")


if __name__ == "__main__":
    main()
