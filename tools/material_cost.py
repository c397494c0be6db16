"""What drawing the characters' materials costs: vertices, memory and time, side by side.

    .venv/bin/python tools/material_cost.py [--characters demo CesiumMan RobotExpressive]
                                            [--agents N] [--frames F] [--rounds R]

For each character (the shared ones from ../shared/assets): how many draw vertices its UV seams
and material borders split its skinned vertices into, and what that and its images cost in GPU
memory (docs/rendering.md, "Materials"); glTF stores seams split already, so each shared
character is also imported with Blender's Merge Vertices on ("welded"), as one modelled in
Blender would be. Then, on moderngl, a warm cache holding every key, N
agents (default 1,024), drawn in cache, skin and static mode with the diagnostic "plain" colour
(no image is read) and with "material" (the image filtered per pixel, Studio lighting),
alternating the two colour modes frame by frame so that the load of other processes falls on
both: vertex-bound (agents shrunk to 1e-4 of their size, 512x512) and full-frame (the crowd
framed from above, 512x512). Times are the process's CPU time per frame (llvmpipe's threads
included), medians over rounds x frames; the table gives the skin / cache ratio the bench
judges, with and without texturing.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
ASSETS = ROOT.parent / "shared" / "assets"
FILES = {
    "CesiumMan": ASSETS / "CesiumMan" / "CesiumMan.glb",
    "RobotExpressive": ASSETS / "RobotExpressive" / "RobotExpressive.glb",
}
MODES = ("static", "skin", "cache")
COLOURS = ("plain", "material")

# One process per character and round; prints one JSON line.
MEASURE = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
from crowd_cache_addon import api
from crowd_cache_addon.core.images import image_layers
from crowd_cache_addon.core.planner import Planner
from crowd_cache_addon.render.cache_layout import BYTES_PER_ENTRY
from crowd_cache_addon.render.camera import frame_crowd
from crowd_cache_addon.render.moderngl_backend import ModernGLBackend
from crowd_cache_addon.render.renderer import CrowdRenderer, reference_plan
from crowd_cache_addon.render.sequence import crowd_for

source, agents, frames = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
character, library = api.load_character(source)
table = library.table
draw = character.draw_vertices
backend = ModernGLBackend()
renderer = CrowdRenderer(backend, character, library, table.key_count)
layout = renderer.image_layout
sizes = {
    "vertices": character.vertex_count,
    "draw_vertices": draw.count,
    "triangles": len(character.triangles),
    "materials": len(character.materials),
    "images": [list(image.size) for image in character.images],
    # what each draw vertex adds to the skinned vertex it shows: a_draw, 4 floats
    "draw_bytes": draw.count * 16,
    # the mesh attributes every draw vertex repeats from its source (position, normal, bones,
    # weights, Preserve Volume flag: 3 + 3 + 4 + 4 + 1 floats)
    "repeated_bytes": (draw.count - character.vertex_count) * 60,
    "image_bytes": 0 if layout is None else len(character.images) * layout.nbytes_per_layer,
    "cache_entry_bytes": character.vertex_count * BYTES_PER_ENTRY,
}
crowd = crowd_for(character, library, agents, 0)
cameras = {"full_frame": frame_crowd(crowd.transforms, character.bounds(), 1.0, "above")}
shrunk = crowd_for(character, library, agents, 0)
shrunk.transforms[:, :, :3] *= 1e-4
crowds = {"full_frame": crowd, "vertex_bound": shrunk}
cameras["vertex_bound"] = cameras["full_frame"]
target = renderer.target(512, 512)
times = {}
for case, agents_crowd in crowds.items():
    planner = Planner(table, table.key_count)
    for frame in range(3 + frames):  # three warm-up frames fill the cache
        states = agents_crowd.states_at(table, frame / 24.0)
        plan = planner.plan(states)
        order = ("plain", "material") if frame % 2 else ("material", "plain")
        for mode in ("static", "skin", "cache"):
            mode_plan = plan if mode == "cache" else reference_plan(library, states, mode)
            for colour in order:
                start = time.process_time()
                renderer.draw(mode_plan, agents_crowd, cameras[case], mode, colour, target=target)
                backend.finish()
                if frame >= 3:
                    key = f"{case}/{colour}/{mode}"
                    times.setdefault(key, []).append((time.process_time() - start) * 1e3)
renderer.free()
backend.close()
print(json.dumps({"sizes": sizes, "times": times}))
"""


# The same glTF imported with Blender's Merge Vertices on, as a character modelled in Blender has
# its seams welded: what the split into draw vertices costs such a character.
WELDED = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
import bpy
from crowd_cache_addon.blender import extract
bpy.ops.wm.read_homefile(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[2], merge_vertices=True)
armature = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
character, _ = extract.extract(armature, actions=[bpy.data.actions[0].name])
draw = character.draw_vertices.count
print(json.dumps({"vertices": character.vertex_count, "draw_vertices": draw}))
"""


def _run(script: str, *args) -> dict:
    """The last JSON line `script` prints, run in a process of its own in this checkout."""
    done = subprocess.run(
        [sys.executable, "-c", script, str(ROOT), *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"{args[0]}: {done.stderr.strip().splitlines()[-1]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def welded(source: str) -> dict:
    return _run(WELDED, source)


def measure(source: str, agents: int, frames: int) -> dict:
    return _run(MEASURE, source, agents, frames)


def kib(n: int) -> str:
    return f"{n / 1024:.0f} KiB" if n < 2**20 else f"{n / 2**20:.1f} MiB"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="tools/material_cost.py", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--characters", nargs="*", default=["demo", *FILES])
    parser.add_argument("--agents", type=int, default=1024)
    parser.add_argument("--frames", type=int, default=4, help="timed frames per process")
    parser.add_argument("--rounds", type=int, default=2, help="processes per character")
    args = parser.parse_args(argv)
    sizes, rows = {}, {}
    for name in args.characters:
        source = "demo" if name == "demo" else str(FILES[name])
        if name != "demo" and not FILES[name].exists():
            print(f"{name}: skipped, {FILES[name]} is absent")
            continue
        samples = {}
        for _ in range(args.rounds):
            result = measure(source, args.agents, args.frames)
            sizes[name] = result["sizes"]
            for key, values in result["times"].items():
                samples.setdefault(key, []).extend(values)
        rows[name] = {key: statistics.median(values) for key, values in samples.items()}
        if name != "demo":
            weld = welded(source)
            sizes[f"{name} (welded)"] = dict(
                weld,
                draw_bytes=weld["draw_vertices"] * 16,
                repeated_bytes=(weld["draw_vertices"] - weld["vertices"]) * 60,
                image_bytes=sizes[name]["image_bytes"],
            )

    print("| character | vertices | draw vertices | split | draw data | repeated | images |")
    print("|---|---|---|---|---|---|---|")
    for name, s in sizes.items():
        print(
            f"| {name} | {s['vertices']:,} | {s['draw_vertices']:,} "
            f"| {s['draw_vertices'] / s['vertices'] - 1:+.1%} | {kib(s['draw_bytes'])} "
            f"| {kib(s['repeated_bytes'])} | {kib(s['image_bytes'])} |"
        )
    print()
    print(f"CPU ms per frame, {args.agents} agents, 512x512, medians of {args.rounds} x")
    print(f"{args.frames} frames; skin / cache is the ratio the bench judges")
    print("| character | case | colour | " + " | ".join(MODES) + " | skin / cache |")
    print("|---|---|---|" + "---|" * (len(MODES) + 1))
    for name, row in rows.items():
        for case in ("vertex_bound", "full_frame"):
            ratios = {}
            for colour in COLOURS:
                cells = " | ".join(f"{row[f'{case}/{colour}/{m}']:.1f}" for m in MODES)
                ratio = row[f"{case}/{colour}/skin"] / row[f"{case}/{colour}/cache"]
                ratios[colour] = ratio
                print(f"| {name} | {case} | {colour} | {cells} | {ratio:.2f} |")
            kept = ratios["material"] / ratios["plain"]
            print(f"| {name} | {case} | material / plain | | | | {kept:.2f} of the ratio kept |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
