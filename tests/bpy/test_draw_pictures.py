"""The add-on's draw function (ui.draw_handler.draw_crowds, what the SpaceView3D handler calls),
drawn headless into an offscreen colour + depth buffer after setting up a crowd of the demo
character through the api: what the picture shows must agree with the crowd and its statistics."""

import bpy
import numpy as np
import pytest

import crowd_cache_addon
from crowd_cache_addon.blender.demo_character import DEMO_ACTIONS, build_demo
from crowd_cache_addon.render import viewport
from crowd_cache_addon.render.camera import Camera, frame_crowd, look_at, perspective
from crowd_cache_addon.ui import crowds, draw_handler, state

SIZE = (240, 160)
BACKGROUND = (0.0, 0.0, 0.0, 1.0)


@pytest.fixture(scope="module")
def addon():
    crowd_cache_addon.register()
    viewport.blender_backend()  # Blender's GPU, initialised headless
    yield
    bpy.ops.wm.read_homefile(use_empty=True)
    crowd_cache_addon.unregister()


def new_crowd(**settings):
    """A fresh empty file, the demo character and one crowd playing all its actions."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    crowd_settings = crowds.add_crowd(scene, build_demo(scene, name="Extra"), "Crowd")
    crowd_settings.actions.clear()
    for name in DEMO_ACTIONS:
        crowd_settings.actions.add().action = bpy.data.actions[name]
    for name, value in settings.items():
        setattr(crowd_settings, name, value)
    crowds.rebuild_crowd(scene, crowd_settings)
    return scene, crowd_settings


def draw(camera):
    """draw_crowds into a fresh offscreen buffer: (number drawn, (h, w, 3) uint8, (h, w) depth)."""
    import gpu

    width, height = SIZE
    colour = gpu.types.GPUTexture(SIZE, format="RGBA8")
    depth = gpu.types.GPUTexture(SIZE, format="DEPTH_COMPONENT32F")
    framebuffer = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=colour)
    with framebuffer.bind():
        gpu.state.viewport_set(0, 0, width, height)
        framebuffer.clear(color=BACKGROUND, depth=1.0)
        drawn = draw_handler.draw_crowds(bpy.context, camera)
        rgba = framebuffer.read_color(0, 0, width, height, 4, 0, "UBYTE")
        z = framebuffer.read_depth(0, 0, width, height)
    rgb = np.asarray(rgba, dtype=np.uint8).ravel(order="F").reshape(height, width, 4)[..., :3]
    return drawn, rgb, np.asarray(z, dtype=np.float32).ravel(order="F").reshape(height, width)


def above(scene, crowd_settings):
    rt = state.runtime(scene, crowd_settings)
    crowd = draw_handler.crowd_for_frame(bpy.context, crowd_settings, rt)
    return frame_crowd(crowd.transforms, rt.character.bounds(), SIZE[0] / SIZE[1], "above")


def test_the_crowd_covers_a_plausible_share_and_stands_in_front_of_the_far_plane(addon):
    scene, crowd_settings = new_crowd(agent_count=100, area=12.0)
    scene.frame_set(12)
    drawn, rgb, depth = draw(above(scene, crowd_settings))
    assert drawn == 1 and state.runtime(scene, crowd_settings).error == ""
    covered = rgb.max(axis=2) > 0
    # 100 agents framed from above: people, not a blob and not specks (measured: 19%).
    assert 0.04 < covered.mean() < 0.4, covered.mean()
    # Every crowd pixel wrote its depth, nothing else did, and all of it is inside the frustum.
    assert np.array_equal(covered, depth < 1.0)
    assert depth[covered].min() > 0.0
    # Agents stand apart: a plausible count of separate figures across a middle row.
    row = covered[SIZE[1] // 2]
    assert np.count_nonzero(row[1:] & ~row[:-1]) >= 10  # measured: 26


def test_nearer_agents_occlude_farther_ones(addon):
    """Two agents on one line of sight: drawn together, every pixel shows whichever of the two
    drawn alone is nearer there (colour and depth), and the near one hides part of the far one."""
    scene, crowd_settings = new_crowd(colour_mode="PLAIN")
    mesh = bpy.data.meshes.new("Spots")
    mesh.vertices.add(2)
    mesh.attributes.new("crowd_action", "INT", "POINT").data.foreach_set("value", [0, 1])
    mesh.attributes.new("crowd_offset", "FLOAT", "POINT").data.foreach_set("value", [0.3, 0.7])
    spots = bpy.data.objects.new("Spots", mesh)
    scene.collection.objects.link(spots)
    crowd_settings.source, crowd_settings.point_object = "POINTS", spots
    crowds.rebuild_crowd(scene, crowd_settings)
    height = float(
        np.ptp(np.asarray(state.runtime(scene, crowd_settings).character.bounds())[:, 2])
    )
    camera = Camera(
        look_at((0.0, -3.0 * height, 0.6 * height), (0.0, 0.0, 0.5 * height)),
        perspective(40.0, SIZE[0] / SIZE[1], 0.05 * height, 20.0 * height),
    )
    near, far, away = (0.0, -height, 0.0), (0.15 * height, height, 0.0), (500.0, 0.0, 0.0)

    def placed(first, second):
        mesh.vertices[0].co, mesh.vertices[1].co = first, second
        mesh.update()
        bpy.context.view_layer.update()  # the crowd follows its points on the next draw
        drawn, rgb, depth = draw(camera)
        assert drawn == 1, state.runtime(scene, crowd_settings).error
        return rgb.astype(np.int16), depth

    near_rgb, near_depth = placed(near, away)
    far_rgb, far_depth = placed(away, far)
    rgb, depth = placed(near, far)
    overlap = (near_depth < 1.0) & (far_depth < 1.0)
    assert overlap.sum() > 0.4 * (far_depth < 1.0).sum(), (
        "the near agent should hide the far one"
    )  # 70%
    assert (near_depth[overlap] < far_depth[overlap]).all()
    assert np.allclose(depth, np.minimum(near_depth, far_depth), atol=1e-6)
    expected = np.where((near_depth <= far_depth)[..., None], near_rgb, far_rgb)
    assert (np.abs(rgb - expected).max(axis=2) > 2).mean() < 0.001


def state_shares(rgb) -> tuple[float, float]:
    """(blended share, skinned share) of the crowd's pixels in colour mode "by cache state":
    blended agents are green, skinned ones orange, whatever the light."""
    r, g = rgb[..., 0].astype(int), rgb[..., 1].astype(int)
    covered = rgb.max(axis=2) > 0
    # Studio lighting's highlights whiten a few pixels: the channels' order is what tells.
    green, orange = covered & (g > r), covered & (r > g)
    assert (green | orange).sum() > 0.97 * covered.sum()  # every crowd pixel is one or the other
    return green.sum() / covered.sum(), orange.sum() / covered.sum()


def test_cache_state_colours_track_the_blended_share(addon):
    scene, crowd_settings = new_crowd(agent_count=100, area=12.0, colour_mode="CACHE")
    keys = state.runtime(scene, crowd_settings).library.table.key_count
    camera = above(scene, crowd_settings)
    shares = []
    for size in (1, 6, 16, keys):
        crowd_settings = scene.crowd_cache.crowds[0]
        crowd_settings.cache_size = size  # a new cache: the next draws fill it
        for frame in (20, 21, 22):
            scene.frame_set(frame)
            drawn, rgb, _ = draw(camera)
        assert drawn == 1, state.runtime(scene, crowd_settings).error
        stats = state.runtime(scene, crowd_settings).stats
        blended_pixels, _ = state_shares(rgb)
        blended_agents = stats["blended"] / stats["agents"]
        shares.append((size, blended_agents, blended_pixels, stats["hit_rate"]))
        assert abs(blended_pixels - blended_agents) < 0.12, shares
    (_, none_agents, none_pixels, _), *_, (_, all_agents, all_pixels, _) = shares
    assert none_agents == 0.0 and none_pixels == 0.0  # one slot never holds both keys of a pose
    # Room for every key: every agent blends (a key an agent reaches for the first time is baked
    # on demand that frame, so the hit rate may stay below 1).
    assert all_agents == 1.0 and all_pixels == 1.0
    pixels = [share for _, _, share, _ in shares]
    assert pixels == sorted(pixels) and 0.0 < pixels[1] < 1.0, shares

    crowd_settings.cache_size = 0  # refused: the panel says so and nothing is drawn
    drawn, rgb, depth = draw(camera)
    assert drawn == 0 and state.runtime(scene, crowd_settings).error.startswith("Cache size is 0")
    assert rgb.max() == 0 and depth.min() == 1.0
    assert state.counters["callback_errors"] == 0


def test_unregister_lets_go_of_the_shared_backend(addon):
    scene, crowd_settings = new_crowd(agent_count=4, area=2.0)
    assert draw(above(scene, crowd_settings))[0] == 1
    backend = viewport.blender_backend()  # the one the draw used
    crowd_cache_addon.unregister()
    crowd_cache_addon.register()
    assert viewport.blender_backend() is not backend


def test_a_failed_draw_lets_the_cache_go_and_the_next_draw_starts_afresh(addon, monkeypatch):
    scene, crowd_settings = new_crowd(agent_count=20, area=6.0, cache_size=8)
    scene.frame_set(5)
    camera = above(scene, crowd_settings)
    assert draw(camera)[0] == 1
    rt = state.runtime(scene, crowd_settings)
    monkeypatch.setattr(viewport, "draw_plan", lambda *args, **kwargs: "injected failure")
    scene.frame_set(6)
    assert draw(camera)[0] == 0 and rt.error == "injected failure" and rt.renderer is None
    monkeypatch.undo()
    drawn, rgb, _ = draw(camera)
    assert drawn == 1 and rgb.max() > 0
    # The planner restarted with the new, empty GPU cache: every resident key was baked just now,
    # none is assumed from the frame whose bakes never happened.
    assert rt.stats["cache_updates"] == rt.stats["resident"] > 0
