"""Rasterize many tiles into patch GeoTIFFs plus an index; one bad tile never stops the rest.

Each tile ``<stem>.laz`` gives ``<stem>_pNNN.tif`` (``<folder>_<stem>_pNNN.tif`` when
two tiles share a stem) per non-empty patch (``NNN`` the patch
index of :class:`~rampgis.bev.patches.PatchLayout`, row by row from the north-west) in
the output folder. The index ``patches.json`` lists every tile (status, error, timing)
and every patch (file, bounds in the tile CRS, CRS, pixel size, points); when all patches
share one CRS, ``patches.gpkg`` (layer ``patches``, the patch footprints) is written too
so the layout can be checked in QGIS.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import pyproj

from rampgis import __version__
from rampgis.bev.geotiff import write_geotiff
from rampgis.bev.patches import (
    CANVAS_PX,
    OVERLAP_M,
    PATCH_SIZE_M,
    check_patch_params,
    iter_patches,
)
from rampgis.bev.render import BANDS, check_bands
from rampgis.errors import InputDataError, OutputError, RampgisError

__all__ = ["PatchRecord", "TileResult", "RasterizeReport", "patch_names", "rasterize_tiles"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


@dataclass(frozen=True)
class PatchRecord:
    """One written patch: file, tile, index and footprint ``(xmin, ymin, xmax, ymax)``."""

    path: str
    tile: str
    patch: int
    row: int
    col: int
    bounds: tuple[float, float, float, float]
    crs: str | None
    pixel_size_m: float
    n_points: int


@dataclass(frozen=True)
class TileResult:
    """Outcome of one tile: ``status`` is ``"done"`` or ``"failed"`` (then ``error``)."""

    source: str
    status: str
    n_patches: int = 0
    error: str | None = None
    elapsed_s: float = 0.0


@dataclass
class RasterizeReport:
    """What :func:`rasterize_tiles` wrote."""

    out_dir: Path
    index_path: Path
    gpkg_path: Path | None = None
    tiles: list[TileResult] = field(default_factory=list)
    patches: list[PatchRecord] = field(default_factory=list)

    @property
    def failed(self) -> list[TileResult]:
        """Tiles that could not be rasterized."""
        return [t for t in self.tiles if t.status != "done"]

    @property
    def ok(self) -> bool:
        """Every tile was rasterized."""
        return not self.failed


def _crs_text(crs: pyproj.CRS | None) -> str | None:
    if crs is None:
        return None
    auth = crs.to_authority()
    return ":".join(auth) if auth else crs.to_wkt()


def patch_names(paths: Sequence[Path]) -> dict[Path, str]:
    """File prefix of each tile: its stem, or ``<folder>_<stem>`` where stems collide.

    >>> names = patch_names([Path("a/t.laz"), Path("b/t.laz"), Path("b/u.laz")])
    >>> [names[p] for p in (Path("a/t.laz"), Path("b/t.laz"), Path("b/u.laz"))]
    ['a_t', 'b_t', 'u']

    Raises
    ------
    InputDataError
        If two different tiles still get the same prefix.
    """
    unique = list(dict.fromkeys(Path(p) for p in paths))
    stems = [p.stem for p in unique]
    names = {
        p: f"{p.resolve().parent.name}_{p.stem}" if stems.count(p.stem) > 1 else p.stem
        for p in unique
    }
    seen: dict[str, Path] = {}
    for p, name in names.items():
        if name in seen:
            raise InputDataError(
                f"{p} and {seen[name]} both give patch names {name}_pNNN.tif; rasterize them "
                "into different folders"
            )
        seen[name] = p
    return names


def _rasterize_one(path: Path, prefix: str, out_dir: Path, **kwargs) -> list[PatchRecord]:
    """Write the patches of one tile; on error remove what it wrote and re-raise."""
    written: list[PatchRecord] = []
    try:
        for img in iter_patches(path, **kwargs):
            index = int(img.meta["patch"])
            dest = out_dir / f"{prefix}_p{index:03d}.tif"
            write_geotiff(img, dest)
            written.append(
                PatchRecord(
                    path=dest.name,
                    tile=str(path),
                    patch=index,
                    row=int(img.meta["patch_row"]),
                    col=int(img.meta["patch_col"]),
                    bounds=tuple(float(b) for b in img.grid.bounds),
                    crs=_crs_text(img.grid.crs),
                    pixel_size_m=float(img.meta["pixel_size_m"]),
                    n_points=int(img.meta["n_points"]),
                )
            )
    except BaseException:
        for rec in written:
            (out_dir / rec.path).unlink(missing_ok=True)
        raise
    return written


def _write_gpkg(patches: list[PatchRecord], path: Path) -> Path | None:
    crss = {p.crs for p in patches}
    if not patches or len(crss) != 1 or None in crss:
        if patches:
            log.info("patches are in %d CRSs; only patches.json is written", len(crss))
        return None
    import geopandas as gpd
    from shapely.geometry import box

    rows = [{k: v for k, v in asdict(p).items() if k not in ("bounds", "crs")} for p in patches]
    gdf = gpd.GeoDataFrame(
        rows, geometry=[box(*p.bounds) for p in patches], crs=crss.pop()
    )
    path.unlink(missing_ok=True)
    gdf.to_file(path, layer="patches", driver="GPKG")
    return path


def rasterize_tiles(
    paths: Sequence[str | os.PathLike],
    out_dir: str | os.PathLike,
    *,
    crs: str | int | pyproj.CRS | None = None,
    patch_size_m: float = PATCH_SIZE_M,
    overlap_m: float = OVERLAP_M,
    canvas_px: int = CANVAS_PX,
    bands: Sequence[str] = BANDS,
    progress: bool = False,
    **patch_kwargs,
) -> RasterizeReport:
    """Rasterize *paths* into patch GeoTIFFs in *out_dir* (created if missing).

    Parameters
    ----------
    paths
        LAS/LAZ/COPC tiles.
    out_dir
        Output folder.
    crs
        CRS for files that have none (overrides every file's CRS).
    patch_size_m, overlap_m, canvas_px, bands
        As :func:`~rampgis.bev.patches.iter_patches`.
    progress
        Show a tqdm bar over the tiles.
    **patch_kwargs
        Passed on to :func:`~rampgis.bev.patches.iter_patches` (``chunk_points``, ...).

    Returns
    -------
    RasterizeReport
        A tile that fails (unreadable, no CRS, no street-level points, ...) is listed with
        its error; the others are written. The index is written even then.

    Raises
    ------
    InputDataError
        If two tiles would give the same patch names (see :func:`patch_names`).
    OutputError
        If *out_dir* cannot be created or the index cannot be written.
    """
    check_patch_params(patch_size_m, overlap_m, canvas_px)
    bands = check_bands(bands)
    tiles = [Path(p) for p in paths]
    prefixes = patch_names(tiles)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the output folder ({exc})") from exc
    report = RasterizeReport(out_dir=out, index_path=out / "patches.json")
    kwargs = dict(
        crs=crs,
        patch_size_m=patch_size_m,
        overlap_m=overlap_m,
        canvas_px=canvas_px,
        bands=tuple(bands),
        **patch_kwargs,
    )
    from tqdm import tqdm

    bar = tqdm(tiles, desc="rasterize", unit="tile", disable=not progress)
    try:
        for path in bar:
            t0 = time.perf_counter()
            try:
                recs = _rasterize_one(path, prefixes[path], out, **kwargs)
            except RampgisError as exc:
                log.error("%s: %s", path, exc)
                elapsed = time.perf_counter() - t0
                report.tiles.append(TileResult(str(path), "failed", error=str(exc),
                                               elapsed_s=elapsed))
                continue
            report.patches.extend(recs)
            report.tiles.append(
                TileResult(str(path), "done", len(recs), elapsed_s=time.perf_counter() - t0)
            )
    finally:
        bar.close()
        _write_index(report, kwargs)
    return report


def _write_index(report: RasterizeReport, settings: dict) -> None:
    doc = {
        "rampgis_version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "settings": {k: _crs_text(v) if isinstance(v, pyproj.CRS) else v
                     for k, v in settings.items()},
        "tiles": [asdict(t) for t in report.tiles],
        "patches": [asdict(p) for p in report.patches],
    }
    try:
        report.index_path.write_text(json.dumps(doc, indent=1, default=str))
        report.gpkg_path = _write_gpkg(report.patches, report.out_dir / "patches.gpkg")
    except OSError as exc:
        raise OutputError(f"{report.index_path}: cannot write the index ({exc})") from exc
