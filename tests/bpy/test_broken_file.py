"""The file of broken characters (fixtures_broken_file.py; docs/characters.md): each broken one
gives one line naming the object and its problem, the good one beside them extracts and draws,
nothing in the file changes, and no NaN or infinity reaches a GPU buffer."""

import bpy
import fixtures_broken_file as broken
import numpy as np
import pytest

import crowd_cache_addon
from crowd_cache_addon.__main__ import main
from crowd_cache_addon.blender import extract, snapshot
from crowd_cache_addon.core.crowd import scatter
from crowd_cache_addon.core.errors import CharacterError, CrowdCacheError
from crowd_cache_addon.core.skinning import skin_keyframe
from crowd_cache_addon.render.cache_layout import decode_entries
from crowd_cache_addon.render.camera import frame_crowd
from crowd_cache_addon.ui import crowds

FATAL = {  # armature: words of its one-line error
    "NoModifier": ["armature 'NoModifier'", "deforms no mesh"],
    "ZeroBones": ["armature 'ZeroBones'", "has no bones"],
    "OneKey": ["action 'OneKey_action'", "only one keyframe", "frame -5"],
    "EmptySlot": ["action 'EmptySlot_action'", "has no keyframes"],
    "NoFaces": ["armature 'NoFaces'", "mesh 'NoFaces_body'", "has no faces"],
    "ZeroScale": ["armature 'ZeroScale'", "world scale (1, 1, 0)", "zero on an axis"],
}
WARNED = {  # extracted, with a warning holding these words
    "Unweighted": ["mesh 'Unweighted_body'", "24 of 24 vertices have no bone weight"],
    "NineInfluences": ["mesh 'NineInfluences_body'", "more than 4 bone influences"],
    "ZeroWeights": ["mesh 'ZeroWeights_body'", "24 of 24 vertices have no bone weight"],
    "NaNWeights": ["mesh 'NaNWeights_body'", "4 vertices have NaN"],
    "OtherGroups": ["mesh 'OtherGroups_body'", "(Left, Right)", "names a deforming bone"],
    "ScaledParent": ["armature 'ScaledParent'", "non-uniform", "(1, 3, 0.5)"],
}
WORKS = ["Good", "LongNegative", "NLAMuted", "ManyVertices"]  # odd but valid: no message


@pytest.fixture(scope="module")
def path(tmp_path_factory):
    assert set(FATAL) | set(WARNED) | set(WORKS) == set(broken.BROKEN) | {broken.GOOD}
    return broken.build(tmp_path_factory.mktemp("broken") / "broken.blend")


def _open(path):
    bpy.ops.wm.open_mainfile(filepath=path)
    return bpy.context.scene


def _finite(character, library) -> bool:
    arrays = [character.positions, character.normals, character.bone_weights, *library.matrices]
    return all(np.isfinite(a).all() for a in arrays)


def test_each_character_extracts_or_names_its_problem(path):
    _open(path)
    for name in [*FATAL, *WARNED, *WORKS]:
        before = snapshot.take()
        if name in FATAL:
            with pytest.raises(CharacterError) as error:
                extract.extract(bpy.data.objects[name])
            message = str(error.value)
            assert "\n" not in message and all(w in message for w in FATAL[name]), message
        else:
            character, library = extract.extract(bpy.data.objects[name])
            assert _finite(character, library), name
            warned = [w for w in character.warnings if all(x in w for x in WARNED.get(name, []))]
            expected = bool(warned) if name in WARNED else character.warnings == []
            assert expected, (name, character.warnings)
            if name == "ManyVertices":
                assert character.vertex_count == 16400
            if name == "NLAMuted":
                assert [a.name for a in library.actions] == ["NLAMuted_right", "NLAMuted_left"]
        assert snapshot.take() == before, f"extracting '{name}' changed the file"
    rig = extract.Rig(bpy.data.objects["LongNegative"])
    (action_sampling,) = rig.samplings(8.0)
    assert (action_sampling.frames[0], action_sampling.frames[-1]) == (-120, 129)


def test_the_command_line_gives_one_line_for_each_broken_one(path, capsys):
    for name, words in FATAL.items():
        status = main(["verify", path, "--armature", name])
        err = capsys.readouterr().err.strip().splitlines()
        assert status == 2 and len(err) == 1 and all(w in err[0] for w in words), (name, err)


@pytest.fixture
def addon():
    crowd_cache_addon.register()
    yield
    crowd_cache_addon.unregister()


def _recording(monkeypatch, backend) -> list:
    """Every float array the backend is handed from now on (the real backend still runs)."""
    seen = []

    def watch(method):
        def call(*args, **kwargs):
            for value in [*args, *kwargs.values()]:
                for array in value.values() if isinstance(value, dict) else [value]:
                    if isinstance(array, np.ndarray) and array.dtype.kind == "f":
                        seen.append(array.copy())
            return method(*args, **kwargs)

        return call

    for name in ("texture", "update_texture", "mesh"):
        monkeypatch.setattr(backend, name, watch(getattr(backend, name)))
    return seen


def test_the_addon_draws_the_good_crowds_beside_the_broken_ones(path, addon, monkeypatch):
    import gpu

    from crowd_cache_addon.render import viewport
    from crowd_cache_addon.ui import draw_handler, registration, state

    scene = _open(path)
    for name in [*FATAL, *WARNED, *WORKS]:
        crowd_settings = crowds.add_crowd(scene, bpy.data.objects[name], name)
        crowd_settings.agent_count, crowd_settings.cache_size = 6, 4
    for crowd_settings in scene.crowd_cache.crowds:
        try:
            crowds.rebuild_crowd(scene, crowd_settings)
        except CrowdCacheError:
            assert crowd_settings.name in FATAL, crowd_settings.name
    seen = _recording(monkeypatch, viewport.blender_backend())
    good = state.runtime(scene, scene.crowd_cache.crowds["Good"])
    camera = frame_crowd(
        scatter(good.library.table, 6, seed=0).transforms, good.character.bounds(), 1.0, "above"
    )
    offscreen = gpu.types.GPUOffScreen(32, 32)
    try:
        with offscreen.bind():
            gpu.state.active_framebuffer_get().clear(color=(0.0, 0.0, 0.0, 1.0), depth=1.0)
            drawn = draw_handler.draw_crowds(bpy.context, camera)
    finally:
        offscreen.free()
    errors = {c.name: state.runtime(scene, c).error for c in scene.crowd_cache.crowds}
    assert drawn == len(WARNED) + len(WORKS), errors
    for name, words in FATAL.items():
        message = errors[name]  # the crowd is named after its character
        assert "\n" not in message and name in message, errors
        assert all(w in message for w in words[1:]), errors
    assert registration._debug_state()["callback_errors"] == 0
    assert len(seen) >= 3 * drawn  # each drawn crowd: animation texture, mesh, per-frame lists
    assert all(np.isfinite(a).all() for a in seen)


@pytest.mark.parametrize("cache_format", ["compact", "full"])
@pytest.mark.parametrize("limit", [None, 256])
def test_a_slot_over_several_texture_rows_bakes_exactly(path, monkeypatch, limit, cache_format):
    """16,400 vertices: one cache slot spans two rows of a 16384-wide texture, 65 at 256; every
    entry lands where it belongs (compact ones within their quantisation)."""
    import gpu

    from crowd_cache_addon.render.blender_backend import BlenderBackend
    from crowd_cache_addon.render.renderer import CrowdRenderer, reference_plan

    _open(path)
    character, library = extract.extract(bpy.data.objects["ManyVertices"])
    if limit is not None:
        monkeypatch.setattr(gpu.capabilities, "max_texture_size_get", lambda: limit)
    table = library.table
    keys = np.arange(3, dtype=np.int32)  # three slots fit 256 x 256 texels
    renderer = CrowdRenderer(
        BlenderBackend(), character, library, len(keys), cache_format=cache_format
    )
    rows_per_slot = character.vertex_count / renderer.cache_layout.width
    assert rows_per_slot > 1 and (limit is None or rows_per_slot > 64)
    crowd = scatter(table, 1, seed=0)
    plan = reference_plan(library, crowd.states_at(table, 0.0), "skin")
    plan.bake_keys, plan.bake_slots = keys, np.array([2, 0, 1], dtype=np.int32)
    renderer.render(plan, crowd, frame_crowd(crowd.transforms, character.bounds(), 1.0), (8, 8))
    texels, bounds = renderer.cache_texels(), renderer.slot_bounds.copy()
    renderer.free()
    tolerance = 1e-4 if cache_format == "compact" else 1e-5
    for key, slot in zip(plan.bake_keys, plan.bake_slots):
        entries = renderer.in_character_order(renderer.cache_layout.slot_entries(texels, slot))
        positions, _ = decode_entries(entries, bounds[slot])
        expected, _ = skin_keyframe(
            character, library, table.key_action[key], table.key_keyframe[key]
        )
        error = np.linalg.norm(positions - expected, axis=1).max()
        assert error <= tolerance * character.diagonal, (key, slot)
