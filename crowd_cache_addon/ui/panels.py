"""The "Crowd" tab of the 3D viewport sidebar: settings, live statistics, one-line errors.

Panels read settings and the runtime memory (ui/state.py) only: they never extract, plan or touch
the GPU, and a panel that hits a bug shows one line instead of raising.
"""

import bpy

from . import crowds, props, state
from .validate import crowd_problem


def _megabytes(n: int) -> str:
    return f"{n / 2**20:.1f} MB" if n else state.PLACEHOLDER


def _safe_draw(draw):
    def wrapper(self, context):
        try:
            draw(self, context)
        except Exception as error:  # a panel must never raise into Blender's UI
            self.layout.label(text=f"Panel error: {type(error).__name__}: {error}", icon="ERROR")

    wrapper.__doc__ = draw.__doc__
    return wrapper


class CROWD_CACHE_UL_crowds(bpy.types.UIList):
    def draw_item(self, _context, layout, _data, item, _icon, _active_data, _active_prop, _index):
        row = layout.row(align=True)
        row.prop(item, "name", text="", emboss=False, icon="COMMUNITY")
        row.prop(
            item, "enabled", text="", emboss=False, icon="HIDE_OFF" if item.enabled else "HIDE_ON"
        )


class CROWD_CACHE_UL_actions(bpy.types.UIList):
    """Action names and weights; the rest of the selected action is under the list, since more
    in each row leaves too little room for names at the default sidebar width."""

    def draw_item(self, _context, layout, _data, item, _icon, _active_data, _active_prop, _index):
        row = layout.split(factor=0.7, align=True)
        row.label(text=item.action.name if item.action else "(no action)", icon="ACTION")
        row.prop(item, "weight", text="")


class _CrowdPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Crowd"


class _CrowdSubPanel(_CrowdPanel):
    bl_parent_id = "CROWD_CACHE_PT_main"

    @classmethod
    def poll(cls, context):
        try:
            return props.active_crowd(context.scene) is not None
        except Exception:
            return False


class CROWD_CACHE_PT_main(_CrowdPanel, bpy.types.Panel):
    bl_label = "Crowd Cache"

    @_safe_draw
    def draw(self, context):
        layout = self.layout
        scene_settings = context.scene.crowd_cache
        row = layout.row()
        row.template_list(
            "CROWD_CACHE_UL_crowds",
            "",
            scene_settings,
            "crowds",
            scene_settings,
            "active_index",
            rows=2,
        )
        column = row.column(align=True)
        column.operator("crowd_cache.add_crowd", icon="ADD", text="")
        column.operator("crowd_cache.remove_crowd", icon="REMOVE", text="")
        crowd_settings = props.active_crowd(context.scene)
        if crowd_settings is None:
            layout.label(text="Select an armature and add a crowd")
            return
        rt = state.peek(context.scene, crowd_settings)
        problem = crowd_problem(context.scene, crowd_settings) or (
            rt.error if rt is not None else ""
        )
        if problem:
            layout.label(text=problem, icon="ERROR")
        elif rt is None or rt.dirty:
            layout.label(text="Building on the next redraw (or press Rebuild)", icon="INFO")
        elif (
            rt.character is not None
        ):  # drawn, but the rig lost something on the way (trimmed weights...)
            for warning in rt.character.warnings:
                layout.label(text=warning, icon="INFO")
        row = layout.row(align=True)
        row.operator("crowd_cache.rebuild", icon="FILE_REFRESH")
        row.operator("crowd_cache.clear_cache", icon="TRASH")


class CROWD_CACHE_PT_character(_CrowdSubPanel, bpy.types.Panel):
    bl_label = "Character"

    @_safe_draw
    def draw(self, context):
        layout = self.layout
        crowd_settings = props.active_crowd(context.scene)
        layout.prop(crowd_settings, "character")
        row = layout.row()
        row.template_list(
            "CROWD_CACHE_UL_actions",
            "",
            crowd_settings,
            "actions",
            crowd_settings,
            "active_action",
            rows=2,
        )
        column = row.column(align=True)
        column.operator("crowd_cache.add_action", icon="ADD", text="")
        column.operator("crowd_cache.remove_action", icon="REMOVE", text="")
        if 0 <= crowd_settings.active_action < len(crowd_settings.actions):
            item = crowd_settings.actions[crowd_settings.active_action]
            layout.prop(item, "action")
            layout.prop(item, "motion")
            row = layout.split(factor=0.4)
            row.label(text="Travel")
            row.label(
                text=crowds.travel_label(
                    context.scene, crowd_settings, crowd_settings.active_action
                )
            )
            layout.prop(item, "use_speed_range")  # its own line: beside From and To it is cut
            row = layout.row(align=True)
            row.active = item.use_speed_range
            row.prop(item, "speed_min")
            row.prop(item, "speed_max")
        layout.prop(crowd_settings, "keyframe_rate")


class CROWD_CACHE_PT_agents(_CrowdSubPanel, bpy.types.Panel):
    bl_label = "Agents"

    @_safe_draw
    def draw(self, context):
        layout = self.layout
        crowd_settings = props.active_crowd(context.scene)
        layout.row().prop(crowd_settings, "source", expand=True)
        if crowd_settings.source == "POINTS":
            layout.prop(crowd_settings, "point_object")
            row = layout.row(align=True)
            row.prop(crowd_settings, "follow_points")
            sub = row.row(align=True)
            sub.active = crowd_settings.follow_points
            sub.prop(crowd_settings, "match_speed")
        else:
            layout.prop(crowd_settings, "agent_count")
            layout.prop(crowd_settings, "area")
            layout.prop(crowd_settings, "boundary")
        layout.prop(crowd_settings, "seed")
        layout.prop(crowd_settings, "offset_randomness")
        layout.prop(crowd_settings, "speed_randomness")


class CROWD_CACHE_PT_cache(_CrowdSubPanel, bpy.types.Panel):
    bl_label = "Keyframe Cache"

    @_safe_draw
    def draw(self, context):
        layout = self.layout
        crowd_settings = props.active_crowd(context.scene)
        row = layout.row()
        row.prop(crowd_settings, "cache_size")
        row.label(text=_megabytes(crowds.cache_bytes(context.scene, crowd_settings)))
        suggested = crowds.suggested_cache_size(context.scene, crowd_settings)
        if suggested is not None:  # short lines: one long line is cut at the default width
            column = layout.column(align=True)
            column.label(text=f"Suggested: {suggested} slots")
            column.label(text=f"(at most {crowds.SUGGESTION_TARGET:.0%} skinned per frame)")
            rt = state.peek(context.scene, crowd_settings)
            if rt is not None and rt.dispersion > crowds.IN_STEP:
                column.label(text="Agents move in step:", icon="INFO")
                column.label(text="fewer slots may do")
        layout.prop(crowd_settings, "policy")
        if crowd_settings.policy == "OPT":
            layout.prop(crowd_settings, "lookahead")
        layout.prop(crowd_settings, "planner")
        layout.prop(crowd_settings, "prefetch")
        layout.prop(crowd_settings, "cull")
        layout.prop(crowd_settings, "lod")
        layout.prop(crowd_settings, "lod_error")  # its own line: beside the toggle it is cut off
        layout.prop(crowd_settings, "colour_mode")


class CROWD_CACHE_PT_variation(_CrowdSubPanel, bpy.types.Panel):
    bl_label = "Colour Variation"
    bl_options = {"DEFAULT_CLOSED"}

    @_safe_draw
    def draw(self, context):
        layout = self.layout
        crowd_settings = props.active_crowd(context.scene)
        rt = state.peek(context.scene, crowd_settings)
        if rt is None or rt.character is None:
            layout.label(text="The character's materials show once it is extracted")
            return
        layout.label(text="Each agent's pick follows the crowd's Seed")
        for material in rt.character.materials:
            box = layout.box()
            item = crowd_settings.variations.get(material.name)
            row = box.row(align=True)
            row.label(text=material.name, icon="MATERIAL")
            if item is None:
                row.operator(
                    "crowd_cache.add_variation", text="Vary", icon="ADD"
                ).material = material.name
                continue
            remove = row.operator("crowd_cache.remove_variation", text="", icon="X")
            remove.material, remove.colour = material.name, -1
            for i, colour in enumerate(item.colours):
                line = box.row(align=True)
                line.prop(colour, "colour", text="")
                line.prop(colour, "weight")
                gone = line.operator("crowd_cache.remove_variation", text="", icon="REMOVE")
                gone.material, gone.colour = material.name, i
            add = box.operator("crowd_cache.add_variation", text="Add Colour", icon="ADD")
            add.material, add.colour = material.name, True
            column = box.column(align=True)
            column.prop(item, "hue")
            column.prop(item, "saturation")
            column.prop(item, "value")


class CROWD_CACHE_PT_stats(_CrowdSubPanel, bpy.types.Panel):
    bl_label = "Statistics"

    @_safe_draw
    def draw(self, context):
        crowd_settings = props.active_crowd(context.scene)
        rt = state.peek(context.scene, crowd_settings)
        stats = rt.stats if rt is not None else {}
        placeholder = state.PLACEHOLDER
        rows = (
            ("Agents", stats.get("agents", placeholder)),
            ("Visible", stats.get("visible", placeholder)),
            ("Culled", stats.get("culled", placeholder)),
            (
                "Per level",
                " / ".join(map(str, stats["levels"])) if "levels" in stats else placeholder,
            ),
            ("Blended", stats.get("blended", placeholder)),
            ("Skinned", stats.get("skinned", placeholder)),
            ("Bakes", stats.get("cache_updates", placeholder)),
            ("Hit rate", f"{stats['hit_rate']:.0%}" if "hit_rate" in stats else placeholder),
            ("Memory", _megabytes(stats.get("bytes_resident", 0))),
            ("Time", f"{stats['ms']:.2f} ms" if "ms" in stats else placeholder),
        )
        column = self.layout.column(align=True)
        for label, value in rows:  # one row per figure: label on the left, value on the right
            row = column.split(factor=0.5)
            row.label(text=label)
            row.label(text=str(value))


class CROWD_CACHE_PT_tools(_CrowdSubPanel, bpy.types.Panel):
    bl_label = "Tools"
    bl_options = {"DEFAULT_CLOSED"}

    @_safe_draw
    def draw(self, _context):
        column = self.layout.column(align=True)
        column.operator("crowd_cache.export_texture", icon="EXPORT")
        column.operator("crowd_cache.convert_to_objects", icon="OUTLINER_OB_ARMATURE")
        column.operator("crowd_cache.benchmark", icon="TIME")
        column.separator()
        row = column.row(align=True)
        row.operator("crowd_cache.playblast", icon="RENDER_ANIMATION")
        row.operator(
            "crowd_cache.playblast", text="Frame", icon="RENDER_STILL"
        ).current_frame_only = True


def view_menu_entry(menu, _context):
    """Playblast in the 3D view's View menu, beside Blender's own Viewport Render."""
    menu.layout.separator()
    menu.layout.operator("crowd_cache.playblast", icon="RENDER_ANIMATION")


CLASSES = (
    CROWD_CACHE_UL_crowds,
    CROWD_CACHE_UL_actions,
    CROWD_CACHE_PT_main,
    CROWD_CACHE_PT_character,
    CROWD_CACHE_PT_agents,
    CROWD_CACHE_PT_cache,
    CROWD_CACHE_PT_variation,
    CROWD_CACHE_PT_stats,
    CROWD_CACHE_PT_tools,
)
