"""Levels of detail (core/lod.py, with crowd_cache_addon/simplify.py's meshoptimizer): levels over
a prefix of the finer level's vertices, errors measured exactly, the choice of level and its
hysteresis."""

import numpy as np
import pytest

from crowd_cache_addon import simplify
from crowd_cache_addon.core import lod


def _sphere(rings=30, segments=40, bumps=0.0):
    """A closed UV sphere (poles included) with optional bumps, unit radius."""
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    radius = 1.0 + bumps * np.sin(5 * t) * np.cos(4 * p)
    points = np.stack(
        [radius * np.sin(t) * np.cos(p), radius * np.sin(t) * np.sin(p), radius * np.cos(t)], -1
    ).reshape(-1, 3)
    points = np.concatenate([[[0, 0, 1.0]], points, [[0, 0, -1.0]]]).astype(np.float32)
    tris = []
    for s in range(segments):
        tris.append((0, 1 + s, 1 + (s + 1) % segments))
    for r in range(rings - 2):
        for s in range(segments):
            a, b = 1 + r * segments + s, 1 + r * segments + (s + 1) % segments
            tris += [(a, a + segments, b), (b, a + segments, b + segments)]
    last = 1 + (rings - 2) * segments
    for s in range(segments):
        tris.append((len(points) - 1, last + (s + 1) % segments, last + s))
    return points, np.array(tris, np.uint32)


def _brute_force(points, vertices, triangles):
    corners = vertices[triangles].astype(np.float64)
    d = lod._point_triangle_distance(
        points[:, None, :].astype(np.float64),
        corners[None, :, 0],
        corners[None, :, 1],
        corners[None, :, 2],
    )
    return float(d.min(axis=1).max())


def test_each_level_uses_a_prefix_of_the_finer_levels_vertices():
    points, triangles = _sphere(bumps=0.05)
    detail = lod.make_levels(points, triangles, simplify.simplify)
    assert detail.count == 4 and detail.triangle_counts[0] == len(triangles)
    counts = detail.triangle_counts
    assert all(2 * coarse <= fine for fine, coarse in zip(counts, counts[1:]))
    assert sorted(detail.order.tolist()) == list(range(len(points)))  # a permutation
    drawn = detail.drawn_triangles()
    for level, (tris, prefix) in enumerate(zip(drawn, detail.prefixes)):
        assert int(tris.max()) == prefix - 1  # uses exactly the first `prefix` vertices
        # the same triangles as the level's own, renumbered
        assert (detail.order[tris] == detail.triangles[level]).all()
    assert list(detail.prefixes) == sorted(detail.prefixes, reverse=True)
    assert (np.diff(detail.errors) >= 0).all() and detail.errors[0] == 0 < detail.errors[1]


def test_surface_errors_are_the_exact_largest_distances_in_every_pose():
    points, triangles = _sphere(bumps=0.08)
    coarse, _ = simplify.simplify(points, triangles, len(triangles) // 16)
    stretched = points * np.array([1.0, 1.0, 1.6], np.float32)  # a second "pose"
    poses = np.stack([points, stretched])
    measured = lod.surface_errors(poses, poses, coarse)
    exact = max(_brute_force(p, p, coarse) for p in poses)
    assert exact > 0.01
    assert measured == pytest.approx(exact, rel=1e-4)
    # A level missing a part counts its whole reach: a cap cut off the sphere.
    keep = ~np.isin(triangles, np.arange(len(points))[points[:, 2] > 0.8]).any(axis=1)
    cut = lod.surface_errors(points[None], points[None], triangles[keep])
    assert cut > 0.15 and cut == pytest.approx(
        _brute_force(points, points, triangles[keep]), rel=1e-4
    )


def test_the_levels_error_covers_the_poses():
    """The error of a level is its distance from the full mesh in the poses too: a pose that
    stretches the mesh stretches the error with it."""
    points, triangles = _sphere(bumps=0.05)
    rest_only = lod.make_levels(points, triangles, simplify.simplify)
    stretched = (points * np.array([1.0, 1.0, 3.0], np.float32))[None]
    posed = lod.make_levels(points, triangles, simplify.simplify, stretched)
    assert posed.triangle_counts == rest_only.triangle_counts
    assert (posed.errors[1:] > rest_only.errors[1:]).all()


def test_the_coarsest_level_within_the_bound_is_chosen():
    errors = np.array([0.0, 0.01, 0.04, 0.2])
    # pixels per character unit: 1 px of error allows level 1 up to 100, 2 to 25, 3 to 5
    ppu = np.array([1000.0, 100.0, 99.0, 25.0, 6.0, 5.0, 0.1, np.inf])
    assert lod.needed_levels(ppu, errors, 1.0).tolist() == [0, 1, 1, 2, 2, 3, 3, 0]
    assert lod.needed_levels(ppu, errors, 0.5).tolist() == [0, 0, 0, 1, 2, 2, 3, 0]


def test_hysteresis_keeps_the_finest_level_of_the_window():
    history = lod.DetailHistory(window=4)
    # agent 0 hovers at a threshold (needs 1, 2, 1, 2, ...): it stays at 1; agent 1 moves away
    # for good (needs 2 from frame 0 on after 0): it goes coarser once its finer frame has left
    drawn = []
    for frame in range(8):
        need = np.array([1 + frame % 2, 0 if frame == 0 else 2], np.int8)
        drawn.append(history.levels(frame, need).tolist())
    assert [d[0] for d in drawn] == [1] * 8
    assert [d[1] for d in drawn] == [0, 0, 0, 0, 2, 2, 2, 2]
    assert history.missing(8) == [] and history.missing(20) == [17, 18, 19]
    history.add(9, np.zeros(5, np.int8))  # another agent count: the other frames are forgotten
    assert history.levels(9, np.ones(5, np.int8)).tolist() == [1] * 5


def test_full_mesh_is_one_level_in_the_characters_own_order():
    points, triangles = _sphere()
    detail = lod.full_mesh(triangles, len(points))
    assert detail.count == 1 and (detail.order == np.arange(len(points))).all()
    assert (detail.drawn_triangles()[0] == triangles).all()
