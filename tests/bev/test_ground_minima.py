"""Per-cell minima of the ground accumulator: the dense-grid path equals the sort path."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.bev.ground import GroundAccumulator, _cell_keys


def _reference(xyz: np.ndarray, cell_m: float):
    keys = _cell_keys(np.floor(xyz[:, :2] / cell_m).astype(np.int64))
    uniq, inv = np.unique(keys, return_inverse=True)
    zmin = np.full(len(uniq), np.inf)
    np.minimum.at(zmin, inv, xyz[:, 2])
    return uniq, zmin


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 6), st.sampled_from([0.5, 1.0, 2.0]),
       st.booleans())
def test_chunked_minima_equal_a_sort(seed, chunks, cell_m, spread):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4000))
    span = 1e6 if spread else 80.0  # far-apart points take the sparse (sort) path
    xyz = np.column_stack([rng.uniform(-span, span, n), rng.uniform(-span, span, n),
                           rng.normal(10.0, 2.0, n)])
    acc = GroundAccumulator(cell_m=cell_m)
    for part in np.array_split(xyz, chunks):
        acc.update(part)
    keys, zmin = _reference(xyz, cell_m)
    np.testing.assert_array_equal(acc._keys, keys)
    np.testing.assert_array_equal(acc._zmin, zmin)
    if not spread:
        assert np.isfinite(acc.finish().heights_m).all()
