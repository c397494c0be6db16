# gui-timeout: 600
"""Playblast in a real window: View > Playblast writes PNG frames and an MP4 of the scene camera
that show the crowd and the set, each hiding the other where it is nearer (a wall in front of the
crowd's left half hides it there, the crowd hides a back wall behind it), the movie
read back by Blender's own movie clip loader has the frames and size asked, progress shows in
the status bar, Esc cancels between frames and keeps those written, and the file is as before."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import bpy  # noqa: E402
import guitest  # noqa: E402
import numpy as np  # noqa: E402
from guitest import check, op  # noqa: E402

SIZE = (320, 180)
FRAMES = (1, 6)


def read_png(path) -> np.ndarray:
    image = bpy.data.images.load(str(path), check_existing=False)
    try:
        width, height = image.size
        pixels = np.empty(width * height * 4, np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    return np.round(pixels.reshape(height, width, 4)[::-1, :, :3] * 255).astype(np.int16)


def set_up_shot(scene, rig, out):
    """A wall in front of the crowd's left half and a back wall behind all of it that fills the
    picture, a camera looking across, 320 x 180, FFmpeg."""
    for obj in list(scene.objects):
        if obj.type in {"ARMATURE", "MESH"}:
            obj.hide_render = True  # the template character stays out of the picture
    # The front wall turned a little, so that the studio light shades it apart from the back wall.
    for location, scale, turn in (
        ((-3.0, -6.0, 1.5), (3.0, 0.1, 1.5), 20.0),
        ((0.0, 10.0, 0.0), (40, 0.1, 20), 0.0),
    ):
        bpy.ops.mesh.primitive_cube_add(location=location, rotation=(0.0, 0.0, np.radians(turn)))
        bpy.context.active_object.scale = scale
    bpy.context.scene.world.color = (0.0, 0.0, 0.0)  # the back wall's grey stands out from it
    camera = bpy.data.objects.new("Shot camera", bpy.data.cameras.new("Shot camera"))
    scene.collection.objects.link(camera)
    camera.location, camera.rotation_euler = (0.0, -16.0, 3.0), (np.radians(84.0), 0.0, 0.0)
    scene.camera = camera
    render = scene.render
    render.resolution_x, render.resolution_y, render.resolution_percentage = *SIZE, 100
    scene.frame_start, scene.frame_end = FRAMES
    render.filepath = str(out / "shot_")
    render.image_settings.file_format = "FFMPEG"  # Blender 4.3: no media type yet
    render.ffmpeg.format, render.ffmpeg.codec = "MPEG4", "H264"
    scene.display.render_aa = "OFF"  # a quick playblast on llvmpipe


def colourful(picture) -> int:
    """Pixels of the crowd's saturated tints (the set is grey)."""
    return int(np.count_nonzero(picture.max(axis=2) - picture.min(axis=2) > 40))


def of_the_set(picture) -> int:
    """Grey pixels brighter than the black world: the walls."""
    grey = picture.max(axis=2) - picture.min(axis=2) <= 8
    return int(np.count_nonzero(grey & (picture.min(axis=2) > 40)))


def state_of_file(scene) -> dict:
    return {
        "frame": scene.frame_current,
        "scenes": sorted(s.name for s in bpy.data.scenes),
        "images": sorted(i.name for i in bpy.data.images if i.name != "Render Result"),
        "objects": sorted(o.name for o in bpy.data.objects),
        "node_groups": sorted(g.name for g in bpy.data.node_groups),
        "engine": scene.render.engine,
        "format": scene.render.image_settings.file_format,
        "camera": scene.camera.name,
    }


def steps():
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    scene = bpy.context.scene
    rig = guitest.demo_character()
    crowd = guitest.add_crowd(rig)
    crowd.agent_count, crowd.area, crowd.colour_mode = 64, 8.0, "PLAIN"
    yield from guitest.wait_until(
        lambda: (
            (rt := guitest.runtime(crowd)) and rt.stats.get("drawn") and rt.stats["agents"] == 64
        ),
        "the crowd of 64 agents drawn",
        timeout=60,
    )
    out = guitest.OUT / "playblast"
    set_up_shot(scene, rig, out)
    scene.frame_set(3)
    yield from guitest.redraws()
    before = state_of_file(scene)
    entries = getattr(bpy.types.VIEW3D_MT_view.draw, "_draw_funcs", ())
    check(
        any(getattr(f, "__name__", "") == "view_menu_entry" for f in entries),
        "Playblast is not in the 3D view's View menu",
    )

    op(bpy.ops.crowd_cache.playblast, invoke=True)  # as View > Playblast does
    yield 1.0
    guitest.screenshot("playblast_running")  # the status bar shows the progress
    movie = out / "shot_0001-0006.mp4"
    yield from guitest.wait_until(movie.exists, "the playblast's movie", timeout=120)
    yield 1.0
    names = sorted(p.name for p in out.iterdir())
    guitest.record["files"] = names
    check(names == [movie.name] + [f"shot_{f:04d}.png" for f in range(1, 7)], f"files {names}")
    check(state_of_file(scene) == before, f"the file changed: {state_of_file(scene)} {before}")

    clip = bpy.data.movieclips.load(str(movie))
    try:
        guitest.record["movie"] = [clip.frame_duration, list(clip.size)]
        check(
            (clip.frame_duration, tuple(clip.size)) == (6, SIZE),
            f"movie: {clip.frame_duration} frames of {tuple(clip.size)}",
        )
    finally:
        bpy.data.movieclips.remove(clip)
    pictures = [read_png(out / f"shot_{f:04d}.png") for f in range(1, 7)]
    # The front wall's grey covers the left of the picture, the crowd shows on the right in front
    # of the back wall, which is everywhere behind it: the crowd drawn under the set would not show
    # at all, drawn over it would show on the left too.
    first = pictures[0]
    left, right = first[:, : SIZE[0] // 2], first[:, SIZE[0] // 2 :]
    guitest.record["agent_pixels_left_right"] = [colourful(left), colourful(right)]
    guitest.record["set_pixels_left_right"] = [of_the_set(left), of_the_set(right)]
    check(of_the_set(right) > right.shape[0] * right.shape[1] / 2, "no back wall in the picture")
    check(colourful(right) > 300, "no crowd in front of the back wall in the playblast")
    check(colourful(left) < colourful(right) / 5, "the wall does not hide the crowd's left half")
    moved = int(np.count_nonzero(np.abs(pictures[0] - pictures[-1]).max(axis=2) > 8))
    check(moved > 100, f"the crowd did not move between frames 1 and 6 ({moved} pixels)")

    # Esc between frames (into another folder: the whole playblast's frames stay to be looked
    # at): the frames written stay, no movie is made.
    out = guitest.OUT / "playblast_esc"
    scene.render.filepath, scene.frame_end = str(out / "shot_"), 40
    op(bpy.ops.crowd_cache.playblast, invoke=True)
    yield from guitest.wait_until(
        lambda: out.exists() and len(list(out.iterdir())) >= 2, "two frames", timeout=120
    )
    view = guitest.view3d()[2]
    guitest.hover(view, view.width // 2, view.height // 2)
    guitest.xdotool("key", "Escape")
    yield 3.0
    kept = sorted(p.name for p in out.iterdir())
    guitest.record["kept_after_esc"] = kept
    check(2 <= len(kept) < 40 and all(k.endswith(".png") for k in kept), f"after Esc: {kept}")
    count = len(kept)
    yield 3.0
    check(len(list(out.iterdir())) == count, "frames were still written after Esc")
    scene.frame_end = FRAMES[1]
    check(state_of_file(scene) == before, "the file changed after a cancelled playblast")
    guitest.screenshot("playblast_cancelled")


guitest.run(steps)
