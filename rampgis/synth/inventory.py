"""Synthetic inventory GeoPackages: many measured ramps spread over a street grid.

What :func:`synthetic_inventory` writes is a real rampgis result, made by the library's
own chain: a few synthetic ramp crops (:func:`~rampgis.synth.crop.sample_ramp_crop`) are
measured and judged by :func:`~rampgis.measure.process.process_ramp`, and each placed
ramp is one of those results, rotated and moved (measurements are invariant under a
rigid motion) to a corner of an intersection of a street grid, written tile by tile
through :class:`~rampgis.gis.write.InventoryWriter`. It exists so the commands that work
on an inventory (query, plan, report, map, serve) can be built and tested on files with
tens to thousands of ramps without scanning that many.

Examples
--------
>>> import tempfile, pathlib
>>> from rampgis.gis.read import read_ramps
>>> with tempfile.TemporaryDirectory() as d:  # doctest: +SKIP
...     path = synthetic_inventory(pathlib.Path(d) / "city.gpkg", n_ramps=30, seed=0)
...     len(read_ramps(path))
30
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyproj
from shapely.geometry import box

from rampgis.errors import InputDataError

__all__ = ["DEFAULT_CENTRE_LONLAT", "TEMPLATE_SEEDS", "synthetic_inventory",
           "template_results", "grid_origin", "place_result", "moved_figure"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Davis, CA (where the paper's ramps were scanned).
DEFAULT_CENTRE_LONLAT: tuple[float, float] = (-121.7405, 38.5449)

#: Seeds of the template ramps and their point density (pts/m²), chosen for a mix of
#: outcomes under the Caltrans rules: compliant (19, 33), review (1, 6), non-compliant
#: on A+E (2), A+C+K+M (10), B (17), E (22), F (26), E+L (38), G (9), review with failed
#: widths inside the margin (31), and one too sparse for quality control (``qc_failed``).
TEMPLATE_SEEDS: tuple[tuple[int, float], ...] = (
    (19, 1500.0), (33, 1500.0), (1, 1500.0), (6, 1500.0), (2, 1500.0), (10, 1500.0),
    (17, 1500.0), (22, 1500.0), (26, 1500.0), (38, 1500.0), (9, 1500.0), (31, 1500.0),
    (5, 40.0),
)


def grid_origin(crs, centre_lonlat: tuple[float, float] = DEFAULT_CENTRE_LONLAT
                ) -> tuple[float, float, float]:
    """The point in *crs* units where a street grid centred at *centre_lonlat* has its
    origin (ground 15 m up, in the CRS's unit)."""
    run_crs = pyproj.CRS.from_user_input(crs)
    unit_m = float(run_crs.axis_info[0].unit_conversion_factor)
    x, y = pyproj.Transformer.from_crs("EPSG:4326", run_crs, always_xy=True).transform(
        *centre_lonlat)
    return float(x), float(y), 15.0 / unit_m


def template_results(crs="EPSG:32610", origin: tuple[float, float, float] | None = None,
                     seeds: Sequence[tuple[int, float]] = TEMPLATE_SEEDS) -> list:
    """Measured synthetic ramps (one :class:`RampResult` per ``(seed, density)``) at
    *origin* (default: :func:`grid_origin` of :data:`DEFAULT_CENTRE_LONLAT`)."""
    from rampgis.measure.process import process_ramp
    from rampgis.synth.crop import sample_ramp_crop

    if origin is None:
        origin = grid_origin(crs)
    out = []
    for seed, density in seeds:
        ramp, _ = sample_ramp_crop(seed=seed, density_pts_m2=density, crs=crs, origin=origin)
        out.append(process_ramp(ramp))
    return out


def _moved(values, centre: np.ndarray, target: np.ndarray, rot: np.ndarray):
    if values is None:
        return None
    xy = np.asarray(values[:2], dtype=float)
    if not np.isfinite(xy).all():
        return list(values)
    new = rot @ (xy - centre) + target
    return [round(float(new[0]), 4), round(float(new[1]), 4), *values[2:]]


def _motion(result, target_xy, angle_rad):
    corners = result.record.get("corners") or {}
    pts = np.array([c[:2] for c in corners.values() if c is not None], dtype=float)
    centre = pts.mean(axis=0) if len(pts) else np.zeros(2)
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return centre, np.asarray(target_xy, dtype=float), np.array([[c, -s], [s, c]])


def moved_figure(result, target_xy: tuple[float, float], angle_rad: float):
    """The top-down figure of *result*'s crop after the motion of :func:`place_result`."""
    from rampgis.gis.figures import render_figure

    centre, target, rot = _motion(result, target_xy, angle_rad)
    ramp = result.ramp
    xy = ramp.tile.to_crs_xy(ramp.xyz_m)
    return render_figure((xy - centre) @ rot.T + target, ramp.labels)


def place_result(result, target_xy: tuple[float, float], angle_rad: float, *,
                 ramp_id: str, source: str):
    """A copy of *result* rotated by *angle_rad* about its corners' mean and moved to
    *target_xy* (run CRS units); its record names *ramp_id* and *source*."""
    rec = copy.deepcopy(result.record)
    corners = rec.get("corners") or {}
    centre, target, rot = _motion(result, target_xy, angle_rad)
    rec["corners"] = {k: _moved(v, centre, target, rot) for k, v in corners.items()}
    rec["lines"] = {k: [_moved(p, centre, target, rot) for p in ends]
                    for k, ends in (rec.get("lines") or {}).items()}
    rec["ramp_id"] = ramp_id
    rec["source"] = source
    return dataclasses.replace(result, record=rec)


def _grid_corners(n: int, rng: np.random.Generator, block_m: float,
                  extent_m: float) -> tuple[np.ndarray, np.ndarray]:
    """*n* distinct ramp spots (offsets from the centre, m) and facing angles (rad).

    Each intersection of a street grid of *block_m* blocks has four corners; a ramp sits
    8 m from the intersection's centre on the diagonal, facing the intersection.
    """
    k = max(1, int(extent_m // block_m))
    ii, jj = np.meshgrid(np.arange(-k // 2 + 1, k // 2 + 1), np.arange(-k // 2 + 1, k // 2 + 1))
    centres = np.column_stack([ii.ravel(), jj.ravel()]) * block_m
    quad = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    spots = (centres[:, None, :] + quad[None] * 8.0 / math.sqrt(2)).reshape(-1, 2)
    faces = np.tile(np.arctan2(-quad[:, 1], -quad[:, 0]), len(centres))
    if n > len(spots):
        raise InputDataError(f"{n} ramps do not fit {len(spots)} corners of a "
                             f"{extent_m:g} m grid of {block_m:g} m blocks; give a larger "
                             "extent_m")
    pick = rng.choice(len(spots), size=n, replace=False)
    return spots[pick], faces[pick]


def synthetic_inventory(
    path: str | Path,
    *,
    n_ramps: int = 40,
    seed: int = 0,
    crs="EPSG:32610",
    centre_lonlat: tuple[float, float] = DEFAULT_CENTRE_LONLAT,
    block_m: float = 120.0,
    extent_m: float | None = None,
    tile_m: float = 250.0,
    rules: str = "caltrans",
    templates: list | None = None,
    overwrite: bool = True,
) -> Path:
    """Write a rampgis inventory GeoPackage of *n_ramps* measured synthetic ramps.

    Parameters
    ----------
    path : str or Path
        The GeoPackage to write.
    n_ramps : int
        Ramps to place (each at a distinct intersection corner).
    seed : int
        Seed of the placement and of the template each ramp copies.
    crs
        A projected run CRS in metres or feet.
    centre_lonlat : (float, float)
        WGS84 centre of the street grid.
    block_m, extent_m, tile_m : float
        Block size, side of the square area (default: just large enough for
        *n_ramps* at one ramp per two corners) and tile size (one ``tiles`` row each).
    rules : str
        Recorded in the run metadata (the templates are judged with the default rules).
    templates : list of RampResult, optional
        Measured ramps to copy (default: :func:`template_results` of
        :data:`TEMPLATE_SEEDS`, about 10 s).
    overwrite : bool
        Replace an existing file.

    Returns
    -------
    Path
    """
    from rampgis import __version__
    from rampgis.gis.schema import RampRow, TileResult
    from rampgis.gis.write import InventoryWriter
    from rampgis.pipeline.tasks import ramp_id_at

    if n_ramps < 0:
        raise InputDataError(f"n_ramps must be >= 0, got {n_ramps}")
    run_crs = pyproj.CRS.from_user_input(crs)
    if not run_crs.is_projected:
        raise InputDataError(f"{crs!r} is not a projected CRS")
    unit_m = float(run_crs.axis_info[0].unit_conversion_factor)
    cx, cy, cz = grid_origin(run_crs, centre_lonlat)
    if extent_m is None:
        extent_m = block_m * max(2.0, math.ceil(math.sqrt(max(n_ramps, 1) / 2.0)) + 1)
    rng = np.random.default_rng(seed)
    spots_m, faces = _grid_corners(n_ramps, rng, block_m, extent_m)
    if templates is None:
        templates = template_results(run_crs, (cx, cy, cz))
    which = rng.integers(0, len(templates), size=n_ramps)

    tiles: dict[tuple[int, int], list] = {}
    for (dx, dy), face, t in zip(spots_m, faces, which, strict=True):
        x, y = cx + dx / unit_m, cy + dy / unit_m
        key = (int(math.floor(dx / tile_m)), int(math.floor(dy / tile_m)))
        tiles.setdefault(key, []).append((x, y, face, templates[int(t)]))
    meta = {
        "rules": rules, "detector_sha256": None, "segmenter_sha256": None,
        "rampgis_version": __version__,
        "parameters": {"synthetic_inventory": {"n_ramps": n_ramps, "seed": seed,
                                               "block_m": block_m, "extent_m": extent_m,
                                               "centre_lonlat": list(centre_lonlat)}},
        "stages": [{"type": "rampgis.synth.inventory", "n_ramps": n_ramps, "seed": seed},
                   {"type": "rampgis.measure", "rules": rules},
                   {"type": "writers.gpkg", "filename": str(path)}],
    }
    with InventoryWriter(path, crs=run_crs, run_meta=meta, overwrite=overwrite) as writer:
        for (ti, tj), placed in sorted(tiles.items()):
            source = f"synth_{ti:+d}_{tj:+d}.laz"
            rows, dets = [], []
            for k, (x, y, face, res) in enumerate(placed):
                # the template's v axis points +y; turn it to face the intersection
                angle = face - math.pi / 2 + math.pi
                rid = ramp_id_at(x, y, run_crs)
                moved = place_result(res, (x, y), angle, ramp_id=rid, source=source)
                det_id = f"{source}/d{k}"
                rows.append(RampRow(ramp_id=rid, source=source,
                                    detection_score=round(float(rng.uniform(0.6, 0.99)), 3),
                                    result=moved, det_id=det_id,
                                    figure=moved_figure(res, (x, y), angle)))
                xy = [c[:2] for c in moved.record["corners"].values() if c is not None]
                xs, ys = zip(*xy, strict=True)
                dets.append({"det_id": det_id, "score": rows[-1].detection_score,
                             "ramp_id": rid,
                             "geometry": box(min(xs), min(ys), max(xs), max(ys))})
            x0, y0 = cx + ti * tile_m / unit_m, cy + tj * tile_m / unit_m
            foot = box(x0, y0, x0 + tile_m / unit_m, y0 + tile_m / unit_m)
            writer.write_tile(TileResult(
                source=source, n_points=int(2_000_000 + 10_000 * len(placed)),
                footprint=foot, status="done", error=None, elapsed_s=1.0, ramps=rows,
                detections=dets))
    log.info("%s: synthetic inventory of %d ramps in %d tiles", path, n_ramps, len(tiles))
    return Path(path)
