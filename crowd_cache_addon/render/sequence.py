"""Rendering a range of scene frames of a crowd to PNG files and stats.json (the `render` command).

Times per frame: plan_ms (the planner), upload_ms (per-instance and bake records and their
uploads), cpu_ms (their sum: the render path's own CPU work, as CPU time of the calling thread, so
that a software driver's threads sharing the cores do not count), issue_ms (wall time inside the
backend's draw calls; llvmpipe runs the vertex stage there, a hardware driver only queues) and
gpu_ms (a GPU timer query on moderngl; on Blender's backend, which has none, the wall time from the
first command to the end of finish(), an upper bound).

Options are checked once, before anything is loaded, by api.render_frames (check_options here,
render/limits.py for what the GPU can hold); render_sequence takes them as checked.

A frame depends only on its number: time = frame / fps, the crowd comes from a seed (its walkers
move in closed form of the time, core/locomotion.py), and the cache only changes what is baked,
never the picture (blended and skinned agents agree within rasterisation ties). So a shot can be
split into frame ranges rendered by separate processes.
"""

from __future__ import annotations

import os
import re
import sys
import time

import numpy as np

from ..core import files, limits, locomotion, lod
from ..core.crowd import scatter
from ..core.errors import SpecError
from ..core.lod import PIXEL_ERROR
from ..core.planner import PLANNERS, Planner, plan_timeline
from ..core.policies import POLICIES
from ..core.visibility import Visibility, level_stats, needed_levels
from . import BACKENDS
from .cache_layout import DEFAULT_FORMAT
from .camera import VIEWS, frame_crowd
from .interface import COLOUR_MODES
from .limits import check_cache
from .png import write_png
from .renderer import MODES, CrowdRenderer, reference_plan


def _spacing(character) -> float:
    lo, hi = character.bounds()
    return 1.3 * max(float(hi[0] - lo[0]), float(hi[1] - lo[1]), 0.45 * float(hi[2] - lo[2]))


def crowd_for(character, library, agents: int, seed: int = 0):
    """The command line's crowd where it starts: a jittered grid spaced for the character, random
    actions, time offsets, headings and speeds from `seed`."""
    return scatter(
        library.table, agents, seed=seed, spacing=_spacing(character), speed_range=(0.8, 1.25)
    )


def walkers_for(character, library, agents: int, seed: int = 0, fps: float = 24.0):
    """crowd_at(frame) of the command line's crowd: its walkers walk, wrapping round the grid."""
    base = crowd_for(character, library, agents, seed)
    bounds = locomotion.area_bounds(agents, _spacing(character))

    def crowd_at(frame):
        return locomotion.walking(
            base, library.speeds, library.directions, frame / fps, bounds, "WRAP"
        )

    return crowd_at


def check_options(
    agents, frames, cache_size, policy, planner, mode, resolution, view, colour, fps, seed, backend
):
    """Refuse bad options before anything is loaded or created (one line each); what the GPU
    can hold is asked of render/limits.py once the backend is made."""
    if isinstance(agents, int) and agents < 1:
        raise SpecError(f"--agents: need at least 1 agent, got {limits.show(agents)}")
    limits.check_whole("--agents", agents, 1, 2**63)  # what the GPU holds: render/limits.py
    start, end = frames
    count = limits.check_frames("--frames", start, end)
    limits.check_whole("--cache-size", cache_size, 0, limits.MAX_KEYS)
    for option, value, choices in (
        ("--policy", policy, POLICIES),
        ("--planner", planner, PLANNERS),
        ("--mode", mode, MODES),
        ("--view", view, VIEWS),
        ("--colour", colour, COLOUR_MODES),
        ("--backend", backend, BACKENDS),
    ):
        if value not in choices:
            raise SpecError(f"{option}: unknown '{value}', choose one of {', '.join(choices)}")
    width, height = resolution
    if width < 1 or height < 1:
        raise SpecError(f"--resolution: width and height must be at least 1, got {width}x{height}")
    limits.check_number("--fps", fps, *limits.FPS_RANGE)
    limits.check_whole("--seed", seed, 0, limits.MAX_SEED)
    if mode == "cache" and POLICIES[policy].needs_future:  # the whole timeline is planned at once
        limits.check_agent_frames("--frames", agents, count)


FRAME_NAME = re.compile(r"^frame_(-?\d+)\.png$")


def frame_name(frame: int) -> str:
    return f"frame_{frame:04d}.png"


def check_frame_outputs(out: str, frames, inputs=(), stats_path=None, numbers=None):
    """Refuse, before any work, frames that would replace an input's own file, the statistics
    file or something that is not a file (a folder named like a frame). `numbers`: the frames of
    START..END written, when not all of them are (a saved shot's frame step)."""
    start, end = frames
    chosen = None if numbers is None else set(numbers)

    def written(match) -> bool:
        number = int(match[1])
        return start <= number <= end and (chosen is None or number in chosen)

    folder = os.path.realpath(out)
    if stats_path is not None:
        match = FRAME_NAME.match(os.path.basename(stats_path))
        in_folder = os.path.dirname(os.path.realpath(stats_path)) == folder
        if match and in_folder and written(match):
            raise SpecError(f"--stats: '{stats_path}' is one of the frames this render writes")
    for source in inputs:
        match = FRAME_NAME.match(os.path.basename(source))
        if match and os.path.dirname(os.path.realpath(source)) == folder:
            if written(match):
                raise SpecError(f"--out: '{source}' is one of the input's own files")
    if os.path.isdir(folder):
        for name in os.listdir(folder):
            match = FRAME_NAME.match(name)
            if match and written(match):
                if not os.path.isfile(os.path.join(folder, name)):
                    raise SpecError(f"--out: '{os.path.join(out, name)}' exists and is not a file")


def _plans(
    library,
    crowd_at,
    frame_numbers,
    cache_size,
    policy,
    planner,
    mode,
    fps,
    layout,
    prefetch,
    visible_of,
):
    """Yield (frame, crowd, visible, plan, planning ms) in order; OPT plans the whole range up
    front. visible_of(crowd): the agents the camera sees (None: every agent); its time is part
    of planning."""
    table = library.table
    if mode != "cache":
        for frame in frame_numbers:
            start = time.thread_time()
            crowd = crowd_at(frame)
            visible = visible_of(crowd)
            plan = reference_plan(library, crowd.states_at(table, frame / fps), mode, visible)
            yield frame, crowd, visible, plan, (time.thread_time() - start) * 1e3
        return
    if POLICIES[policy].needs_future:
        start = time.thread_time()
        crowds = [crowd_at(frame) for frame in frame_numbers]
        visible = [visible_of(c) for c in crowds]
        states = [c.states_at(table, f / fps) for c, f in zip(crowds, frame_numbers)]
        plans = plan_timeline(
            table,
            states,
            cache_size,
            policy,
            planner,
            layout.bytes_per_slot,
            prefetch=prefetch,
            visible_per_frame=visible,
        )
        each = (time.thread_time() - start) * 1e3 / len(plans)
        yield from zip(frame_numbers, crowds, visible, plans, [each] * len(plans))
        return
    runner = Planner(
        table, cache_size, policy, planner, bytes_per_key=layout.bytes_per_slot, prefetch=prefetch
    )
    for frame in frame_numbers:
        start = time.thread_time()
        crowd = crowd_at(frame)
        visible = visible_of(crowd)
        plan = runner.plan(crowd.states_at(table, frame / fps), visible=visible)
        yield frame, crowd, visible, plan, (time.thread_time() - start) * 1e3


def render_sequence(
    character,
    library,
    backend,
    out,
    agents=1024,
    frames=(1, 48),
    cache_size=64,
    policy="lru",
    planner="paper",
    mode="cache",
    resolution=(960, 540),
    seed=0,
    fps=24.0,
    view="above",
    colour="material",
    stats_path=None,
    progress=sys.stderr,
    source="",
    crowd_at=None,
    prefetch=False,
    cache_format=DEFAULT_FORMAT,
    cull=True,
    detail=True,
    pixel_error=PIXEL_ERROR,
) -> dict:
    """Render frames START..END inclusive into out/frame_NNNN.png and write the stats JSON
    (options as api.render_frames checked them). crowd_at(frame) gives each frame's crowd
    (default: the command line's walkers_for). cull: leave out the agents the camera does not
    see (core/visibility.py), from the plan and from the draw. detail: each agent draws the
    coarsest level of detail whose error stays within `pixel_error` pixels (core/lod.py)."""
    # Refuses impossible caches before anything is written.
    renderer = CrowdRenderer(
        backend, character, library, cache_size, ground=True, cache_format=cache_format
    )
    for warning in renderer.warnings if progress is not None else ():
        progress.write(f"warning: {warning}\n")
    width, height = resolution
    crowd_at = crowd_at or walkers_for(character, library, agents, seed, fps)
    # The camera frames the crowd at time 0, so that every chunk of a shot gets the same one.
    start_transforms = crowd_at(0).transforms
    camera = frame_crowd(start_transforms, character.bounds(), width / height, view)
    frame_numbers = list(range(frames[0], frames[1] + 1))
    layout = renderer.cache_layout
    if mode == "baked":  # that mode holds every key in a cache of its own
        layout = check_cache(
            character.vertex_count, library.table.key_count, backend.max_texture_size, cache_format
        )
    files.make_folder(out, "--out")
    seeing = Visibility(character, library)
    clip = camera.view_projection
    levels_drawn = renderer.detail  # the levels each agent may draw from
    history = lod.DetailHistory()

    def visible_of(crowd):
        return seeing.visible(crowd, clip) if cull else None

    def levels_of(frame, crowd, visible):
        """The frame's level per agent, the finest needed over the window of frames before it:
        a chunk of a shot computes the ones before its start, so a frame depends on its number
        only."""
        if not detail or levels_drawn.count == 1:
            return None
        for earlier in history.missing(frame):
            crowd_then = crowd_at(earlier)
            need = needed_levels(
                seeing,
                levels_drawn,
                crowd_then,
                clip,
                resolution,
                visible_of(crowd_then),
                pixel_error,
            )
            history.add(earlier, need)
        need = needed_levels(seeing, levels_drawn, crowd, clip, resolution, visible, pixel_error)
        return history.levels(frame, need)

    records = []
    try:
        plans = _plans(
            library,
            crowd_at,
            frame_numbers,
            cache_size,
            policy,
            planner,
            mode,
            fps,
            layout,
            prefetch,
            visible_of,
        )
        for i, (frame, crowd, visible, plan, plan_ms) in enumerate(plans):
            start = time.thread_time()
            levels = levels_of(frame, crowd, visible)
            plan_ms += (time.thread_time() - start) * 1e3  # choosing levels is planning too
            image, timing = renderer.render(
                plan, crowd, camera, resolution, mode, colour, visible=visible, levels=levels
            )
            write_png(os.path.join(out, frame_name(frame)), image[..., :3])
            records.append(
                {
                    "frame": frame,
                    **plan.stats.as_dict(),
                    **level_stats(levels, visible, len(crowd), levels_drawn.count),
                    "hits": plan.stats.hits,
                    "misses": plan.stats.misses,
                    "plan_ms": plan_ms,
                    "upload_ms": timing.prepare_ms,
                    "issue_ms": timing.issue_ms,
                    "cpu_ms": plan_ms + timing.prepare_ms,
                    "gpu_ms": timing.gpu_ms,
                }
            )
            if progress is not None:
                progress.write(
                    f"\rframe {frame} ({i + 1}/{len(frame_numbers)}): "
                    f"{plan.stats.cache_updates} baked, {plan.stats.blended} blended, "
                    f"{plan.stats.skinned} skinned, {plan.stats.culled} culled, "
                    f"cpu {plan_ms + timing.prepare_ms:.2f} ms   "
                )
                progress.flush()
    finally:
        renderer.free()
        if progress is not None:
            progress.write("\n")
    stats = {
        "input": source,
        "character": {
            "name": character.name,
            "vertices": character.vertex_count,
            "triangles": int(len(character.triangles)),
            "bones": character.bone_count,
            "draw_vertices": character.draw_vertices.count,
            "materials": len(character.materials),
            "images": len(character.images),
        },
        "warnings": list(renderer.warnings),  # what the GPU changed: an image drawn smaller
        "colour": colour,
        "agents": len(start_transforms),
        "frames": list(frames),
        "fps": fps,
        "seed": seed,
        "mode": mode,
        "policy": policy,
        "planner": planner,
        "prefetch": bool(prefetch),
        "cull": bool(cull),
        "detail": {
            "on": bool(detail),
            "pixel_error": float(pixel_error),
            "triangles": renderer.detail.triangle_counts,
            "errors": [float(e) for e in renderer.detail.errors],
        },
        "resolution": [width, height],
        "backend": backend.name,
        "cache": {
            "size": layout.capacity,
            "format": layout.format.name,
            "bytes_per_slot": layout.bytes_per_slot,
            "bytes": layout.nbytes,
            "texture_bytes": layout.texture_bytes,
        },
        "summary": summarise(records),
        "per_frame": records,
    }
    path = stats_path or os.path.join(out, "stats.json")
    files.make_folder(os.path.dirname(os.path.abspath(path)), "--stats")  # may be a new one
    files.write_json(path, stats, indent=1)
    return stats


def summarise(records) -> dict:
    def median(name):
        values = [r[name] for r in records if r[name] is not None]
        return float(np.median(values)) if values else None

    return {
        "frames": len(records),
        "skin_ops": int(sum(r["skin_ops"] for r in records)),
        "cache_updates": int(sum(r["cache_updates"] for r in records)),
        "blended": int(sum(r["blended"] for r in records)),
        "skinned": int(sum(r["skinned"] for r in records)),
        "culled": int(sum(r["culled"] for r in records)),
        "median_cpu_ms": median("cpu_ms"),
        "median_plan_ms": median("plan_ms"),
        "median_issue_ms": median("issue_ms"),
        "median_gpu_ms": median("gpu_ms"),
    }
