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
import numpy as np
from guitest import check, op

AGENTS = (200, 1000)
MIN_SECONDS, MIN_FRAMES = 3.0, 4  # each measurement runs for both at least
ROUNDS = 3  # runs of the empty viewport and of each crowd mode; the median is reported


def play(name, crowd=None):
    """Frames per second of playback now: frame changes over at least MIN_SECONDS and
    MIN_FRAMES, the first change left out (it includes starting)."""
    times, stats = [], []

    def changed(_scene, _depsgraph=None):
        times.append(time.perf_counter())
        rt = guitest.runtime(crowd) if crowd is not None else None
        if rt is not None and rt.stats:  # the latest frame drawn
            stats.append((rt.stats["blended"], rt.stats["skinned"], rt.stats["ms"]))

    bpy.app.handlers.frame_change_post.append(changed)
    try:
        op(bpy.ops.screen.animation_play)
        yield from guitest.wait_until(
            lambda: len(times) >= MIN_FRAMES + 2 and times[-1] - times[1] >= MIN_SECONDS,
            f"{name}: playback",
            timeout=120,
        )
        with guitest.in_view3d():
            bpy.ops.screen.animation_cancel(restore_frame=False)
    finally:
        bpy.app.handlers.frame_change_post.remove(changed)
    frames = len(times) - 2
    seconds = times[-1] - times[1]
    result = {"name": name, "fps": frames / seconds, "frames": frames, "seconds": seconds}
    if stats:
        blended, skinned, _ = np.array(stats[1:]).sum(axis=0)
        result["blended_share"] = float(blended / max(1, blended + skinned))
        # The crowd's own draw callback (planning and drawing it), as the Statistics show.
        result["crowd_ms"] = float(np.median([ms for _, _, ms in stats[1:]]))
    print(f"playback {name}: {result['fps']:.2f} fps", flush=True)
    yield 0.5
    return result


def median_of(runs) -> dict:
    """One configuration's runs as one result: the median fps, every run's beside it."""
    fps = [run["fps"] for run in runs]
    result = dict(runs[0], fps=float(np.median(fps)), fps_runs=fps)
    if "crowd_ms" in runs[0]:
        result["crowd_ms"] = float(np.median([run["crowd_ms"] for run in runs]))
    result["frames"] = sum(run["frames"] for run in runs)
    result["seconds"] = sum(run["seconds"] for run in runs)
    return result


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
