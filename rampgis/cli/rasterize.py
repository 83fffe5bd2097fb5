"""``rampgis rasterize``: BEV patch GeoTIFFs (intensity, height, density) of LAS/LAZ tiles."""

from __future__ import annotations

from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "rasterize"]

_HELP = "\n\n".join(
    [
        "Render the street-level points of LAS/LAZ tiles as overlapping top-down patches.",
        "For each tile, the local ground is estimated (1 m cells, so grades and hills do not "
        "matter), points from 0.3 m below to 0.5 m above it are kept, and square patches of "
        "--patch-size-m metres overlapping by --overlap-m are rendered on a --canvas-px "
        "canvas (defaults: 25.6 m, 6.4 m, 1280 px = 2 cm pixels).",
        "Each patch is written to OUT_DIR as <tile>_pNNN.tif: a uint8 GeoTIFF in the tile "
        "CRS, one band per --bands entry (intensity: robust 1-99 % scale; height above "
        "ground: -0.3..+0.5 m; density: log points per pixel), 0 = no point, scales stored "
        "as tags. patches.json (and patches.gpkg when the tiles share one CRS) index every "
        "patch.",
        "A tile that fails is reported and skipped; the exit code is then 1.",
        "Example: rampgis rasterize scans/*.laz -o bev/ --bands intensity,height",
    ]
)


def _bands(text: str) -> tuple[str, ...]:
    return tuple(b.strip() for b in text.split(",") if b.strip())


def rasterize(
    tiles: list[Path] = typer.Argument(..., metavar="TILES", help="LAS/LAZ/COPC tiles."),
    out_dir: Path = typer.Option(
        ..., "--out", "-o", metavar="OUT_DIR", help="Folder for the patches (created)."
    ),
    patch_size_m: float = typer.Option(25.6, "--patch-size-m", help="Patch edge in metres."),
    overlap_m: float = typer.Option(6.4, "--overlap-m", help="Overlap of neighbours, metres."),
    canvas_px: int = typer.Option(1280, "--canvas-px", help="Patch edge in pixels."),
    bands: str = typer.Option(
        "intensity,height,density", "--bands", help="Comma-separated bands, in order."
    ),
    crs: str | None = typer.Option(
        None, "--crs", help="CRS for tiles without one (overrides the files'), e.g. EPSG:2226."
    ),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
) -> None:
    from rampgis.bev.rasterize import rasterize_tiles
    from rampgis.io import parse_crs

    try:
        report = rasterize_tiles(
            tiles,
            out_dir,
            crs=None if crs is None else parse_crs(crs),
            patch_size_m=patch_size_m,
            overlap_m=overlap_m,
            canvas_px=canvas_px,
            bands=_bands(bands),
            progress=progress,
        )
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    done = len(report.tiles) - len(report.failed)
    typer.echo(
        f"wrote {len(report.patches)} patch(es) from {done} of {len(report.tiles)} tile(s) "
        f"to {report.out_dir}; index: {report.index_path}"
    )
    for t in report.failed:
        typer.secho(f"failed: {t.error}", err=True, fg="red")
    if report.failed:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add the ``rasterize`` command to *app*."""
    app.command("rasterize", help=_HELP)(rasterize)
