"""``rampgis serve``: request latency of a live OGC API – Features server, by inventory size.

For each size (default 100 and 1 000 ramps) a synthetic inventory
(:func:`rampgis.synth.inventory.synthetic_inventory`, ``--no-figures`` is irrelevant here:
the API serves vector layers) is served by ``rampgis serve`` in its own process on a free
port, and each request below is timed ``--repeat`` times over HTTP (urllib, one client,
keep-alive off), after one warm-up request that loads the layer:

* one page of 100 ramps (``/collections/ramps/items?limit=100``);
* the same page with a property filter (``status=non_compliant``) and with a bbox;
* one ramp by id; ``/collections``.

Printed: median and 90th percentile in milliseconds, and the response size. The server
is werkzeug's threaded server (what ``rampgis serve`` runs); timings include the
GeoJSON encoding.

Usage::

    python bench/bench_serve.py [--sizes 100 1000] [--repeat 20] [--workdir DIR]
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_map import extent_for  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(url: str) -> tuple[float, int]:
    t = time.perf_counter()
    with urllib.request.urlopen(url, timeout=60) as r:
        body = r.read()
        assert r.status == 200, (url, r.status)
    return time.perf_counter() - t, len(body)


def _serve(gpkg: Path):
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "rampgis.cli.main", "serve", str(gpkg),
                             "--port", str(port)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            _get(f"{base}/collections?f=json")
            return proc, base
        except OSError:
            time.sleep(0.3)
    proc.kill()
    raise RuntimeError("the server did not start")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--workdir", type=Path, default=None)
    args = ap.parse_args(argv)

    from rampgis.gis.read import read_ramps
    from rampgis.synth.inventory import (
        synthetic_inventory,
        template_results,
    )

    work = args.workdir or Path(tempfile.mkdtemp(prefix="rampgis-bench-serve-"))
    work.mkdir(parents=True, exist_ok=True)
    templates = None
    rows = []
    for n in args.sizes:
        gpkg = work / f"inventory_{n}.gpkg"
        if not gpkg.is_file():
            if templates is None:
                templates = template_results("EPSG:32610")
            synthetic_inventory(gpkg, n_ramps=n, seed=0, extent_m=extent_for(n),
                                templates=templates)
        ramps = read_ramps(gpkg)
        lon, lat = ramps["lon"], ramps["lat"]
        bbox = ",".join(f"{v:.6f}" for v in (lon.quantile(0.25), lat.quantile(0.25),
                                               lon.quantile(0.75), lat.quantile(0.75)))
        rid = ramps["ramp_id"].iloc[len(ramps) // 2]
        proc, base = _serve(gpkg)
        try:
            items = f"{base}/collections/ramps/items?f=json&limit=100"
            _get(items)  # warm-up: the layer is read once per file version
            cases = {
                "page of 100": items,
                "status=non_compliant": f"{items}&status=non_compliant",
                "bbox (middle half)": f"{items}&bbox={bbox}",
                "one ramp by id": f"{base}/collections/ramps/items/{rid}?f=json",
                "/collections": f"{base}/collections?f=json",
            }
            for name, url in cases.items():
                times, size = [], 0
                for _ in range(args.repeat):
                    dt, size = _get(url)
                    times.append(dt * 1000)
                times.sort()
                p90 = times[min(len(times) - 1, int(0.9 * len(times)))]
                rows.append((n, name, statistics.median(times), p90, size / 1024))
        finally:
            proc.terminate()
            proc.wait(timeout=10)

    print(f"\n{'ramps':>6} {'request':<22} {'median ms':>10} {'p90 ms':>8} {'KiB':>8}")
    for n, name, med, p90, kib in rows:
        print(f"{n:>6} {name:<22} {med:>10.1f} {p90:>8.1f} {kib:>8.1f}")
    print(f"\n{args.repeat} requests each, one client, after a warm-up request; "
          "werkzeug threaded server (rampgis serve).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
