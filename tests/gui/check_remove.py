"""Disable, then remove, the extension with a crowd in the scene and a rebuild pending: no class,
property, app handler, timer or draw callback of it is left, its files are gone, and Blender
still quits cleanly (the runner checks the exit status)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import guitest
from guitest import check, op


def leftovers(module: str, state, timer) -> list[str]:
    found = [name for name in dir(bpy.types) if name.startswith("CROWD_CACHE")]
    if hasattr(bpy.types.Scene, "crowd_cache"):
        found.append("Scene.crowd_cache")
    for name in dir(bpy.app.handlers):
        handlers = getattr(bpy.app.handlers, name)
        if isinstance(handlers, list):
            found += [
                f"{name} handler {f.__name__}"
                for f in handlers
                if getattr(f, "__module__", "").startswith(module)
            ]
    if bpy.app.timers.is_registered(timer):
        found.append(f"timer {timer.__name__}")
    if state.counters["draw_calls"]:
        found.append(f"the draw callback ran {state.counters['draw_calls']} times")
    return found


def steps():
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    rig = guitest.demo_character()
    crowd = guitest.add_crowd(rig)
    crowd.agent_count = 25
    yield from guitest.crowd_drawn(crowd)
    state = guitest.addon("ui.state")
    timer = guitest.addon("ui.handlers").crowd_cache_rebuild_timer
    installed = pathlib.Path(bpy.utils.user_resource("EXTENSIONS", path="user_default"))
    check((installed / "crowd_cache").is_dir(), f"nothing installed in {installed}")

    crowd.keyframe_rate = 6.0  # the crowd must be extracted again: the next draw asks for it
    yield from guitest.wait_until(lambda: bpy.app.timers.is_registered(timer), "a rebuild")
    op(bpy.ops.preferences.addon_disable, module=guitest.MODULE)  # the checkbox, unticked
    check(guitest.MODULE not in bpy.context.preferences.addons, "still enabled")
    found = leftovers(guitest.MODULE, state, timer)  # at once: a timer left would fire soon
    check(not found, f"left at once after disabling: {found}")
    yield from guitest.redraws_without_addon()
    found = leftovers(guitest.MODULE, state, timer)
    check(not found, f"left after disabling and redrawing: {found}")

    repos = list(bpy.context.preferences.extensions.repos)
    index = next(i for i, repo in enumerate(repos) if repo.module == "user_default")
    op(bpy.ops.extensions.package_uninstall, repo_index=index, pkg_id="crowd_cache")
    yield 0.5
    check(not (installed / "crowd_cache").exists(), "its files are still installed")
    found = leftovers(guitest.MODULE, state, timer)
    check(not found, f"left after removing: {found}")
    guitest.screenshot("removed")


guitest.run(steps)
