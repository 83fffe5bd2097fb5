"""Oriented lines in the plane: :class:`Line2D` and line averaging.

A line ``a x + b y + c = 0`` carries an orientation: ``(a, b)`` is a unit normal and
:meth:`Line2D.side` is positive on the side it points to.

Examples
--------
>>> import numpy as np
>>> ln = Line2D.through(np.array([0.0, 0.0]), np.array([1.0, 0.0]))
>>> ln.side(np.array([[0.0, 2.0], [0.0, -1.0]])).tolist()
[2.0, -1.0]
>>> Line2D(1.0, 0.0, -1.0).intersect(ln).tolist()
[1.0, 0.0]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rampgis.errors import GeometryError

__all__ = ["Line2D", "average_lines"]


@dataclass(frozen=True)
class Line2D:
    """An oriented line ``a x + b y + c = 0`` with ``(a, b)`` a unit vector.

    The constructor normalises ``(a, b, c)`` so that ``a**2 + b**2 == 1``.
    """

    a: float
    b: float
    c: float

    def __post_init__(self) -> None:
        a, b, c = float(self.a), float(self.b), float(self.c)
        norm = float(np.hypot(a, b))
        if not np.isfinite(norm) or norm == 0.0 or not np.isfinite(c):
            raise GeometryError(f"not a line: a={a}, b={b}, c={c}")
        object.__setattr__(self, "a", a / norm)
        object.__setattr__(self, "b", b / norm)
        object.__setattr__(self, "c", c / norm)

    @classmethod
    def through(cls, p: np.ndarray, q: np.ndarray) -> Line2D:
        """The line through ``p`` and ``q``, positive on the left of ``p -> q``."""
        p = np.asarray(p, dtype=np.float64)[:2]
        q = np.asarray(q, dtype=np.float64)[:2]
        dx, dy = q - p
        if dx == 0.0 and dy == 0.0:
            raise GeometryError("two identical points define no line")
        a, b = -dy, dx
        return cls(a, b, -(a * p[0] + b * p[1]))

    @property
    def normal(self) -> np.ndarray:
        """Unit normal ``(a, b)``."""
        return np.array([self.a, self.b])

    @property
    def direction(self) -> np.ndarray:
        """Unit direction: the normal rotated by -90 degrees (positive side on its left)."""
        return np.array([self.b, -self.a])

    def side(self, xy: np.ndarray) -> np.ndarray:
        """Signed distance of points ``(n, 2)`` (extra columns ignored)."""
        xy = np.asarray(xy, dtype=np.float64)
        return xy[..., 0] * self.a + xy[..., 1] * self.b + self.c

    def flipped(self) -> Line2D:
        """The same line with the opposite orientation."""
        return Line2D(-self.a, -self.b, -self.c)

    def project(self, xy: np.ndarray) -> np.ndarray:
        """Orthogonal projections of points ``(n, 2)`` on the line."""
        xy = np.asarray(xy, dtype=np.float64)[..., :2]
        return xy - self.side(xy)[..., None] * self.normal

    def intersect(self, other: Line2D) -> np.ndarray:
        """Intersection point ``(2,)``.

        Raises
        ------
        GeometryError
            If the lines are parallel.
        """
        det = self.a * other.b - self.b * other.a
        if abs(det) < 1e-12:
            raise GeometryError("the lines are parallel; they have no single intersection")
        x = (self.b * other.c - other.b * self.c) / det
        y = (other.a * self.c - self.a * other.c) / det
        return np.array([x, y])

    def angle_to(self, other: Line2D) -> float:
        """Unsigned angle between the two (undirected) lines, degrees in [0, 90]."""
        cos = abs(self.a * other.a + self.b * other.b)
        return float(np.degrees(np.arccos(min(cos, 1.0))))


def average_lines(lines: list[Line2D], origin: np.ndarray) -> Line2D:
    """Average oriented lines in a frame centred at ``origin``.

    Each line is written as ``n . (x - origin) + c0 = 0`` with a unit normal ``n``,
    the normals and offsets are averaged and the result renormalised. Centring at the
    data keeps the average between the lines where the data are (averaging raw ``c``
    would swing it about the CRS origin). Lines must share an orientation.

    Raises
    ------
    GeometryError
        If the normals cancel (opposite orientations).
    """
    origin = np.asarray(origin, dtype=np.float64)[:2]
    n = np.array([ln.normal for ln in lines])
    c0 = np.array([ln.side(origin) for ln in lines])
    if np.any(n @ n[0] <= 0.0):
        raise GeometryError("cannot average lines with opposite orientations")
    nm = n.mean(axis=0)
    norm = float(np.linalg.norm(nm))
    nm, cm = nm / norm, float(c0.mean()) / norm
    return Line2D(nm[0], nm[1], cm - nm @ origin)
