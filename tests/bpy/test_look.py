"""The crowd's look against Blender's own: the shared characters posed at a keyframe, made into
real objects by Convert to Objects and rendered by Workbench, against the crowd drawn by the
viewport's draw function from the same camera (docs/rendering.md, "Materials").

Flat lighting with Texture colour shows the bare material colours and images, so the crowd's
"flat" colour mode must match it up to texture filtering; Studio lighting against the
"material" mode checks the lighting too. Only pixels inside both silhouettes, away from their
edges (a 3x3 neighbourhood inside both), are compared: an edge pixel is a rasterisation tie.
"""

import bpy
import numpy as np
import pytest
from conftest import asset

import crowd_cache_addon
from crowd_cache_addon.blender import camera as blender_camera
from crowd_cache_addon.blender import sources as blender_sources
from crowd_cache_addon.blender.workbench import NOTHING, SetRender
from crowd_cache_addon.core import studio_light
from crowd_cache_addon.render.camera import Camera
from crowd_cache_addon.render.shot import CrowdLayer
from crowd_cache_addon.ui import crowds, draw_handler, state

SIZE = (400, 500)
KEYFRAME = 3  # the agent stands exactly on this keyframe of its first action at frame 1


@pytest.fixture(scope="module")
def addon():
    crowd_cache_addon.register()
    yield
    crowd_cache_addon.unregister()


def posed_copy(name):
    """Open a shared character, make a one-agent crowd of it standing on KEYFRAME at frame 1,
    convert it to objects and hide everything else from renders; (scene, crowd settings,
    world-space (low, high) corners of the converted meshes)."""
    scene = blender_sources.open_source(str(asset(name)))
    armature = next(o for o in scene.objects if o.type == "ARMATURE")
    for obj in scene.objects:
        obj.hide_render = True
    crowd_settings = crowds.add_crowd(scene, armature, "look")
    runtime = crowds.rebuild_crowd(scene, crowd_settings)
    rate = runtime.library.table.rates[0]
    mesh = bpy.data.meshes.new("Spot")
    mesh.vertices.add(1)
    mesh.attributes.new("crowd_action", "INT", "POINT").data.foreach_set("value", [0])
    offset = KEYFRAME / rate - 1 / scene.render.fps
    mesh.attributes.new("crowd_offset", "FLOAT", "POINT").data.foreach_set("value", [offset])
    spot = bpy.data.objects.new("Spot", mesh)
    scene.collection.objects.link(spot)
    spot.hide_render = True
    crowd_settings.source, crowd_settings.point_object = "POINTS", spot
    crowd_settings.follow_points = False
    scene.frame_start = 1
    scene.frame_set(1)
    collection = crowds.convert_to_objects(scene, crowd_settings)
    for obj in collection.objects:
        obj.hide_render = False
    scene.frame_set(1)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    corners = []
    for obj in collection.objects:
        if obj.type == "MESH":
            evaluated = obj.evaluated_get(depsgraph)
            box = np.array([tuple(c) for c in evaluated.bound_box])
            world = np.array(evaluated.matrix_world)
            corners.append(box @ world[:3, :3].T + world[:3, 3])
    corners = np.concatenate(corners)
    return scene, crowd_settings, (corners.min(axis=0), corners.max(axis=0))


def viewport_drawing(scene, camera, size) -> np.ndarray:
    """(height, width, 4) what the viewport's draw function draws through `camera` now."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    view, projection = blender_camera.camera_matrices(scene, camera, depsgraph)
    layer = CrowdLayer(*size)
    try:
        drawn, _ = layer.draw(
            lambda: draw_handler.draw_crowds(bpy.context, Camera(view, projection))
        )
    finally:
        layer.free()
    return drawn


def compared(scene, crowd_settings, bounds, light, colour_mode, height_share, centre_share):
    """(differences of compared pixels, how many) between Workbench with `light` and Texture
    colour, and the crowd in `colour_mode`, through a camera in front of the agent that sees
    `height_share` of its height, centred `centre_share` of the way up."""
    low, high = bounds
    height = float(high[2] - low[2])
    camera = bpy.data.objects.new("Look", bpy.data.cameras.new("Look"))
    scene.collection.objects.link(camera)
    camera.data.sensor_fit, camera.data.angle = "VERTICAL", np.radians(30.0)
    distance = 0.5 * height_share * height / np.tan(np.radians(15.0))
    centre = 0.5 * (low + high)
    camera.location = (
        float(centre[0]),
        float(low[1]) - distance,
        float(low[2]) + centre_share * height,
    )
    camera.rotation_euler = (np.radians(90.0), 0.0, 0.0)
    render = scene.render
    render.resolution_x, render.resolution_y = SIZE
    render.resolution_percentage, render.pixel_aspect_x, render.pixel_aspect_y = 100, 1.0, 1.0
    shading = scene.display.shading
    shading.light, shading.color_type = light, "TEXTURE"
    shading.show_cavity = shading.show_shadows = shading.show_object_outline = False
    shading.show_specular_highlight = True
    shading.studio_light = "Default"
    scene.display.render_aa = "OFF"
    scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"
    scene.view_settings.exposure, scene.view_settings.gamma = 0.0, 1.0
    crowd_settings.colour_mode = colour_mode
    with SetRender(scene, bpy.context.view_layer.name) as workbench:
        expected, depth = workbench.frame(1, camera)
    drawn = viewport_drawing(scene, camera, SIZE)
    both = (depth < NOTHING) & (drawn[..., 3] > 0)
    inside = both.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inside &= np.roll(np.roll(both, dy, axis=0), dx, axis=1)
    difference = np.abs(drawn[..., :3].astype(int) - expected.astype(int)).max(axis=2)
    return difference[inside], int(both.sum())


def share_over(differences, threshold):
    return float((differences > threshold).mean())


# Flat lighting, Texture colour: the crowd's "flat" mode must show the same colours. Close up
# (CesiumMan's torso, its 1024-texel image magnified) both take one bilinear sample of the
# image: at most 1% of the pixels may differ by more than 8/255 (the stripes' edges change by
# about 200/255 across one texel, so a UV interpolated a hundredth of a texel apart shows
# there; measured 0.46%, and 1.0% with 0.36 of the height in the picture, where the sides of
# the torso, seen at a grazing angle, are minified along one axis). The whole figure minifies
# the image: ours filters it trilinearly with 2x anisotropy (shaders/lib_material.glsl, as
# Blender's default preferences set), while Workbench on this driver (llvmpipe) shows it about
# as sharp as level 0, so the stripes' edges differ by more and the bound is looser (measured
# 8.2% of pixels over 8/255, 2.6% over 32/255).
FLAT_CASES = [
    # character, share of its height seen, centred how far up, ((threshold, most share), ...)
    ("CesiumMan", 0.25, 0.6, ((8, 0.01),)),
    ("CesiumMan", 1.1, 0.5, ((8, 0.12), (32, 0.04))),
    ("RobotExpressive", 1.1, 0.5, ((8, 0.01),)),  # colours without images: all but exact
]


@pytest.mark.parametrize("name, height_share, centre_share, bounds", FLAT_CASES)
def test_flat_crowd_matches_workbench_flat_texture_render(
    addon, name, height_share, centre_share, bounds
):
    scene, crowd_settings, box = posed_copy(name)
    differences, silhouette = compared(
        scene, crowd_settings, box, "FLAT", "FLAT", height_share, centre_share
    )
    assert silhouette > 0.05 * SIZE[0] * SIZE[1], "the agent should fill part of the picture"
    assert len(differences) > 0.8 * silhouette
    for threshold, most in bounds:
        assert share_over(differences, threshold) <= most, (name, threshold)


@pytest.mark.parametrize("name", ["CesiumMan", "RobotExpressive"])
def test_material_crowd_matches_workbench_studio_lighting(addon, name):
    """Solid mode's Studio lighting (the Default studio light, specular highlights on) against
    the "material" mode, close up: the lighting must agree to a few levels of 255 (the median),
    with the same stripe edges as the flat case beyond 32/255."""
    scene, crowd_settings, box = posed_copy(name)
    differences, _ = compared(scene, crowd_settings, box, "STUDIO", "MATERIAL", 0.36, 0.6)
    assert share_over(differences, 32) <= 0.01, name
    assert np.median(differences) <= 4, name


def test_the_default_studio_light_is_blenders_own():
    light = next(s for s in bpy.context.preferences.studio_lights if s.name == "Default")
    ours = studio_light.DEFAULT
    assert light.type == "STUDIO" and np.allclose(light.light_ambient, ours.ambient)
    used = [solid for solid in light.solid_lights if solid.use]
    assert len(used) == len(ours.lights)
    for theirs, mine in zip(used, ours.lights):
        assert np.allclose(theirs.direction, mine.direction, atol=1e-6)
        assert np.isclose(theirs.smooth, mine.smooth, atol=1e-6)
        assert np.allclose(theirs.diffuse_color, mine.diffuse, atol=1e-6)
        assert np.allclose(theirs.specular_color, mine.specular, atol=1e-6)


def crowd_picture(scene, crowd_settings, frame, fresh=False):
    """The crowd as the viewport's draw function draws it at `frame` through the scene camera;
    fresh: from a renderer and planner made anew (as a farm chunk that starts there)."""
    if fresh:
        state.runtime(scene, crowd_settings).free_gpu()
    scene.frame_set(frame)
    return viewport_drawing(scene, scene.camera, VARIATION_SIZE)


VARIATION_SIZE = (160, 120)


@pytest.fixture
def robot_crowd(addon):
    """A scattered crowd of RobotExpressive seen from a camera above and in front."""
    scene = blender_sources.open_source(str(asset("RobotExpressive")))
    armature = next(o for o in scene.objects if o.type == "ARMATURE")
    for obj in scene.objects:
        obj.hide_render = True
    crowd_settings = crowds.add_crowd(scene, armature, "variation")
    crowd_settings.agent_count, crowd_settings.area, crowd_settings.seed = 16, 14.0, 2
    runtime = crowds.rebuild_crowd(scene, crowd_settings)
    camera = bpy.data.objects.new("Above", bpy.data.cameras.new("Above"))
    scene.collection.objects.link(camera)
    camera.location, camera.rotation_euler = (0.0, -16.0, 12.0), (np.radians(55.0), 0.0, 0.0)
    scene.camera = camera
    scene.render.resolution_x, scene.render.resolution_y = VARIATION_SIZE
    scene.render.resolution_percentage = 100
    return scene, crowd_settings, runtime


def differing(a, b, threshold=2):
    return float((np.abs(a.astype(int) - b.astype(int)).max(axis=2) > threshold).mean())


def test_a_palette_set_in_the_panel_varies_the_agents_and_every_chunk_agrees(robot_crowd):
    scene, crowd_settings, runtime = robot_crowd
    plain = crowd_picture(scene, crowd_settings, 3)
    assert (plain[..., 3] > 0).mean() > 0.02
    main = runtime.character.materials[0].name
    crowds.add_variation(crowd_settings, main, colour=True).colours[0].colour = (0.1, 0.2, 0.9)
    item = crowds.add_variation(crowd_settings, main, colour=True)
    item.colours[1].colour, item.colours[1].weight = (0.9, 0.1, 0.1), 2.0
    item.hue, item.value = 0.05, 0.2
    varied = crowd_picture(scene, crowd_settings, 3)
    assert differing(varied, plain, 16) > 0.01  # the agents changed colour
    blue = varied[..., 2].astype(int) - varied[..., 0].astype(int) > 40
    red = varied[..., 0].astype(int) - varied[..., 2].astype(int) > 40
    assert blue.any() and red.any()  # both palette colours were picked
    # A farm chunk that starts at frame 5 draws it as the render that came from frame 3 does.
    for frame in (4, 5):
        stepped = crowd_picture(scene, crowd_settings, frame)
    fresh = crowd_picture(scene, crowd_settings, 5, fresh=True)
    assert differing(stepped, fresh) <= 0.001
    crowds.remove_variation(crowd_settings, main)
    again = crowd_picture(scene, crowd_settings, 3)
    assert differing(again, plain) <= 0.001


def test_a_points_crowd_colour_attribute_sets_the_agents_colour(robot_crowd):
    scene, crowd_settings, runtime = robot_crowd
    mesh = bpy.data.meshes.new("Spots")
    mesh.vertices.add(2)
    mesh.vertices.foreach_set("co", [-2.0, 0.0, 0.0, 2.0, 0.0, 0.0])
    colour = mesh.attributes.new("crowd_colour", "FLOAT_COLOR", "POINT")
    colour.data.foreach_set("color", [0.0, 0.0, 1.0, 1.0, np.nan, 0.0, 0.0, 1.0])
    spots = bpy.data.objects.new("Spots", mesh)
    scene.collection.objects.link(spots)
    crowd_settings.source, crowd_settings.point_object = "POINTS", spots
    crowd_settings.follow_points = False
    main = runtime.character.materials[0]
    before = crowd_picture(scene, crowd_settings, 1)
    crowds.add_variation(crowd_settings, main.name)  # an empty palette: only the attribute
    after = crowd_picture(scene, crowd_settings, 1)
    half = VARIATION_SIZE[0] // 2
    blue = after[..., 2].astype(int) - after[..., 0].astype(int) > 60
    assert blue[:, :half].sum() > 20 and blue[:, half:].sum() == 0  # the NaN keeps its own
    assert differing(after[:, half:], before[:, half:]) <= 0.001
