"""Undo and redo with Ctrl+Z and Ctrl+Shift+Z over the 3D view, then Save As and Open: the crowd
follows every step (its agent count, or no crowd at all) and is drawn again in the reopened
file exactly as before it was saved."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import guitest
import numpy as np
from guitest import check


def crowds():
    return bpy.context.scene.crowd_cache.crowds


def drawn_with(agents: int, what: str):
    """Wait until the scene's crowd is rebuilt and drawn with `agents` agents."""

    def ready():
        if not crowds():
            return False
        rt = guitest.runtime(crowds()[0])
        return rt is not None and not rt.dirty and rt.stats.get("agents") == agents

    yield from guitest.wait_until(ready, f"{what}: the crowd drawn with {agents} agents", 60)
    yield from guitest.redraws()


def keys(*names):
    view = guitest.view3d()[2]
    guitest.hover(view, view.width // 2, view.height // 2)
    yield 0.3
    for name in names:
        guitest.xdotool("key", name)
        yield 0.3


def differing(a, b) -> int:
    return int(np.count_nonzero(np.abs(a.astype(np.int16) - b).max(axis=2) > 8))


def steps():
    # No Adjust Last Operation panel over the view, whose pictures are compared: it comes and
    # goes with each operator. (Hiding it while it is shown crashed Blender 4.3.2.)
    guitest.view3d()[1].spaces.active.show_region_hud = False
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    yield from guitest.open_crowd_tab()
    rig = guitest.import_character("CesiumMan")
    guitest.select_only(rig)
    bpy.ops.ed.undo_push(message="Select")  # as a click in the outliner does
    yield from guitest.redraws()
    without_crowd = guitest.grab_view()

    crowd = guitest.add_crowd(rig)  # an undo step, as the + button makes
    yield from drawn_with(100, "Add Crowd")
    crowd.agent_count = 30
    bpy.ops.ed.undo_push(message="Count")  # what editing the field in the panel pushes
    yield from drawn_with(30, "Count 30")
    with_30 = guitest.grab_view()
    guitest.screenshot("undo_30_agents")

    yield from keys("ctrl+z")
    yield from drawn_with(100, "Ctrl+Z once")
    yield from keys("ctrl+z")
    yield from guitest.wait_until(lambda: not crowds(), "Ctrl+Z twice: no crowd", 30)
    yield from guitest.redraws()
    gone = differing(without_crowd, guitest.grab_view())
    guitest.screenshot("undo_no_crowd")
    check(gone < 500, f"undone crowd: {gone} pixels differ from the view before Add Crowd")

    yield from keys("ctrl+shift+z", "ctrl+shift+z")
    yield from drawn_with(30, "Ctrl+Shift+Z twice")
    redone = differing(with_30, guitest.grab_view())
    guitest.screenshot("undo_redone")
    check(redone < 500, f"redone crowd: {redone} pixels differ from the crowd before undo")

    path = pathlib.Path(bpy.app.tempdir) / "crowd.blend"
    with guitest.in_window():
        bpy.ops.wm.save_as_mainfile(filepath=str(path))
    before = guitest.grab_view()
    with guitest.in_window():
        bpy.ops.wm.read_homefile()  # another file in between: nothing of the crowd stays
    yield from guitest.redraws(1)
    check(not crowds(), "the new file has a crowd")
    with guitest.in_window():
        bpy.ops.wm.open_mainfile(filepath=str(path))
    yield from drawn_with(30, "the reopened file")
    reopened = differing(before, guitest.grab_view())
    guitest.record.update(
        pixels_after_undo=gone, pixels_after_redo=redone, pixels_after_reopen=reopened
    )
    guitest.screenshot("undo_reopened")
    check(reopened < 500, f"reopened: {reopened} pixels differ from the view before saving")
    check(guitest.addon("ui.state").counters["callback_errors"] == 0, "draw callback errors")


guitest.run(steps)
