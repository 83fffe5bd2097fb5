"""Parameters of the CEM-5773ADE measurement protocol (all physical, metres and fractions).

The defaults follow the paper (300 nearest points per reference line, 1/4 in rejection,
reference lines at 1/10, 5/10 and 9/10 of each edge) and the Caltrans form. Every length
is metres, defined through :mod:`rampgis.units` from the physical value, never in file
units.

Examples
--------
>>> p = MeasureParams()
>>> round(p.reject_m * 1000, 3)
6.35
>>> p.fractions
(0.1, 0.5, 0.9)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from rampgis.errors import InputDataError
from rampgis.units import inches_to_m

__all__ = ["MeasureParams", "NEIGHBOURHOODS", "LINE_FITS", "BREAK_METHODS", "FLARE_LINES",
           "surface_params"]

#: Neighbourhood rules for a reference line: the paper's fixed count, or a strip whose
#: half-width follows the local density.
NEIGHBOURHOODS = ("nearest", "strip")

#: Line models of the refinement: the paper's free 3-D line (SVD), or a line in the
#: reference line's vertical plane with a tilt term across the strip.
LINE_FITS = ("plane", "svd")

#: Slope-break rules for the landing and gutter search: optimal piecewise-linear
#: segmentation of the height profile, the paper's consecutive-slope monitor, or a
#: continuous two-segment (hinge) fit.
BREAK_METHODS = ("segments", "paper", "hinge")

#: Direction of the flare lines D and E: along the flare's own front (bottom) edge, or
#: straight from the inner to the outer corner (the paper).
FLARE_LINES = ("edge", "corners")


@dataclass(frozen=True)
class MeasureParams:
    """Settings of :func:`rampgis.measure.measure_ramp`.

    Attributes
    ----------
    fractions : tuple of float
        Positions of the reference lines along each edge (A, B, G, H, I, J lines).
    along_frame : bool
        ``False`` (default): the paper's lines from corner-derived point to point
        (P4 -> P5 for D). ``True``: A lines run along v, B lines along u and the flare
        lines along the frame's u from P4 / P3, each through the points at the
        reference fractions, so a corner placed off the curb line cannot tilt a line
        into the steeper direction. With the plane-boundary corners of
        :mod:`rampgis.geometry` the point-to-point lines measure better end to end
        (40 synthetic ramps: D/E MAE 0.020 vs 0.092 pct, A 0.019 vs 0.022, B 0.094 vs
        0.088); with true corners both are equal.
    flare_line : {"edge", "corners"}
        Direction of the flare lines D1 / E1 from the inner corner P4 / P3.
        ``"edge"`` (default): along the flare's front edge, the line fitted through the
        front-most labeled flare points (:func:`rampgis.measure.flares.front_edge`), as
        the inspector lays the 4 ft level "directly along that edge"; the corners'
        direction where there are no labels or the edge cannot be fitted. On the field
        sheet's real ramps that edge turns 5-13 degrees up the ramp from the center
        ramp's bottom edge (the curb return bends), and the outer corner sits below it:
        D and E err 0.07-0.48 % against the sheet along the edge (five values of r4,
        r8, r12), up to 2.9 % to the corner. ``"corners"``: straight to P5 / P6 (the paper).
    gutter_fractions : tuple of float
        Positions of the two gutter lines parallel to the curb (F1, F2), as fractions of
        the gutter depth from the curb line.
    n_nearest : int
        Points per reference line before refinement (the paper: 300).
    neighbourhood : {"nearest", "strip"}
        ``"nearest"``: the *n_nearest* points closest to the line (paper). ``"strip"``:
        every point within a strip whose half-width is sized from the local density so
        that it would hold *n_nearest* points, clipped to [*strip_min_half_width_m*,
        *strip_max_half_width_m*] (more points in dense clouds, no reach into
        neighbouring surfaces in sparse ones).
    strip_min_half_width_m, strip_max_half_width_m : float
        Bounds of the density-aware strip half-width.
    line_fit : {"plane", "svd"}
        Line model of the refinement (see :func:`rampgis.measure.lines.refine_line`).
    reject_m : float
        A point farther than this from the fitted line (in the line's vertical plane,
        the gap under a straightedge) is dropped; the paper and Caltrans: 1/4 in.
    max_iter : int
        Cap on refit-and-drop rounds of one line.
    min_points : int
        Fewest points a line fit may rest on.
    end_trim_m : float
        Points within this distance of either end of a reference line are not used for
        its fit (they sit on the slope break at the ramp's edges); lengths still run end
        to end.
    step_m : float
        Step of the landing and gutter search along the extended edges.
    profile_half_width_m : float
        Half-width of the corridor around an extended edge whose points give the surface
        height at each step.
    lead_in_m : float
        Start of the search beyond the ramp edge (skips the break at the edge itself).
    max_search_m : float
        Farthest the landing and the gutter are searched for beyond the ramp edges.
    break_method : {"segments", "hinge", "paper"}
        How the slope break is found (see :mod:`rampgis.measure.profile`).
    min_segment_m : float
        Shortest straight piece of a height profile (``"segments"``): shorter pieces
        would let a few noisy points or a joint pass for a surface.
    landing_slope_break, gutter_slope_break : float
        Smallest change of slope (fraction) that counts as the end of the landing
        (2.5 %: warps of a landing between 2 % and level are not its end, as on the
        real crop wdlndADA070324_r3 whose labelled landing runs over such a fold to a
        step 40 in out; the synthetic landings end with a change of at least 3 %) and of
        the gutter (0.5 %: gutter and road are planes that may differ little).
    gutter_common : bool
        ``True`` (default): one search over a corridor as wide as the ramp places the
        gutter for every position (a pan of uniform width; on synthetic truth G errs
        0.090 % mean, and per-position corridors scatter the break by +-3 in).
        ``False``: one search per position, like the landing (meant for curved curb
        returns; on the real crops neither is clearly better: wdlndADA070324_r3 H
        2.6-3.0 % per position against 5.1-6.5 % common, ALA61_run9 H measured only
        per position).
    surface_neighbourhood : {"strip", "nearest"}
        Neighbourhood of the lines on the landing, gutter and road (F to L):
        ``"strip"`` (default) keeps them within ``strip_max_half_width_m`` of the line.
        With the paper's 300-600 nearest points a 12-24 in gutter line reached up to
        1 m sideways, into the flares, the curb face and the ramp's bottom (real crop
        woodlandADA_r4: G2 fitted 0.4 in above the gutter's points).
    surface_max_half_width_m : float
        Widest half-width of those strips (12 in: a 10 in gutter line in a sparse
        500 pts/m2 crop still rests on 20+ points; on synthetic truth G errs 0.093 %
        mean with 12 in, 0.108 % with 8 in, 0.080 % with the unbounded 600 nearest).
    road_length_m : float
        Length of the road cross-slope lines H beyond the gutter: the 4 ft level an
        inspector lays on the road (48 in; 36 in before, when H also stopped at the
        road's next slope break).
    gutter_level_m : float
        Longest gutter counter-slope line G: the 2 ft level laid from the gutter's flow
        line across the pan (24 in); where the pan is narrower, the level over its lip
        is read too and G is the steeper of the two.
    min_pan_m : float
        A slope break nearer than this to the flow line is the pan's own shape (a
        rounded flow line, a warp), not its end: the G line then spans the whole level
        (8 in; gutter pans are 12-24 in wide, a flow line's rounding a few inches: 4 in
        on woodlandADA_r12).
    dws_band_m : float
        Smallest half-width of the bands through the detectable warning surface used
        for M and N.
    landing_ends_from_labels : bool
        ``True`` (default): where landing labels (124) end inside the data, the landing
        may end there (:func:`rampgis.measure.landing.labeled_landing_end`; human
        labels follow the walk as an inspector does). ``False``: only the slope break
        or the end of the data end it, for labels a model predicted (a segmenter that
        labels part of a landing would make L short).
    gutter_ends_from_labels : bool
        ``True`` (default): the gutter pan ends no nearer than its labels (125) end
        (:func:`rampgis.measure.gutter.labeled_pan_ends`): the pan's own flattening
        towards its lip is not its end. ``False`` for labels a model predicted.
    """

    fractions: tuple[float, ...] = (0.1, 0.5, 0.9)
    gutter_fractions: tuple[float, ...] = (1.0 / 3.0, 2.0 / 3.0)
    along_frame: bool = False
    flare_line: str = "edge"
    n_nearest: int = 600
    neighbourhood: str = "nearest"
    strip_min_half_width_m: float = inches_to_m(1.0)
    strip_max_half_width_m: float = inches_to_m(4.0)
    line_fit: str = "plane"
    reject_m: float = inches_to_m(0.25)
    max_iter: int = 50
    min_points: int = 20
    end_trim_m: float = inches_to_m(1.0)
    step_m: float = inches_to_m(1.0)
    profile_half_width_m: float = inches_to_m(4.0)
    lead_in_m: float = inches_to_m(2.0)
    max_search_m: float = inches_to_m(120.0)
    break_method: str = "segments"
    min_segment_m: float = inches_to_m(4.0)
    landing_slope_break: float = 0.025
    gutter_slope_break: float = 0.005
    road_length_m: float = inches_to_m(48.0)
    gutter_level_m: float = inches_to_m(24.0)
    min_pan_m: float = inches_to_m(8.0)
    dws_band_m: float = inches_to_m(1.5)
    surface_neighbourhood: str = "strip"
    surface_max_half_width_m: float = inches_to_m(12.0)
    gutter_common: bool = True
    landing_ends_from_labels: bool = True
    gutter_ends_from_labels: bool = True

    def __post_init__(self) -> None:
        if self.neighbourhood not in NEIGHBOURHOODS:
            raise InputDataError(
                f"neighbourhood must be one of {NEIGHBOURHOODS}, got {self.neighbourhood!r}"
            )
        if self.surface_neighbourhood not in NEIGHBOURHOODS:
            raise InputDataError(f"surface_neighbourhood must be one of {NEIGHBOURHOODS}, "
                                 f"got {self.surface_neighbourhood!r}")
        if self.line_fit not in LINE_FITS:
            raise InputDataError(f"line_fit must be one of {LINE_FITS}, got {self.line_fit!r}")
        if self.flare_line not in FLARE_LINES:
            raise InputDataError(
                f"flare_line must be one of {FLARE_LINES}, got {self.flare_line!r}")
        if self.break_method not in BREAK_METHODS:
            raise InputDataError(
                f"break_method must be one of {BREAK_METHODS}, got {self.break_method!r}"
            )
        for name in ("fractions", "gutter_fractions"):
            vals = getattr(self, name)
            if not vals or any(not 0.0 < f < 1.0 for f in vals):
                raise InputDataError(f"{name} must lie strictly between 0 and 1, got {vals}")
        positive = (
            "reject_m", "step_m", "profile_half_width_m", "max_search_m", "road_length_m",
            "gutter_level_m", "min_pan_m",
            "dws_band_m", "strip_min_half_width_m", "landing_slope_break", "gutter_slope_break",
            "min_segment_m", "surface_max_half_width_m",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputDataError(f"{name} must be positive, got {getattr(self, name)}")
        if self.strip_max_half_width_m < self.strip_min_half_width_m:
            raise InputDataError("strip_max_half_width_m must be >= strip_min_half_width_m")
        if self.n_nearest < self.min_points or self.min_points < 3:
            raise InputDataError("need 3 <= min_points <= n_nearest")
        if self.max_iter < 1:
            raise InputDataError("max_iter must be at least 1")


def surface_params(params: MeasureParams) -> MeasureParams:
    """*params* for the lines on the landing, gutter and road (``surface_neighbourhood``).

    >>> surface_params(MeasureParams()).neighbourhood
    'strip'
    """
    return dataclasses.replace(
        params, neighbourhood=params.surface_neighbourhood,
        strip_max_half_width_m=max(params.surface_max_half_width_m,
                                   params.strip_min_half_width_m))
