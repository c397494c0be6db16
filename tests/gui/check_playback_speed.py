# gui-timeout: 420
"""Playback speed in the real window, side by side in one run, measured and reported (never a
pass/fail figure): the empty viewport, then 200 and 1,000 CesiumMan agents drawn through the
keyframe cache, skinned every one (a cache of one slot can blend no agent: blending needs two
keys), and converted to Blender's own armatures and meshes (the crowd hidden, the objects
deselected). Frames per second of Play with every frame played (sync mode Play Every Frame):
the median of three runs taken in turn (objects: one run, converting is slow), into
out/gui/results.json; the table is in docs/benchmarks.md."""

import json
import os
import pathlib
import platform
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import gpu
import guitest
from guitest import check, median_of, op, play

AGENTS = (200, 1000)
ROUNDS = 3  # runs of the empty viewport and of each crowd mode; the median is reported


def steps():
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    scene = bpy.context.scene
    scene.sync_mode = "NONE"  # play every frame: frames per second is the drawing speed
    rig = guitest.import_character("CesiumMan")
    load = [os.getloadavg()]
    empty = []
    for _ in range(ROUNDS):
        empty.append((yield from play("empty viewport")))
    results = [median_of(empty)]
    crowd = guitest.add_crowd(rig)
    for agents in AGENTS:
        crowd.agent_count = agents
        crowd.area = guitest.addon("ui.sources").scatter_area(guitest.character_meshes(rig), agents)
        crowd.enabled = True
        runs = {64: [], 1: []}
        for _ in range(ROUNDS):  # the two modes in turn: a change of load falls on both
            for size in runs:
                crowd.cache_size = size
                scene.frame_set(scene.frame_start)
                yield from guitest.crowd_drawn(crowd)
                guitest.frame_crowd(crowd)
                yield from guitest.redraws()
                runs[size].append((yield from play(f"{agents} agents, {size} slots", crowd)))
                if len(runs[size]) == 1:
                    guitest.screenshot(f"speed_{agents}_{'cache' if size > 1 else 'skinned'}")
        results.append(median_of(runs[64]) | {"name": f"{agents} agents, keyframe cache of 64"})
        results.append(median_of(runs[1]) | {"name": f"{agents} agents, every agent skinned"})
        check(results[-1]["blended_share"] == 0.0, "a cache of one slot blended agents")
        check(results[-2]["blended_share"] == 1.0, "a cache of 64 slots skinned agents")
        crowd.cache_size = 64

        before = set(bpy.data.objects)
        start = time.perf_counter()
        op(bpy.ops.crowd_cache.convert_to_objects)  # no confirmation asked from a script
        name = f"{crowd.name} Objects"
        yield from guitest.wait_until(
            lambda n=name, a=agents: guitest.converted(n, a, rig), "Convert to Objects", 300
        )
        converted = time.perf_counter() - start
        crowd.enabled = False
        # As Alt+A: new objects may come selected, and outlines would be drawn too.
        for obj in bpy.context.selected_objects:
            obj.select_set(False)
        scene.frame_set(scene.frame_start)
        yield from guitest.redraws(1)
        result = yield from play(f"{agents} agents as Blender objects")
        results.append(dict(result, convert_seconds=converted))
        guitest.screenshot(f"speed_{agents}_objects")
        for obj in set(bpy.data.objects) - before:
            bpy.data.objects.remove(obj)
        bpy.data.collections.remove(bpy.data.collections[name])
    load.append(os.getloadavg())

    win = guitest.window()
    report = {
        "blender": bpy.app.version_string,
        "window": [win.width, win.height],
        "character": "CesiumMan",
        "vertices": len(guitest.runtime(crowd).character.positions),
        "cpus": os.cpu_count(),
        "machine": platform.processor() or platform.machine(),
        "gpu": gpu.platform.renderer_get(),
        "sync_mode": scene.sync_mode,
        "load_average_start_end": load,
        "results": results,
    }
    (guitest.OUT / "results.json").write_text(json.dumps(report, indent=1))
    guitest.record["results"] = results


guitest.run(steps)
