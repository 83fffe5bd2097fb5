"""Street layout of a synthetic scene: streets, blocks, corners and driveways.

The layout is drawn in an unrotated *layout frame* (streets along x and y); the scene
rotates it about the bounds' centre. Every surface here is a closed-form function of
the layout position, vectorised over points:

* the curb line of a block is a convex polygon (a rectangle with chamfered corners);
  the signed distance ``rho`` to it (positive on the street side) is the max of the
  signed distances to its edge lines (exact inside, mitered outside);
* road: ``P(x, y) - Hc * c`` with ``P`` a planar grade and ``c`` the distance to the
  nearest street centreline (a crown); gutter pan within ``gw`` of the curb, falling to
  the flow line at ``Gc``; curb step ``h``; sidewalk rising at ``c_sw`` away from the
  curb; a planter or lawn strip; then a building (a raised plateau behind a wall) or a
  lawn. With ``buildings=False`` the building footprint is bare ground at the height of
  its wall base, for scanners that trace the walls as prisms (:meth:`Block.building`);
* driveways are curb cuts: a 2 cm lip and an apron climbing to the sidewalk, with
  blended wings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from rampgis.synth.materials import BUILDING, GROUND, Material

__all__ = ["StreetParams", "Block", "Driveway", "block_polygon"]


@dataclass(frozen=True)
class StreetParams:
    """Scene-wide street cross-section (metres, fractions, layout frame)."""

    road_half_width_m: float
    gutter_width_m: float
    gutter_slope: float  # Gc: gutter fall towards the curb relative to the grade plane
    crown_slope: float  # Hc: road fall from the centreline relative to the grade plane
    curb_height_m: float
    sidewalk_slope: float  # c_sw: sidewalk rise away from the curb relative to the plane
    grade_x: float
    grade_y: float
    base_z_m: float
    centre_xy: tuple[float, float]

    def plane(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The grade plane ``P`` through ``base_z_m`` at the layout centre."""
        cx, cy = self.centre_xy
        return self.base_z_m + self.grade_x * (x - cx) + self.grade_y * (y - cy)

    def flow_offset_m(self) -> float:
        """Height of the flow line below the grade plane on a straight curb."""
        return (self.crown_slope * self.road_half_width_m
                + (self.gutter_slope - self.crown_slope) * self.gutter_width_m)


def block_polygon(x0: float, y0: float, x1: float, y1: float, legs: tuple) -> np.ndarray:
    """Counter-clockwise vertices of the rectangle with chamfer leg *legs* at its corners.

    Corners in order (x0, y0), (x1, y0), (x1, y1), (x0, y1); a leg of 0 keeps the corner.

    >>> block_polygon(0, 0, 10, 10, (1, 0, 0, 0)).tolist()[:3]
    [[0.0, 1.0], [1.0, 0.0], [10.0, 0.0]]
    """
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    pts: list[tuple[float, float]] = []
    for k, (cx, cy) in enumerate(corners):
        leg = float(legs[k])
        if leg <= 0:
            pts.append((cx, cy))
            continue
        px, py = corners[k - 1]
        nx, ny = corners[(k + 1) % 4]
        din = np.array([cx - px, cy - py]) / np.hypot(cx - px, cy - py)
        dout = np.array([nx - cx, ny - cy]) / np.hypot(nx - cx, ny - cy)
        pts.append(tuple(np.array([cx, cy]) - leg * din))
        pts.append(tuple(np.array([cx, cy]) + leg * dout))
    return np.array(pts, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class Block:
    """One city block: its curb polygon and what lies behind the sidewalk."""

    polygon: np.ndarray  # (k, 2) CCW curb-line vertices, layout frame
    cell: tuple[float, float, float, float]  # centrelines around it: x0, y0, x1, y1
    sidewalk_width_m: float
    strip_width_m: float
    strip_slope: float
    strip_material: Material
    interior: str  # "building" | "lawn"
    building_height_m: float
    joint_spacing_m: float
    crown_cap_m: float = np.inf  # the crown stops this far from the centrelines

    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Start points, unit directions and outward normals of the polygon edges."""
        a = self.polygon
        b = np.roll(a, -1, axis=0)
        d = (b - a) / np.hypot(*(b - a).T)[:, None]
        n = np.column_stack([d[:, 1], -d[:, 0]])  # outward for a CCW polygon
        return a, d, n

    def rho(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance to the curb line (+ street side) and index of the nearest edge."""
        a, _, n = self.edges()
        dist = (x[:, None] - a[None, :, 0]) * n[None, :, 0] + (
            y[:, None] - a[None, :, 1]) * n[None, :, 1]
        k = np.argmax(dist, axis=1)
        return dist[np.arange(len(x)), k], k

    @property
    def building_setback_m(self) -> float:
        """Distance from the curb line to the building walls (or the lawn)."""
        return self.sidewalk_width_m + self.strip_width_m

    def building_polygon(self) -> np.ndarray | None:
        """CCW footprint (k, 2) of the building, layout frame; ``None`` for a lawn.

        It is the block polygon eroded by :attr:`building_setback_m`: the intersection
        of the inward-shifted edge half-planes, exactly where :meth:`evaluate` starts
        the building.
        """
        if self.interior != "building":
            return None
        inner = shapely.Polygon(self.polygon).buffer(
            -self.building_setback_m, join_style="mitre", mitre_limit=20.0
        )
        if inner.is_empty or not isinstance(inner, shapely.Polygon):
            return None
        ring = shapely.geometry.polygon.orient(inner, 1.0).exterior.coords
        return np.asarray(ring, dtype=np.float64)[:-1]

    def wall_base_z(self, x: np.ndarray, y: np.ndarray, p: StreetParams) -> np.ndarray:
        """Ground height at the building walls (the far edge of the strip)."""
        walk_top = p.plane(x, y) - p.flow_offset_m() + p.curb_height_m
        return (walk_top + p.sidewalk_slope * self.sidewalk_width_m
                + self.strip_slope * self.strip_width_m)

    def evaluate(
        self, x: np.ndarray, y: np.ndarray, p: StreetParams, *, buildings: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Height, material and label of the street and block around this block.

        With ``buildings=False`` a building footprint is bare ground at its wall base
        (material ``WALL``, label 6), so its walls can be traced separately.
        """
        rho, k = self.rho(x, y)
        x0, y0, x1, y1 = self.cell
        crown = np.minimum(np.minimum(np.abs(x - x0), np.abs(x - x1)),
                           np.minimum(np.abs(y - y0), np.abs(y - y1)))
        crown = np.minimum(crown, self.crown_cap_m, out=crown)
        plane = p.plane(x, y)
        gw = p.gutter_width_m
        z = plane - p.crown_slope * crown
        mat = np.full(x.shape, Material.ASPHALT, dtype=np.uint8)
        lab = np.full(x.shape, GROUND, dtype=np.uint8)
        gut = (rho > 0) & (rho <= gw)
        z[gut] -= (p.gutter_slope - p.crown_slope) * (gw - rho[gut])
        mat[gut] = Material.CONCRETE_GUTTER
        walk_top = plane - p.flow_offset_m() + p.curb_height_m
        depth = -rho
        sw = (rho <= 0) & (depth < self.sidewalk_width_m)
        z[sw] = walk_top[sw] + p.sidewalk_slope * depth[sw]
        mat[sw] = Material.CONCRETE
        _, d, _ = self.edges()
        along = x * d[k, 0] + y * d[k, 1]
        ph = np.mod(along, self.joint_spacing_m)
        joint = sw & ((ph < 0.006) | (ph > self.joint_spacing_m - 0.006))
        z[joint] -= 0.008
        mat[joint] = Material.JOINT
        back = walk_top + p.sidewalk_slope * self.sidewalk_width_m
        strip = (depth >= self.sidewalk_width_m) & (
            depth < self.sidewalk_width_m + self.strip_width_m)
        z[strip] = back[strip] + self.strip_slope * (depth[strip] - self.sidewalk_width_m)
        mat[strip] = self.strip_material
        inner = depth >= self.sidewalk_width_m + self.strip_width_m
        z_in = back + self.strip_slope * self.strip_width_m
        if self.interior == "building":
            z[inner] = z_in[inner] + (self.building_height_m if buildings else 0.0)
            mat[inner] = Material.WALL
            lab[inner] = BUILDING
        else:
            z[inner] = z_in[inner] + 0.01 * (depth[inner] - self.sidewalk_width_m
                                             - self.strip_width_m)
            mat[inner] = Material.GRASS
        return z, mat, lab


@dataclass(frozen=True)
class Driveway:
    """A curb cut: frame as a ramp (origin on the curb line, u along it, v into the block)."""

    origin_xy: tuple[float, float]
    u_dir: tuple[float, float]
    width_m: float
    depth_m: float
    wing_m: float = 0.6
    lip_m: float = 0.02

    def local(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ux, uy = self.u_dir
        dx, dy = x - self.origin_xy[0], y - self.origin_xy[1]
        return dx * ux + dy * uy, -dx * uy + dy * ux

    def override(
        self, x: np.ndarray, y: np.ndarray, z: np.ndarray, mat: np.ndarray, p: StreetParams
    ) -> None:
        """Lower the sidewalk in place inside the driveway apron (and its wings)."""
        s, t = self.local(x, y)
        half = self.width_m / 2 + self.wing_m
        m = (np.abs(s) <= half) & (t >= 0) & (t < self.depth_m)
        if not m.any():
            return
        s, t = s[m], t[m]
        flow = p.plane(x[m], y[m]) - p.flow_offset_m()
        top = p.curb_height_m + p.sidewalk_slope * self.depth_m
        apron = flow + self.lip_m + (top - self.lip_m) * t / self.depth_m
        beta = np.clip((np.abs(s) - self.width_m / 2) / self.wing_m, 0.0, 1.0)
        z[m] = (1.0 - beta) * apron + beta * z[m]
        mat[m] = np.where(mat[m] == Material.JOINT, Material.CONCRETE, mat[m])
