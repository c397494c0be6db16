"""The crowd renderer on real OpenGL (llvmpipe through EGL): baked cache entries against the CPU
reference skinning, and the modes' pictures against each other."""

import numpy as np
import pytest
from conftest import asset
from gl_support import backend, synthetic_character  # noqa: F401 (backend is a fixture)

from crowd_cache_addon.core.crowd import scatter
from crowd_cache_addon.core.errors import LimitError, SpecError
from crowd_cache_addon.core.planner import Planner
from crowd_cache_addon.core.skinning import skin_keyframe
from crowd_cache_addon.render import interface, shader_source
from crowd_cache_addon.render.cache_layout import (
    DEFAULT_FORMAT,
    FORMATS,
    cache_layout,
    decode_entries,
    entry_steps,
    key_bounds,
    pack_entries,
)
from crowd_cache_addon.render.camera import frame_crowd
from crowd_cache_addon.render.renderer import CrowdRenderer, reference_plan

SIZE = (128, 96)


def render_mode(renderer, library, states, crowd, camera, size, mode, colour="material"):
    return renderer.render(reference_plan(library, states, mode), crowd, camera, size, mode, colour)


def differing_fraction(a, b, threshold=2):
    return float((np.abs(a.astype(int) - b.astype(int)).max(axis=2) > threshold).mean())


@pytest.fixture(scope="module")
def synthetic():
    return synthetic_character()


def test_every_program_compiles_and_uses_what_it_declares(backend):
    for spec in interface.PROGRAMS.values():
        program = backend.program(spec.name)
        assert backend.program(spec.name) is program  # compiled once per backend
        backend.free(program)  # the backend's own: freeing it must not break the next draw
        bodies = shader_source.library_source(spec.vertex + spec.fragment)
        declared = spec.samplers + spec.uniforms + spec.inputs + spec.outputs + spec.blocks
        for name, _ in declared:
            assert name in bodies, f"{spec.name}: {name} is declared but no shader uses it"


def bake_every_key(backend, character, library, cache_format=DEFAULT_FORMAT):
    """A renderer whose cache holds every key, baked by one frame's plan (prefetch fills the
    empty slots with every key of the actions in use)."""
    table = library.table
    renderer = CrowdRenderer(
        backend, character, library, table.key_count, cache_format=cache_format
    )
    crowd = scatter(table, max(8, len(table)), seed=3)
    crowd.action = (np.arange(len(crowd)) % len(table)).astype(np.int32)  # every action in use
    plan = Planner(table, table.key_count, prefetch=True).plan(crowd.states_at(table, 0.0))
    assert sorted(plan.bake_keys) == list(range(table.key_count))
    renderer.target(*SIZE)
    renderer.draw(plan, crowd, frame_crowd(crowd.transforms, character.bounds(), 4 / 3), "cache")
    return renderer, plan


def angle_degrees(a, b):
    """Angles between unit vectors, accurate near 0 (arccos of a float32 dot product is not)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), (a * b).sum(axis=1)))


def check_cache_against_reference(backend, character, library, cache_format=DEFAULT_FORMAT):
    """Decoded entries against the reference skinning: compact ones within their quantisation
    (positions at most 1e-4 of the character's diagonal off, normals half a degree), full ones
    within float rounding; the GPU's bits equal the numpy twin's but for rounding ties."""
    renderer, plan = bake_every_key(backend, character, library, cache_format)
    table = library.table
    texels = renderer.cache_texels()
    worst_position = worst_normal = 0.0
    for key, slot in zip(plan.bake_keys, plan.bake_slots):  # a loop over keys, not vertices
        entries = renderer.in_character_order(renderer.cache_layout.slot_entries(texels, slot))
        bounds = renderer.slot_bounds[slot]
        positions, normals = decode_entries(entries, bounds)
        ref_p, ref_n = skin_keyframe(
            character, library, table.key_action[key], table.key_keyframe[key]
        )
        error = np.linalg.norm(positions - ref_p, axis=1).max()
        worst_position = max(worst_position, float(error / character.diagonal))
        worst_normal = max(worst_normal, float(angle_degrees(normals, ref_n).max()))
        twin = pack_entries(ref_p, ref_n, bounds, cache_format)
        if FORMATS[cache_format].compact:
            for gpu_part, cpu_part in zip(entry_steps(entries), entry_steps(twin)):
                assert np.abs(gpu_part.astype(int) - cpu_part.astype(int)).max() <= 1
        else:
            gpu_halves = entries[:, 3:4].view(np.int16).astype(int)
            cpu_halves = twin[:, 3:4].view(np.int16).astype(int)
            assert np.abs(gpu_halves - cpu_halves).max() <= 1
    renderer.free()
    if FORMATS[cache_format].compact:
        assert worst_position <= 1e-4 and worst_normal <= 0.5, (worst_position, worst_normal)
    else:
        assert worst_position <= 1e-5 and worst_normal <= 0.01, (worst_position, worst_normal)


@pytest.mark.parametrize("cache_format", sorted(FORMATS))
def test_baked_cache_equals_cpu_reference(backend, synthetic, cache_format):
    check_cache_against_reference(backend, *synthetic, cache_format)


@pytest.mark.parametrize("cache_format", sorted(FORMATS))
@pytest.mark.parametrize(
    "name", ["demo", "RiggedSimple", "RiggedFigure", "CesiumMan", "RobotExpressive"]
)
def test_baked_cache_equals_cpu_reference_on_real_characters(backend, name, cache_format):
    from crowd_cache_addon import api  # bpy only to read the file; no Blender GPU use here

    character, library = api.load_character("demo" if name == "demo" else str(asset(name)))
    check_cache_against_reference(backend, character, library, cache_format)


@pytest.mark.parametrize("layout", ["one row per slot", "wrapped"])
@pytest.mark.parametrize("cache_format", sorted(FORMATS))
def test_cache_skin_and_baked_give_the_same_picture(
    backend, synthetic, cache_format, layout, monkeypatch
):
    """Both blend programs: a slot per texture row, and slots wrapped over rows of a GPU narrower
    than the character (254 vertices against 128 texels)."""
    character, library = synthetic
    table = library.table
    if layout == "wrapped":
        monkeypatch.setattr(backend, "max_texture_size", 128)
    renderer = CrowdRenderer(backend, character, library, 5, cache_format=cache_format)
    assert renderer.cache_layout.one_row_per_slot == (layout == "one row per slot")
    planner = Planner(table, 5)
    crowd = scatter(table, 49, seed=7, spacing=0.8)
    camera = frame_crowd(crowd.transforms, character.bounds(), SIZE[0] / SIZE[1], "eye")
    blended = 0
    for frame in range(4):
        states = crowd.states_at(table, frame / 24)
        plan = planner.plan(states)
        blended += plan.stats.blended
        cached, _ = renderer.render(plan, crowd, camera, SIZE, "cache")
        skinned, _ = render_mode(renderer, library, states, crowd, camera, SIZE, "skin")
        baked, _ = render_mode(renderer, library, states, crowd, camera, SIZE, "baked")
        assert differing_fraction(cached, skinned) <= 0.001
        assert differing_fraction(baked, skinned) <= 0.001
    assert 0 < blended < 4 * len(crowd)  # both draws took part
    # The rest pose is a different picture: the comparison above can fail.
    static, _ = render_mode(renderer, library, states, crowd, camera, SIZE, "static")
    assert differing_fraction(static, skinned) > 0.01
    assert (skinned[..., :3] != skinned[0, 0, :3]).any(axis=2).mean() > 0.05  # agents are in view
    renderer.free()


def test_colour_by_state_tells_blended_from_skinned(backend, synthetic):
    character, library = synthetic
    table = library.table
    crowd = scatter(table, 4, seed=1)
    states = crowd.states_at(table, 0.0)
    renderer = CrowdRenderer(backend, character, library, table.key_count)
    camera = frame_crowd(crowd.transforms, character.bounds(), 1.0)
    baked, _ = render_mode(renderer, library, states, crowd, camera, (64, 64), "baked", "state")
    skinned, _ = render_mode(renderer, library, states, crowd, camera, (64, 64), "skin", "state")
    assert differing_fraction(baked, skinned, 20) > 0.05
    renderer.free()


def test_cache_bytes_and_limits(backend, synthetic):
    character, library = synthetic
    # The paper's 128 x 2,100 case: 6.15 MiB uncompressed in the paper, 2.05 MiB compact here.
    compact, full = (cache_layout(2100, 128, 16384, f) for f in ("compact", "full"))
    assert (compact.bytes_per_slot, full.bytes_per_slot) == (2100 * 8, 2100 * 16)
    assert compact.nbytes / 2**20 == pytest.approx(2.05, abs=0.01)
    assert full.nbytes / 2**20 == pytest.approx(4.10, abs=0.01)
    # One slot more than a 16 x 16 texture can hold is refused, quoting both numbers.
    with pytest.raises(LimitError, match=r"17 texel rows, over the GPU limit of 16"):
        cache_layout(16, 17, 16)
    with pytest.raises(SpecError):
        CrowdRenderer(backend, character, library, -1)
    # A plan made for a bigger cache than the renderer's is refused, not drawn out of bounds.
    crowd = scatter(library.table, 8, seed=0)
    plan = Planner(library.table, 6).plan(crowd.states_at(library.table, 0.0))
    renderer = CrowdRenderer(backend, character, library, 2)
    renderer.target(16, 16)
    with pytest.raises(SpecError, match="outside the renderer's cache of 2 slots"):
        renderer.draw(plan, crowd, frame_crowd(crowd.transforms, character.bounds(), 1.0))
    renderer.free()


def test_free_releases_and_draws_again(backend, synthetic):
    character, library = synthetic
    table = library.table
    crowd = scatter(table, 4, seed=2)
    plan = reference_plan(library, crowd.states_at(table, 0.5), "skin")
    renderer = CrowdRenderer(backend, character, library, 4)
    camera = frame_crowd(crowd.transforms, character.bounds(), 1.0)
    first, _ = renderer.render(plan, crowd, camera, (48, 48), "skin")
    renderer.free()
    assert not renderer._resources and not renderer._programs
    again, _ = renderer.render(plan, crowd, camera, (48, 48), "skin")
    assert np.array_equal(first, again)
    renderer.free()


class CountingBackend:
    """The real backend, counting what the renderer asks it to create and upload."""

    CREATES = ("program", "texture", "image_texture", "mesh", "target", "texture_target", "block")

    def __init__(self, backend):
        self._backend = backend
        self.calls = dict.fromkeys(
            self.CREATES + ("update_texture", "update_block", "free", "draw"), 0
        )

    def __getattr__(self, name):
        attribute = getattr(self._backend, name)
        if name not in self.calls:
            return attribute

        def counted(*args, **kwargs):
            if not (name == "free" and args[0] is None):  # freeing nothing frees nothing
                self.calls[name] += 1
            return attribute(*args, **kwargs)

        return counted


def test_frames_after_the_first_create_nothing(backend, synthetic):
    character, library = synthetic
    table = library.table
    counting = CountingBackend(backend)
    renderer = CrowdRenderer(counting, character, library, 5, ground=True)
    planner = Planner(table, 5)
    crowd = scatter(table, 30, seed=4)
    camera = frame_crowd(crowd.transforms, character.bounds(), 1.0)
    renderer.render(planner.plan(crowd.states_at(table, 0.0)), crowd, camera, (32, 32))
    created = {name: counting.calls[name] for name in counting.CREATES}
    uploads = counting.calls["update_block"]
    baked = 0
    for frame in range(1, 6):
        plan = planner.plan(crowd.states_at(table, frame / 12))
        baked += len(plan.bake_keys)
        renderer.render(plan, crowd, camera, (32, 32))
    assert baked > 0  # later frames did bake into the existing cache
    assert {name: counting.calls[name] for name in counting.CREATES} == created
    assert counting.calls["free"] == 0
    # Per frame: a block of blended and one of skinned instances' records, plus the bake
    # records on frames that bake; no texture.
    assert 5 <= counting.calls["update_block"] - uploads <= 15
    assert counting.calls["update_texture"] == 0
    renderer.free()
    # Everything but the programs, which the backend keeps for the next renderer.
    assert counting.calls["free"] == sum(created.values()) - created["program"]


def test_redrawing_a_frame_does_not_bake_again(backend, synthetic):
    character, library = synthetic
    table = library.table
    counting = CountingBackend(backend)
    renderer = CrowdRenderer(counting, character, library, 5)
    crowd = scatter(table, 30, seed=4)
    camera = frame_crowd(crowd.transforms, character.bounds(), 1.0)
    plan = Planner(table, 5).plan(crowd.states_at(table, 0.0))
    assert len(plan.bake_keys) and plan.stats.blended and plan.stats.skinned
    first, _ = renderer.render(plan, crowd, camera, (32, 32))
    assert counting.calls["draw"] == 3  # bake, blend, skin
    uploads = counting.calls["update_block"] + counting.calls["block"]
    again, _ = renderer.render(plan, crowd, camera, (32, 32))  # another viewport, same frame
    assert counting.calls["draw"] == 5
    assert counting.calls["update_block"] + counting.calls["block"] == uploads  # nothing new
    assert np.array_equal(first, again)
    renderer.free()


def test_a_crowd_that_grows_draws_as_a_fresh_renderer_would(backend, synthetic):
    character, library = synthetic
    table = library.table
    renderer = CrowdRenderer(backend, character, library, 4)
    # 2,000 agents take two uniform blocks of records (1,365 each), the second partly.
    small, large = scatter(table, 10, seed=1), scatter(table, 2000, seed=2)
    for crowd in (small, large):
        camera = frame_crowd(crowd.transforms, character.bounds(), 1.0)
        states = crowd.states_at(table, 0.3)
        grown, _ = render_mode(renderer, library, states, crowd, camera, (64, 64), "skin")
    fresh = CrowdRenderer(backend, character, library, 4)
    expected, _ = render_mode(fresh, library, states, large, camera, (64, 64), "skin")
    assert np.array_equal(grown, expected)
    assert differing_fraction(grown, np.broadcast_to(grown[:1, :1], grown.shape)) > 0.05
    renderer.free()
    fresh.free()


def test_key_bounds_are_made_an_action_at_a_time_and_equal_all_at_once(backend, synthetic):
    character, library = synthetic
    table = library.table
    renderer = CrowdRenderer(backend, character, library, 4)
    last = table.key_offset[1] + table.keyframe_counts[1] - 1
    first = renderer.key_bounds([last, table.key_offset[1]])  # two keys of action 1 only
    assert renderer._bounded.tolist() == [a == 1 for a in range(len(table))]
    every = np.arange(table.key_count)
    expected = key_bounds(character, library, every)
    assert np.array_equal(first, expected[[last, table.key_offset[1]]])
    assert np.array_equal(renderer.key_bounds(every), expected)
    renderer.free()


def test_a_crowd_that_moves_draws_as_a_fresh_renderer_would(backend, synthetic):
    """New placement arrays every frame: all agents step, some turn or grow. The renderer
    decomposes again only the agents whose rotation or scale changed; each frame must still be
    the picture a fresh renderer draws."""
    character, library = synthetic
    table = library.table
    rng = np.random.default_rng(7)
    crowd = scatter(table, 40, seed=4)
    camera = frame_crowd(crowd.transforms, character.bounds(), 1.5)
    states = crowd.states_at(table, 0.2)
    renderer = CrowdRenderer(backend, character, library, 4)
    for step in range(4):
        moved = scatter(table, 40, seed=4)
        moved.transforms = crowd.transforms.copy()
        moved.transforms[:, :2, 3] += rng.normal(size=(40, 2)).astype(np.float32) * 0.1
        turn = rng.choice(40, 5, replace=False)  # five agents turn about z and change size
        c, s = np.cos(0.3 * step + 0.5), np.sin(0.3 * step + 0.5)
        spin = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float32) * (1.0 + 0.1 * step)
        moved.transforms[turn, :, :3] = spin @ moved.transforms[turn, :, :3]
        crowd = moved
        drawn, _ = render_mode(renderer, library, states, crowd, camera, (64, 64), "skin")
        fresh = CrowdRenderer(backend, character, library, 4)
        expected, _ = render_mode(fresh, library, states, crowd, camera, (64, 64), "skin")
        fresh.free()
        assert np.array_equal(drawn, expected), step
    renderer.free()


def test_each_frame_draws_its_own_plan_when_plans_come_and_go(backend, synthetic):
    """Plans made and dropped frame after frame (as a render loop does) reuse a freed plan's
    memory, and so its id: every frame must still draw its own poses, as a fresh renderer does."""
    character, library = synthetic
    table = library.table
    crowd = scatter(table, 12, seed=5)
    camera = frame_crowd(crowd.transforms, character.bounds(), 1.0)
    times = [frame / 8 for frame in range(6)]
    renderer = CrowdRenderer(backend, character, library, 4)
    drawn = [
        render_mode(renderer, library, crowd.states_at(table, t), crowd, camera, (48, 48), "skin")[
            0
        ]
        for t in times
    ]
    renderer.free()
    assert not np.array_equal(drawn[0], drawn[1])  # the poses do change from frame to frame
    for t, picture in zip(times, drawn):
        fresh = CrowdRenderer(backend, character, library, 4)
        states = crowd.states_at(table, t)
        expected, _ = render_mode(fresh, library, states, crowd, camera, (48, 48), "skin")
        fresh.free()
        assert np.array_equal(picture, expected), t


def test_culling_leaves_the_picture_as_it_was(backend, synthetic):
    """The agents core/visibility.py culls are wholly outside the view: drawn or not, the picture
    is the same, to the pixel where every agent is skinned, and within rasterisation ties where
    the cache (planned for the visible agents only) blends some."""
    from crowd_cache_addon.core.visibility import Visibility

    character, library = synthetic
    table = library.table
    crowd = scatter(table, 400, seed=3, spacing=0.8)
    camera = frame_crowd(crowd.transforms, character.bounds(), SIZE[0] / SIZE[1], "eye")
    visible = Visibility(character, library).visible(crowd, camera.view_projection)
    assert 0.05 < 1 - visible.mean() < 0.9  # the eye view runs out of the picture: some culled
    renderer = CrowdRenderer(backend, character, library, 5)
    states = crowd.states_at(table, 0.4)
    for mode in ("skin", "static"):
        every, _ = renderer.render(reference_plan(library, states, mode), crowd, camera, SIZE, mode)
        culled_plan = reference_plan(library, states, mode, visible)
        culled, _ = renderer.render(culled_plan, crowd, camera, SIZE, mode, visible=visible)
        assert (every == culled).all()
        stats = culled_plan.stats
        assert (stats.visible, stats.culled) == (visible.sum(), len(crowd) - visible.sum())
        assert stats.skinned == (visible.sum() if mode == "skin" else 0)
    # Drawing only a few agents does change it: the comparison above can fail.
    few = visible & (np.arange(len(crowd)) % 2 == 0)
    half, _ = renderer.render(
        reference_plan(library, states, "skin"), crowd, camera, SIZE, "skin", visible=few
    )
    assert differing_fraction(half, every) > 0.01
    planner, culling_planner = Planner(table, 5), Planner(table, 5)
    for frame in range(3):
        states = crowd.states_at(table, frame / 24)
        every, _ = renderer.render(planner.plan(states), crowd, camera, SIZE, "cache")
        plan = culling_planner.plan(states, visible=visible)
        culled, _ = renderer.render(plan, crowd, camera, SIZE, "cache", visible=visible)
        assert differing_fraction(every, culled) <= 0.001
        assert plan.stats.visible == int(visible.sum())
    renderer.free()


@pytest.fixture(scope="module")
def detailed(synthetic):
    """The synthetic character with levels of detail, as extraction makes them."""
    import dataclasses

    from crowd_cache_addon import simplify
    from crowd_cache_addon.core import lod
    from crowd_cache_addon.core.skinning import keyframe_poses

    character, library = synthetic
    poses = keyframe_poses(character, library)
    detail = lod.make_levels(character.positions, character.triangles, simplify.simplify, poses)
    assert detail.count >= 2 and (detail.order != np.arange(character.vertex_count)).any()
    return dataclasses.replace(character, detail=detail), library


@pytest.mark.parametrize("cache_format", sorted(FORMATS))
def test_the_cache_holds_every_vertex_in_the_levels_order(backend, detailed, cache_format):
    """The vertex buffer, and so every cache slot, is in the levels' order (coarsest level's
    vertices first): bakes and blends agree with the reference skinning in that order."""
    check_cache_against_reference(backend, *detailed, cache_format)


def _silhouette(picture):
    """Where agents are: pixels other than the background (no ground is drawn here)."""
    return (picture[..., :3] != picture[0, 0, :3]).any(axis=2)


def _near_edges(mask, reach):
    """Pixels within `reach` pixels (chessboard distance) of the mask's edge."""
    edge = np.zeros_like(mask)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            edge |= mask != np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    band = edge.copy()
    for _ in range(reach):
        grown = band.copy()
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                grown |= np.roll(np.roll(band, dy, axis=0), dx, axis=1)
        band = grown
    return band


def test_levels_of_detail_keep_silhouettes_within_their_bound(backend, synthetic, detailed):
    """At level 0 the reordered mesh draws the plain one's picture; levels chosen within one
    pixel of error move the crowd's silhouette by at most that pixel (and the pixel whose centre
    it crosses); the coarsest level close up moves it by many pixels.
    Shading changes inside the silhouette are measured by the bench (docs/benchmarks.md)."""
    from crowd_cache_addon.core.visibility import Visibility, needed_levels

    character, library = detailed
    table = library.table
    crowd = scatter(table, 100, seed=5, spacing=0.8)
    camera = frame_crowd(crowd.transforms, character.bounds(), SIZE[0] / SIZE[1], "above")
    plain = CrowdRenderer(backend, synthetic[0], library, 5)
    renderer = CrowdRenderer(backend, character, library, 5)
    states = crowd.states_at(table, 0.3)
    zero = np.zeros(len(crowd), np.int8)
    for mode in ("skin", "cache"):
        plan = (
            Planner(table, 5).plan(states)
            if mode == "cache"
            else reference_plan(library, states, mode)
        )
        before, _ = plain.render(plan, crowd, camera, SIZE, mode)
        after, _ = renderer.render(plan, crowd, camera, SIZE, mode, levels=zero)
        assert differing_fraction(before, after) <= 0.001
    skin = reference_plan(library, states, "skin")
    for view, agents in (("above", len(crowd)), ("eye", 9)):
        shown = frame_crowd(crowd.transforms[:agents], character.bounds(), 4 / 3, view)
        full, _ = renderer.render(skin, crowd, shown, SIZE, "skin")
        need = needed_levels(
            Visibility(character, library),
            renderer.detail,
            crowd,
            shown.view_projection,
            SIZE,
            None,
        )
        chosen, _ = renderer.render(skin, crowd, shown, SIZE, "skin", levels=need)
        moved = _silhouette(chosen) ^ _silhouette(full)
        assert not (moved & ~_near_edges(_silhouette(full), 2)).any(), view
        if view == "above":
            assert need.max() >= 1  # far enough for coarser levels
    one = scatter(table, 1, seed=2)  # one agent filling the picture, at its coarsest level
    close = frame_crowd(one.transforms, character.bounds(), SIZE[0] / SIZE[1], "above")
    one_plan = reference_plan(library, one.states_at(table, 0.3), "skin")
    near_full, _ = renderer.render(one_plan, one, close, SIZE, "skin")
    coarse = np.full(1, renderer.detail.count - 1, np.int8)
    near_coarse, _ = renderer.render(one_plan, one, close, SIZE, "skin", levels=coarse)
    assert (_silhouette(near_coarse) ^ _silhouette(near_full)).mean() > 0.003
    coarsest = np.full(len(crowd), renderer.detail.count - 1, np.int8)
    # Colour By LOD: each level its own colour.
    by_lod, _ = renderer.render(skin, crowd, camera, SIZE, "skin", "lod", levels=coarsest)
    by_lod_full, _ = renderer.render(skin, crowd, camera, SIZE, "skin", "lod", levels=zero)
    agents = _silhouette(by_lod_full)
    assert (
        np.abs(
            by_lod[agents][:, :3].astype(int).mean(axis=0)
            - by_lod_full[agents][:, :3].astype(int).mean(axis=0)
        ).max()
        > 30
    )
    plain.free()
    renderer.free()
