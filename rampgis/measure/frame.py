"""The ramp frame from the six corners: u along the curb, v up the ramp, edge points.

Corners are the rows P1..P6 of a (6, 3) array in local metres (docs/design.md): P1 top-left,
P2 top-right, P3 bottom-right, P4 bottom-left of the center ramp, P5 / P6 the outer
corners of the left / right flare. ``u`` runs along the curb left to right as seen from
the street facing the ramp, ``v`` from the curb to the landing; ``(u, v, z)`` is
right-handed.

Examples
--------
>>> c = np.array([[0, 2, .2], [1.2, 2, .2], [1.2, 0, 0], [0, 0, 0], [-1, 0, .1], [2.2, 0, .1]])
>>> f = RampFrame.from_corners(c)
>>> f.u_hat.tolist(), f.v_hat.tolist()
([1.0, 0.0], [0.0, 1.0])
>>> f.edge_point(4, 3, 0.5).tolist()
[0.6, 0.0]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rampgis.errors import InputDataError
from rampgis.measure.lines import NotMeasurable

__all__ = ["CORNER_NAMES", "RampFrame", "lerp", "rot90", "intersect"]

CORNER_NAMES: tuple[str, ...] = ("P1", "P2", "P3", "P4", "P5", "P6")

#: A center ramp edge shorter than this (metres) is not a ramp.
MIN_EDGE_M = 0.1


def lerp(p, q, f: float) -> np.ndarray:
    """Point at fraction *f* from *p* to *q*.

    >>> lerp([0, 0], [2, 4], 0.25).tolist()
    [0.5, 1.0]
    """
    p = np.asarray(p, dtype=np.float64)
    return p + f * (np.asarray(q, dtype=np.float64) - p)


def rot90(v) -> np.ndarray:
    """Plan vector turned 90 degrees counter-clockwise.

    >>> rot90([1.0, 0.0]).tolist()
    [0.0, 1.0]
    """
    v = np.asarray(v, dtype=np.float64)
    return np.array([-v[1], v[0]]) + 0.0


def intersect(p, d, q, g) -> np.ndarray:
    """Plan intersection of the lines ``p + s d`` and ``q + r g``.

    >>> intersect([0, 0], [1, 0], [2, -1], [0, 1]).tolist()
    [2.0, 0.0]

    Raises
    ------
    NotMeasurable
        If the lines are (nearly) parallel.
    """
    p, d, q, g = (np.asarray(a, dtype=np.float64) for a in (p, d, q, g))
    cross = d[0] * g[1] - d[1] * g[0]
    if abs(cross) < 1e-9 * np.hypot(*d) * np.hypot(*g):
        raise NotMeasurable("reference edges are parallel")
    w = q - p
    return p + (w[0] * g[1] - w[1] * g[0]) / cross * d


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.hypot(*v)


@dataclass(frozen=True)
class RampFrame:
    """Corners and directions of one ramp.

    Attributes
    ----------
    corners : (6, 3) float64
        P1..P6 in local metres (rows of NaN where a flare corner was not found).
    u_hat, v_hat : (2,) float64
        Unit plan vectors along the curb (left to right) and up the ramp.
    """

    corners: np.ndarray
    u_hat: np.ndarray
    v_hat: np.ndarray

    @classmethod
    def from_corners(cls, corners_m) -> RampFrame:
        """Check the corners and derive the frame.

        Raises
        ------
        InputDataError
            If *corners_m* is not (6, 3).
        NotMeasurable
            If a center corner P1-P4 is missing, the center ramp is degenerate, or the
            corners are not ordered P1 top-left, P2 top-right, P3 bottom-right, P4
            bottom-left (seen from the street).
        """
        c = np.asarray(corners_m, dtype=np.float64)
        if c.shape != (6, 3):
            raise InputDataError(f"corners must be (6, 3) rows P1..P6, got {c.shape}")
        missing = [CORNER_NAMES[i] for i in range(4) if not np.isfinite(c[i]).all()]
        if missing:
            raise NotMeasurable(f"center ramp corner(s) {', '.join(missing)} not found")
        p1, p2, p3, p4 = (c[i, :2] for i in range(4))
        edges = {"bottom P4-P3": p3 - p4, "top P1-P2": p2 - p1,
                 "left P4-P1": p1 - p4, "right P3-P2": p2 - p3}
        short = [k for k, v in edges.items() if np.hypot(*v) < MIN_EDGE_M]
        if short:
            raise NotMeasurable(f"center ramp edge(s) {', '.join(short)} shorter than "
                                f"{MIN_EDGE_M} m: the corners are degenerate")
        along = _unit(p3 - p4) + _unit(p2 - p1)
        if np.hypot(*along) < 1e-9:
            raise NotMeasurable("top and bottom edges of the center ramp point opposite ways")
        u = _unit(along)
        v = rot90(u)
        up = 0.5 * (p1 + p2) - 0.5 * (p3 + p4)
        if up @ v <= 0:
            raise NotMeasurable(
                "corners are not ordered P1 top-left, P2 top-right, P3 bottom-right, "
                "P4 bottom-left as seen from the street (mirrored or upside down)"
            )
        return cls(corners=c, u_hat=u, v_hat=v)

    def corner(self, k: int) -> np.ndarray:
        """Corner P*k* (1-based) as (3,)."""
        return self.corners[k - 1]

    def has(self, k: int) -> bool:
        """Whether corner P*k* was found."""
        return bool(np.isfinite(self.corners[k - 1]).all())

    def xy(self, k: int) -> np.ndarray:
        """Plan position of corner P*k*."""
        return self.corners[k - 1, :2]

    def edge_point(self, i: int, j: int, f: float) -> np.ndarray:
        """Plan point at fraction *f* from corner P*i* to P*j*."""
        return lerp(self.xy(i), self.xy(j), f)

    def edge(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Plan line ``(point, direction)`` through P*i* and P*j*."""
        return self.xy(i), self.xy(j) - self.xy(i)

    def to_uv(self, xy) -> np.ndarray:
        """Plan points to (u, v) relative to P4."""
        rel = np.asarray(xy, dtype=np.float64)[..., :2] - self.xy(4)
        return np.stack([rel @ self.u_hat, rel @ self.v_hat], axis=-1)

    def outward_top(self) -> np.ndarray:
        """Unit plan normal of the top edge P1-P2, pointing away from the ramp."""
        n = rot90(_unit(self.xy(2) - self.xy(1)))
        return n if n @ self.v_hat > 0 else -n

    def outward_bottom(self) -> np.ndarray:
        """Unit plan normal of the bottom edge P4-P3, pointing away from the ramp."""
        n = rot90(_unit(self.xy(3) - self.xy(4)))
        return -n if n @ self.v_hat > 0 else n
