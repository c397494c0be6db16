"""Drawing a crowd inside Blender's 3D viewport: what the add-on's SpaceView3D draw handler calls.

`draw_plan` draws one planned frame into the framebuffer Blender has bound (POST_VIEW), depth
tested against the scene, with the region's own view and projection, and leaves the GPU state as
it found it. It never raises: a draw callback that raises is printed by Blender on every redraw,
so problems come back as a one-line reason for the panel instead.

A plan is shared by every redraw and viewport of a scene frame: the renderer bakes its keys on
the first draw of that plan only, later draws of the same plan blend from the cache as it stands.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import CrowdCacheError
from .camera import Camera

_backend = None


def blender_backend():
    """The one Blender backend of this session, made (and the GPU initialised) on first use."""
    global _backend
    if _backend is None:
        from ..core.files import signals_held

        with signals_held():  # the GPU's start-up (a render) must not be cut in half
            from .blender_backend import BlenderBackend

            _backend = BlenderBackend()
    return _backend


def release():
    """Let go of the session's Blender backend and what it keeps on the GPU (the add-on's
    unregister calls this after freeing every renderer); the next draw makes a new one."""
    global _backend
    backend, _backend = _backend, None
    if backend is not None:
        backend.close()


def new_renderer(character, library, capacity: int):
    """A CrowdRenderer for one crowd on the Blender backend; GPU resources come on its first draw
    and go with its free()."""
    from .renderer import CrowdRenderer

    return CrowdRenderer(blender_backend(), character, library, capacity)


def drawing_size() -> tuple[int, int] | None:
    """(width, height) of the bound framebuffer's viewport, what a draw covers; None without a
    GPU."""
    try:
        import gpu
    except ImportError:
        return None
    _x, _y, width, height = gpu.state.viewport_get()
    return int(width), int(height)


def region_camera(region_data) -> Camera:
    """The view and projection of a 3D viewport region (bpy.types.RegionView3D)."""
    return Camera(
        view=np.array(region_data.view_matrix, dtype=np.float32),
        projection=np.array(region_data.window_matrix, dtype=np.float32),
    )


def draw_plan(
    renderer,
    plan,
    crowd,
    mode: str = "cache",
    colour_mode: str = "material",
    camera: Camera | None = None,
    visible=None,
    levels=None,
) -> str | None:
    """Draw a crowd's planned frame into the bound framebuffer; None when drawn, else why not.

    camera: None takes the current region's matrices (bpy.context.region_data), as in a draw
    handler; offscreen callers (tests, documentation pictures) pass their own. visible: the
    agents to draw (core/visibility.py; None: all); levels: each one's level of detail.
    """
    try:
        import gpu

        from .blender_backend import CURRENT_FRAMEBUFFER

        saved = _saved_state(gpu)
    except Exception as error:  # no GPU here at all (or no Blender)
        return _reason(error)
    try:
        if camera is None:
            import bpy

            region_data = bpy.context.region_data
            if region_data is None:
                return "viewport: no 3D view region to draw in"
            camera = region_camera(region_data)
        renderer.draw(
            plan,
            crowd,
            camera,
            mode=mode,
            colour_mode=colour_mode,
            target=CURRENT_FRAMEBUFFER,
            clear=False,
            visible=visible,
            levels=levels,
        )
        return None
    except Exception as error:
        return _reason(error)
    finally:
        _restore_state(gpu, saved)


def _reason(error: Exception) -> str:
    if isinstance(error, CrowdCacheError):
        return str(error)
    text = " ".join(str(error).split())
    return f"crowd drawing failed: {type(error).__name__}: {text}"


def _saved_state(gpu) -> dict:
    return {
        "blend": gpu.state.blend_get(),
        "depth_test": gpu.state.depth_test_get(),
        "depth_mask": gpu.state.depth_mask_get(),
        "viewport": gpu.state.viewport_get(),
    }


def _restore_state(gpu, saved: dict):
    gpu.state.blend_set(saved["blend"])
    gpu.state.depth_test_set(saved["depth_test"])
    gpu.state.depth_mask_set(saved["depth_mask"])
    gpu.state.viewport_set(*saved["viewport"])
    # No getters exist for these: put back Blender's defaults, which draw callbacks start from.
    gpu.state.face_culling_set("NONE")
    gpu.state.program_point_size_set(False)
    gpu.state.point_size_set(1.0)
