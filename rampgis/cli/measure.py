"""``rampgis measure``: one labeled ramp crop -> its CEM-5773ADE record (JSON) and figure."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import typer

from rampgis.errors import OutputError, RampgisError

__all__ = ["register", "measure_command"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


def _write_text(path: Path, text: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from exc


def measure_command(
    ramp_file: Path = typer.Argument(..., help="Labeled ramp crop (LAS/LAZ, codes 120-125)."),
    rules: str = typer.Option("caltrans", "--rules",
                              help="Rule set: caltrans, ada2010, prowag2023 or a .toml file."),
    json_out: Path | None = typer.Option(None, "--json", help="Write the record here "
                                         "instead of printing it."),
    plot: Path | None = typer.Option(None, "--plot", help="Write a top-down figure (PNG)."),
    crs: str | None = typer.Option(None, "--crs", help="CRS when the file has none, "
                                   "e.g. EPSG:2226."),
    ramp_id: str | None = typer.Option(None, "--ramp-id", help="Id in the record "
                                       "(default: the file name without suffix)."),
    outline: str = typer.Option(
        "labels", "--outline",
        help="Where P1-P4 come from: 'labels' (the labeled edges; for human labels), "
             "'auto' (the planes' corners when they pass QC, else the labels; for labels "
             "from rampgis segment) or 'geometry'."),
) -> None:
    """Measure one labeled ramp the way form CEM-5773ADE asks and judge it.

    Prints the JSON record (status, QC, A1..N2 in percent / inches, per-feature pass,
    corners P1..P6 in the input CRS). A ramp that fails quality control gives a
    ``qc_failed`` record with its reasons, not an error.
    """
    from rampgis.io import read_tile
    from rampgis.measure.process import process_ramp
    from rampgis.ramp import LabeledRamp
    from rampgis.rules import load_rules

    try:
        rule_set = load_rules(rules)
        tile = read_tile(ramp_file, crs=crs)
        ramp = LabeledRamp.from_tile(tile, ramp_id=ramp_id or Path(ramp_file).stem)
        modes = {"labels": True, "geometry": False, "auto": "auto"}
        if outline not in modes:
            raise typer.BadParameter(f"--outline {outline!r}: choose labels, auto or geometry")
        result = process_ramp(ramp, rule_set, outline_from_labels=modes[outline])
        text = json.dumps(result.record, indent=2, allow_nan=False)
        if plot is not None:
            from rampgis.measure.plot import plot_ramp

            plot_ramp(ramp, result.geometry, result.measurements, plot, verdict=result.verdict)
        if json_out is not None:
            _write_text(json_out, text + "\n")
            typer.echo(f"{ramp.ramp_id}: {result.verdict.status} -> {json_out}", err=True)
        else:
            typer.echo(text)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(code=2) from None


def register(app: typer.Typer) -> None:
    """Add the ``measure`` subcommand to *app*."""
    app.command("measure")(measure_command)
