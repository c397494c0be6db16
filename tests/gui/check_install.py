"""Install from Disk: the zip installs and enables through Blender's extension operator, and the
3D view's sidebar gets its Crowd tab, which says what to do first."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import guitest
from guitest import check


def steps():
    check(guitest.MODULE not in bpy.context.preferences.addons, "enabled before installing")
    yield from guitest.install_extension()
    installed = pathlib.Path(bpy.utils.user_resource("EXTENSIONS", path="user_default"))
    check((installed / "crowd_cache" / "blender_manifest.toml").is_file(), f"not in {installed}")
    for name in ("CROWD_CACHE_PT_main", "CROWD_CACHE_OT_add_crowd", "CROWD_CACHE_OT_rebuild"):
        check(hasattr(bpy.types, name), f"{name} is not registered")
    yield from guitest.open_crowd_tab()
    guitest.screenshot("install_crowd_tab")


guitest.run(steps)
