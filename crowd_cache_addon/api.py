"""The public entry points: load, verify and export a character, render frames headless.

The command line, the bench, tests and the add-on's crowd service (ui/crowds.py) call these.

Each section belongs to one layer; functions import bpy lazily, so importing this module from the
command line costs nothing and needs no Blender.
"""

from __future__ import annotations

from .core.animation import DEFAULT_RATE
from .core.files import signals_held

# =================================================================================================
# Characters: load, verify, export the animation texture (blender/extract.py, docs/characters.md)
# =================================================================================================

VERIFY_THRESHOLD = 1e-4  # largest keyframe error allowed, as a fraction of the bbox diagonal


def input_files(source: str) -> list[str]:
    """The files `source` is made of (none for 'demo'), after refusing one that cannot be read;
    outputs are checked against them so that none overwrites an input."""
    from .core import files

    if source == "demo":
        return []
    files.check_input(source)
    return files.input_files(source)


def load_character(
    source: str,
    armature: str | None = None,
    rate: float = DEFAULT_RATE,
    actions: list[str] | None = None,
    rates: dict[str, float] | None = None,
    loops: dict[str, bool] | None = None,
    motions: dict[str, str] | None = None,
):
    """(Character, AnimationLibrary) of `source`: "demo", a .blend (its current scene), or a
    .glb/.gltf/.fbx imported with Blender's own importer.

    Loading REPLACES the current Blender file (the demo is built in a new empty file): call it
    from the command line or tests, or use blender.extract.extract() on a file you must keep.
    `armature` picks one character when the file holds several. Keyframes per second of each
    action: rates[name], else rates["*"], else the action's "crowd_cache_rate" property, else
    `rate`. `actions` (names) defaults to every action of the armature (the demo's, in order).
    loops[name] (or loops["*"]) says whether an action loops, overriding its crowd_cache_loop
    property and the detection; motions[name] its root motion mode (docs/characters.md).
    """
    input_files(source)  # refused before Blender starts
    with signals_held():  # Blender starts here: an interrupt waits for the end of its start-up
        from .blender import extract, sources

    scene = sources.open_source(source)
    rig = extract.find_armature(scene, armature)
    return extract.extract(
        rig,
        rate=rate,
        actions=actions or sources.default_actions(source),
        rates=rates,
        motions=motions,
        loops=loops,
    )


def verify_character(
    source: str,
    armature: str | None = None,
    rate: float = DEFAULT_RATE,
    actions: list[str] | None = None,
    rates: dict[str, float] | None = None,
) -> dict:
    """Reference skinning against Blender's own deformed mesh, at every keyframe of every action
    and half-way between keyframes; errors are fractions of the rest bbox diagonal. Loads
    `source` like load_character (replacing the current file). What the crowd leaves out is left
    out on the Blender side too: shape keys are pinned to their basis and the modifiers after the
    Armature modifier turned off (`shape_keys_left_out`, `modifiers_left_out`)."""
    import numpy as np

    input_files(source)  # refused before Blender starts
    with signals_held():
        from .blender import extract, sampling, snapshot, sources
    from .core import skinning

    scene = sources.open_source(source)
    rig_object = extract.find_armature(scene, armature)
    report = {
        "source": source,
        "armature": rig_object.name,
        "threshold": VERIFY_THRESHOLD,
        "actions": [],
    }
    with snapshot.preserved():
        rig = extract.Rig(rig_object)
        character = rig.character()
        samplings = rig.samplings(rate, actions or sources.default_actions(source), rates)
        pinned = extract.pin_shape_keys(rig.parts)
        left_out = extract.leave_out_after(rig.parts)
        diagonal = character.diagonal
        for action_sampling in samplings:
            blender = []  # Blender's own deformed vertices at each keyframe
            m, blocks = rig.sample(
                action_sampling,
                lambda _k, dg, out=blender: out.append(extract.deformed_positions(rig.parts, dg)),
            )
            reference = [
                skinning.skin(character, m[k], None if blocks is None else blocks[k])[0]
                for k in range(len(m))
            ]
            errors = [np.linalg.norm(r - b, axis=1).max() for r, b in zip(reference, blender)]
            halfway = []  # what blending two keyframes misses of the pose between them
            for k in range(len(action_sampling.frames) - 1):
                sampling.go_to(
                    scene, 0.5 * (action_sampling.frames[k] + action_sampling.frames[k + 1])
                )
                mixed = 0.5 * (reference[k] + reference[k + 1])
                halfway.append(
                    np.linalg.norm(mixed - extract.deformed_positions(rig.parts), axis=1).max()
                )
            report["actions"].append(
                {
                    "name": action_sampling.action.name,
                    "keyframes": len(action_sampling.frames),
                    "rate": action_sampling.rate,
                    "duration": action_sampling.duration,
                    "keyframes_checked": len(errors),
                    "vertices": character.vertex_count,
                    "max_error": float(max(errors) / diagonal),
                    "halfway_max_deviation": float(max(halfway) / diagonal),
                }
            )
        character.warnings += extract.watch_before(rig, samplings)
    report.update(
        {
            "vertices": character.vertex_count,
            "bones": character.bone_count,
            "diagonal": diagonal,
            "warnings": list(character.warnings),
            "shape_keys_left_out": pinned,
            "modifiers_left_out": left_out,
            "max_error": max(a["max_error"] for a in report["actions"]),
            "passed": all(a["max_error"] <= VERIFY_THRESHOLD for a in report["actions"]),
        }
    )
    return report


def export_texture(
    source: str,
    out: str,
    armature: str | None = None,
    rate: float = DEFAULT_RATE,
    actions: list[str] | None = None,
    rates: dict[str, float] | None = None,
) -> dict:
    """Write the animation texture of `source` to `out` (.exr, float32) and its layout beside it
    (.json, docs/animation-texture.md). Loads like load_character. Returns a summary. Both paths
    are checked before anything is loaded; the two files appear together or not at all."""
    layout_path = check_texture_outputs(out, input_files(source))
    character, library = load_character(source, armature, rate, actions, rates)
    description = write_animation_texture(character, library, out, layout_path)
    return {
        "image": out,
        "layout": layout_path,
        "width": description["width"],
        "height": description["height"],
        "texture_bytes": description["texture_bytes"],
        "actions": len(library.actions),
        "bones": len(library.bone_names),
    }


def check_texture_outputs(out: str, inputs=(), option: str = "--out") -> str:
    """Refuse an animation texture path (NAME.exr) or its layout (NAME.json) that cannot be
    written, before any work; returns the layout's path."""
    import os

    from .core import files
    from .core.errors import SpecError

    name = os.path.basename(str(out))
    if not name.lower().endswith(".exr"):
        raise SpecError(f"{option}: '{out}' must end in .exr")
    if name.lower() == ".exr":
        raise SpecError(f"{option}: '{out}' needs a name before .exr")
    layout_path = os.path.splitext(out)[0] + ".json"
    files.check_output_file(out, option, inputs)
    files.check_output_file(layout_path, f"{option} (its layout)", inputs)
    return layout_path


def write_animation_texture(character, library, out: str, layout_path: str) -> dict:
    """Write `library`'s animation texture to `out` (.exr) and its layout to `layout_path`
    (.json), together or not at all (core/files.atomic_paths); returns the layout."""
    import json
    import os

    from .blender.exr import write_exr
    from .core import export_format, files, texture

    texels = texture.animation_texture(library)  # refuses layouts over the GPU limits
    description = export_format.describe(library, os.path.basename(out), character)
    files.make_folder(os.path.dirname(os.path.abspath(out)), "--out")
    with files.atomic_paths([out, layout_path]) as (image_temporary, layout_temporary):
        write_exr(image_temporary, export_format.stacked(texels), name=out)
        with open(layout_temporary, "w", encoding="utf-8") as f:
            json.dump(description, f, indent=1)
    return description


# --- end of the characters section ---------------------------------------------------------------


# =================================================================================================
# Rendering: a crowd's frames to PNG + stats.json (render/, docs/rendering.md)
# =================================================================================================


def render_frames(
    source: str,
    out: str,
    backend: str = "moderngl",
    agents: int = 1024,
    frames: tuple[int, int] = (1, 48),
    cache_size: int = 64,
    policy: str = "lru",
    planner: str = "paper",
    mode: str = "cache",
    resolution: tuple[int, int] = (960, 540),
    seed: int = 0,
    fps: float = 24.0,
    view: str = "above",
    colour: str = "material",
    stats_path: str | None = None,
    progress=None,
    character_options: dict | None = None,
    prefetch: bool = False,
    cache_format: str | None = None,
    cull: bool = True,
    detail: bool = True,
    pixel_error: float = 1.0,
) -> dict:
    """Render frames START..END (inclusive) of a scattered crowd of `source` ('demo' or a file) into
    out/frame_NNNN.png and out/stats.json (or `stats_path`); returns the stats. Every option,
    output path and GPU limit is checked before anything is loaded, created or written
    (docs/limits.md)."""
    import os

    from .core import files, limits
    from .core.errors import SpecError
    from .render import make_backend
    from .render.cache_layout import DEFAULT_FORMAT, FORMATS
    from .render.limits import check_agents, check_picture
    from .render.sequence import check_frame_outputs, check_options, render_sequence

    check_options(
        agents,
        frames,
        cache_size,
        policy,
        planner,
        mode,
        resolution,
        view,
        colour,
        fps,
        seed,
        backend,
    )
    limits.check_number("--lod-error", pixel_error, *limits.LOD_ERROR_RANGE)
    cache_format = cache_format or DEFAULT_FORMAT
    if cache_format not in FORMATS:
        raise SpecError(
            f"--cache-format: unknown '{cache_format}', choose one of {', '.join(FORMATS)}"
        )
    inputs = input_files(source)
    files.check_output_folder(out, "--out")
    if stats_path is None:
        files.check_output_file(os.path.join(out, "stats.json"), "--out", inputs)
    else:
        files.check_output_file(stats_path, "--stats", inputs)
    check_frame_outputs(out, frames, inputs, stats_path)
    gpu = make_backend(backend)  # first: its limits decide what can be drawn at all
    try:
        check_agents(agents, gpu.max_texture_size, "--agents")
        check_picture(*resolution, gpu.max_target_size)
        character, library = load_character(source, **(character_options or {}))
        return render_sequence(
            character,
            library,
            gpu,
            out,
            agents,
            frames,
            cache_size,
            policy,
            planner,
            mode,
            resolution,
            seed,
            fps,
            view,
            colour,
            stats_path,
            progress,
            source,
            prefetch=prefetch,
            cache_format=cache_format,
            cull=cull,
            detail=detail,
            pixel_error=pixel_error,
        )
    finally:
        gpu.close()


def render_street(
    source: str,
    out: str,
    backend: str = "moderngl",
    agents: int = 256,
    frames: tuple[int, int] = (1, 48),
    cache_size: int = 64,
    resolution: tuple[int, int] = (960, 540),
    view: str = "eye",
    fps: float = 24.0,
    progress=None,
) -> dict:
    """Render agents following points round a circular street (core/locomotion.street), their
    speeds drifting between standing and a run; each plays by its speed (speed ranges from the
    library: the in-place 'idle' action when slow, then each travelling action by its speed) at
    playback speed = speed / stride speed. Writes out/frame_NNNN.png and out/stats.json; returns
    the stats, with the feet's stance slide (core/foot_slide.py) added."""
    import numpy as np

    from .core import files, foot_slide, locomotion
    from .render import make_backend
    from .render.limits import check_agents, check_picture
    from .render.sequence import check_frame_outputs, check_options, render_sequence

    check_options(
        agents,
        frames,
        cache_size,
        "lru",
        "paper",
        "cache",
        resolution,
        view,
        "action",
        fps,
        0,
        backend,
    )
    files.check_output_folder(out, "--out")
    check_frame_outputs(out, frames, input_files(source))
    gpu = make_backend(backend)  # first: its limits decide what can be drawn at all
    try:
        check_agents(agents, gpu.max_texture_size, "--agents")
        check_picture(*resolution, gpu.max_target_size)
        character, library = load_character(source)
        names = [a.name for a in library.actions]
        still = names.index("idle") if "idle" in names else None
        settings = locomotion.FollowSettings(
            fps=fps,
            start_frame=frames[0],
            speed_ranges=locomotion.speed_ranges_for(library.speeds, still),
        )
        fastest = float(library.speeds.max())
        track = locomotion.street(agents, 0.0, 1.2 * fastest, radius=10.0, lanes=6, fps=fps)
        followers = locomotion.Followers(
            library.table, library.speeds, library.directions, track, settings
        )
        stats = render_sequence(
            character,
            library,
            gpu,
            out,
            agents,
            frames,
            cache_size,
            "lru",
            "paper",
            "cache",
            resolution,
            0,
            fps,
            view,
            "action",
            None,
            progress,
            source,
            crowd_at=followers.at,
        )
    finally:
        gpu.close()
    numbers = list(range(frames[0], frames[1] + 1))
    crowds = [followers.at(f) for f in numbers]
    feet = sorted({b for m in library.motions if m.travels for b in m.feet})
    positions, standing = foot_slide.foot_positions(
        library, character.inverse_bind, crowds, [f / fps for f in numbers], feet
    )
    travels = np.array([m.travels for m in library.motions])
    walking = np.array([travels[c.action] for c in crowds])  # (frames, agents): not idling
    stats["foot_slide"] = foot_slide.slide(positions, standing & walking[:, :, None], fps)
    stats["actions"] = {name: int(np.sum(crowds[-1].action == i)) for i, name in enumerate(names)}
    return stats


# --- end of the rendering section ----------------------------------------------------------------
