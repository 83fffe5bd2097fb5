"""BEV rasterization speed: the vectorised bincount path vs. straightforward baselines.

Run: ``python bench/bench_bev.py [--tile TILE.laz] [--pixel-m 0.02] [--loop-points N]``

On one tile (default: the synthetic training tile ``data/train/s101/tile_000.laz`` next
to the repository, else a generated ramp scene) it times, in the same process:

* ``render_points`` (one ``bincount`` per band, rampgis's path) on the street-level points;
* the sums alone (``accumulate_bands``) and the same sums with ``np.add.at``;
* a per-point Python loop (on a subset; points/s extrapolated);
* the ground estimate, and the whole streaming ``iter_patches`` (two LAZ reads + ground +
  binning + encoding of 25.6 m patches) against a bare read of the file;
* PDAL ``writers.gdal`` when the ``pdal`` Python bindings import (else "skipped").

and prints points/s and the speed-up over the loop. The three binning methods must give
identical sums; the script says so.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path

import numpy as np

from rampgis.bev.grid import RasterGrid
from rampgis.bev.ground import GroundModel, street_level_mask
from rampgis.bev.patches import iter_patches
from rampgis.bev.render import accumulate_bands, render_points, tile_grid
from rampgis.io import iter_chunks, read_tile, write_tile

DEFAULT_TILE = Path(__file__).resolve().parents[2] / "data" / "train" / "s101" / "tile_000.laz"


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def sums_add_at(grid: RasterGrid, x, y, inten, h):
    """Baseline: per-pixel sums with ``np.add.at``."""
    rows, cols, inside = grid.pixel_index(x, y)
    r, c = rows[inside], cols[inside]
    count = np.zeros(grid.shape, np.int64)
    si = np.zeros(grid.shape)
    sh = np.zeros(grid.shape)
    np.add.at(count, (r, c), 1)
    np.add.at(si, (r, c), inten[inside])
    np.add.at(sh, (r, c), h[inside])
    return count, si, sh


def sums_loop(grid: RasterGrid, x, y, inten, h):
    """Baseline: a per-point Python loop."""
    t = grid.transform  # the same pixel arithmetic as RasterGrid.map_to_pixel
    count = np.zeros(grid.shape, np.int64)
    si = np.zeros(grid.shape)
    sh = np.zeros(grid.shape)
    for xi, yi, ii, hi in zip(x.tolist(), y.tolist(), inten.tolist(), h.tolist(), strict=True):
        c = math.floor((xi - t.c) / t.a)
        r = math.floor((yi - t.f) / t.e)
        if 0 <= r < grid.height and 0 <= c < grid.width:
            count[r, c] += 1
            si[r, c] += ii
            sh[r, c] += hi
    return count, si, sh


def _bincount_sums(grid, x, y, inten, h):
    img = render_points(x, y, grid=grid, intensity=inten, height_m=h, intensity_range=(0, 1))
    return img


def _tile_path(arg: str | None, tmp: Path) -> Path:
    if arg:
        return Path(arg)
    if DEFAULT_TILE.exists():
        return DEFAULT_TILE
    from rampgis.synth.crop import sample_ramp_crop

    crop, _ = sample_ramp_crop(seed=1, density_pts_m2=8000, crs="EPSG:2226")
    path = tmp / "bench_scene.laz"
    write_tile(crop.tile, path)
    return path


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tile", help="LAS/LAZ tile (default: the s101 synthetic tile)")
    ap.add_argument("--pixel-m", type=float, default=0.02, help="pixel edge, metres")
    ap.add_argument("--loop-points", type=int, default=200_000, help="points of the loop run")
    ap.add_argument("--repeat", type=int, default=3, help="best of N for the fast paths")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = _tile_path(args.tile, Path(tmp))
        rows = run(path, args)
    print(f"\ntile: {path}")
    print(f"{'method':<44} {'points':>11} {'seconds':>9} {'points/s':>12} {'vs loop':>9}")
    loop_rate = next(r for m, _, _, r in rows if m.startswith("python loop"))
    for method, n, sec, rate in rows:
        if rate is None:
            print(f"{method:<44} {'':>11} {'':>9} {'skipped':>12}")
            continue
        print(f"{method:<44} {n:>11,} {sec:>9.3f} {rate:>12,.0f} {rate / loop_rate:>8.1f}x")


def run(path: Path, args) -> list[tuple[str, int, float, float | None]]:
    """Time every method; returns ``(method, points, seconds, points_per_s)`` rows."""
    tile, t_read = _timed(read_tile, path)
    ground, t_ground = _timed(GroundModel.from_points, tile.xyz_m)
    h_all = ground.height_above(tile.xyz_m)
    keep = street_level_mask(h_all)
    xy = tile.to_crs_coords(tile.xyz_m[keep])[:, :2]
    x, y, h = xy[:, 0], xy[:, 1], h_all[keep]
    inten = (tile.intensity[keep] if tile.intensity is not None else np.zeros(len(x))).astype(
        np.float64
    )
    grid = tile_grid((x.min(), y.min(), x.max(), y.max()), pixel_size_m=args.pixel_m,
                     unit_m=tile.horizontal_unit_m, crs=tile.crs)
    n = len(x)
    print(f"{len(tile):,} points, {n:,} street level; grid {grid.height} x {grid.width} "
          f"at {args.pixel_m} m")
    rows: list[tuple[str, int, float, float | None]] = []

    best = min(_timed(_bincount_sums, grid, x, y, inten, h)[1] for _ in range(args.repeat))
    rows.append(("render_points (bincount, 3 bands + encode)", n, best, n / best))
    best = min(_timed(accumulate_bands, grid, x, y, intensity=inten, height_m=h)[1]
               for _ in range(args.repeat))
    rows.append(("accumulate_bands (bincount sums only)", n, best, n / best))
    t_at = min(_timed(sums_add_at, grid, x, y, inten, h)[1] for _ in range(args.repeat))
    cnt, si, sh = sums_add_at(grid, x, y, inten, h)
    rows.append(("np.add.at sums (3 arrays)", n, t_at, n / t_at))
    m = min(args.loop_points, n)
    sub = np.random.default_rng(0).choice(n, m, replace=False)
    (lc, lsi, lsh), t_loop = _timed(sums_loop, grid, x[sub], y[sub], inten[sub], h[sub])
    rows.append((f"python loop sums ({m:,}-point subset)", m, t_loop, m / t_loop))

    ref = accumulate_bands(grid, x, y, intensity=inten, height_m=h)
    same = np.array_equal(ref.count, cnt) and np.allclose(ref.intensity_sum, si) and np.allclose(
        ref.height_sum, sh
    )
    sref = accumulate_bands(grid, x[sub], y[sub], intensity=inten[sub], height_m=h[sub])
    same &= np.array_equal(sref.count, lc) and np.allclose(sref.height_sum, lsh)
    print(f"bincount / add.at / loop sums identical: {same}")

    rows.append(("ground estimate (1 m cells, min + median)", len(tile), t_ground,
                 len(tile) / t_ground))
    _, t_bare = _timed(lambda: sum(len(c) for c in iter_chunks(path)))
    rows.append(("bare LAZ read (iter_chunks)", len(tile), t_bare, len(tile) / t_bare))
    patches, t_stream = _timed(lambda: sum(1 for _ in iter_patches(path)))
    rows.append((f"iter_patches streaming ({patches} patches, 2 reads)", len(tile), t_stream,
                 len(tile) / t_stream))
    rows.append(("read_tile (in memory)", len(tile), t_read, len(tile) / t_read))
    rows.append(_pdal_row(path, args.pixel_m / tile.horizontal_unit_m, len(tile)))
    return rows


def _pdal_row(path: Path, resolution: float, n: int):
    try:
        import pdal
    except ImportError:
        print("PDAL writers.gdal: skipped (no pdal Python bindings)")
        return ("PDAL writers.gdal (mean intensity)", n, 0.0, None)
    import json
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        spec = [str(path), {"type": "writers.gdal", "filename": f"{tmp}/out.tif",
                            "resolution": resolution, "dimension": "Intensity",
                            "output_type": "mean"}]
        t0 = time.perf_counter()
        pdal.Pipeline(json.dumps(spec)).execute()
        dt = time.perf_counter() - t0
    return ("PDAL writers.gdal (mean intensity)", n, dt, n / dt)


if __name__ == "__main__":
    main()
