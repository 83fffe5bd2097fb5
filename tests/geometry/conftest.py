"""Fixtures of the geometry tests: small synthetic ramps from helper-1's crop sampler."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.synth.crop import sample_ramp_crop

TRUTH_ORDER = ("P1", "P2", "P3", "P4", "P5", "P6")


def truth_corners(truth) -> np.ndarray:
    """Designed corners as a (6, 3) array in the crop's local metres."""
    return np.array([truth.corners[name] for name in TRUTH_ORDER])


@pytest.fixture(scope="session")
def corners_of():
    """The :func:`truth_corners` helper, as a fixture."""
    return truth_corners


@pytest.fixture(scope="session")
def small_ramp():
    """A sparse synthetic ramp (about 25 k points) and its truth."""
    return sample_ramp_crop(seed=2, density_pts_m2=600.0)
