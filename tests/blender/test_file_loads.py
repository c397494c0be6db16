"""50 file loads in a row (files with and without crowds, revert, empty home file): exactly one
draw handler throughout, GPU data freed and derived data forgotten at each load, and a saved crowd
drawn again after reopening. The Blender-side callback never raises."""

import os
import sys
import tempfile

# A script run by `blender --python` does not get its own folder on sys.path.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import check

import bpy  # noqa: E402

import crowd_cache_addon  # noqa: E402
from crowd_cache_addon import api  # noqa: E402
from crowd_cache_addon.blender.demo_character import build_demo  # noqa: E402
from crowd_cache_addon.ui import draw_handler, registration, state  # noqa: E402

LOADS = 50


class FakeRenderer:
    """Stands in for the renderer's GPU owner (not written yet): records that it was freed."""

    freed = 0

    def free(self):
        FakeRenderer.freed += 1


crowd_cache_addon.register()
folder = tempfile.TemporaryDirectory(prefix="crowd-cache-loads-")
with_crowd = os.path.join(folder.name, "with_crowd.blend")
without_crowd = os.path.join(folder.name, "without_crowd.blend")

bpy.ops.wm.read_homefile(use_empty=True)
bpy.ops.wm.save_as_mainfile(filepath=without_crowd)
bpy.ops.wm.read_homefile(use_empty=True)
scene = bpy.context.scene
api.add_crowd(scene, build_demo(scene, name="Hero"), "saved").agent_count = 50
bpy.ops.wm.save_as_mainfile(filepath=with_crowd)

steps = [lambda: bpy.ops.wm.open_mainfile(filepath=with_crowd),
         lambda: bpy.ops.wm.open_mainfile(filepath=without_crowd),
         lambda: bpy.ops.wm.revert_mainfile(),
         lambda: bpy.ops.wm.read_homefile(use_empty=True)]
for load in range(LOADS):
    scene = bpy.context.scene
    for crowd in scene.crowd_cache.crowds:  # a built crowd holding (fake) GPU data
        api.rebuild_crowd(scene, crowd)
        state.runtime(scene, crowd).renderer = FakeRenderer()
        check(draw_handler.draw_crowds(bpy.context) == 1, f"load {load}: the crowd did not draw")
    freed_before = FakeRenderer.freed
    holding = sum(rt.renderer is not None for rt in state.all_runtimes())
    steps[load % len(steps)]()
    debug = registration._debug_state()
    check(debug["draw_handler"] == 1 and debug["app_handler"] == 5,
          f"load {load}: {debug['draw_handler']} draw handlers, {debug['app_handler']} app handlers")
    check(FakeRenderer.freed - freed_before == holding and debug["gpu_objects"] == 0,
          f"load {load}: GPU data not freed by the load")
    check(not state.all_runtimes(), f"load {load}: derived data of the old file kept")
    draw_handler.crowd_cache_draw_callback()  # the reopened crowd asks for a rebuild, never raises

check(registration._debug_state()["callback_errors"] == 0,
      f"callback errors: {registration._debug_state()['last_callback_error']}")
bpy.ops.wm.open_mainfile(filepath=with_crowd)
scene = bpy.context.scene
crowd = scene.crowd_cache.crowds["saved"]
check(crowd.agent_count == 50 and crowd.character.name == "Hero", "the saved crowd's settings changed")
api.rebuild_crowd(scene, crowd)
check(draw_handler.draw_crowds(bpy.context) == 1, "the saved crowd does not draw after reopening")
crowd_cache_addon.unregister()
check(registration._debug_state()["draw_handler"] == 0, "unregister left the draw handler")
folder.cleanup()
print(f"{LOADS} loads: one draw handler throughout")
