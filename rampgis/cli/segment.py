"""``rampgis segment``: label the points of one ramp crop with the component segmenter."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "segment_command"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


def segment_command(
    crop_file: Path = typer.Argument(..., help="Ramp crop (LAS/LAZ)."),
    output: Path = typer.Option(..., "--output", "-o", help="Labeled LAS/LAZ to write "
                                "(classification 120-125 on ramp points)."),
    weights: str = typer.Option("segmenter", "--weights", help="Segmenter weights (.pt with "
                                "its .json), default: the shipped model."),
    crs: str | None = typer.Option(None, "--crs", help="CRS when the file has none, "
                                   "e.g. EPSG:2226."),
) -> None:
    """Write a copy of the crop whose classification holds the predicted component codes.

    Points no component claims keep their non-ramp code (ground stays 2; others become
    1, unclassified). The output feeds ``rampgis measure``.
    """
    import numpy as np

    from rampgis.io import read_tile, write_tile
    from rampgis.ramp import RAMP_CODES
    from rampgis.segment.infer import load_segmenter, segment_tile

    try:
        model = load_segmenter(weights)
        tile = read_tile(crop_file, crs=crs)
        labeled = segment_tile(tile, model=model)
        write_tile(labeled, output)
        codes, counts = np.unique(labeled.classification, return_counts=True)
        summary = ", ".join(f"{c}: {n}" for c, n in zip(codes, counts, strict=True)
                            if c in RAMP_CODES)
        typer.echo(f"{crop_file.name}: {summary or 'no ramp points found'} -> {output}", err=True)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(code=2) from None


def register(app: typer.Typer) -> None:
    """Add the ``segment`` subcommand to *app*."""
    app.command("segment")(segment_command)
