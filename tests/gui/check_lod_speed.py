# gui-timeout: 420
"""Playback of 1,000 CesiumMan agents in the real window with culling and levels of detail
against without, side by side in one run, measured and reported (never a pass/fail figure).

The crowd is framed whole (guitest.frame_crowd), then the view is taken down to eye level inside
it, looking across; in each view the two settings take turns, three runs each (Play Every Frame),
the median reported with every run, into out/gui/lod_results.json; the table is in
docs/benchmarks.md. The check fails only if culling or levels of detail did nothing: no agent
culled at eye level, no agent drawn at a coarser level."""

import json
import os
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import guitest
from guitest import check, median_of, play
from mathutils import Vector

AGENTS = 1000
ROUNDS = 3


def eye_level(crowd):
    """The 3D view at eye height inside the crowd, a fifth of the way in, looking across it."""
    rt = guitest.runtime(crowd)
    positions = rt.plan_crowd.transforms[:, :, 3]
    low, high = positions.min(axis=0), positions.max(axis=0)
    lo, hi = rt.character.bounds()
    height = float(hi[2] - lo[2])
    eye = Vector(((low[0] + high[0]) / 2, low[1] + 0.2 * (high[1] - low[1]), 0.92 * height))
    target = Vector(((low[0] + high[0]) / 2, high[1], 0.6 * height))
    view = guitest.view3d()[1].spaces.active.region_3d
    view.view_perspective = "PERSP"
    view.view_rotation = (target - eye).to_track_quat("-Z", "Y")
    view.view_distance = 0.05 * height
    view.view_location = eye + (target - eye).normalized() * view.view_distance


def steps():
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    scene = bpy.context.scene
    scene.sync_mode = "NONE"  # play every frame: frames per second is the drawing speed
    rig = guitest.import_character("CesiumMan")
    crowd = guitest.add_crowd(rig)
    crowd.agent_count = AGENTS
    crowd.area = guitest.addon("ui.sources").scatter_area(guitest.character_meshes(rig), AGENTS)
    crowd.enabled = True
    crowd.cache_size = 64
    load = [os.getloadavg()]
    results = []
    for view in ("overview", "eye level"):
        scene.frame_set(scene.frame_start)
        yield from guitest.crowd_drawn(crowd)
        guitest.frame_crowd(crowd)
        if view == "eye level":
            eye_level(crowd)
        yield from guitest.redraws()
        runs = {True: [], False: []}
        for _ in range(ROUNDS):  # the two settings in turn: a change of load falls on both
            for on in runs:
                crowd.cull = crowd.lod = on
                scene.frame_set(scene.frame_start)
                yield from guitest.redraws()
                name = f"{AGENTS} agents, {view}, culling and LOD {'on' if on else 'off'}"
                runs[on].append((yield from play(name, crowd)))
                stats = dict(guitest.runtime(crowd).stats)
                runs[on][-1].update(visible=stats["visible"], levels=stats["levels"])
                if len(runs[on]) == 1:
                    label = view.replace(" ", "_")
                    guitest.screenshot(f"lod_{label}_{'on' if on else 'off'}")
        for on, label in ((True, "on"), (False, "off")):
            last = runs[on][-1]
            results.append(
                median_of(runs[on])
                | {
                    "name": f"{AGENTS} agents, {view}, culling and LOD {label}",
                    "visible": last["visible"],
                    "levels": last["levels"],
                }
            )
        if view == "eye level":
            check(results[-2]["visible"] < AGENTS, "culling left every agent in at eye level")
        check(sum(results[-2]["levels"][1:]) > 0, f"{view}: no agent drew a coarser level")
    load.append(os.getloadavg())
    win = guitest.window()
    report = {
        "blender": bpy.app.version_string,
        "window": [win.width, win.height],
        "character": "CesiumMan",
        "agents": AGENTS,
        "cpus": os.cpu_count(),
        "load_average_start_end": load,
        "results": results,
    }
    (guitest.OUT / "lod_results.json").write_text(json.dumps(report, indent=1))
    guitest.record["results"] = results


guitest.run(steps)
