"""Every difference between the Blender versions Crowd Cache runs on, in one place.

Blender 4.4 made actions slotted (an action holds channels for several IDs, each user picks a
slot: `animation_data.action_slot`, `NlaStrip.action_slot`, F-curves in layers, strips and
channelbags). Before 4.4 (4.2 LTS, 4.3) an action is one flat list of F-curves and there are no
slots: there, every function here takes and returns None for a slot.
"""

from __future__ import annotations

import bpy

SLOTTED_ACTIONS = hasattr(bpy.types, "ActionSlot")  # Blender 4.4+


def active_slot(anim):
    """The slot the animation data plays its active action through (None before 4.4)."""
    return anim.action_slot if SLOTTED_ACTIONS else None


def strip_slot(strip):
    return strip.action_slot if SLOTTED_ACTIONS else None


def assign(owner, action, slot):
    """Make `action` (through `slot`) the action of `owner`: AnimData or NlaStrip."""
    owner.action = action
    if SLOTTED_ACTIONS and slot is not None:
        owner.action_slot = slot


def actions_for(armature) -> list:
    """(action, slot) of the file's actions made for `armature`: since 4.4 those with a slot
    named after it ('OB' + name); before 4.4, when nothing names its owner, those that only a
    fake user keeps and that have an F-curve on one of its bones' names."""
    if SLOTTED_ACTIONS:
        wanted = "OB" + armature.name
        return [(a, a.slots[wanted]) for a in bpy.data.actions if a.slots.get(wanted) is not None]
    bones = {f'pose.bones["{bone.name}"]' for bone in armature.data.bones}
    return [
        (a, None)
        for a in bpy.data.actions
        if a.users == a.use_fake_user
        and any(fc.data_path.partition('"]')[0] + '"]' in bones for fc in a.fcurves)
    ]


def slots(action) -> list:
    return list(action.slots) if SLOTTED_ACTIONS else []


def slot_named(action, identifier: str):
    """The slot `identifier` ('OB' + object name) of `action`; None if missing or before 4.4."""
    return action.slots.get(identifier) if SLOTTED_ACTIONS else None


def fcurves(action, slot) -> list:
    """The F-curves `slot` of `action` animates (before 4.4: all of the action's)."""
    if not SLOTTED_ACTIONS:
        return list(action.fcurves)
    found = []
    for layer in action.layers:
        for strip in layer.strips:
            bag = strip.channelbag(slot) if slot is not None else None
            if bag is not None:
                found.extend(bag.fcurves)
    return found


def strip_curve(strip, path: str):
    """The F-curve that animates an NLA strip's own `path` (strip_time, influence): the same on
    every version, here because `fcurves` is a name that changed meaning on actions."""
    return strip.fcurves.find(path)


def object_slots(action) -> list:
    """The slots of `action` that can animate an object; before 4.4 only [None]: the action as a
    whole."""
    if not SLOTTED_ACTIONS:
        return [None]
    return [s for s in action.slots if s.target_id_type in ("OBJECT", "UNSPECIFIED")]


def material_nodes(material):
    """The node tree `material` renders with, or None: before 5.0 a material can have its nodes
    off (Use Nodes), and then draws in its viewport display colour; 5.0 always uses them (and
    deprecates the switch)."""
    if bpy.app.version < (5, 0, 0) and not material.use_nodes:
        return None
    return material.node_tree


# -- output formats, the compositor and the sequencer (docs/rendering.md, "Shots") ------------
#
# Blender 5.0 groups file formats by a media type (image, multilayer image, video) that must be
# set before the format; it replaced the scene's embedded compositor tree (use_nodes, node_tree,
# a Composite node) by a node group whose Group Output is the picture; and since 4.4 a sequence
# editor lists its strips as `strips` (`sequences` before; 5.0 dropped it).

MEDIA_TYPES = {"FFMPEG": "VIDEO", "OPEN_EXR_MULTILAYER": "MULTI_LAYER_IMAGE"}


def set_file_format(image_settings, file_format: str):
    """Make `file_format` ('PNG', 'OPEN_EXR', 'FFMPEG', ...) the output format."""
    if hasattr(image_settings, "media_type"):  # Blender 5.0+
        image_settings.media_type = MEDIA_TYPES.get(file_format, "IMAGE")
    image_settings.file_format = file_format


def new_compositor(scene):
    """An empty compositor for `scene` (a scene of ours): returns (tree, output node, the node
    group to remove afterwards or None). The output node's first input is the picture."""
    if hasattr(scene, "compositing_node_group"):  # Blender 5.0+
        tree = bpy.data.node_groups.new(f"{scene.name} compositor", "CompositorNodeTree")
        tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        scene.compositing_node_group = tree
        return tree, tree.nodes.new("NodeGroupOutput"), tree
    scene.use_nodes = True  # makes the scene's own tree, which goes with the scene
    tree = scene.node_tree
    tree.nodes.clear()
    return tree, tree.nodes.new("CompositorNodeComposite"), None


def strips(sequence_editor):
    """The strips of a sequence editor, to add to (`new_image`)."""
    if hasattr(sequence_editor, "strips"):  # Blender 4.4+
        return sequence_editor.strips
    return sequence_editor.sequences
