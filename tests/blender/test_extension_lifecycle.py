"""The installed extension enabled and disabled 100 times in one process: after each disable
nothing of ours is registered, after each enable exactly one of each; memory stays flat.
Also: unregister() twice is harmless, a register() failing halfway leaves nothing."""

import importlib.util
import os
import sys
import tempfile

# A script run by `blender --python` does not get its own folder on sys.path.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bpy  # noqa: E402

# isort: split
import addon_utils  # noqa: E402  (importable only after bpy)
from _common import ROOT, check, rss_bytes

MODULE = "bl_ext.user_default.crowd_cache"
CYCLES = 100
ONE_EACH = {
    "class": 26,
    "property": 1,
    "app_handler": 6,
    "draw_handler": 1,
    "menu": 1,
    "timer": 0,
}
NOTHING = dict.fromkeys(ONE_EACH, 0)


def counts():
    debug = sys.modules[MODULE + ".crowd_cache_addon.ui.registration"]._debug_state()
    return {k: debug[k] for k in ONE_EACH}, debug


def blender_side(debug):
    """What Blender shows, beside the ledger: our classes, app handlers, View menu entries and
    the Scene property."""
    return (
        debug["classes_in_blender"],
        debug["app_handlers_in_blender"],
        debug["menu_entries_in_blender"],
        debug["scene_property"],
    )


spec = importlib.util.spec_from_file_location(
    "build_extension", ROOT / "tools" / "build_extension.py"
)
build_extension = importlib.util.module_from_spec(spec)
spec.loader.exec_module(build_extension)
dist = tempfile.TemporaryDirectory(prefix="crowd-cache-dist-")
zip_path = build_extension.build(dist.name)
bpy.ops.extensions.package_install_files(
    filepath=str(zip_path), repo="user_default", enable_on_install=True
)
check(MODULE in bpy.context.preferences.addons, "the installed extension is not enabled")
# Nothing GPU-related at import or register time: in background mode the GPU is still off.
check(
    not [name for name in sys.modules if name.startswith(MODULE) and ".render." in name],
    "enabling imported the renderer",
)
if bpy.app.background:
    import gpu

    try:
        gpu.capabilities.max_texture_size_get()
        check(False, "enabling initialised the GPU")
    except SystemError:
        pass

baseline = 0
for cycle in range(CYCLES):
    if cycle == 10:  # after warm-up: Python's and Blender's allocators have settled
        baseline = rss_bytes()
    addon_utils.disable(MODULE, default_set=True)
    found, debug = counts()
    check(
        found == NOTHING and blender_side(debug) == (0, 0, 0, False),
        f"cycle {cycle}: left registered after disable: {found} {blender_side(debug)}",
    )
    addon_utils.enable(MODULE, default_set=True)
    found, debug = counts()
    check(
        found == ONE_EACH and blender_side(debug) == (26, 6, 1, True),
        f"cycle {cycle}: after enable: {found} {blender_side(debug)}",
    )
growth = rss_bytes() - baseline
check(growth < 5 * 2**20, f"memory grew {growth / 2**20:.1f} MB over {CYCLES - 10} cycles")

package = sys.modules[MODULE + ".crowd_cache_addon"]
package.unregister()
package.unregister()  # twice: harmless
check(counts()[0] == NOTHING, "unregister() twice left something")

ledger = sys.modules[MODULE + ".crowd_cache_addon.ui.ledger"]
real_add_draw_handler = ledger.add_draw_handler


def failing_add_draw_handler(*_args):
    raise RuntimeError("injected failure")


ledger.add_draw_handler = failing_add_draw_handler
try:
    package.register()
    check(False, "register() did not raise the injected failure")
except RuntimeError:
    pass
ledger.add_draw_handler = real_add_draw_handler
found, debug = counts()
check(
    found == NOTHING and blender_side(debug) == (0, 0, 0, False),
    f"a register() failing halfway left {found} {blender_side(debug)}",
)
package.register()
check(counts()[0] == ONE_EACH, "register() after a failed one did not register everything")
addon_utils.disable(MODULE, default_set=True)
dist.cleanup()
print(f"{CYCLES} enable/disable cycles, memory growth {growth / 2**20:.2f} MB")
