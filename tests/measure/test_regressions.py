"""Cases that once raised instead of measuring."""

import numpy as np

from rampgis.measure.segments import hinge_fit


def test_hinge_fit_survives_rank_loss():
    d = np.linspace(0.0, 1000.0, 50)
    z = 0.02 * d
    # the across offset repeats the along distance: the normal equations lose a rank,
    # and a fixed 1e-12 ridge vanishes next to sums of order 1e7
    k, coef, sse = hinge_fit(d, z, np.array([500.0, 2000.0]), d.copy())
    assert np.isfinite(coef).all() and np.isfinite(sse)
    assert abs((coef[1] + coef[3]) - 0.02) < 1e-6  # the slope is shared by d and lat


def test_synthetic_seed_5058_measures_end_to_end():
    from rampgis.geometry import analyze_ramp
    from rampgis.measure import measure_ramp
    from rampgis.synth import sample_ramp_crop

    ramp, truth = sample_ramp_crop(seed=5058)
    geom = analyze_ramp(ramp)
    m = measure_ramp(ramp.xyz_m, geom.corners_m, labels=ramp.labels, refine_edges=True)
    assert abs(m.values["A2"] - truth.values["A2"]) < 0.15
