"""Speed and realism of the synthetic street generator (rampgis.synth).

Speed: tiles, points, seconds (scan / write), points per second, for a 60 m tile with
one pass (the baseline), the same tile driven twice (--second-pass), without the beam
footprint model (its cost) and a 30 m tile, in this process.

Realism: the same measurements on ~6 x 6 m crops around each synthetic ramp and on the
real labeled crops (skipped when the folder is absent): ground density (points/m2, the
median over 0.25 m cells), intensity percentiles of the center ramp (concrete) and of
the road next to the gutter (asphalt), the local noise (std of the residual to a
plane fitted within 15 cm, center ramp), and how bright the visual lines are: the
joint-line contrast (median intensity within 3 cm of the center-ramp / flare boundary
over the median of the center ramp farther than 30 cm from it) and the curb-line
contrast (median intensity of the points on a height step - z spread over 8 cm within
5 cm - over the crop's median).

    python bench/bench_synth.py [--seed 3] [--real DIR] [--quick]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from rampgis.synth.generate import generate_scene
from rampgis.synth.placement import place_obstacles
from rampgis.synth.scanner import ScannerConfig, scan
from rampgis.synth.surfaces import build_street_scene
from rampgis.synth.truth import ramp_truth

DEFAULT_REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real_ramps"
CELL_M = 0.25


# --------------------------------------------------------------------------- realism


def density_pts_m2(xy: np.ndarray) -> float:
    """Median points per m2 over the occupied 0.25 m cells."""
    if len(xy) < 20:
        return float("nan")
    _, counts = np.unique(np.floor(xy / CELL_M).astype(np.int64), axis=0, return_counts=True)
    return float(np.median(counts) / CELL_M**2)


def plane_noise_m(xyz: np.ndarray, rng: np.random.Generator, n: int = 300) -> float:
    """Median std of the residual to planes fitted within 15 cm of random points."""
    if len(xyz) < 50:
        return float("nan")
    tree = cKDTree(xyz[:, :2])
    out = []
    for i in rng.choice(len(xyz), min(n, len(xyz)), replace=False):
        nb = tree.query_ball_point(xyz[i, :2], 0.15)
        if len(nb) < 15:
            continue
        p = xyz[nb]
        a = np.c_[p[:, :2] - p[:, :2].mean(0), np.ones(len(p))]
        coef, *_ = np.linalg.lstsq(a, p[:, 2], rcond=None)
        out.append(np.std(p[:, 2] - a @ coef))
    return float(np.median(out)) if out else float("nan")


def joint_contrast(xy: np.ndarray, cls: np.ndarray, inten: np.ndarray) -> float:
    """Median intensity at the center ramp / flare boundaries over the open center ramp."""
    ramp = cls == 120
    flare = np.isin(cls, (122, 123))
    if ramp.sum() < 200 or flare.sum() < 200:
        return float("nan")
    d_ramp, _ = cKDTree(xy[flare]).query(xy[ramp])
    d_flare, _ = cKDTree(xy[ramp]).query(xy[flare])
    near = np.concatenate([inten[ramp][d_ramp < 0.03], inten[flare][d_flare < 0.03]])
    far = inten[ramp][d_ramp > 0.3]
    if len(near) < 30 or len(far) < 50:
        return float("nan")
    return float(np.median(near) / np.median(far))


def curb_contrast(xyz: np.ndarray, inten: np.ndarray) -> float:
    """Median intensity of points on a height step (curb faces) over the crop median."""
    if len(xyz) < 500:
        return float("nan")
    dist, idx = cKDTree(xyz[:, :2]).query(xyz[:, :2], k=16, distance_upper_bound=0.05)
    z = np.where(np.isfinite(dist), xyz[np.minimum(idx, len(xyz) - 1), 2], np.nan)
    spread = np.nanmax(z, axis=1) - np.nanmin(z, axis=1)
    step = spread > 0.08
    if step.sum() < 50:
        return float("nan")
    return float(np.median(inten[step]) / np.median(inten))


def crop_stats(xyz: np.ndarray, cls: np.ndarray, inten: np.ndarray, rng) -> dict:
    """Realism numbers of one labeled crop (metres, local frame).

    Road = ground below the gutter top and 10 cm under the landing: the same rule on
    real and synthetic crops.
    """
    gut, land, ramp = cls == 125, cls == 124, cls == 120
    if not (gut.any() and land.any() and ramp.sum() > 50):
        return {}
    z_gut = np.percentile(xyz[gut, 2], 90)
    z_land = np.median(xyz[land, 2])
    ground = cls < 120
    road = ground & (xyz[:, 2] < z_gut + 0.02) & (xyz[:, 2] < z_land - 0.10)
    out = {
        "density_ramp": density_pts_m2(xyz[ramp, :2]),
        "density_road": density_pts_m2(xyz[road, :2]) if road.sum() > 50 else np.nan,
        "noise_mm": 1000 * plane_noise_m(xyz[ramp], rng),
        "joint_contrast": joint_contrast(xyz[:, :2], cls, inten.astype(float)),
        "curb_contrast": curb_contrast(xyz, inten.astype(float)),
    }
    for name, m in (("ramp", ramp), ("road", road)):
        pct = np.percentile(inten[m], [10, 50, 90]) if m.sum() > 50 else [np.nan] * 3
        out.update({f"I{q}_{name}": float(v) for q, v in zip((10, 50, 90), pct, strict=True)})
    return out


def real_crop_stats(folder: Path, rng) -> list[dict]:
    import laspy

    from rampgis.io import crs_units

    rows = []
    for path in sorted(folder.glob("*.las")):
        las = laspy.read(path)
        unit = crs_units(las.header.parse_crs()).horizontal_unit_m
        xyz = np.column_stack([las.x, las.y, las.z]) * unit
        xyz -= xyz.min(axis=0)
        st = crop_stats(xyz, np.asarray(las.classification), np.asarray(las.intensity), rng)
        if st:
            rows.append(st)
    return rows


def synthetic_crop_stats(seed: int, cfg: ScannerConfig, rng) -> list[dict]:
    """Crops (the ramp outline's box grown by 1.5 m) of a scanned 60 m scene."""
    scene = build_street_scene(seed)
    obstacles = place_obstacles(scene, np.random.default_rng(seed))
    rows = []
    for design in scene.ramps:
        outline = ramp_truth(design).outline_xy
        (x0, y0), (x1, y1) = outline.min(axis=0) - 1.5, outline.max(axis=0) + 1.5
        res = scan(
            scene,
            cfg,
            rng=np.random.default_rng([seed, len(rows)]),
            bounds_m=(x0, y0, x1, y1),
            obstacles=obstacles,
        )
        ground = res.obstacle_kind == 0
        st = crop_stats(res.xyz_m[ground], res.classification[ground], res.intensity[ground], rng)
        if st:
            rows.append(st)
    return rows


def _summary(rows: list[dict], key: str) -> str:
    vals = np.array([r[key] for r in rows if np.isfinite(r.get(key, np.nan))])
    if len(vals) == 0:
        return "-"
    if "noise" in key or "contrast" in key:
        return f"{np.median(vals):8.2f} [{np.min(vals):.2f}-{np.max(vals):.2f}]"
    return f"{np.median(vals):8.0f} [{np.min(vals):.0f}-{np.max(vals):.0f}]"


# --------------------------------------------------------------------------- speed


def _timed_run(label: str, out: Path, **kw) -> dict:
    t0, c0 = time.perf_counter(), time.process_time()
    res = generate_scene(out, progress=False, **kw)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {
        "run": label,
        "tiles": len(res.tiles),
        "points": res.n_points,
        "wall_s": wall,
        "cpu_s": cpu,
        "scan_s": res.scan_s,
        "write_s": res.write_s,
        "pts_per_s": res.n_points / wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument(
        "--real", type=Path, default=Path(os.environ.get("RAMPGIS_REAL_DATA", DEFAULT_REAL))
    )
    ap.add_argument("--quick", action="store_true", help="skip the second-pass speed run")
    args = ap.parse_args()
    rng = np.random.default_rng(0)

    runs = [("60 m, 1 pass (baseline)", {"tile_size_m": 60.0})]
    if not args.quick:
        runs.append(("60 m, 2 passes", {"tile_size_m": 60.0, "second_pass": True}))
        runs.append(
            ("60 m, no footprint model", {"tile_size_m": 60.0,
                                          "scanner": ScannerConfig(footprint=False)})
        )
    runs.append(("30 m, 1 pass", {"tile_size_m": 30.0}))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, kw) in enumerate(runs):
            rows.append(_timed_run(label, Path(tmp) / str(i), n_tiles=1, seed=args.seed, **kw))
    base = rows[0]["wall_s"]
    print(f"\nGeneration speed (seed {args.seed}, {os.cpu_count()} CPUs)")
    print(
        f"{'run':26s} {'tiles':>5s} {'points':>10s} {'wall s':>7s} {'cpu s':>6s} "
        f"{'scan s':>7s} {'write s':>7s} {'pts/s':>9s} {'x base':>6s}"
    )
    for r in rows:
        print(
            f"{r['run']:26s} {r['tiles']:5d} {r['points']:10,d} {r['wall_s']:7.1f} "
            f"{r['cpu_s']:6.1f} {r['scan_s']:7.1f} {r['write_s']:7.1f} "
            f"{r['pts_per_s']:9,.0f} {r['wall_s'] / base:6.2f}"
        )

    synth = synthetic_crop_stats(args.seed, ScannerConfig(), rng)
    real = real_crop_stats(args.real, rng) if args.real.is_dir() else []
    print(
        f"\nRealism: median [min-max] over crops ({len(synth)} synthetic ramps, "
        f"{len(real)} real crops{'' if real else ': folder absent'})"
    )
    print(f"{'measure':28s} {'synthetic':>22s} {'real':>22s}")
    keys = [
        ("density_ramp", "density ramp pts/m2"),
        ("density_road", "density road pts/m2"),
        ("I10_ramp", "intensity p10 ramp"),
        ("I50_ramp", "intensity p50 ramp"),
        ("I90_ramp", "intensity p90 ramp"),
        ("I10_road", "intensity p10 road"),
        ("I50_road", "intensity p50 road"),
        ("I90_road", "intensity p90 road"),
        ("noise_mm", "plane noise mm (ramp)"),
        ("joint_contrast", "joint-line contrast"),
        ("curb_contrast", "curb-line contrast"),
    ]
    for key, name in keys:
        print(f"{name:28s} {_summary(synth, key):>22s} {_summary(real, key) if real else '-':>22s}")
    for tag, rs in (("synthetic", synth), ("real", real)):
        ratio = [
            r["I50_road"] / r["I50_ramp"] for r in rs if np.isfinite(r.get("I50_road", np.nan))
        ]
        if ratio:
            print(f"asphalt/concrete median intensity ratio, {tag}: {np.median(ratio):.2f}")


if __name__ == "__main__":
    main()
