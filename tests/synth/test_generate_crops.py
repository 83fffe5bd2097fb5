"""Per-ramp crops written by generate_scene: one per ramp, labeled, readable, measurable."""

import numpy as np
import pytest

from rampgis.io import read_tile
from rampgis.ramp import LabeledRamp
from rampgis.synth.generate import CROP_MIN_EDGE_M, crop_box_m, generate_scene
from rampgis.synth.scanner import ScannerConfig
from rampgis.synth.surfaces import build_street_scene
from rampgis.synth.truth import ramp_truth

CHEAP = ScannerConfig(profile_rate_hz=40.0, angular_step_deg=0.3)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return generate_scene(
        tmp_path_factory.mktemp("crops"),
        n_tiles=1,
        seed=5,
        crs="EPSG:32610",
        tile_size_m=40.0,
        progress=False,
        scanner=CHEAP,
    )


def test_one_crop_per_ramp_with_its_labels(run):
    assert len(run.crops) == run.n_ramps > 0
    assert sorted(p.parent.name for p in run.crops) == ["crops"] * run.n_ramps
    for path in run.crops:
        tile = read_tile(path)
        ramp = LabeledRamp.from_tile(tile)  # raises when no component codes
        codes = set(np.unique(ramp.labels).tolist())
        assert {120, 122, 123} <= codes, path.name
        ext = tile.xyz_m.max(axis=0) - tile.xyz_m.min(axis=0)
        assert ext[0] <= CROP_MIN_EDGE_M * 3 and ext[1] <= CROP_MIN_EDGE_M * 3


def test_crop_box_holds_outline_and_lines():
    scene = build_street_scene(11, n_tiles=1, tile_size_m=60.0, rotation_deg=20.0)
    for design in scene.ramps:
        tr = ramp_truth(design)
        xmin, ymin, xmax, ymax = crop_box_m(tr)
        assert xmax - xmin >= CROP_MIN_EDGE_M - 1e-9
        assert np.isclose(xmax - xmin, ymax - ymin)
        pts = np.concatenate([tr.outline_xy] + [v[:, :2] for v in tr.lines.values()])
        assert (pts[:, 0] > xmin).all() and (pts[:, 0] < xmax).all()
        assert (pts[:, 1] > ymin).all() and (pts[:, 1] < ymax).all()
