"""Outputs that involve Blender: an EXR and its JSON layout appear together or not at all under
SIGTERM and SIGKILL at any moment; a saved shot's render interrupted while Blender starts, among
its frames or while its movie is encoded leaves whole frames, no statistics, no movie and no
temporary file; Ctrl-C while Blender starts is one word and 130; stdout carries results only,
never Blender's own log lines (importers, shader warnings); see docs/limits.md."""

import json
import os
import re
import signal
import subprocess
import sys
import time

import bpy
import numpy as np
import OpenEXR
import pytest
from conftest import ROOT, asset, wait_until_handling_signals
from fixtures_shot import build_shot

import crowd_cache_addon
from crowd_cache_addon.core import files

SHOT_SIZE = (96, 54)
PROGRESS = re.compile(r"^frame -?\d+ \(\d+/\d+\): ")


def command(*args):
    return [sys.executable, "-m", "crowd_cache_addon", *map(str, args)]


def pair(folder, name="robot"):
    """(EXR width, layout width) of the pair in `folder`, or None when neither is there."""
    exr, layout = folder / f"{name}.exr", folder / f"{name}.json"
    assert exr.exists() == layout.exists(), sorted(os.listdir(folder))
    if not exr.exists():
        return None
    with OpenEXR.File(str(exr)) as f:
        image = np.array(f.channels()["RGBA"].pixels)
    description = json.loads(layout.read_text())
    assert description["image"] == exr.name
    return image.shape[1], description["width"]


def export(source, out, rate="8"):
    done = subprocess.run(
        command("export-texture", source, "--rate", rate, "--out", out),
        cwd=ROOT,
        capture_output=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL])
def test_an_exr_and_its_layout_change_together_or_not_at_all(tmp_path, signum):
    source = asset("RobotExpressive")
    export(source, tmp_path / "robot.exr")
    old = pair(tmp_path)
    assert old[0] == old[1]
    outcomes = set()
    for delay in np.linspace(0.2, 1.6, 8):
        process = subprocess.Popen(
            command("export-texture", source, "--rate", "24", "--out", tmp_path / "robot.exr"),
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(delay)
        process.send_signal(signum)
        _, stderr = process.communicate(timeout=60)
        widths = pair(tmp_path)
        assert widths[0] == widths[1], widths  # the image and its layout belong together
        outcomes.add("new" if widths != old else "old")
        if signum == signal.SIGTERM and process.returncode != 0:
            assert process.returncode == 143 and stderr.strip().splitlines()[-1] == "interrupted"
            assert not [n for n in os.listdir(tmp_path) if files.is_temporary(n)]
        old = widths
    export(source, tmp_path / "robot.exr")  # what a SIGKILL left behind, it cleans away
    assert sorted(os.listdir(tmp_path)) == ["robot.exr", "robot.json"]
    assert "old" in outcomes  # killed before the renames at least once: nothing changed then


@pytest.fixture(scope="module")
def long_shot(tmp_path_factory):
    """A saved shot of 120 small frames (about 8 s to render here, 0.1 s of it the movie)."""
    crowd_cache_addon.register()
    try:
        folder = tmp_path_factory.mktemp("long-shot")
        return build_shot(folder / "shot.blend", frames=(1, 120), size=SHOT_SIZE)
    finally:
        crowd_cache_addon.unregister()
        bpy.ops.wm.read_homefile(use_empty=True)


def whole_pngs(folder) -> list[str]:
    """The frames in `folder`, each read whole by Blender's own loader at the shot's size."""
    names = sorted(os.listdir(folder)) if os.path.isdir(folder) else []
    for name in names:
        image = bpy.data.images.load(str(folder / name), check_existing=False)
        try:
            assert tuple(image.size) == SHOT_SIZE and image.has_data, name
        finally:
            bpy.data.images.remove(image)
    return names


def _wait_for(process, condition, seconds=120.0):
    deadline = time.monotonic() + seconds
    while not condition() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_saved_shot_interrupted_at_any_moment_leaves_whole_files(long_shot, tmp_path, signum):
    """Moments: Blender starting and the shot opening, among the frames (once the second is
    there), and while the movie is encoded (once a file of it is there); each is tried until it
    was hit (a render that finished first hit nothing)."""
    seen = set()
    for moment in ("opening", "opening", "frames", "movie", "movie", "movie"):
        if moment in seen:
            continue
        run = tmp_path / f"{moment}-{len(os.listdir(tmp_path))}"
        run.mkdir()
        out, movie = run / "frames", run / "shot.mp4"
        process = subprocess.Popen(
            command("render", long_shot, "--out", out, "--movie", movie),
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        wait_until_handling_signals(process)
        if moment == "opening":
            time.sleep(0.4)
        elif moment == "frames":
            _wait_for(process, lambda out=out: (out / "frame_0002.png").exists())
        else:
            _wait_for(process, lambda run=run: any("shot.mp4" in n for n in os.listdir(run)))
        process.send_signal(signum)
        stdout, stderr = process.communicate(timeout=120)
        if process.returncode == 0:
            continue
        assert process.returncode == 128 + signum, (moment, stderr[-3000:])
        assert stderr.strip().splitlines()[-1] == "interrupted", (moment, stderr[-3000:])
        assert "Traceback" not in stderr and stdout == "", (moment, stderr[-3000:])
        left = sorted(os.listdir(run))
        assert left in ([], ["frames"]), left  # no movie, and no temporary one
        frames = whole_pngs(out)  # and no statistics file among them
        if moment == "frames":
            assert frames[:2] == ["frame_0001.png", "frame_0002.png"], frames
        if moment == "movie":
            assert len(frames) == 120, frames  # every frame was there: the movie was cut
        seen.add(moment)
    assert seen == {"opening", "frames", "movie"}, seen


@pytest.mark.parametrize("subcommand", ["verify", "export-texture", "render SHOT.blend"])
def test_ctrl_c_while_blender_starts_is_one_word_and_130(tmp_path, subcommand, request):
    extra = ["--out", tmp_path / "x.exr"] if subcommand == "export-texture" else []
    argv = [subcommand, "demo"]
    if subcommand == "render SHOT.blend":
        argv, extra = ["render", request.getfixturevalue("long_shot")], ["--out", tmp_path]
    for delay in (0.0, 0.15, 0.3, 0.45, 0.6, 0.8):
        process = subprocess.Popen(
            command(*argv, *extra),
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        wait_until_handling_signals(process)
        time.sleep(delay)
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60)
        if process.returncode == 0:
            continue
        assert process.returncode == 130, stderr  # not a crash (-11) after a half-made Blender
        lines = [line for line in stderr.splitlines() if line.strip()]
        lines = [line for line in lines if not PROGRESS.match(line)]  # a render's own, if it began
        assert lines == ["interrupted"] and stdout == "", stderr
    assert not [n for n in os.listdir(tmp_path) if files.is_temporary(n)]


def test_stdout_carries_results_only(tmp_path):
    source = asset("RiggedSimple")  # its importer logs INFO lines; Blender warns about shaders
    verify = subprocess.run(
        command("verify", source), cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert verify.returncode == 0, verify.stderr
    assert json.loads(verify.stdout)["passed"]  # JSON and nothing else
    render = subprocess.run(
        command(
            "render",
            source,
            "--backend",
            "blender",
            "--agents",
            "4",
            "--frames",
            "1",
            "--resolution",
            "32x32",
            "--out",
            tmp_path / "frames",
        ),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert render.returncode == 0, render.stderr
    assert render.stdout.count("\n") == 1 and render.stdout.startswith("1 frame of 4 agents")
    exported = subprocess.run(
        command("export-texture", source, "--out", tmp_path / "t.exr"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert exported.returncode == 0 and json.loads(exported.stdout)["image"].endswith("t.exr")
    assert "INFO" not in exported.stdout + verify.stdout and "Saved" not in exported.stdout
