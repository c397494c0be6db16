"""Materials at extraction (blender/materials.py): colours, images, UVs and draw vertices."""

import bpy
import fixtures_materials as fm
import numpy as np
import pytest
from conftest import asset

from crowd_cache_addon import api
from crowd_cache_addon.blender import extract


def _extract():
    arm = next(ob for ob in bpy.context.scene.objects if ob.type == "ARMATURE")
    return extract.extract(arm)[0]


def _mesh_uv(body, name) -> np.ndarray:
    """(T, 3, 2) UVs of the body's loop triangles from its UV map `name`."""
    mesh = body.data
    mesh.calc_loop_triangles()
    loops = np.array([t.loops[:] for t in mesh.loop_triangles])
    uv = np.array([d.vector[:] for d in mesh.uv_layers[name].uv], dtype=np.float32)
    return uv[loops]


def test_the_gltf_importers_chain_is_followed():
    _, body = fm.textured()
    character = _extract()
    skin, cloth = character.materials
    assert (skin.name, cloth.name) == ("Skin", "Cloth")
    assert skin.colour == pytest.approx((0.5, 1.0, 1.0))  # the factor; the vertex colour is out
    assert skin.image == 0 and cloth.image == -1
    assert skin.alpha_clip == pytest.approx(0.6)  # alpha * 0.5 < 0.3
    assert (skin.roughness, skin.metallic) == pytest.approx((0.25, 0.5))
    assert cloth.colour == pytest.approx((0.1, 0.4, 0.2)) and cloth.alpha_clip is None
    (picture,) = character.images
    assert picture.name == "Pattern" and np.array_equal(picture.pixels, fm.PIXELS)
    # One warning, naming what was left out.
    (warning,) = [w for w in character.warnings if "materials" in w]
    assert "'Skin'" in warning and "vertex colours" in warning
    draw = character.draw_vertices
    faces = draw.material[draw.triangles[:, 0]]
    lower = faces == 0
    assert np.array_equal(draw.uv[draw.triangles][lower], _mesh_uv(body, "Second")[lower])
    assert (draw.uv[draw.triangles][~lower] == 0).all()  # no image: no UV, no seam
    assert draw.count == 26  # the material border splits the middle row's two vertices
    assert np.array_equal(draw.source[draw.triangles], character.triangles)


@pytest.mark.parametrize("uv_map, count", [("Second", 26), ("First", 24)])
def test_only_a_seam_of_the_uv_map_the_image_reads_splits(uv_map, count):
    _, body = fm.one_material(uv_map)
    character = _extract()
    draw = character.draw_vertices
    assert draw.count == count and character.vertex_count == 24
    assert np.array_equal(draw.uv[draw.triangles], _mesh_uv(body, uv_map))


def test_what_cannot_be_followed_is_named_once():
    fm.unfollowable()
    character = _extract()
    (warning,) = [w for w in character.warnings if "materials" in w]
    assert "Noise Texture" in warning and "'Skin'" in warning
    assert character.materials[0].image == -1 and character.images == []


def test_a_mapping_node_and_the_image_settings():
    _, body = fm.one_material("First")
    tree = body.data.materials[0].node_tree
    texture = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeTexImage")
    texture.interpolation, texture.extension = "Closest", "EXTEND"
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Location"].default_value = (0.25, -0.5, 0.0)
    mapping.inputs["Scale"].default_value = (2.0, 3.0, 1.0)
    uv = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeUVMap")
    tree.links.new(uv.outputs["UV"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
    character = _extract()
    material = character.materials[0]
    assert material.closest and material.extend
    draw = character.draw_vertices
    expected = _mesh_uv(body, "First") * np.array([2.0, 3.0]) + np.array([0.25, -0.5])
    assert np.allclose(draw.uv[draw.triangles], expected, atol=1e-6)


def test_float_images_are_encoded_to_srgb():
    _, body = fm.one_material()
    linear = np.zeros((1, 2, 4), dtype=np.uint8)
    linear[0, 0] = (255, 0, 0, 255)
    linear[0, 1] = (46, 46, 46, 255)  # about 0.18 linear: sRGB 118
    texture = next(
        n for n in body.data.materials[0].node_tree.nodes if n.bl_idname == "ShaderNodeTexImage"
    )
    texture.image = fm.image("Linear", linear, float_buffer=True)
    pixels = _extract().images[0].pixels
    assert tuple(pixels[0, 0]) == (255, 0, 0, 255)
    assert abs(int(pixels[0, 1, 0]) - 118) <= 1


def test_the_shared_characters():
    cesium, _ = api.load_character(str(asset("CesiumMan")))
    (material,) = cesium.materials
    assert material.image == 0 and cesium.images[0].size == (1024, 1024)
    assert cesium.draw_vertices.count == cesium.vertex_count  # glTF vertices carry one UV each
    robot, _ = api.load_character(str(asset("RobotExpressive")))
    assert [m.name for m in robot.materials] == ["Main", "Grey", "Black"]
    assert robot.images == [] and not [w for w in robot.warnings if "materials" in w]
    assert robot.materials[2].colour == pytest.approx(
        tuple(bpy.data.materials["Black"].diffuse_color[:3]), abs=1e-6
    )
