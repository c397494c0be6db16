"""`demo`: render the built-in demo crowd (no shared assets needed) and print a summary table.

1,024 agents of the generated demo character, 48 frames, a 64-slot LRU cache, coloured by action,
written to out/demo/ (frame PNGs and stats.json). The table sets the cache's skinning operations
against skinning every agent every frame, the cost without a cache.
"""

import sys


def add_arguments(parser):
    parser.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    parser.add_argument("--agents", type=int, default=1024, help="number of agents (default 1024)")
    parser.add_argument("--frames", type=int, default=48, help="frames to render (default 48)")
    parser.add_argument("--backend", default="moderngl", help="moderngl or blender (default moderngl)")


def run(args) -> int:
    from .. import api

    stats = api.render_frames("demo", args.out, backend=args.backend, agents=args.agents,
                              frames=(1, args.frames), cache_size=64, policy="lru", colour="action",
                              progress=sys.stderr)
    s = stats["summary"]
    frames, agents = s["frames"], stats["agents"]
    without_cache = frames * agents
    rows = [
        ("frames x agents", f"{frames} x {agents}"),
        ("cache", f"{stats['cache']['size']} slots, {stats['policy']}, {stats['planner']} planner"),
        ("bakes (cache updates)", f"{s['cache_updates']}"),
        ("agents blended / skinned", f"{s['blended']} / {s['skinned']}"),
        ("skinning operations", f"{s['skin_ops']} (skinning everyone: {without_cache}, "
                                f"{without_cache / max(s['skin_ops'], 1):.1f}x more)"),
        ("median planner ms / frame", _ms(s.get("median_plan_ms"))),
        ("median CPU ms / frame", _ms(s.get("median_cpu_ms"))),
        ("median GPU ms / frame", _ms(s.get("median_gpu_ms"))),
        ("pictures", f"{args.out}/frame_0001.png .. frame_{args.frames:04d}.png, {args.out}/stats.json"),
    ]
    width = max(len(name) for name, _ in rows)
    print(f"\nCrowd Cache demo ({stats['backend']} backend)")
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    return 0


def _ms(value) -> str:
    return "n/a" if value is None else f"{value:.2f}"
