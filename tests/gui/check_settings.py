# gui-screen: 1200x3100
"""Settings changed in the Keyframe Cache sub-panel with the mouse and keyboard, as a user does:
Ctrl+Wheel over the Colour, Policy and Planner menus, a new Cache Size typed in. Each change
reaches the crowd's settings, the 3D view is redrawn with a new plan, and the colour and the
cache size show in its pixels (by cache state, a smaller cache skins more agents: more orange)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import guitest
import numpy as np
from guitest import check


def widget(ui, label, name):
    """(x, y) of the value beside `label` in the Crowd tab (the word after it on its line)."""
    for line in guitest.ocr(ui, name):
        words = line["words"]
        for i, (text, _x, _y) in enumerate(words[:-1]):
            if text == label:
                return words[i + 1][1:]
    check(False, f"no '{label}' widget in the Crowd tab")


def redrawn_with_new_plan(crowd):
    rt = guitest.runtime(crowd)
    plan = rt.plan
    yield from guitest.redraws()
    yield from guitest.wait_until(lambda: rt.plan is not plan, "a new plan after the change")


def warm(crowd):
    """The share of the view's crowd pixels that are orange (skinned, by cache state)."""
    pixels = guitest.grab_view().astype(np.int16)
    red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    orange = (red > green + 40) & (green > blue + 20)
    greenish = (green > red + 30) & (green > blue + 10)
    return float(orange.sum() / max(1, orange.sum() + greenish.sum()))


def ctrl_wheel(ui, position):
    guitest.hover(ui, *position)
    yield 0.3  # Blender must see the pointer over the menu before the wheel turns
    guitest.xdotool("keydown", "ctrl", "click", "5", "keyup", "ctrl")


def steps():
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    rig = guitest.demo_character()
    crowd = guitest.add_crowd(rig)
    yield from guitest.crowd_drawn(crowd)
    guitest.frame_crowd(crowd, distance=0.8)
    yield from guitest.readable_crowd_tab()
    ui = guitest.sidebar()
    bpy.context.scene.frame_set(30)  # past the cold start: the cache holds what the crowd needs
    yield from guitest.redraws()
    before = guitest.grab_view().astype(np.int16)

    colour_menu = widget(ui, "Colour:", "settings_colour_before")
    # From the default Material, one wheel step each: Flat, By action, By cache state.
    for mode, label in (("FLAT", "Flat"), ("ACTION", "By action"), ("CACHE", "By cache state")):
        yield from ctrl_wheel(ui, colour_menu)
        yield from guitest.wait_until(lambda m=mode: crowd.colour_mode == m, f"Colour: {label}")
    yield from guitest.redraws()  # the same plan, drawn in other colours
    after = guitest.grab_view().astype(np.int16)
    recoloured = int(np.count_nonzero(np.abs(after - before).max(axis=2) > 30))
    guitest.record["pixels_recoloured"] = recoloured
    check(recoloured > 5000, f"Colour: By cache state changed {recoloured} pixels")
    warm_at_64 = warm(crowd)

    for label, attribute, new in (
        ("Policy:", "policy", "NFU"),
        ("Planner:", "planner", "COHERENT"),
    ):
        old_key = guitest.runtime(crowd).planner_key
        yield from ctrl_wheel(ui, widget(ui, label, f"settings_{attribute}_before"))
        yield from guitest.wait_until(
            lambda a=attribute, n=new: getattr(crowd, a) == n, f"{label} {new}"
        )
        yield from redrawn_with_new_plan(crowd)
        check(guitest.runtime(crowd).planner_key != old_key, f"{label} kept the old planner")

    yield from guitest.type_into(ui, *widget(ui, "Size", "settings_cache_size_before"), "2")
    yield from guitest.wait_until(lambda: crowd.cache_size == 2, "Cache Size 2")
    yield from redrawn_with_new_plan(crowd)
    check(guitest.runtime(crowd).planner.capacity == 2, "the planner kept its old cache size")
    warm_at_2 = warm(crowd)
    guitest.record.update(orange_share_64_slots=warm_at_64, orange_share_2_slots=warm_at_2)
    check(
        warm_at_2 > warm_at_64 + 0.1,
        f"2 slots look as skinned as 64: {warm_at_2:.0%} orange against {warm_at_64:.0%}",
    )
    lines = guitest.ocr(ui, "settings_after")
    problems = guitest.statistics_problems(lines, dict(guitest.runtime(crowd).stats))
    check(not problems, "; ".join(problems))


guitest.run(steps)
