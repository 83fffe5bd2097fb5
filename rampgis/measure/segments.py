"""Optimal piecewise-linear segmentation of a height profile (landing, gutter, road).

A profile beyond a ramp edge (points of a corridor: distance ``d`` from the edge, offset
``lat`` across the corridor, height ``z``) crosses several planar surfaces: the ramp's
own top or bottom where the corners sit a little off, the landing or the gutter pan, a
gutter lip, the road, a planter step. :func:`segment_profile` splits it into straight
pieces ``z = a + b d + e lat`` (free ends, so steps such as a curb face or a lip are
segments of their own, not a smeared hinge) by exact dynamic programming over a grid of
``step_m`` bins (optimal partitioning: least squares plus a penalty per segment), then

1. drops points more than ``reject_m`` off their piece (joint grooves, leaves, a cone)
   and segments again, so a joint never makes a break;
2. merges neighbours whose slopes differ by less than *min_change* and that meet
   without a step of more than :data:`STEP_TOL_REJECTS` times ``reject_m`` (a gentle
   warp of a landing, or a panel heaved by a 3/8 in, is not its end), and removes a
   piece shorter than twice *min_len_m* between two pieces of one surface (a joint
   with a raised edge: on wdlndADA070324_r2_Left_GND_sp_2_3 one ended the landing at
   52 in where the searches beside it ran to 84 in);
3. places each remaining boundary by a continuous two-piece (hinge) fit to the points
   of both pieces (knots within :data:`FOLD_REACH_BINS` bins, on a grid of a
   twentieth of a bin) when that fits within one segment penalty of the two free
   lines (a fold); else (a step) it stays on the bin edge. Free lines alone place a
   gentle fold several inches off (synthetic landings: L error 1.05 in mean without
   this, 0.4 in with it).

Every piece spans at least *min_len_m*, so a few noisy points cannot make a steep
"surface". The first-break recursion of :mod:`rampgis.measure.profile` (``"hinge"``)
can only find the break that splits the whole profile best and then look before it;
here every break is placed jointly (on the real crop SF1_19_run3_1_Left_gnd_3_6 the
hinge put the gutter's end at 10 in, in the middle of a 1 % pan that ends at 14 in).

Examples
--------
A level landing 1.2 m deep, then a 6 % walk:

>>> rng = np.random.default_rng(0)
>>> d = np.sort(rng.uniform(0.05, 2.5, 3000)); lat = rng.uniform(-0.1, 0.1, 3000)
>>> z = np.where(d < 1.2, 0.005 * d, 0.006 + 0.06 * (d - 1.2)) + rng.normal(0, 0.002, 3000)
>>> segs = segment_profile(d, z, lat, step_m=0.0254, min_len_m=0.1, min_change=0.02,
...                        reject_m=0.00635)
>>> [(round(s.d0_m, 2), round(s.d1_m, 2), round(s.slope, 3)) for s in segs]
[(0.05, 1.2, 0.005), (1.2, 2.5, 0.06)]
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "segment_profile", "hinge_fit"]

#: Penalty per segment, in units of the noise variance times log(n) (a BIC-like rule:
#: each piece costs its three coefficients and its break).
PENALTY_PER_LOG_N = 4.0
#: Smallest noise standard deviation assumed (metres): LiDAR heights quantised to
#: 0.01 ft cannot show a surface smoother than this.
MIN_NOISE_M = 0.0015
#: Farthest (in bins) a fold boundary may move in its hinge refinement.
FOLD_REACH_BINS = 8
#: Fewest points a segment may rest on.
MIN_SEGMENT_POINTS = 8
#: Largest step (in units of ``reject_m``) between two pieces of one surface: ADA
#: allows a 1/2 in change of level at a joint when it is bevelled.
STEP_TOL_REJECTS = 2.0


@dataclass(frozen=True)
class Segment:
    """One straight piece of a profile: ``z = a + slope * d`` on the corridor's axis.

    Attributes
    ----------
    d0_m, d1_m : float
        Where the piece starts and ends along the profile (metres from the edge).
    a, slope : float
        Intercept (height at ``d = 0``) and signed slope along the profile.
    n : int
        Points it rests on (after rejection).
    """

    d0_m: float
    d1_m: float
    a: float
    slope: float
    n: int

    @property
    def length_m(self) -> float:
        return self.d1_m - self.d0_m

    def z_at(self, d_m: float) -> float:
        """Height of the piece's line at *d_m*."""
        return self.a + self.slope * d_m


def _solve(xtx: np.ndarray, xtz: np.ndarray) -> np.ndarray:
    """Batched normal equations ``xtx @ c = xtz`` that never fail on rank loss.

    A knot beyond the data (an all-zero column) or a corridor one point wide makes
    some systems singular; they get the minimum-norm solution instead of an error.
    """
    eye = np.eye(xtx.shape[-1])
    scale = np.trace(xtx, axis1=-2, axis2=-1)[..., None, None] / xtx.shape[-1]
    reg = xtx + (1e-12 + 1e-12 * scale) * eye
    try:
        return np.linalg.solve(reg, xtz[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return (np.linalg.pinv(reg) @ xtz[..., None])[..., 0]


def hinge_fit(
    d: np.ndarray, z: np.ndarray, knots: np.ndarray, lat: np.ndarray | None = None
) -> tuple[int, np.ndarray, float]:
    """Best continuous two-segment fit ``z = a + b d + c max(0, d - k) [+ e lat]``.

    Returns ``(index of the best knot, (a, b, c[, e]), its residual sum of squares)``;
    vectorised over *knots* through the normal equations.

    >>> d = np.linspace(0, 2, 201)
    >>> z = np.where(d < 1.2, 0.01 * d, 0.012 + 0.06 * (d - 1.2))
    >>> k, coef, sse = hinge_fit(d, z, np.linspace(0.2, 1.8, 17))
    >>> round(float(np.linspace(0.2, 1.8, 17)[k]), 2), (np.round(coef, 4) + 0.0).tolist()
    (1.2, [0.0, 0.01, 0.05])
    """
    # sums of squares are formed below: work on heights about their mean, or a cloud
    # hundreds of metres above its datum loses the slope to cancellation
    z_ref = float(np.mean(z)) if len(z) else 0.0
    z = np.asarray(z, dtype=np.float64) - z_ref
    base = [np.ones_like(d), d] + ([lat] if lat is not None else [])
    b = np.column_stack(base)  # (n, q): the columns shared by every knot
    h = np.maximum(0.0, d[None, :] - knots[:, None])  # (k, n)
    nk, q = len(knots), b.shape[1]
    xtx = np.empty((nk, q + 1, q + 1))
    xtx[:, :q, :q] = b.T @ b
    hb = h @ b  # (k, q)
    xtx[:, :q, q] = hb
    xtx[:, q, :q] = hb
    xtx[:, q, q] = np.einsum("kn,kn->k", h, h)
    xtz = np.empty((nk, q + 1))
    xtz[:, :q] = b.T @ z
    xtz[:, q] = h @ z
    coef = _solve(xtx, xtz)
    # residual sum of squares without forming predictions: z'z - 2 c'X'z + c'X'X c
    sse = z @ z - 2 * np.einsum("ki,ki->k", coef, xtz) + np.einsum(
        "ki,kij,kj->k", coef, xtx, coef)
    k = int(np.argmin(sse))
    order = [0, 1, q] + list(range(2, q))  # (a, b, c[, e])
    best = coef[k][order]
    best[0] += z_ref
    return k, best, float(max(sse[k], 0.0))


def _moments(d: np.ndarray, z: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """Cumulative sums ``(n+1, 10)`` of the terms of a 3-parameter least-squares fit."""
    one = np.ones_like(d)
    terms = np.column_stack([one, d, lat, d * d, d * lat, lat * lat, z, d * z, lat * z, z * z])
    out = np.zeros((len(d) + 1, terms.shape[1]))
    np.cumsum(terms, axis=0, out=out[1:])
    return out


def _fit_from(m: np.ndarray, ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``(..., 3)`` and SSE ``(...)`` from moment sums ``(..., 10)``."""
    n, sd, sl, sdd, sdl, sll, sz, sdz, slz, szz = np.moveaxis(m, -1, 0)
    xtx = np.stack([np.stack([n, sd, sl], -1), np.stack([sd, sdd, sdl], -1),
                    np.stack([sl, sdl, sll + ridge * np.maximum(n, 1.0)], -1)], -2)
    xtz = np.stack([sz, sdz, slz], -1)
    coef = _solve(xtx, xtz)
    sse = szz - np.einsum("...i,...i->...", coef, xtz)
    return coef, np.maximum(sse, 0.0)


def _partition(
    cum: np.ndarray, edges: np.ndarray, min_bins: int, penalty: float, ridge: float
) -> list[tuple[int, int]]:
    """Optimal partition of the bins into runs of >= *min_bins*: ``[(first, stop), ...]``."""
    nb = len(edges) - 1
    i, j = np.triu_indices(nb + 1, k=min_bins)
    seg = cum[edges[j]] - cum[edges[i]]
    _, sse = _fit_from(seg, ridge)
    sse = np.where(seg[:, 0] >= MIN_SEGMENT_POINTS, sse, np.inf)
    cost = np.full((nb + 1, nb + 1), np.inf)
    cost[i, j] = sse + penalty
    best = np.full(nb + 1, np.inf)
    best[0] = 0.0
    back = np.zeros(nb + 1, dtype=np.intp)
    for stop in range(min_bins, nb + 1):
        tot = best[:stop] + cost[:stop, stop]
        k = int(np.argmin(tot))
        best[stop], back[stop] = tot[k], k
    if not np.isfinite(best[nb]):
        return [(0, nb)]
    runs, stop = [], nb
    while stop > 0:
        runs.append((int(back[stop]), stop))
        stop = int(back[stop])
    return runs[::-1]


def _noise_var(d: np.ndarray, z: np.ndarray, bins: np.ndarray) -> float:
    """Robust noise variance: MAD of residuals about a line per run of four bins."""
    groups = bins // 4
    res = []
    for g in np.unique(groups):
        k = groups == g
        if k.sum() >= 6:
            p = np.polyfit(d[k], z[k], 1)
            res.append(z[k] - np.polyval(p, d[k]))
    if not res:
        return MIN_NOISE_M ** 2
    r = np.concatenate(res)
    sigma = 1.4826 * np.median(np.abs(r - np.median(r)))
    return float(max(sigma, MIN_NOISE_M) ** 2)


def _pieces(d, z, lat, bins, nb, min_bins, penalty, ridge):
    """Runs of bins and the fitted coefficients of each."""
    edges = np.searchsorted(bins, np.arange(nb + 1))
    cum = _moments(d, z, lat)
    runs = _partition(cum, edges, min_bins, penalty, ridge)
    coefs = [_fit_from(cum[edges[b]] - cum[edges[a]], ridge)[0] for a, b in runs]
    return runs, coefs, edges


def segment_profile(
    d: np.ndarray,
    z: np.ndarray,
    lat: np.ndarray,
    *,
    step_m: float,
    min_len_m: float,
    min_change: float,
    reject_m: float,
) -> list[Segment]:
    """Straight pieces of the profile ``z(d, lat)`` (*d* ascending), nearest first.

    Parameters
    ----------
    d, z, lat : (n,) float
        Distance along the profile, height and offset across it (metres).
    step_m : float
        Bin width: breaks are searched on this grid (then refined, see the module).
    min_len_m : float
        Shortest piece.
    min_change : float
        Neighbours whose slopes differ by less than this (fraction) and that meet
        within *reject_m* are one surface.
    reject_m : float
        Points farther than this from their piece are dropped before the final fit.

    Returns
    -------
    list of Segment
        Empty when the profile has fewer than ``2 * MIN_SEGMENT_POINTS`` points.
    """
    d, z, lat = (np.asarray(a, dtype=np.float64) for a in (d, z, lat))
    if len(d) < 2 * MIN_SEGMENT_POINTS:
        return []
    # moment sums (z'z ...) cancel badly far from the datum: fit heights about a
    # reference and add it back to the intercepts
    z_ref = float(np.median(z))
    z = z - z_ref
    d0 = float(np.floor(d[0] / step_m) * step_m)  # bins on a grid fixed to d = 0
    bins = np.floor((d - d0) / step_m).astype(np.intp)
    nb = int(bins[-1]) + 1
    min_bins = max(1, min(int(round(min_len_m / step_m)), nb))
    sig2 = _noise_var(d, z, bins)
    penalty = PENALTY_PER_LOG_N * np.log(len(d)) * sig2
    ridge = 1e-4  # keeps the across term of a one-line corridor finite
    runs, coefs, edges = _pieces(d, z, lat, bins, nb, min_bins, penalty, ridge)
    pred = np.empty_like(z)
    for (a, b), c in zip(runs, coefs, strict=True):
        sl = slice(edges[a], edges[b])
        pred[sl] = c[0] + c[1] * d[sl] + c[2] * lat[sl]
    keep = np.abs(z - pred) <= max(reject_m, 3.0 * np.sqrt(sig2))
    if keep.sum() >= 2 * MIN_SEGMENT_POINTS and not keep.all():
        d, z, lat, bins = d[keep], z[keep], lat[keep], bins[keep]
        runs, coefs, edges = _pieces(d, z, lat, bins, nb, min_bins, penalty, ridge)
    runs, coefs = _merge(runs, coefs, d, z, lat, edges, min_change, reject_m, d0, step_m, ridge,
                         min_bins)
    segments = _to_segments(runs, coefs, edges, d0, step_m, float(d[-1]), d, z, lat, penalty,
                            ridge)
    return [dataclasses.replace(s, a=s.a + z_ref) for s in segments]


def _merge(runs, coefs, d, z, lat, edges, min_change, reject_m, d0, step_m, ridge,
           min_bins):
    """Join neighbours that are one surface (slopes within *min_change*, no step) and
    drop short bumps between two pieces of one surface."""
    cum = _moments(d, z, lat)
    runs, coefs = list(runs), list(coefs)
    tol = STEP_TOL_REJECTS * reject_m

    def same(c0, c1, x) -> bool:
        step = abs((c1[0] - c0[0]) + (c1[1] - c0[1]) * x)
        return abs(c1[1] - c0[1]) < min_change and step <= tol

    while len(runs) > 1:
        joins = [(abs(coefs[k + 1][1] - coefs[k][1]), k, k + 1) for k in range(len(runs) - 1)
                 if same(coefs[k], coefs[k + 1], d0 + runs[k][1] * step_m)]
        if not joins:
            joins = [(0.0, k - 1, k + 1) for k in range(1, len(runs) - 1)
                     if runs[k][1] - runs[k][0] < 2 * min_bins
                     and same(coefs[k - 1], coefs[k + 1], d0 + runs[k + 1][0] * step_m)]
        if not joins:
            break
        _, k, last = min(joins)
        a, b = runs[k][0], runs[last][1]
        runs[k:last + 1] = [(a, b)]
        coefs[k:last + 1] = [_fit_from(cum[edges[b]] - cum[edges[a]], ridge)[0]]
    return runs, coefs


def _to_segments(runs, coefs, edges, d0, step_m, d_end, d, z, lat, penalty,
                 ridge) -> list[Segment]:
    """Segments with fold boundaries placed by a local continuous (hinge) fit."""
    cum = _moments(d, z, lat)
    cuts = [float(d[0])]
    for k in range(len(runs) - 1):
        (a, m), (_, b) = runs[k], runs[k + 1]
        x = d0 + m * step_m
        sl = slice(edges[a], edges[b])
        reach = min(m - a, b - m, FOLD_REACH_BINS) * step_m
        fine = step_m / 20.0  # knots on a grid fixed to d = 0: the same for moved clouds
        knots = fine * np.arange(np.ceil((x - reach) / fine), np.floor((x + reach) / fine) + 1)
        best, _, sse_h = hinge_fit(d[sl], z[sl], knots, lat[sl])
        _, sse_a = _fit_from(cum[edges[m]] - cum[edges[a]], ridge)
        _, sse_b = _fit_from(cum[edges[b]] - cum[edges[m]], ridge)
        if sse_h <= sse_a + sse_b + penalty:  # a fold, not a step: the lines meet
            x = float(knots[best])
        cuts.append(float(x))
    cuts.append(d_end)
    return [Segment(d0_m=cuts[k], d1_m=cuts[k + 1], a=float(c[0]), slope=float(c[1]),
                    n=int(edges[b] - edges[a]))
            for k, ((a, b), c) in enumerate(zip(runs, coefs, strict=True))]
