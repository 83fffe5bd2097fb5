"""Draw docs/synth_vs_real.png: a scanned synthetic tile and ramp next to a real crop.

Left: the whole synthetic 60 m tile, top-down intensity. Middle: one synthetic ramp
(intensity, then labels). Right: a real labeled crop (intensity, then labels), drawn the
same way. The real panels are left out when the crops folder is absent.

    python bench/plot_synth_vs_real.py [--seed 3] [--ramp 0] [--out docs/synth_vs_real.png]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402

from rampgis.synth.placement import place_obstacles  # noqa: E402
from rampgis.synth.scanner import ScannerConfig, scan  # noqa: E402
from rampgis.synth.surfaces import build_street_scene  # noqa: E402
from rampgis.synth.truth import ramp_truth  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REAL = ROOT.parent / "shared" / "data" / "real_ramps"
DEFAULT_CRUMB = "wdlndADA070324_r2_Left_GND_sp_1_12.las"

#: Label colours: ground/other grey, the six components, obstacles.
_CODES = [0, 2, 5, 64, 65, 66, 120, 121, 122, 123, 124, 125]
_COLOURS = [
    "#b0b0b0",
    "#b0b0b0",
    "#3a8f3a",
    "#c05050",
    "#7050c0",
    "#e0a030",
    "#1f77b4",
    "#ffd500",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#17becf",
]


def _label_cmap():
    idx = {c: i for i, c in enumerate(_CODES)}
    cmap = ListedColormap(_COLOURS)
    norm = BoundaryNorm(np.arange(len(_CODES) + 1) - 0.5, len(_CODES))
    return idx, cmap, norm


def _raster(xy, values, cell, how):
    """Top-down raster of *values* (mean or majority per cell), NaN where empty."""
    ij = np.floor((xy - xy.min(axis=0)) / cell).astype(np.int64)
    nx, ny = ij.max(axis=0) + 1
    flat = ij[:, 1] * nx + ij[:, 0]
    count = np.bincount(flat, minlength=nx * ny)
    if how == "mean":
        img = np.bincount(flat, weights=values, minlength=nx * ny) / np.maximum(count, 1)
    else:  # the last point's value per cell (labels are spatially coherent)
        img = np.zeros(nx * ny)
        img[flat] = values
    img = np.where(count > 0, img, np.nan).reshape(ny, nx)
    x0, y0 = xy.min(axis=0)
    return img, (x0, x0 + nx * cell, y0, y0 + ny * cell)


def _intensity(ax, xy, inten, title, cell=0.03):
    img, ext = _raster(xy, inten.astype(float), cell, "mean")
    lo, hi = np.nanpercentile(img, [2, 98])
    ax.imshow(
        img, origin="lower", extent=ext, cmap="gray", vmin=lo, vmax=hi, interpolation="nearest"
    )
    ax.set_facecolor("white")
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def _labels(ax, xy, cls, title, cell=0.03):
    idx, cmap, norm = _label_cmap()
    lut = np.zeros(256)
    for c in np.unique(cls):
        lut[c] = idx.get(int(c), 0)
    img, ext = _raster(xy, lut[cls], cell, "last")
    ax.imshow(img, origin="lower", extent=ext, cmap=cmap, norm=norm, interpolation="nearest")
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def _real_crop(folder: Path, name: str):
    import laspy

    from rampgis.io import crs_units

    path = folder / name
    if not path.exists():
        path = sorted(folder.glob("*.las"))[0]
    las = laspy.read(path)
    unit = crs_units(las.header.parse_crs()).horizontal_unit_m
    xy = np.column_stack([las.x, las.y]) * unit
    xy -= xy.min(axis=0)
    return path.name, xy, np.asarray(las.intensity), np.asarray(las.classification)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--ramp", type=int, default=0, help="index of the synthetic ramp to zoom on")
    ap.add_argument(
        "--real", type=Path, default=Path(os.environ.get("RAMPGIS_REAL_DATA", DEFAULT_REAL))
    )
    ap.add_argument("--crop", default=DEFAULT_CRUMB, help="real crop file name")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "synth_vs_real.png")
    args = ap.parse_args()

    cfg = ScannerConfig()
    scene = build_street_scene(args.seed)
    obstacles = place_obstacles(scene, np.random.default_rng(args.seed))
    tile = scan(scene, cfg, rng=np.random.default_rng(1), obstacles=obstacles)
    keep = slice(None)
    design = scene.ramps[args.ramp % len(scene.ramps)]
    outline = ramp_truth(design).outline_xy
    centre = 0.5 * (outline.min(axis=0) + outline.max(axis=0))
    half = 3.3
    box = (centre[0] - half, centre[1] - half, centre[0] + half, centre[1] + half)
    crop = scan(scene, cfg, rng=np.random.default_rng(3), bounds_m=box, obstacles=obstacles)
    cxy = crop.xyz_m[:, :2] - np.array(box[:2])

    have_real = args.real.is_dir() and any(args.real.glob("*.las"))
    ncols = 5 if have_real else 3
    fig = plt.figure(figsize=(4.2 * ncols, 8.4))
    grid = fig.add_gridspec(2, ncols)
    ax = fig.add_subplot(grid[:, 0])
    _intensity(
        ax,
        tile.xyz_m[keep, :2],
        tile.intensity[keep],
        f"synthetic tile, seed {args.seed} ({len(tile):,} points)",
        cell=0.15,
    )
    ax.plot(*np.vstack([outline, outline[:1]]).T, color="red", lw=0.8)
    ax.set_xlabel("m", fontsize=8)
    _intensity(
        fig.add_subplot(grid[0, 1:3] if not have_real else grid[0, 1]),
        cxy,
        crop.intensity,
        f"synthetic ramp {design.ramp_id}: intensity",
    )
    _labels(
        fig.add_subplot(grid[1, 1:3] if not have_real else grid[1, 1]),
        cxy,
        crop.classification,
        "synthetic ramp: labels",
    )
    if have_real:
        name, rxy, rint, rcls = _real_crop(args.real, args.crop)
        _intensity(fig.add_subplot(grid[0, 2]), rxy, rint, f"real crop {name[:24]}: intensity")
        _labels(fig.add_subplot(grid[1, 2]), rxy, rcls, "real crop: labels")
        # a second real crop for the spread of densities
        name2, rxy2, rint2, rcls2 = _real_crop(args.real, "ChicoADA144_r8_Right_GND_0.las")
        _intensity(fig.add_subplot(grid[0, 3]), rxy2, rint2, f"real crop {name2[:24]}: intensity")
        _labels(fig.add_subplot(grid[1, 3]), rxy2, rcls2, "real crop: labels")
        # the synthetic crop without obstacles, like the ground-only real crops
        ground = crop.obstacle_kind == 0
        _intensity(
            fig.add_subplot(grid[0, 4]),
            cxy[ground],
            crop.intensity[ground],
            "synthetic ramp, ground only",
        )
        _labels(
            fig.add_subplot(grid[1, 4]),
            cxy[ground],
            crop.classification[ground],
            "synthetic ramp, ground only: labels",
        )
    idx, cmap, norm = _label_cmap()
    handles = [
        plt.Line2D([], [], marker="s", ls="", color=_COLOURS[idx[c]], label=str(c))
        for c in (2, 5, 64, 65, 66, 120, 121, 122, 123, 124, 125)
    ]
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=11,
        fontsize=8,
        frameon=False,
        title="classification: 2 ground, 5 tree, 64 car, 65 pole, 66 pedestrian, "
        "120-125 ramp components",
        title_fontsize=8,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
