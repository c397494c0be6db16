"""Convert to Objects from the Tools sub-panel (its modal operator, run by the window's event
loop), then Ctrl+Z: the objects stand where the crowd's agents stood, and one undo removes
every one of them."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import guitest
import numpy as np
from guitest import check, op


def mask(picture, empty):
    return np.abs(picture.astype(np.int16) - empty).max(axis=2) > 8


def steps():
    guitest.view3d()[1].spaces.active.show_region_hud = False  # see check_undo_and_file.py
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    yield from guitest.open_crowd_tab()
    rig = guitest.import_character("CesiumMan")
    guitest.select_only(rig)
    bpy.ops.ed.undo_push(message="Select")
    yield from guitest.redraws()
    empty = guitest.grab_view()
    crowd = guitest.add_crowd(rig)
    yield from guitest.crowd_drawn(crowd)
    yield from guitest.redraws()
    crowd_mask = mask(guitest.grab_view(), empty)
    objects_before = len(bpy.data.objects)

    op(bpy.ops.crowd_cache.convert_to_objects, invoke=True, undo=True)
    name = f"{crowd.name} Objects"
    yield from guitest.wait_until(
        lambda: guitest.converted(name, crowd.agent_count, rig), "every agent converted", 120
    )
    yield 0.5
    crowd.enabled = False  # the crowd hidden: what shows now is Blender's own objects
    yield from guitest.redraws()
    guitest.screenshot("convert_objects")
    objects_mask = mask(guitest.grab_view(), empty)
    overlap = float((crowd_mask & objects_mask).sum() / max(1, (crowd_mask | objects_mask).sum()))
    guitest.record["crowd_and_objects_overlap"] = overlap
    check(overlap > 0.6, f"the objects cover other pixels than the crowd (overlap {overlap:.0%})")

    view = guitest.view3d()[2]
    guitest.hover(view, view.width // 2, view.height // 2)
    yield 0.3
    guitest.xdotool("key", "ctrl+z")
    yield from guitest.wait_until(
        lambda: len(bpy.data.objects) == objects_before, "Ctrl+Z to remove the objects", 60
    )
    check(name not in bpy.data.collections, "the collection stayed")
    crowds = bpy.context.scene.crowd_cache.crowds
    check(len(crowds) == 1 and crowds[0].enabled, "undo did not bring back the shown crowd")
    yield from guitest.crowd_drawn(crowds[0])
    yield from guitest.redraws()
    again = mask(guitest.grab_view(), empty)
    guitest.screenshot("convert_undone")
    changed = int((again ^ crowd_mask).sum())
    check(changed < 500, f"after undo the view differs from the crowd's in {changed} pixels")


guitest.run(steps)
