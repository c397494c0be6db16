"""What a blended vertex costs beyond a static one, taken apart on moderngl.

    .venv/bin/python tools/blend_cost.py [--agents N] [--frames F] [--cache-format compact|full]

Times, side by side in one process and by the process's CPU time per frame (llvmpipe's threads
included), the static and skin draws, the blend draw as it is, and two cut-down blend draws that
show where its extra cost goes: one that reads its first cache entry only (the second fetch and
decode gone) and one that decodes no normals. Vertex-bound: N agents (default 1,024) of the demo
character with the bench's Figure 4 action set, shrunk to 1e-4 of their size, 512x512, a warm
cache of every key. The cut-down programs exist only in this process (their sources are patched
in memory); the pictures they draw are wrong on purpose and never looked at.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import statistics
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from crowd_cache_addon.render import interface, shader_source  # noqa: E402

# The cut-down bodies: each replaces one line of shaders/blend_vert.glsl.
SECOND_FETCH = (
    "decode_entry(texelFetch(u_cache, cache_texel(int(instance.state.z >> 16), source), 0),\n"
    "               local1, direction1);"
)
CUTS = {
    "blend, one entry read": (SECOND_FETCH, "local1 = local0; direction1 = direction0;"),
    "blend, no normals decoded": (
        "emit_vertex(instance, local, entry_normal(mix(direction0, direction1, weight)));",
        "emit_vertex(instance, local, vec3(0.0, 0.0, 1.0));",
    ),
}


def patched_programs(cache_format: str) -> dict:
    """Programs for the cut-down blend draws, their bodies kept in memory."""
    original = shader_source._read
    base = original("blend_vert.glsl")
    bodies, programs = {}, {}
    for i, (name, (old, new)) in enumerate(CUTS.items()):
        assert old in base, f"blend_vert.glsl no longer has: {old}"
        file = f"blend_cut_{i}.glsl"
        bodies[file] = base.replace(old, new)
        spec = interface.PROGRAMS[interface.blend_program(cache_format, False)]
        programs[name] = dataclasses.replace(spec, name=file, vertex=spec.vertex[:-1] + (file,))
    shader_source._read = lambda file: bodies[file] if file in bodies else original(file)
    interface.PROGRAMS.update({spec.name: spec for spec in programs.values()})
    return programs


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="tools/blend_cost.py", description=__doc__.split("\n")[0])
    parser.add_argument("--agents", type=int, default=1024)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--cache-format", default="compact")
    args = parser.parse_args(argv)
    cuts = patched_programs(args.cache_format)

    from crowd_cache_addon.bench.common import load_figure4_character
    from crowd_cache_addon.core.planner import Planner
    from crowd_cache_addon.render.moderngl_backend import ModernGLBackend
    from crowd_cache_addon.render.renderer import CrowdRenderer, reference_plan
    from crowd_cache_addon.render.timing import CONFIGURATIONS, crowd_and_camera

    character, library = load_figure4_character()
    table = library.table
    setup = CONFIGURATIONS["vertex-bound"]
    size = setup["resolution"]
    crowd, camera = crowd_and_camera(character, library, args.agents, size, setup["agent_scale"])
    backend = ModernGLBackend()
    names = ["static", "skin", "blend", *cuts]
    runs = {}
    for name in names:
        renderer = CrowdRenderer(
            backend, character, library, table.key_count, cache_format=args.cache_format
        )
        if name in cuts:  # the renderer draws its blends with the cut-down program
            assert renderer.cache_layout.one_row_per_slot
            blend = interface.blend_program(args.cache_format, False)
            renderer._programs[blend] = backend.program(cuts[name].name)
        runs[name] = (renderer, Planner(table, table.key_count), renderer.target(*size))
    times = {name: [] for name in names}
    per_vertex = 1e9 / (args.agents * character.vertex_count)
    for frame in range(3 + args.frames):  # three warm-up frames fill the caches
        states = crowd.states_at(table, frame / 24.0)
        for name, (renderer, planner, target) in runs.items():
            plan = planner.plan(states)
            mode = name if name in ("static", "skin") else "cache"
            start = time.process_time()
            if mode != "cache":
                plan = reference_plan(library, states, mode)
            renderer.draw(plan, crowd, camera, mode, target=target)
            backend.finish()
            if frame >= 3:
                times[name].append((time.process_time() - start) * per_vertex)
    for renderer, _planner, _target in runs.values():
        renderer.free()
    backend.close()
    ns = {name: statistics.median(values) for name, values in times.items()}
    print(
        f"CPU ns per agent vertex, vertex-bound, {args.agents} agents, {args.cache_format} "
        f"entries, medians of {args.frames} frames"
    )
    print("| draw | ns per vertex | beyond static |")
    print("|---|---|---|")
    for name, value in ns.items():
        print(f"| {name} | {value:.1f} | {value - ns['static']:+.1f} |")
    skin, static = ns["skin"] / ns["blend"], ns["static"] / ns["blend"]
    print(f"skin / blend {skin:.2f}, static / blend {static:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
