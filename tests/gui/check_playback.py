# gui-screen: 1200x3100
"""Play and scrub: during playback the crowd's pixels change from frame to frame and every frame
is planned; keyboard jumps (Shift+Left/Right, Left/Right) land on the right frame with the
Statistics sub-panel reading that frame's figures; a frame seen again looks the same."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import guitest
import numpy as np
from guitest import check, op


def changed_pixels(a, b) -> int:
    return int(np.count_nonzero(np.abs(a.astype(np.int16) - b).max(axis=2) > 8))


def statistics_read_right(ui, crowd, name):
    yield from guitest.redraws()
    yield 0.3
    stats = dict(guitest.runtime(crowd).stats)
    lines = guitest.ocr(ui, name)
    problems = guitest.statistics_problems(lines, stats)
    check(not problems, f"{name}: " + "; ".join(problems))


def jump(keys, view):
    """Keys pressed over the 3D view, as a user scrubs."""
    guitest.hover(view, view.width // 2, view.height // 2)
    for key in keys:
        guitest.xdotool("key", key)
    yield 0.2


def steps():
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    scene = bpy.context.scene
    rig = guitest.demo_character()
    crowd = guitest.add_crowd(rig)
    yield from guitest.crowd_drawn(crowd)
    guitest.frame_crowd(crowd, distance=0.8)
    yield from guitest.readable_crowd_tab()
    ui = guitest.sidebar()
    yield from statistics_read_right(ui, crowd, "playback_frame_1")
    view = guitest.view3d()[2]
    first = guitest.grab_view()

    plans = guitest.addon("ui.state").counters["plans"]
    op(bpy.ops.screen.animation_play)
    frames, pictures = [], []
    for _ in range(8):
        yield 0.5
        frames.append(scene.frame_current)
        pictures.append(guitest.grab_view())
    guitest.screenshot("playback_playing")
    with guitest.in_view3d():  # Esc; it always returns PASS_THROUGH
        bpy.ops.screen.animation_cancel(restore_frame=False)
    check(not guitest.window().screen.is_animation_playing, "playback did not stop")
    planned = guitest.addon("ui.state").counters["plans"] - plans
    guitest.record.update(frames_seen=frames, plans_during_playback=planned)
    check(len(set(frames)) >= 4, f"playback showed frames {frames}: it hardly moved")
    # Every frame shown is planned (the last one seen may not be drawn yet).
    check(planned >= len(set(frames)) - 1, f"{planned} plans for {len(set(frames))} frames seen")
    moved = [changed_pixels(a, b) for a, b in zip(pictures, pictures[1:])]
    guitest.record["pixels_changed_between_samples"] = moved
    check(min(moved) > 500, f"the crowd stood still between some samples: {moved} pixels changed")
    yield from statistics_read_right(ui, crowd, "playback_stopped")

    for keys, name in (
        (["shift+Right"], "end"),
        (["Left", "Left", "Left"], "end_minus_3"),
        (["shift+Left"], "start"),
        (["Right"] * 5, "start_plus_5"),
        (["shift+Left"], "start_again"),
    ):
        yield from jump(keys, view)
        expected = {
            "end": scene.frame_end,
            "end_minus_3": scene.frame_end - 3,
            "start": scene.frame_start,
            "start_plus_5": scene.frame_start + 5,
            "start_again": scene.frame_start,
        }[name]
        check(scene.frame_current == expected, f"{keys}: frame {scene.frame_current}")
        yield from statistics_read_right(ui, crowd, f"playback_{name}")
        check(
            guitest.runtime(crowd).frame == expected,
            f"{keys}: the crowd was planned for frame {guitest.runtime(crowd).frame}",
        )
    again = changed_pixels(first, guitest.grab_view())
    guitest.record["pixels_changed_frame_1_again"] = again
    check(again < 0.02 * view.width * view.height, f"frame 1 again differs in {again} pixels")
    bpy.context.preferences.view.ui_scale = 1.0
    yield 2.0
    guitest.screenshot("playback_start_again")


guitest.run(steps)
