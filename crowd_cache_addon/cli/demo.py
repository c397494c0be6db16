"""`demo`: render the built-in demo crowd (1,024 agents, 48 frames, cache 64, LRU) and print a
summary table of what the keyframe cache saved (it is `render demo` with those settings; its
walkers walk), then its walking part: 256 agents following points round a street, playing idle,
walk or run by their speed, with how far their feet slide while they stand on them."""

from . import results
from .options import add_picture_arguments, parse_resolution


def add_arguments(parser):
    add_picture_arguments(parser, out="out/demo", view="eye")


def _row(label, frames):
    def total(key):
        return sum(f[key] for f in frames)

    def median(key):
        values = sorted(f[key] for f in frames if f[key] is not None)
        return f"{values[len(values) // 2]:.2f}" if values else "n/a"

    hits, misses = total("hits"), total("misses")
    hit_rate = hits / (hits + misses) if hits + misses else 1.0
    return (
        f"{label:<22}{total('cache_updates'):>7}{total('blended'):>9}{total('skinned'):>9}"
        f"{total('skin_ops'):>10}{hit_rate:>9.0%}{median('cpu_ms'):>9}{median('gpu_ms'):>10}"
    )


def run(args) -> int:
    import sys

    from .. import api

    stats = api.render_frames(
        "demo",
        args.out,
        backend=args.backend,
        agents=1024,
        frames=(1, 48),
        cache_size=64,
        policy="lru",
        planner="paper",
        mode="cache",
        resolution=parse_resolution(args.resolution),
        view=args.view,
        # The demo character has no materials: a tint per agent tells its agents apart.
        colour="plain",
        progress=sys.stderr,
    )
    frames = stats["per_frame"]
    print(
        f"Crowd Cache demo: {stats['agents']} agents of {stats['character']['vertices']} vertices, "
        f"{len(frames)} frames, cache of {stats['cache']['size']} keyframes "
        f"({stats['cache']['bytes'] / 2**20:.2f} MiB), {stats['policy'].upper()}, "
        f"{stats['backend']} -> {args.out}/frame_NNNN.png",
        file=results(),
    )
    print(
        f"{'':<22}{'baked':>7}{'blended':>9}{'skinned':>9}{'skin ops':>10}{'hits':>9}"
        f"{'cpu ms':>9}{'gpu ms':>10}",
        file=results(),
    )
    print(_row("frame 1 (cold cache)", frames[:1]), file=results())
    print(_row("frames 2-48", frames[1:]), file=results())
    print(_row("all frames", frames), file=results())
    everyone = stats["agents"] * len(frames)
    used = sum(f["skin_ops"] for f in frames)
    print(
        f"Skinning every agent: {everyone} skin ops; with the cache: {used} "
        f"({everyone / max(used, 1):.1f}x fewer). Times: medians; cpu = planning + uploads.",
        file=results(),
    )
    street = f"{args.out}/street"
    walk = api.render_street(
        "demo",
        street,
        backend=args.backend,
        resolution=parse_resolution(args.resolution),
        view=args.view,
        progress=sys.stderr,
    )
    slide, playing = walk["foot_slide"], walk["actions"]
    print(
        f"Walking: {walk['agents']} agents following points round a street -> "
        f"{street}/frame_NNNN.png; on the last frame "
        + ", ".join(f"{n} {name}" for name, n in playing.items() if n)
        + f" (by speed); feet in stance slide {slide['mean_cm']:.2f} cm per frame on average, "
        f"{slide['p95_cm']:.2f} at the 95th percentile; "
        f"{walk['summary']['skin_ops']} skin ops in {walk['summary']['frames']} frames.",
        file=results(),
    )
    return 0
