"""The bench command: run each section in a subprocess, then write results.json, the plots and a
table. Profiles differ only in sizes and repetitions, never in what is measured."""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

from ..core import files
from ..render.timing import CONFIGURATIONS
from .common import CACHE_SIZES, CURVES, FULL_FORMAT_CURVE, KEY_COUNT

# The renderer's own two set-ups: full frame, and the same with agents shrunk below a pixel.
SETUPS = {
    name: {"resolution": list(c["resolution"]), "agent_scale": c["agent_scale"]}
    for name, c in CONFIGURATIONS.items()
}


def profile(name: str) -> dict:
    """Parameters of every section for profile 'full', 'quick' or 'tiny' (the smoke test)."""
    full = {
        "memory": {"cache_sizes": [64, KEY_COUNT, 128]},
        "skin_ops": {
            "agents": 1024,
            "frames": 240,
            "crowds": ["uniform", "block"],
            "curves": CURVES,
            "cache_sizes": CACHE_SIZES,
        },
        "prefetch": {
            "crowds": [["uniform", 1024], ["block", 1024], ["uniform", 100]],
            "planners": ["paper", "coherent"],
            "cache_sizes": [16, 32, 64, 96, KEY_COUNT, 128],
            "frames": 240,
        },
        "planners": {
            "seed": 1,
            "frames": 240,
            "crowds": [
                [1024, [1.0, 1.0], [16, 32, 64, 96, KEY_COUNT]],
                [1024, [0.8, 1.2], [16, 32, 64, 96, KEY_COUNT]],
                [10000, [0.8, 1.2], [16, 32, 64, 96, KEY_COUNT]],
                [100, [1.0, 1.0], [16, 32, 64, 96]],
            ],
            "columns": [
                ["paper", "paper", None],
                ["coherent", "coherent", None],
                ["coherent, budget 8", "coherent", 8],
                ["coherent, budget 2", "coherent", 2],
            ],
            "policy_speeds": [1.0, 1.0],
            "policy_sizes": {
                "1024": [[16, "paper"], [32, "paper"], [64, "paper"], [96, "paper"]],
                "100": [[96, "paper"], [32, "coherent"]],
            },
        },
        "residency": {
            "agents": 1024,
            "frames": 120,
            "crowds": ["uniform", "block"],
            "cache_size": 64,
            "curves": [("lru", "paper"), ("opt", "paper")],
        },
        "planner": {
            "agents": [1000, 10000, 100000],
            "planners": ["paper", "coherent"],
            "lookaheads": [8, 24],
            "cache_size": 64,
            "frames": 48,
        },
        "blender_way": {"agents": [64, 256, 1024], "warm": 2, "frames": 8},
        "project_way": {
            "agents": [64, 256, 1024],
            "configurations": SETUPS,
            "cache_size": 64,
            "warm": 2,
            "rounds": 8,
            "frames_per_round": 1,
        },
        "figure4": {
            "agents": 1024,
            "configurations": SETUPS,
            "cache_sizes": CACHE_SIZES,
            "curves": CURVES + [FULL_FORMAT_CURVE],
            "warm": 2,
            "rounds": 8,
            "frames_per_round": 1,
        },
        "blender_modes": {
            "agents": 1024,
            "configurations": {"vertex-bound": SETUPS["vertex-bound"]},
            "cache_sizes": [KEY_COUNT],
            "warm": 2,
            "rounds": 24,  # four runs only: more rounds for as many samples as Figure 4's
            "frames_per_round": 1,
        },
        "scalability": {
            "agents": 10000,
            "configurations": SETUPS,
            "cache_sizes": [64, 128],
            "warm": 2,
            "rounds": 4,
            "frames_per_round": 1,
        },
        "locomotion": {"characters": ["demo", "CesiumMan"], "agents": 64, "frames": 240},
        "lod": {
            "agents": 10000,
            "resolution": list(CONFIGURATIONS["full-frame"]["resolution"]),
            "spread": 2.0,
            "cache_size": 64,
            "cameras": ["eye", "overview"],
            "pixel_errors": [0.25, 0.5, 1.0],
            "warm": 2,
            "rounds": 3,
            "cpu_agents": 100000,
            "cpu_frames": 20,
        },
    }
    if name == "full":
        return full
    quick = json.loads(json.dumps(full))
    quick["skin_ops"].update(frames=96)
    quick["prefetch"].update(frames=96)
    quick["planners"].update(
        frames=96, crowds=full["planners"]["crowds"][:2] + [full["planners"]["crowds"][3]]
    )
    quick["planner"].update(frames=12)
    quick["blender_way"].update(agents=[64, 256], warm=1, frames=3)
    quick["project_way"].update(agents=[64, 256], warm=1, rounds=3)
    quick["figure4"].update(
        agents=256,
        cache_sizes=[0, 32, 64, KEY_COUNT],
        curves=CURVES[:2] + CURVES[4:] + [FULL_FORMAT_CURVE],
        warm=1,
        rounds=3,
    )
    quick["scalability"].update(agents=2000, warm=1, rounds=2)
    quick["locomotion"].update(agents=32, frames=120)
    quick["blender_modes"].update(agents=256, warm=1, rounds=3)
    quick["lod"].update(agents=2000, warm=1, rounds=2, cpu_frames=10)
    if name == "quick":
        return quick
    tiny = json.loads(json.dumps(quick))
    tiny["skin_ops"].update(agents=32, frames=8, cache_sizes=[0, 8])
    tiny["prefetch"].update(crowds=[["uniform", 32]], cache_sizes=[8, KEY_COUNT], frames=8)
    tiny["planners"].update(
        frames=8,
        crowds=[[32, [1.0, 1.0], [8, 16]]],
        policy_sizes={"32": [[8, "paper"]]},
    )
    tiny["residency"].update(agents=32, frames=8, cache_size=8)
    tiny["planner"].update(agents=[100], frames=3)
    tiny["blender_way"].update(agents=[2, 4], frames=2)
    small = {
        "vertex-bound": {"resolution": [16, 16], "agent_scale": 1e-4},
        "full-frame": {"resolution": [32, 32], "agent_scale": 1.0},
    }
    tiny["project_way"].update(agents=[4], configurations=small, rounds=1)
    tiny["figure4"].update(
        agents=16,
        configurations=small,
        cache_sizes=[0, 8],
        curves=CURVES[:1] + [FULL_FORMAT_CURVE],
        rounds=1,
    )
    tiny["scalability"].update(agents=32, configurations=small, cache_sizes=[8, 16])
    tiny["locomotion"].update(agents=4, frames=48)
    tiny["lod"].update(
        agents=32, resolution=[64, 64], pixel_errors=[1.0], rounds=1, cpu_agents=1000, cpu_frames=2
    )
    tiny["blender_modes"].update(
        agents=16, configurations={"vertex-bound": small["vertex-bound"]}, cache_sizes=[8], rounds=1
    )
    return tiny


SECTIONS = list(profile("full"))


def _machine() -> dict:
    cpu = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next(
                (line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), ""
            )
    except OSError:
        pass
    return {
        "system": platform.platform(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
    }


def _software() -> dict:
    from importlib import metadata

    versions = {}
    for package in ("numpy", "moderngl", "bpy", "matplotlib"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return versions


def _load() -> list[float] | None:
    return list(os.getloadavg()) if hasattr(os, "getloadavg") else None


def run_section(name: str, params: dict, scratch: str) -> dict:
    """One section in its own process; its result, or the error it ended with."""
    params_path, out_path = (
        os.path.join(scratch, f"{name}.{kind}.json") for kind in ("params", "out")
    )
    files.write_json(params_path, params)
    env = dict(os.environ)
    env.setdefault("BLENDER_USER_RESOURCES", os.path.join(scratch, "blender-profile"))
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "crowd_cache_addon.bench", name, params_path, out_path],
        cwd=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
        env=env,
        capture_output=True,
        text=True,
    )
    record = {"params": params, "seconds": time.perf_counter() - start, "load_after": _load()}
    if done.returncode == 0 and os.path.exists(out_path):
        with open(out_path, encoding="utf-8") as f:
            record["result"] = json.load(f)
    else:
        lines = [
            line for line in done.stderr.splitlines() if line.strip() and "EGL_BAD" not in line
        ]
        record["error"] = lines[-1] if lines else f"exit status {done.returncode}"
    return record


def run(out: str, profile_name: str = "full", sections=None, progress=sys.stderr) -> dict:
    params = profile(profile_name)
    chosen = sections or SECTIONS
    files.make_folder(out, "--out")
    results = {
        "profile": profile_name,
        "started": datetime.datetime.now(datetime.UTC).isoformat(),
        "machine": _machine(),
        "software": _software(),
        "load_before": _load(),
        "sections": {},
    }
    with tempfile.TemporaryDirectory(prefix="crowd-cache-bench-") as scratch:
        for i, name in enumerate(chosen):
            progress.write(f"[{i + 1}/{len(chosen)}] {name} ...")
            progress.flush()
            record = run_section(name, params[name], scratch)
            results["sections"][name] = record
            status = f"error: {record['error']}" if "error" in record else "done"
            progress.write(f" {status} ({record['seconds']:.1f} s)\n")
    results["load_after"] = _load()
    return _finish(results, out)


def _finish(results: dict, out: str) -> dict:
    from . import report

    results["targets"] = report.targets(results["sections"])
    results["plots"] = report.plots(results["sections"], out)
    files.write_json(os.path.join(out, "results.json"), results, indent=1)
    return results


def replot(out: str) -> dict:
    """Targets, plots and results.json again from an earlier run's results (nothing measured)."""
    from ..core.errors import SpecError

    path = os.path.join(out, "results.json")
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as error:
        reason = (error.strerror or str(error)).lower()
        raise SpecError(f"--replot: cannot read {path} ({reason})") from None
    except UnicodeDecodeError:
        raise SpecError(f"--replot: {path} is not UTF-8 text") from None
    if not text.strip():
        raise SpecError(f"--replot: {path} is empty (no bench run has finished into it)")
    try:
        results = json.loads(text)
    except (ValueError, RecursionError) as error:
        raise SpecError(f"--replot: {path} is not JSON ({error})") from None
    if not (
        isinstance(results, dict)
        and isinstance(results.get("sections"), dict)
        and all(isinstance(record, dict) for record in results["sections"].values())
    ):
        raise SpecError(f'--replot: {path} is not a bench results file (no "sections")')
    try:
        return _finish(results, out)
    except (KeyError, TypeError, ValueError, IndexError) as error:  # hand-edited, or older
        raise SpecError(
            f"--replot: {path} does not hold what this version's plots read "
            f"({type(error).__name__}: {error})"
        ) from None
