"""The numpy twin of the cache entry formats: round trips within the stated bounds."""

import numpy as np
import pytest

from crowd_cache_addon.core.errors import LimitError
from crowd_cache_addon.render.cache_layout import (
    MAX_SLOTS,
    bounds_of,
    cache_layout,
    decode_entries,
    pack_entries,
)


def angles(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), (a * b).sum(axis=1)))


@pytest.mark.parametrize("cache_format", ["compact", "full"])
def test_entries_round_trip_within_their_quantisation(cache_format):
    rng = np.random.default_rng(2)
    positions = (rng.normal(size=(5000, 3)) * [0.3, 0.2, 0.9] + [4.0, -2.0, 0.9]).astype(np.float32)
    normals = rng.normal(size=(5000, 3))
    normals = (normals / np.linalg.norm(normals, axis=1, keepdims=True)).astype(np.float32)
    bounds = bounds_of(positions)
    entries = pack_entries(positions, normals, bounds, cache_format)
    assert entries.shape == (5000, 2 if cache_format == "compact" else 4)
    got_positions, got_normals = decode_entries(entries, bounds)
    error = np.linalg.norm(got_positions - positions, axis=1).max()
    diagonal = np.linalg.norm(positions.max(axis=0) - positions.min(axis=0))
    if cache_format == "compact":
        # Half a step on each axis at most: sqrt(3) / 2 steps, 5.3e-5 of the diagonal.
        assert error <= np.sqrt(3) / 2 * bounds[3] * 1.0001 <= 5.3e-5 * diagonal
        # Hemi-octahedral, 9 bits per component: at most 0.28 degrees (2 million normals: 0.274).
        assert angles(got_normals, normals).max() <= 0.28
    else:
        assert error == 0.0 and angles(got_normals, normals).max() <= 0.004


def test_a_slot_is_a_row_where_the_gpu_allows_and_wraps_where_it_does_not():
    one_row = cache_layout(2100, 128, 16384)
    assert (one_row.width, one_row.height, one_row.one_row_per_slot) == (2100, 128, True)
    assert one_row.texel(5, 7) == (7, 5) and one_row.texture_bytes == one_row.nbytes
    wide = cache_layout(20000, 8, 16384)  # a character wider than the GPU allows
    assert (wide.width, wide.one_row_per_slot) == (16384, False)
    assert wide.texel(1, 0) == (20000 - 16384, 1) and wide.height == -(-8 * 20000 // 16384)
    many = cache_layout(100, 20000, 16384)  # more slots than the GPU has rows
    assert not many.one_row_per_slot and many.width & (many.width - 1) == 0
    empty = cache_layout(100, 0, 16384)
    assert (empty.width, empty.height) == (1, 1)


def test_the_papers_case_and_the_slot_limit():
    assert cache_layout(2100, 128, 16384, "compact").nbytes == 128 * 2100 * 8  # 2.05 MiB
    cache_layout(1, MAX_SLOTS, 16384)
    with pytest.raises(LimitError, match=f"over the limit of {MAX_SLOTS}"):
        cache_layout(1, MAX_SLOTS + 1, 16384)
