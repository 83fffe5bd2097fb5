"""Another scanner's look as an augmentation: scan patterns and density fields."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.detect.augment import (
    AugmentConfig,
    PatchSums,
    ScanPattern,
    cut_patch,
    density_field,
    encode_patch,
    random_scan_pattern,
)
from rampgis.detect.sampler import PatchSampler

from .conftest import TINY_SAMPLER, toy_fine


def _period_along(keep: np.ndarray, step_m: float) -> float:
    """Mean distance between the starts of the kept runs along a 1-D line."""
    starts = np.flatnonzero(keep[1:] & ~keep[:-1])
    return float(np.diff(starts).mean() * step_m)


def test_profiles_are_spaced_and_filled_as_asked():
    p = ScanPattern("profiles", spacing_m=0.4, duty=0.3, angle_rad=0.0)
    x = np.arange(0, 40, 0.001)
    keep = p.keep(x, np.zeros_like(x))
    assert _period_along(keep, 0.001) == pytest.approx(0.4, rel=0.01)
    assert keep.mean() == pytest.approx(0.3, abs=0.01)
    # across the profiles' direction nothing changes
    assert p.keep(np.full(100, 0.05), np.linspace(0, 10, 100)).all()
    assert not p.keep(np.full(100, 0.2), np.linspace(0, 10, 100)).any()


def test_rings_widen_with_range_like_a_spinning_head():
    p = ScanPattern("rings", spacing_m=0.3, duty=0.5, origin_xy=(0.0, 0.0), ref_range_m=10.0)
    r = np.arange(0.0, 40.0, 0.0005)
    keep = p.keep(r, np.zeros_like(r))
    near = _period_along(keep[(r > 9) & (r < 11)], 0.0005)
    far = _period_along(keep[(r > 19) & (r < 21)], 0.0005)
    assert near == pytest.approx(0.3, rel=0.05)
    assert far == pytest.approx(0.6, rel=0.05)  # twice the range, twice the spacing
    # a ring is a circle: the same keep at the same range in every direction
    ang = np.linspace(0, 2 * np.pi, 50)
    for rad in (7.31, 7.52, 12.1):
        k = p.keep(rad * np.cos(ang), rad * np.sin(ang))
        assert k.all() or not k.any()
    with pytest.raises(ValueError, match="rings or profiles"):
        ScanPattern("spiral", 0.3, 0.5).keep(r, r)


def test_pattern_thins_the_points_and_keeps_the_ramp_whole(rng):
    fine = toy_fine(rng, n_ramps=1)
    xs, ys = fine.instance_pixels(1)
    centre = (float(xs.mean()), float(ys.mean()))
    kw = dict(patch_px=64, pixel_m=0.2)
    plain = cut_patch(fine, centre, 0.4, False, rng=np.random.default_rng(1), **kw)
    pat = ScanPattern("profiles", spacing_m=0.5, duty=0.4, angle_rad=0.7)
    ringed = cut_patch(fine, centre, 0.4, False, rng=np.random.default_rng(1), pattern=pat, **kw)
    assert ringed.count.sum() == pytest.approx(0.4 * plain.count.sum(), rel=0.1)
    # 0.5 m apart at 0.2 m pixels: some pixels hold no point at all now
    assert (ringed.count == 0).mean() > (plain.count == 0).mean() + 0.2
    np.testing.assert_allclose(ringed.boxes, plain.boxes)
    np.testing.assert_array_equal(ringed.mask, plain.mask)
    # the points kept carry their own sums: a pixel's mean height is that of the fine
    # pixels it kept (1 cm noise on the toy street, 12 cm ramps)
    both = (ringed.count > 0) & (plain.count > 0)
    h_plain = plain.h_sum[both] / plain.count[both]
    h_ring = ringed.h_sum[both] / ringed.count[both]
    assert np.median(np.abs(h_plain - h_ring)) < 0.015
    assert h_ring.min() > -0.06 and h_ring.max() < 0.18


def test_density_field_changes_density_not_means():
    f = density_field((128, 128), np.random.default_rng(3), sigma=0.6, length_px=10.0)
    assert np.log(f).std() == pytest.approx(0.6, rel=1e-6)
    # smooth: neighbours nearly equal, far pixels independent
    lf = np.log(f)
    assert np.corrcoef(lf[:, :-1].ravel(), lf[:, 1:].ravel())[0, 1] > 0.95
    assert abs(np.corrcoef(lf[:, :64].ravel(), lf[:, 64:].ravel())[0, 1]) < 0.5

    rng = np.random.default_rng(0)
    count = rng.integers(5, 40, (64, 64)).astype(float)
    ps = PatchSums(count, 0.5 * count, 0.1 * count, np.zeros((64, 64), bool))
    base = replace(AugmentConfig(), max_occluders=0, height_offset_m=0.0,
                   intensity_lo_range=(0.0, 0.0), intensity_hi_range=(1.0, 1.0),
                   gamma_range=(1.0, 1.0))
    off = encode_patch(ps, np.random.default_rng(5), pixel_m=0.2, aug=base)
    on = encode_patch(ps, np.random.default_rng(5), pixel_m=0.2,
                      aug=replace(base, p_density_field=1.0, density_field_sigma=(0.7, 0.7)))
    k = {"intensity": 0, "height": 1, "density": 2}
    assert np.abs(on.image[k["density"]].astype(int) - off.image[k["density"]]).mean() > 3
    occupied = on.image[k["density"]] > 0
    for band in ("intensity", "height"):
        d = on.image[k[band]].astype(int) - off.image[k[band]]
        assert np.abs(d[occupied]).max() <= 1, band


def test_pattern_probability_and_reproducibility(toy_sources):
    centre = (3.0, 4.0)
    aug = AugmentConfig()  # the shipped recipe: no pattern, no randomness drawn for it
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    assert random_scan_pattern(rng, centre, aug) is None
    assert rng.bit_generator.state == state
    drawn = [random_scan_pattern(np.random.default_rng(s), centre,
                                 replace(aug, p_scan_pattern=0.5)) for s in range(400)]
    kinds = [p.kind for p in drawn if p is not None]
    assert 0.4 < len(kinds) / 400 < 0.6
    assert 0.35 < kinds.count("rings") / len(kinds) < 0.65
    for p in drawn:
        if p is not None and p.kind == "rings":
            assert 3.0 <= np.hypot(p.origin_xy[0] - 3.0, p.origin_xy[1] - 4.0) <= 15.0
            assert p.ref_range_m == pytest.approx(np.hypot(p.origin_xy[0] - 3.0,
                                                           p.origin_xy[1] - 4.0))
    cfg = replace(TINY_SAMPLER, augment=replace(TINY_SAMPLER.augment, p_scan_pattern=0.5,
                                                p_density_field=0.5))
    a = PatchSampler(toy_sources, cfg, seed=3).batch(4, out_stride=2)
    b = PatchSampler(toy_sources, cfg, seed=3).batch(4, out_stride=2)
    np.testing.assert_array_equal(a[0], b[0])


@settings(max_examples=40, deadline=None)
@given(dx=st.floats(-50, 50), dy=st.floats(-50, 50), spacing=st.floats(0.15, 0.9),
       duty=st.floats(0.2, 0.8), angle=st.floats(0, np.pi))
def test_patterns_move_with_the_scanner(dx, dy, spacing, duty, angle):
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-20, 20, 500), rng.uniform(-20, 20, 500)
    rings = ScanPattern("rings", spacing, duty, origin_xy=(1.0, 2.0), ref_range_m=8.0)
    moved = replace(rings, origin_xy=(1.0 + dx, 2.0 + dy))
    same = rings.keep(x, y) == moved.keep(x + dx, y + dy)
    assert same.mean() > 0.99  # float rounding at ring borders only
    prof = ScanPattern("profiles", spacing, duty, angle_rad=angle)
    along = np.array([-np.sin(angle), np.cos(angle)]) * dx  # along the profiles
    same = prof.keep(x, y) == prof.keep(x + along[0], y + along[1])
    assert same.mean() > 0.99
