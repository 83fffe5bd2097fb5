"""``rampgis detect``: find curb ramps in LAS/LAZ tiles and write the ``detections`` layer."""

from __future__ import annotations

from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["crop_file_name", "detect", "register"]

_HELP = """Detect curb ramps in point-cloud tiles with the learned BEV detector.

Each tile is rendered as overlapping top-down patches, the network's ramp mask and centre
heatmap are merged in map space, and every ramp becomes one box: the tight map-axis
extent of its center ramp, warning surface and flares, in the tile CRS. The boxes of all
tiles go to the `detections` layer (det_id, source, score, ramp_id) of one GeoPackage.
A tile that cannot be read is reported and skipped; the others are still written.

With --crops DIR, the points of each detection (its box grown 10 % per side and at least
1.5 m, so the landing and gutter are inside) are written to DIR/<det_id>.laz, ready for
`rampgis segment` and `rampgis measure`.

Example: rampgis detect tiles/*.laz -o detections.gpkg --crops crops/
"""


def detect(
    tiles: list[Path] = typer.Argument(..., help="LAS/LAZ/COPC tiles.", show_default=False),
    out: Path = typer.Option(..., "--out", "-o", help="Output GeoPackage (layer detections)."),
    weights: str = typer.Option(
        "detector", "--weights", "-w", help="Weights file (.pt) or the shipped kind 'detector'."
    ),
    score_threshold: float | None = typer.Option(
        None, "--score-threshold", "-t", min=0.0, max=1.0,
        help="Drop detections scoring lower (default: the weights' calibrated threshold, "
        "set for precision 0.95 on held-out worlds; 0.3 for uncalibrated weights).",
    ),
    crs: str | None = typer.Option(
        None, "--crs", help="CRS of tiles that lack one, e.g. EPSG:2226."
    ),
    crops: Path | None = typer.Option(
        None, "--crops", help="Also write each detection's point crop to this folder (LAZ)."
    ),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
) -> None:
    import pandas as pd
    from tqdm.auto import tqdm

    from rampgis.detect import Detector, detect_tile, write_detections

    try:
        det = Detector.load(weights)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    frames, failed = [], []
    for path in tqdm(tiles, desc="detect", unit="tile", disable=not progress):
        try:
            frame = detect_tile(path, weights=det, crs=crs, score_threshold=score_threshold)
        except (RampgisError, OSError) as exc:
            failed.append(path)
            typer.secho(f"{path}: skipped ({exc})", err=True, fg="yellow")
            continue
        if frames and not _same_crs(frame.crs, frames[0].crs):
            failed.append(path)
            typer.secho(
                f"{path}: skipped (its CRS {_crs_name(frame.crs)} differs from the first "
                f"tile's {_crs_name(frames[0].crs)}; one GeoPackage layer holds one CRS, run "
                "it separately)",
                err=True,
                fg="yellow",
            )
            continue
        if crops is not None:
            try:
                _write_crops(path, frame, crops, crs)
            except (RampgisError, OSError) as exc:
                failed.append(path)
                typer.secho(f"{path}: crops not written ({exc})", err=True, fg="yellow")
        frames.append(frame)
    if not frames:
        typer.secho("error: no tile could be processed", err=True, fg="red")
        raise typer.Exit(2)
    gdf = pd.concat(frames, ignore_index=True)
    gdf = type(frames[0])(gdf, geometry="geometry", crs=frames[0].crs)
    try:
        write_detections(gdf, out)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    typer.echo(
        f"{len(gdf)} detection(s) from {len(frames)} tile(s) written to {out} (layer detections)"
        + (f"; {len(failed)} tile(s) failed" if failed else "")
    )
    if failed:
        raise typer.Exit(1)


def crop_file_name(det_id: str) -> str:
    """A portable file name for a detection id (``tile:x:y`` -> ``tile_x_y.laz``).

    >>> crop_file_name("tile_000:6012345.5:2012345.0")
    'tile_000_6012345.5_2012345.0.laz'
    """
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in det_id) + ".laz"


def _write_crops(path: Path, frame, out_dir: Path, crs) -> None:
    from rampgis.detect import crop_detections
    from rampgis.errors import OutputError
    from rampgis.io import write_tile

    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--crops {out_dir}: cannot create the folder ({exc})") from exc
    if len(frame) == 0:
        return
    crops = crop_detections(path, list(frame.geometry), crs=crs)
    for det_id, crop in zip(frame["det_id"], crops, strict=True):
        write_tile(crop, out_dir / crop_file_name(det_id))


def _same_crs(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return a == b


def _crs_name(crs) -> str:
    if crs is None:
        return "none"
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg else crs.name


def register(app: typer.Typer) -> None:
    """Add the ``detect`` command to *app*."""
    app.command("detect", help=_HELP)(detect)
