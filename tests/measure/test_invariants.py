"""Geometric invariants of measure_ramp: rigid motions, mirroring, CRS units."""

from __future__ import annotations

import io

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rampgis.io import PointTile, read_tile, write_tile
from rampgis.io.crs import parse_crs
from rampgis.measure import measure_ramp
from rampgis.units import US_SURVEY_FOOT_M

SLOW = settings(max_examples=6, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def _close(a: dict, b: dict, tol_pct: float = 0.01, tol_in: float = 0.02) -> list[str]:
    bad = []
    for k in a:
        if (a[k] is None) != (b[k] is None):
            bad.append(f"{k}: {a[k]} vs {b[k]}")
        elif a[k] is not None and abs(a[k] - b[k]) > (tol_in if k[0] in "CKLMN" else tol_pct):
            bad.append(f"{k}: {a[k]:.4f} vs {b[k]:.4f}")
    return bad


@pytest.fixture(scope="module")
def reference(ramp_maker):
    r = ramp_maker(seed=21, density=900.0)
    return r, measure_ramp(r.xyz, r.corners, labels=r.labels).values


@SLOW
@given(angle=st.floats(0.0, 360.0), dx=st.floats(-5e4, 5e4), dy=st.floats(-5e4, 5e4),
       dz=st.floats(-500.0, 500.0))
def test_rigid_motion_leaves_values_unchanged(reference, angle, dx, dy, dz):
    r, ref_values = reference
    a = np.radians(angle)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    shift = np.array([dx, dy, dz])
    m = measure_ramp(r.xyz @ rot.T + shift, r.corners @ rot.T + shift, labels=r.labels)
    assert _close(ref_values, m.values) == []


@SLOW
@given(angle=st.floats(0.0, 360.0))
def test_mirror_swaps_left_and_right(reference, angle):
    r, ref_values = reference
    a = np.radians(angle)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    flip = np.diag([-1.0, 1.0, 1.0])
    xyz = r.xyz @ flip @ rot.T
    corners = (r.corners @ flip @ rot.T)[[1, 0, 3, 2, 5, 4]]  # P1<->P2, P3<->P4, P5<->P6
    labels = r.labels.copy()
    labels[r.labels == 122], labels[r.labels == 123] = 123, 122
    m = measure_ramp(xyz, corners, labels=labels).values
    swapped = {"D1": "E1", "E1": "D1", "A1": "A3", "A3": "A1", "G1": "G3", "G3": "G1",
               "H1": "H3", "H3": "H1", "J1": "J3", "J3": "J1", "L1": "L3", "L3": "L1"}
    expected = {k: ref_values[swapped.get(k, k)] for k in ref_values}
    same = ("A2", "B1", "B2", "B3", "C1", "C2", "C3", "D1", "E1", "I2", "K2", "F1", "F2")
    assert _close({k: expected[k] for k in same}, {k: m[k] for k in same},
                  tol_pct=0.02, tol_in=0.05) == []
    assert m["D1"] == pytest.approx(ref_values["E1"], abs=0.02)
    assert m["E1"] == pytest.approx(ref_values["D1"], abs=0.02)


@pytest.mark.parametrize("epsg,unit_m", [("EPSG:2226", US_SURVEY_FOOT_M), ("EPSG:32610", 1.0)])
def test_tile_units_do_not_change_values(reference, epsg, unit_m):
    """A tile written in US survey feet (or metres) and read back measures the same."""
    r, ref_values = reference
    origin_crs = np.array([6_100_000.0, 2_050_000.0, 50.0]) * (0.3048 / unit_m)
    tile = PointTile(xyz_m=r.xyz, intensity=None, classification=r.labels,
                     crs=parse_crs(epsg), origin=origin_crs, horizontal_unit_m=unit_m,
                     vertical_unit_m=unit_m, source="mem")
    buf = io.BytesIO()
    buf.name = "ramp.laz"
    write_tile(tile, buf)
    buf.seek(0)
    back = read_tile(buf)
    assert back.horizontal_unit_m == pytest.approx(unit_m)
    corners = back.from_crs_coords(tile.to_crs_coords(r.corners))
    m = measure_ramp(back.xyz_m, corners, labels=back.classification)
    assert _close(ref_values, m.values, tol_pct=0.02, tol_in=0.05) == []
