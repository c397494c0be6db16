"""What the GUI checks share: drive a real Blender window the way a user does, step by step.

A check is a generator given to run(). Blender calls it from a timer, so the window's event loop
keeps running between steps: each `yield SECONDS` lets Blender redraw, play and fire its own
timers for that long. The first exception fails the check; run() writes the outcome to
out/gui/<check>.json and quits Blender (tests/gui/runner.py reads both).

    import guitest
    from guitest import check

    def steps():
        yield from guitest.install_extension()
        yield from guitest.add_character("CesiumMan")
        ...
        guitest.screenshot("my_check")

    guitest.run(steps)

Operators run in the window's 3D view (in_view3d), the extension is installed from the zip by
Blender's own operator, screenshots come from the X screen (ImageMagick's `import`), mouse and keys
from xdotool. Blender's offscreen screenshot operator gives black images under Xvfb.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import subprocess
import sys
import time
import traceback

import bpy
import numpy as np

OUT = pathlib.Path(os.environ["CROWD_CACHE_GUI_OUT"])
ZIP = os.environ["CROWD_CACHE_ZIP"]
ASSETS = pathlib.Path(os.environ["CROWD_CACHE_ASSETS"])
RESULT = pathlib.Path(os.environ["CROWD_CACHE_GUI_RESULT"])
MODULE = "bl_ext.user_default.crowd_cache"
CHARACTERS = {"CesiumMan": ASSETS / "CesiumMan" / "CesiumMan.glb"}


class CheckFailed(AssertionError):
    pass


def check(condition, message: str):
    if not condition:
        raise CheckFailed(message)


def run(steps, **facts):
    """Drive the generator `steps()` from a timer; record the outcome and quit when it ends.
    `facts` and whatever the steps put into `record` are saved with the outcome."""
    generator = steps()
    started = time.perf_counter()

    def tick():
        try:
            wait = next(generator)
        except StopIteration:
            finish(True, "")
            return None
        except Exception as error:
            traceback.print_exc()
            finish(False, f"{type(error).__name__}: {error}")
            return None
        return max(0.01, float(wait or 0.0))

    def finish(passed: bool, error: str):
        record.update(facts, passed=passed, error=error, seconds=time.perf_counter() - started)
        RESULT.write_text(json.dumps(record, indent=1, default=str))
        sys.stdout.flush()
        with in_window():
            bpy.ops.wm.quit_blender()

    # persistent: the timer must survive the file loads some checks do.
    bpy.app.timers.register(tick, first_interval=0.5, persistent=True)


record: dict = {}


# --- the window ----------------------------------------------------------------------------------


def window():
    return bpy.context.window_manager.windows[0]


def view3d():
    """(window, area, region) of the largest 3D view."""
    win = window()
    area = max(
        (a for a in win.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height
    )
    return win, area, next(r for r in area.regions if r.type == "WINDOW")


def sidebar():
    return next(r for r in view3d()[1].regions if r.type == "UI")


@contextlib.contextmanager
def in_window():
    win = window()
    with bpy.context.temp_override(window=win, screen=win.screen):
        yield


@contextlib.contextmanager
def in_view3d():
    win, area, region = view3d()
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        yield


def op(operator, *args, **kwargs):
    """Run an operator in the 3D view, as from its menu or button; it must finish."""
    with in_view3d():
        result = operator(*args, **kwargs)
    check(
        result & {"FINISHED", "RUNNING_MODAL"},
        f"{operator.idname_py()} returned {sorted(result)}",
    )
    return result


def wait_until(condition, what: str, timeout: float = 30.0, step: float = 0.1):
    """Yield to Blender until condition() is true; fail naming `what` after `timeout` s."""
    deadline = time.perf_counter() + timeout
    while not condition():
        check(time.perf_counter() < deadline, f"waited {timeout:.0f} s for {what}")
        yield step


def redraws(count: int = 2, timeout: float = 30.0):
    """Wait until the add-on's draw callback has run `count` more times."""
    counters = addon().ui.state.counters
    target = counters["draw_calls"] + count
    view3d()[1].tag_redraw()
    yield from wait_until(
        lambda: counters["draw_calls"] >= target, "the viewport to redraw", timeout
    )


def screen_point(region, x: float, y: float) -> tuple[int, int]:
    """X screen coordinates of a point in region pixels (origin at the region's bottom left)."""
    win = window()
    return int(win.x + region.x + x), int(win.height - (region.y + y) + win.y)


def xdotool(*args):
    subprocess.run(["xdotool", *map(str, args)], check=True)


def click(region, x: float, y: float):
    xdotool("mousemove", *screen_point(region, x, y), "click", "1")


# --- pictures ------------------------------------------------------------------------------------


def screenshot(name: str) -> pathlib.Path:
    """The whole X screen as out/gui/<name>.png."""
    path = OUT / f"{name}.png"
    subprocess.run(["import", "-window", "root", str(path)], check=True)
    return path


def grab(region=None) -> np.ndarray:
    """The screen (or one region of the window) as an (h, w, 3) uint8 array, top row first."""
    win = window()
    raw = subprocess.run(
        ["import", "-window", "root", "-depth", "8", "rgb:-"], check=True, capture_output=True
    ).stdout
    height = len(raw) // (3 * win.width)
    pixels = np.frombuffer(raw, np.uint8).reshape(height, -1, 3)
    if region is None:
        return pixels
    left, top = screen_point(region, 0, region.height)
    return pixels[top : top + region.height, left : left + region.width]


# --- the extension and characters ----------------------------------------------------------------


def addon():
    """The installed add-on's package (crowd_cache_addon inside the extension)."""
    return sys.modules[MODULE].crowd_cache_addon


def install_extension():
    """Install and enable the zip as Install from Disk does."""
    op(
        bpy.ops.extensions.package_install_files,
        repo="user_default",
        filepath=ZIP,
        enable_on_install=True,
    )
    yield 0.2
    check(MODULE in bpy.context.preferences.addons, f"{MODULE} is not enabled after install")
    check(hasattr(bpy.types.Scene, "crowd_cache"), "Scene.crowd_cache is missing after install")


def import_character(name: str):
    """Import a shared character with File > Import > glTF; returns its armature."""
    before = set(bpy.data.objects)
    op(bpy.ops.import_scene.gltf, filepath=str(CHARACTERS[name]))
    armatures = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    check(len(armatures) == 1, f"{name}: expected one armature, got {len(armatures)}")
    return armatures[0]


def select_only(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj


def runtime(crowd):
    return addon().ui.state.peek(bpy.context.scene, crowd)


def crowd_drawn(crowd):
    """Wait until the crowd is built and its latest frame drawn in the viewport."""
    yield from wait_until(
        lambda: (rt := runtime(crowd)) is not None and rt.stats.get("drawn"),
        f"crowd '{crowd.name}' to be built and drawn",
        timeout=60,
    )


# --- the sidebar and what it shows ---------------------------------------------------------------


def open_crowd_tab():
    """Open the 3D view's sidebar (N) on its Crowd tab: Ctrl+Tab over the sidebar goes to the
    next tab, as a user would (the active tab cannot be set from Python)."""
    space = view3d()[1].spaces.active
    space.show_region_ui = True
    yield 0.5
    ui = sidebar()
    scale = bpy.context.preferences.view.ui_scale
    # Over the tabs themselves, at the sidebar's right edge: elsewhere Ctrl+Tab is not for them.
    xdotool("mousemove", *screen_point(ui, ui.width - 8 * scale, ui.height - 60 * scale))
    for _ in range(12):
        if ui.active_panel_category == "Crowd":
            ui.tag_redraw()
            yield 0.5
            return
        xdotool("key", "ctrl+Tab")
        yield 0.3
    check(False, f"the sidebar never showed the Crowd tab (it shows {ui.active_panel_category})")


def ocr(region, name: str) -> list[dict]:
    """The text lines tesseract reads in a screenshot of `region` (saved as out/gui/<name>.png),
    top to bottom: {"text": ..., "words": [(word, x, y)]}, x and y in region pixels (origin at
    its bottom left). Light text on a dark theme: the crop is turned grey and negated first."""
    path = screenshot(name)
    left, top = screen_point(region, 0, region.height)
    crop = OUT / f"{name}_ocr.png"
    subprocess.run(
        [
            "convert",
            str(path),
            "-crop",
            f"{region.width}x{region.height}+{left}+{top}",
            "-colorspace",
            "gray",
            "-negate",
            str(crop),
        ],
        check=True,
    )
    tsv = subprocess.run(
        ["tesseract", str(crop), "-", "--psm", "4", "tsv"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    lines: dict[tuple, list] = {}
    for row in tsv.splitlines()[1:]:
        fields = row.split("\t")
        if len(fields) < 12 or not fields[11].strip():
            continue
        x, y, w, h = map(int, fields[6:10])
        key = tuple(map(int, fields[1:5]))
        lines.setdefault(key, []).append(
            (fields[11].strip(), x + w / 2, region.height - (y + h / 2))
        )
    ordered = sorted(lines.values(), key=lambda words: -words[0][2])
    result = [{"text": " ".join(w[0] for w in words), "words": words} for words in ordered]
    (OUT / f"{name}_ocr.txt").write_text("\n".join(line["text"] for line in result) + "\n")
    return result


def find_word(lines, word: str):
    """(x, y) of the first word read as `word`, else None."""
    for line in lines:
        for text, x, y in line["words"]:
            if text == word:
                return x, y
    return None
