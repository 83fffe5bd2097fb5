"""The :class:`Measurements` of one ramp: form values, their lines, point counts, reasons.

Values are in the form's units (percent for slopes, inches for lengths); lines are
(2, 3) arrays of local metres. Every value that could not be measured is ``None`` and has
a reason in ``notes``; no number is ever invented.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from rampgis.measure.lines import LineFit, NotMeasurable, PointIndex, RefLine, refine_line
from rampgis.measure.params import MeasureParams
from rampgis.units import m_to_inches, slope_to_pct

__all__ = ["SLOPE_FEATURES", "LENGTH_FEATURES", "Measurements", "unit_of"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Feature letters measured as slopes (percent) and as lengths (inches).
SLOPE_FEATURES: tuple[str, ...] = tuple("ABDEFGHIJ")
LENGTH_FEATURES: tuple[str, ...] = tuple("CKLMN")


def unit_of(name: str) -> str:
    """Form unit of a sub-measurement: ``"pct"`` or ``"in"``.

    >>> unit_of("A1"), unit_of("K2")
    ('pct', 'in')
    """
    return "pct" if name[0] in SLOPE_FEATURES else "in"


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
    """

    values: dict[str, float | None] = field(default_factory=dict)
    lines: dict[str, np.ndarray] = field(default_factory=dict)
    n_points: dict[str, int] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)
    regions: dict[str, np.ndarray] = field(default_factory=dict)
    lower_bounds: dict[str, float] = field(default_factory=dict)

    @classmethod
    def empty(cls, names) -> Measurements:
        """Measurements with every name present and ``None``."""
        return cls(values={n: None for n in names})

    def missing(self, names, reason: str) -> None:
        """Mark *names* not measurable for *reason* (keeps values already measured)."""
        for n in names:
            if self.values.get(n) is None:
                self.values[n] = None
                self.notes.setdefault(n, reason)

    def put(self, name: str, value: float, fit: LineFit, note: str | None = None) -> None:
        """Store one measured value with its line."""
        self.values[name] = float(value)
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
    ) -> LineFit | None:
        """Refine *ref* and store its slope as *slope* and / or its length as *length*.

        A line that cannot be fitted leaves both names ``None`` with the reason.
        """
        names = [n for n in (slope, length) if n]
        try:
            fit = refine_line(index, ref, params)
        except NotMeasurable as exc:
            log.debug("%s: %s", "/".join(names), exc)
            self.missing(names, str(exc))
            return None
        if slope:
            self.put(slope, slope_to_pct(fit.slope), fit)
        if length:
            self.put(length, m_to_inches(fit.length_m), fit, length_note)
        return fit

    def unmeasured(self) -> list[str]:
        """Names whose value is ``None``."""
        return [k for k, v in self.values.items() if v is None]
