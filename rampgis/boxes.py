"""Crop boxes: a detection (or labeled ramp) box grown for its crop.

Pure geometry, no model: the detector's crops and the labeled path of ``assess`` use the
same growth.
"""

from __future__ import annotations

__all__ = ["CROP_GROW_FRACTION", "CROP_MIN_MARGIN_M", "grow_box"]


CROP_GROW_FRACTION = 0.10
"""Growth of a detection box per side for its crop, as a fraction of its extent."""

CROP_MIN_MARGIN_M = 1.5
"""Least growth per side of a crop, metres.

10 % of a 4 m box is 0.4 m, less than the 49.75 in (1.26 m) landing the form asks for and
the gutter in front: the landing and gutter searches would run off the crop, and the
segmenter (trained on crops that hold them) would see a frame it never saw. On the 31
ramps detected in held-out synthetic scenes (s901-s906; bench/bench_chain.py) the chain
detector -> segmenter -> measure gave the truth's status for 14 of 26 measured ramps with
10 % alone, and for 23 of 28 with at least 1.5 m.
"""


def grow_box(
    bounds, fraction: float = CROP_GROW_FRACTION, *, min_margin: float = 0.0
) -> tuple[float, float, float, float]:
    """A box grown on every side by *fraction* of its extent, and by at least *min_margin*.

    *min_margin* is in the units of *bounds*.

    Examples
    --------
    >>> grow_box((0.0, 0.0, 10.0, 4.0), 0.10)
    (-1.0, -0.4, 11.0, 4.4)
    >>> grow_box((0.0, 0.0, 10.0, 4.0), 0.10, min_margin=0.5)
    (-1.0, -0.5, 11.0, 4.5)
    """
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    if xmax < xmin or ymax < ymin or fraction < 0 or min_margin < 0:
        raise ValueError(
            f"need an ordered box, fraction >= 0 and min_margin >= 0, got {bounds}, "
            f"{fraction}, {min_margin}"
        )
    dx = max((xmax - xmin) * fraction, min_margin)
    dy = max((ymax - ymin) * fraction, min_margin)
    return (xmin - dx, ymin - dy, xmax + dx, ymax + dy)
