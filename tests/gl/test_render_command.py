"""`python -m crowd_cache_addon render`: files, stats, chunked renders and bad input."""

import json
import os
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest
from conftest import ROOT

from crowd_cache_addon.__main__ import main

SMALL = ["--agents", "36", "--cache-size", "8", "--resolution", "96x64"]


def render(out, *options):
    """The command in its own process, as a farm worker runs it."""
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "crowd_cache_addon",
            "render",
            "demo",
            *SMALL,
            "--out",
            str(out),
            *options,
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    return result


def picture(path):
    return (plt.imread(path)[..., :3] * 255).round().astype(int)


def test_frames_and_stats(tmp_path):
    render(tmp_path, "--frames", "3:6")
    frames = [f"frame_{n:04d}.png" for n in range(3, 7)]
    assert sorted(os.listdir(tmp_path)) == frames + ["stats.json"]
    assert picture(tmp_path / "frame_0003.png").shape == (64, 96, 3)
    stats = json.loads((tmp_path / "stats.json").read_text())
    frames = stats["per_frame"]
    assert [f["frame"] for f in frames] == [3, 4, 5, 6]
    assert stats["cache"]["format"] == "compact" and stats["prefetch"] is False
    assert stats["cache"]["bytes_per_slot"] == 8 * stats["character"]["vertices"]
    assert stats["cache"]["bytes"] == 8 * stats["cache"]["bytes_per_slot"]
    for f in frames:
        assert f["blended"] + f["skinned"] == 36
        assert f["skin_ops"] == f["cache_updates"] + f["skinned"]
        assert f["resident"] <= 8
        assert f["bytes_resident"] == f["resident"] * stats["cache"]["bytes_per_slot"]
        assert f["cpu_ms"] > 0
        assert f["gpu_ms"] is None or f["gpu_ms"] >= 0
    assert frames[0]["cache_updates"] == 8  # a cold cache fills up on the first frame
    assert sum(f["cache_updates"] for f in frames[1:]) < 3 * 8
    # The same counts as the planner itself gives for the same crowd (the stats are the core's).
    from crowd_cache_addon import api
    from crowd_cache_addon.core.planner import Planner
    from crowd_cache_addon.render.sequence import crowd_for

    character, library = api.load_character("demo")
    crowd = crowd_for(character, library, 36, seed=0)
    planner = Planner(library.table, 8)
    for f in frames:
        expected = planner.plan(crowd.states_at(library.table, f["frame"] / 24.0)).stats
        assert (f["cache_updates"], f["blended"], f["hits"]) == (
            expected.cache_updates,
            expected.blended,
            expected.hits,
        )


def test_two_chunks_give_the_same_pictures_as_one_pass(tmp_path):
    whole, chunks = tmp_path / "whole", tmp_path / "chunks"
    render(whole, "--frames", "1:4")
    render(chunks, "--frames", "1:2", "--stats", str(tmp_path / "stats_1-2.json"))
    render(chunks, "--frames", "3:4", "--stats", str(tmp_path / "stats_3-4.json"))
    for n in range(1, 5):
        a, b = picture(whole / f"frame_{n:04d}.png"), picture(chunks / f"frame_{n:04d}.png")
        assert (np.abs(a - b).max(axis=2) > 2).mean() <= 0.001
    # The second chunk starts cold, so it bakes more on its first frame than the single pass did.
    one = json.loads((whole / "stats.json").read_text())["per_frame"]
    second = json.loads((tmp_path / "stats_3-4.json").read_text())["per_frame"]
    assert second[0]["cache_updates"] > one[2]["cache_updates"]


def test_culling_draws_the_same_pictures_and_counts_the_culled(tmp_path):
    """The eye view runs out of the picture: the agents it does not see are culled (neither
    planned nor drawn) and the pictures are those of --no-cull."""
    culled, every = tmp_path / "culled", tmp_path / "every"
    options = ["--frames", "1:3", "--view", "eye", "--agents", "144"]
    render(culled, *options)
    render(every, *options, "--no-cull")
    for n in range(1, 4):
        a, b = picture(culled / f"frame_{n:04d}.png"), picture(every / f"frame_{n:04d}.png")
        assert (np.abs(a - b).max(axis=2) > 2).mean() <= 0.001
    stats = json.loads((culled / "stats.json").read_text())
    assert stats["cull"] is True and stats["summary"]["culled"] > 0
    for f in stats["per_frame"]:
        assert f["blended"] + f["skinned"] == f["visible"] == 144 - f["culled"]
    plain = json.loads((every / "stats.json").read_text())
    assert plain["cull"] is False and plain["summary"]["culled"] == 0


@pytest.mark.parametrize(
    "options, words",
    [
        (["--agents", "0"], "--agents"),
        (["--resolution", "0x64"], "--resolution"),
        (["--resolution", "wide"], "--resolution"),
        (["--frames", "9:2"], "--frames"),
        (["--backend", "vulkan"], "--backend"),
        (["--mode", "fast"], "--mode"),
        (["--policy", "fifo"], "--policy"),
        (["--lod-error", "0"], "--lod-error"),
        (["--cache-size", "10000000"], "GPU limit of"),
        (["--cache-size", "1000000000"], "--cache-size"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, options, words):
    out = tmp_path / "out"
    argv = ["render", "demo", "--agents", "4", "--resolution", "32x32", "--out", str(out)]
    assert main(argv + options) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and words in err
    assert not out.exists()


def test_no_gpu_is_one_line_and_writes_nothing(tmp_path):
    # An EGL vendor list that names no driver: there is no OpenGL to be had.
    env = dict(os.environ, __EGL_VENDOR_LIBRARY_FILENAMES=str(tmp_path / "no-such-vendor.json"))
    out = tmp_path / "out"
    command = [
        sys.executable,
        "-m",
        "crowd_cache_addon",
        "render",
        "demo",
        "--agents",
        "4",
        "--resolution",
        "32x32",
        "--out",
        str(out),
    ]
    result = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    lines = [line for line in result.stderr.splitlines() if line.startswith("error")]
    assert result.returncode == 2 and len(lines) == 1 and "EGL" in lines[0], result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test_blender_and_moderngl_backends_give_the_same_pictures(tmp_path):
    # Each backend in its own process: a moderngl context and Blender's GPU never share one.
    render(tmp_path / "moderngl", "--frames", "2:3", "--backend", "moderngl")
    render(tmp_path / "blender", "--frames", "2:3", "--backend", "blender")
    for n in (2, 3):
        name = f"frame_{n:04d}.png"
        a, b = picture(tmp_path / "moderngl" / name), picture(tmp_path / "blender" / name)
        assert (np.abs(a - b).max(axis=2) > 2).mean() <= 0.001


def test_png_writer_round_trips_exactly(tmp_path):
    from crowd_cache_addon.render.png import write_png

    rng = np.random.default_rng(0)
    for channels in (3, 4):
        image = rng.integers(0, 256, (7, 5, channels), dtype=np.uint8)
        write_png(tmp_path / f"{channels}.png", image)
        assert np.array_equal((plt.imread(tmp_path / f"{channels}.png") * 255).round(), image)
    assert sorted(os.listdir(tmp_path)) == ["3.png", "4.png"]  # no partial files left


def test_the_demos_walking_part(tmp_path):
    """api.render_street: agents round a street play idle, walk or run by their speed, and the
    feet of the walkers and runners stay put while they stand (at most 1 cm per frame)."""
    from crowd_cache_addon import api

    stats = api.render_street("demo", str(tmp_path), agents=48, frames=(1, 24), resolution=(64, 36))
    assert sorted(p.name for p in tmp_path.glob("frame_*.png"))[-1] == "frame_0024.png"
    playing = {name for name, n in stats["actions"].items() if n}
    assert {"walk", "run"} <= playing <= {"idle", "walk", "run"}
    assert stats["foot_slide"]["samples"] > 100 and stats["foot_slide"]["p95_cm"] <= 1.0
    assert stats["agents"] == 48 and len(stats["per_frame"]) == 24
