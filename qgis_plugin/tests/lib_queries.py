"""Run several ``rampgis query`` command lines in one process of the library's Python.

``python lib_queries.py CASES.json`` where the JSON maps a name to the argument list
after ``rampgis`` (``["query", "r.gpkg", "--status", "review", "-o", "x.csv"]``); each
runs through the real CLI (``rampgis.cli.main.app``). Importing geopandas once instead of
once per query keeps the comparison tests fast.
"""

from __future__ import annotations

import json
import sys

from rampgis.cli.main import app

if __name__ == "__main__":
    cases = json.loads(open(sys.argv[1], encoding="utf-8").read())
    for name, args in cases.items():
        try:
            app(args, standalone_mode=False)
        except SystemExit as exc:  # typer.Exit
            if exc.code not in (0, None):
                print(f"{name}: exit {exc.code}", file=sys.stderr)
                sys.exit(1)
