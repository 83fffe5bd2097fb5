"""The :class:`Measurements` of one ramp: form values, their lines, point counts, reasons.

Values are in the form's units (percent for slopes, inches for lengths); lines are
(2, 3) arrays of local metres. Every value that could not be measured is ``None`` and has
a reason in ``notes``; no number is ever invented. Each value has a standard error in
the same unit where the method gives one (``None`` where it does not): the modules pass
fractions and metres, converted here once, as the values are.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from rampgis.measure.lines import (
    _MIN_SIN,
    LineFit,
    NotMeasurable,
    PointIndex,
    RefLine,
    refine_line,
)
from rampgis.measure.params import MeasureParams
from rampgis.units import m_to_inches, slope_to_pct

__all__ = ["SLOPE_FEATURES", "LENGTH_FEATURES", "ACROSS_FEATURES", "Measurements",
           "from_right", "unit_of", "length_se_m"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Feature letters measured as slopes (percent) and as lengths (inches).
SLOPE_FEATURES: tuple[str, ...] = tuple("ABDEFGHIJ")
LENGTH_FEATURES: tuple[str, ...] = tuple("CKLMN")

#: Features measured on lines across the curb at positions along it (A, G, H, J, L at
#: 1/10, 5/10, 9/10 of the width, N at 1/3, 2/3 of the warning surface's width). The
#: form numbers them from the right flare's side (P3 / P2) to the left, as seen from the
#: street: the inspector of the field sheet's dev ramps wrote A1, G1, H1, J1 and L1 on
#: the right-flare side of each ramp (on one of the four, r7, he also named the flares
#: the other way round). The lines along the curb (B, C, F, I, K, M) are numbered from
#: the curb up.
ACROSS_FEATURES: tuple[str, ...] = tuple("AGHJLN")


def from_right(name: str, count: int) -> str:
    """The form's name of line *name* counted left to right among *count* lines.

    >>> from_right("A1", 3), from_right("A2", 3), from_right("N2", 2)
    ('A3', 'A2', 'N1')
    """
    return f"{name[0]}{count + 1 - int(name[1:])}"


def _is_sub(key: str) -> bool:
    return len(key) >= 2 and key[0].isalpha() and key[1:].isdigit()


def unit_of(name: str) -> str:
    """Form unit of a sub-measurement: ``"pct"`` or ``"in"``.

    >>> unit_of("A1"), unit_of("K2")
    ('pct', 'in')
    """
    return "pct" if name[0] in SLOPE_FEATURES else "in"


def _bound_sin(fit: LineFit, bound) -> float:
    """|sine| of the angle between the fitted line in plan and a bound line (1 without
    a bound, or where the end was taken as a perpendicular foot instead)."""
    if bound is None:
        return 1.0
    h = fit.ends_m[1, :2] - fit.ends_m[0, :2]
    g = np.asarray(bound[1], dtype=np.float64)
    nh, ng = float(np.hypot(*h)), float(np.hypot(*g))
    if nh == 0 or ng == 0:
        return 1.0
    sin = abs(h[0] * g[1] - h[1] * g[0]) / (nh * ng)
    return sin if sin >= _MIN_SIN else 1.0


def length_se_m(
    fit: LineFit, ref: RefLine, end_se_m: tuple[float | None, float | None] | None
) -> float | None:
    """Standard error (metres) of the length of *fit* from the SEs of its two ends.

    ``end_se_m`` gives, per end, the standard error of the line it ends on (*ref*'s
    ``start_bound`` / ``end_bound``) across that line, or, for an end without a bound,
    of the end's position along the measured line. An end on a bound moves along the
    measured line by the bound's shift over the sine of the angle between them; the two
    ends are independent estimates and combine in quadrature; the 3-D length scales the
    plan one by ``length / plan length`` (the slope's own uncertainty changes that
    factor by far less than a thousandth and is left out). ``None`` when either end
    has none.

    >>> import numpy as np
    >>> fit = LineFit(np.array([[0.0, 0, 0], [1.2, 0, 0]]), 0.0, 1.2, 100, 1, 0.05)
    >>> ref = RefLine((0, 0), (1.2, 0), start_bound=((0, 0), (0, 1)))
    >>> round(length_se_m(fit, ref, (0.003, 0.004)), 6)
    0.005
    >>> length_se_m(fit, ref, (0.003, None)) is None
    True
    """
    if end_se_m is None or any(s is None or not np.isfinite(s) for s in end_se_m):
        return None
    s0 = float(end_se_m[0]) / _bound_sin(fit, ref.start_bound)
    s1 = float(end_se_m[1]) / _bound_sin(fit, ref.end_bound)
    plan = float(np.hypot(*(fit.ends_m[1, :2] - fit.ends_m[0, :2])))
    scale = fit.length_m / plan if plan > 0 else 1.0
    return float(np.hypot(s0, s1) * scale)


@dataclass
class Measurements:
    """Every CEM-5773ADE measurement of one ramp.

    Attributes
    ----------
    values : dict of str to float or None
        ``"A1"`` ... ``"N2"`` in percent (slopes, unsigned) or inches (lengths).
    lines : dict of str to (2, 3) ndarray
        The measured line of each value, local metres.
    n_points : dict of str to int
        Points the value rests on.
    notes : dict of str to str
        Why a value is ``None`` (or a caveat on a value, e.g. a lower bound).
    regions : dict of str to (4, 3) ndarray
        Outlines found on the way (``"landing"``, ``"gutter"``), local metres.
    lower_bounds : dict of str to float
        For a length that is ``None`` because its end is not in the data (a landing that
        runs past the crop), the length the data does show, in inches: the true value is
        at least this. :func:`rampgis.rules.judge` uses it only to pass a minimum.
    standard_errors : dict of str to float or None
        Standard error of each value in its unit (percent, inches); ``None`` where the
        value is not measured or its method gives no standard error (the measuring
        modules say why in their docstrings).
    """

    values: dict[str, float | None] = field(default_factory=dict)
    lines: dict[str, np.ndarray] = field(default_factory=dict)
    n_points: dict[str, int] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)
    regions: dict[str, np.ndarray] = field(default_factory=dict)
    lower_bounds: dict[str, float] = field(default_factory=dict)
    standard_errors: dict[str, float | None] = field(default_factory=dict)

    @classmethod
    def empty(cls, names) -> Measurements:
        """Measurements with every name present and ``None``."""
        return cls(values={n: None for n in names}, standard_errors={n: None for n in names})

    def number_from_right(self) -> None:
        """Rename the lines of :data:`ACROSS_FEATURES`, measured with positions counted
        from the left (P4 / P1), to the form's numbering from the right (in place)."""
        counts: dict[str, int] = {}
        for key in self.values:
            if _is_sub(key) and key[0] in ACROSS_FEATURES:
                counts[key[0]] = max(counts.get(key[0], 0), int(key[1:]))
        for attr in ("values", "lines", "n_points", "notes", "lower_bounds",
                     "standard_errors"):
            d = getattr(self, attr)
            renamed = {(from_right(k, counts[k[0]]) if _is_sub(k) and k[0] in counts else k): v
                       for k, v in d.items()}
            d.clear()
            d.update(renamed)

    def missing(self, names, reason: str) -> None:
        """Mark *names* not measurable for *reason* (keeps values already measured)."""
        for n in names:
            if self.values.get(n) is None:
                self.values[n] = None
                self.standard_errors[n] = None
                self.notes.setdefault(n, reason)

    def put(self, name: str, value: float, fit: LineFit, note: str | None = None,
            se: float | None = None) -> None:
        """Store one measured value with its line and its standard error *se* (form
        units, ``None`` when not known)."""
        self.values[name] = float(value)
        self.standard_errors[name] = (
            float(se) if se is not None and np.isfinite(se) else None)
        self.lines[name] = np.asarray(fit.ends_m, dtype=np.float64).copy()
        self.n_points[name] = int(fit.n_points)
        self.notes.pop(name, None)
        if note:
            self.notes[name] = note

    def measure(
        self,
        index: PointIndex,
        ref: RefLine,
        params: MeasureParams,
        *,
        slope: str | None = None,
        length: str | None = None,
        length_note: str | None = None,
        end_se_m: tuple[float | None, float | None] | None = None,
    ) -> LineFit | None:
        """Refine *ref* and store its slope as *slope* and / or its length as *length*.

        A line that cannot be fitted leaves both names ``None`` with the reason. The
        slope's standard error is the fit's (:attr:`LineFit.slope_se`); the length's
        comes from *end_se_m*, the standard errors of its two ends (metres, see
        :func:`length_se_m`; ``None``: not known).
        """
        names = [n for n in (slope, length) if n]
        try:
            fit = refine_line(index, ref, params)
        except NotMeasurable as exc:
            log.debug("%s: %s", "/".join(names), exc)
            self.missing(names, str(exc))
            return None
        if slope:
            se = None if fit.slope_se is None else slope_to_pct(fit.slope_se)
            self.put(slope, slope_to_pct(fit.slope), fit, se=se)
        if length:
            se_m = length_se_m(fit, ref, end_se_m)
            self.put(length, m_to_inches(fit.length_m), fit, length_note,
                     se=None if se_m is None else m_to_inches(se_m))
        return fit

    def widen_se(self, name: str, extra_fraction: float) -> None:
        """Combine a slope's standard error in quadrature with *extra_fraction* (a
        further independent error of the slope, as a fraction); no-op where the value
        or its standard error is ``None``."""
        se = self.standard_errors.get(name)
        if self.values.get(name) is None or se is None or not np.isfinite(extra_fraction):
            return
        self.standard_errors[name] = float(np.hypot(se, slope_to_pct(abs(extra_fraction))))

    def unmeasured(self) -> list[str]:
        """Names whose value is ``None``."""
        return [k for k, v in self.values.items() if v is None]
