"""Render the documentation pictures headless, through the add-on's own draw function.

    .venv/bin/python tools/doc_pictures.py [--out docs/images]      (make pictures)

`playblast.png` is a frame the Playblast operator wrote of the plaza example shot
(examples/shot/build_plaza.py), copied from its output folder.

Each picture is made the way a user gets it: the add-on is registered from the source tree, a
crowd of the demo character (or of a shared character, ../shared/assets, imported as a user
would) is set up with crowds.add_crowd / crowds.rebuild_crowd, and the crowd is
drawn by ui.draw_handler.draw_crowds, the function the SpaceView3D draw handler calls, into an
offscreen framebuffer where a ground (standing in for the user's scene) was drawn first.
Nothing is saved but the PNGs.
"""

from __future__ import annotations

import argparse
import functools
import os
import pathlib
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
_profile = tempfile.mkdtemp(prefix="crowd-cache-pictures-")  # never the user's Blender profile
os.environ.setdefault("BLENDER_USER_RESOURCES", _profile)
os.environ.setdefault("MESA_SHADER_CACHE_DIR", os.path.join(_profile, "mesa"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import crowd_cache_addon  # noqa: E402
from crowd_cache_addon.blender import example_path  # noqa: E402
from crowd_cache_addon.blender import sources as blender_sources  # noqa: E402
from crowd_cache_addon.blender.demo_character import DEMO_ACTIONS, build_demo  # noqa: E402
from crowd_cache_addon.core import files, locomotion  # noqa: E402
from crowd_cache_addon.render import viewport  # noqa: E402
from crowd_cache_addon.render.camera import Camera, frame_crowd, look_at, perspective  # noqa: E402
from crowd_cache_addon.render.png import write_png  # noqa: E402
from crowd_cache_addon.ui import crowds, draw_handler, state  # noqa: E402

SIZE = (960, 540)
SKY = (0.64, 0.68, 0.73)  # display colours
GROUND = (0.55, 0.54, 0.51)
WARM_UP_FRAMES = 6

# name: (agents, area in metres, view, colour mode, cache size, frame, caption for the log)
PICTURES = {
    "crowd_above": (625, 36.0, "above", "PLAIN", 64, 40, "625 agents from above"),
    "crowd_eye": (1024, 40.0, "eye", "PLAIN", 64, 40, "1,024 agents at eye level"),
    "crowd_by_action": (324, 24.0, "above", "ACTION", 64, 40, "colour by action"),
    "crowd_by_cache_state": (324, 24.0, "above", "CACHE", 20, 40, "colour by cache state"),
    # agents on the points of docs/points.md's Geometry Nodes path (area: unused)
    "crowd_path": (120, 0.0, "path", "ACTION", 64, 96, "walking along a Geometry Nodes path"),
}
ASSETS = ROOT.parent / "shared" / "assets"
# Crowds of the shared characters in their own materials: name: (file, agents, area, view,
# variation, caption). A variation is (material name, palette colours (linear), hue, value) or
# None. RobotExpressive plays the clips a crowd of bystanders would (not Death or Sitting).
ROBOT_ACTIONS = ("Idle", "Walking", "Running", "Dance", "Wave", "Yes", "No", "ThumbsUp")
CHARACTER_PICTURES = {
    "crowd_cesium": ("CesiumMan/CesiumMan.glb", 196, 18.0, "eye", None, "CesiumMan, textured"),
    "crowd_cesium_varied": (
        "CesiumMan/CesiumMan.glb",
        196,
        18.0,
        "eye",
        (
            "Cesium_Man-effect",
            ((0.85, 0.82, 0.75), (0.55, 0.18, 0.12), (0.16, 0.28, 0.55), (0.25, 0.42, 0.2)),
            0.04,
            0.25,
        ),
        "CesiumMan, textured, with a palette of four colours and hue and value jitter",
    ),
    "crowd_robot": (
        "RobotExpressive/RobotExpressive.glb",
        144,
        45.0,
        "above",
        None,
        "RobotExpressive",
    ),
    "crowd_robot_varied": (
        "RobotExpressive/RobotExpressive.glb",
        144,
        45.0,
        "above",
        (
            "Main",
            ((0.59, 0.29, 0.04), (0.05, 0.25, 0.6), (0.6, 0.05, 0.05), (0.1, 0.4, 0.1)),
            0.03,
            0.2,
        ),
        "RobotExpressive, its Main material varied",
    ),
}
CHARACTER_FRAME = 30

_GROUND_VERTEX = """
void main()
{
  v_position = position;
  gl_Position = u_view_projection * vec4(position, 1.0);
}
"""
# A lit ground with a faint 2 m grid, fading into the sky far away (as the renderer's own).
_GROUND_FRAGMENT = """
#define GRID 2.0
void main()
{
  float fade = smoothstep(0.3, 1.0, length(v_position.xy - u_extent.xy) / u_extent.z);
  vec2 metres = v_position.xy / GRID;
  vec2 cell = abs(fract(metres + 0.5) - 0.5) / fwidth(metres);
  float line = 1.0 - clamp(min(cell.x, cell.y), 0.0, 1.0);
  line *= 1.0 - smoothstep(0.1, 0.3, max(fwidth(metres.x), fwidth(metres.y)));  /* no moire */
  vec3 ground = u_ground.rgb * (1.0 - 0.06 * line) * (0.9 + 0.1 * u_light.z);
  colour = vec4(mix(ground, u_sky.rgb, fade), 1.0);
}
"""


@functools.cache  # compiled once, not for every warm-up frame of every picture
def _ground_shader():
    import gpu

    interface = gpu.types.GPUStageInterfaceInfo("crowd_cache_doc_ground")
    interface.smooth("VEC3", "v_position")
    info = gpu.types.GPUShaderCreateInfo()
    info.vertex_in(0, "VEC3", "position")
    info.vertex_out(interface)
    info.push_constant("MAT4", "u_view_projection")
    for name in ("u_light", "u_ground", "u_sky", "u_extent"):
        info.push_constant("VEC4", name)
    info.fragment_out(0, "VEC4", "colour")
    info.vertex_source(_GROUND_VERTEX)
    info.fragment_source(_GROUND_FRAGMENT)
    return gpu.shader.create_from_info(info)


def draw_ground(camera, centre, radius, floor_z):
    """What the user's scene would have drawn first: a ground plane, writing depth."""
    import gpu
    from gpu_extras.batch import batch_for_shader

    shader = _ground_shader()
    half = 4.0 * radius
    corners = [
        (centre[0] + x * half, centre[1] + y * half, floor_z)
        for x, y in ((-1, -1), (1, -1), (1, 1), (-1, 1))
    ]
    batch = batch_for_shader(shader, "TRIS", {"position": corners}, indices=[(0, 1, 2), (0, 2, 3)])
    gpu.state.depth_test_set("LESS_EQUAL")
    gpu.state.depth_mask_set(True)
    shader.bind()
    shader.uniform_float("u_view_projection", camera.view_projection.T.ravel().tolist())
    shader.uniform_float("u_light", camera.light.tolist())
    shader.uniform_float("u_ground", (*GROUND, 1.0))
    shader.uniform_float("u_sky", (*SKY, 1.0))
    shader.uniform_float("u_extent", (centre[0], centre[1], 2.5 * radius, 0.0))
    batch.draw(shader)
    gpu.state.depth_test_set("NONE")
    gpu.state.depth_mask_set(False)


def set_up(agents, area, colour_mode, cache_size, path=False, source=None, variation=None):
    """A fresh empty file with the demo character (or the file `source` imported) and one crowd
    playing all its actions; with `path`, the crowd follows the points of
    blender/example_path.py, idling, walking or running by their speed; `variation` as in
    CHARACTER_PICTURES."""
    if source is None:
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        character = build_demo(scene, name="Extra")
        crowd_settings = crowds.add_crowd(scene, character, "Crowd")
        crowd_settings.actions.clear()
        for name in DEMO_ACTIONS:
            crowd_settings.actions.add().action = bpy.data.actions[name]
    else:
        scene = blender_sources.open_source(str(source))
        character = next(o for o in scene.objects if o.type == "ARMATURE")
        crowd_settings = crowds.add_crowd(scene, character, "Crowd")
        kept = [i for i, a in enumerate(crowd_settings.actions) if a.action.name in ROBOT_ACTIONS]
        if kept:  # RobotExpressive: only the bystanders' clips
            for i in reversed(range(len(crowd_settings.actions))):
                if i not in kept:
                    crowd_settings.actions.remove(i)
    if variation is not None:
        material, colours, hue, value = variation
        for colour in colours:
            crowds.add_variation(crowd_settings, material, colour=True).colours[-1].colour = colour
        item = crowds.add_variation(crowd_settings, material)
        item.hue, item.value = hue, value
    crowd_settings.agent_count, crowd_settings.area, crowd_settings.seed = agents, area, 3
    crowd_settings.speed_randomness, crowd_settings.colour_mode, crowd_settings.cache_size = (
        0.15,
        colour_mode,
        cache_size,
    )
    if path:
        walkers, _ = example_path.add_walkers(
            scene, count=agents, speed_min=0.2, speed_max=2.6, lanes=4, surge=0.7, seed=2
        )
        crowd_settings.source, crowd_settings.point_object = "POINTS", walkers
    rt = crowds.rebuild_crowd(scene, crowd_settings)
    if path:
        idle = DEMO_ACTIONS.index("idle")
        ranges = locomotion.speed_ranges_for(rt.library.speeds, idle)
        for item, speeds in zip(crowd_settings.actions, ranges):
            item.use_speed_range = speeds is not None
            if speeds is not None:
                item.speed_min, item.speed_max = speeds[0], min(speeds[1], 100.0)
    return scene, crowd_settings


def path_camera(aspect):
    """Above the street's near side, looking down across its loop (blender/example_path.py)."""
    return Camera(
        look_at((0.0, -21.0, 10.0), (0.0, -1.5, 0.0)), perspective(46.0, aspect, 0.2, 120.0)
    )


def eye_level_camera(placements, bounds, aspect):
    """A person's view: eyes at the character's eye height, a few steps in front of the crowd's
    nearest corner, looking across it (the crowd runs out of the picture)."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
    height = float(hi[2] - lo[2])
    xy = placements[:, :2, 3].astype(np.float64)
    corner = np.array([xy[:, 0].mean(), xy[:, 1].min()])  # the middle of the near edge
    eye = (*(corner + (0.0, -2.5 * height)), lo[2] + 0.95 * height)
    target = (*(corner + (0.0, 6.0 * height)), lo[2] + 0.55 * height)
    return Camera(look_at(eye, target), perspective(48.0, aspect, 0.05 * height, 60.0 * height))


def picture(
    agents, area, view, colour_mode, cache_size, frame, source=None, variation=None
) -> tuple[np.ndarray, dict]:
    import gpu

    scene, crowd_settings = set_up(
        agents, area, colour_mode, cache_size, view == "path", source, variation
    )
    rt = state.runtime(scene, crowd_settings)
    placements = draw_handler.crowd_for_frame(bpy.context, crowd_settings, rt).transforms
    lo, hi = rt.character.bounds()
    aspect = SIZE[0] / SIZE[1]
    if view == "path":
        camera = path_camera(aspect)
    elif view == "eye":
        camera = eye_level_camera(placements, (lo, hi), aspect)
    else:
        camera = frame_crowd(placements, (lo, hi), aspect, view)
    xy = placements[:, :2, 3]
    centre = (xy.min(axis=0) + xy.max(axis=0)) / 2.0
    radius = float(np.linalg.norm(xy.max(axis=0) - xy.min(axis=0))) / 2.0 + 4.0 * float(
        hi[2] - lo[2]
    )

    colour = gpu.types.GPUTexture(SIZE, format="RGBA8")
    depth = gpu.types.GPUTexture(SIZE, format="DEPTH_COMPONENT32F")
    framebuffer = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=colour)
    with framebuffer.bind():
        gpu.state.viewport_set(0, 0, *SIZE)
        # Play up to the picture's frame, as a user scrubbing would: the cache is warm by then.
        for f in range(frame - WARM_UP_FRAMES, frame + 1):
            scene.frame_set(f)
            framebuffer.clear(color=(*SKY, 1.0), depth=1.0)
            draw_ground(camera, centre, radius, float(lo[2]) - 0.002 * float(hi[2] - lo[2]))
            drawn = draw_handler.draw_crowds(bpy.context, camera)
            if drawn != 1:
                raise SystemExit(f"doc_pictures: the crowd was not drawn: {rt.error}")
        pixels = framebuffer.read_color(0, 0, *SIZE, 4, 0, "UBYTE")
    image = np.asarray(pixels, dtype=np.uint8).ravel(order="F").reshape(SIZE[1], SIZE[0], 4)
    return image[::-1, :, :3].copy(), dict(rt.stats)


PLAYBLAST_FRAME = 30


def playblast_picture(out_folder) -> str:
    """Build the plaza shot, press Playblast for one frame, and copy the frame it wrote (whole or
    not at all, as every picture here)."""
    import shutil

    sys.path.insert(0, str(ROOT / "examples" / "shot"))
    import build_plaza

    work = tempfile.mkdtemp(prefix="crowd-cache-playblast-")
    build_plaza.build(os.path.join(work, "plaza.blend"))
    scene = bpy.context.scene
    scene.frame_set(PLAYBLAST_FRAME)
    if bpy.ops.crowd_cache.playblast(current_frame_only=True) != {"FINISHED"}:
        raise SystemExit("doc_pictures: the playblast failed")
    written = scene.render.frame_path(frame=PLAYBLAST_FRAME)
    path = os.path.join(out_folder, "playblast.png")
    with open(written, "rb") as frame:
        files.write_bytes(path, frame.read())
    shutil.rmtree(work, ignore_errors=True)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "images"))
    parser.add_argument(
        "--only",
        nargs="*",
        choices=sorted([*PICTURES, *CHARACTER_PICTURES, "playblast"]),
        help="render only these",
    )
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    crowd_cache_addon.register()
    try:
        viewport.blender_backend()  # Blender's GPU, initialised headless (render/headless_gpu.py)
        for name in args.only or [*PICTURES, *CHARACTER_PICTURES, "playblast"]:
            if name == "playblast":
                path = playblast_picture(args.out)
                print(f"{path}: a frame of the plaza example shot, written by Playblast")
                continue
            if name in CHARACTER_PICTURES:
                source, agents, area, view, variation, caption = CHARACTER_PICTURES[name]
                if not (ASSETS / source).exists():
                    print(f"{name}: skipped, {ASSETS / source} is absent")
                    continue
                image, stats = picture(
                    agents, area, view, "MATERIAL", 64, CHARACTER_FRAME, ASSETS / source, variation
                )
            else:
                *settings, caption = PICTURES[name]
                image, stats = picture(*settings)
            path = os.path.join(args.out, f"{name}.png")
            write_png(path, image)
            print(
                f"{path}: {caption}; {stats['agents']} agents, {stats['blended']} blended, "
                f"{stats['skinned']} skinned, hit rate {stats['hit_rate']:.2f}, "
                f"{os.path.getsize(path) // 1024} KB"
            )
    finally:
        crowd_cache_addon.unregister()
    return 0


if __name__ == "__main__":
    sys.exit(main())
