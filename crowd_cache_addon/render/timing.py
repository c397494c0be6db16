"""Side-by-side frame timings in one process (for docs, the bench and the add-on's Benchmark
button, never for assertions): the one harness the bench's GPU sections (bench/gpu.py) and
`time_modes` share.

Every configuration (a `Run`) keeps its own renderer, planner and frame counter, and the runs take
turns (a few frames each, round after round), so load from other processes spreads over all of
them instead of landing on one. A frame's time runs from the agent states to `finish()` (the GPU
done); its CPU time (`frame_cpu_ms`) is the process's CPU time over the same span, every driver
thread included, which other processes on the machine barely change. `cpu_ms` is planning plus
the renderer's draw call without that wait; `own_cpu_ms` is this thread's CPU time outside every
backend call (draws, clears, uploads): on llvmpipe those run the GPU's work or wait for it, and
its threads share the cores.
"""

from __future__ import annotations

import time

import numpy as np

from ..core.lod import PIXEL_ERROR, DetailHistory
from ..core.planner import Planner
from ..core.visibility import Visibility, level_stats, needed_levels
from .cache_layout import DEFAULT_FORMAT
from .camera import frame_crowd
from .renderer import MODES, CrowdRenderer, reference_plan
from .sequence import crowd_for

# The renderer's own two set-ups (docs/benchmarks.md, "How it measures").
CONFIGURATIONS = {
    # Agents shrunk below a pixel: triangles are culled, the vertex stage is all that is left.
    "vertex-bound": {"resolution": (512, 512), "agent_scale": 1e-4},
    "full-frame": {"resolution": (512, 512), "agent_scale": 1.0},
}
FPS = 24.0  # scene frame f is time f / FPS
LOOKAHEAD = 24  # frames of future states an OPT planner sees, what a viewport can know


def median(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def ratio(a, b) -> float | None:
    return None if a is None or b is None or b == 0 else float(a / b)


class Clocked:
    """A backend whose calls' wall and thread CPU time are summed (the driver's share of a
    frame)."""

    def __init__(self, backend):
        self._backend = backend
        self.seconds = self.cpu_seconds = 0.0

    def __getattr__(self, name):
        value = getattr(self._backend, name)
        if not callable(value):
            return value

        def call(*args, **kwargs):
            start, start_cpu = time.perf_counter(), time.thread_time()
            try:
                return value(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start
                self.cpu_seconds += time.thread_time() - start_cpu

        return call


def crowd_and_camera(character, library, agents, size, agent_scale=1.0, seed=0, view="above"):
    """The render command's crowd and a camera that frames it; agent_scale < 1 then shrinks every
    agent about its own origin (the same vertex work, fewer pixels: the vertex-bound set-up)."""
    crowd = crowd_for(character, library, agents, seed)
    camera = frame_crowd(crowd.transforms, character.bounds(), size[0] / size[1], view)
    crowd.transforms[:, :, :3] *= agent_scale
    return crowd, camera


class Run:
    """One configuration: mode 'cache' (with capacity, policy, planner) or a reference mode."""

    def __init__(
        self,
        backend,
        character,
        library,
        crowd,
        camera,
        size,
        mode,
        capacity=0,
        policy="lru",
        planner="paper",
        cache_format=DEFAULT_FORMAT,
        fps=FPS,
        lookahead=LOOKAHEAD,
        cull=False,
        detail=False,
        pixel_error=PIXEL_ERROR,
    ):
        """cull: plan and draw only the agents the camera sees; detail: each agent at its level
        of detail within `pixel_error` pixels (docs/rendering.md, "Culling", "Levels of
        detail"); both off, every agent at its full mesh."""
        self.backend, self.library, self.crowd, self.camera = (
            Clocked(backend),
            library,
            crowd,
            camera,
        )
        self.mode, self.capacity, self.policy, self.planner_name = mode, capacity, policy, planner
        self.fps, self.lookahead = fps, lookahead
        self.renderer = CrowdRenderer(
            self.backend, character, library, capacity, cache_format=cache_format
        )
        self.renderer.target(*size)
        self.planner = (
            Planner(
                library.table,
                capacity,
                policy,
                planner,
                bytes_per_key=self.renderer.cache_layout.bytes_per_slot,
            )
            if mode == "cache"
            else None
        )
        self.frame = 0
        self.samples: list[dict] = []
        self.size, self.cull, self.detail, self.pixel_error = size, cull, detail, pixel_error
        self.seeing = Visibility(character, library) if cull or detail else None
        self.history = DetailHistory()

    def view(self):
        """(visible, levels) of this frame's crowd: None where culling or detail is off."""
        clip = self.camera.view_projection
        visible = self.seeing.visible(self.crowd, clip) if self.cull else None
        levels = None
        if self.detail and self.renderer.detail.count > 1:
            need = needed_levels(
                self.seeing,
                self.renderer.detail,
                self.crowd,
                clip,
                self.size,
                visible,
                self.pixel_error,
            )
            levels = self.history.levels(self.frame, need)
        return visible, levels

    def states(self, frame):
        return self.crowd.states_at(self.library.table, frame / self.fps)

    def step(self, timed: bool):
        start, start_cpu, start_process = (
            time.perf_counter(),
            time.thread_time(),
            time.process_time(),
        )
        states = self.states(self.frame)
        visible, levels = self.view()
        if self.planner is None:
            plan = reference_plan(self.library, states, self.mode, visible)
        elif self.planner.needs_future:
            future = [self.states(self.frame + i) for i in range(1, self.lookahead + 1)]
            plan = self.planner.plan(states, future, visible=visible)
        else:
            plan = self.planner.plan(states, visible=visible)
        plan_ms = (time.perf_counter() - start) * 1e3
        self.backend.seconds = self.backend.cpu_seconds = 0.0
        timing = self.renderer.draw(
            plan, self.crowd, self.camera, self.mode, visible=visible, levels=levels
        )
        driver_ms = self.backend.seconds * 1e3
        own_cpu_ms = (time.thread_time() - start_cpu - self.backend.cpu_seconds) * 1e3
        self.backend.finish()
        frame_ms = (time.perf_counter() - start) * 1e3
        frame_cpu_ms = (time.process_time() - start_process) * 1e3
        self.frame += 1
        if timed:
            s = plan.stats
            self.samples.append(
                {
                    "frame_ms": frame_ms,
                    "frame_cpu_ms": frame_cpu_ms,
                    "plan_ms": plan_ms,
                    "draw_cpu_ms": timing.cpu_ms,
                    "cpu_ms": plan_ms + timing.cpu_ms,
                    "own_cpu_ms": own_cpu_ms,
                    "driver_ms": driver_ms,
                    "skin_ops": s.skin_ops,
                    "cache_updates": s.cache_updates,
                    "skinned": s.skinned,
                    "blended": s.blended,
                    "visible": s.visible,
                    "levels": level_stats(
                        levels, visible, len(self.crowd), self.renderer.detail.count
                    )["levels"],
                }
            )

    def summary(self) -> dict:
        frame_ms = median(s["frame_ms"] for s in self.samples)
        frame_cpu_ms = median(s["frame_cpu_ms"] for s in self.samples)
        out = {
            "mode": self.mode,
            "frames_timed": len(self.samples),
            "frame_ms": frame_ms,
            "fps": ratio(1000.0, frame_ms),
            "frame_cpu_ms": frame_cpu_ms,
            "frames_per_cpu_second": ratio(1000.0, frame_cpu_ms),
        }
        for name in ("plan_ms", "draw_cpu_ms", "cpu_ms", "own_cpu_ms", "driver_ms"):
            out[name] = median(s[name] for s in self.samples)
        for name in ("skin_ops", "cache_updates", "skinned", "blended", "visible"):
            out[name] = float(np.mean([s[name] for s in self.samples])) if self.samples else None
        if self.samples:
            out["levels"] = np.mean([s["levels"] for s in self.samples], axis=0).tolist()
        out.update(cull=self.cull, detail=self.detail, pixel_error=self.pixel_error)
        layout = self.renderer.cache_layout
        out.update(cache_format=layout.format.name, cache_mib=layout.nbytes / 2**20)
        if self.mode == "cache":
            out.update(capacity=self.capacity, policy=self.policy, planner=self.planner_name)
        return out

    def picture(self, frame: int) -> np.ndarray:
        """(height, width, 3) uint8: frame `frame` as this run draws it, after the frames before
        it in its window of levels (the cache as the run left it: pictures do not depend on it)."""
        for earlier in range(frame - self.history.window + 1, frame):
            self.frame = earlier
            self.view()
        self.frame = frame
        visible, levels = self.view()
        states = self.states(frame)
        if self.planner is None:
            plan = reference_plan(self.library, states, self.mode, visible)
        else:
            future = [self.states(frame + i) for i in range(1, self.lookahead + 1)]
            plan = self.planner.plan(states, future if self.planner.needs_future else None, visible)
        image, _ = self.renderer.render(
            plan, self.crowd, self.camera, self.size, self.mode, visible=visible, levels=levels
        )
        return image[..., :3]

    def free(self):
        self.renderer.free()


def measure(runs, warm: int, rounds: int, frames_per_round: int):
    """Warm every run up, then let them take turns; returns nothing (samples stay on the runs)."""
    for run in runs:
        for _ in range(warm):
            run.step(timed=False)
    for _ in range(rounds):
        for run in runs:
            for _ in range(frames_per_round):
                run.step(timed=True)


def time_modes(
    character,
    library,
    backend,
    agents=1024,
    resolution=(128, 128),
    frames=12,
    cache_size=None,
    modes=MODES,
    view="above",
    seed=0,
    warmup=3,
    agent_scale=1.0,
) -> dict:
    """Each draw mode as a Run of its own, taking turns one frame at a time; the cache (default:
    every key) is warmed up before timing starts. Medians per mode in `frame_ms` and
    `own_cpu_ms`, every figure of each run in `runs`."""
    cache_size = library.table.key_count if cache_size is None else int(cache_size)
    crowd, camera = crowd_and_camera(
        character, library, agents, resolution, agent_scale, seed, view
    )
    runs = {
        mode: Run(
            backend,
            character,
            library,
            crowd,
            camera,
            resolution,
            mode,
            cache_size if mode == "cache" else 0,
        )
        for mode in modes
    }
    try:
        measure(list(runs.values()), warmup, rounds=frames, frames_per_round=1)
        summaries = {mode: run.summary() for mode, run in runs.items()}
    finally:
        for run in runs.values():
            run.free()
    result = {
        "agents": agents,
        "resolution": list(resolution),
        "agent_scale": agent_scale,
        "cache_size": cache_size,
        "vertices": character.vertex_count,
        "frames": frames,
        "backend": backend.name,
        "frame_ms": {mode: s["frame_ms"] for mode, s in summaries.items()},
        "own_cpu_ms": {mode: s["own_cpu_ms"] for mode, s in summaries.items()},
        "runs": summaries,
    }
    if "cache" in modes and "skin" in modes:
        result["skin_over_cache"] = ratio(result["frame_ms"]["skin"], result["frame_ms"]["cache"])
    return result
