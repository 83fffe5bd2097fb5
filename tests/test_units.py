"""Tests of :mod:`rampgis.units`: exact factors, every alias, scalar and array branches."""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis import units
from rampgis.errors import RampgisError, UnitError
from rampgis.units import LengthUnit

#: Metres per unit, by definition (the US survey foot is 1200/3937 m exactly).
EXACT_M = {
    LengthUnit.METRE: 1.0,
    LengthUnit.INTERNATIONAL_FOOT: 0.3048,
    LengthUnit.US_SURVEY_FOOT: 1200.0 / 3937.0,
    LengthUnit.INCH: 0.0254,
}

#: Every name the module accepts, with the unit it must mean.
ALIASES = {
    "m": LengthUnit.METRE,
    "metre": LengthUnit.METRE,
    "meter": LengthUnit.METRE,
    "metres": LengthUnit.METRE,
    "meters": LengthUnit.METRE,
    "ft": LengthUnit.INTERNATIONAL_FOOT,
    "foot": LengthUnit.INTERNATIONAL_FOOT,
    "feet": LengthUnit.INTERNATIONAL_FOOT,
    "international foot": LengthUnit.INTERNATIONAL_FOOT,
    "ftus": LengthUnit.US_SURVEY_FOOT,
    "us-ft": LengthUnit.US_SURVEY_FOOT,
    "us_ft": LengthUnit.US_SURVEY_FOOT,
    "us survey foot": LengthUnit.US_SURVEY_FOOT,
    "us survey feet": LengthUnit.US_SURVEY_FOOT,
    "foot_survey_us": LengthUnit.US_SURVEY_FOOT,
    "in": LengthUnit.INCH,
    "inch": LengthUnit.INCH,
    "inches": LengthUnit.INCH,
}

UNKNOWN_MSG = "; use one of m, ft (international), ftUS (US survey), in"


def test_module_constants_are_exact():
    """The named constants are the defined lengths, bit for bit."""
    assert units.METRE == 1.0
    assert units.INTERNATIONAL_FOOT_M == 0.3048
    assert units.US_SURVEY_FOOT_M == 1200.0 / 3937.0
    assert units.INCH_M == 0.0254
    assert units.INCH_M * 12 == pytest.approx(units.INTERNATIONAL_FOOT_M, rel=1e-15)


def test_feet_are_distinct():
    """The two feet differ by 2 ppm: 1200/3937 / 0.3048 = 1 + 1/499999."""
    assert units.US_SURVEY_FOOT_M != units.INTERNATIONAL_FOOT_M
    ratio = units.US_SURVEY_FOOT_M / units.INTERNATIONAL_FOOT_M
    assert math.isclose(ratio, 1 + 1 / 499999, rel_tol=1e-13)


def test_enum_values_are_proj_names():
    """Each unit's value is its PROJ/EPSG name and parses back to itself."""
    assert [u.value for u in LengthUnit] == ["metre", "foot", "US survey foot", "inch"]
    assert LengthUnit("metre") is LengthUnit.METRE
    assert LengthUnit("foot") is LengthUnit.INTERNATIONAL_FOOT
    assert LengthUnit("US survey foot") is LengthUnit.US_SURVEY_FOOT
    assert LengthUnit("inch") is LengthUnit.INCH
    for unit in LengthUnit:
        assert units.parse_length_unit(unit.value) is unit


@pytest.mark.parametrize("unit", list(LengthUnit))
def test_metres_property_is_exact(unit):
    """``LengthUnit.metres`` is the defined factor, exactly."""
    assert unit.metres == EXACT_M[unit]
    assert units.unit_to_m(unit) == EXACT_M[unit]


@pytest.mark.parametrize(("name", "unit"), sorted(ALIASES.items()))
def test_every_alias(name, unit):
    """Every alias, in any case and with surrounding blanks, maps to its unit and factor."""
    for spelled in (name, name.upper(), name.title(), f"  {name}\t"):
        assert units.parse_length_unit(spelled) is unit, spelled
        assert units.unit_to_m(spelled) == EXACT_M[unit], spelled


@pytest.mark.parametrize(
    ("name", "metres"),
    [("ft", 0.3048), ("ftUS", 1200 / 3937), ("US survey foot", 1200 / 3937), ("in", 0.0254),
     ("m", 1.0), ("metre", 1.0), ("foot", 0.3048), ("us-ft", 1200 / 3937)],
)
def test_unit_to_m_exact(name, metres):
    """The common CRS spellings give the exact factor (``ft`` is the international foot)."""
    assert units.unit_to_m(name) == metres


def test_parse_returns_enum_members_unchanged():
    """An enum member is returned as is."""
    for unit in LengthUnit:
        assert units.parse_length_unit(unit) is unit


@pytest.mark.parametrize("name", ["furlong", "", "f t", "survey foot", "feet us", "mm", "yd"])
def test_unknown_unit(name):
    """An unknown name raises :class:`UnitError` naming it and the accepted units."""
    with pytest.raises(UnitError) as info:
        units.parse_length_unit(name)
    assert str(info.value) == f"unknown length unit {name!r}{UNKNOWN_MSG}"
    assert isinstance(info.value, ValueError) and isinstance(info.value, RampgisError)


def test_unknown_unit_keeps_the_name_as_given():
    """The message quotes the name as the caller spelled it, not the normalised key."""
    with pytest.raises(UnitError, match=re.escape("unknown length unit ' Furlong '")):
        units.unit_to_m(" Furlong ")
    with pytest.raises(UnitError, match=re.escape(UNKNOWN_MSG)):
        units.to_m(1.0, "cubit")
    with pytest.raises(UnitError, match="unknown length unit 'cubit'"):
        units.from_m(1.0, "cubit")


def test_non_string_unit_is_an_error():
    """A non-string, non-enum name is looked up by its text and refused."""
    with pytest.raises(UnitError) as info:
        units.parse_length_unit(5)
    assert str(info.value) == f"unknown length unit 5{UNKNOWN_MSG}"


@pytest.mark.parametrize("unit", list(LengthUnit))
def test_scalar_conversion_exact(unit):
    """Scalars give Python floats: value times (or divided by) the exact factor."""
    for value in (1.0, 3, -2.5, 0.0, 6_000_000.0):
        out = units.to_m(value, unit)
        assert type(out) is float
        assert out == float(value) * EXACT_M[unit]
        back = units.from_m(value, unit)
        assert type(back) is float
        assert back == float(value) / EXACT_M[unit]
    np_scalar = units.to_m(np.float32(2.0), unit)
    assert type(np_scalar) is float and np_scalar == 2.0 * EXACT_M[unit]


def test_state_plane_easting_uses_the_right_foot():
    """6 000 000 ft differ by 12 ft-ppm: 3.66 m between the two feet."""
    intl = units.to_m(6_000_000.0, "ft")
    survey = units.to_m(6_000_000.0, "ftUS")
    assert intl == 1_828_800.0
    assert survey == 6_000_000.0 * 1200.0 / 3937.0
    assert survey - intl == pytest.approx(3.6576073, abs=1e-6)


@pytest.mark.parametrize("unit", list(LengthUnit))
def test_array_conversion_exact(unit):
    """Arrays and lists give arrays of the same shape, element-wise exact."""
    a = np.array([[1.0, -2.0], [0.0, 1e6]])
    out = units.to_m(a, unit)
    assert isinstance(out, np.ndarray) and out.shape == (2, 2)
    np.testing.assert_array_equal(out, a * EXACT_M[unit])
    back = units.from_m(a, unit)
    assert isinstance(back, np.ndarray) and back.shape == (2, 2)
    np.testing.assert_array_equal(back, a / EXACT_M[unit])
    listed = units.to_m([1.0, 2.0], unit)
    assert isinstance(listed, np.ndarray)
    np.testing.assert_array_equal(listed, np.array([1.0, 2.0]) * EXACT_M[unit])
    listed_back = units.from_m([1.0, 2.0], unit)
    assert isinstance(listed_back, np.ndarray)
    np.testing.assert_array_equal(listed_back, np.array([1.0, 2.0]) / EXACT_M[unit])


def test_feet_to_m():
    """International foot by default, US survey foot on request, anything else refused."""
    assert units.feet_to_m(1.0) == 0.3048
    assert units.feet_to_m(10.0) == 3.048
    assert units.feet_to_m(1.0, LengthUnit.INTERNATIONAL_FOOT) == 0.3048
    assert units.feet_to_m(1.0, LengthUnit.US_SURVEY_FOOT) == 1200.0 / 3937.0
    assert round(units.feet_to_m(1.0, LengthUnit.US_SURVEY_FOOT), 10) == 0.3048006096
    np.testing.assert_array_equal(units.feet_to_m(np.array([1.0, 2.0])), [0.3048, 0.6096])
    for bad in (LengthUnit.METRE, LengthUnit.INCH):
        with pytest.raises(UnitError) as info:
            units.feet_to_m(1.0, bad)
        assert str(info.value) == f"feet_to_m needs a foot unit, got {bad}"


def test_inches():
    """Inches to and from metres, exactly 0.0254 m each."""
    assert units.inches_to_m(1.0) == 0.0254
    assert units.inches_to_m(49.75) == 49.75 * 0.0254
    assert units.m_to_inches(0.0254) == 1.0
    assert units.m_to_inches(1.0) == 1.0 / 0.0254
    assert type(units.m_to_inches(1)) is float and type(units.inches_to_m(1)) is float
    np.testing.assert_array_equal(units.inches_to_m(np.array([1.0, 12.0])), [0.0254, 12 * 0.0254])
    np.testing.assert_array_equal(units.m_to_inches(np.array([0.0254, 1.0])), [1.0, 1 / 0.0254])


def test_slope_to_pct_scalar_rounds_to_12_digits():
    """Scalar slopes give floats rounded to 12 decimals (so 0.07 is exactly 7.0)."""
    assert units.slope_to_pct(0.083) == 8.3
    assert units.slope_to_pct(0.07) == 7.0
    assert 0.07 * 100.0 != 7.0  # the rounding is what makes it exact
    assert units.slope_to_pct(0.017) == 1.7
    assert units.slope_to_pct(-0.052) == -5.2
    assert units.slope_to_pct(0) == 0.0
    assert type(units.slope_to_pct(0.083)) is float
    assert units.slope_to_pct(0.01234567890123456) == 1.234567890123
    assert units.slope_to_pct(0.0123456789012) == 1.23456789012


def test_slope_to_pct_array_is_not_rounded():
    """Arrays are multiplied by 100 and returned as arrays, unrounded."""
    a = np.array([0.07, 0.01234567890123456])
    out = units.slope_to_pct(a)
    assert isinstance(out, np.ndarray)
    np.testing.assert_array_equal(out, a * 100.0)
    assert out[0] != 7.0
    listed = units.slope_to_pct([0.5, 0.25])
    assert isinstance(listed, np.ndarray)
    np.testing.assert_array_equal(listed, [50.0, 25.0])


def test_pct_to_slope():
    """Percent to fraction: divided by 100, float for scalars, array for arrays."""
    assert units.pct_to_slope(8.3) == 8.3 / 100.0
    assert units.pct_to_slope(50) == 0.5
    assert units.pct_to_slope(-1.7) == -0.017
    assert type(units.pct_to_slope(8.3)) is float
    assert type(units.pct_to_slope(np.float64(2.0))) is float
    out = units.pct_to_slope(np.array([8.3, 200.0]))
    assert isinstance(out, np.ndarray)
    np.testing.assert_array_equal(out, [8.3 / 100.0, 2.0])
    listed = units.pct_to_slope([100.0, 5.0])
    assert isinstance(listed, np.ndarray)
    np.testing.assert_array_equal(listed, [1.0, 0.05])


@settings(max_examples=200, derandomize=True, deadline=None, database=None)
@given(st.floats(-1e6, 1e6, allow_nan=False), st.sampled_from(list(LengthUnit)))
def test_roundtrip(value, unit):
    """to_m then from_m gives the value back, and to_m is the exact product."""
    assert units.to_m(value, unit) == value * EXACT_M[unit]
    back = units.from_m(units.to_m(value, unit), unit)
    assert math.isclose(back, value, rel_tol=1e-12, abs_tol=1e-9)


@settings(max_examples=200, derandomize=True, deadline=None, database=None)
@given(st.floats(-10.0, 10.0, allow_nan=False))
def test_pct_roundtrip(slope):
    """Percent and fraction round-trip for slopes of any sign."""
    assert math.isclose(units.pct_to_slope(units.slope_to_pct(slope)), slope,
                        rel_tol=1e-11, abs_tol=1e-12)
