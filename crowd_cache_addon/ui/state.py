"""The add-on's runtime memory: per-crowd derived data, statistics and errors, never saved.

Everything here is keyed by plain strings (scene name, crowd uid) and holds numpy data, planner
objects and renderer objects only: no bpy.types.ID or other RNA reference, since undo and file
load invalidate those. Blender data is looked up again on every draw.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

PLACEHOLDER = "–"


@dataclass
class CrowdRuntime:
    extract_key: tuple = ()  # what the character was extracted from; another: extract again
    character: Any = None  # core.character.Character
    library: Any = None  # core.character.AnimationLibrary
    scatter_crowd: Any = None  # core.crowd.Crowd of a scatter source (points are read per frame)
    agents_key: tuple = ()  # the agent settings of the latest agents (draw_handler.agents_key)
    followers: Any = None  # core.locomotion.Followers of a point source (its phase integral)
    followers_key: tuple = ()
    planner: Any = None  # core.planner.Planner
    planner_key: tuple = ()
    renderer: Any = None  # render-side object owning this crowd's GPU data (has .free())
    dirty: bool = True
    frame: Any = None  # the scene frame the current plan is for
    plan: Any = None
    plan_cull: bool = True  # the crowd's Cull setting the plan was made with
    plan_crowd: Any = None  # the core.crowd.Crowd the plan was made for
    error: str = ""  # one line for the panel; the crowd is skipped while it is set
    stats: dict = field(default_factory=dict)  # the last frame's figures, for the panel
    suggestion: tuple = ()  # (settings key, cache size) from crowds.suggested_cache_size
    dispersion: float = 1.0  # core.forecast.dispersion of the last planned frame
    visibility: Any = None  # core.visibility.Visibility of the character (its action boxes)
    visible_key: tuple = ()  # (crowd, clip matrix bytes) the mask `visible` is for
    visible: Any = None  # (N,) bool: the agents the last view drawn sees; None: all of them
    detail_history: Any = None  # core.lod.DetailHistory: the levels agents needed, hysteresis
    levels_key: tuple = ()  # (crowd, view, size, frame, bound) the levels are for
    levels: Any = None  # (N,) the level of detail each agent drew in the last view

    def free_gpu(self):
        renderer, self.renderer = self.renderer, None
        if renderer is not None:
            renderer.free()


_runtimes: dict[tuple[str, str], CrowdRuntime] = {}
counters = {"draw_calls": 0, "callback_errors": 0, "rebuilds": 0, "plans": 0}
last_callback_error = ""


def runtime_key(scene, crowd_settings) -> tuple[str, str]:
    """Which runtime belongs to a crowd's settings: its scene and its stable uid."""
    return scene.name, crowd_settings.uid or crowd_settings.name


def runtime(scene, crowd_settings) -> CrowdRuntime:
    return _runtimes.setdefault(runtime_key(scene, crowd_settings), CrowdRuntime())


def peek(scene, crowd_settings) -> CrowdRuntime | None:
    """The runtime of a crowd if one exists; creates nothing (for panels)."""
    return _runtimes.get(runtime_key(scene, crowd_settings))


def all_runtimes():
    return list(_runtimes.values())


def forget_others(scene, crowds):
    """Drop the runtimes of `scene` whose crowd is gone (removed, or undone), GPU data first."""
    live = {runtime_key(scene, crowd_settings) for crowd_settings in crowds}
    for key in [k for k in _runtimes if k[0] == scene.name and k not in live]:
        _runtimes.pop(key).free_gpu()


def free_gpu():
    for rt in _runtimes.values():
        rt.free_gpu()


def forget_followers():
    """The points' phase integrals start again (their probe scene went away)."""
    for rt in _runtimes.values():
        rt.followers, rt.followers_key = None, ()


def mark_dirty():
    """Derived data may no longer match the file (load, undo): rebuild it on the next draw."""
    for rt in _runtimes.values():
        rt.dirty = True
        rt.plan = rt.frame = None


def internal_error(error: Exception) -> str:
    """A bug of ours as one line, for a panel or an operator report."""
    return f"Internal error: {type(error).__name__}: {' '.join(str(error).split())}"


def record_callback_error(message: str):
    global last_callback_error
    counters["callback_errors"] += 1
    last_callback_error = message


def forget_all():
    """A new file is coming: nothing derived from the old one is of use (GPU data first)."""
    free_gpu()
    _runtimes.clear()


def reset():
    """Forget everything (unregister), counters included."""
    global last_callback_error
    forget_all()
    for name in counters:
        counters[name] = 0
    last_callback_error = ""
