"""``rampgis demo``: a synthetic neighbourhood, assessed end to end, mapped and checked."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

from rampgis.errors import RampgisError
from rampgis.pipeline.demo import DEFAULT_SEED, DEFAULT_TILES

__all__ = ["register", "demo_command"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_HELP = """Run the whole job on a synthetic neighbourhood and show what it found.

Scans a block of adjacent synthetic tiles into DIR (labeled and unlabeled LAZ, truth.gpkg
layer truth_ramps, ramps.json, crops/), assesses the *unlabeled* tiles with the shipped
detector and segmenter into DIR/ramps.gpkg (rewritten on every run), draws
DIR/ramps_map.png (ramps coloured by status over the tile footprints, truth outlines
dotted), writes one PDF report page per ramp into DIR/reports/ and the offline web map
DIR/ramps_map.html (open it in a browser; each ramp links its report), and prints the
ramps by status and how they compare with truth.gpkg: truth ramps found (matched by
location) and status agreement.

Examples:

  rampgis demo

  rampgis demo -o /tmp/demo --tiles 2 --seed 3 --workers 2
"""


def demo_command(
    out: Path = typer.Option(Path("demo_out"), "--out", "-o", metavar="DIR",
                             help="Output folder."),
    tiles: int = typer.Option(DEFAULT_TILES, "--tiles", min=1, max=400,
                              help="Adjacent 60 m tiles of the neighbourhood."),
    seed: int = typer.Option(DEFAULT_SEED, "--seed", min=0, help="Seed of the scene and scan."),
    workers: int | None = typer.Option(None, "--workers", "-j", min=1,
                                       help="Local worker processes (default: the CPU count)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show progress bars."),
) -> None:
    from rampgis.pipeline.demo import run_demo

    try:
        result = run_demo(out, n_tiles=tiles, seed=seed, workers=workers, progress=progress)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    for line in result.lines():
        typer.echo(line)
    if result.exit_code:
        raise typer.Exit(result.exit_code)


def register(app: typer.Typer) -> None:
    """Add the ``demo`` command to *app*."""
    app.command("demo", help=_HELP)(demo_command)
