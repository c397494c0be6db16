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
from crowd_cache_addon.render.camera import Camera
from crowd_cache_addon.render.shot import CrowdLayer
from crowd_cache_addon.ui import crowds, draw_handler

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
    depsgraph = bpy.context.evaluated_depsgraph_get()
    view, projection = blender_camera.camera_matrices(scene, camera, depsgraph)
    layer = CrowdLayer(*SIZE)
    try:
        drawn, _ = layer.draw(
            lambda: draw_handler.draw_crowds(bpy.context, Camera(view, projection))
        )
    finally:
        layer.free()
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
# there). The whole figure minifies the image: ours filters it trilinearly with 2x anisotropy
# (shaders/lib_material.glsl, as Blender's default preferences set), while Workbench on this
# driver (llvmpipe) shows it about as sharp as level 0, so the stripes' edges differ by more
# and the bound is looser (measured 9.5% of pixels over 8/255, 3% over 32/255).
FLAT_CASES = [
    # character, share of its height seen, centred how far up, ((threshold, most share), ...)
    ("CesiumMan", 0.36, 0.6, ((8, 0.01),)),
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
