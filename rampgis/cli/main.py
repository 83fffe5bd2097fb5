"""The ``rampgis`` command: global options, logging, and the subcommands.

Each subcommand lives in its own module under :mod:`rampgis.cli` and exposes
``register(app)``; this module only wires them together.
"""

from __future__ import annotations

import importlib
import logging
import sys

import typer

from rampgis import __version__
from rampgis.errors import RampgisError

__all__ = ["app", "main"]

SUBCOMMAND_MODULES = (
    "rampgis.cli.synth",
    "rampgis.cli.rasterize",
    "rampgis.cli.detect",
    "rampgis.cli.segment",
    "rampgis.cli.measure",
    "rampgis.cli.train",
    "rampgis.cli.calibrate",
    "rampgis.cli.compare",
    "rampgis.cli.assess",
    "rampgis.cli.demo",
    "rampgis.cli.query",
    "rampgis.cli.serve",
    "rampgis.cli.report",
    "rampgis.cli.plan",
    "rampgis.cli.map",
)

app = typer.Typer(
    name="rampgis",
    help="Find, measure and judge curb ramps in mobile-LiDAR scans (form CEM-5773ADE).",
    no_args_is_help=True,
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
    pretty_exceptions_enable=False,
)


class _StderrHandler(logging.StreamHandler):
    """A handler that writes to whatever ``sys.stderr`` is at emit time (test runners swap it)."""

    @property  # type: ignore[override]
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:  # StreamHandler.__init__ assigns it
        pass


def _version(value: bool) -> None:
    if value:
        typer.echo(f"rampgis {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    verbose: int = typer.Option(
        0, "--verbose", "-v", count=True, help="More log output (-vv: debug)."
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Only errors."),
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """rampgis: curb ramps from point clouds, measured and judged."""
    levels = (logging.WARNING, logging.INFO, logging.DEBUG)
    level = logging.ERROR if quiet else levels[min(verbose, 2)]
    logger = logging.getLogger("rampgis")
    logger.setLevel(level)
    if not any(getattr(h, "_rampgis_cli", False) for h in logger.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        handler._rampgis_cli = True  # type: ignore[attr-defined]
        logger.addHandler(handler)


for _mod in SUBCOMMAND_MODULES:
    importlib.import_module(_mod).register(app)


def main() -> None:
    """Entry point that turns library errors into one clear line and exit code 2.

    Usage errors (unknown options, missing arguments) are click's: usage, message, exit 2.
    """
    try:
        app()
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
