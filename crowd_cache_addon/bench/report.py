"""From the sections' results: the targets (docs/benchmarks.md, "The targets"), the PNG plots
and the printed table."""

from __future__ import annotations

import os

from ..core import files
from .common import FPS, KEY_COUNT, ratio
from .residency import STATES

PAPER_SCALABILITY_FPS = {"skin": 5.0, "cache 64": 8.0, "cache 128": 10.0}


def _result(sections, name):
    return (sections.get(name) or {}).get("result")


def warm_run(configuration: dict) -> dict | None:
    """The LRU cache at the working-set size (every key the crowd uses: 117), or the largest run."""
    runs = configuration["curves"].get("lru") or next(iter(configuration["curves"].values()))
    exact = [r for r in runs if r["capacity"] == KEY_COUNT]
    return exact[0] if exact else max(runs, key=lambda r: r["capacity"])


def targets(sections: dict) -> list[dict]:
    rows = []

    def add(name, measured, target=None, better="higher", note=""):
        met = None
        if target is not None and measured is not None:
            met = measured >= target if better == "higher" else measured <= target
        rows.append(
            {
                "name": name,
                "measured": measured,
                "target": target,
                "better": better,
                "met": met,
                "note": note,
            }
        )

    figure4 = _result(sections, "figure4")
    for config, data in (figure4 or {}).get("configurations", {}).items():
        warm, ref = warm_run(data), data["reference"]
        # Judged only on the configuration of docs/benchmarks.md's targets; smaller profiles
        # just report.
        judged = (
            config == "vertex-bound" and figure4["agents"] == 1024 and warm["capacity"] == KEY_COUNT
        )
        label = f"warm cache ({warm['capacity']} slots) vs"
        for mode, goal in (("skinning", 2.5), ("baked", 0.95), ("static", 0.9)):
            other = ref["skin" if mode == "skinning" else mode]
            goal = goal if judged else None
            add(f"{label} {mode}, {config}, frame rate", ratio(warm["fps"], other["fps"]), goal)
            add(
                f"{label} {mode}, {config}, CPU time",
                ratio(other["frame_cpu_ms"], warm["frame_cpu_ms"]),
                goal,
                note="process CPU time per frame, llvmpipe's threads included: "
                "robust to other load",
            )
    modes = _result(sections, "blender_modes")
    for config, data in (modes or {}).get("configurations", {}).items():
        warm, ref = warm_run(data), data["reference"]
        judged = modes["agents"] == 1024 and warm["capacity"] == KEY_COUNT
        label = f"warm cache ({warm['capacity']} slots) vs"
        for mode, goal in (("skinning", 2.5), ("baked", 0.95), ("static", 0.9)):
            other = ref["skin" if mode == "skinning" else mode]
            goal = goal if judged else None
            add(
                f"{label} {mode}, {config}, CPU time, Blender backend",
                ratio(other["frame_cpu_ms"], warm["frame_cpu_ms"]),
                goal,
                note="Blender's gpu module: the same renderer and shaders",
            )
    blender, project = _result(sections, "blender_way"), _result(sections, "project_way")
    if blender and project:
        full = project["configurations"].get("full-frame") or next(
            iter(project["configurations"].values())
        )
        common = sorted(set(blender["agents"]) & set(full["agents"]), key=int)
        if common:
            n = common[-1]
            b, p = blender["agents"][n]["total_ms"], full["agents"][n]
            add(
                f"Blender's frame_set + read-back / this project's own CPU time, {n} agents",
                ratio(b, p["own_cpu_ms"]),
                50.0 if n == "1024" else None,
                note="own CPU: agent states, planning, per-frame lists; no driver call",
            )
            add(
                f"Blender's CPU time (all threads) / this project's own CPU time, {n} agents",
                ratio(blender["agents"][n].get("cpu_ms"), p["own_cpu_ms"]),
            )
            add(
                "Blender's frame_set + read-back / this project's CPU time with driver calls, "
                f"{n} agents",
                ratio(b, p["cpu_ms"]),
                note="on llvmpipe the driver calls run the vertex stage",
            )
            for config, data in project["configurations"].items():
                if n in data["agents"]:
                    add(
                        "Blender's frame_set + read-back / this project's whole frame "
                        f"({config}), {n} agents",
                        ratio(b, data["agents"][n]["frame_ms"]),
                    )
    planner = _result(sections, "planner")
    if planner:
        for agents, row in planner["agents"].items():
            for name, data in row.items():
                add(
                    f"planner '{name}' ms per frame, {agents} agents",
                    data["plan_ms_median"],
                    5.0 if agents == "10000" else None,
                    better="lower",
                )
    locomotion = _result(sections, "locomotion")
    for name, data in (locomotion or {}).get("characters", {}).items():
        if "skipped" in data:
            continue
        for label, goal in (("matched", 1.0), ("unmatched", None)):
            add(
                f"foot slide in stance, {name} {data['action']}, speed {label}, "
                "95th percentile (cm per frame at 24 fps)",
                data[label]["p95_cm"],
                goal,
                better="lower",
            )
    detail = _result(sections, "lod")
    if detail:
        judged = detail["agents"] == 10000  # the goals are for 10,000 agents, full frame
        goals = {"eye": 4.0, "overview": 2.0}
        for camera, runs in detail["cameras"].items():
            for name, run in runs.items():
                if not name.startswith("lod"):
                    continue
                add(
                    f"culling + levels of detail ({name}), {camera} camera, frame time "
                    "against neither",
                    run["speedup"],
                    goals.get(camera) if judged else None,
                )
                add(
                    f"culling + levels of detail ({name}), {camera} camera, pixels differing "
                    "by more than 8/255",
                    run["differing_8"],
                    0.01 if judged else None,
                    better="lower",
                )
        add(
            "culling, choice of level and planning, ms per frame, "
            f"{detail['cpu']['agents']} agents",
            detail["cpu"]["total_ms"],
            20.0 if detail["cpu"]["agents"] == 100000 else None,
            better="lower",
        )
    return rows


# -- plots -------------------------------------------------------------------------------------


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 10, "axes.grid": True, "grid.alpha": 0.3})
    return plt


def _save(fig, out, name, written, dpi=110, tight=True):
    """Write a plot whole or not at all (core/files.py)."""
    if tight:
        fig.tight_layout()
    with files.atomic_path(os.path.join(out, name)) as temporary:
        fig.savefig(temporary, dpi=dpi, format="png")
    written.append(name)


REFERENCE_STYLE = {
    "static": ("black", ":"),
    "baked": ("tab:brown", "--"),
    "skin": ("tab:red", "--"),
}
CURVE_COLOURS = {
    "lru": "tab:blue",
    "nfu": "tab:orange",
    "clock": "tab:green",
    "opt": "tab:purple",
    "coherent (lru)": "tab:cyan",
    "lru, full entries": "tab:gray",
}


def plots(sections: dict, out: str) -> list[str]:
    plt = _pyplot()
    written: list[str] = []
    figure4 = _result(sections, "figure4")
    if figure4:
        configs = figure4["configurations"]
        fig, axes = plt.subplots(2, len(configs), figsize=(6 * len(configs), 8.4), squeeze=False)
        for column, (config, data) in enumerate(configs.items()):
            width, height = data["resolution"]
            for row, (key, unit) in enumerate(
                (
                    ("fps", "frames per second (wall clock)"),
                    ("frames_per_cpu_second", "frames per CPU second"),
                )
            ):
                ax = axes[row][column]
                for name, runs in data["curves"].items():
                    ax.plot(
                        [r["capacity"] for r in runs],
                        [r[key] for r in runs],
                        marker="o",
                        ms=4,
                        label=name,
                        color=CURVE_COLOURS.get(name),
                    )
                for mode, run in data["reference"].items():
                    colour, style = REFERENCE_STYLE[mode]
                    ax.axhline(run[key], color=colour, ls=style, label=f"{mode} ({run[key]:.2f})")
                ax.set(
                    title=f"{config}, {width}x{height}, {figure4['agents']} agents",
                    xlabel="cache size (keyframe meshes)",
                    ylabel=unit,
                )
                ax.set_ylim(bottom=0)
                ax.legend(fontsize=7, loc="lower right", ncol=2)
        _save(fig, out, "bench_figure4.png", written)
        plt.close(fig)
        memory_plot(plt, figure4, out, written)
    skin = _result(sections, "skin_ops")
    if skin:
        crowds = skin["crowds"]
        fig, axes = plt.subplots(1, len(crowds), figsize=(6 * len(crowds), 4.4), squeeze=False)
        for ax, (crowd, data) in zip(axes[0], crowds.items()):
            for i, (name, values) in enumerate(data["curves"].items()):
                ax.plot(
                    skin["cache_sizes"],
                    [v["skin_ops"] for v in values],
                    marker="o",
                    ms=4,
                    ls=("-", "--", "-.", ":", "-")[i % 5],
                    label=name,
                    color=CURVE_COLOURS.get(name),
                )
            ax.set_yscale("symlog", linthresh=10)
            ax.set(
                title=f"{crowd} crowd ({data['groups']} distinct action/offset groups)",
                xlabel="cache size (keyframe meshes)",
                ylabel="skinning operations per frame",
            )
            ax.legend(fontsize=8)
        _save(fig, out, "bench_skin_ops.png", written)
        plt.close(fig)
    scal = _result(sections, "scalability")
    if scal:
        configs = scal["configurations"]
        fig, axes = plt.subplots(1, len(configs), figsize=(5.5 * len(configs), 4), squeeze=False)
        for ax, (config, data) in zip(axes[0], configs.items()):
            names = list(data["runs"])
            x = range(len(names))
            paper = [
                ratio(PAPER_SCALABILITY_FPS.get(n), PAPER_SCALABILITY_FPS["skin"]) or 0
                for n in names
            ]
            for offset, values, label in (
                (-0.27, [data["runs"][n]["speedup_vs_skin"] for n in names], "frame rate"),
                (0.0, [data["runs"][n]["cpu_speedup_vs_skin"] for n in names], "CPU time"),
                (0.27, paper, "paper: 8800 GTX, 5 / 8 / 10 fps"),
            ):
                ax.bar([i + offset for i in x], values, 0.27, label=label)
            ax.set_xticks(list(x), names)
            ax.set(
                title=f"{scal['agents']:,} agents, {config}",
                ylabel="speed-up over skinning every agent",
            )
            ax.legend(fontsize=8)
        _save(fig, out, "bench_scalability.png", written)
        plt.close(fig)
    blender, project = _result(sections, "blender_way"), _result(sections, "project_way")
    if blender and project:
        fig, ax = plt.subplots(figsize=(6.5, 4.4))
        b = sorted(blender["agents"], key=int)
        ax.plot(
            [int(n) for n in b],
            [blender["agents"][n]["total_ms"] for n in b],
            "o-",
            color="tab:red",
            label="Blender: frame_set + read-back",
        )
        ax.plot(
            [int(n) for n in b],
            [blender["agents"][n]["frame_set_ms"] for n in b],
            "o:",
            color="tab:red",
            label="Blender: frame_set alone",
        )
        configs = project["configurations"]
        for (config, key), style, label in (
            (("full-frame", "frame_ms"), "s-", "this project: whole frame, full-frame (llvmpipe)"),
            (
                ("vertex-bound", "frame_ms"),
                "s--",
                "this project: whole frame, vertex-bound (llvmpipe)",
            ),
            (("full-frame", "own_cpu_ms"), "s:", "this project: own CPU (states, plan, lists)"),
        ):
            if config in configs:
                rows = configs[config]["agents"]
                p = sorted(rows, key=int)
                ax.plot(
                    [int(n) for n in p],
                    [rows[n][key] for n in p],
                    style,
                    color="tab:blue",
                    label=label,
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks([int(n) for n in b], b)
        ax.minorticks_off()
        ax.set(
            title="per-frame time against Blender's armature crowd",
            xlabel="agents",
            ylabel="ms per frame",
        )
        ax.legend(fontsize=8)
        _save(fig, out, "bench_blender.png", written)
        plt.close(fig)
    residency = _result(sections, "residency")
    if residency:
        residency_plot(plt, residency, out, written)
    planner = _result(sections, "planner")
    if planner:
        fig, ax = plt.subplots(figsize=(6.5, 4.4))
        agents = sorted(planner["agents"], key=int)
        for name in planner["agents"][agents[0]]:
            ax.plot(
                [int(a) for a in agents],
                [planner["agents"][a][name]["plan_ms_median"] for a in agents],
                "o-",
                label=f"Planner.plan, {name}",
            )
        first = next(iter(planner["agents"][agents[0]]))
        ax.plot(
            [int(a) for a in agents],
            [planner["agents"][a][first]["states_ms_median"] for a in agents],
            "o:",
            color="0.4",
            label="agent states (states_at)",
        )
        ax.axhline(5.0, color="tab:red", ls="--", label="target at 10,000 agents: 5 ms")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set(
            title=f"planner time per frame (cache {planner['cache_size']}, LRU)",
            xlabel="agents",
            ylabel="ms per frame (median)",
        )
        ax.legend(fontsize=8)
        _save(fig, out, "bench_planner.png", written)
        plt.close(fig)
    locomotion = _result(sections, "locomotion")
    if locomotion:
        locomotion_plot(plt, locomotion, out, written)
    return written


def locomotion_plot(plt, data: dict, out: str, written: list[str]):
    """bench_locomotion.png: per character (columns), one agent walking straight at 1.3 times its
    walk's stride speed over one cycle: the height and horizontal speed of the two feet that stand
    longest, with speed matching (solid) and without (dashed); dots below: stance frames."""
    shown = {n: c for n, c in data["characters"].items() if "skipped" not in c}
    if not shown:
        return
    fig, axes = plt.subplots(2, len(shown), figsize=(6 * len(shown), 6.4), squeeze=False)
    for column, (name, c) in enumerate(shown.items()):
        for row, (key, unit) in enumerate(
            (("height_cm", "foot height (cm)"), ("speed_cm", "foot speed (cm per frame)"))
        ):
            ax = axes[row][column]
            stance = c["cycle_matched"]["stance"]
            # The two feet that stand longest (a character may have heel and toe bones).
            feet = sorted(sorted(range(len(stance)), key=lambda f: -sum(stance[f]))[:2])
            for label, style in (("matched", "-"), ("unmatched", "--")):
                cycle = c[f"cycle_{label}"]
                for colour, foot in enumerate(feet):
                    ax.plot(
                        cycle[key][foot],
                        style,
                        color=f"C{colour}",
                        label=f"{c['feet'][foot]}, {label}" if row == 0 else None,
                        lw=1.3,
                    )
            bottom = ax.get_ylim()[0]
            for colour, foot in enumerate(feet):
                low = [i for i, standing in enumerate(stance[foot]) if standing]
                ax.scatter(low, [bottom - 0.6 * (colour + 1)] * len(low), s=9, color=f"C{colour}")
            ax.set(xlabel="frame of the cycle (24 fps)", ylabel=unit)
            if row == 0:
                ax.set_title(
                    f"{name} {c['action']}, 1.3 x stride speed ({1.3 * c['speed_m_s']:.2f} m/s)"
                )
                ax.legend(fontsize=7, ncol=2)
    _save(fig, out, "bench_locomotion.png", written)
    plt.close(fig)


def memory_plot(plt, figure4: dict, out: str, written: list[str]):
    """bench_memory.png: frame rate against cache memory, one line per entry format (LRU), in
    wall-clock frames per second and in frames per CPU second."""
    configs = figure4["configurations"]
    fig, axes = plt.subplots(2, len(configs), figsize=(6 * len(configs), 8.4), squeeze=False)
    for column, (config, data) in enumerate(configs.items()):
        width, height = data["resolution"]
        for row, (key, unit) in enumerate(
            (
                ("fps", "frames per second (wall clock)"),
                ("frames_per_cpu_second", "frames per CPU second"),
            )
        ):
            ax = axes[row][column]
            for name in ("lru", "lru, full entries"):
                runs = data["curves"].get(name)
                if not runs:
                    continue
                ax.plot(
                    [r["cache_mib"] for r in runs],
                    [r[key] for r in runs],
                    marker="o",
                    ms=4,
                    label=f"LRU, {runs[0]['cache_format']} entries",
                    color=CURVE_COLOURS.get(name),
                )
                for r in runs:
                    ax.annotate(
                        str(r["capacity"]),
                        (r["cache_mib"], r[key]),
                        fontsize=7,
                        textcoords="offset points",
                        xytext=(3, -9),
                    )
            for mode, run in data["reference"].items():
                colour, style = REFERENCE_STYLE[mode]
                ax.axhline(run[key], color=colour, ls=style, label=f"{mode} ({run[key]:.2f})")
            ax.set(
                title=f"{config}, {width}x{height}, {figure4['agents']} agents (labels: slots)",
                xlabel="keyframe cache memory (MiB)",
                ylabel=unit,
            )
            ax.set_ylim(bottom=0)
            ax.set_xlim(left=0)
            ax.legend(fontsize=7, loc="lower right")
    _save(fig, out, "bench_memory.png", written)
    plt.close(fig)


RESIDENCY_COLOURS = {".": "#eeeeee", "r": "#7fb3d5", "b": "#f28e2b", "e": "#1a1a1a"}
CROWD_TITLES = {
    "uniform": "uniform crowd (the Figure 4 crowd)",
    "block": "block crowd (15 marching blocks)",
}


def residency_plot(plt, data: dict, out: str, written: list[str]):
    """bench_residency.png: per crowd (rows) and policy (columns), every key's state on every frame,
    with the skinning operations of each frame in a strip above."""
    import numpy as np
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    codes = list(RESIDENCY_COLOURS)
    crowds = data["crowds"]
    names = list(next(iter(crowds.values())))
    frames, keys = data["frames"], data["keys"]
    fig = plt.figure(figsize=(6.2 * len(names), 5.2 * len(crowds) + 0.6))
    outer = fig.add_gridspec(len(crowds), 1, hspace=0.3)
    colours = ListedColormap([RESIDENCY_COLOURS[c] for c in codes])
    for row, (crowd, runs) in enumerate(crowds.items()):
        grid = outer[row].subgridspec(2, len(names), height_ratios=[1, 4], hspace=0.06, wspace=0.1)
        top = max(b + s for run in runs.values() for b, s in zip(run["bakes"], run["skinned"]))
        for column, name in enumerate(names):
            run = runs[name]
            strip = fig.add_subplot(grid[0, column])
            cells = fig.add_subplot(grid[1, column], sharex=strip)
            x = np.arange(frames)
            # Bakes at the bottom: on the log scale a handful of bakes under 300 skinned agents
            # stays visible.
            strip.bar(x, run["bakes"], 1.0, color=RESIDENCY_COLOURS["b"], label="keys baked")
            strip.bar(
                x, run["skinned"], 1.0, bottom=run["bakes"], color="tab:red", label="agents skinned"
            )
            strip.set_yscale("symlog", linthresh=10)
            strip.set_ylim(0, top * 1.5)
            strip.set_ylabel("skin ops", fontsize=9)
            strip.tick_params(labelbottom=False, labelsize=8)
            strip.grid(axis="x", visible=False)
            label = name.upper() if name in ("lru", "nfu", "opt") else name
            strip.set_title(
                f"{CROWD_TITLES.get(crowd, crowd)}, {data['agents']:,} agents, "
                f"{data['cache_size']} slots, paper planner, {label}\n"
                f"{sum(run['bakes']):,} keys baked, {sum(run['skinned']):,} agents skinned "
                f"in {frames} frames"
                + (
                    f" (every cell as {names[0].upper()})"
                    if column and run["states"] == runs[names[0]]["states"]
                    else ""
                ),
                fontsize=9.5,
            )
            image = np.array([[codes.index(c) for c in frame] for frame in run["states"]]).T
            cells.imshow(
                image,
                cmap=colours,
                vmin=-0.5,
                vmax=len(codes) - 0.5,
                aspect="auto",
                interpolation="nearest",
                origin="upper",
                extent=(-0.5, frames - 0.5, keys - 0.5, -0.5),
            )
            cells.grid(False)
            centres = []
            for action in data["actions"]:
                first, count = action["first_key"], action["keys"]
                if first:
                    cells.axhline(first - 0.5, color="black", lw=0.8)
                centres.append(first + (count - 1) / 2)
            cells.set_yticks(
                centres, [f"{a['name']}\n({a['keys']} keys)" for a in data["actions"]], fontsize=8
            )
            cells.tick_params(axis="y", length=0)
            if column:
                cells.tick_params(labelleft=False)
            else:
                cells.set_ylabel("keyframe, by action")
            cells.set_xlabel(f"frame ({FPS:g} fps)")
            cells.tick_params(axis="x", labelsize=8)
            if column == 0:
                strip.legend(fontsize=7, loc="upper right", ncol=2, framealpha=0.8)
    fig.legend(
        handles=[
            Patch(facecolor=RESIDENCY_COLOURS[c], edgecolor="0.5", label=STATES[c]) for c in codes
        ],
        loc="lower center",
        ncol=len(codes),
        fontsize=9,
        frameon=False,
        title="key state that frame",
        title_fontsize=9,
    )
    fig.subplots_adjust(left=0.07, right=0.99, top=0.95, bottom=0.08)
    _save(fig, out, "bench_residency.png", written, dpi=90, tight=False)
    plt.close(fig)


# -- the printed table -------------------------------------------------------------------------


def _fmt(value, digits=2):
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int) or (
        isinstance(value, float) and value.is_integer() and abs(value) >= 100
    ):
        return f"{int(value):,}"
    return f"{value:.{digits}f}"


def markdown(headers, rows) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def tables(results: dict) -> str:
    sections = results["sections"]
    parts = []
    for name, record in sections.items():
        if "error" in record:
            parts.append(f"## {name}\nnot run: {record['error']}")
    figure4 = _result(sections, "figure4")
    if figure4:
        for config, data in figure4["configurations"].items():
            names = list(data["curves"])
            sizes = [r["capacity"] for r in next(iter(data["curves"].values()))]

            def cell(run):
                return f"{_fmt(run['fps'])} / {_fmt(run['frame_cpu_ms'], 0)}"

            rows = [
                [s]
                + [cell(data["curves"][n][i]) for n in names]
                + [_fmt(data["curves"][names[0]][i]["skin_ops"], 0)]
                for i, s in enumerate(sizes)
            ]
            rows += [
                [mode, cell(run), *([""] * (len(names) - 1)), _fmt(run["skin_ops"], 0)]
                for mode, run in data["reference"].items()
            ]
            w, h = data["resolution"]
            parts.append(
                f"## Figure 4, {config} ({w}x{h}, {figure4['agents']} agents): "
                "frames per second / CPU ms per frame\n"
                + markdown(["cache size", *names, f"skin ops ({names[0]})"], rows)
            )
        vertices = figure4["character"]["vertices"]
        rows = []
        for config, data in figure4["configurations"].items():
            runs = {
                **data["reference"],
                f"cache {warm_run(data)['capacity']} (warm)": warm_run(data),
            }
            rows.append(
                [config]
                + [
                    _fmt(r["frame_cpu_ms"] * 1e6 / (figure4["agents"] * vertices), 0)
                    for r in runs.values()
                ]
            )
        parts.append(
            f"## CPU ns per agent vertex ({figure4['agents']} agents x {vertices:,} vertices, "
            "process CPU time per frame)\n" + markdown(["set-up", *runs], rows)
        )
    modes = _result(sections, "blender_modes")
    if modes:
        for config, data in modes["configurations"].items():
            runs = {**data["reference"], "cache": warm_run(data)}
            per_vertex = 1e6 / (modes["agents"] * modes["character"]["vertices"])
            rows = [
                [
                    name,
                    _fmt(r["fps"]),
                    _fmt(r["frame_cpu_ms"], 0),
                    _fmt(r["frame_cpu_ms"] * per_vertex, 0),
                ]
                for name, r in runs.items()
            ]
            parts.append(
                f"## Blender backend, {config} ({modes['agents']} agents; cache = "
                f"{runs['cache']['capacity']} slots, warm)\n"
                + markdown(["mode", "fps", "CPU ms/frame", "CPU ns per agent vertex"], rows)
            )
    skin = _result(sections, "skin_ops")
    if skin:
        for crowd, data in skin["crowds"].items():
            names = list(data["curves"])
            rows = [
                [s] + [_fmt(data["curves"][n][i]["skin_ops"], 1) for n in names]
                for i, s in enumerate(skin["cache_sizes"])
            ]
            parts.append(
                f"## Skinning operations per frame, {crowd} crowd ({skin['agents']} agents, "
                f"{data['groups']} groups, {skin['frames']} frames)\n"
                + markdown(["cache size", *names], rows)
            )
    scal = _result(sections, "scalability")
    if scal:
        for config, data in scal["configurations"].items():
            rows = [
                [
                    n,
                    _fmt(r["fps"], 3),
                    _fmt(r["frame_ms"], 0),
                    _fmt(r["frame_cpu_ms"], 0),
                    _fmt(r["speedup_vs_skin"]),
                    _fmt(r["cpu_speedup_vs_skin"]),
                    _fmt(PAPER_SCALABILITY_FPS.get(n), 0),
                    _fmt(ratio(PAPER_SCALABILITY_FPS.get(n), PAPER_SCALABILITY_FPS["skin"])),
                ]
                for n, r in data["runs"].items()
            ]
            w, h = data["resolution"]
            parts.append(
                f"## Scalability, {config}: {scal['agents']:,} agents of "
                f"{scal['vertices']:,} vertices, {w}x{h}\n"
                + markdown(
                    [
                        "run",
                        "fps",
                        "ms/frame",
                        "CPU ms/frame",
                        "x skin (fps)",
                        "x skin (CPU)",
                        "paper fps",
                        "paper x skin",
                    ],
                    rows,
                )
            )
    blender, project = _result(sections, "blender_way"), _result(sections, "project_way")
    if blender or project:
        b_rows = (blender or {}).get("agents", {})
        configs = (project or {}).get("configurations", {})
        full, vertex = (
            configs.get(c, {}).get("agents", {}) for c in ("full-frame", "vertex-bound")
        )
        rows = []
        for n in sorted(set(b_rows) | set(full) | set(vertex), key=int):
            b, p, v = b_rows.get(n, {}), full.get(n, {}), vertex.get(n, {})
            rows.append(
                [
                    n,
                    _fmt(b.get("frame_set_ms"), 1),
                    _fmt(b.get("readback_ms"), 1),
                    _fmt(b.get("total_ms"), 1),
                    _fmt(b.get("cpu_ms"), 1),
                    _fmt(p.get("own_cpu_ms")),
                    _fmt(p.get("cpu_ms"), 1),
                    _fmt(v.get("frame_ms"), 1),
                    _fmt(p.get("frame_ms"), 1),
                    _fmt(ratio(b.get("total_ms"), p.get("own_cpu_ms")), 0),
                ]
            )
        parts.append(
            "## Blender's own way vs this project (ms per frame, medians)\n"
            + markdown(
                [
                    "agents",
                    "Blender frame_set",
                    "Blender read-back",
                    "Blender total",
                    "Blender CPU (all threads)",
                    "project own CPU",
                    "project CPU + driver calls",
                    "project frame, vertex-bound",
                    "project frame, full-frame",
                    "Blender total / own CPU",
                ],
                rows,
            )
        )
    memory = _result(sections, "memory")
    if memory:
        rows = [
            [
                name,
                r["bytes_per_entry"],
                f"{r['bytes_per_slot']:,}",
                f"{r['bytes']:,}",
                _fmt(r["mib"]),
            ]
            for name, r in memory["caches"].items()
        ]
        t = memory["animation_texture"]
        rows.append(
            [
                f"animation texture ({t['layers']} x {t['height']} x {t['width']} RGBA32F)",
                "",
                "",
                f"{t['bytes']:,}",
                _fmt(t["mib"], 3),
            ]
        )
        paper = memory["paper"]
        formats = ", ".join(f"{n} {b}" for n, b in memory["formats"].items())
        parts.append(
            f"## Memory (bytes per cached vertex: {formats}; default {memory['default_format']}; "
            f"paper: {paper['uncompressed_mib']} MiB / {paper['compressed_mib']} MiB for "
            f"{paper['meshes']} meshes of {paper['vertices']:,} vertices)\n"
            + markdown(["what", "bytes per vertex", "bytes per slot", "bytes", "MiB"], rows)
        )
    prefetch = _result(sections, "prefetch")
    if prefetch:

        def pair(run, key, part):
            return f"{_fmt(run['off'][part][key], 1)} / {_fmt(run['on'][part][key], 1)}"

        rows = []
        for r in prefetch["runs"]:
            rows.append(
                [
                    f"{r['crowd']}, {r['agents']:,}",
                    r["planner"],
                    r["capacity"],
                    pair(r, "skin_ops", "forward"),
                    pair(r, "first", "forward"),
                    pair(r, "after_first", "forward"),
                    pair(r, "worst_after_first", "forward"),
                    pair(r, "skin_ops", "backward"),
                ]
            )
        parts.append(
            f"## Prefetch: off / on (LRU; skin ops per frame over {prefetch['frames']} frames)\n"
            + markdown(
                [
                    "crowd",
                    "planner",
                    "slots",
                    "playing forward",
                    "first frame",
                    "later frames",
                    "worst later frame",
                    "scrubbing backwards",
                ],
                rows,
            )
        )
    planners = _result(sections, "planners")
    if planners:
        names = [c for c in planners["rows"][0] if c not in ("agents", "speeds", "capacity")]
        rows = []
        for r in planners["rows"]:
            lo, hi = r["speeds"]
            speeds = f"all {lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
            rows.append(
                [f"{r['agents']:,}", speeds, r["capacity"]]
                + [f"{r[n]:,}" for n in names]
                + [_fmt(ratio(r["coherent"], r["paper"]), 3)]
            )
        parts.append(
            f"## Planners: total skin ops over {planners['frames']} frames "
            f"({planners['keys']} keys, LRU, scatter seed 1)\n"
            + markdown(["agents", "speeds", "slots", *names, "coherent / paper"], rows)
        )
        rows = [
            [f"{p['agents']:,}", p["capacity"], p["planner"]]
            + [f"{p['bakes'][name]:,}" for name in p["bakes"]]
            for p in planners["policies"]
        ]
        if rows:
            policies = list(planners["policies"][0]["bakes"])
            parts.append(
                "## Bakes per policy (speeds 1.0, same crowds)\n"
                + markdown(["agents", "slots", "planner", *policies], rows)
            )
    residency = _result(sections, "residency")
    if residency:

        def later_bakes(run):  # per action, keys baked after frame 0 (which fills the empty cache)
            def bakes(a):
                first, last = a["first_key"], a["first_key"] + a["keys"]
                return sum(frame[first:last].count("b") for frame in run["states"][1:])

            return ", ".join(f"{a['name']} {bakes(a)}" for a in residency["actions"])

        rows = [
            [
                crowd,
                name,
                f"{sum(run['bakes']):,}",
                f"{sum(run['bakes'][1:]):,}",
                later_bakes(run),
                f"{min(run['skinned'][1:], default=0)} to {max(run['skinned'][1:], default=0)}",
                _fmt((sum(run["bakes"]) + sum(run["skinned"])) / residency["frames"], 1),
            ]
            for crowd, runs in residency["crowds"].items()
            for name, run in runs.items()
        ]
        parts.append(
            f"## Cache residency ({residency['agents']:,} agents, {residency['cache_size']} slots, "
            f"paper planner, {residency['frames']} frames; bench_residency.png)\n"
            + markdown(
                [
                    "crowd",
                    "policy",
                    "keys baked",
                    "after frame 0",
                    "after frame 0, by action",
                    "agents skinned per frame after frame 0",
                    "skin ops per frame",
                ],
                rows,
            )
        )
    planner = _result(sections, "planner")
    if planner:
        names = list(next(iter(planner["agents"].values())))
        rows = [
            [f"{int(a):,}"]
            + [
                f"{_fmt(row[n]['plan_ms_median'], 3)} (max {_fmt(row[n]['plan_ms_max'], 2)})"
                for n in names
            ]
            + [_fmt(row[names[0]]["states_ms_median"], 3)]
            for a, row in planner["agents"].items()
        ]
        parts.append(
            f"## Planner ms per frame (median, cache {planner['cache_size']}, LRU)\n"
            + markdown(["agents", *names, "agent states"], rows)
        )
    locomotion = _result(sections, "locomotion")
    if locomotion:
        rows = []
        for name, c in locomotion["characters"].items():
            if "skipped" in c:
                rows.append([name, c["skipped"], "", "", "", "", ""])
                continue
            for label in ("matched", "unmatched"):
                r = c[label]
                rows.append(
                    [
                        f"{name} {c['action']}",
                        f"{c['source']}, {c['speed_m_s']:.2f} m/s",
                        label,
                        _fmt(r["mean_cm"], 3),
                        _fmt(r["p95_cm"], 3),
                        _fmt(r.get("max_cm"), 3),
                        f"{r['samples']:,}",
                    ]
                )
        first = next((c for c in locomotion["characters"].values() if "agents" in c), {})
        parts.append(
            f"## Foot sliding ({first.get('agents', 0)} agents round a street, speeds drifting "
            f"between 0.7 and 1.3 x the stride speed, {first.get('frames', 0)} frames; "
            "bench_locomotion.png)\n"
            + markdown(
                [
                    "character",
                    "travel (source, stride speed)",
                    "playback",
                    "mean cm/frame",
                    "95th pct cm/frame",
                    "max cm/frame",
                    "stance samples",
                ],
                rows,
            )
        )
    detail = _result(sections, "lod")
    if detail:
        rows = [
            [
                camera,
                name,
                _fmt(run["frame_ms"], 1),
                _fmt(run["speedup"]),
                f"{run['visible']:.0f}",
                " / ".join(f"{n:.0f}" for n in run.get("levels", [])),
                f"{100 * run['differing_8']:.2f}%",
                f"{100 * run['differing_2']:.2f}%",
            ]
            for camera, runs in detail["cameras"].items()
            for name, run in runs.items()
        ]
        levels = detail["levels"]
        cpu = detail["cpu"]
        parts.append(
            f"## Culling and levels of detail ({detail['agents']:,} agents, "
            f"{detail['resolution'][0]}x{detail['resolution'][1]}, levels of "
            f"{' / '.join(map(str, levels['triangles']))} triangles)\n"
            + markdown(
                [
                    "camera",
                    "run",
                    "frame ms",
                    "speed-up",
                    "visible",
                    "agents per level",
                    "pixels > 8/255",
                    "pixels > 2/255",
                ],
                rows,
            )
            + f"\n\nCPU at {cpu['agents']:,} agents, ms per frame: culling "
            f"{_fmt(cpu['cull_ms'])}, choice of level {_fmt(cpu['levels_ms'])}, planning "
            f"{_fmt(cpu['plan_ms'])}, together {_fmt(cpu['total_ms'])}"
        )
    if results.get("targets"):
        rows = [
            [
                t["name"],
                _fmt(t["measured"]),
                ""
                if t["target"] is None
                else (">= " if t["better"] == "higher" else "<= ") + _fmt(t["target"]),
                {True: "met", False: "MISSED", None: "report"}[t["met"]],
            ]
            for t in results["targets"]
        ]
        parts.append("## Targets\n" + markdown(["measure", "measured", "target", ""], rows))
    return "\n\n".join(parts)
