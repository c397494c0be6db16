"""Operators: each gathers its context, calls one function of the crowd service (ui/crowds.py)
and reports the outcome.

Errors of ours (CrowdCacheError) become one ERROR report and CANCELLED; any other exception is a
bug of ours and becomes one "Internal error" line too, never a traceback in the user's face (set
CROWD_CACHE_DEBUG=1 to have it raised, as on the command line).
"""

import os
import time

import bpy
from bpy.props import BoolProperty, IntProperty, StringProperty

from ..core.errors import CrowdCacheError
from . import crowds, handlers, props, shot, state


def _active(context):
    try:
        return props.active_crowd(context.scene)
    except Exception:  # poll must return a bool, never raise
        return None


def call_api(operator, function, *args, **kwargs):
    """Call a crowd-service function; returns (ok, result) after reporting any failure on
    `operator`."""
    try:
        return True, function(*args, **kwargs)
    except CrowdCacheError as error:
        operator.report({"ERROR"}, str(error))
    except Exception as error:
        if os.environ.get("CROWD_CACHE_DEBUG"):
            raise
        operator.report({"ERROR"}, state.internal_error(error))
    return False, None


def _agent_count(context, crowd_settings) -> int:
    if crowd_settings.source == "SCATTER":
        return int(crowd_settings.agent_count)
    if crowd_settings.point_object is None:
        return 0
    from .sources import evaluated_point_count

    return evaluated_point_count(crowd_settings.point_object, context.evaluated_depsgraph_get())


class _CrowdOperator:
    @classmethod
    def poll(cls, context):
        return _active(context) is not None


class CROWD_CACHE_OT_add_crowd(bpy.types.Operator):
    """Add a crowd of the active armature (or an empty crowd to set up)"""

    bl_idname = "crowd_cache.add_crowd"
    bl_label = "Add Crowd"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return getattr(context, "scene", None) is not None and hasattr(context.scene, "crowd_cache")

    def execute(self, context):
        active = context.active_object
        character = active if active is not None and active.type == "ARMATURE" else None
        ok, _ = call_api(self, crowds.add_crowd, context.scene, character)
        return {"FINISHED"} if ok else {"CANCELLED"}


class CROWD_CACHE_OT_remove_crowd(_CrowdOperator, bpy.types.Operator):
    """Remove the selected crowd (its settings only; no object of the scene changes)"""

    bl_idname = "crowd_cache.remove_crowd"
    bl_label = "Remove Crowd"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        scene_settings = context.scene.crowd_cache
        index = min(scene_settings.active_index, len(scene_settings.crowds) - 1)
        state.runtime(context.scene, scene_settings.crowds[index]).free_gpu()
        scene_settings.crowds.remove(index)
        scene_settings.active_index = max(0, index - 1)
        return {"FINISHED"}


class CROWD_CACHE_OT_add_action(_CrowdOperator, bpy.types.Operator):
    """Add an action slot to the crowd's list"""

    bl_idname = "crowd_cache.add_action"
    bl_label = "Add Action"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        crowd_settings = _active(context)
        crowd_settings.actions.add()
        crowd_settings.active_action = len(crowd_settings.actions) - 1
        return {"FINISHED"}


class CROWD_CACHE_OT_remove_action(_CrowdOperator, bpy.types.Operator):
    """Remove the selected action from the crowd's list"""

    bl_idname = "crowd_cache.remove_action"
    bl_label = "Remove Action"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        crowd_settings = _active(context)
        return crowd_settings is not None and len(crowd_settings.actions) > 0

    def execute(self, context):
        crowd_settings = _active(context)
        crowd_settings.actions.remove(
            min(crowd_settings.active_action, len(crowd_settings.actions) - 1)
        )
        crowd_settings.active_action = max(0, crowd_settings.active_action - 1)
        return {"FINISHED"}


class CROWD_CACHE_OT_add_variation(_CrowdOperator, bpy.types.Operator):
    """Vary this material's colour between agents (or add a palette colour)"""

    bl_idname = "crowd_cache.add_variation"
    bl_label = "Add Variation"
    bl_options = {"REGISTER", "UNDO"}

    material: StringProperty(name="Material")
    colour: BoolProperty(name="Add a Colour", default=False)

    def execute(self, context):
        ok, _ = call_api(self, crowds.add_variation, _active(context), self.material, self.colour)
        return {"FINISHED"} if ok else {"CANCELLED"}


class CROWD_CACHE_OT_remove_variation(_CrowdOperator, bpy.types.Operator):
    """Remove this palette colour (or the material's whole variation)"""

    bl_idname = "crowd_cache.remove_variation"
    bl_label = "Remove Variation"
    bl_options = {"REGISTER", "UNDO"}

    material: StringProperty(name="Material")
    colour: IntProperty(name="Colour", default=-1, min=-1)

    def execute(self, context):
        ok, _ = call_api(
            self, crowds.remove_variation, _active(context), self.material, self.colour
        )
        return {"FINISHED"} if ok else {"CANCELLED"}


class CROWD_CACHE_OT_rebuild(_CrowdOperator, bpy.types.Operator):
    """Extract the character and its actions again and restart the keyframe cache"""

    bl_idname = "crowd_cache.rebuild"
    bl_label = "Rebuild"

    def execute(self, context):
        crowd_settings = _active(context)
        window_manager = context.window_manager
        window_manager.progress_begin(
            0, max(1, len(crowd_settings.actions))
        )  # the cursor shows progress
        try:
            ok, _ = call_api(
                self,
                crowds.rebuild_crowd,
                context.scene,
                crowd_settings,
                progress=lambda done, _total: window_manager.progress_update(done),
            )
        finally:
            window_manager.progress_end()
        handlers.tag_view3d_redraw()
        return {"FINISHED"} if ok else {"CANCELLED"}


class CROWD_CACHE_OT_clear_cache(_CrowdOperator, bpy.types.Operator):
    """Empty the keyframe cache; the next frame bakes what it needs afresh"""

    bl_idname = "crowd_cache.clear_cache"
    bl_label = "Clear Cache"

    def execute(self, context):
        ok, _ = call_api(self, crowds.clear_cache, context.scene, _active(context))
        handlers.tag_view3d_redraw()
        return {"FINISHED"} if ok else {"CANCELLED"}


class CROWD_CACHE_OT_export_texture(_CrowdOperator, bpy.types.Operator):
    """Write the character's animation texture (OpenEXR) and its JSON layout"""

    bl_idname = "crowd_cache.export_texture"
    bl_label = "Export Animation Texture"

    filepath: StringProperty(subtype="FILE_PATH", default="animation.exr")
    filter_glob: StringProperty(default="*.exr", options={"HIDDEN"})

    def invoke(self, context, _event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        ok, _ = call_api(
            self,
            crowds.export_crowd_texture,
            context.scene,
            _active(context),
            bpy.path.abspath(self.filepath),
        )
        if ok:
            self.report({"INFO"}, f"Wrote {self.filepath}")
        return {"FINISHED"} if ok else {"CANCELLED"}


class _StepsOperator:
    """Runs a generator of (done, total) steps: all in one go where there is no event loop
    (background mode, scripts), else a slice of work per timer tick with progress shown, so the
    interface stays responsive and Esc is heard between steps."""

    SLICE_S = 0.05  # work per timer tick

    def _start(self, context, steps, total: int):
        self._steps, self._done, self._total = steps, 0, total
        if bpy.app.background or context.window is None:  # no event loop: all in one go
            return self._step(context, float("inf"))
        window_manager = context.window_manager
        window_manager.progress_begin(0, max(1, total))
        self._timer = window_manager.event_timer_add(0.01, window=context.window)
        window_manager.modal_handler_add(self)
        self._show_progress(context)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._steps.close()  # the generator's own clean-up runs
            self._stop(context)
            self.report({"WARNING"}, self._cancelled_message())
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        result = self._step(context, self.SLICE_S)
        if result != {"RUNNING_MODAL"}:
            self._stop(context)
        else:
            self._show_progress(context)
        return result

    def _advance(self, seconds: float):
        """Run steps for about `seconds`; the generator's result once done, else None."""
        deadline = time.perf_counter() + seconds
        try:
            while True:
                self._done, self._total = next(self._steps)
                if time.perf_counter() >= deadline:
                    return None
        except StopIteration as finished:
            return finished.value

    def _step(self, context, seconds):
        ok, result = call_api(self, self._advance, seconds)
        if ok and result is None:
            context.window_manager.progress_update(self._done)
            return {"RUNNING_MODAL"}
        if ok:
            self.report({"INFO"}, self._finished_message(result))
        return {"FINISHED"} if ok else {"CANCELLED"}

    def _show_progress(self, context):
        workspace = getattr(context, "workspace", None)
        if workspace is not None:
            workspace.status_text_set(
                f"{self.bl_label}: {self._done} of {self._total} done (Esc cancels)"
            )

    def _stop(self, context):
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        workspace = getattr(context, "workspace", None)
        if workspace is not None:
            workspace.status_text_set(None)


class CROWD_CACHE_OT_convert_to_objects(_StepsOperator, _CrowdOperator, bpy.types.Operator):
    """Make real armature and mesh copies of every agent, for final renders in EEVEE or Cycles"""

    bl_idname = "crowd_cache.convert_to_objects"
    bl_label = "Convert to Objects"
    bl_options = {"REGISTER", "UNDO"}

    def invoke(self, context, event):
        from .convert import WARN_ABOVE_AGENTS

        count = _agent_count(context, _active(context))
        if count > WARN_ABOVE_AGENTS:
            return context.window_manager.invoke_confirm(
                self,
                event,
                title="Convert to Objects",
                message=f"This makes {count} armatures and their meshes (Esc cancels)",
            )
        return self.execute(context)

    def execute(self, context):
        ok, steps = call_api(self, crowds.convert_to_objects_steps, context.scene, _active(context))
        if not ok:
            return {"CANCELLED"}
        return self._start(context, steps, _agent_count(context, _active(context)))

    def _finished_message(self, collection):
        return f"Made {len(collection.objects)} objects in '{collection.name}'"

    def _cancelled_message(self):
        return "Convert to Objects cancelled; nothing was kept"


class CROWD_CACHE_OT_playblast(_StepsOperator, bpy.types.Operator):
    """Render the scene's camera over the frame range, the set as Solid mode draws it and every
    shown crowd in it, as PNG frames in the output folder (and a movie when the output format is
    FFmpeg)"""

    bl_idname = "crowd_cache.playblast"
    bl_label = "Playblast"

    current_frame_only: BoolProperty(
        name="Current Frame Only",
        default=False,
        description="Render the current frame only, not the frame range (and no movie)",
    )

    @classmethod
    def poll(cls, context):
        return getattr(context, "scene", None) is not None and hasattr(context.scene, "crowd_cache")

    def execute(self, context):
        ok, steps = call_api(self, shot.playblast_steps, context, self.current_frame_only)
        if not ok:
            return {"CANCELLED"}
        frames = shot.playblast_frames(context.scene, self.current_frame_only)
        return self._start(context, steps, len(frames))

    def _finished_message(self, result):
        where = os.path.dirname(result["frames"][0])
        movie = f" and {result['movie']}" if result["movie"] else ""
        return f"Playblast: {len(result['frames'])} frames in {where}{movie}"

    def _cancelled_message(self):
        return f"Playblast cancelled after {self._done} of {self._total} frames; those are kept"


class CROWD_CACHE_OT_benchmark(_CrowdOperator, bpy.types.Operator):
    """Run cache, skinning and static drawing side by side on this crowd and report"""

    bl_idname = "crowd_cache.benchmark"
    bl_label = "Benchmark"

    def execute(self, context):
        ok, result = call_api(self, crowds.benchmark_crowd, context.scene, _active(context))
        if ok:
            times = ", ".join(f"{mode} {ms:.1f} ms" for mode, ms in result["frame_ms"].items())
            self.report({"INFO"}, f"{result['agents']} agents, median frame: {times}")
        return {"FINISHED"} if ok else {"CANCELLED"}


CLASSES = (
    CROWD_CACHE_OT_add_crowd,
    CROWD_CACHE_OT_remove_crowd,
    CROWD_CACHE_OT_add_action,
    CROWD_CACHE_OT_remove_action,
    CROWD_CACHE_OT_add_variation,
    CROWD_CACHE_OT_remove_variation,
    CROWD_CACHE_OT_rebuild,
    CROWD_CACHE_OT_clear_cache,
    CROWD_CACHE_OT_export_texture,
    CROWD_CACHE_OT_convert_to_objects,
    CROWD_CACHE_OT_benchmark,
    CROWD_CACHE_OT_playblast,
)
