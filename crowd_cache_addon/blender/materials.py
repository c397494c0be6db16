"""How a character's materials look, read at extraction: base colour, image, UV map, alpha clip.

For every material slot of every part this follows the material's surface back from its active
output, as Blender's glTF and FBX importers build it:
    Image Texture [-> Mix (Multiply) with a colour or a vertex colour]... -> Principled Base Color
the image's UV input from a UV Map, a Texture Coordinate's UV or a Mapping node (a Point mapping
is applied to the UVs here, once), and the Alpha input when it clips the image's alpha (the glTF
importer's `1 - (alpha < cutoff)`, or the legacy Alpha Clip blend mode). A material without nodes
gives its viewport display colour. What it cannot follow it names, all of it in one warning, and
draws what it could read. Images are read through Blender's image API into numpy
(core.character.Image): nothing of Blender is kept. docs/characters.md, "Materials".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.character import DEFAULT_MATERIAL, Image, Material
from . import compat

SURFACES = {  # shader nodes whose colour input is the base colour
    "ShaderNodeBsdfPrincipled": "Base Color",
    "ShaderNodeBsdfDiffuse": "Color",
    "ShaderNodeEmission": "Color",
}
VERTEX_COLOURS = ("ShaderNodeVertexColor", "ShaderNodeAttribute")
DEFAULT_CLIP = 0.5  # a texture's alpha straight into Alpha (blended) is drawn clipped here


@dataclass
class Slot:
    """One material slot of a part as the crowd draws it."""

    material: Material
    image: object = None  # the bpy Image, or None
    uv_map: str = ""  # the UV map its image reads, "" for the mesh's active render map
    mapping: np.ndarray | None = None  # (3, 3) homogeneous 2-D Point mapping of the UVs, or None


@dataclass
class _Follow:
    """What following one material found."""

    colour: np.ndarray = field(default_factory=lambda: np.ones(3))
    image_node: object = None
    notes: list[str] = field(default_factory=list)


def _linked(socket):
    """(node, output socket) feeding `socket`, skipping reroutes and muted links; None if none."""
    while socket.is_linked:
        link = socket.links[0]
        if not link.is_valid or link.is_muted:
            return None
        node = link.from_node
        if node.bl_idname == "NodeReroute":
            socket = node.inputs[0]
            continue
        return node, link.from_socket
    return None


def _surface(tree):
    """The shader node the active material output shows, or None."""
    outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    active = [n for n in outputs if n.is_active_output] or outputs
    if not active:
        return None
    found = _linked(active[0].inputs["Surface"])
    return found[0] if found else None


def socket(sockets, identifier: str):
    """The socket of that identifier (names repeat: the Mix node has three inputs named 'A')."""
    return next(s for s in sockets if s.identifier == identifier)


def _mix_inputs(node):
    """(factor, a, b) sockets of a colour Mix node in Multiply mode, or None."""
    if node.bl_idname == "ShaderNodeMix" and node.data_type == "RGBA":
        names = ("Factor_Float", "A_Color", "B_Color")
    elif node.bl_idname == "ShaderNodeMixRGB":
        names = ("Fac", "Color1", "Color2")
    else:
        return None
    sockets = tuple(socket(node.inputs, name) for name in names)
    factor = sockets[0]
    if node.blend_type != "MULTIPLY" or factor.is_linked or abs(factor.default_value - 1) > 1e-6:
        return None
    return sockets


def _follow_colour(socket, found: _Follow, where: str):
    """Multiply into `found` what feeds a colour socket: constants, an image, vertex colours."""
    source = _linked(socket)
    if source is None:
        found.colour = found.colour * np.asarray(socket.default_value[:3], dtype=np.float64)
        return
    node, output = source
    if node.bl_idname == "ShaderNodeTexImage" and output.identifier == "Color":
        if found.image_node is not None:
            found.notes.append(f"a second image ('{node.name}') feeds {where}")
            return
        found.image_node = node
        return
    if node.bl_idname == "ShaderNodeRGB":
        found.colour = found.colour * np.asarray(output.default_value[:3], dtype=np.float64)
        return
    if node.bl_idname in VERTEX_COLOURS:
        found.notes.append(f"its vertex colours ('{node.name}') are left out, as Solid mode does")
        return
    mix = _mix_inputs(node)
    if mix is not None:
        _follow_colour(mix[1], found, where)
        _follow_colour(mix[2], found, where)
        return
    found.notes.append(f"node '{node.name}' ({node.bl_label}) feeds {where}, left out")


def _uv_source(node, found: _Follow):
    """(UV map name, (3, 3) mapping or None) the image node reads its coordinates from."""
    mapping = None
    source = _linked(node.inputs["Vector"])
    if source is not None and source[0].bl_idname == "ShaderNodeMapping":
        mapping_node = source[0]
        if mapping_node.vector_type != "POINT" or any(
            mapping_node.inputs[name].is_linked for name in ("Location", "Rotation", "Scale")
        ):
            found.notes.append(f"mapping '{mapping_node.name}' is not a fixed Point mapping")
        else:
            mapping = _point_mapping(mapping_node)
        source = _linked(mapping_node.inputs["Vector"])
    if source is None:
        return "", mapping
    feeding, output = source
    if feeding.bl_idname == "ShaderNodeUVMap":
        return feeding.uv_map, mapping
    if feeding.bl_idname == "ShaderNodeTexCoord" and output.identifier == "UV":
        return "", mapping
    found.notes.append(
        f"image '{node.name}' reads coordinates from '{feeding.name}' ({feeding.bl_label}), "
        "drawn with the UV map"
    )
    return "", mapping


def _point_mapping(node) -> np.ndarray | None:
    """The Mapping node's Point transform restricted to UV (x, y): location + R(z) scale."""
    location = node.inputs["Location"].default_value
    rotation = node.inputs["Rotation"].default_value
    scale = node.inputs["Scale"].default_value
    if abs(rotation[0]) > 1e-9 or abs(rotation[1]) > 1e-9:
        return None
    c, s = math.cos(rotation[2]), math.sin(rotation[2])
    return np.array(
        [
            [c * scale[0], -s * scale[1], location[0]],
            [s * scale[0], c * scale[1], location[1]],
            [0.0, 0.0, 1.0],
        ]
    )


def _alpha_clip(surface, image_node, found: _Follow) -> float | None:
    """The alpha below which the image's fragments are dropped, or None (opaque)."""
    if surface.bl_idname != "ShaderNodeBsdfPrincipled" or image_node is None:
        return None
    alpha = surface.inputs["Alpha"]
    source = _linked(alpha)
    if source is None:
        return None
    node, output = source
    scale = 1.0
    # The glTF importer's clip: 1 - (alpha * factor < cutoff)
    subtract = node.bl_idname == "ShaderNodeMath" and node.operation == "SUBTRACT"
    if subtract and not node.inputs[0].is_linked and node.inputs[0].default_value == 1.0:
        less = _linked(node.inputs[1])
        if less and less[0].bl_idname == "ShaderNodeMath" and less[0].operation == "LESS_THAN":
            cutoff = less[0].inputs[1].default_value
            feeding = _linked(less[0].inputs[0])
            while (
                feeding
                and feeding[0].bl_idname == "ShaderNodeMath"
                and feeding[0].operation == "MULTIPLY"
                and not feeding[0].inputs[1].is_linked
            ):
                scale *= feeding[0].inputs[1].default_value
                feeding = _linked(feeding[0].inputs[0])
            if feeding and feeding[0] == image_node and feeding[1].identifier == "Alpha":
                return cutoff / scale if scale > 0 else math.inf
    if node == image_node and output.identifier == "Alpha":
        # Blended transparency cannot be sorted across thousands of agents: drawn clipped.
        found.notes.append(f"its blended alpha is drawn clipped at {DEFAULT_CLIP:g}")
        return DEFAULT_CLIP
    found.notes.append(f"node '{node.name}' ({node.bl_label}) feeds Alpha, drawn opaque")
    return None


def resolve(material) -> tuple[Slot, list[str]]:
    """How one material (or None: an empty slot) draws, and what of it could not be followed."""
    if material is None:
        return Slot(DEFAULT_MATERIAL), []
    display = dict(roughness=float(material.roughness), metallic=float(material.metallic))
    tree = compat.material_nodes(material)
    if tree is None:
        colour = tuple(float(c) for c in material.diffuse_color[:3])
        return Slot(Material(material.name, colour, **display)), []
    found = _Follow()
    surface = _surface(tree)
    if surface is None:
        found.notes.append("no shader reaches its output, drawn in its viewport display colour")
        colour = tuple(float(c) for c in material.diffuse_color[:3])
        return Slot(Material(material.name, colour, **display)), found.notes
    if surface.bl_idname not in SURFACES:
        found.notes.append(f"its surface is '{surface.name}' ({surface.bl_label}), drawn grey")
        return Slot(Material(material.name, **display)), found.notes
    where = f"'{SURFACES[surface.bl_idname]}'"
    _follow_colour(surface.inputs[SURFACES[surface.bl_idname]], found, where)
    image_node = found.image_node
    uv_map, mapping, clip = "", None, None
    closest = extend = False
    image = None
    if image_node is not None:
        image = image_node.image
        if image is None:
            found.notes.append(f"image node '{image_node.name}' has no image")
            image_node = None
        else:
            uv_map, mapping = _uv_source(image_node, found)
            if image_node.projection != "FLAT":
                found.notes.append(f"image '{image.name}' uses {image_node.projection} projection")
            closest = image_node.interpolation == "Closest"
            extend = image_node.extension in ("EXTEND", "CLIP")
            clip = _alpha_clip(surface, image_node, found)
            if clip is None and getattr(material, "blend_method", "") == "CLIP":  # legacy
                clip = float(material.alpha_threshold)
    colour = tuple(float(c) for c in found.colour)
    return (
        Slot(
            Material(
                material.name,
                colour,
                image=-1,  # numbered once the character's images are known (Collector)
                alpha_clip=clip,
                closest=closest,
                extend=extend,
                **display,
            ),
            image,
            uv_map,
            mapping,
        ),
        found.notes,
    )


# --- images -----------------------------------------------------------------------------------


def _srgb_encode(linear: np.ndarray) -> np.ndarray:
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def _srgb_decode(encoded: np.ndarray) -> np.ndarray:
    return np.where(encoded <= 0.04045, encoded / 12.92, np.power((encoded + 0.055) / 1.055, 2.4))


def _linear_space(image) -> bool | None:
    """Whether the image's pixels are linear values (True), sRGB-encoded (False), or neither
    (None): Blender gives float images in scene-linear, byte images as stored."""
    if image.is_float:
        return True
    settings = image.colorspace_settings
    name = settings.name
    if settings.is_data or name in ("Non-Color", "Raw") or name.startswith("Linear"):
        return True
    if "sRGB" in name:
        return False
    return None


def read_image(image, notes: list[str]) -> Image | None:
    """An image's pixels as core.character.Image (sRGB8, straight alpha), or None (noted)."""
    if image.source not in ("FILE", "GENERATED"):
        notes.append(f"image '{image.name}' is a {image.source.lower()}, its first picture drawn")
    width, height = image.size
    channels = image.channels
    if width * height == 0 or channels == 0:
        notes.append(f"image '{image.name}' has no pixels (is its file missing?)")
        return None
    flat = np.empty(width * height * channels, dtype=np.float32)
    image.pixels.foreach_get(flat)
    values = flat.reshape(height, width, channels).astype(np.float64)
    rgba = np.ones((height, width, 4))
    if channels < 3:
        rgba[..., :3] = values[..., :1]
    else:
        rgba[..., :3] = values[..., :3]
    if channels in (2, 4):
        rgba[..., 3] = values[..., -1]
    linear = _linear_space(image)
    if linear is None:
        notes.append(
            f"image '{image.name}' is in colour space '{image.colorspace_settings.name}', "
            "drawn as sRGB"
        )
    if image.alpha_mode == "PREMUL":  # straight alpha is what shaders and clipping expect
        colour = rgba[..., :3] if linear else _srgb_decode(rgba[..., :3])
        alpha = rgba[..., 3:]
        colour = np.where(alpha > 0, colour / np.where(alpha > 0, alpha, 1.0), colour)
        rgba[..., :3] = colour if linear else _srgb_encode(colour)
    elif image.alpha_mode == "NONE":
        rgba[..., 3] = 1.0
    if linear:
        rgba[..., :3] = _srgb_encode(rgba[..., :3])
    pixels = np.floor(np.clip(rgba, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return Image(image.name, pixels)


# --- a character's materials, part by part ----------------------------------------------------


@dataclass
class Corners:
    """What a mesh's triangles carry besides positions, read while the mesh exists."""

    loops: np.ndarray  # (T, 3) corner (loop) indices of Mesh.loop_triangles
    material_index: np.ndarray  # (T,) slot index of each triangle
    uv: dict  # UV map name -> (loops, 2) float32
    active_uv: str  # the active render UV map, "" without any


def read_corners(mesh) -> Corners:
    """Corners of `mesh` (call after mesh.calc_loop_triangles())."""
    count = len(mesh.loop_triangles)
    loops = np.empty(count * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("loops", loops)
    index = np.empty(count, dtype=np.int32)
    mesh.loop_triangles.foreach_get("material_index", index)
    uv, active = {}, ""
    for layer in mesh.uv_layers:
        data = np.empty(len(mesh.loops) * 2, dtype=np.float32)
        layer.uv.foreach_get("vector", data)
        uv[layer.name] = data.reshape(-1, 2)
        if layer.active_render:
            active = layer.name
    return Corners(loops.reshape(-1, 3), index, uv, active)


class Collector:
    """Gathers the materials and images of every part (each read once), numbers them for the
    character, and keeps what could not be followed for one warning."""

    def __init__(self):
        self.materials: list[Material] = []
        self.images: list[Image] = []
        self._material_index: dict = {}  # material pointer (0: none) -> (index, Slot)
        self._image_index: dict = {}  # image pointer -> index, or -1 when unreadable
        self._notes: dict[str, list[str]] = {}  # material or mesh name -> notes

    def _note(self, owner: str, note: str):
        notes = self._notes.setdefault(owner, [])
        if note not in notes:
            notes.append(note)

    def _image(self, image, owner: str) -> int:
        key = image.as_pointer()
        if key not in self._image_index:
            notes: list[str] = []
            read = read_image(image, notes)
            for note in notes:
                self._note(owner, note)
            self._image_index[key] = -1 if read is None else len(self.images)
            if read is not None:
                self.images.append(read)
        return self._image_index[key]

    def _slot(self, material) -> tuple[int, Slot]:
        key = 0 if material is None else material.as_pointer()
        if key not in self._material_index:
            slot, notes = resolve(material)
            for note in notes:
                self._note(slot.material.name, note)
            if slot.image is not None:
                index = self._image(slot.image, slot.material.name)
                if index < 0:
                    slot.image = None
                else:
                    slot.material = replace(slot.material, image=index)
            self._material_index[key] = (len(self.materials), slot)
            self.materials.append(slot.material)
        return self._material_index[key]

    def part(self, ob, corners: Corners) -> tuple[np.ndarray, np.ndarray]:
        """(T,) character material index and (T, 3, 2) UV of each triangle corner of one part
        (in Mesh.loop_triangles' order and corner order)."""
        materials = [s.material for s in ob.material_slots] or [None]
        slots = [self._slot(m) for m in materials]
        # Blender draws a face whose index is past the last slot with the last slot.
        index = np.clip(corners.material_index, 0, len(slots) - 1)
        lookup = np.array([i for i, _ in slots], dtype=np.uint16)
        uv = np.zeros(corners.loops.shape + (2,), dtype=np.float32)
        for local, (_, slot) in enumerate(slots):
            if slot.image is None:
                continue
            name = slot.uv_map or corners.active_uv
            layer = corners.uv.get(name)
            if layer is None:
                missing = f"UV map '{name}'" if name else "a UV map"
                self._note(ob.name, f"has no {missing} for the image of '{slot.material.name}'")
                continue
            faces = index == local
            coordinates = layer[corners.loops[faces]].astype(np.float64)
            if slot.mapping is not None:
                coordinates = coordinates @ slot.mapping[:2, :2].T + slot.mapping[:2, 2]
            uv[faces] = coordinates
        return lookup[index], uv

    def warning(self) -> str | None:
        """One line naming everything that could not be followed, or None."""
        if not self._notes:
            return None
        parts = [f"'{owner}': {'; '.join(notes)}" for owner, notes in self._notes.items()]
        return "materials drawn as far as they could be read: " + " | ".join(parts)
