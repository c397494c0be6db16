"""The viewport entry point: plan (and render) every crowd of the scene, once per scene frame.

`draw_crowds(context, camera=None)` is what the SpaceView3D POST_VIEW draw handler calls, and what
headless tests call inside an offscreen buffer (passing a render.camera.Camera). It resolves crowds
from the scene's settings on every call (no Blender data is kept between calls), computes one plan
per crowd per scene frame (redraws and other viewports in the same frame reuse it, as the keyframe
cache is a per-frame decision), hands it to the renderer, and never raises: a crowd that fails
shows its one-line error in the panel and is skipped, and unexpected exceptions are counted for
tests (state.counters["callback_errors"]). With no 3D view and no camera (background mode,
scripts) crowds are planned and their statistics kept, but nothing touches the GPU.
"""

from __future__ import annotations

import time

import bpy
import numpy as np

from ..core import forecast, lod
from ..core.errors import CrowdCacheError
from ..core.visibility import Visibility, culling_stats, level_stats, needed_levels
from . import crowds, handlers, sources, state
from .validate import crowd_problem

scene_seconds = sources.scene_seconds
agents_key = sources.agents_key


def planner_key(crowd_settings) -> tuple:
    return (
        crowd_settings.cache_size,
        crowd_settings.policy,
        crowd_settings.lookahead,
        crowd_settings.planner,
        crowd_settings.prefetch,
    )


def crowd_for_frame(context, crowd_settings, rt, frame=None):
    """The crowd's agents at the scene's current frame (or `frame`): sources.crowd_at."""
    return sources.crowd_at(context, crowd_settings, rt, frame)


def ensure_planner(crowd_settings, rt):
    key = planner_key(crowd_settings)
    if rt.planner is None or rt.planner_key != key:
        rt.planner = crowds.make_planner(crowd_settings, rt.library, rt.character)
        rt.planner_key = key
        rt.free_gpu()  # the GPU cache must start as empty as the new planner's
        rt.plan = rt.frame = None
    return rt.planner


def view_clip(context, camera=None):
    """The clip matrix (projection @ view) of the view being drawn: `camera`'s, else the 3D view
    region's; None where there is neither."""
    if camera is not None:
        return np.asarray(camera.view_projection, dtype=np.float64)
    region_data = getattr(context, "region_data", None)
    if region_data is None:
        return None
    return np.array(region_data.perspective_matrix, dtype=np.float64)


def visible_agents(crowd_settings, rt, crowd, clip):
    """(N,) bool, the agents of `crowd` the view of clip matrix `clip` sees (core/visibility.py);
    None (every agent) when culling is off or there is no view. Kept while the crowd and the view
    stay: a redraw of the same frame and view gives the same mask, and uploads nothing."""
    if clip is None or not crowd_settings.cull:
        return None
    view = clip.tobytes()
    if rt.visible is None or rt.visible_key[0] is not crowd or rt.visible_key[1] != view:
        rt.visible = seeing(rt).visible(crowd, clip)
        rt.visible_key = (crowd, view)  # the crowd itself: its id could be a freed one's
    return rt.visible


def seeing(rt) -> Visibility:
    """The crowd's Visibility (its action boxes), made again for a new character."""
    if rt.visibility is None or rt.visibility.character is not rt.character:
        rt.visibility = Visibility(rt.character, rt.library)
        rt.detail_history = lod.DetailHistory()
    return rt.visibility


def detail_levels(crowd_settings, rt, crowd, clip, size, visible, frame):
    """(N,) the level of detail each agent draws in a view of clip matrix `clip` drawing `size`
    pixels (core/lod.py), the finest it needed over the last frames drawn; None (every agent at
    its full mesh) when detail is off, there is no view, or the character has one level."""
    detail = rt.character.detail if rt.character is not None else None
    if clip is None or size is None or not crowd_settings.lod or detail is None:
        return None
    if detail.count == 1:
        return None
    # Kept while the crowd, the view and the bound stay: a redraw gives the same levels (the
    # same array), so it uploads nothing.
    key = (clip.tobytes(), tuple(size), frame, float(crowd_settings.lod_error))
    if rt.levels is None or rt.levels_key[0] is not crowd or rt.levels_key[1:] != key:
        error = float(crowd_settings.lod_error)
        need = needed_levels(seeing(rt), detail, crowd, clip, size, visible, error)
        rt.levels = rt.detail_history.levels(frame, need)
        rt.levels_key = (crowd, *key)
    return rt.levels


def plan_frame(context, scene, crowd_settings, rt, planner, clip=None):
    """The FramePlan of the scene's current frame, computed once per frame; its bins count the
    agents the view of clip matrix `clip` sees (None: every agent)."""
    frame = scene.frame_current + scene.frame_subframe
    if rt.agents_key != agents_key(crowd_settings):  # a settings change shows on the next redraw
        rt.plan = None
    if rt.plan is not None and rt.frame == frame and rt.plan_cull == crowd_settings.cull:
        return rt.plan, rt.plan_crowd
    crowd = crowd_for_frame(context, crowd_settings, rt, frame)
    table = rt.library.table
    seconds = scene_seconds(scene, frame)
    future = None
    if planner.needs_future:
        step = scene_seconds(scene, 1.0)
        future = [
            crowd.states_at(table, seconds + i * step)
            for i in range(1, crowd_settings.lookahead + 1)
        ]
    states = crowd.states_at(table, seconds)
    visible = visible_agents(crowd_settings, rt, crowd, clip)
    rt.plan = planner.plan(states, future, visible=visible)
    rt.dispersion = forecast.dispersion(table, states)  # how far from the forecast's crowd
    rt.frame, rt.plan_crowd, rt.plan_cull = frame, crowd, crowd_settings.cull
    state.counters["plans"] += 1
    _tag_sidebar(
        context
    )  # new statistics: the Crowd tab shows them (once per frame, not per redraw)
    return rt.plan, crowd


def _level_count(rt) -> int:
    detail = rt.character.detail if rt.character is not None else None
    return 1 if detail is None else detail.count


def _tag_sidebar(context):
    area = getattr(context, "area", None)
    if area is not None and area.type == "VIEW_3D":
        for region in area.regions:
            if region.type == "UI":
                region.tag_redraw()


def plan_and_draw(context, scene, crowd_settings, rt, camera=None) -> bool:
    """One crowd: check its settings, ask for a rebuild when they changed, plan the scene frame
    (once per frame) and draw it where there is a view or a camera. True when it went through."""
    problem = crowd_problem(scene, crowd_settings)
    if problem:
        rt.error = problem
        return False
    if rt.dirty or rt.extract_key != crowds.extract_key(crowd_settings):
        rt.dirty, rt.error, rt.stats = True, "", {}
        handlers.schedule_rebuild()
        return False
    if rt.library is None:  # the last build failed: its error stays until the settings change
        return False
    start = time.perf_counter()
    drawn = camera is not None or getattr(context, "region_data", None) is not None
    planner = ensure_planner(crowd_settings, rt)
    if not drawn and rt.renderer is not None:
        # A plan that is not drawn bakes nothing, yet the planner will count its keys as cached:
        # let the GPU cache go, so the next drawn frame starts both afresh.
        rt.free_gpu()
    if drawn and rt.renderer is None:
        rt.renderer = crowds.new_viewport_renderer(crowd_settings, rt)
        planner.reset()  # a new GPU cache is empty, so the planner's must be too
        rt.plan = None
    clip = view_clip(context, camera) if drawn else None
    plan, crowd = plan_frame(context, scene, crowd_settings, rt, planner, clip)
    # This view's own mask: another viewport of the same frame sees other agents, drawn from the
    # frame's one plan (blended where their keys are cached, else skinned).
    visible = visible_agents(crowd_settings, rt, crowd, clip)
    levels = None
    if drawn:
        size = crowds.drawing_size()
        frame = scene.frame_current + scene.frame_subframe
        levels = detail_levels(crowd_settings, rt, crowd, clip, size, visible, frame)
        try:
            crowds.render_plan(crowd_settings, rt, plan, crowd, camera, visible, levels)
        except Exception:
            # The bakes may not have happened: drop the GPU cache (and with it, on the next draw,
            # the planner's state) rather than blend keys that were never baked.
            rt.free_gpu()
            rt.plan = None
            raise
    rt.stats = dict(
        plan.stats.as_dict(),
        **culling_stats(visible, len(crowd)),
        **level_stats(levels, visible, len(crowd), _level_count(rt)),
        agents=len(crowd),
        drawn=drawn,
        ms=(time.perf_counter() - start) * 1000.0,
        dispersion=rt.dispersion,
    )
    rt.error = ""
    return True


def draw_crowds(context, camera=None) -> int:
    """Plan and draw every shown crowd of the context's scene; returns how many went through
    without a problem (planned, and drawn where there is a view or a camera)."""
    state.counters["draw_calls"] += 1
    scene = getattr(context, "scene", None)
    scene_settings = getattr(scene, "crowd_cache", None)
    if scene_settings is None:  # no scene (a file is loading) or the add-on is going away
        return 0
    crowds = list(scene_settings.crowds)
    state.forget_others(scene, crowds)
    drawn = 0
    for crowd_settings in crowds:
        if not crowd_settings.enabled:
            continue
        rt = state.runtime(scene, crowd_settings)
        try:
            drawn += plan_and_draw(context, scene, crowd_settings, rt, camera)
        except CrowdCacheError as error:
            rt.error = str(error)
        except Exception as error:  # a bug of ours: never let it out of a draw callback
            rt.error = state.internal_error(error)
            state.record_callback_error(rt.error)
    return drawn


def crowd_cache_draw_callback():
    """What Blender calls: draw_crowds with the current context, nothing ever raised."""
    try:
        draw_crowds(bpy.context)
    except Exception as error:
        state.record_callback_error(f"{type(error).__name__}: {error}")
