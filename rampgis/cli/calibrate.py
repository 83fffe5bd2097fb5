"""``rampgis calibrate``: fit a detector's score calibration on held-out labeled scenes."""

from __future__ import annotations

from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["calibrate", "register"]

_HELP = """Calibrate a detector's scores on labeled scenes it never trained on.

Detects every tile_*_unlabeled.laz of the given `rampgis synth` folders at a low
threshold, matches the boxes to the ramps of the labeled twin tiles (IoU >= 0.5), fits a
strictly increasing isotonic map from raw to calibrated score and picks the lowest
threshold whose detections reach --precision. Both go into WEIGHTS.json; WEIGHTS.pt and
its sha256 do not change. `rampgis detect` and `rampgis assess` then report calibrated
scores and use that threshold by default.

Example: rampgis calibrate detector.pt --data worlds/cal --precision 0.95
"""


def calibrate(
    weights: Path = typer.Argument(..., help="Detector weights file (.pt) to calibrate."),
    data: list[Path] = typer.Option(
        ..., "--data", "-d", help="`rampgis synth` folders (or folders of them) never trained on."
    ),
    precision: float = typer.Option(
        0.95, "--precision", min=0.5, max=1.0, help="Precision the default threshold is set for."
    ),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
) -> None:
    from rampgis.detect.calibrate import calibrate_weights

    if str(weights) == "detector" or not weights.is_file():
        typer.secho(f"error: {weights}: give a detector .pt file (recalibrate a copy of the "
                    "shipped weights, not the installed file)", err=True, fg="red")
        raise typer.Exit(2)
    try:
        cal = calibrate_weights(weights, data, target_precision=precision, progress=progress)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    info = cal.info
    typer.echo(
        f"calibrated {weights} on {info.get('tiles')} tile(s), {info.get('n_detections')} "
        f"detection(s), {info.get('n_truth')} ramp(s): threshold {cal.threshold:.3f} for "
        f"precision {cal.target_precision:.2f}"
    )


def register(app: typer.Typer) -> None:
    """Add the ``calibrate`` command to *app*."""
    app.command("calibrate", help=_HELP)(calibrate)
