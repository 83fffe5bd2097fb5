"""``rampgis assess``: tiles in, the judged ramp inventory (GeoPackage) out."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "assess_command"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_HELP = """Find, measure and judge every curb ramp of a set of tiles into one GeoPackage.

Per tile: read, detect the ramps (learned BEV detector), crop each detection from the
mosaic of neighbouring tiles (box grown 10 % per side and at least 1.5 m), label its
points (segmenter), measure it the way form CEM-5773ADE asks and judge it. With
--labels-from-classification the tiles' classification already holds the component codes
120-125: each ramp is a cluster of its 120-123 points and no model runs.

A ramp across a tile edge is cropped from every tile it touches and measured once, by the
tile whose footprint holds its centre. A tile that fails is written to the `tiles` layer
with its error and the run goes on (exit code 1 at the end). A rerun resumes: tiles the
output already holds are skipped.

Examples:

  rampgis assess tiles/ -o ramps.gpkg

  rampgis assess tiles/*.laz -o ramps.gpkg --rules ada2010 --workers 4

  rampgis assess tiles/ -o ramps.gpkg --scheduler tcp://10.0.0.5:8786
"""


def assess_command(
    inputs: list[Path] = typer.Argument(..., help="LAS/LAZ/COPC tiles or folders of them.",
                                        metavar="TILES_OR_DIRS", show_default=False),
    out: Path = typer.Option(..., "--out", "-o", help="Output GeoPackage (ramp inventory)."),
    rules: str = typer.Option("caltrans", "--rules",
                              help="Rule set: caltrans, ada2010, prowag2023 or a .toml file."),
    crs: str | None = typer.Option(None, "--crs", help="CRS of tiles that lack one, "
                                   "e.g. EPSG:2226 (overrides the files' CRS)."),
    workers: int | None = typer.Option(None, "--workers", "-j", min=1,
                                       help="Local worker processes (default: the CPU count)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Run the tiles on this "
                                         "Dask scheduler (tcp://HOST:PORT) instead."),
    labels_from_classification: bool = typer.Option(
        False, "--labels-from-classification",
        help="The classification holds component codes 120-125: skip detect and segment."),
    weights_detector: str = typer.Option("detector", "--weights-detector",
                                         help="Detector weights (.pt) or 'detector'."),
    weights_segmenter: str = typer.Option("segmenter", "--weights-segmenter",
                                          help="Segmenter weights (.pt) or 'segmenter'."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output "
                                   "instead of resuming it."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
    report: bool = typer.Option(False, "--report", help="Also write one PDF report page per "
                                "ramp (rampgis report --all) when the run ends."),
    report_dir: Path | None = typer.Option(None, "--report-dir", help="Folder of the reports "
                                           "(default: reports/ beside the GeoPackage)."),
    max_points_in_memory: int = typer.Option(
        12_000_000, "--max-points-in-memory", min=1,
        help="Tiles with more points are streamed (bounded memory per worker) instead of "
             "loaded whole."),
) -> None:
    from rampgis.pipeline import assess

    if workers is not None and scheduler is not None:
        typer.secho("error: give --workers or --scheduler, not both", err=True, fg="red")
        raise typer.Exit(2)
    if scheduler is not None and "://" not in scheduler:
        typer.secho(f"error: --scheduler {scheduler}: give an address like tcp://HOST:8786",
                    err=True, fg="red")
        raise typer.Exit(2)
    try:
        summary = assess(
            inputs, out, rules=rules, crs=crs, workers=workers, scheduler=scheduler,
            labels_from_classification=labels_from_classification,
            weights_detector=weights_detector, weights_segmenter=weights_segmenter,
            overwrite=overwrite, progress=progress,
            max_points_in_memory=max_points_in_memory,
        )
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    for line in summary.lines():
        typer.echo(line)
    if report or report_dir is not None:
        from rampgis.report import report_all

        folder = report_dir if report_dir is not None else out.parent / "reports"
        try:
            pages = report_all(out, folder, progress=progress)
        except RampgisError as exc:
            typer.secho(f"error: reports: {exc}", err=True, fg="red")
            raise typer.Exit(2) from None
        typer.echo(f"reports: {len(pages)} ramps -> {folder}")
    if summary.exit_code:
        raise typer.Exit(summary.exit_code)


def register(app: typer.Typer) -> None:
    """Add the ``assess`` command to *app*."""
    app.command("assess", help=_HELP)(assess_command)
