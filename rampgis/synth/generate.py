"""Write synthetic street tiles: scanned LAZ (labeled and unlabeled), truth GPKG, JSON.

:func:`generate_scene` builds a street scene from a seed, places obstacles, scans every
tile with the simulated mobile mapping system and writes, into one folder:

* ``tile_000.laz`` ... : the scan of each tile, classification carrying the ramp
  component codes 120-125 (ground 2, trees 5, cars 64, poles 65, pedestrians 66);
* ``tile_000_unlabeled.laz`` ... : the same points as a user has them, ramp codes
  replaced by 2 (ground) and the obstacle codes 64-66 by 1 (unclassified);
* ``truth.gpkg``, layer ``truth_ramps``: one polygon per ramp (outline
  P5-P4-P3-P6-P2-P1) with its designed form values, GeoPackage 1.3;
* ``ramps.json``: the scene, CRS mapping, scanner and every ramp's design parameters;
* ``crops/<ramp_id>.laz``: one labeled crop per ramp, cut from its tile's scan like the
  real annotated crops (a square of at least 20 ft around the ramp, its landing, gutter
  and road lines), ready for ``rampgis measure``.

Scene metres map to the output CRS through a fixed false origin per CRS
(:func:`false_origin`) and the CRS's linear unit, so a feet and a metre run with the same
seed describe the same ground. The same seed gives byte-identical files: the LAS
creation date is fixed (:data:`LAS_CREATION_DATE`) and the GeoPackage timestamps are
pinned with GDAL's ``OGR_CURRENT_DATE``.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import logging
import math
import os
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pyproj

from rampgis import __version__
from rampgis.errors import CRSError, InputDataError, OutputError
from rampgis.io import PointTile, crs_units, parse_crs, write_tile
from rampgis.synth.obstacles import OBSTACLE_CLASS, ObstacleKind
from rampgis.synth.placement import ObstacleLayout, place_obstacles
from rampgis.synth.scanner import ScannerConfig, ScanResult, scan

__all__ = [
    "MAX_TILES",
    "LAS_CREATION_DATE",
    "GenerateResult",
    "false_origin",
    "unlabeled_classification",
    "crop_box_m",
    "generate_scene",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Most tiles one call writes (a 20 x 20 block of 60 m tiles).
MAX_TILES = 400
#: Creation date written into every LAS header (files must not depend on the day).
LAS_CREATION_DATE = _dt.date(2025, 1, 1)
#: Fixed GeoPackage timestamp (``gpkg_contents.last_change``).
GPKG_TIMESTAMP = "2025-01-01T00:00:00.000Z"
#: Smallest edge of a ramp crop (20 ft, the size of the real annotated crops).
CROP_MIN_EDGE_M = 6.096
#: Margin around a ramp's outline and reference lines in its crop.
CROP_MARGIN_M = 0.75
#: Where the scene sits on Earth: Sacramento, CA (inside California zone II and UTM 10N);
#: CRSs whose area of use does not contain it use the centre of their area of use.
ANCHOR_LON_LAT = (-121.49, 38.58)
#: Elevation of the scene's z = 0, metres.
ANCHOR_ELEVATION_M = 15.0
_TILE_SIZE_RANGE_M = (10.0, 300.0)
_RAMP_CODES = np.arange(120, 126)


@dataclass(frozen=True)
class GenerateResult:
    """What :func:`generate_scene` wrote.

    Attributes
    ----------
    out_dir : Path
    tiles, unlabeled_tiles : list of Path
        Labeled and unlabeled LAZ, one per tile.
    truth_gpkg, ramps_json : Path
    crs : pyproj.CRS
    origin : (3,) ndarray
        CRS coordinates of scene (0, 0, 0).
    n_points : int
        Points over all tiles.
    n_ramps : int
    scan_s, write_s : float
        Seconds spent scanning and writing.
    points_per_tile : list of int
    crops : list of Path
        One labeled crop per ramp (``crops/<ramp_id>.laz``).
    """

    out_dir: Path
    tiles: list[Path]
    unlabeled_tiles: list[Path]
    truth_gpkg: Path
    ramps_json: Path
    crs: pyproj.CRS
    origin: np.ndarray
    n_points: int
    n_ramps: int
    scan_s: float
    write_s: float
    points_per_tile: list[int] = field(default_factory=list)
    crops: list[Path] = field(default_factory=list)


# --------------------------------------------------------------------------- CRS


def _check_projected(crs: pyproj.CRS, what: str) -> None:
    horiz = crs
    if crs.is_compound:
        subs = [s for s in crs.sub_crs_list if not s.is_vertical]
        horiz = subs[0] if subs else crs
    if not horiz.is_projected:
        kind = "geographic (degrees)" if horiz.is_geographic else "not a projected CRS"
        raise CRSError(
            f"{what}: {crs.name!r} is {kind}; give a projected CRS in feet or metres, "
            "e.g. EPSG:2226 (California zone II, US survey feet) or EPSG:32610 (UTM 10N)"
        )


def false_origin(crs: pyproj.CRS) -> np.ndarray:
    """CRS coordinates (x, y, z) of the scene origin: a fixed place per CRS.

    The origin is :data:`ANCHOR_LON_LAT` when the CRS's area of use contains it, else
    the centre of the area of use, projected and rounded to 1000 CRS units; z is
    :data:`ANCHOR_ELEVATION_M` in the CRS's vertical unit.

    >>> false_origin(parse_crs("EPSG:2226")).tolist()
    [6707000.0, 1973000.0, 49.0]
    >>> false_origin(parse_crs("EPSG:32610")).tolist()
    [632000.0, 4271000.0, 15.0]
    """
    _check_projected(crs, "CRS")
    lon, lat = ANCHOR_LON_LAT
    area = crs.area_of_use
    if area is not None and not (area.west <= lon <= area.east and area.south <= lat <= area.north):
        lon, lat = 0.5 * (area.west + area.east), 0.5 * (area.south + area.north)
    to_crs = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    x, y = to_crs.transform(lon, lat)[:2]
    if not (math.isfinite(x) and math.isfinite(y)):
        raise CRSError(f"CRS {crs.name!r}: cannot place the synthetic scene in it")
    units = crs_units(crs, warn=False)
    z = round(ANCHOR_ELEVATION_M / units.vertical_unit_m)
    return np.array([round(x, -3), round(y, -3), float(z)])


def unlabeled_classification(classification: np.ndarray) -> np.ndarray:
    """The classification a user's cloud would carry: ramp codes -> 2, obstacles -> 1.

    >>> unlabeled_classification(np.array([2, 120, 125, 5, 64], np.uint8)).tolist()
    [2, 2, 2, 5, 1]
    """
    out = np.asarray(classification, dtype=np.uint8).copy()
    out[np.isin(out, _RAMP_CODES)] = 2
    user = [OBSTACLE_CLASS[k] for k in ObstacleKind if OBSTACLE_CLASS[k] >= 64]
    out[np.isin(out, user)] = 1
    return out


# --------------------------------------------------------------------------- checks


def _check_out_dir(out_dir: Path) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir}: exists and is not a folder; give a folder for the tiles")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out_dir, prefix=".rampgis-write-test-")
        os.close(fd)
        os.remove(probe)
    except OSError as exc:
        raise OutputError(
            f"{out_dir}: cannot write there ({exc.strerror or exc}); choose a writable folder"
        ) from exc


def _check_inputs(n_tiles, seed, tile_size_m, rotation_deg) -> None:
    if isinstance(n_tiles, bool) or not isinstance(n_tiles, int | np.integer):
        raise InputDataError(f"--tiles must be a whole number, got {n_tiles!r}")
    if not 1 <= n_tiles <= MAX_TILES:
        raise InputDataError(f"--tiles must be between 1 and {MAX_TILES}, got {n_tiles}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputDataError(f"--seed must be a non-negative whole number, got {seed!r}")
    lo, hi = _TILE_SIZE_RANGE_M
    if not (
        isinstance(tile_size_m, int | float)
        and math.isfinite(tile_size_m)
        and lo <= tile_size_m <= hi
    ):
        raise InputDataError(
            f"--tile-size must be between {lo:g} and {hi:g} m, got {tile_size_m!r}"
        )
    if rotation_deg is not None and not (
        isinstance(rotation_deg, int | float) and math.isfinite(rotation_deg)
    ):
        raise InputDataError(f"--rotation must be a finite angle in degrees, got {rotation_deg!r}")


# --------------------------------------------------------------------------- writing


def _las_bytes(tile: PointTile, name: str) -> bytes:
    """LAZ bytes of *tile* with the creation date pinned to :data:`LAS_CREATION_DATE`."""
    buf = io.BytesIO()
    buf.name = name
    write_tile(tile, buf, creation_date=LAS_CREATION_DATE)
    return buf.getvalue()


def _write_bytes(path: Path, data: bytes) -> None:
    try:
        path.write_bytes(data)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from exc


def _point_tile(res: ScanResult, classification, crs, origin, units, name) -> PointTile:
    return PointTile(
        xyz_m=res.xyz_m,
        intensity=res.intensity,
        classification=classification,
        crs=crs,
        origin=origin,
        horizontal_unit_m=units.horizontal_unit_m,
        vertical_unit_m=units.vertical_unit_m,
        source=name,
    )


def _truth_frame(scene, crs, origin, units, tile_of):
    """GeoDataFrame of the ramp truths in the output CRS, and the JSON ramp records."""
    import geopandas as gpd
    from shapely.geometry import Polygon

    from rampgis.synth.design import to_params_json
    from rampgis.synth.truth import CORNER_NAMES, ramp_truth

    scale = np.array([units.horizontal_unit_m] * 2 + [units.vertical_unit_m])
    rows, geoms, records = [], [], []
    for design in scene.ramps:
        tr = ramp_truth(design)
        row: dict = {"ramp_id": tr.ramp_id, "kind": design.kind, "tile": tile_of(design)}
        row.update({k: (None if v is None else float(v)) for k, v in tr.values.items()})
        row["compliant"] = bool(tr.compliant)
        row["status"] = tr.verdict.status
        row["failed_features"] = ",".join(tr.verdict.failed_features)
        corners = {}
        for name in CORNER_NAMES:
            c = np.asarray(tr.corners[name], dtype=float) / scale + origin
            corners[name] = [round(float(v), 6) for v in c]
            for axis, val in zip("xyz", c, strict=True):
                row[f"{name}{axis}"] = float(val)
        params = to_params_json(design)
        row["params_json"] = json.dumps(params, sort_keys=True)
        outline = np.asarray(tr.outline_xy, dtype=float) / scale[:2] + origin[:2]
        geoms.append(Polygon(outline))
        rows.append(row)
        records.append(
            {
                "ramp_id": tr.ramp_id,
                "tile": row["tile"],
                "kind": design.kind,
                "compliant": row["compliant"],
                "status": row["status"],
                "values": {k: row[k] for k in tr.values},
                "corners": corners,
                "params": params,
            }
        )
    frame = gpd.GeoDataFrame(rows, geometry=geoms, crs=crs)
    return frame, records


def crop_box_m(truth, *, margin_m: float = CROP_MARGIN_M) -> tuple[float, float, float, float]:
    """Scene-metre box of a ramp's crop: its outline and every reference line, grown by
    *margin_m*, widened to a square of at least :data:`CROP_MIN_EDGE_M` about its centre."""
    pts = [np.asarray(truth.outline_xy, dtype=float)]
    pts += [np.asarray(v, dtype=float)[:, :2] for v in truth.lines.values()]
    xy = np.concatenate(pts)
    lo, hi = xy.min(axis=0) - margin_m, xy.max(axis=0) + margin_m
    centre, half = (lo + hi) / 2.0, max((hi - lo).max(), CROP_MIN_EDGE_M) / 2.0
    return (centre[0] - half, centre[1] - half, centre[0] + half, centre[1] + half)


def _write_crops(res: ScanResult, truths, crs, origin, units, crop_dir: Path) -> list[Path]:
    """Cut each ramp's labeled crop out of a tile's scan and write it."""
    paths = []
    for tr in truths:
        xmin, ymin, xmax, ymax = crop_box_m(tr)
        xy = res.xyz_m[:, :2]
        keep = (xy[:, 0] >= xmin) & (xy[:, 0] <= xmax) & (xy[:, 1] >= ymin) & (xy[:, 1] <= ymax)
        part = res.subset(keep)
        path = crop_dir / f"{tr.ramp_id}.laz"
        tile = _point_tile(part, part.classification, crs, origin, units, path.name)
        _write_bytes(path, _las_bytes(tile, path.name))
        paths.append(path)
    return paths


def _write_gpkg(frame, path: Path) -> None:
    import pyogrio

    if path.exists():
        path.unlink()
    before = pyogrio.get_gdal_config_option("OGR_CURRENT_DATE")
    pyogrio.set_gdal_config_options({"OGR_CURRENT_DATE": GPKG_TIMESTAMP})
    try:
        frame.to_file(path, layer="truth_ramps", driver="GPKG", engine="pyogrio", VERSION="1.3")
    except Exception as exc:  # pyogrio/GDAL raise their own error types
        raise OutputError(f"{path}: cannot write the truth GeoPackage ({exc})") from exc
    finally:
        pyogrio.set_gdal_config_options({"OGR_CURRENT_DATE": before})


# --------------------------------------------------------------------------- main


def generate_scene(
    out_dir: str | os.PathLike,
    *,
    n_tiles: int,
    seed: int,
    crs: str | int | pyproj.CRS = "EPSG:2226",
    tile_size_m: float = 60.0,
    rotation_deg: float | None = None,
    second_pass: bool = False,
    progress: bool = True,
    scanner: ScannerConfig | None = None,
    style: str = "suburban",
    obstacle_layout: ObstacleLayout | None = None,
    intensity: bool = True,
    world: str | None = None,
) -> GenerateResult:
    """Generate a scanned synthetic street of *n_tiles* tiles into *out_dir*.

    Every input is checked before any work starts.

    Parameters
    ----------
    out_dir
        Folder for the files (created if missing; existing files of the same names are
        replaced).
    n_tiles
        Number of tiles, 1 to :data:`MAX_TILES`.
    seed
        Seed of the scene, obstacles and scan; the same seed gives the same bytes.
    crs
        Projected output CRS (feet or metres), e.g. ``"EPSG:2226"`` or ``"EPSG:32610"``.
    tile_size_m
        Tile edge, metres.
    rotation_deg
        Street grid rotation; ``None`` lets the seed choose.
    second_pass
        Drive every street twice (opposite directions).
    progress
        Show a tqdm progress bar over the tiles.
    scanner
        Scanner parameters (default :class:`ScannerConfig`); ``second_pass`` overrides
        its field of the same name.
    style
        Street style (:data:`rampgis.synth.features.STREET_STYLES`).
    obstacle_layout
        Obstacle densities (default :class:`~rampgis.synth.placement.ObstacleLayout`).
    intensity
        False writes every intensity as 0 (a file without intensity).
    world
        Name of the world the settings were drawn from, recorded in ``ramps.json``.

    Raises
    ------
    CRSError
        Unknown, geographic or non-projected CRS.
    InputDataError
        Bad tile count, seed, tile size or rotation.
    OutputError
        The folder cannot be created or written.
    """
    _check_inputs(n_tiles, seed, tile_size_m, rotation_deg)
    the_crs = parse_crs(crs, what="--crs")
    _check_projected(the_crs, "--crs")
    units = crs_units(the_crs, source="--crs")
    origin = false_origin(the_crs)
    out = Path(out_dir)
    _check_out_dir(out)
    cfg = (scanner or ScannerConfig()).with_(second_pass=bool(second_pass))

    from tqdm.auto import tqdm

    from rampgis.synth.surfaces import build_street_scene

    t0 = time.perf_counter()
    scene = build_street_scene(
        int(seed), n_tiles=int(n_tiles), tile_size_m=float(tile_size_m),
        rotation_deg=rotation_deg, style=style,
    )
    seq = np.random.SeedSequence([int(seed), 0x5CA7])
    obs_seq, *tile_seqs = seq.spawn(1 + len(scene.tiles))
    obstacles = place_obstacles(scene, np.random.default_rng(obs_seq), obstacle_layout)
    scan_s = time.perf_counter() - t0
    write_s = 0.0
    tiles, unlabeled, counts, crops = [], [], [], []
    from rampgis.synth.truth import ramp_truth

    truths = [ramp_truth(d) for d in scene.ramps]
    crop_dir = out / "crops"
    _check_out_dir(crop_dir)
    bar = tqdm(scene.tiles, desc="synth tiles", unit="tile", disable=not progress)
    for i, bounds in enumerate(bar):
        t1 = time.perf_counter()
        res = scan(
            scene,
            cfg,
            rng=np.random.default_rng(tile_seqs[i]),
            bounds_m=bounds,
            obstacles=obstacles,
        )
        if not intensity:
            res.intensity = np.zeros_like(res.intensity)
        t2 = time.perf_counter()
        labeled_path = out / f"tile_{i:03d}.laz"
        unlabeled_path = out / f"tile_{i:03d}_unlabeled.laz"
        for path, cls in (
            (labeled_path, res.classification),
            (unlabeled_path, unlabeled_classification(res.classification)),
        ):
            tile = _point_tile(res, cls, the_crs, origin, units, path.name)
            _write_bytes(path, _las_bytes(tile, path.name))
        xmin, ymin, xmax, ymax = bounds
        mine = [
            tr
            for tr in truths
            if xmin <= tr.design.origin_xy_m[0] < xmax and ymin <= tr.design.origin_xy_m[1] < ymax
        ]
        crops += _write_crops(res, mine, the_crs, origin, units, crop_dir)
        t3 = time.perf_counter()
        scan_s += t2 - t1
        write_s += t3 - t2
        tiles.append(labeled_path)
        unlabeled.append(unlabeled_path)
        counts.append(len(res))
        bar.set_postfix(points=len(res))
        log.info(
            "%s: %d points (scan %.1fs, write %.1fs)", labeled_path, len(res), t2 - t1, t3 - t2
        )

    t4 = time.perf_counter()

    def tile_of(design) -> str:
        x, y = design.origin_xy_m
        for i, (xmin, ymin, xmax, ymax) in enumerate(scene.tiles):
            if xmin <= x < xmax and ymin <= y < ymax:
                return tiles[i].name
        return ""

    frame, records = _truth_frame(scene, the_crs, origin, units, tile_of)
    truth_path = out / "truth.gpkg"
    _write_gpkg(frame, truth_path)
    meta = {
        "generator": f"rampgis {__version__}",
        "seed": int(seed),
        "crs": the_crs.to_string(),
        "crs_origin": origin.tolist(),
        "horizontal_unit_m": units.horizontal_unit_m,
        "vertical_unit_m": units.vertical_unit_m,
        "scene": {
            "n_tiles": int(n_tiles),
            "tile_size_m": float(tile_size_m),
            "rotation_deg": float(scene.rotation_deg),
            "bounds_m": [float(v) for v in scene.bounds_m],
            "tiles": [
                {"file": tiles[i].name, "bounds_m": [float(v) for v in b], "n_points": counts[i]}
                for i, b in enumerate(scene.tiles)
            ],
        },
        "world": world,
        "style": getattr(scene, "style", style),
        "intensity": bool(intensity),
        "scanner": asdict(cfg),
        "obstacles": {
            k.name.lower(): sum(1 for o in obstacles if o.kind == k) for k in ObstacleKind
        }
        | {"building": len(getattr(scene, "buildings", ()))},
        "ramps": records,
    }
    json_path = out / "ramps.json"
    _write_bytes(json_path, (json.dumps(meta, indent=1) + "\n").encode())
    write_s += time.perf_counter() - t4
    return GenerateResult(
        out_dir=out,
        tiles=tiles,
        unlabeled_tiles=unlabeled,
        truth_gpkg=truth_path,
        ramps_json=json_path,
        crs=the_crs,
        origin=origin,
        n_points=int(sum(counts)),
        n_ramps=len(scene.ramps),
        scan_s=scan_s,
        write_s=write_s,
        points_per_tile=counts,
        crops=crops,
    )
