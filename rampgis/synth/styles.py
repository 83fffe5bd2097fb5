"""Street styles: what varies between the street worlds of the synthetic generator.

A :class:`StreetStyle` holds the cross-section ranges of the blocks (sidewalk width,
planter or lawn strip, building or lawn interiors), the driveways per curb edge, the
share of corners that carry curb ramps and how many of each ground feature of
:mod:`rampgis.synth.features` a block, curb edge or intersection gets.
:func:`rampgis.synth.surfaces.build_street_scene` takes one (or a preset name).

Presets (:data:`STREET_STYLES`):

``"suburban"``
    The original generator: 2.5-4.5 m sidewalks, always a planter or lawn strip,
    half building / half lawn interiors, 0-2 driveways per edge, ramps at every corner
    near the centre, no features. Scenes are bit for bit those built before styles.
``"downtown"``
    3-6 m sidewalks without planter strips, buildings, few driveways, tree grates,
    crosswalk stripes and stop bars, manholes, bus pads, bike-lane lines.
``"residential"``
    1.5-2.5 m sidewalks, planter strips on half of the blocks, mostly lawns, 1-3
    driveways per edge, flareless curb cuts, depressed curbs at alley entrances,
    raised crosswalks, a few manholes and crosswalks.
``"ramp_free"``
    Every feature of the two above and no curb ramps: tiles that are pure negatives.

>>> street_style("downtown").planter_rate
0.0
>>> street_style("suburban").has_features
False
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from rampgis.errors import InputDataError

__all__ = ["StreetStyle", "STREET_STYLES", "street_style"]

_RANGES_M = ("sidewalk_width_m", "strip_width_m")
_COUNTS = (
    "driveways_per_edge",
    "curb_cuts_per_edge",
    "tree_grates_per_edge",
    "manholes_per_block",
    "bus_pads_per_block",
    "alleys_per_block",
)
_RATES = (
    "planter_rate",
    "building_rate",
    "ramp_rate",
    "crosswalk_rate",
    "stop_bar_rate",
    "bike_lane_rate",
    "raised_crosswalk_rate",
)


@dataclass(frozen=True)
class StreetStyle:
    """What varies between street worlds (every range is ``(low, high)``, inclusive).

    Attributes
    ----------
    name : str
    sidewalk_width_m : (float, float)
        Range of the sidewalk width behind the curb (a ramp may widen it).
    planter_rate : float
        Probability that a block has a planter or lawn strip behind the sidewalk.
    strip_width_m : (float, float)
        Range of the strip width where there is one.
    building_rate : float
        Probability that a block interior is a building (else a lawn).
    driveways_per_edge : (int, int)
        Driveways per block edge (the original generator's :class:`Driveway`).
    ramp_rate : float
        Probability that a corner near the centre carries its curb ramps (0: none).
    crosswalk_rate, stop_bar_rate : float
        Probability of crosswalk stripes / a stop bar on each leg of an intersection.
    raised_crosswalk_rate : float
        Probability that an intersection has a raised crosswalk on one of its legs.
    bike_lane_rate : float
        Probability of a bike-lane line along a straight curb edge.
    curb_cuts_per_edge, tree_grates_per_edge : (int, int)
        Flareless curb cuts / tree grates per straight curb edge (tree grates only
        on blocks without a strip).
    manholes_per_block, bus_pads_per_block, alleys_per_block : (int, int)
        Manholes in the road, bus pads along the curb and depressed alley curbs per
        block.
    """

    name: str
    sidewalk_width_m: tuple[float, float] = (2.5, 4.5)
    planter_rate: float = 1.0
    strip_width_m: tuple[float, float] = (0.8, 2.0)
    building_rate: float = 0.5
    driveways_per_edge: tuple[int, int] = (0, 2)
    ramp_rate: float = 1.0
    crosswalk_rate: float = 0.0
    stop_bar_rate: float = 0.0
    raised_crosswalk_rate: float = 0.0
    bike_lane_rate: float = 0.0
    curb_cuts_per_edge: tuple[int, int] = (0, 0)
    tree_grates_per_edge: tuple[int, int] = (0, 0)
    manholes_per_block: tuple[int, int] = (0, 0)
    bus_pads_per_block: tuple[int, int] = (0, 0)
    alleys_per_block: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        for f in _RATES:
            v = getattr(self, f)
            if not 0.0 <= v <= 1.0:
                raise InputDataError(f"street style {self.name!r}: {f}={v} not in [0, 1]")
        for f in _RANGES_M + _COUNTS:
            lo, hi = getattr(self, f)
            if not 0 <= lo <= hi:
                raise InputDataError(
                    f"street style {self.name!r}: {f}={(lo, hi)} is not 0 <= low <= high")
        if self.sidewalk_width_m[0] < 1.0:
            raise InputDataError(f"street style {self.name!r}: sidewalks under 1 m")

    @property
    def has_features(self) -> bool:
        """Whether the style places any ground feature of :mod:`rampgis.synth.features`."""
        return any(getattr(self, f) > 0 for f in _RATES[3:]) or any(
            getattr(self, f)[1] > 0 for f in _COUNTS[1:])

    def without_features(self) -> StreetStyle:
        """This style with every ground feature switched off (same blocks and ramps)."""
        off = {f: 0.0 for f in _RATES[3:]} | {f: (0, 0) for f in _COUNTS[1:]}
        return dataclasses.replace(self, name=f"{self.name}/bare", **off)


_DOWNTOWN_FEATURES = dict(
    crosswalk_rate=0.9, stop_bar_rate=0.7, bike_lane_rate=0.5,
    tree_grates_per_edge=(1, 4), manholes_per_block=(1, 3), bus_pads_per_block=(0, 1),
)
_RESIDENTIAL_FEATURES = dict(
    crosswalk_rate=0.2, raised_crosswalk_rate=0.5, curb_cuts_per_edge=(0, 1),
    manholes_per_block=(0, 1), alleys_per_block=(0, 1),
)

#: The named presets (see the module docstring).
STREET_STYLES: dict[str, StreetStyle] = {
    "suburban": StreetStyle("suburban"),
    "downtown": StreetStyle(
        "downtown", sidewalk_width_m=(3.0, 6.0), planter_rate=0.0, building_rate=1.0,
        driveways_per_edge=(0, 1), **_DOWNTOWN_FEATURES,
    ),
    "residential": StreetStyle(
        "residential", sidewalk_width_m=(1.5, 2.5), planter_rate=0.5,
        strip_width_m=(0.6, 1.8), building_rate=0.3, driveways_per_edge=(1, 3),
        **_RESIDENTIAL_FEATURES,
    ),
    "ramp_free": StreetStyle(
        "ramp_free", sidewalk_width_m=(1.5, 6.0), planter_rate=0.5, building_rate=0.5,
        driveways_per_edge=(0, 3), ramp_rate=0.0,
        **(_DOWNTOWN_FEATURES | _RESIDENTIAL_FEATURES
           | {"crosswalk_rate": 0.6, "manholes_per_block": (0, 2)}),
    ),
}


def street_style(style: str | StreetStyle) -> StreetStyle:
    """The :class:`StreetStyle` of a preset name (or *style* itself).

    >>> street_style("residential").sidewalk_width_m
    (1.5, 2.5)
    """
    if isinstance(style, StreetStyle):
        return style
    try:
        return STREET_STYLES[style]
    except (KeyError, TypeError):
        raise InputDataError(
            f"unknown street style {style!r}; known styles: {', '.join(STREET_STYLES)}"
        ) from None
