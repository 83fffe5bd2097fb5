import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rampgis import units
from rampgis.errors import UnitError


def test_feet_are_distinct():
    assert units.US_SURVEY_FOOT_M != units.INTERNATIONAL_FOOT_M
    assert math.isclose(units.US_SURVEY_FOOT_M / units.INTERNATIONAL_FOOT_M, 1 + 2e-6, rel_tol=1e-9)


@pytest.mark.parametrize("name", ["m", "ft", "ftUS", "US survey foot", "in", "metre"])
def test_parse_units(name):
    assert units.unit_to_m(name) > 0


def test_unknown_unit():
    with pytest.raises(UnitError, match="unknown length unit"):
        units.parse_length_unit("furlong")
    with pytest.raises(ValueError):  # also the built-in
        units.parse_length_unit("cubit")


@given(st.floats(-1e6, 1e6, allow_nan=False), st.sampled_from(list(units.LengthUnit)))
def test_roundtrip(value, unit):
    back = units.from_m(units.to_m(value, unit), unit)
    assert math.isclose(back, value, rel_tol=1e-12, abs_tol=1e-9)


def test_array_conversion():
    a = np.array([1.0, 2.0])
    np.testing.assert_allclose(units.m_to_inches(units.inches_to_m(a)), a)
    np.testing.assert_allclose(units.slope_to_pct(units.pct_to_slope(a)), a)
