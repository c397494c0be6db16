"""Frustum culling (core/visibility.py): nothing a camera sees is culled, much that it does not
see is, and the planner's bins and statistics count the visible agents only."""

import numpy as np
import pytest

from crowd_cache_addon.core.animation import Action, ActionTable
from crowd_cache_addon.core.character import AnimationLibrary, Character
from crowd_cache_addon.core.crowd import Crowd, placement
from crowd_cache_addon.core.planner import Planner, plan_timeline
from crowd_cache_addon.core.skinning import skin_positions
from crowd_cache_addon.core.visibility import Visibility, culling_stats, frustum_planes
from crowd_cache_addon.render.camera import look_at, perspective


def _look_at(eye, target):
    return look_at(eye, target).astype(np.float64)


def _perspective(fov_degrees, aspect, near, far):
    return perspective(fov_degrees, aspect, near, far).astype(np.float64)


def _character():
    """A 2-unit column of 40 vertices on two bones; action 'reach' swings the upper bone a
    long way sideways at its last keyframe only, 'stand' keeps still."""
    rng = np.random.default_rng(3)
    positions = np.concatenate([rng.normal(scale=0.2, size=(40, 2)), rng.random((40, 1)) * 2], 1)
    upper = positions[:, 2] > 1.0
    indices = np.zeros((40, 4), np.uint16)
    indices[upper, 0] = 1
    weights = np.zeros((40, 4), np.float32)
    weights[:, 0] = 1.0
    character = Character(
        "column",
        positions.astype(np.float32),
        np.tile(np.float32([0, 0, 1]), (40, 1)),
        np.zeros((0, 3), np.uint32),
        indices,
        weights,
        ["lower", "upper"],
        np.tile(np.eye(4, dtype=np.float32), (2, 1, 1)),
    )
    still = np.tile(np.eye(4)[:3], (2, 1, 1))
    reach = np.array([still, still, still])
    reach[2, 1, 0, 3] = 6.0  # the last keyframe moves the upper half 6 units along x
    table = ActionTable([Action("stand", 2), Action("reach", 3)])
    library = AnimationLibrary(
        table,
        character.bone_names,
        [np.array([still, still], np.float32), reach.astype(np.float32)],
    )
    return character, library


def _crowd(count, seed=0, extent=60.0):
    rng = np.random.default_rng(seed)
    positions = np.concatenate([rng.uniform(-extent, extent, (count, 2)), np.zeros((count, 1))], 1)
    transforms = placement(positions, rng.uniform(0, 2 * np.pi, count), rng.uniform(0.5, 2, count))
    return Crowd(
        rng.integers(0, 2, count).astype(np.int32), np.zeros(count), np.ones(count), transforms
    )


def _seen_by_vertices(character, library, crowd, clip):
    """Reference: agents of which some skinned vertex of some keyframe of its action lies inside
    the clip volume (every vertex of every agent, the slow way)."""
    seen = np.zeros(len(crowd), bool)
    for a, matrices in enumerate(library.matrices):
        poses = skin_positions(character, matrices).reshape(-1, 3)  # every keyframe's vertices
        agents = np.flatnonzero(crowd.action == a)
        m = crowd.transforms[agents].astype(np.float64)
        world = np.einsum("nij,vj->nvi", m[:, :, :3], poses) + m[:, None, :, 3]
        h = np.concatenate([world, np.ones(world.shape[:2] + (1,))], axis=2) @ clip.T
        inside = (np.abs(h[..., :3]) <= h[..., 3:4]).all(axis=2)
        seen[agents] = inside.any(axis=1)
    return seen


@pytest.mark.parametrize("seed", range(6))
def test_no_agent_the_camera_sees_is_culled_and_most_it_does_not_see_are(seed):
    character, library = _character()
    crowd = _crowd(400, seed)
    rng = np.random.default_rng(100 + seed)
    eye = np.array([*rng.uniform(-20, 20, 2), rng.uniform(1.0, 8.0)])
    clip = _perspective(rng.uniform(20, 70), rng.uniform(0.6, 2.0), 0.1, rng.uniform(30, 200))
    clip = clip @ _look_at(eye, [*rng.uniform(-30, 30, 2), 0.0])
    visible = Visibility(character, library).visible(crowd, clip)
    seen = _seen_by_vertices(character, library, crowd, clip)
    assert seen.any()
    assert not (seen & ~visible).any()  # nothing seen is culled
    # The bound is a sphere round the action's box: it keeps a few agents that are just outside,
    # never most of those outside.
    outside = ~seen
    assert np.count_nonzero(visible & outside) < 0.5 * np.count_nonzero(outside)


def test_a_pose_reaching_out_keeps_its_agent():
    """An agent standing just off screen whose action reaches into view at one keyframe only is
    visible; with the arm kept in ('stand') it is culled."""
    character, library = _character()
    clip = _perspective(40, 1.0, 0.1, 100) @ _look_at(np.array([0.0, -10.0, 1.0]), [0, 0, 1.0])
    # x = -9: the camera sees about 3.6 units either side at that depth; the reach adds 6.
    transforms = placement(np.array([[-9.0, 0.0, 0.0], [-9.0, 0.0, 0.0]]))
    crowd = Crowd(np.array([1, 0], np.int32), np.zeros(2), np.ones(2), transforms)
    visible = Visibility(character, library).visible(crowd, clip)
    assert visible.tolist() == [True, False]
    assert _seen_by_vertices(character, library, crowd, clip).tolist() == [True, False]


def test_planes_agree_with_the_clip_volume():
    rng = np.random.default_rng(5)
    clip = _perspective(50, 1.5, 0.5, 40) @ _look_at(np.array([3.0, -7.0, 2.0]), [0, 0, 0.5])
    points = rng.uniform(-30, 30, (5000, 3))
    planes = frustum_planes(clip)
    by_planes = (points @ planes[:, :3].T + planes[:, 3] >= 0).all(axis=1)
    h = np.concatenate([points, np.ones((len(points), 1))], axis=1) @ clip.T
    by_clip = (np.abs(h[:, :3]) <= h[:, 3:4]).all(axis=1)
    assert by_planes.any() and not by_planes.all()
    assert (by_planes == by_clip).all()


def test_action_boxes_are_made_only_for_the_actions_played():
    character, library = _character()
    crowd = _crowd(50)
    crowd.action[:] = 0
    seeing = Visibility(character, library)
    seeing.visible(crowd, np.eye(4))
    assert seeing._known.tolist() == [True, False]


def test_bins_and_statistics_count_the_visible_agents_only():
    character, library = _character()
    table = library.table
    crowd = _crowd(300, 1)
    clip = _perspective(45, 1.0, 0.1, 80) @ _look_at(np.array([0.0, -70.0, 3.0]), [0, 0, 0])
    visible = Visibility(character, library).visible(crowd, clip)
    assert 0 < visible.sum() < len(crowd)
    states = crowd.states_at(table, 0.3)
    seen = Crowd(crowd.action[visible], crowd.offset[visible], crowd.speed[visible], None)
    for policy in ("lru", "opt"):
        culled = plan_timeline(table, [states] * 3, 2, policy, visible_per_frame=[visible] * 3)
        alone = plan_timeline(table, [seen.states_at(table, 0.3)] * 3, 2, policy)
        for a, b in zip(culled, alone):
            assert a.bake_keys.tolist() == b.bake_keys.tolist()
            assert (a.stats.blended, a.stats.skinned) == (b.stats.blended, b.stats.skinned)
            assert a.stats.culled == len(crowd) - int(visible.sum())
            assert a.stats.as_dict()["visible"] == int(visible.sum())
    plan = Planner(table, 2).plan(states, visible=visible)
    assert len(plan.blended) == len(crowd)  # every agent keeps its state for another view
    assert culling_stats(None, 7) == {"visible": 7, "culled": 0}
    assert culling_stats(visible, len(crowd))["culled"] == plan.stats.culled
