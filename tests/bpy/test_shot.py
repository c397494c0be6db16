"""Shots on the real bpy module: the camera as Blender projects it, the set as Workbench renders
it, the crowd drawn by the viewport's own draw function and depth tested against the set both
ways, the planner's state machine shared with the viewport, a point crowd that Geometry Nodes
moves, and the playblast's files (docs/rendering.md, "Shots")."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from dump import differences, rna, take
from fixtures_shot import build_shot
from mathutils import Vector

import crowd_cache_addon
from crowd_cache_addon.blender import camera as blender_camera
from crowd_cache_addon.blender import compat
from crowd_cache_addon.blender.workbench import NOTHING, SetRender
from crowd_cache_addon.core.errors import CrowdCacheError
from crowd_cache_addon.render.camera import Camera
from crowd_cache_addon.render.shot import CrowdLayer, view_depth
from crowd_cache_addon.ui import crowds, draw_handler, shot, state


@pytest.fixture(scope="module")
def addon():
    crowd_cache_addon.register()
    yield
    crowd_cache_addon.unregister()


@pytest.fixture(scope="module")
def saved_shot(addon, tmp_path_factory):
    return build_shot(tmp_path_factory.mktemp("shot") / "shot.blend")


def open_shot(path):
    bpy.ops.wm.open_mainfile(filepath=str(path))
    return bpy.context.scene


def shot_camera(scene):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    view, projection = blender_camera.camera_matrices(scene, scene.camera, depsgraph)
    return Camera(view=view, projection=projection)


def crowd_only(camera, size):
    """What the viewport draw function draws for `camera` now, on an empty buffer."""
    layer = CrowdLayer(*size)
    try:
        colour, depth = layer.draw(lambda: draw_handler.draw_crowds(bpy.context, camera))
    finally:
        layer.free()
    return colour, view_depth(depth, camera.projection)


# -- the camera ---------------------------------------------------------------------------------

CAMERAS = {
    "perspective": {},
    "shifted, vertical fit": {"shift_x": 0.15, "shift_y": -0.1, "sensor_fit": "VERTICAL"},
    "long lens, horizontal fit": {"lens": 85.0, "sensor_fit": "HORIZONTAL", "clip_start": 2.0},
    "orthographic": {"type": "ORTHO", "ortho_scale": 9.0, "shift_x": 0.2},
}


@pytest.mark.parametrize("settings", CAMERAS.values(), ids=CAMERAS.keys())
@pytest.mark.parametrize("pixel_aspect", [(1.0, 1.0), (2.0, 1.0)], ids=["square", "wide pixels"])
def test_camera_projects_as_blenders_own_world_to_camera_view(settings, pixel_aspect):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    camera = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.location, camera.rotation_euler = (1.0, -9.0, 2.5), (np.radians(80), 0.1, 0.3)
    for name, value in settings.items():
        setattr(camera.data, name, value)
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    scene.render.resolution_percentage = 50  # world_to_camera_view ignores the percentage
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = pixel_aspect
    assert blender_camera.render_size(scene) == (960, 540)
    view, projection = blender_camera.camera_matrices(
        scene, camera, bpy.context.evaluated_depsgraph_get()
    )
    points = np.random.default_rng(1).uniform((-6, -2, -2), (6, 12, 6), (200, 3))
    clip = (projection.astype(np.float64) @ view) @ np.c_[points, np.ones(len(points))].T
    ours = (clip[:2] / clip[3]).T * 0.5 + 0.5  # normalised picture coordinates, as Blender's
    blender = np.array([tuple(world_to_camera_view(scene, camera, Vector(p))) for p in points])
    in_front = blender[:, 2] > 0.1
    assert in_front.sum() > 100
    assert np.abs(ours[in_front] - blender[in_front, :2]).max() < 1e-4
    planar = -(view.astype(np.float64) @ np.c_[points, np.ones(len(points))].T)[2]
    assert np.allclose(planar[in_front], blender[in_front, 2], atol=1e-4)


def test_a_rounded_picture_size_frames_the_set_as_workbench_renders_it():
    """At 37 % the picture is 710 x 399, a little wider than 16:9: Blender renders that shape, so
    the crowd's camera must too. A small square's centre in Workbench's picture is where the
    camera matrices put it."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    camera = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.location, camera.rotation_euler = (0.0, -10.0, 1.0), (np.radians(90), 0.0, 0.0)
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    scene.render.resolution_percentage = 37
    assert blender_camera.render_size(scene) == (710, 399)
    centre = np.array([3.1, 0.0, 1.9])
    bpy.ops.mesh.primitive_plane_add(size=0.12, location=centre, rotation=(np.radians(90), 0, 0))
    with SetRender(scene, bpy.context.view_layer.name) as workbench:
        _colour, depth = workbench.frame(1, camera)
    rows, columns = np.nonzero(depth < NOTHING)
    assert 20 < len(rows) < 400
    view, projection = blender_camera.camera_matrices(
        scene, camera, bpy.context.evaluated_depsgraph_get()
    )
    clip = projection.astype(np.float64) @ view @ np.append(centre, 1.0)
    x, y = (clip[:2] / clip[3] + 1.0) / 2.0 * (710, 399)
    assert abs(columns.mean() + 0.5 - x) < 0.5 and abs(rows.mean() + 0.5 - (399 - y)) < 0.5


def test_a_missing_or_unusable_camera_is_one_line(addon):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    with pytest.raises(CrowdCacheError, match="has no camera") as error:
        blender_camera.scene_camera(scene)
    assert "\n" not in str(error.value)
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    scene.collection.objects.link(lamp)
    with pytest.raises(CrowdCacheError, match="'Lamp' is a light, not a camera"):
        blender_camera.scene_camera(scene, "Lamp")
    with pytest.raises(CrowdCacheError, match="has no object 'Nobody'"):
        blender_camera.scene_camera(scene, "Nobody")
    pano = bpy.data.objects.new("Pano", bpy.data.cameras.new("Pano"))
    pano.data.type = "PANO"
    scene.collection.objects.link(pano)
    with pytest.raises(CrowdCacheError, match="panoramic"):
        blender_camera.scene_camera(scene, "Pano")


# -- the set ------------------------------------------------------------------------------------


def test_the_set_is_workbench_as_blender_writes_it_and_its_depth_is_the_planes(saved_shot):
    scene = open_shot(saved_shot)
    with SetRender(scene, bpy.context.view_layer.name) as workbench:
        colour, depth = workbench.frame(1, scene.camera)
        copy_name = workbench.copy.name
        assert copy_name in bpy.data.scenes
    assert copy_name not in bpy.data.scenes and "Render Result" not in bpy.data.images
    # Blender's own Workbench render of the same scene, written as PNG with the Standard view
    # transform (Solid mode's) and no dither: the colours agree within rounding.
    copy = scene.copy()
    try:
        copy.render.engine = "BLENDER_WORKBENCH"
        copy.render.dither_intensity = 0.0
        copy.view_settings.view_transform, copy.view_settings.look = "Standard", "None"
        compat.set_file_format(copy.render.image_settings, "PNG")
        copy.render.filepath = str(saved_shot) + ".workbench.png"
        copy.render.use_file_extension = False
        bpy.ops.render.render(write_still=True, scene=copy.name)
    finally:
        bpy.data.scenes.remove(copy)
    image = bpy.data.images.load(str(saved_shot) + ".workbench.png")
    width, height = image.size
    pixels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    for leftover in [i for i in bpy.data.images if i.name == "Render Result"]:
        bpy.data.images.remove(leftover)
    blender = np.round(pixels.reshape(height, width, 4)[::-1, :, :3] * 255).astype(int)
    assert colour.shape == blender.shape
    assert np.abs(colour.astype(int) - blender).max() <= 1
    # Depth: the distance from the camera's plane, as the crowd's view_depth gives it.
    camera = shot_camera(scene)
    sky = depth >= NOTHING
    assert 0.05 < sky.mean() < 0.7  # the back wall is 4 m tall, the sky shows above it
    middle = depth[int(0.42 * height), width // 2]  # on the back wall, above the crowd
    wall_point = np.array([0.0, 5.9, 3.0, 1.0])
    expected = -(camera.view.astype(np.float64) @ wall_point)[2]
    assert abs(middle - expected) < 0.3


# -- the crowd in the set -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def frame_two(saved_shot):
    """Frame 2 of the saved shot: picture and mask from Shot, the set alone, the crowd alone."""
    scene = open_shot(saved_shot)
    renderer = shot.Shot(bpy.context)
    try:
        renderer.frame(1)
        picture, mask, stats, _times = renderer.frame(2)
    finally:
        renderer.close()
    camera = shot_camera(scene)
    with SetRender(scene, bpy.context.view_layer.name) as workbench:
        set_rgb, set_depth = workbench.frame(2, scene.camera)
    colour, depth = crowd_only(camera, renderer.size)  # the same plan: nothing is baked again
    # Where the agents stand, as distances from the camera's plane.
    placements = state.runtime(scene, scene.crowd_cache.crowds[0]).plan_crowd.transforms[:, :, 3]
    standing = -(camera.view.astype(np.float64) @ np.c_[placements, np.ones(len(placements))].T)[2]
    return picture, mask, stats, set_rgb, set_depth, colour, depth, standing


def test_the_crowds_depth_is_in_the_sets_units(frame_two):
    depth, standing = frame_two[6], frame_two[7]
    agents = np.isfinite(depth)
    reach = 0.6  # an agent's body and limbs around where it stands, metres
    assert abs(float(depth[agents].min()) - standing.min()) < reach
    assert abs(float(depth[agents].max()) - standing.max()) < reach


def test_a_wall_hides_the_agents_behind_it_and_agents_hide_the_back_wall(frame_two):
    picture, mask, _stats, set_rgb, set_depth, colour, depth, _standing = frame_two
    agents = np.isfinite(depth)
    nearest_agent = float(depth[agents].min())
    front_wall = set_depth < nearest_agent - 0.5
    hidden = front_wall & agents  # agents stand behind the front wall there
    assert hidden.sum() > 200, "the test needs agents behind the wall"
    assert not mask[front_wall].any()
    assert (picture[front_wall] == set_rgb[front_wall]).all()
    seen = agents & ~front_wall
    assert seen.sum() > 200 and mask[seen].all()
    over_back_wall = seen & (set_depth < NOTHING) & (set_depth > float(depth[agents].max()))
    assert over_back_wall.sum() > 100  # agents in front of the back wall hide it
    assert (picture[over_back_wall] != set_rgb[over_back_wall]).any(axis=1).mean() > 0.95
    half = mask.shape[1] // 2  # the wall's side shows the wall, the other side agents
    assert mask[:, :half].mean() < 0.2 * mask[:, half:].mean()


def test_the_crowds_pixels_are_what_the_viewport_draw_function_draws(frame_two):
    picture, mask, stats, _set_rgb, _set_depth, colour, _depth, _standing = frame_two
    differ = np.abs(picture[mask].astype(int) - colour[mask][:, :3].astype(int)).max(axis=1) > 2
    assert mask.sum() > 500
    assert differ.mean() <= 0.001
    assert [s["crowd"] for s in stats] == ["Crowd"] and stats[0]["agents"] == 36
    assert stats[0]["visible"] + stats[0]["culled"] == 36  # the shot's camera culls


def test_a_playblast_plans_as_playing_does(saved_shot):
    scene = open_shot(saved_shot)
    crowd_settings = scene.crowd_cache.crowds[0]
    crowds.built_crowd(scene, crowd_settings)
    camera = shot_camera(scene)
    played = []
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        crowd_only(camera, (64, 36))
        played.append(state.runtime(scene, crowd_settings).plan.stats.as_dict())
    crowds.clear_cache(scene, crowd_settings)  # back to a cold cache, as when the file was opened
    plans_before = state.counters["plans"]
    renderer = shot.Shot(bpy.context)
    try:
        blasted = [renderer.frame(frame)[2][0] for frame in (1, 2, 3)]
    finally:
        renderer.close()
    assert state.counters["plans"] - plans_before == 3  # one plan per frame, none in between
    assert [{k: s[k] for k in played[0]} for s in blasted] == played
    assert played[0]["cache_updates"] > played[1]["cache_updates"]  # the first frame warms up


def test_a_point_crowd_moved_by_geometry_nodes_moves_in_the_frames(addon, tmp_path):
    speed = 1.5  # metres per second along +X
    path = build_shot(tmp_path / "points.blend", agents=9, frames=(1, 25), points_speed=speed)
    scene = open_shot(path)
    renderer = shot.Shot(bpy.context)
    try:
        masks = [renderer.frame(frame)[1] for frame in (1, 25)]
    finally:
        renderer.close()
    columns = [np.nonzero(m.any(axis=0))[0] for m in masks]
    assert all(len(c) > 10 for c in columns)
    camera = shot_camera(scene)
    metres = speed * 24 / scene.render.fps  # 24 frames later
    ends = (
        camera.view_projection.astype(np.float64)
        @ np.array([[0.0, 0.0, 0.0, 1.0], [metres, 0.0, 0.0, 1.0]]).T
    )
    expected = np.diff(ends[0] / ends[3])[0] / 2 * masks[0].shape[1]  # pixels at the centre row
    moved = columns[1].mean() - columns[0].mean()
    assert abs(moved - expected) < 0.25 * expected, (moved, expected)


# -- the playblast ------------------------------------------------------------------------------


# bpy 4.2 leaves every object of a copied scene one user higher after the copy is removed (an
# in-memory count that Blender recounts on load; docs/compatibility.md); 4.5 and 5.0 do not, 4.3
# and 4.4 were not tried. Before 4.5 the counts are left out.
COUNTS_USERS = bpy.app.version >= (4, 5, 0)


def _users_left_out(value):
    if isinstance(value, dict):
        return {k: _users_left_out(v) for k, v in value.items() if COUNTS_USERS or k != "users"}
    if isinstance(value, list):
        return [_users_left_out(v) for v in value]
    return value


def scene_settings_dump(scene) -> dict:
    """The scene's render, output, encoding, Workbench, colour and view layer settings."""
    render = scene.render
    return _users_left_out(
        {
            "render": rna(render),
            "image": rna(render.image_settings),
            "ffmpeg": rna(render.ffmpeg),
            "display": rna(scene.display),
            "shading": rna(scene.display.shading),
            "view": rna(scene.view_settings),
            "layers": [rna(layer) for layer in scene.view_layers],
            "camera": scene.camera.name if scene.camera else None,
            "markers": [(m.name, m.frame) for m in scene.timeline_markers],
        }
    )


def test_the_playblast_writes_blenders_frame_names_and_a_movie_and_leaves_the_file(
    saved_shot, tmp_path
):
    scene = open_shot(saved_shot)
    scene.render.filepath = str(tmp_path / "blast" / "shot_")
    compat.set_file_format(scene.render.image_settings, "FFMPEG")
    scene.render.ffmpeg.format, scene.render.ffmpeg.codec = "MPEG4", "H264"
    scene.frame_set(2)
    before, settings_before = take(), scene_settings_dump(scene)
    scenes, images, groups = (
        set(getattr(bpy.data, k)) for k in ("scenes", "images", "node_groups")
    )
    assert bpy.ops.crowd_cache.playblast() == {"FINISHED"}
    assert differences(take(), before) == []
    assert differences(scene_settings_dump(scene), settings_before) == []
    assert (set(bpy.data.scenes), set(bpy.data.images), set(bpy.data.node_groups)) == (
        scenes,
        images,
        groups,
    )
    assert scene.frame_current == 2
    names = sorted(p.name for p in (tmp_path / "blast").iterdir())
    assert names == ["shot_0001-0003.mp4", "shot_0001.png", "shot_0002.png", "shot_0003.png"]
    clip = bpy.data.movieclips.load(str(tmp_path / "blast" / "shot_0001-0003.mp4"))
    try:
        assert (clip.frame_duration, tuple(clip.size)) == (3, (320, 180))
    finally:
        bpy.data.movieclips.remove(clip)
    assert bpy.ops.crowd_cache.playblast(current_frame_only=True) == {"FINISHED"}
    assert len(list((tmp_path / "blast").iterdir())) == 4  # frame 2 again, no movie


def test_the_playblast_and_the_saved_shot_step_from_the_scenes_first_frame(saved_shot):
    scene = open_shot(saved_shot)
    scene.frame_start, scene.frame_end, scene.frame_step = 1, 9, 3
    assert shot.playblast_frames(scene) == [1, 4, 7]
    assert shot.shot_frames(scene, 2, 9) == [4, 7]  # a chunk keeps to the whole pass's frames
    assert shot.shot_frames(scene, -5, 1) == [-5, -2, 1]
    with pytest.raises(CrowdCacheError, match="--frames: 5:6 holds no frame .* step of 3"):
        shot.shot_frames(scene, 5, 6)


def test_a_playblast_without_camera_or_with_an_unwritable_folder_writes_nothing(
    saved_shot, tmp_path
):
    scene = open_shot(saved_shot)
    blocker = tmp_path / "a file"
    blocker.write_text("")
    scene.render.filepath = str(blocker / "frames" / "")
    before = take()
    with pytest.raises(CrowdCacheError, match="a file") as error:
        shot.playblast_steps(bpy.context)
    assert "\n" not in str(error.value)
    assert differences(take(), before) == []
    scene.render.filepath = str(tmp_path / "out" / "")
    scene.camera = None
    before = take()
    with pytest.raises(CrowdCacheError, match="has no camera"):
        shot.playblast_steps(bpy.context)
    with pytest.raises(RuntimeError, match="has no camera"):  # the operator's ERROR report
        bpy.ops.crowd_cache.playblast()
    assert differences(take(), before) == []
    assert not (tmp_path / "out").exists()
    assert [s.name for s in bpy.data.scenes] == [scene.name]
