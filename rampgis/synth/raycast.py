"""Ray casting onto a heightfield with vertical steps (curbs): raster bracket + bisection.

The street is a heightfield ``z = h(x, y)`` that jumps at curbs. A ray from the scanner
is located in three stages, all vectorised over rays:

1. on a raster of the heights (nearest cell): a fixed-point guess of the crossing and,
   for rays near a height step, a short march from above it that catches a step ahead
   (a curb);
2. on the same raster, bilinear: Newton steps on the bilinear patch (its own gradient)
   for rays far from any step, a few Illinois (regula falsi) steps in the march bracket
   for the others;
3. on the exact surface: one evaluation at the raster crossing. Where the exact height
   agrees (smooth pavement: within ``tol_m``) a Newton step finishes the ray; elsewhere
   (curb faces, joint grooves, warning-surface domes, anything finer than the raster)
   the bracket is bisected on the exact heights, which converges onto a vertical face
   where the ray meets a step below its top.

So most rays cost one exact evaluation, and the exact evaluation also gives the
material and label of the hit. With ``details=True`` the caller also learns which rays
met relief finer than the raster and which ended on a vertical face (and how tall the
step there is), for the intensity model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

__all__ = ["HeightRaster", "Surface", "HitDetail", "intersect_heightfield"]

#: ``surface(xy (k, 2)) -> (z (k,), material (k,) uint8, label (k,) uint8)``.
Surface = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


class HitDetail:
    """Codes of :func:`intersect_heightfield`'s ``detail`` output (uint8)."""

    #: The exact surface agrees with the raster at the hit (its normal is the raster's).
    SMOOTH = 0
    #: Relief finer than the raster (domes, joint floors): the hit needed bisection.
    RELIEF = 1
    #: The ray ended on a vertical face (curb, lip, joint wall); ``step_m`` is its height.
    FACE = 2


@dataclass(frozen=True)
class HeightRaster:
    """Scene heights sampled at grid nodes, with their gradient.

    ``z[i, j]`` is the height at ``(x0 + j * cell_m, y0 + i * cell_m)``. Used to bracket
    ray-ground crossings and for surface normals; exact heights come from the scene.
    """

    x0: float
    y0: float
    cell_m: float
    z: np.ndarray  # (ny, nx)
    gx: np.ndarray  # dz/dx at the nodes
    gy: np.ndarray  # dz/dy at the nodes
    step_dist: np.ndarray  # distance (m) from each node to the nearest height step

    @classmethod
    def from_heights(
        cls, height_m, bounds_m, cell_m: float, margin_m: float = 1.0, step_m: float = 0.03
    ) -> HeightRaster:
        """Sample ``height_m(xy)`` over *bounds_m* grown by *margin_m*.

        Nodes whose height differs from a 4-neighbour by more than *step_m* are steps
        (curbs, walls); ``step_dist`` is each node's distance to the nearest one.
        """
        xmin, ymin, xmax, ymax = bounds_m
        x0, y0 = xmin - margin_m, ymin - margin_m
        nx = int(np.ceil((xmax - xmin + 2 * margin_m) / cell_m)) + 1
        ny = int(np.ceil((ymax - ymin + 2 * margin_m) / cell_m)) + 1
        gx_, gy_ = np.meshgrid(x0 + cell_m * np.arange(nx), y0 + cell_m * np.arange(ny))
        z = np.asarray(height_m(np.column_stack([gx_.ravel(), gy_.ravel()])), dtype=float)
        z = z.reshape(ny, nx)
        gy, gx = np.gradient(z, cell_m)
        step = np.zeros(z.shape, bool)
        jump_x = np.abs(np.diff(z, axis=1)) > step_m
        jump_y = np.abs(np.diff(z, axis=0)) > step_m
        step[:, 1:] |= jump_x
        step[:, :-1] |= jump_x
        step[1:, :] |= jump_y
        step[:-1, :] |= jump_y
        if step.any():
            dist = ndimage.distance_transform_edt(~step) * cell_m
        else:
            dist = np.full(z.shape, np.inf)
        return cls(float(x0), float(y0), float(cell_m), z, gx, gy, dist)

    def _frac(self, xy: np.ndarray):
        inv = 1.0 / self.cell_m
        return (xy[..., 0] - self.x0) * inv, (xy[..., 1] - self.y0) * inv

    def _flat(self, fi: np.ndarray, fj: np.ndarray) -> np.ndarray:
        ny, nx = self.z.shape
        j = fj.astype(np.int64)
        i = fi.astype(np.int64)
        np.clip(j, 0, nx - 1, out=j)
        np.clip(i, 0, ny - 1, out=i)
        i *= nx
        i += j
        return i

    def nearest(self, xy: np.ndarray) -> np.ndarray:
        """Height of the nearest node (clamped at the raster edge); *xy* is (..., 2)."""
        fj, fi = self._frac(xy)
        return self.z.ravel().take(self._flat(fi + 0.5, fj + 0.5))

    __call__ = nearest

    def bilinear(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear height (exact on planar cells); *xy* is (..., 2)."""
        ny, nx = self.z.shape
        fj, fi = self._frac(xy)
        fj = np.clip(fj, 0.0, nx - 1.000001)
        fi = np.clip(fi, 0.0, ny - 1.000001)
        j0 = np.floor(fj)
        i0 = np.floor(fi)
        wx, wy = fj - j0, fi - i0
        k = self._flat(i0, j0)
        zf = self.z.ravel()
        z00, z01 = zf.take(k), zf.take(k + 1)
        z10, z11 = zf.take(k + nx), zf.take(k + nx + 1)
        return (z00 * (1 - wx) + z01 * wx) * (1 - wy) + (z10 * (1 - wx) + z11 * wx) * wy

    def bilinear_grad(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bilinear height and its own gradient ``(z, dz/dx, dz/dy)``; *xy* is (m, 2)."""
        ny, nx = self.z.shape
        inv = 1.0 / self.cell_m
        fj = np.clip((xy[:, 0] - self.x0) * inv, 0.0, nx - 1.000001)
        fi = np.clip((xy[:, 1] - self.y0) * inv, 0.0, ny - 1.000001)
        j0 = fj.astype(np.int64)
        i0 = fi.astype(np.int64)
        wx = fj - j0
        wy = fi - i0
        k = i0 * nx + j0
        zf = self.z.ravel()
        z00, z01 = zf.take(k), zf.take(k + 1)
        z10, z11 = zf.take(k + nx), zf.take(k + nx + 1)
        a = z01 - z00
        b = z11 - z10
        lo = z00 + a * wx
        hi = z10 + b * wx
        z = lo + (hi - lo) * wy
        gx = (a + (b - a) * wy) * inv
        gy = (hi - lo) * inv
        return z, gx, gy

    def distance_to_step(self, xy: np.ndarray) -> np.ndarray:
        """Distance (m) from the nearest node to the nearest height step."""
        fj, fi = self._frac(xy)
        return self.step_dist.ravel().take(self._flat(fi + 0.5, fj + 0.5))

    def gradient(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dz/dx, dz/dy)`` at the nearest node."""
        fj, fi = self._frac(xy)
        k = self._flat(fi + 0.5, fj + 0.5)
        return self.gx.ravel().take(k), self.gy.ravel().take(k)

    def normals(self, xy: np.ndarray) -> np.ndarray:
        """Unit upward surface normals (n, 3) at the nearest node."""
        gx, gy = self.gradient(xy)
        n = np.column_stack([-gx, -gy, np.ones(len(gx))])
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def _march(o_xy, d_xy, o_z, dz, t_a, t_b, raster, march_steps):
    """First raster sample at or under the surface between t_a and t_b, per ray.

    Returns ``rows`` (rays with a crossing) and the narrow and widened brackets.
    Samples are about two raster cells apart, at most *march_steps* per ray; rays are
    grouped by how many samples they need.
    """
    span_xy = (t_b - t_a) * np.hypot(d_xy[:, 0], d_xy[:, 1])
    need = np.clip(np.ceil(span_xy / (2.0 * raster.cell_m)), 2, march_steps).astype(np.int64)
    bucket = np.minimum(2 ** np.ceil(np.log2(need)).astype(np.int64), march_steps)
    out: list[list[np.ndarray]] = [[np.zeros(0, np.int64)]] + [[np.zeros(0)] for _ in range(4)]
    for k_steps in np.unique(bucket):
        sel = np.flatnonzero(bucket == k_steps)
        frac = np.linspace(0.0, 1.0, int(k_steps))
        ts = t_a[sel, None] + (t_b - t_a)[sel, None] * frac[None, :]
        pts_xy = o_xy[sel, None, :] + ts[..., None] * d_xy[sel, None, :]
        below = (o_z[sel, None] + ts * dz[sel, None]) <= raster.nearest(pts_xy)
        found = below.any(axis=1) & ~below[:, 0]
        kk = np.argmax(below, axis=1)
        r = np.flatnonzero(found)
        kk = kk[r]
        last = int(k_steps) - 1
        out[0].append(sel[r])
        out[1].append(ts[r, kk - 1])
        out[2].append(ts[r, kk])
        out[3].append(ts[r, np.maximum(kk - 2, 0)])  # widened by a step: the nearest
        out[4].append(ts[r, np.minimum(kk + 1, last)])  # node misplaces a step
    return tuple(np.concatenate(a) for a in out)


def _illinois(f, lo, hi, f_lo, f_hi, steps: int) -> np.ndarray:
    """Illinois regula falsi on brackets with ``f_lo > 0 >= f_hi``."""
    side = np.zeros(len(lo), np.int8)
    for _ in range(steps):
        denom = f_lo - f_hi
        w = np.clip(
            np.where(denom > 1e-15, f_lo / np.where(denom > 1e-15, denom, 1.0), 0.5), 0.0, 1.0
        )
        t = lo + w * (hi - lo)
        ft = f(t)
        up = ft > 0.0
        lo = np.where(up, t, lo)
        hi = np.where(up, hi, t)
        f_hi = np.where(up, np.where(side == 1, 0.5 * f_hi, f_hi), ft)
        f_lo = np.where(up, ft, np.where(side == -1, 0.5 * f_lo, f_lo))
        side = np.where(up, 1, -1).astype(np.int8)
    denom = f_lo - f_hi
    w = np.clip(np.where(denom > 1e-15, f_lo / np.where(denom > 1e-15, denom, 1.0), 0.5), 0, 1)
    return lo + w * (hi - lo)


def _exact_bisect(o, d, lo, hi, height_m, cell_m, steps):
    """Bisection of ``z_ray - h`` on the exact heights.

    Returns ``(t, hi, still_above, step_m)``: the crossing, the bracket's far end, rays
    whose bracket held no crossing, and the rise of the exact surface across the final
    bracket (a vertical face where it is more than the ray's own descent).
    """

    def g(rows, t):
        p = o[rows] + t[:, None] * d[rows]
        return p[:, 2] - np.asarray(height_m(p[:, :2]), dtype=float)

    every = np.arange(len(lo))
    g_lo, g_hi = g(every, lo), g(every, hi)
    # the raster misplaces a step by up to half a cell: where the exact heights say the
    # bracket holds no crossing, push its ends out a cell at a time
    cell_t = cell_m / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-6)
    for _ in range(4):
        bad_hi = np.flatnonzero(g_hi > 0.0)
        bad_lo = np.flatnonzero(g_lo <= 0.0)
        if len(bad_hi) == 0 and len(bad_lo) == 0:
            break
        if len(bad_hi):
            lo[bad_hi], g_lo[bad_hi] = hi[bad_hi], g_hi[bad_hi]
            hi[bad_hi] = hi[bad_hi] + cell_t[bad_hi]
            g_hi[bad_hi] = g(bad_hi, hi[bad_hi])
        if len(bad_lo):
            hi[bad_lo], g_hi[bad_lo] = lo[bad_lo], g_lo[bad_lo]
            lo[bad_lo] = np.maximum(lo[bad_lo] - cell_t[bad_lo], 0.0)
            g_lo[bad_lo] = g(bad_lo, lo[bad_lo])
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        g_mid = g(every, mid)
        up = g_mid > 0.0
        lo = np.where(up, mid, lo)
        g_lo = np.where(up, g_mid, g_lo)
        hi = np.where(up, hi, mid)
        g_hi = np.where(up, g_hi, g_mid)
    denom = g_lo - g_hi
    w = np.where(denom > 1e-12, g_lo / np.where(denom > 1e-12, denom, 1.0), 0.5)
    # surface rise over the bracket: (z_ray(hi) - g_hi) - (z_ray(lo) - g_lo)
    step_m = (hi - lo) * d[:, 2] + denom
    return lo + np.clip(w, 0.0, 1.0) * (hi - lo), hi, g_hi > 0.0, step_m


def intersect_heightfield(
    origins: np.ndarray,
    dirs: np.ndarray,
    raster: HeightRaster,
    surface: Surface,
    *,
    t_guess: np.ndarray | None = None,
    march_steps: int = 16,
    bisection_steps: int = 10,
    tol_m: float = 5e-4,
    above_m: float = 0.25,
    below_m: float = 0.08,
    face_m: float = 2e-3,
    details: bool = False,
    _depth: int = 0,
):
    """Distance along downward rays to their first crossing of the heightfield.

    Parameters
    ----------
    origins, dirs : (m, 3) float
        Ray origins and unit directions with ``dirs[:, 2] < 0``.
    raster : HeightRaster
        Heights for bracketing.
    surface : callable
        Exact vectorised surface: ``xy (k, 2) -> (z, material, label)``.
    t_guess : (m,) float, optional
        A first guess of each crossing (e.g. from the raster at a flat-ground crossing);
        default: the raster height under the origin.
    tol_m
        Largest difference between the bilinear raster and the exact surface at the
        raster crossing that is finished by a Newton step instead of exact bisection.
    above_m, below_m
        The march covers from *above_m* above to *below_m* below the fixed-point guess
        (more than a curb height above).
    face_m
        A bisected hit is on a vertical face when the exact surface rises by more than
        this across the final bracket.
    details : bool
        Also return ``detail`` (uint8 :class:`HitDetail` codes) and ``step_m`` (the
        height of the face a ``FACE`` hit is on, else 0).

    Returns
    -------
    t : (m,) float
        Distance to the crossing, ``inf`` where none is found.
    material, label : (m,) uint8
        Of the surface at the crossing (0 where none).
    detail, step_m : (m,) uint8 and float
        Only with ``details=True``.

    >>> def step(xy):  # a 15 cm step up at x = 2
    ...     z = np.where(xy[:, 0] > 2.0, 0.15, 0.0)
    ...     return z, np.ones(len(xy), np.uint8), np.full(len(xy), 2, np.uint8)
    >>> r = HeightRaster.from_heights(lambda xy: step(xy)[0], (0, -1, 5, 1), 0.05)
    >>> o = np.array([[0.0, 0.0, 2.0]])
    >>> d = np.array([[2.0, 0.0, -1.93]]) / np.hypot(2.0, 1.93)
    >>> t, mat, lab, detail, step_m = intersect_heightfield(o, d, r, step, details=True)
    >>> (o + t[:, None] * d).round(3).tolist()  # on the vertical face of the step
    [[2.0, 0.0, 0.07]]
    >>> int(detail[0]) == HitDetail.FACE, round(float(step_m[0]), 3)
    (True, 0.15)
    """
    m = len(origins)
    t_out = np.full(m, np.inf)
    mat_out = np.zeros(m, np.uint8)
    lab_out = np.zeros(m, np.uint8)
    det_out = np.zeros(m, np.uint8)
    step_out = np.zeros(m)

    def result():
        if details:
            return t_out, mat_out, lab_out, det_out, step_out
        return t_out, mat_out, lab_out

    if m == 0:
        return result()
    dz = dirs[:, 2]
    down = -dz
    o_xy, d_xy, o_z = origins[:, :2], dirs[:, :2], origins[:, 2]
    # 1. fixed point on the raster, t = (z0 - h(xy(t))) / down
    if t_guess is None:
        t = (o_z - raster.nearest(o_xy)) / down
    else:
        t = np.asarray(t_guess, dtype=float)
    t_prev = t
    for _ in range(2):
        t_prev = t
        t = np.maximum((o_z - raster.nearest(o_xy + t[:, None] * d_xy)) / down, 0.0)
    horiz = np.hypot(d_xy[:, 0], d_xy[:, 1])
    # an oscillating fixed point straddles a step: march over both of its values
    t_a = np.maximum(np.minimum(t, t_prev) - above_m / down, 0.0)
    t_b = np.maximum(t, t_prev) + below_m / down
    # fast rays: converged, and no step within the reach of the march (a smooth crossing
    # of a surface less steep than the ray is the only one)
    reach = (t_b - t_a) * horiz + 2.0 * raster.cell_m
    fast = (np.abs(t - t_prev) * horiz < 0.5 * raster.cell_m) & (
        raster.distance_to_step(o_xy + t[:, None] * d_xy) > reach
    )
    fast_rows = np.flatnonzero(fast)
    slow_rows = np.flatnonzero(~fast)
    # slow rays: march from above the guess to the first sample under the surface
    s_rows, lo_s, hi_s, low_s, hiw_s = _march(
        o_xy[slow_rows],
        d_xy[slow_rows],
        o_z[slow_rows],
        dz[slow_rows],
        t_a[slow_rows],
        t_b[slow_rows],
        raster,
        march_steps,
    )
    rows = np.concatenate([fast_rows, slow_rows[s_rows]])
    n_fast = len(fast_rows)
    o_r, d_r = origins[rows], dirs[rows]
    cell_t = 2.0 * raster.cell_m / np.maximum(horiz[fast_rows], 1e-6)
    t_f = t[fast_rows]
    lo_w = np.concatenate([np.maximum(t_f - cell_t, 0.0), low_s])
    hi_w = np.concatenate([t_f + cell_t, hiw_s])

    # 2. on the bilinear raster: Newton steps for fast rays, Illinois in slow brackets
    def f(rr: np.ndarray, tt: np.ndarray) -> np.ndarray:
        p = o_r[rr] + tt[:, None] * d_r[rr]
        return p[:, 2] - raster.bilinear(p[:, :2])

    t_r = np.empty(len(rows))
    rate = np.empty(len(rows))
    o_f, d_f = o_r[:n_fast], d_r[:n_fast]
    tf = t_f.copy()
    for _ in range(2):
        p = o_f + tf[:, None] * d_f
        zb, gx, gy = raster.bilinear_grad(p[:, :2])
        rf = np.maximum(-d_f[:, 2] + gx * d_f[:, 0] + gy * d_f[:, 1], 1e-3)  # -df/dt
        tf = tf + (p[:, 2] - zb) / rf
    t_r[:n_fast] = tf
    rate[:n_fast] = rf
    ok = np.ones(len(rows), bool)
    sr = np.arange(n_fast, len(rows))
    if len(sr):
        f_lo, f_hi = f(sr, lo_w[sr]), f(sr, hi_w[sr])
        ok_s = (f_lo > 0.0) & (f_hi <= 0.0)
        ok[sr] = ok_s
        # rays without a bilinear bracket get dummy end values; their result is unused
        t_ill = _illinois(
            lambda tt: f(sr, tt),
            lo_w[sr],
            hi_w[sr],
            np.where(ok_s, f_lo, 1.0),
            np.where(ok_s, f_hi, -1.0),
            4,
        )
        t_r[sr] = np.where(ok_s, t_ill, 0.5 * (lo_s + hi_s))
        p = o_r[sr] + t_r[sr, None] * d_r[sr]
        _, gx, gy = raster.bilinear_grad(p[:, :2])
        rate[sr] = -d_r[sr, 2] + gx * d_r[sr, 0] + gy * d_r[sr, 1]

    # 3. one exact evaluation; Newton step where it agrees with the raster
    p = o_r + t_r[:, None] * d_r
    z_e, mat, lab = surface(p[:, :2])
    g = p[:, 2] - np.asarray(z_e, dtype=float)
    good = ok & (np.abs(g) < tol_m) & (rate > 1e-3)
    t_g = t_r + np.where(good, g / np.where(good, rate, 1.0), 0.0)
    dst = rows[good]
    t_out[dst] = t_g[good]
    mat_out[dst] = np.asarray(mat, dtype=np.uint8)[good]
    lab_out[dst] = np.asarray(lab, dtype=np.uint8)[good]

    # 4. exact bisection elsewhere
    hard = np.flatnonzero(~good)
    if len(hard) == 0:
        return result()

    def height_only(xy: np.ndarray) -> np.ndarray:
        return surface(xy)[0]

    t_h, hi_h, above, step_h = _exact_bisect(
        o_r[hard],
        d_r[hard],
        lo_w[hard].copy(),
        hi_w[hard].copy(),
        height_only,
        raster.cell_m,
        bisection_steps,
    )
    fine = ~above
    if fine.any():
        q = o_r[hard[fine]] + t_h[fine, None] * d_r[hard[fine]]
        _, mq, lq = surface(q[:, :2])
        dst = rows[hard[fine]]
        t_out[dst], mat_out[dst], lab_out[dst] = t_h[fine], mq, lq
        face = step_h[fine] > face_m
        det_out[dst] = np.where(face, HitDetail.FACE, HitDetail.RELIEF)
        step_out[dst] = np.where(face, step_h[fine], 0.0)
    # still above the exact surface (the raster put a step down too early): trace on
    # from the end of the bracket
    over = np.flatnonzero(above)
    if len(over) and _depth < 2:
        idx = hard[over]
        start = o_r[idx] + hi_h[over, None] * d_r[idx]
        more = intersect_heightfield(
            start,
            d_r[idx],
            raster,
            surface,
            march_steps=march_steps,
            bisection_steps=bisection_steps,
            tol_m=tol_m,
            above_m=above_m,
            below_m=below_m,
            face_m=face_m,
            details=True,
            _depth=_depth + 1,
        )
        dst = rows[idx]
        t_out[dst] = hi_h[over] + more[0]
        mat_out[dst], lab_out[dst], det_out[dst], step_out[dst] = more[1:]
    return result()
