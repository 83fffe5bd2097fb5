"""Test data made with the library, run by the library's Python (never by QGIS's).

``python make_data.py inventory OUT.gpkg`` writes a synthetic inventory of 20 ramps;
``python make_data.py tile OUT_DIR`` writes ``OUT_DIR/tiles/tile_000.laz``: one 40 m
synthetic tile, labeled (component codes in its classification) and trimmed to 4.5 m
around its ramps so ``rampgis assess --labels-from-classification`` takes seconds.
"""

from __future__ import annotations

import sys
from pathlib import Path

#: Template ramps (seed, density): compliant, review, non-compliant on A+E, A+C+K+M, B and
#: F, and one too sparse for QC: every status and several failed features, in half the
#: time of the library's full template set.
TEMPLATES = ((19, 1500.0), (1, 1500.0), (2, 1500.0), (10, 1500.0), (17, 1500.0),
             (26, 1500.0), (5, 40.0))
CRS = "EPSG:32610"


def inventory(out: Path) -> None:
    """20 ramps around Davis, CA (``rampgis.synth.inventory``)."""
    import pyproj

    from rampgis.synth.inventory import DEFAULT_CENTRE_LONLAT, synthetic_inventory, template_results

    crs = pyproj.CRS.from_user_input(CRS)
    cx, cy = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(
        *DEFAULT_CENTRE_LONLAT)
    templates = template_results(crs, (cx, cy, 15.0), TEMPLATES)
    synthetic_inventory(out, n_ramps=20, seed=0, crs=crs, templates=templates)


def tile(base: Path) -> None:
    """One small labeled tile with its ramps."""
    import geopandas as gpd
    import numpy as np

    from rampgis.io import read_tile, write_tile
    from rampgis.synth.generate import generate_scene

    res = generate_scene(base / "synth", n_tiles=1, seed=0, tile_size_m=40.0, progress=False)
    truth = gpd.read_file(res.truth_gpkg, layer="truth_ramps")
    t = read_tile(res.tiles[0])
    xy = t.to_crs_coords(t.xyz_m)[:, :2]
    margin = 4.5 / t.horizontal_unit_m
    keep = np.zeros(len(xy), dtype=bool)
    for xmin, ymin, xmax, ymax in truth.geometry.bounds.itertuples(index=False, name=None):
        keep |= ((xy[:, 0] >= xmin - margin) & (xy[:, 0] <= xmax + margin)
                 & (xy[:, 1] >= ymin - margin) & (xy[:, 1] <= ymax + margin))
    (base / "tiles").mkdir(parents=True, exist_ok=True)
    write_tile(t.subset(keep), base / "tiles" / "tile_000.laz")
    (base / "n_truth.txt").write_text(str(len(truth)))


if __name__ == "__main__":
    what, where = sys.argv[1], Path(sys.argv[2])
    {"inventory": inventory, "tile": tile}[what](where)
