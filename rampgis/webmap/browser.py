"""Open a built map in a headless Chromium (Selenium), offline, for tests, benchmarks and
screenshots.

Needs Debian's ``chromium`` and ``chromium-driver`` (or any Chromium with a matching
chromedriver) and the ``selenium`` package; :func:`browser_available` says whether they
are there. The page is opened with the network switched off (DevTools
``Network.emulateNetworkConditions``) and every request the page makes is recorded from
the DevTools log, so a test can show that nothing but the file itself (and ``data:``
URIs) was loaded.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from pathlib import Path

__all__ = ["CHROMIUM_PATHS", "CHROMEDRIVER_PATHS", "browser_available", "chromium_driver",
           "load_map", "requested_urls", "js_errors"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Where Chromium and its driver are looked for (then ``$PATH``).
CHROMIUM_PATHS: tuple[str, ...] = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
CHROMEDRIVER_PATHS: tuple[str, ...] = ("/usr/bin/chromedriver",)


def _find(paths: tuple[str, ...], name: str) -> str | None:
    for p in paths:
        if os.access(p, os.X_OK):
            return p
    return shutil.which(name)


def browser_available() -> str | None:
    """``None`` when a map can be opened here, else why not (for ``pytest.skip``)."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install selenium)"
    if _find(CHROMIUM_PATHS, "chromium") is None:
        return "chromium not found (apt-get install chromium)"
    if _find(CHROMEDRIVER_PATHS, "chromedriver") is None:
        return "chromedriver not found (apt-get install chromium-driver)"
    return None


def chromium_driver(width: int = 1280, height: int = 800):
    """A headless Chromium WebDriver with a *width* x *height* viewport.

    Raises
    ------
    RuntimeError
        If Chromium, chromedriver or selenium is missing.
    """
    why = browser_available()
    if why:
        raise RuntimeError(why)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--no-first-run", "--disable-extensions", f"--window-size={width},{height}"):
        opts.add_argument(arg)
    opts.binary_location = _find(CHROMIUM_PATHS, "chromium")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(_find(CHROMEDRIVER_PATHS, "chromedriver")),
                              options=opts)
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
        "width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})
    return driver


def load_map(driver, path: str | Path, *, offline: bool = True,
             timeout_s: float = 60.0) -> float:
    """Open the map at *path* and wait for ``window.rampgisMap.ready``.

    Returns
    -------
    float
        Milliseconds from navigation start to ready (``rampgisMap.readyMs``).

    Raises
    ------
    TimeoutError
        If the map is not ready within *timeout_s* (its JS errors in the message).
    """
    driver.execute_cdp_cmd("Network.enable", {})
    driver.execute_cdp_cmd("Network.emulateNetworkConditions", {
        "offline": bool(offline), "latency": 0, "downloadThroughput": -1,
        "uploadThroughput": -1})
    driver.get_log("performance")  # drop what earlier pages logged
    driver.get_log("browser")
    driver.get(Path(path).resolve().as_uri())
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if driver.execute_script("return !!(window.rampgisMap && window.rampgisMap.ready)"):
            return float(driver.execute_script("return window.rampgisMap.readyMs"))
        time.sleep(0.02)
    raise TimeoutError(f"{path}: map not ready after {timeout_s:g} s; errors: "
                       f"{js_errors(driver)}")


def requested_urls(driver) -> list[str]:
    """URLs of every request the page made since :func:`load_map` (DevTools log)."""
    urls = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg.get("method") == "Network.requestWillBeSent":
            urls.append(msg["params"]["request"]["url"])
    return urls


def js_errors(driver) -> list[str]:
    """Uncaught errors the page caught with ``window.onerror`` plus SEVERE console lines."""
    errs = list(driver.execute_script("return window.rampgisErrors || []") or [])
    errs += [e["message"] for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
    return errs
