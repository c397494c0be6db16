"""Crowd Cache: GPU keyframe-cache crowds for Blender.

Importing this package imports neither bpy nor gpu: the command line (`python -m crowd_cache_addon`)
and the numpy core work without Blender. Blender calls register()/unregister(), which load the
add-on layer only then.
"""

__version__ = "0.1.0"


def register():
    from .ui import registration

    registration.register()


def unregister():
    from .ui import registration

    registration.unregister()
