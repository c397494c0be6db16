"""The `lod` section: frustum culling and levels of detail against neither, side by side, on
moderngl (llvmpipe here), full frame; and their CPU cost at 100,000 agents (no GPU).

A wide crowd (the render command's grid, spread `spread` times wider) through two cameras: an
eye-level one standing inside it (render.camera.inside_crowd: most agents far away or off
screen) and the paper's overview (the render command's `above` view, every agent in the
picture). Per camera, every agent at its full mesh ('full') and culled with each agent at its
level of detail for each pixel error bound, taking turns frame by frame (render/timing.py); then
one frame of each drawn again and compared with 'full' pixel by pixel (the share of pixels whose
largest channel differs by more than 8/255, and by more than 2/255), the pictures kept for the
docs (`keep`: a folder for them, else none; `lod_<camera>.png` puts 'full', the largest bound's
and the pixels that differ side by side).
"""

from __future__ import annotations

import os
import time

import numpy as np

from ..core import lod
from ..core.crowd import scatter
from ..core.planner import Planner
from ..core.visibility import Visibility, needed_levels
from ..render.camera import frame_crowd, inside_crowd
from ..render.sequence import _spacing
from ..render.timing import Run, measure, median, ratio

CAMERAS = ("eye", "overview")


def _crowd(character, library, agents, spread, seed=0):
    return scatter(
        library.table,
        agents,
        seed=seed,
        spacing=spread * _spacing(character),
        speed_range=(0.8, 1.25),
    )


def _camera(name, crowd, character, size):
    aspect = size[0] / size[1]
    if name == "eye":
        return inside_crowd(crowd.transforms, character.bounds(), aspect)
    return frame_crowd(crowd.transforms, character.bounds(), aspect, "above")


def differing(a: np.ndarray, b: np.ndarray, threshold: int) -> float:
    """The share of pixels whose largest channel differs by more than threshold / 255."""
    return float((np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2) > threshold).mean())


def side_by_side(full: np.ndarray, chosen: np.ndarray) -> np.ndarray:
    """One picture for the docs: `full` | `chosen` | where they differ by more than 8/255 (red
    over a dimmed `full`), a 4-pixel gap between them."""
    differ = np.abs(full.astype(np.int16) - chosen.astype(np.int16)).max(axis=2) > 8
    marked = (full * 0.35 + 90).astype(np.uint8)
    marked[differ] = (230, 40, 40)
    gap = np.full((full.shape[0], 4, 3), 255, np.uint8)
    return np.concatenate([full, gap, chosen, gap, marked], axis=1)


def cpu_cost(character, library, detail, agents, size, frames, spread, seed=0) -> dict:
    """Median ms per frame of culling, the choice of level (with its hysteresis) and planning at
    `agents` agents through the eye-level camera, each on its own (thread CPU time)."""
    crowd = _crowd(character, library, agents, spread, seed)
    camera = _camera("eye", crowd, character, size)
    clip = camera.view_projection
    seeing, history = Visibility(character, library), lod.DetailHistory()
    planner = Planner(library.table, 64)
    seeing.visible(crowd, clip)  # the action boxes, once
    parts = {"cull_ms": [], "levels_ms": [], "plan_ms": []}
    for frame in range(frames):
        moved = crowd.transforms.copy()  # a crowd that moves brings new arrays every frame
        moved[:, 0, 3] += 0.01 * frame
        crowd.transforms = moved
        t0 = time.thread_time()
        visible = seeing.visible(crowd, clip)
        t1 = time.thread_time()
        need = needed_levels(seeing, detail, crowd, clip, size, visible)
        history.levels(frame, need)
        t2 = time.thread_time()
        planner.plan(crowd.states_at(library.table, frame / 24.0), visible=visible)
        t3 = time.thread_time()
        for name, value in zip(parts, (t1 - t0, t2 - t1, t3 - t2)):
            parts[name].append(value * 1e3)
    out = {name: median(values) for name, values in parts.items()}
    out["total_ms"] = median(np.sum([parts[name] for name in parts], axis=0))
    out.update(agents=agents, visible=int(np.count_nonzero(visible)))
    return out


def lod_section(params: dict) -> dict:
    from .. import api
    from ..render import make_backend
    from ..render.png import write_png

    character, library = api.load_character(params.get("character", "demo"))
    size = tuple(params["resolution"])
    backend = make_backend("moderngl")
    detail = character.detail or lod.full_mesh(character.triangles, character.vertex_count)
    out = {
        "agents": params["agents"],
        "resolution": list(size),
        "spread": params["spread"],
        "cache_size": params["cache_size"],
        "levels": {
            "triangles": detail.triangle_counts,
            "vertices": detail.prefixes,
            "errors": [float(e) for e in detail.errors],
        },
        "gl": backend.driver_info(),
        "cameras": {},
    }
    keep = params.get("keep")
    try:
        for name in params["cameras"]:
            crowd = _crowd(character, library, params["agents"], params["spread"])
            camera = _camera(name, crowd, character, size)

            def run(crowd=crowd, camera=camera, **options):
                return Run(
                    backend,
                    character,
                    library,
                    crowd,
                    camera,
                    size,
                    "cache",
                    params["cache_size"],
                    **options,
                )

            runs = {"full": run()}
            runs["culled"] = run(cull=True)
            for bound in params["pixel_errors"]:
                runs[f"lod {bound:g} px"] = run(cull=True, detail=True, pixel_error=bound)
            measure(list(runs.values()), params["warm"], params["rounds"], 1)
            summaries = {key: r.summary() for key, r in runs.items()}
            frame = params["warm"] + params["rounds"]  # a frame none of them has drawn
            pictures = {key: r.picture(frame) for key, r in runs.items()}
            full_ms = summaries["full"]["frame_ms"]
            for key, summary in summaries.items():
                summary["speedup"] = ratio(full_ms, summary["frame_ms"])
                summary["differing_8"] = differing(pictures[key], pictures["full"], 8)
                summary["differing_2"] = differing(pictures[key], pictures["full"], 2)
                if keep:
                    label = key.replace(" ", "_")
                    write_png(os.path.join(keep, f"lod_{name}_{label}.png"), pictures[key])
            if keep:
                shown = f"lod {params['pixel_errors'][-1]:g} px"
                both = side_by_side(pictures["full"], pictures[shown])
                write_png(os.path.join(keep, f"lod_{name}.png"), both)
            out["cameras"][name] = summaries
            for r in runs.values():
                r.free()
    finally:
        backend.close()
    out["cpu"] = cpu_cost(
        character,
        library,
        detail,
        params["cpu_agents"],
        size,
        params["cpu_frames"],
        params["spread"],
    )
    return out


SECTIONS = {"lod": lod_section}
