"""``rampgis synth``: write a scanned synthetic street (LAZ tiles + truth GeoPackage)."""

from __future__ import annotations

from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "synth"]

_HELP = """Generate a synthetic street scanned by a simulated mobile-LiDAR system.

Writes into OUT_DIR, per tile, tile_000.laz (classification carries the ramp component
codes 120-125) and tile_000_unlabeled.laz (the same points with ramp codes set to 2, as
a user's cloud), plus truth.gpkg (layer truth_ramps: each ramp's outline and designed
CEM-5773ADE values) and ramps.json (every ramp's design parameters). The same --seed
gives byte-identical files.

--world draws the scanner (MX9-like X pair, perpendicular profilers, a 32-beam spinning
head), point density, range noise, intensity calibration and street style (suburban,
downtown, residential, ramp_free) from a named world, e.g. multibeam_32-downtown.

Example: rampgis synth out/ --tiles 4 --seed 7 --crs EPSG:2226
"""


def synth(
    out_dir: Path = typer.Argument(..., help="Folder for the tiles (created if missing)."),
    tiles: int = typer.Option(1, "--tiles", "-n", help="Number of tiles (1-400)."),
    seed: int = typer.Option(0, "--seed", "-s", help="Random seed (same seed, same files)."),
    crs: str = typer.Option(
        "EPSG:2226", "--crs", help="Projected output CRS in feet or metres, e.g. EPSG:32610."
    ),
    tile_size: float = typer.Option(60.0, "--tile-size", help="Tile edge in metres (10-300)."),
    rotation: float | None = typer.Option(
        None, "--rotation", help="Street grid rotation in degrees (default: from the seed)."
    ),
    second_pass: bool = typer.Option(
        False, "--second-pass", help="Drive every street twice, in opposite directions."
    ),
    world: str | None = typer.Option(
        None,
        "--world",
        help="A named world (scanner-style), e.g. mx9_x_pair-suburban, "
        "perpendicular_pair-residential, multibeam_32-downtown, mx9_x_pair-ramp_free.",
    ),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
) -> None:
    from rampgis.synth.generate import generate_scene
    from rampgis.synth.worlds import generate_world_scene

    kw = dict(
        n_tiles=tiles, seed=seed, crs=crs, tile_size_m=tile_size, rotation_deg=rotation,
        second_pass=second_pass, progress=progress,
    )
    try:
        if world is None:
            res = generate_scene(out_dir, **kw)
        else:
            res = generate_world_scene(out_dir, world, **kw)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    typer.echo(
        f"wrote {len(res.tiles)} tile(s), {res.n_points:,} points, {res.n_ramps} ramp(s) "
        f"to {res.out_dir} (scan {res.scan_s:.1f} s, write {res.write_s:.1f} s)"
    )
    typer.echo(f"truth: {res.truth_gpkg}  parameters: {res.ramps_json}")
    if res.crops:
        typer.echo(f"ramp crops: {len(res.crops)} in {res.crops[0].parent}")


def register(app: typer.Typer) -> None:
    """Add the ``synth`` command to *app*."""
    app.command("synth", help=_HELP)(synth)
