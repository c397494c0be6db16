"""Characters with materials, built with bpy: fixtures_broken's strip with UVs, slots and images.

`textured()` gives the strip two UV maps (the second with a seam across its middle row), two
material slots (the lower half, the upper half) and a node tree per material as Blender's glTF
importer builds one; the other builders change one thing each.
"""

import bpy
import numpy as np
from fixtures_broken import empty_file, rig

from crowd_cache_addon.blender.materials import socket

# A 4 x 2 image: its pixels as sRGB bytes, row 0 at the bottom (v = 0).
PIXELS = np.array(
    [
        [[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 40], [255, 255, 255, 255]],
        [[10, 20, 30, 255], [200, 100, 50, 100], [0, 0, 0, 0], [128, 128, 128, 255]],
    ],
    dtype=np.uint8,
)


def image(name="Pattern", pixels=PIXELS, float_buffer=False):
    height, width = pixels.shape[:2]
    made = bpy.data.images.new(name, width, height, alpha=True, float_buffer=float_buffer)
    if float_buffer:
        made.colorspace_settings.name = "Linear Rec.709"
    made.pixels.foreach_set((pixels.astype(np.float32) / 255.0).ravel())
    made.pack()
    return made


def _uv(mesh, name, seam=False):
    """U across the strip, V up it; with a seam, the upper half's corners on the middle row
    (row 6) read V shifted by 0.5."""
    layer = mesh.uv_layers.new(name=name)
    loops = mesh.loops
    uv = np.zeros((len(loops), 2), dtype=np.float32)
    for polygon in mesh.polygons:
        upper = polygon.index >= 6
        for corner in polygon.loop_indices:
            co = mesh.vertices[loops[corner].vertex_index].co
            uv[corner] = (co.x + 0.2) / 0.4, co.z / 3.0
            if seam and upper and abs(co.z - 6 * 3.0 / 11) < 1e-4:
                uv[corner, 1] += 0.5
    layer.uv.foreach_set("vector", uv.ravel())
    return layer


def gltf_material(name, picture, uv_map="Second", factor=(0.5, 1.0, 1.0), cutoff=0.3):
    """Image -> Mix (Multiply) with a vertex colour -> Mix (Multiply) with a colour factor ->
    Principled Base Color; alpha clipped as 1 - (alpha * 0.5 < cutoff); a UV Map node."""
    material = bpy.data.materials.new(name)
    tree = material.node_tree
    principled = tree.nodes["Principled BSDF"]
    texture = tree.nodes.new("ShaderNodeTexImage")
    texture.image = picture
    uv = tree.nodes.new("ShaderNodeUVMap")
    uv.uv_map = uv_map
    tree.links.new(uv.outputs["UV"], texture.inputs["Vector"])
    vertex = tree.nodes.new("ShaderNodeVertexColor")
    with_vertex = tree.nodes.new("ShaderNodeMix")
    with_vertex.data_type, with_vertex.blend_type = "RGBA", "MULTIPLY"
    socket(with_vertex.inputs, "Factor_Float").default_value = 1.0
    tree.links.new(texture.outputs["Color"], socket(with_vertex.inputs, "A_Color"))
    tree.links.new(vertex.outputs["Color"], socket(with_vertex.inputs, "B_Color"))
    with_factor = tree.nodes.new("ShaderNodeMix")
    with_factor.data_type, with_factor.blend_type = "RGBA", "MULTIPLY"
    socket(with_factor.inputs, "Factor_Float").default_value = 1.0
    socket(with_factor.inputs, "B_Color").default_value = (*factor, 1.0)
    tree.links.new(
        socket(with_vertex.outputs, "Result_Color"), socket(with_factor.inputs, "A_Color")
    )
    tree.links.new(socket(with_factor.outputs, "Result_Color"), principled.inputs["Base Color"])
    alpha_factor = tree.nodes.new("ShaderNodeMath")
    alpha_factor.operation = "MULTIPLY"
    alpha_factor.inputs[1].default_value = 0.5
    tree.links.new(texture.outputs["Alpha"], alpha_factor.inputs[0])
    less = tree.nodes.new("ShaderNodeMath")
    less.operation = "LESS_THAN"
    less.inputs[1].default_value = cutoff
    tree.links.new(alpha_factor.outputs[0], less.inputs[0])
    one_minus = tree.nodes.new("ShaderNodeMath")
    one_minus.operation = "SUBTRACT"
    one_minus.inputs[0].default_value = 1.0
    tree.links.new(less.outputs[0], one_minus.inputs[1])
    tree.links.new(one_minus.outputs[0], principled.inputs["Alpha"])
    material.roughness, material.metallic = 0.25, 0.5
    return material


def plain_material(name, colour=(0.1, 0.4, 0.2)):
    material = bpy.data.materials.new(name)
    material.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*colour, 1)
    return material


def textured():
    """The strip with UV maps 'First' and 'Second' (seamed), material 'Skin' (the glTF chain) on
    its lower six quads and 'Cloth' (a plain colour) on the upper five."""
    empty_file()
    arm, body = rig()
    mesh = body.data
    _uv(mesh, "First")
    _uv(mesh, "Second", seam=True)
    mesh.materials.append(gltf_material("Skin", image()))
    mesh.materials.append(plain_material("Cloth"))
    for polygon in mesh.polygons:
        polygon.material_index = 0 if polygon.index < 6 else 1
    return arm, body


def one_material(uv_map="Second"):
    """textured(), every face 'Skin', its image read through `uv_map`: through 'Second' the seam
    splits the two vertices of the middle row, through 'First' nothing splits."""
    arm, body = textured()
    for polygon in body.data.polygons:
        polygon.material_index = 0
    tree = body.data.materials[0].node_tree
    next(n for n in tree.nodes if n.bl_idname == "ShaderNodeUVMap").uv_map = uv_map
    return arm, body


def unfollowable():
    """'Skin' gets a Noise Texture into its Base Color instead of the chain."""
    arm, body = textured()
    tree = body.data.materials[0].node_tree
    noise = tree.nodes.new("ShaderNodeTexNoise")
    tree.links.new(noise.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Base Color"])
    return arm, body
