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
import importlib
import json
import os
import pathlib
import re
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


def op(operator, invoke: bool = False, undo: bool = False, **kwargs):
    """Run an operator in the 3D view, as from its menu or button; it must finish (or start
    running modal). invoke: as a click does (INVOKE_DEFAULT); undo: push an undo step, as the
    interface does for operators that have one (Python calls push none by default)."""
    with in_view3d():
        result = operator("INVOKE_DEFAULT" if invoke else "EXEC_DEFAULT", undo, **kwargs)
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
    """Wait until the add-on's draw callback has run `count` more times (asking the 3D view to
    redraw again now and then: a request made while the screen changes can be dropped)."""
    counters = addon("ui.state").counters
    target = counters["draw_calls"] + count
    deadline = time.perf_counter() + timeout
    while counters["draw_calls"] < target:
        check(time.perf_counter() < deadline, f"waited {timeout:.0f} s for the 3D view to redraw")
        view3d()[1].tag_redraw()
        yield 0.25


def redraws_without_addon(seconds: float = 1.0):
    """Redraw the 3D view for a while with nothing of the add-on left to count draws."""
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline:
        view3d()[1].tag_redraw()
        yield 0.2


def screen_point(region, x: float, y: float) -> tuple[int, int]:
    """X screen coordinates of a point in region pixels (origin at the region's bottom left)."""
    win = window()
    return int(win.x + region.x + x), int(win.height - (region.y + y) + win.y)


def xdotool(*args):
    subprocess.run(["xdotool", *map(str, args)], check=True)


def hover(region, x: float, y: float):
    xdotool("mousemove", *screen_point(region, x, y))


def click(region, x: float, y: float, *keys: str):
    """A left click at region pixels (x, y), with modifier keys held (e.g. "ctrl"); use as
    `yield from click(...)`."""
    hover(region, x, y)
    yield 0.3  # Blender must see the pointer there first
    for key in keys:
        xdotool("keydown", key)
    xdotool("click", "1")
    for key in reversed(keys):
        xdotool("keyup", key)


def type_into(region, x: float, y: float, text: str):
    """Edit the number or text field at (x, y) as a user does: double-click, select all, type,
    Enter (use as `yield from type_into(...)`)."""
    hover(region, x, y)
    yield 0.3  # Blender must see the pointer there first
    xdotool("click", "--repeat", "2", "1")
    yield 0.3
    xdotool("key", "ctrl+a")
    xdotool("type", text)
    xdotool("key", "Return")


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


def grab_view() -> np.ndarray:
    """The 3D view's own pixels: its region left of the sidebar, which overlaps it and changes
    with what the panels show."""
    view = view3d()[2]
    pixels = grab(view)
    ui = sidebar()
    if ui.width > 1 and view3d()[1].spaces.active.show_region_ui:
        pixels = pixels[:, : max(0, ui.x - view.x)]
    return pixels


# --- the extension and characters ----------------------------------------------------------------


def addon(module: str = ""):
    """The installed add-on's package (crowd_cache_addon inside the extension), or one of its
    modules by dotted name ("blender.demo_character")."""
    return importlib.import_module(".".join(filter(None, (MODULE, "crowd_cache_addon", module))))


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
    op(bpy.ops.import_scene.gltf, undo=True, filepath=str(CHARACTERS[name]))
    armatures = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    check(len(armatures) == 1, f"{name}: expected one armature, got {len(armatures)}")
    return armatures[0]


def demo_character():
    """Build the add-on's demo character in the current scene; returns its armature."""
    return addon("blender.demo_character").build_demo(bpy.context.scene)


def delete_startup_cube():
    """The startup file's cube would stand among the agents: delete it, as a user would."""
    cube = bpy.data.objects.get("Cube")
    if cube is not None:
        select_only(cube)
        op(bpy.ops.object.delete, undo=True)


def add_crowd(character):
    """Select the character's armature and press + in the Crowd tab; returns the new crowd."""
    select_only(character)
    op(bpy.ops.crowd_cache.add_crowd, undo=True)
    settings = bpy.context.scene.crowd_cache
    return settings.crowds[settings.active_index]


def frame_crowd(crowd, distance: float = 1.0):
    """Point the 3D view at the whole crowd (View All knows only objects, not the crowd)."""
    region_3d = view3d()[1].spaces.active.region_3d
    region_3d.view_location = (0.0, 0.0, 0.0)
    region_3d.view_distance = distance * 1.2 * max(crowd.area, 1e-3)
    view3d()[1].spaces.active.clip_end = max(1000.0, 10.0 * crowd.area)
    view3d()[1].spaces.active.clip_start = max(0.01, crowd.area / 10000.0)


def crowd_pixels(crowd) -> int:
    """How many pixels of the 3D view the crowd covers: the view with the crowd shown against
    the same view with it hidden (use as `n = yield from crowd_pixels(crowd)`)."""
    yield from redraws()
    shown = grab_view().astype(np.int16)
    crowd.enabled = False
    yield from redraws()
    hidden = grab_view().astype(np.int16)
    crowd.enabled = True
    yield from redraws()
    return int(np.count_nonzero(np.abs(shown - hidden).max(axis=2) > 8))


def select_only(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj


def character_meshes(rig) -> list:
    """The mesh objects of the armature's character, as the add-on finds them."""
    found = addon("blender.binding").character_meshes(rig, bpy.context.scene)
    return [binding.object for binding in found]


def converted(name: str, agents: int, rig) -> bool:
    """Whether Convert to Objects has made collection `name` whole: an armature per agent and a
    copy of each of the character's meshes."""
    collection = bpy.data.collections.get(name)
    if collection is None:
        return False
    kinds = [obj.type for obj in collection.objects]
    meshes = len(character_meshes(rig))
    return kinds.count("ARMATURE") == agents and kinds.count("MESH") == agents * meshes


def runtime(crowd):
    return addon("ui.state").peek(bpy.context.scene, crowd)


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


def readable_crowd_tab():
    """The Crowd tab at twice the UI scale, its 3D view maximised (Ctrl+Space) so that the
    sidebar gets the window's height: what ocr() reads best. Scripts that use it ask for a tall
    screen (`# gui-screen: 1200x2700`) to fit every sub-panel."""
    bpy.context.preferences.view.ui_scale = 2.0
    # An opaque sidebar: through a transparent one the grid and the crowd garble the text.
    bpy.context.preferences.system.use_region_overlap = False
    op(bpy.ops.screen.screen_full_area)
    yield 0.5
    yield from open_crowd_tab()


def ocr(region, name: str) -> list[dict]:
    """The text lines tesseract reads in a screenshot of `region` (saved as out/gui/<name>.png),
    top to bottom: {"text": ..., "words": [(word, x, y)]}, x and y in region pixels (origin at
    its bottom left). Light text on a dark theme: the crop is turned grey, negated and made black
    and white first (enlarging it made tesseract read Blender's 3 as 5)."""
    path = screenshot(name)
    left, top = screen_point(region, 0, region.height)
    crop = OUT / f"{name}_ocr.png"
    subprocess.run(
        [
            "convert",
            str(path),
            "-crop",
            f"{region.width}x{region.height}+{left}+{top}",
            "+repage",
            "-colorspace",
            "gray",
            "-negate",
            "-threshold",
            "50%",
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


def statistics_problems(lines, stats) -> list[str]:
    """What is wrong with the Statistics rows read in `lines` for the add-on's figures `stats`:
    each must read "label value" on a line of its own ([] when all do). tesseract misreads a digit
    now and then (3 for 5, 715% for 75%): a value may differ from the figure by one character."""
    expected = {
        "Agents": str(stats["agents"]),
        "Blended": str(stats["blended"]),
        "Skinned": str(stats["skinned"]),
        "Bakes": str(stats["cache_updates"]),
        "Hit rate": f"{stats['hit_rate']:.0%}",
        "Memory": re.compile(r"\d+\.\d MB"),  # these two change on every redraw: their form
        "Time": re.compile(r"\d+\.\d\d ms"),
    }
    problems = []
    for label, value in expected.items():
        found = [line["text"] for line in lines if line["text"].startswith(label + " ")]
        read = found[0][len(label) + 1 :] if len(found) == 1 else None
        if isinstance(value, re.Pattern):
            fits = read is not None and value.fullmatch(read)
        else:
            fits = read is not None and edit_distance(read, value) <= 1
        if not fits:
            shown = value.pattern if isinstance(value, re.Pattern) else value
            problems.append(f"Statistics: expected one line '{label} {shown}', read {found}")
    if problems and lines and lines[-1]["words"][-1][2] < 60:  # text down to the bottom edge
        problems.append("(the Crowd tab may run past the screen: ask for a taller gui-screen)")
    return problems


def edit_distance(a: str, b: str) -> int:
    """Levenshtein distance: insertions, deletions and substitutions turning a into b."""
    row = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        previous, row[0] = row[0], i
        for j, cb in enumerate(b, 1):
            previous, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, previous + (ca != cb))
    return row[-1]


# -- playback speed (check_playback_speed.py, check_lod_speed.py) ------------------------------

MIN_SECONDS, MIN_FRAMES = 3.0, 4  # each measurement runs for both at least


def play(name, crowd=None):
    """Frames per second of playback now: frame changes over at least MIN_SECONDS and
    MIN_FRAMES, the first change left out (it includes starting)."""
    times, stats = [], []

    def changed(_scene, _depsgraph=None):
        times.append(time.perf_counter())
        rt = runtime(crowd) if crowd is not None else None
        if rt is not None and rt.stats:  # the latest frame drawn
            stats.append((rt.stats["blended"], rt.stats["skinned"], rt.stats["ms"]))

    bpy.app.handlers.frame_change_post.append(changed)
    try:
        op(bpy.ops.screen.animation_play)
        yield from wait_until(
            lambda: len(times) >= MIN_FRAMES + 2 and times[-1] - times[1] >= MIN_SECONDS,
            f"{name}: playback",
            timeout=120,
        )
        with in_view3d():
            bpy.ops.screen.animation_cancel(restore_frame=False)
    finally:
        bpy.app.handlers.frame_change_post.remove(changed)
    frames = len(times) - 2
    seconds = times[-1] - times[1]
    result = {"name": name, "fps": frames / seconds, "frames": frames, "seconds": seconds}
    if stats:
        blended, skinned, _ = np.array(stats[1:]).sum(axis=0)
        result["blended_share"] = float(blended / max(1, blended + skinned))
        # The crowd's own draw callback (planning and drawing it), as the Statistics show.
        result["crowd_ms"] = float(np.median([ms for _, _, ms in stats[1:]]))
    print(f"playback {name}: {result['fps']:.2f} fps", flush=True)
    yield 0.5
    return result


def median_of(runs) -> dict:
    """One configuration's runs as one result: the median fps, every run's beside it."""
    fps = [run["fps"] for run in runs]
    result = dict(runs[0], fps=float(np.median(fps)), fps_runs=fps)
    if "crowd_ms" in runs[0]:
        result["crowd_ms"] = float(np.median([run["crowd_ms"] for run in runs]))
    result["frames"] = sum(run["frames"] for run in runs)
    result["seconds"] = sum(run["seconds"] for run in runs)
    return result
