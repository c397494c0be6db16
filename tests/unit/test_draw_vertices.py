"""Draw vertices: one per distinct (skinned vertex, UV, material) corner, each with its source."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crowd_cache_addon.core.character import DrawVertices


def _quad_with_a_seam():
    """Two triangles sharing the edge 1-2: the second has other UVs on it (a seam)."""
    triangles = np.array([[0, 1, 2], [2, 1, 3]], dtype=np.uint32)
    uv = np.array(
        [
            [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
            [[0.5, 1.0], [0.5, 0.0], [1.0, 1.0]],
        ],
        dtype=np.float32,
    )
    return triangles, uv


def test_a_seam_splits_only_the_vertices_on_it():
    triangles, uv = _quad_with_a_seam()
    draw = DrawVertices.of_corners(triangles, uv, np.zeros((2, 3)))
    assert draw.count == 6  # vertices 1 and 2 are on the seam: two draw vertices each
    assert list(draw.source) == [0, 1, 1, 2, 2, 3]  # in skinned-vertex order
    assert np.array_equal(draw.source[draw.triangles], triangles)
    assert np.array_equal(draw.uv[draw.triangles], uv)


def test_a_material_border_splits_and_shared_corners_merge():
    triangles = np.array([[0, 1, 2], [2, 1, 3]], dtype=np.uint32)
    uv = np.zeros((2, 3, 2), dtype=np.float32)
    same = DrawVertices.of_corners(triangles, uv, np.zeros((2, 3)))
    assert same.count == 4 and np.array_equal(same.triangles, triangles)
    border = DrawVertices.of_corners(triangles, uv, np.array([[0] * 3, [1] * 3]))
    assert border.count == 6
    assert np.array_equal(border.material[border.triangles], [[0] * 3, [1] * 3])


def test_plain_is_one_draw_vertex_per_skinned_vertex():
    triangles = np.array([[0, 1, 2]], dtype=np.uint32)
    draw = DrawVertices.plain(4, triangles)  # vertex 3 is loose: still one draw vertex
    assert list(draw.source) == [0, 1, 2, 3] and (draw.material == 0).all()
    assert np.array_equal(draw.triangles, triangles)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 12),
    st.integers(1, 30),
    st.integers(0, 2**32 - 1),
)
def test_every_corner_keeps_its_vertex_uv_and_material(vertices, triangle_count, seed):
    rng = np.random.default_rng(seed)
    triangles = rng.integers(0, vertices, size=(triangle_count, 3)).astype(np.uint32)
    uv = rng.choice([0.0, 0.25, 1.0], size=(triangle_count, 3, 2)).astype(np.float32)
    material = rng.integers(0, 3, size=(triangle_count, 3))
    draw = DrawVertices.of_corners(triangles, uv, material)
    assert np.array_equal(draw.source[draw.triangles], triangles)
    assert np.array_equal(draw.uv[draw.triangles], uv)
    assert np.array_equal(draw.material[draw.triangles], material)
    keys = np.concatenate([draw.source[:, None], draw.material[:, None], draw.uv], axis=1)
    assert len(np.unique(keys, axis=0)) == draw.count  # no two draw vertices are the same
    assert (np.diff(draw.source.astype(np.int64)) >= 0).all()
