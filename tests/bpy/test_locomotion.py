"""Crowds that walk, on the real bpy module: root motion found at extraction, feet that stay
put, agents that follow a Geometry Nodes path (and the user's file left as it was), and Convert to
Objects walking the same way."""

import bpy
import numpy as np
import pytest
from conftest import asset

import crowd_cache_addon
from crowd_cache_addon import api
from crowd_cache_addon.bench import locomotion as bench
from crowd_cache_addon.blender import example_path, snapshot, timeprobe
from crowd_cache_addon.blender.demo_character import DEMO_ACTIONS, build_demo
from crowd_cache_addon.core.skinning import skin_between
from crowd_cache_addon.ui import crowds, draw_handler, state


@pytest.fixture(scope="module")
def addon():
    crowd_cache_addon.register()
    yield
    crowd_cache_addon.unregister()


@pytest.fixture
def empty_file(addon):
    bpy.ops.wm.read_homefile(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_homefile(use_empty=True)


def test_the_demo_walk_and_run_travel_and_its_other_actions_stand():
    _, library = api.load_character("demo")
    motions = dict(zip(DEMO_ACTIONS, library.motions))
    assert motions["walk"].source == "root" and motions["walk"].speed == pytest.approx(0.88)
    assert motions["walk"].direction == pytest.approx([0.0, -1.0])  # the figure faces -Y
    assert motions["run"].source == "root" and motions["run"].speed == pytest.approx(2.4)
    for name in ("idle", "wave", "jump", "cheer"):
        assert not motions[name].travels, name
    walk = library.matrices[0]
    np.testing.assert_allclose(walk[-1], walk[0], atol=1e-5)  # the travel is out: a loop again
    _, in_place = api.load_character("demo", motions={"walk": "IN_PLACE"})
    assert not in_place.motions[0].travels and in_place.motions[0].detected_speed == pytest.approx(
        0.88
    )
    assert in_place.motions[1].travels  # the others keep their own mode


def test_cesiumman_walks_on_the_spot_and_travels_by_its_feet():
    path = str(asset("CesiumMan"))
    _, library = api.load_character(path)
    assert not library.actions[0].loop and not library.motions[0].travels  # not marked a loop
    _, library = api.load_character(path, loops={"*": True})
    motion = library.motions[0]
    assert motion.source == "feet" and len(motion.feet) == 4
    assert 0.6 < motion.speed < 1.0 and motion.direction[1] < -0.99  # ahead: -Y, at a stroll


@pytest.mark.parametrize("name", ["demo", "CesiumMan"])
def test_feet_stay_put_when_the_playback_matches_the_speed(name):
    """The goal: at most 1 cm per frame (24 fps) at the 95th percentile of the feet's stance
    slides, for agents whose speed drifts between 0.7 and 1.3 times the walk's stride speed."""
    if name != "demo":
        asset(name)  # skips where the shared assets are absent
    character, library, action = bench.load(name)
    motion = library.motions[action]
    track = bench.street(motion.speed, 12, action)
    matched = bench.measure(character, library, action, track, 96, True)[0]
    unmatched = bench.measure(character, library, action, track, 96, False)[0]
    assert matched["samples"] > 300 and matched["p95_cm"] <= 1.0, matched
    assert unmatched["p95_cm"] > 2 * matched["p95_cm"], unmatched


def _walkers_crowd(scene, count=24):
    walkers, _ = example_path.add_walkers(
        scene, count=count, speed_min=0.4, speed_max=2.4, surge=0.7
    )
    arm = build_demo(scene, name="Hero")
    crowd_settings = crowds.add_crowd(scene, arm, "street")
    for item in crowd_settings.actions:
        name = item.action.name
        item.use_speed_range = name in ("idle", "walk", "run")
        item.speed_min, item.speed_max = {"idle": (0, 0.3), "walk": (0.3, 1.4)}.get(name, (1.4, 99))
    crowd_settings.source, crowd_settings.point_object = "POINTS", walkers
    crowds.rebuild_crowd(scene, crowd_settings)
    return crowd_settings, walkers


def test_agents_follow_a_geometry_nodes_path_and_the_file_is_left_as_it_was(empty_file, tmp_path):
    scene = empty_file
    crowd_settings, walkers = _walkers_crowd(scene)
    scene.frame_set(30)
    before = snapshot.take()
    assert draw_handler.draw_crowds(bpy.context) == 1, state.runtime(scene, crowd_settings).error
    rt = state.runtime(scene, crowd_settings)
    crowd = rt.plan_crowd
    assert snapshot.take() == before and scene.frame_current == 30  # nothing of the user's moved
    # Each agent faces where its point goes and plays by its speed.
    depsgraph = bpy.context.evaluated_depsgraph_get()

    def positions(frame):
        return timeprobe.evaluate_at(
            scene, walkers, [frame], lambda ev: np.array([v.co for v in ev.data.vertices])
        )[frame]

    velocity = (positions(31) - positions(29))[:, :2] * 12.0  # m/s, central difference
    order = crowd.ids
    facing = -crowd.transforms[:, :2, 1]  # the character's front (-Y), placed
    heading = velocity[order] / np.linalg.norm(velocity[order], axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", facing, heading) > 0.99).all()
    names = [item.action.name for item in crowd_settings.actions]
    speed = np.linalg.norm(velocity[order], axis=1)
    assert set(np.array(names)[crowd.action]) <= {"idle", "walk", "run"}
    walking = np.array(names)[crowd.action] == "walk"
    # Walking below its range's 1.4 m/s, or just above while a switch to the run waits for a foot
    # to land (at most half a cycle).
    assert walking.any() and (speed[walking] < 1.4 * 1.25).all()
    stride = rt.library.motions[names.index("walk")].speed
    np.testing.assert_allclose(crowd.speed[walking], speed[walking] / stride, rtol=0.05)
    assert walkers.evaluated_get(depsgraph).data is not None
    # A fresh start at frame 30 (a farm chunk) plays the same phases as the pass that got there.
    scene.frame_set(31)
    draw_handler.draw_crowds(bpy.context)
    played = rt.plan_crowd.offset.copy()
    rt.followers = None
    draw_handler.draw_crowds(bpy.context)
    assert rt.plan is not None and np.array_equal(rt.plan_crowd.offset, played)
    # Saved, the file has no probe scene in it (save_pre takes it out).
    assert bpy.data.scenes.get(timeprobe.PROBE_SCENE) is not None
    path = str(tmp_path / "street.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    with bpy.data.libraries.load(path) as (data_from, _):
        assert timeprobe.PROBE_SCENE not in data_from.scenes and "Scene" in data_from.scenes


def test_scattered_walkers_walk_and_stay_in_the_area(empty_file):
    scene = empty_file
    arm = build_demo(scene, name="Hero")
    crowd_settings = crowds.add_crowd(scene, arm, "walkers")
    crowd_settings.agent_count, crowd_settings.area, crowd_settings.boundary = 50, 10.0, "TURN"
    crowds.rebuild_crowd(scene, crowd_settings)
    rt = state.runtime(scene, crowd_settings)
    seen = []
    for frame in (1, 48, 480):
        scene.frame_set(frame)
        draw_handler.draw_crowds(bpy.context)
        seen.append(rt.plan_crowd.transforms[:, :2, 3].copy())
    names = np.array([item.action.name for item in crowd_settings.actions])[rt.plan_crowd.action]
    travels = np.isin(names, ["walk", "run"])
    moved = np.linalg.norm(seen[1] - seen[0], axis=1)
    assert (moved[travels] > 0.5).all() and (moved[~travels] == 0).all()
    assert np.abs(seen[2]).max() <= 5.0 + 1e-4  # turned back at the edges for 20 s


def test_the_panel_shows_each_actions_travel(empty_file):
    from crowd_cache_addon.ui import panels

    scene = empty_file
    arm = build_demo(scene, name="Hero")
    crowd_settings = crowds.add_crowd(scene, arm, "walkers")
    crowds.rebuild_crowd(scene, crowd_settings)

    class Layout:  # stands in for bpy.types.UILayout: the labels drawn
        labels = []

        def _self(self, *_args, **_kwargs):
            return self

        row = column = split = _self

        def prop(self, *_args, **_kwargs):
            pass

        operator = template_list = prop

        def label(self, text="", **_):
            self.labels.append(text)

    shown = {}
    for index, item in enumerate(crowd_settings.actions):  # the selected action's Travel row
        crowd_settings.active_action = index
        Layout.labels = []
        panel = type("PanelStandIn", (), {"layout": Layout()})()
        panels.CROWD_CACHE_PT_character.draw(panel, bpy.context)
        shown[item.action.name] = Layout.labels[Layout.labels.index("Travel") + 1]
    assert shown["walk"] == "0.88 m/s (root)" and shown["run"] == "2.40 m/s (root)"
    assert shown["idle"] == "in place"


def _converted_vertices(crowd_settings, agent, depsgraph):
    from crowd_cache_addon.blender.binding import character_meshes

    got = []
    for binding in character_meshes(crowd_settings.character, bpy.context.scene):
        part = binding.object
        copy = bpy.data.objects[f"{crowd_settings.name}.{agent:04d}.{part.name}"].evaluated_get(
            depsgraph
        )
        data = copy.to_mesh()
        co = np.empty(len(data.vertices) * 3)
        data.vertices.foreach_get("co", co)
        world = np.array(copy.matrix_world)
        got.append(co.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3])
        copy.to_mesh_clear()
    return np.concatenate(got)


def _crowd_vertices(rt, crowd, agent, seconds):
    s = crowd.states_at(rt.library.table, seconds)
    v, _ = skin_between(
        rt.character,
        rt.library,
        int(s.action[agent]),
        int(s.keyframe[agent]),
        float(s.weight[agent]),
    )
    t = crowd.transforms[agent].astype(np.float64)
    return v @ t[:, :3].T + t[:, 3]


def test_convert_to_objects_walks_where_the_crowd_walks(empty_file):
    """Walkers on the scatter grid, at frames where they sit on a keyframe: Blender's own mesh of
    the converted copies against the crowd's skinning, placed where the crowd puts them."""
    scene = empty_file
    scene.render.fps, scene.frame_start, scene.frame_end = 24, 1, 40
    arm = build_demo(scene, name="Hero")
    crowd_settings = crowds.add_crowd(scene, arm, "walkers")
    for item in crowd_settings.actions:
        item.weight = float(item.action.name == "walk")
    (
        crowd_settings.agent_count,
        crowd_settings.area,
        crowd_settings.offset_randomness,
        crowd_settings.boundary,
    ) = 2, 50.0, 0.0, "FREE"
    rt = crowds.rebuild_crowd(scene, crowd_settings)
    crowds.convert_to_objects(scene, crowd_settings)
    diagonal = rt.character.diagonal
    for frame in (3, 15, 36):  # walk: 8 keyframes a second, offsets 0: a key every 3 frames
        scene.frame_set(frame)
        crowd = draw_handler.crowd_for_frame(bpy.context, crowd_settings, rt)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for i in range(2):
            expected = _crowd_vertices(rt, crowd, i, frame / 24)
            got = _converted_vertices(crowd_settings, i, depsgraph)
            assert np.abs(got - expected).max() < 1e-3 * diagonal, (frame, i)
    assert np.linalg.norm(crowd.transforms[0, :2, 3] - rt.scatter_crowd.transforms[0, :2, 3]) > 1.0


def test_convert_to_objects_follows_the_path_as_the_crowd_does(empty_file):
    """Agents on the Geometry Nodes path, whose speed and action change: the converted copies'
    centres against the crowd's, frame by frame (between keyframes Blender's own pose differs a
    little from the blend of two keyframes, so the centres, not every vertex)."""
    scene = empty_file
    scene.frame_start, scene.frame_end = 1, 36
    crowd_settings, _ = _walkers_crowd(scene, count=4)
    rt = state.runtime(scene, crowd_settings)
    crowds.convert_to_objects(scene, crowd_settings)
    played = []
    for frame in (2, 17, 35):
        scene.frame_set(frame)
        crowd = draw_handler.crowd_for_frame(bpy.context, crowd_settings, rt)
        played.append(crowd.action)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for i in range(len(crowd)):
            expected = _crowd_vertices(rt, crowd, i, frame / 24).mean(axis=0)
            got = _converted_vertices(crowd_settings, i, depsgraph).mean(axis=0)
            assert np.linalg.norm(got - expected) < 0.02, (frame, i, got, expected)
    assert (np.array(played) != played[0]).any()  # an agent changed action on the way
