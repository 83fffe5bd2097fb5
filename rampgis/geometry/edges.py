"""The ramp's edges in plan view: flare separators and the bottom / top edge lines.

Orientation convention (the ramp frame of docs/design.md, u along the curb left -> right
seen from the street, v from the curb up to the landing):

* ``left`` and ``right`` separators have their normal along +u: the left flare is on
  the negative side of the left separator, the right flare on the positive side of
  the right one (the paper's convention);
* ``bottom`` and ``top`` have their normal along +v: the ramp is on the positive side
  of the bottom edge and on the negative side of the top edge.

Components are given as an index array ``comp``: 0 center (with the warning
surface), 1 left flare, 2 right flare, -1 unassigned (see :mod:`rampgis.geometry.refine`).
"""

from __future__ import annotations

import numpy as np

from rampgis.errors import GeometryError
from rampgis.geometry.lines import Line2D
from rampgis.geometry.sblf import separator_line

__all__ = [
    "CENTER", "LEFT", "RIGHT", "subsample", "sblf_kwargs", "side_separators", "edge_line"
]

CENTER, LEFT, RIGHT = 0, 1, 2


def subsample(idx: np.ndarray, max_points: int, random_state: int) -> np.ndarray:
    """At most ``max_points`` of the indices ``idx``, drawn deterministically, sorted."""
    if len(idx) <= max_points:
        return idx
    rng = np.random.default_rng(random_state)
    return np.sort(rng.choice(idx, max_points, replace=False))


def sblf_kwargs(params) -> dict:
    """The subsampling keywords of :func:`side_separators` / :func:`edge_line`."""
    return {"max_points": params.max_sblf_points, "max_candidates": params.max_sblf_candidates,
            "random_state": params.random_state}


def side_separators(
    xy: np.ndarray,
    comp: np.ndarray,
    *,
    max_points: int = 800,
    max_candidates: int | None = 300,
    random_state: int = 0,
) -> tuple[dict[str, Line2D], list[str]]:
    """Separators between the center ramp and each flare, SBLF-averaged.

    Each set is subsampled to ``max_points`` and each SBLF candidate set to
    ``max_candidates`` (deterministically, see :func:`subsample`).

    Returns the lines found (keys ``"left"``, ``"right"``) and a reason per line that
    could not be fitted.
    """
    found: dict[str, Line2D] = {}
    reasons: list[str] = []
    center = subsample(np.flatnonzero(comp == CENTER), max_points, random_state)
    for name, code in (("left", LEFT), ("right", RIGHT)):
        flare = subsample(np.flatnonzero(comp == code), max_points, random_state)
        if len(flare) < 2 or len(center) < 2:
            reasons.append(f"{name} separator: too few points ({len(flare)} flare, "
                           f"{len(center)} center)")
            continue
        a, b = (flare, center) if code == LEFT else (center, flare)
        try:
            line = separator_line(xy[a], xy[b], max_candidates=max_candidates,
                                  random_state=random_state)
        except GeometryError as exc:
            reasons.append(f"{name} separator: {exc}")
            continue
        # the paper's check: the left flare centroid negative, the right one positive
        s = line.side(xy[flare].mean(axis=0))
        if (code == LEFT and s > 0) or (code == RIGHT and s < 0):
            line = line.flipped()
        found[name] = line
    return found, reasons


def edge_line(
    xyz: np.ndarray,
    comp: np.ndarray,
    separators: dict[str, Line2D],
    which: str,
    *,
    max_points: int = 800,
    max_candidates: int | None = 300,
    random_state: int = 0,
) -> Line2D:
    """The bottom (curb-side) or top (landing-side) edge of the center ramp.

    SBLF between the center points and the unassigned points that lie between the
    flare separators, both restricted to below (``"bottom"``) or above (``"top"``) the
    center's centroid height, averaged over ``C = A`` and ``C = B``.

    Raises
    ------
    GeometryError
        Too few points on either side.
    """
    if which not in ("bottom", "top"):
        raise ValueError(f"which must be 'bottom' or 'top', got {which!r}")
    center = comp == CENTER
    if center.sum() < 2:
        raise GeometryError(f"{which} edge: the center ramp has fewer than 2 points")
    z0 = float(xyz[center, 2].mean())
    half = xyz[:, 2] < z0 if which == "bottom" else xyz[:, 2] > z0
    ground = (comp < 0) & half
    if "left" in separators:
        ground &= separators["left"].side(xyz) > 0
    if "right" in separators:
        ground &= separators["right"].side(xyz) < 0
    ramp_idx = subsample(np.flatnonzero(center & half), max_points, random_state)
    ground_idx = subsample(np.flatnonzero(ground), max_points, random_state)
    if len(ramp_idx) < 2 or len(ground_idx) < 2:
        raise GeometryError(
            f"{which} edge: too few points ({len(ramp_idx)} center, {len(ground_idx)} "
            f"unassigned ground {'below' if which == 'bottom' else 'above'} the center)"
        )
    xy = xyz[:, :2]
    a, b = (ground_idx, ramp_idx) if which == "bottom" else (ramp_idx, ground_idx)
    return separator_line(xy[a], xy[b], max_candidates=max_candidates,
                          random_state=random_state)
