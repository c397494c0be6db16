"""The add-on shell on the real bpy module: registration ledger, settings in the file, panel
errors, operators, and the draw handler's planning (one plan per scene frame)."""

import bpy
import numpy as np
import pytest
from conftest import ROOT

import crowd_cache_addon
from crowd_cache_addon import paths
from crowd_cache_addon.blender.demo_character import build_demo
from crowd_cache_addon.render.interface import agent_limit
from crowd_cache_addon.ui import (
    crowds,
    draw_handler,
    ledger,
    panels,
    registration,
    sources,
    state,
)

NOTHING = {
    "class": 0,
    "property": 0,
    "app_handler": 0,
    "draw_handler": 0,
    "menu": 0,
    "timer": 0,
}


def registered_counts():
    debug = registration._debug_state()
    return {k: debug[k] for k in NOTHING}, debug


@pytest.fixture(scope="module")
def addon():
    crowd_cache_addon.register()
    yield
    crowd_cache_addon.unregister()
    counts, debug = registered_counts()
    assert counts == NOTHING and debug["classes_in_blender"] == 0 and not debug["scene_property"]


@pytest.fixture
def empty_file(addon):
    bpy.ops.wm.read_homefile(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_homefile(use_empty=True)


def test_shaders_dir_is_beside_the_package_in_the_repository():
    assert paths.shaders_dir() == ROOT / "shaders"
    assert paths.shaders_dir().is_dir()


def test_register_and_unregister_twice_are_harmless():
    crowd_cache_addon.register()
    crowd_cache_addon.register()
    counts, debug = registered_counts()
    assert counts == {
        "class": 26,
        "property": 1,
        "app_handler": 6,
        "draw_handler": 1,
        "menu": 1,
        "timer": 0,
    }
    assert debug["classes_in_blender"] == 26 and debug["app_handlers_in_blender"] == 6
    assert debug["menu_entries_in_blender"] == 1
    assert hasattr(bpy.types, "CROWD_CACHE_PT_main") and debug["scene_property"]
    crowd_cache_addon.unregister()
    crowd_cache_addon.unregister()
    counts, debug = registered_counts()
    assert counts == NOTHING
    assert debug["classes_in_blender"] == 0 and debug["app_handlers_in_blender"] == 0
    assert debug["menu_entries_in_blender"] == 0
    assert not hasattr(bpy.types, "CROWD_CACHE_PT_main") and not debug["scene_property"]


def test_register_failing_halfway_leaves_nothing(monkeypatch):
    def fail(*_args):
        raise RuntimeError("injected failure")

    monkeypatch.setattr(ledger, "add_draw_handler", fail)  # the last step: everything else is done
    with pytest.raises(RuntimeError, match="injected failure"):
        crowd_cache_addon.register()
    counts, debug = registered_counts()
    assert counts == NOTHING
    assert debug["classes_in_blender"] == 0 and debug["app_handlers_in_blender"] == 0
    assert not debug["scene_property"]


def test_bad_crowds_give_one_line_and_never_raise_in_the_draw(empty_file):
    scene = empty_file
    mesh_obj = bpy.data.objects.new("Plain", bpy.data.meshes.new("Plain"))
    bare = bpy.data.objects.new("Bare", bpy.data.armatures.new("Bare"))
    for obj in (mesh_obj, bare):
        scene.collection.objects.link(obj)
    arm = build_demo(scene, name="Hero")
    empty_points = bpy.data.objects.new("NoPoints", bpy.data.meshes.new("NoPoints"))
    scene.collection.objects.link(empty_points)

    def crowd_settings(name, picked, **settings):
        item = crowds.add_crowd(scene, picked, name)  # valid only until the next add re-allocates
        for key, value in settings.items():
            setattr(item, key, value)

    expected = {
        "none": "Pick a character armature",
        "mesh": "Character 'Plain' is a mesh, not an armature",
        "bare": "Character 'Bare' deforms no mesh",
        "nocache": "Cache size is 0",
        "points": "Point object 'NoPoints' has no points",
        "noaction": "Add at least one action",
        "huge": f"Count {agent_limit() + 1} is over the limit of {agent_limit()} agents",
        "deleted": "",
    }
    crowd_settings("none", None)
    crowd_settings("mesh", None, character=mesh_obj)  # Python skips the picker's armature-only poll
    crowd_settings("bare", bare)
    crowd_settings("nocache", arm, cache_size=0)
    crowd_settings("points", arm, source="POINTS", point_object=empty_points)
    crowd_settings("noaction", arm)
    scene.crowd_cache.crowds["noaction"].actions.clear()
    crowd_settings("huge", arm, agent_count=agent_limit() + 1)
    crowd_settings("deleted", arm)
    by_name = scene.crowd_cache.crowds
    crowds.rebuild_crowd(scene, by_name["points"])
    crowds.rebuild_crowd(scene, by_name["deleted"])

    errors_before = state.counters["callback_errors"]
    assert draw_handler.draw_crowds(bpy.context) == 1  # only the good crowd
    for name, message in expected.items():
        error = state.runtime(scene, by_name[name]).error
        assert error.startswith(message) and "\n" not in error, (name, error)
        assert bool(error) == bool(message)

    bpy.data.objects.remove(arm)  # the character deleted while its crowds exist
    assert draw_handler.draw_crowds(bpy.context) == 0
    assert state.runtime(scene, by_name["deleted"]).error == "Pick a character armature"
    assert state.counters["callback_errors"] == errors_before


@pytest.fixture
def demo_crowd(empty_file):
    scene = empty_file
    arm = build_demo(scene, name="Hero")
    crowd_settings = crowds.add_crowd(scene, arm, "demo")
    crowd_settings.agent_count = 200
    crowds.rebuild_crowd(scene, crowd_settings)
    return scene, crowd_settings


def test_one_plan_per_scene_frame_shared_by_redraws(demo_crowd):
    scene, crowd_settings = demo_crowd
    scene.frame_set(10)
    plans = state.counters["plans"]
    assert draw_handler.draw_crowds(bpy.context) == 1
    assert draw_handler.draw_crowds(bpy.context) == 1  # a redraw (or another viewport), same frame
    assert state.counters["plans"] == plans + 1
    stats = state.runtime(scene, crowd_settings).stats
    assert stats["agents"] == 200 and stats["blended"] + stats["skinned"] == 200
    for frame in (11, 5, 60):  # forward, backward, a jump
        scene.frame_set(frame)
        draw_handler.draw_crowds(bpy.context)
    assert state.counters["plans"] == plans + 4
    crowd_settings.policy = "OPT"  # a settings change re-plans the same frame with a new cache
    draw_handler.draw_crowds(bpy.context)
    assert state.counters["plans"] == plans + 5
    assert state.runtime(scene, crowd_settings).error == ""
    assert state.counters["callback_errors"] == 0


def test_clear_cache_bakes_afresh(demo_crowd):
    scene, crowd_settings = demo_crowd
    crowd_settings.cache_size = state.runtime(
        scene, crowd_settings
    ).library.table.key_count  # room for every key
    draw_handler.draw_crowds(bpy.context)
    scene.frame_set(scene.frame_current + 1)
    draw_handler.draw_crowds(bpy.context)
    assert (
        state.runtime(scene, crowd_settings).stats["cache_updates"] == 0
    )  # the cache already holds it all
    crowds.clear_cache(scene, crowd_settings)
    assert state.runtime(scene, crowd_settings).stats == {}  # the panel shows placeholders again
    draw_handler.draw_crowds(bpy.context)
    assert state.runtime(scene, crowd_settings).stats["cache_updates"] > 0


def test_the_prefetch_setting_reaches_the_planner(demo_crowd):
    scene, crowd_settings = demo_crowd
    draw_handler.draw_crowds(bpy.context)
    assert state.runtime(scene, crowd_settings).planner.prefetch is False
    crowd_settings.prefetch = True
    draw_handler.draw_crowds(bpy.context)  # a new planner, and an empty cache to go with it
    assert state.runtime(scene, crowd_settings).planner.prefetch is True


def test_settings_survive_save_and_reopen(demo_crowd, tmp_path):
    scene, crowd_settings = demo_crowd
    crowd_settings.agent_count, crowd_settings.seed, crowd_settings.cache_size = 321, 7, 12
    crowd_settings.policy, crowd_settings.planner, crowd_settings.colour_mode = (
        "CLOCK",
        "COHERENT",
        "CACHE",
    )
    crowd_settings.prefetch = True
    crowd_settings.actions[0].weight = 2.5
    crowd_settings.keyframe_rate = 6.0
    saved = {
        name: getattr(crowd_settings, name)
        for name in (
            "name",
            "uid",
            "agent_count",
            "seed",
            "cache_size",
            "policy",
            "planner",
            "prefetch",
            "colour_mode",
            "keyframe_rate",
            "source",
            "area",
        )
    }
    path = tmp_path / "crowd.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    assert len(bpy.context.scene.crowd_cache.crowds) == 0
    bpy.ops.wm.open_mainfile(filepath=str(path))
    reopened = bpy.context.scene.crowd_cache.crowds[0]
    assert {name: getattr(reopened, name) for name in saved} == saved
    assert reopened.character.name == "Hero" and reopened.actions[0].weight == 2.5
    assert registered_counts()[0]["draw_handler"] == 1  # loads never add handlers
    # load_post marked the runtime dirty: the draw asks for a rebuild instead of using stale data
    assert draw_handler.draw_crowds(bpy.context) == 0
    assert state.runtime(bpy.context.scene, reopened).dirty
    crowds.rebuild_crowd(bpy.context.scene, reopened)
    assert draw_handler.draw_crowds(bpy.context) == 1


def test_operators_are_thin_and_report_errors(empty_file):
    scene = empty_file
    arm = build_demo(scene, name="Hero")
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.crowd_cache.add_crowd() == {"FINISHED"}
    crowd_settings = scene.crowd_cache.crowds[0]
    assert crowd_settings.character == arm and len(crowd_settings.actions) >= 1
    assert bpy.ops.crowd_cache.rebuild() == {"FINISHED"}
    assert bpy.ops.crowd_cache.clear_cache() == {"FINISHED"}
    crowd_settings.cache_size = 0
    with pytest.raises(RuntimeError, match="Cache size is 0"):
        bpy.ops.crowd_cache.rebuild()
    assert bpy.ops.crowd_cache.remove_crowd() == {"FINISHED"}
    assert len(scene.crowd_cache.crowds) == 0


def test_points_source_reads_attributes(empty_file):
    scene = empty_file
    arm = build_demo(scene, name="Hero")
    crowd_settings = crowds.add_crowd(scene, arm, "points")
    mesh = bpy.data.meshes.new("Spots")
    mesh.vertices.add(3)
    mesh.vertices.foreach_set("co", np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0]], np.float32).ravel())
    for name, kind, values in (
        ("crowd_offset", "FLOAT", [0.5, 1.0, 1.5]),
        ("crowd_scale", "FLOAT", [1.0, 2.0, 0.5]),
        ("crowd_action", "INT", [0, 1, 2]),
    ):
        mesh.attributes.new(name, kind, "POINT").data.foreach_set("value", values)
    quarter_turn = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]  # (w, x, y, z): 90 degrees about Z
    mesh.attributes.new("rotation", "QUATERNION", "POINT").data.foreach_set(
        "value", [1, 0, 0, 0] * 2 + quarter_turn
    )
    spots = bpy.data.objects.new("Spots", mesh)
    spots.location = (10, 0, 0)
    scene.collection.objects.link(spots)
    crowd_settings.source, crowd_settings.point_object = "POINTS", spots
    crowds.rebuild_crowd(scene, crowd_settings)
    table = state.runtime(scene, crowd_settings).library.table
    crowd = sources.points_crowd(
        crowd_settings, table, spots, bpy.context.evaluated_depsgraph_get()
    )
    assert np.allclose(crowd.offset, [0.5, 1.0, 1.5])
    assert list(crowd.action) == [i % len(table) for i in range(3)]
    assert np.allclose(crowd.transforms[:, :, 3], [[10, 0, 0], [11, 0, 0], [10, 2, 0]], atol=1e-6)
    assert np.allclose(crowd.transforms[1, :, :3], 2 * np.eye(3), atol=1e-6)
    assert np.allclose(
        crowd.transforms[2, :, :3], 0.5 * np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]), atol=1e-6
    )
    assert draw_handler.draw_crowds(bpy.context) == 1
    assert state.runtime(scene, crowd_settings).stats["agents"] == 3


def test_offscreen_draw_through_the_handler_function(demo_crowd):
    """Planned without a view first (no GPU), then drawn: the new GPU cache starts empty, so the
    planner restarts and bakes everything it uses; unregistering frees the GPU objects."""
    import gpu

    from crowd_cache_addon.render import viewport
    from crowd_cache_addon.render.camera import frame_crowd

    scene, crowd_settings = demo_crowd
    crowd_settings.agent_count, crowd_settings.cache_size, crowd_settings.colour_mode = (
        32,
        16,
        "CACHE",
    )
    scene.frame_set(1)
    assert draw_handler.draw_crowds(bpy.context) == 1
    rt = state.runtime(scene, crowd_settings)
    assert rt.renderer is None and rt.stats["drawn"] is False
    viewport.blender_backend()  # Blender's GPU in background mode
    camera = frame_crowd(rt.scatter_crowd.transforms, rt.character.bounds(), 1.0, "above")
    offscreen = gpu.types.GPUOffScreen(64, 64)
    try:
        with offscreen.bind():
            framebuffer = gpu.state.active_framebuffer_get()
            framebuffer.clear(color=(0.0, 0.0, 0.0, 1.0), depth=1.0)
            scene.frame_set(2)
            assert draw_handler.draw_crowds(bpy.context, camera) == 1, rt.error
            pixels = np.asarray(framebuffer.read_color(0, 0, 64, 64, 4, 0, "UBYTE")).ravel(
                order="F"
            )
    finally:
        offscreen.free()
    stats = rt.stats
    assert stats["drawn"] is True and stats["cache_updates"] == stats["resident"] > 0
    assert stats["hit_rate"] == 0.0  # nothing was resident in the new cache
    assert (pixels.reshape(64, 64, 4)[..., :3].sum(axis=-1) > 0).any()
    assert registration._debug_state()["gpu_objects"] == 1
    bpy.ops.wm.read_homefile(use_empty=True)  # load_pre frees the crowd's GPU objects
    assert registration._debug_state()["gpu_objects"] == 0
    assert state.counters["callback_errors"] == 0


def test_the_viewport_culls_what_its_view_does_not_see(demo_crowd):
    """Drawn through the handler with a view that sees part of the crowd: the plan counts the
    visible agents only, the statistics show visible and culled, and with Cull off every agent is
    planned and drawn, in the same picture."""
    import gpu

    from crowd_cache_addon.render import viewport
    from crowd_cache_addon.render.camera import frame_crowd

    scene, crowd_settings = demo_crowd
    crowd_settings.agent_count, crowd_settings.cache_size = 200, 16
    crowd_settings.colour_mode = "PLAIN"
    scene.frame_set(3)
    viewport.blender_backend()
    assert draw_handler.draw_crowds(bpy.context) == 1  # no view: planned only, nothing culled
    rt = state.runtime(scene, crowd_settings)
    assert rt.stats["culled"] == 0 and rt.stats["visible"] == 200
    camera = frame_crowd(rt.scatter_crowd.transforms, rt.character.bounds(), 1.0, "eye")
    pictures, stats = [], []
    offscreen = gpu.types.GPUOffScreen(96, 96)
    try:
        with offscreen.bind():
            framebuffer = gpu.state.active_framebuffer_get()
            for cull in (True, False):
                crowd_settings.cull = cull
                framebuffer.clear(color=(0.0, 0.0, 0.0, 1.0), depth=1.0)
                assert draw_handler.draw_crowds(bpy.context, camera) == 1, rt.error
                pixels = np.asarray(framebuffer.read_color(0, 0, 96, 96, 4, 0, "UBYTE"))
                pictures.append(pixels.ravel(order="F").reshape(96, 96, 4)[..., :3].astype(int))
                stats.append(dict(rt.stats))
    finally:
        offscreen.free()
    culled, every = stats
    assert culled["culled"] > 0 and culled["visible"] + culled["culled"] == 200
    assert culled["blended"] + culled["skinned"] == culled["visible"]
    assert every["culled"] == 0 and every["blended"] + every["skinned"] == 200
    assert (pictures[0].sum(axis=-1) > 0).mean() > 0.05  # agents are in the picture
    assert (np.abs(pictures[0] - pictures[1]).max(axis=-1) > 2).mean() <= 0.002
    assert state.counters["callback_errors"] == 0


def test_the_viewport_draws_levels_of_detail_and_counts_them(demo_crowd):
    """Levels of detail in the viewport, made at extraction: far agents of a small view draw
    coarser levels, counted per level in the statistics; off, every agent draws its full mesh;
    Colour By LOD draws."""
    import gpu

    from crowd_cache_addon.render import viewport
    from crowd_cache_addon.render.camera import frame_crowd

    scene, crowd_settings = demo_crowd
    crowd_settings.agent_count, crowd_settings.cache_size = 200, 16
    scene.frame_set(4)
    viewport.blender_backend()
    assert draw_handler.draw_crowds(bpy.context) == 1
    rt = state.runtime(scene, crowd_settings)
    assert rt.character.detail is not None and rt.character.detail.count == 4
    camera = frame_crowd(rt.scatter_crowd.transforms, rt.character.bounds(), 1.0, "above")
    stats = {}
    offscreen = gpu.types.GPUOffScreen(64, 64)
    try:
        with offscreen.bind():
            for lod_on, colour in ((True, "LOD"), (False, "PLAIN")):
                crowd_settings.lod, crowd_settings.colour_mode = lod_on, colour
                assert draw_handler.draw_crowds(bpy.context, camera) == 1, rt.error
                stats[lod_on] = dict(rt.stats)
                if lod_on:  # a redraw of the same frame and view: the same levels, no upload
                    levels = rt.levels
                    assert draw_handler.draw_crowds(bpy.context, camera) == 1, rt.error
                    assert rt.levels is levels
    finally:
        offscreen.free()
    on, off = stats[True]["levels"], stats[False]["levels"]
    assert sum(on) == sum(off) == stats[True]["visible"] == 200
    assert on[0] < 200 and sum(on[1:]) > 0  # 200 agents in 64 pixels: coarser levels
    assert off == [200, 0, 0, 0]
    assert state.counters["callback_errors"] == 0


def test_moving_a_point_replans_the_same_frame(empty_file):
    scene = empty_file
    crowd_settings = crowds.add_crowd(scene, build_demo(scene, name="Hero"), "points")
    mesh = bpy.data.meshes.new("Spots")
    mesh.vertices.add(2)
    spots = bpy.data.objects.new("Spots", mesh)
    scene.collection.objects.link(spots)
    crowd_settings.source, crowd_settings.point_object = "POINTS", spots
    crowds.rebuild_crowd(scene, crowd_settings)
    draw_handler.draw_crowds(bpy.context)
    draw_handler.draw_crowds(bpy.context)
    plans = state.counters["plans"]
    mesh.vertices[1].co = (3.0, 0.0, 0.0)
    mesh.update()
    bpy.context.view_layer.update()  # depsgraph_update_post: the crowd's plan is stale
    draw_handler.draw_crowds(bpy.context)
    assert state.counters["plans"] == plans + 1
    assert np.allclose(
        state.runtime(scene, crowd_settings).plan_crowd.transforms[1, :, 3], (3.0, 0.0, 0.0)
    )


def test_switching_the_agent_source_replans_the_same_frame(demo_crowd):
    """Source, point object and the random settings points also use take effect on the next
    redraw, not only on the next frame."""
    scene, crowd_settings = demo_crowd
    draw_handler.draw_crowds(bpy.context)
    assert state.runtime(scene, crowd_settings).stats["agents"] == 200
    mesh = bpy.data.meshes.new("Spots")
    mesh.vertices.add(3)
    spots = bpy.data.objects.new("Spots", mesh)
    scene.collection.objects.link(spots)
    crowd_settings.source, crowd_settings.point_object = "POINTS", spots
    draw_handler.draw_crowds(bpy.context)
    assert state.runtime(scene, crowd_settings).stats["agents"] == 3
    other = bpy.data.objects.new("Other", bpy.data.meshes.new("Other"))
    other.data.vertices.add(5)
    scene.collection.objects.link(other)
    crowd_settings.point_object = other
    draw_handler.draw_crowds(bpy.context)
    assert state.runtime(scene, crowd_settings).stats["agents"] == 5
    offsets = state.runtime(scene, crowd_settings).plan_crowd.offset.copy()
    crowd_settings.seed += 1
    draw_handler.draw_crowds(bpy.context)
    assert not np.array_equal(state.runtime(scene, crowd_settings).plan_crowd.offset, offsets)
    crowd_settings.source = "SCATTER"
    draw_handler.draw_crowds(bpy.context)
    assert state.runtime(scene, crowd_settings).stats["agents"] == 200
    assert state.runtime(scene, crowd_settings).error == ""


def test_undo_marks_crowds_dirty_and_nothing_dangles(demo_crowd):
    scene, crowd_settings = demo_crowd
    bpy.ops.ed.undo_push(message="start")  # background mode: two pushes start memfile undo
    bpy.ops.ed.undo_push(message="start")
    draw_handler.draw_crowds(bpy.context)
    crowd_settings.agent_count = 7
    bpy.ops.ed.undo_push(message="fewer agents")
    bpy.ops.ed.undo()
    scene = bpy.context.scene  # undo replaced every datablock: look everything up again
    crowd_settings = scene.crowd_cache.crowds["demo"]
    assert crowd_settings.agent_count == 200
    assert state.runtime(scene, crowd_settings).dirty
    assert draw_handler.draw_crowds(bpy.context) == 0  # asks for a rebuild, never raises
    crowds.rebuild_crowd(scene, crowd_settings)
    assert draw_handler.draw_crowds(bpy.context) == 1
    assert state.counters["callback_errors"] == 0


class RecordingLayout:
    """Stands in for bpy.types.UILayout, which background mode cannot create; it checks what the
    panels ask for against the real registered properties, operators and lists."""

    def __init__(self, lines):
        self.lines = lines

    def _child(self, *_args, **_kwargs):
        return RecordingLayout(self.lines)

    row = column = split = box = _child

    def label(self, text="", icon="NONE"):
        self.lines.append(("label", text, icon))

    def prop(self, data, name, **_kwargs):
        assert name in data.bl_rna.properties, name
        self.lines.append(("prop", name))

    def separator(self, **_kwargs):
        pass

    def operator(self, idname, **_kwargs):
        module, name = idname.split(".")
        operator = getattr(bpy.types, f"{module.upper()}_OT_{name}", None)
        assert operator is not None, idname
        self.lines.append(("operator", idname))
        return OperatorProperties(operator, self.lines)

    def template_list(self, list_type, _list_id, data, collection, active_data, active, **_kwargs):
        assert hasattr(bpy.types, list_type)
        assert collection in data.bl_rna.properties and active in active_data.bl_rna.properties
        self.lines.append(("list", collection))


class OperatorProperties:
    """What UILayout.operator returns: setting a property the operator lacks fails."""

    def __init__(self, operator, lines):
        object.__setattr__(self, "_operator", operator)
        object.__setattr__(self, "_lines", lines)

    def __setattr__(self, name, value):
        module, operator = self._operator.bl_idname.split(".")
        properties = getattr(getattr(bpy.ops, module), operator).get_rna_type().properties
        assert name in properties, (self._operator.bl_idname, name)
        self._lines.append(("operator property", name, value))


def _draw_panels(context):
    from crowd_cache_addon.ui import panels

    lines = []
    for cls in panels.CLASSES:
        if issubclass(cls, bpy.types.Panel) and (not hasattr(cls, "poll") or cls.poll(context)):
            stand_in = type("PanelStandIn", (), {"layout": RecordingLayout(lines)})()
            cls.draw(stand_in, context)  # the real draw code, on a layout that checks each call
    return lines


def test_panels_show_settings_stats_and_one_error_line(demo_crowd):
    scene, crowd_settings = demo_crowd
    lines = _draw_panels(bpy.context)
    assert not [line for line in lines if line[0] == "label" and line[1].startswith("Panel error")]
    shown = {line[1] for line in lines if line[0] == "prop"}
    assert {
        "character",
        "keyframe_rate",
        "agent_count",
        "cache_size",
        "policy",
        "planner",
        "prefetch",
        "colour_mode",
    } <= shown
    assert ("label", "–", "NONE") in lines  # statistics placeholders before the first draw
    assert ("operator", "crowd_cache.playblast") in lines  # the tools: range and current frame
    assert ("operator property", "current_frame_only", True) in lines
    menu = []
    panels.view_menu_entry(type("MenuStandIn", (), {"layout": RecordingLayout(menu)})(), None)
    assert menu == [("operator", "crowd_cache.playblast")]
    draw_handler.draw_crowds(bpy.context)
    lines = _draw_panels(bpy.context)
    assert ("label", "200", "NONE") in lines  # agents, from the stats store
    crowd_settings.cache_size = 0
    errors = [
        line for line in _draw_panels(bpy.context) if line[0] == "label" and line[2] == "ERROR"
    ]
    assert errors == [
        ("label", "Cache size is 0: give the keyframe cache at least one slot", "ERROR")
    ]


def test_every_operator_poll_returns_a_bool(empty_file):
    from crowd_cache_addon.ui import operators

    results = {cls.bl_idname: cls.poll(bpy.context) for cls in operators.CLASSES}
    assert all(isinstance(value, bool) for value in results.values()), results
    assert results["crowd_cache.add_crowd"] and not results["crowd_cache.rebuild"]  # no crowd yet


def test_point_rotations_match_blenders_own_conversions():
    from mathutils import Euler, Quaternion

    rng = np.random.default_rng(3)
    eulers = rng.uniform(-np.pi, np.pi, (5, 3))
    quaternions = rng.normal(size=(5, 4))
    ours_euler = sources._rotation_matrices(eulers, "FLOAT_VECTOR")
    ours_quaternion = sources._rotation_matrices(quaternions, "QUATERNION")
    for i in range(5):
        assert np.allclose(ours_euler[i], np.array(Euler(eulers[i], "XYZ").to_matrix()), atol=1e-6)
        expected = np.array(Quaternion(quaternions[i]).normalized().to_matrix())
        assert np.allclose(ours_quaternion[i], expected, atol=1e-6)


def test_non_finite_points_are_refused_by_name(empty_file):
    scene = empty_file
    crowd_settings = crowds.add_crowd(scene, build_demo(scene, name="Hero"), "points")
    mesh = bpy.data.meshes.new("Spots")
    mesh.vertices.add(2)
    mesh.attributes.new("crowd_speed", "FLOAT", "POINT").data.foreach_set("value", [1.0, np.nan])
    spots = bpy.data.objects.new("Spots", mesh)
    scene.collection.objects.link(spots)
    crowd_settings.source, crowd_settings.point_object = "POINTS", spots
    crowds.rebuild_crowd(scene, crowd_settings)
    assert draw_handler.draw_crowds(bpy.context) == 0
    assert state.runtime(scene, crowd_settings).error.startswith(
        "Point object 'Spots': 1 points have"
    )


def test_export_and_benchmark_operators(demo_crowd, tmp_path):
    scene, crowd_settings = demo_crowd
    crowd_settings.agent_count = 4
    path = tmp_path / "walk.exr"
    assert bpy.ops.crowd_cache.export_texture(filepath=str(path)) == {"FINISHED"}
    assert path.stat().st_size > 0 and (tmp_path / "walk.json").exists()
    result = crowds.benchmark_crowd(scene, crowd_settings, frames=1, resolution=(32, 32))
    assert result["agents"] == 4 and set(result["frame_ms"]) == {"cache", "skin", "baked", "static"}


def test_convert_to_objects_plays_each_agent_as_the_crowd_does(empty_file):
    """Blender's own deformation of the converted copies, at a frame where every agent sits on a
    keyframe, against the crowd's skinning of that keyframe (placed by the agent's transform)."""
    from crowd_cache_addon.blender.binding import character_meshes
    from crowd_cache_addon.core.skinning import skin_keyframe

    scene = empty_file
    scene.render.fps, scene.frame_end = 24, 48
    arm = build_demo(scene, name="Hero")
    crowd_settings = crowds.add_crowd(scene, arm, "converted")
    rt = crowds.rebuild_crowd(scene, crowd_settings)
    rate = rt.library.table.rates[0]
    mesh = bpy.data.meshes.new("Spots")
    mesh.vertices.add(2)
    mesh.vertices.foreach_set("co", [0.0, 0.0, 0.0, 3.0, 1.0, 0.0])
    mesh.attributes.new("crowd_action", "INT", "POINT").data.foreach_set("value", [0, 0])
    mesh.attributes.new("crowd_offset", "FLOAT", "POINT").data.foreach_set("value", [2 / rate, 0.0])
    mesh.attributes.new("crowd_speed", "FLOAT", "POINT").data.foreach_set("value", [1.0, 2.0])
    spots = bpy.data.objects.new("Spots", mesh)
    scene.collection.objects.link(spots)
    crowd_settings = scene.crowd_cache.crowds["converted"]
    crowd_settings.source, crowd_settings.point_object = "POINTS", spots
    crowd_settings.follow_points = False  # each agent plays at its crowd_speed where it stands
    objects_before = set(bpy.data.objects)

    collection = crowds.convert_to_objects(scene, crowd_settings)
    made = set(bpy.data.objects) - objects_before
    parts = character_meshes(arm, scene)
    assert made == set(collection.objects) and len(made) == 2 * (2 + len(parts))  # + carrier

    frame = round(24 / rate)  # one keyframe later at speed 1, two at speed 2
    scene.frame_set(frame)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    table = rt.library.table
    crowd = sources.points_crowd(crowd_settings, table, spots, depsgraph)
    states = crowd.states_at(table, frame / 24)
    assert list(states.keyframe) == [3, 2] and np.allclose(states.weight, 0.0, atol=1e-4)
    for i in range(2):
        expected, _ = skin_keyframe(rt.character, rt.library, 0, int(states.keyframe[i]))
        expected = expected @ crowd.transforms[i][:, :3].T + crowd.transforms[i][:, 3]
        got = []
        for part in parts:
            name = f"converted.{i:04d}.{part.object.name}"
            copy = bpy.data.objects[name].evaluated_get(depsgraph)
            data = copy.to_mesh()
            co = np.empty(len(data.vertices) * 3)
            data.vertices.foreach_get("co", co)
            world = np.array(copy.matrix_world)
            got.append(co.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3])
            copy.to_mesh_clear()
        error = np.abs(np.concatenate(got) - expected).max()
        assert error < 1e-3 * rt.character.diagonal, (i, error)


def test_a_removed_crowd_is_forgotten_on_the_next_draw(demo_crowd):
    scene, crowd_settings = demo_crowd
    draw_handler.draw_crowds(bpy.context)
    assert registration._debug_state()["runtimes"] == 1
    scene.crowd_cache.crowds.remove(0)  # from Python, or by an undo: no operator involved
    draw_handler.draw_crowds(bpy.context)
    assert registration._debug_state()["runtimes"] == 0


def test_convert_cancelled_or_failing_halfway_keeps_nothing(demo_crowd, monkeypatch):
    from crowd_cache_addon.blender import sampling
    from crowd_cache_addon.blender.binding import character_meshes
    from crowd_cache_addon.core.errors import CrowdCacheError

    scene, crowd_settings = demo_crowd
    crowd_settings.agent_count = 3
    before = (set(bpy.data.objects), set(bpy.data.collections))
    with pytest.raises(CrowdCacheError, match="cancelled after 1 of 3 agents"):
        crowds.convert_to_objects(scene, crowd_settings, progress=lambda done, total: done < 1)
    assert (set(bpy.data.objects), set(bpy.data.collections)) == before

    calls = []

    def failing_play(*args):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("injected failure")
        real_play(*args)

    real_play = sampling.play_on_strip
    monkeypatch.setattr(sampling, "play_on_strip", failing_play)
    with pytest.raises(RuntimeError, match="Internal error: RuntimeError: injected failure"):
        bpy.ops.crowd_cache.convert_to_objects()  # the operator reports one line (an ERROR)
    assert (set(bpy.data.objects), set(bpy.data.collections)) == before

    monkeypatch.setattr(sampling, "play_on_strip", real_play)
    assert bpy.ops.crowd_cache.convert_to_objects() == {"FINISHED"}
    parts = character_meshes(crowd_settings.character, scene)
    assert len(set(bpy.data.objects) - before[0]) == 3 * (2 + len(parts))  # + a carrier each


def test_the_panel_shows_what_extraction_warned_about(empty_file):
    scene = empty_file
    arm = build_demo(scene, name="Hero")
    body = next(ob for ob in scene.objects if ob.parent is arm and ob.type == "MESH")
    for group in body.vertex_groups:  # vertex 0 loses every weight: it will be bound to the root
        group.remove([0])
    crowd_settings = crowds.add_crowd(scene, arm, "demo")
    crowds.rebuild_crowd(scene, crowd_settings)
    draw_handler.draw_crowds(bpy.context)
    warnings = state.runtime(scene, crowd_settings).character.warnings
    assert any("no" in w and body.name in w for w in warnings), warnings
    infos = [
        line[1] for line in _draw_panels(bpy.context) if line[0] == "label" and line[2] == "INFO"
    ]
    assert infos == warnings


def test_the_cache_panel_suggests_a_size_from_the_forecast(demo_crowd):
    """From the agents planned last: their action shares and mean playback rates."""
    from crowd_cache_addon.core.forecast import action_shares, mean_rates, suggest_cache_size

    scene, crowd_settings = demo_crowd

    def expected(crowd):
        table = state.runtime(scene, crowd_settings).library.table
        shares = np.round(action_shares(table, crowd), 2)
        rates = tuple(np.round(mean_rates(table, crowd), 2))
        return suggest_cache_size(
            table, len(crowd), crowds.SUGGESTION_TARGET, tuple(shares / shares.sum()), rates
        )

    draw_handler.draw_crowds(bpy.context)
    rt = state.runtime(scene, crowd_settings)
    size = expected(rt.plan_crowd)
    assert 0 < size <= rt.library.table.key_count
    labels = [line[1] for line in _draw_panels(bpy.context) if line[0] == "label"]
    assert f"Suggested: {size} slots" in labels
    assert "(at most 10% skinned per frame)" in labels
    crowd_settings.agent_count = 2000  # the suggestion follows the crowd
    draw_handler.draw_crowds(bpy.context)
    assert len(rt.plan_crowd) == 2000
    assert crowds.suggested_cache_size(scene, crowd_settings) == expected(rt.plan_crowd)
    assert rt.dispersion < crowds.IN_STEP  # a scattered crowd: the forecast's own kind


def test_add_crowd_spaces_agents_by_the_characters_size(empty_file):
    scene = empty_file
    metres = build_demo(scene, name="Metres")
    centimetres = build_demo(scene, name="Centimetres")  # the same figure, 100 times larger
    centimetres.scale = (100.0, 100.0, 100.0)  # its mesh is a child: scaled with it
    bpy.context.view_layer.update()
    small = crowds.add_crowd(scene, metres, "m")
    large = crowds.add_crowd(scene, centimetres, "cm")
    assert small.area == pytest.approx(large.area / 100.0, rel=1e-4)
    body = metres.children[0]
    size = max(body.dimensions)
    side = int(np.ceil(np.sqrt(small.agent_count)))
    assert small.area == pytest.approx(sources.SPACING_PER_SIZE * size * side, rel=1e-4)
