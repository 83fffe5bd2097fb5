"""Where the scanner is and where it looks: trajectories, profiles, ray geometry.

The vehicle drives a scene's trajectories (offset into the right lane); each head of the
scanner turns out one *profile* (a mirror revolution in its tilted scan plane) every
``1 / profile_rate_hz`` seconds. :func:`drive_profiles` gives the pose of every profile
near a tile, :func:`ray_geometry` the origin and direction of any ray of a profile, and
:func:`ground_window` the angles whose rays can reach the tile's ground.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from rampgis.synth.scan_config import ScannerConfig

__all__ = [
    "GROUND_THETA_MAX",
    "Profiles",
    "resample_polyline",
    "distance_to_box",
    "drive_profiles",
    "ray_geometry",
    "ragged_indices",
    "ground_window",
]

#: Rays further than this from the nadir (in the scan plane) are not traced to the ground.
GROUND_THETA_MAX = np.deg2rad(89.0)


@dataclass
class Profiles:
    """Scan profiles: one sensor pose per row."""

    pos: np.ndarray  # (p, 3) sensor position at the start of the revolution
    fwd: np.ndarray  # (p, 3) unit driving direction
    e_side: np.ndarray  # (p, 3) in-plane unit vector, theta = +90 deg
    normal: np.ndarray  # (p, 3) scan-plane normal
    roll: np.ndarray  # (p,) roll jitter, rad
    time_s: np.ndarray  # (p,)
    pass_id: np.ndarray  # (p,) uint8
    head_id: np.ndarray  # (p,) uint8

    def __len__(self) -> int:
        return len(self.pos)

    def take(self, sl) -> Profiles:
        return Profiles(*(getattr(self, f.name)[sl] for f in fields(self)))


def resample_polyline(line: np.ndarray, step: float, offset0: float) -> tuple[np.ndarray, ...]:
    """Points every *step* along a polyline from arc length *offset0*, their tangents and
    arc lengths."""
    seg = np.diff(line, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    keep = seg_len > 1e-9
    seg, seg_len = seg[keep], seg_len[keep]
    starts = np.concatenate([[0.0], np.cumsum(seg_len)])
    s = np.arange(offset0, starts[-1], step)
    idx = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(seg) - 1)
    tan = seg[idx] / seg_len[idx, None]
    pts = line[:-1][keep][idx] + tan * (s - starts[idx])[:, None]
    return pts, tan, s


def distance_to_box(xy: np.ndarray, bounds) -> np.ndarray:
    """Horizontal distance of points (n, 2) to a box ``(xmin, ymin, xmax, ymax)``.

    >>> distance_to_box(np.array([[3.0, 4.0], [0.5, 0.5]]), (0, 0, 1, 1)).tolist()
    [3.605551275463989, 0.0]
    """
    xmin, ymin, xmax, ymax = bounds
    dx = np.maximum(np.maximum(xmin - xy[:, 0], xy[:, 0] - xmax), 0.0)
    dy = np.maximum(np.maximum(ymin - xy[:, 1], xy[:, 1] - ymax), 0.0)
    return np.hypot(dx, dy)


def drive_profiles(scene, cfg: ScannerConfig, bounds, rng: np.random.Generator) -> Profiles:
    """Poses of every profile whose head is within ``cfg.max_range_m`` of *bounds*.

    Each trajectory is driven once (twice, reversed, with ``cfg.second_pass``) at a
    random phase; the two heads fire half a profile apart, their planes yawed by
    ``+-cfg.head_yaw_deg``, with a slow roll of ``cfg.roll_jitter_deg``.
    """
    if cfg.pattern == "multibeam":
        return _multibeam_profiles(scene, cfg, bounds, rng)
    step = cfg.line_spacing_m
    yaw = np.deg2rad(cfg.head_yaw_deg)
    parts = []
    for pass_id, line in _driven_lines(scene, cfg):
        phase = rng.uniform(0.0, step)
        for head in (0, 1):
            pts, tan, s = resample_polyline(line, step, phase + 0.5 * head * step)
            right = np.column_stack([tan[:, 1], -tan[:, 0]])
            side = cfg.head_separation_m * (head - 0.5)
            car_xy = pts + cfg.lane_offset_m * right
            xy = car_xy + side * right
            near = distance_to_box(xy, bounds) <= cfg.max_range_m
            if not near.any():
                continue
            xy, car_xy, tan, s = xy[near], car_xy[near], tan[near], s[near]
            z = np.asarray(scene.height_m(car_xy), dtype=float) + cfg.sensor_height_m
            sign = 1.0 if head == 0 else -1.0
            c, sn = np.cos(sign * yaw), np.sin(sign * yaw)
            nxy = np.column_stack(
                [c * tan[:, 0] - sn * tan[:, 1], sn * tan[:, 0] + c * tan[:, 1]]
            )
            normal = np.column_stack([nxy, np.zeros(len(nxy))])
            e_side = np.column_stack([nxy[:, 1], -nxy[:, 0], np.zeros(len(nxy))])
            parts.append(_pose_rows(xy, z, tan, e_side, normal, s, pass_id, head, cfg, rng))
    return _concat_profiles(parts)


def _driven_lines(scene, cfg: ScannerConfig):
    """``(pass_id, polyline)`` of every drive: each trajectory, and with
    ``cfg.second_pass`` each again reversed."""
    for pass_id in (0, 1) if cfg.second_pass else (0,):
        for line in scene.trajectories:
            line = np.asarray(line, dtype=float)
            if len(line) >= 2:
                yield pass_id, (line[::-1] if pass_id == 1 else line)


def _pose_rows(xy, z, tan, e_side, normal, s, pass_id: int, head: int, cfg, rng) -> Profiles:
    """Profiles at arc lengths *s* of one pass: time from the speed, a slow roll of
    random phase (one draw of *rng*)."""
    t = s / cfg.speed_mps
    roll = np.deg2rad(cfg.roll_jitter_deg) * np.sin(
        2 * np.pi * t / 2.3 + rng.uniform(0, 2 * np.pi)
    )
    return Profiles(
        pos=np.column_stack([xy, z]),
        fwd=np.column_stack([tan, np.zeros(len(tan))]),
        e_side=e_side,
        normal=normal,
        roll=roll,
        time_s=t,
        pass_id=np.full(len(xy), pass_id, np.uint8),
        head_id=np.full(len(xy), head, np.uint8),
    )


def _concat_profiles(parts: list[Profiles]) -> Profiles:
    if not parts:
        return Profiles(
            *(np.zeros((0, 3)),) * 4,
            *(np.zeros(0),) * 2,
            np.zeros(0, np.uint8),
            np.zeros(0, np.uint8),
        )
    return Profiles(
        *(np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(Profiles))
    )


def _half_line_meets_box(xy: np.ndarray, e: np.ndarray, length: float, bounds) -> np.ndarray:
    """Whether the segments ``xy + s e`` (0 <= s <= *length*) meet the box (slab test)."""
    s_lo = np.zeros(len(xy))
    s_hi = np.full(len(xy), float(length))
    for k, (lo, hi) in enumerate(((bounds[0], bounds[2]), (bounds[1], bounds[3]))):
        p, d = xy[:, k], e[:, k]
        flat = np.abs(d) < 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (lo - p) / d, (hi - p) / d
        inside = (p >= lo) & (p <= hi)
        s_lo = np.where(flat, np.where(inside, s_lo, np.inf), np.maximum(s_lo, np.minimum(ta, tb)))
        s_hi = np.where(flat, np.where(inside, s_hi, -np.inf), np.minimum(s_hi, np.maximum(ta, tb)))
    return s_lo <= s_hi


def _multibeam_profiles(scene, cfg: ScannerConfig, bounds, rng: np.random.Generator) -> Profiles:
    """Firings of an upright spinning multi-beam head: one vertical half-plane per
    azimuth step, kept when its azimuth looks at the tile (grown by a metre) in range."""
    step = cfg.profile_spacing_m
    n_az = cfg.firings_per_revolution
    grown = (bounds[0] - 1.0, bounds[1] - 1.0, bounds[2] + 1.0, bounds[3] + 1.0)
    parts = []
    for pass_id, line in _driven_lines(scene, cfg):
        phase = rng.uniform(0.0, step)
        az0 = rng.uniform(0.0, 2 * np.pi)
        pts, tan, s = resample_polyline(line, step, phase)
        right = np.column_stack([tan[:, 1], -tan[:, 0]])
        xy = pts + cfg.lane_offset_m * right
        k = np.arange(len(xy))
        near = distance_to_box(xy, bounds) <= cfg.max_range_m
        xy, tan, right, s, k = xy[near], tan[near], right[near], s[near], k[near]
        az = az0 + 2 * np.pi * (k % n_az) / n_az
        exy = np.cos(az)[:, None] * tan + np.sin(az)[:, None] * right
        look = _half_line_meets_box(xy, exy, cfg.max_range_m, grown)
        if not look.any():
            continue
        xy, tan, exy, s = xy[look], tan[look], exy[look], s[look]
        z = np.asarray(scene.height_m(xy), dtype=float) + cfg.sensor_height_m
        e_side = np.column_stack([exy, np.zeros(len(exy))])
        normal = np.column_stack([-exy[:, 1], exy[:, 0], np.zeros(len(exy))])
        parts.append(_pose_rows(xy, z, tan, e_side, normal, s, pass_id, 0, cfg, rng))
    return _concat_profiles(parts)


def ray_geometry(prof: Profiles, pi: np.ndarray, theta: np.ndarray, cfg: ScannerConfig):
    """Origins and directions of rays (profile index *pi*, in-plane angle *theta*)."""
    ang = theta + prof.roll.take(pi)
    sin = np.sin(ang)
    n = len(pi)
    d = np.empty((n, 3))
    d[:, 0] = sin * prof.e_side[:, 0].take(pi)
    d[:, 1] = sin * prof.e_side[:, 1].take(pi)
    d[:, 2] = -np.cos(ang)
    # a profiler's mirror turns while the vehicle moves: the origin advances through the
    # revolution (a multi-beam head fires all its beams at once)
    if cfg.pattern == "multibeam":
        adv = np.zeros(n)
    else:
        adv = (cfg.line_spacing_m / (2 * np.pi)) * (theta + np.pi)
    o = np.empty((n, 3))
    o[:, 0] = prof.pos[:, 0].take(pi) + prof.fwd[:, 0].take(pi) * adv
    o[:, 1] = prof.pos[:, 1].take(pi) + prof.fwd[:, 1].take(pi) * adv
    o[:, 2] = prof.pos[:, 2].take(pi)
    return o, d


def ragged_indices(i0: np.ndarray, i1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the index ranges ``[i0[r], i1[r])`` of each row r."""
    counts = np.maximum(i1 - i0, 0)
    total = int(counts.sum())
    rows = np.repeat(np.arange(len(i0)), counts)
    offsets = np.repeat(i0 - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    return rows, offsets + np.arange(total)


def ground_window(pr: Profiles, bounds, cfg: ScannerConfig, thetas, z_lo, z_hi):
    """Per profile, the index range of angles whose rays can reach the tile's ground.

    In the scan plane a ray at angle theta meets a horizontal plane ``h`` below the
    sensor at ``b = h tan(theta)`` along ``e_side``; clip that line to the tile (grown by
    a margin) and to the range limit, for the highest and lowest ground of the tile.
    """
    margin = 1.0
    xmin, ymin, xmax, ymax = bounds
    px, py = pr.pos[:, 0], pr.pos[:, 1]
    ex, ey = pr.e_side[:, 0], pr.e_side[:, 1]
    b_lo = np.full(len(pr), -np.inf)
    b_hi = np.full(len(pr), np.inf)
    for p, e, lo, hi in (
        (px, ex, xmin - margin, xmax + margin),
        (py, ey, ymin - margin, ymax + margin),
    ):
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lo - p) / e
            tb = (hi - p) / e
        flat = np.abs(e) < 1e-12
        inside = (p >= lo) & (p <= hi)
        b_lo = np.where(flat, np.where(inside, b_lo, np.inf), np.maximum(b_lo, np.minimum(ta, tb)))
        b_hi = np.where(flat, np.where(inside, b_hi, -np.inf), np.minimum(b_hi, np.maximum(ta, tb)))
    h_max = np.maximum(pr.pos[:, 2] - z_lo, 0.1)
    # ground higher than a metre under the sensor (roofs) is not traced
    h_min = np.maximum(pr.pos[:, 2] - z_hi, 1.0)
    reach = np.sqrt(np.maximum(cfg.max_range_m**2 - h_min**2, 0.0)) + margin
    b_lo = np.maximum(b_lo, -reach)
    b_hi = np.minimum(b_hi, reach)
    # tan(theta) = b / h over h in [h_min, h_max]: the widest angle interval
    th_lo = np.minimum(np.arctan2(b_lo, h_max), np.arctan2(b_lo, h_min))
    th_hi = np.maximum(np.arctan2(b_hi, h_max), np.arctan2(b_hi, h_min))
    th_lo = np.maximum(th_lo - 0.002, -GROUND_THETA_MAX)
    th_hi = np.minimum(th_hi + 0.002, GROUND_THETA_MAX)
    step = thetas[1] - thetas[0]
    i0 = np.ceil((th_lo - thetas[0]) / step).astype(np.int64)
    i1 = np.floor((th_hi - thetas[0]) / step).astype(np.int64) + 1
    empty = ~(b_lo < b_hi)
    i1 = np.where(empty, i0, i1)
    return np.clip(i0, 0, len(thetas)), np.clip(i1, 0, len(thetas))
