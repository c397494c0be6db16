"""The crowd renderer on Blender's gpu module (headless): baked cache entries equal the CPU
reference skinning and, compact ones within their quantisation, Blender's own deformed mesh at
every keyframe; cache and skin modes draw the same picture, and so does the moderngl backend.

The moderngl picture is drawn by this same file run as a script in a subprocess: a standalone
moderngl context and Blender's gpu module must never share a process.
"""

import pathlib
import subprocess
import sys
import tempfile

import numpy as np

if __name__ != "__main__":
    import pytest
    from conftest import asset

ROOT = pathlib.Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from crowd_cache_addon import api  # noqa: E402
from crowd_cache_addon.core.animation import DEFAULT_RATE  # noqa: E402
from crowd_cache_addon.core.crowd import scatter  # noqa: E402
from crowd_cache_addon.core.planner import Planner  # noqa: E402
from crowd_cache_addon.core.skinning import skin_keyframe  # noqa: E402
from crowd_cache_addon.core.variation import Palette  # noqa: E402
from crowd_cache_addon.render import make_backend  # noqa: E402
from crowd_cache_addon.render.cache_layout import FORMATS, decode_entries  # noqa: E402
from crowd_cache_addon.render.camera import frame_crowd  # noqa: E402
from crowd_cache_addon.render.renderer import CrowdRenderer, reference_plan  # noqa: E402

ASSETS = ROOT.parent / "shared" / "assets"
SIZE = (192, 160)
PIXEL_TOLERANCE = 2  # of 255: rasterisation ties
MOST_DIFFERING = 0.001  # share of pixels allowed beyond it


def crowd_pictures(backend) -> dict:
    """The demo crowd at a frame where some agents blend and some are skinned, drawn in cache and
    skin mode; also returns how many agents blended."""
    character, library = api.load_character("demo")
    crowd = scatter(library.table, 96, seed=3, spacing=0.6 * character.diagonal)
    planner = Planner(library.table, 20)
    renderer = CrowdRenderer(backend, character, library, 20)
    camera = frame_crowd(crowd.transforms, character.bounds(), SIZE[0] / SIZE[1], "above")
    for seconds in (0.0, 0.3):  # warm the cache, then draw the second frame
        states = crowd.states_at(library.table, seconds)
        plan = planner.plan(states)
        cache, _ = renderer.render(plan, crowd, camera, SIZE, mode="cache")
    skin_plan = reference_plan(library, states, "skin")
    skin, _ = renderer.render(skin_plan, crowd, camera, SIZE, mode="skin")
    renderer.free()
    return {
        "cache": cache,
        "skin": skin,
        "blended": plan.stats.blended,
        "skinned": plan.stats.skinned,
        **textured_pictures(backend),
    }


def textured_pictures(backend) -> dict:
    """A crowd of CesiumMan (its image) with a hue and value palette, in the material colour
    mode, drawn in cache and skin mode, seen close enough that the texture shows."""
    if not (ASSETS / "CesiumMan").is_dir():
        return {}
    character, library = api.load_character(str(ASSETS / "CesiumMan" / "CesiumMan.glb"))
    crowd = scatter(library.table, 12, seed=5, spacing=0.8 * character.diagonal)
    planner = Planner(library.table, 12)
    renderer = CrowdRenderer(backend, character, library, 12)
    renderer.set_variation([Palette(hue=0.3, value=0.2)], seed=4)
    camera = frame_crowd(crowd.transforms, character.bounds(), SIZE[0] / SIZE[1], "eye")
    for seconds in (0.0, 0.4):
        states = crowd.states_at(library.table, seconds)
        plan = planner.plan(states)
        cache, _ = renderer.render(plan, crowd, camera, SIZE, mode="cache")
    skin, _ = renderer.render(reference_plan(library, states, "skin"), crowd, camera, SIZE, "skin")
    renderer.free()
    return {"textured_cache": cache, "textured_skin": skin, "textured_blended": plan.stats.blended}


def differing_share(a: np.ndarray, b: np.ndarray) -> float:
    difference = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2)
    return float((difference > PIXEL_TOLERANCE).mean())


def coverage(picture: np.ndarray) -> float:
    """Share of pixels that are not the background (the top-left pixel's colour)."""
    difference = np.abs(picture.astype(np.int16) - picture[0, 0].astype(np.int16)).max(axis=2)
    return float((difference > 8).mean())


# -- tests -----------------------------------------------------------------------------------------

if __name__ != "__main__":

    @pytest.fixture(scope="module")
    def backend():
        backend = make_backend("blender")
        yield backend
        backend.close()

    @pytest.fixture(scope="module")
    def blender_pictures(backend):
        return crowd_pictures(backend)

    CHARACTERS = ["demo", "RiggedSimple", "RiggedFigure", "CesiumMan", "RobotExpressive"]
    BINDINGS = ["preserve_volume", "preserve_volume_unweighted", "root_motion"]  # Preserve Volume

    def _source(name, folder):
        if name in BINDINGS:  # built by fixtures_binding.py in a file of its own
            import fixtures_binding

            fixtures_binding.CASES[name][0]()
            return fixtures_binding.save(folder / f"{name}.blend")
        return "demo" if name == "demo" else str(asset(name))

    def _load(name, folder):
        return api.load_character(_source(name, folder))

    def bake_every_key(backend, character, library, cache_format):
        """(decoded positions, decoded normals) per key of a cache holding every key, baked in
        one frame into shuffled slots."""
        table = library.table
        keys = np.arange(table.key_count, dtype=np.int32)
        renderer = CrowdRenderer(
            backend, character, library, table.key_count, cache_format=cache_format
        )
        crowd = scatter(table, 1, seed=0)
        plan = reference_plan(library, crowd.states_at(table, 0.0), "skin")
        plan.bake_keys, plan.bake_slots = keys, keys[::-1].copy()  # every key, slots shuffled
        renderer.render(plan, crowd, frame_crowd(crowd.transforms, character.bounds(), 1.0), (8, 8))
        texels = renderer.cache_texels()
        layout, bounds = renderer.cache_layout, renderer.slot_bounds.copy()
        renderer.free()
        return [  # a loop over keys, not vertices
            decode_entries(
                renderer.in_character_order(layout.slot_entries(texels, slot)), bounds[slot]
            )
            for slot in plan.bake_slots
        ]

    def angle_degrees(a, b):
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        cross = np.linalg.norm(np.cross(a, b), axis=1)
        return np.degrees(np.arctan2(cross, (a * b).sum(axis=1)))

    @pytest.mark.parametrize("cache_format", sorted(FORMATS))
    @pytest.mark.parametrize("name", CHARACTERS + BINDINGS)
    def test_baked_cache_entries_equal_reference_skinning(backend, name, cache_format, tmp_path):
        character, library = _load(name, tmp_path)
        table = library.table
        worst_position, worst_normal = 0.0, 0.0
        for key, (positions, normals) in enumerate(
            bake_every_key(backend, character, library, cache_format)
        ):
            expected_positions, expected_normals = skin_keyframe(
                character, library, table.key_action[key], table.key_keyframe[key]
            )
            error = np.linalg.norm(positions - expected_positions, axis=1).max()
            worst_position = max(worst_position, float(error))
            worst_normal = max(worst_normal, float(angle_degrees(normals, expected_normals).max()))
        relative = worst_position / character.diagonal
        if FORMATS[cache_format].compact:  # 14-bit positions, 9-bit hemi-octahedral normals
            assert relative <= 1e-4 and worst_normal <= 0.5, (name, relative, worst_normal)
        else:  # float32 positions, 16-bit octahedral normals
            assert relative <= 1e-5 and worst_normal <= 0.01, (name, relative, worst_normal)

    def blender_own_meshes(source):
        """Character, library and Blender's own deformed vertices at every keyframe of every
        action, all from one sampling of `source` as verify samples it: the matrices as sampled,
        no root motion taken out and no loop closed, so that the library poses what Blender
        shows."""
        from crowd_cache_addon.blender import extract, snapshot, sources
        from crowd_cache_addon.core.animation import Action, ActionTable
        from crowd_cache_addon.core.character import AnimationLibrary

        scene = sources.open_source(source)
        with snapshot.preserved():
            rig = extract.Rig(extract.find_armature(scene))
            character = rig.character()
            samplings = rig.samplings(DEFAULT_RATE, sources.default_actions(source))
            extract.pin_shape_keys(rig.parts)  # what the crowd leaves out, Blender leaves out
            extract.leave_out_after(rig.parts)
            meshes, matrices, blocks = [], [], []
            for action_sampling in samplings:
                m, d = rig.sample(
                    action_sampling,
                    lambda _k, dg: meshes.append(extract.deformed_positions(rig.parts, dg)),
                )
                matrices.append(m.astype(np.float32))
                blocks.append(None if d is None else d.astype(np.float32))
        actions = [Action(a.action.name, len(a.frames), a.rate, False) for a in samplings]
        library = AnimationLibrary(
            ActionTable(actions),
            list(rig.palette),
            matrices,
            blocks if rig.dual_quaternions else None,
        )
        return character, library, meshes

    @pytest.mark.parametrize("name", CHARACTERS + BINDINGS[:1])
    def test_compact_cache_entries_match_blenders_own_mesh_at_every_keyframe(
        backend, name, tmp_path
    ):
        character, library, meshes = blender_own_meshes(_source(name, tmp_path))
        baked = bake_every_key(backend, character, library, "compact")
        assert len(baked) == len(meshes) == library.table.key_count
        worst = max(  # a loop over keys, not vertices
            float(np.linalg.norm(positions - blender, axis=1).max())
            for (positions, _normals), blender in zip(baked, meshes)
        )
        assert worst <= 1e-4 * character.diagonal, (name, worst / character.diagonal)

    def test_cache_and_skin_modes_draw_the_same_picture(blender_pictures):
        pictures = blender_pictures
        assert pictures["blended"] > 0 and pictures["skinned"] > 0, "the frame must use both paths"
        assert coverage(pictures["skin"]) > 0.02, "the crowd should fill part of the picture"
        assert differing_share(pictures["cache"], pictures["skin"]) <= MOST_DIFFERING

    def test_a_textured_varied_crowd_draws_the_same_in_cache_and_skin_mode(blender_pictures):
        pictures = blender_pictures
        if "textured_cache" not in pictures:
            pytest.skip(f"no CesiumMan in {ASSETS}")
        assert pictures["textured_blended"] > 0
        assert coverage(pictures["textured_skin"]) > 0.02
        share = differing_share(pictures["textured_cache"], pictures["textured_skin"])
        assert share <= MOST_DIFFERING

    def test_after_everything_was_freed_the_backend_waits_and_draws_the_same(
        backend, blender_pictures
    ):
        # The renderer that drew the pictures freed every target, the last one drawn included:
        # waiting for the GPU must not touch that one, and the backend must draw as before.
        backend.finish()
        again = crowd_pictures(backend)
        for mode in ("cache", "skin", "textured_cache"):
            if mode in again:
                assert np.array_equal(again[mode], blender_pictures[mode]), mode

    def test_blender_and_moderngl_backends_draw_the_same_picture(blender_pictures):
        with tempfile.TemporaryDirectory(prefix="crowd-cache-moderngl-") as folder:
            out = pathlib.Path(folder) / "pictures.npz"
            done = subprocess.run(
                [sys.executable, __file__, "moderngl", str(out)],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=120,
            )
            assert done.returncode == 0, done.stderr[-3000:]
            moderngl = dict(np.load(out))
        assert int(moderngl["blended"]) == blender_pictures["blended"]
        assert set(moderngl) == set(blender_pictures)
        for mode in ("cache", "skin", "textured_cache", "textured_skin"):
            if mode in moderngl:
                assert coverage(moderngl[mode]) > 0.02
                share = differing_share(moderngl[mode], blender_pictures[mode])
                assert share <= MOST_DIFFERING, mode

    @pytest.mark.parametrize(
        "reported, expected", [(256, 256), (1024, 1024), (0, 16384), (-2147483648, 16384)]
    )
    def test_gpu_limits_as_reported_or_the_safe_default(monkeypatch, reported, expected):
        import bpy  # noqa: F401  (makes the gpu module importable)
        import gpu

        from crowd_cache_addon.core.errors import LimitError

        monkeypatch.setattr(gpu.capabilities, "max_texture_size_get", lambda: reported)
        monkeypatch.setattr(gpu.capabilities, "max_texture_layers_get", lambda: min(reported, 0))
        limited = make_backend("blender")
        assert (limited.max_texture_size, limited.max_texture_layers) == (expected, 2048)
        if reported in (256, 1024):  # refused before any GPU work: rows 1024 wide do not fit
            character, library = api.load_character("demo")  # 256; 500 demo meshes, 1024 rows
            with pytest.raises(LimitError, match=rf"\b{reported}\b"):
                CrowdRenderer(limited, character, library, 500)


if __name__ == "__main__":  # the other backend's pictures, in a process of their own
    backend_name, out_path = sys.argv[1], sys.argv[2]
    backend = make_backend(backend_name)
    np.savez(out_path, **crowd_pictures(backend))
    backend.close()
