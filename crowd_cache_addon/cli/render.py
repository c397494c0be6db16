"""`render INPUT ...`: frames rendered headless to DIR/frame_NNNN.png and stats.json.

A .blend with crowds is a saved shot: its set, its shown crowds with their own settings, through
its camera (or --camera), over its frame range (or --frames) on its frame step, at its resolution
and fps (docs/rendering.md, "Shots"); the options that make a crowd are refused there. Any other
input ('demo', a character file, a .blend without crowds) renders a scattered crowd of its
character from those options. Frame ranges are inclusive, as in Blender. Bad values, an output
path that cannot be written, a crowd or cache the GPU cannot hold or no GPU at all are one line
on stderr and exit 2 (by __main__), before any frame is drawn and with nothing written to DIR;
output paths are checked before Blender starts.
"""

import os
import sys

from ..core.errors import SpecError
from . import results
from .options import (
    add_character_arguments,
    add_picture_arguments,
    apply_defaults,
    character_options,
    defer_defaults,
    given_options,
    option_name,
    parse_frames,
    parse_resolution,
)

# The options that make a crowd of the command line's own; given with a saved shot they are
# refused (its crowds have their own settings), so they are told apart from their defaults.
CROWD_OPTIONS = (
    "agents",
    "cache_size",
    "policy",
    "planner",
    "mode",
    "backend",
    "resolution",
    "view",
    "seed",
    "fps",
    "colour",
    "rate",
    "actions",
    "armature",
    "no_cull",
    "no_lod",
    "lod_error",
)
SHOT_OPTIONS = ("camera", "movie")  # for a saved shot only
DEFAULT_FRAMES = (1, 48)


def add_arguments(parser):
    add_character_arguments(parser)
    parser.add_argument(
        "--agents",
        type=int,
        default=1024,
        help="number of agents (default 1024; at most what the GPU's textures hold, "
        "docs/limits.md)",
    )
    parser.add_argument(
        "--frames",
        default=None,
        help="START:END, inclusive, or one frame N; Blender's frame range (default 1:48; a saved "
        "shot: its own range, on its frame step)",
    )
    parser.add_argument(
        "--cache-size", type=int, default=64, help="keyframe cache slots (default 64)"
    )
    parser.add_argument("--policy", default="lru", help="lru, nfu, clock or opt (default lru)")
    parser.add_argument("--planner", default="paper", help="paper or coherent (default paper)")
    parser.add_argument(
        "--prefetch",
        action="store_true",
        help="fill empty cache slots ahead of need with the other keys of the actions in use",
    )
    parser.add_argument(
        "--no-cull",
        action="store_true",
        help="plan and draw every agent, also those the camera does not see (culling is on by "
        "default and never changes the picture)",
    )
    parser.add_argument(
        "--no-lod",
        action="store_true",
        help="every agent draws the full mesh (by default each draws the coarsest level of "
        "detail whose error stays within --lod-error pixels)",
    )
    parser.add_argument(
        "--lod-error",
        type=float,
        default=1.0,
        help="the levels of detail's error bound, in pixels of the picture (default 1)",
    )
    parser.add_argument(
        "--cache-format",
        default=None,
        help="compact (8 bytes per cached vertex, the default) or full (16)",
    )
    parser.add_argument(
        "--mode", default="cache", help="cache, skin, baked or static (default cache)"
    )
    add_picture_arguments(parser, out="out/render", view="above")
    parser.add_argument(
        "--stats",
        default=None,
        help="stats JSON path (default DIR/stats.json; give each farm chunk its own)",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="crowd placement and animation seed, a whole number >= 0 (default 0)",
    )
    parser.add_argument(
        "--fps", type=float, default=24.0, help="scene frames per second (default 24)"
    )
    parser.add_argument(
        "--colour",
        default="material",
        help="material (the character's materials and images, lit as Solid mode's Studio "
        "lighting), flat (the same unlit), or the diagnostics plain (a tint per agent), action "
        "(a hue per action), state (green blended, orange skinned) or lod (white full detail, "
        "then blue, yellow, red) (default material)",
    )
    parser.add_argument(
        "--camera", default=None, help="a saved shot: the camera object (default: the scene's)"
    )
    parser.add_argument(
        "--movie", default=None, help="a saved shot: also write this .mp4 movie of the frames"
    )
    defer_defaults(parser, CROWD_OPTIONS)


def run(args) -> int:
    frames = parse_frames(args.frames) if args.frames is not None else None
    if args.input.lower().endswith(".blend") and _render_saved_shot(args, frames):
        return 0
    for name in SHOT_OPTIONS:
        if getattr(args, name) is not None:
            raise SpecError(
                f"{option_name(name)}: only for a saved shot (a .blend with crowds), "
                f"not '{args.input}'"
            )
    apply_defaults(args)
    from .. import api

    stats = api.render_frames(
        args.input,
        args.out,
        backend=args.backend,
        agents=args.agents,
        frames=frames or DEFAULT_FRAMES,
        cache_size=args.cache_size,
        policy=args.policy,
        planner=args.planner,
        mode=args.mode,
        resolution=parse_resolution(args.resolution),
        seed=args.seed,
        fps=args.fps,
        view=args.view,
        colour=args.colour,
        stats_path=args.stats,
        progress=sys.stderr,
        character_options=character_options(args),
        prefetch=args.prefetch,
        cache_format=args.cache_format,
        cull=not args.no_cull,
        detail=not args.no_lod,
        pixel_error=args.lod_error,
    )
    s = stats["summary"]
    cpu = "n/a" if s["median_cpu_ms"] is None else f"{s['median_cpu_ms']:.2f} ms"
    gpu = "n/a" if s["median_gpu_ms"] is None else f"{s['median_gpu_ms']:.1f} ms"
    print(
        f"{_frames(s['frames'])} of {stats['agents']} agents ({stats['mode']}, "
        f"cache {stats['cache']['size']}, {stats['policy']}/{stats['planner']}) -> {args.out}: "
        f"skin ops {s['skin_ops']}, culled {s['culled']}, "
        f"bakes {s['cache_updates']}, median cpu {cpu}, gpu {gpu}",
        file=results(),
    )
    return 0


def _frames(count: int) -> str:
    return f"{count} frame" if count == 1 else f"{count} frames"


def check_shot_outputs(args, inputs) -> tuple[str, str | None, str | None]:
    """--out, --stats and --movie of a .blend input, refused before Blender starts (core/files.py);
    returns them as absolute paths (None where not given)."""
    from ..core import files

    out = files.check_output_folder(args.out, "--out")
    if args.stats is None:
        files.check_output_file(os.path.join(out, "stats.json"), "--out", inputs)
        stats = None
    else:
        stats = files.check_output_file(args.stats, "--stats", inputs)
    movie = None
    if args.movie is not None:
        if os.path.splitext(args.movie)[1].lower() != ".mp4":
            raise SpecError(f"--movie: '{args.movie}' must name an .mp4 file")
        movie = files.check_output_file(args.movie, "--movie", inputs)
    return out, stats, movie


def _render_saved_shot(args, frames) -> bool:
    """Render a .blend input as a saved shot when it has crowds; False when it has none (it is
    then a character file like any other)."""
    from .. import api
    from ..core import limits
    from ..core.files import signals_held

    inputs = api.input_files(args.input)  # refused before Blender starts, as the outputs
    out, stats_path, movie = check_shot_outputs(args, inputs)
    if frames is not None:
        limits.check_frames("--frames", *frames)
    with signals_held():  # Blender starts here: an interrupt waits for the end of its start-up
        from ..ui import saved_shot  # the add-on reads the saved crowds (docs/architecture.md)

    scene = saved_shot.open_saved_shot(args.input)
    if scene is None:
        return False
    given = given_options(args)
    if given:
        raise SpecError(
            f"{given[0]}: '{args.input}' is a saved shot: its crowds render with their own "
            "settings (change them in Blender, or leave the option out)"
        )
    stats = saved_shot.render_saved_shot(
        scene,
        out,
        frames=frames,
        camera=args.camera,
        stats_path=stats_path,
        movie=movie,
        progress=sys.stderr,
        source=args.input,
        inputs=inputs,
    )
    written = f" and {args.movie}" if args.movie else ""
    print(
        f"{_frames(len(stats['per_frame']))} of shot '{stats['scene']}' "
        f"({', '.join(stats['crowds']) or 'no shown crowd'}) through "
        f"'{stats['camera']}' -> {args.out}{written}",
        file=results(),
    )
    return True
