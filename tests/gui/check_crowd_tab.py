# gui-screen: 1200x3100
"""The Crowd tab as a user reads it, at the default sidebar width with every sub-panel open.

The UI is drawn at twice its scale (on a tall screen, so that every sub-panel fits) and read back
with tesseract. The check fails when a line is cut off (Blender then elides it with "..."), when a
Statistics row does not read "label value" with the add-on's own figure for that frame, or when
a sub-panel's content is missing.
"""

import pathlib
import re
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import guitest
from guitest import check, op

# Blender elides a label or name that does not fit with an ellipsis, which tesseract reads as
# two or three dots; a line of dots alone is a list's resize grip.
ELIDED = re.compile(r"[A-Za-z].*(\.\.|…)|(\.\.|…).*[A-Za-z]")


def cut_off(lines, where) -> list[str]:
    cut = [line["text"] for line in lines if ELIDED.search(line["text"])]
    return [f"{where}: lines cut off at the default sidebar width: {cut}"] if cut else []


def steps():
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    yield from guitest.readable_crowd_tab()
    ui = guitest.sidebar()
    guitest.record["sidebar_width_px"] = ui.width

    empty = guitest.ocr(ui, "crowd_tab_empty")
    problems = cut_off(empty, "the Crowd tab without a crowd")
    check(
        any("Select an armature" in line["text"] for line in empty),
        "the Crowd tab without a crowd does not say what to do",
    )

    rig = guitest.import_character("CesiumMan")
    guitest.select_only(rig)
    op(bpy.ops.crowd_cache.add_crowd)
    crowd = bpy.context.scene.crowd_cache.crowds[0]
    yield from guitest.crowd_drawn(crowd)
    yield 0.5
    lines = guitest.ocr(ui, "crowd_tab_closed_tools")
    tools = guitest.find_word(lines, "Tools")
    check(tools is not None, "no Tools sub-panel header in the Crowd tab")
    yield from guitest.click(ui, *tools)  # open the one sub-panel that starts closed
    yield from guitest.redraws(1)
    yield 0.5

    stats = dict(guitest.runtime(crowd).stats)
    lines = guitest.ocr(ui, "crowd_tab")
    problems += cut_off(lines, "the Crowd tab") + guitest.statistics_problems(lines, stats)
    check(not problems, "; ".join(problems))
    suggested = guitest.addon("ui.crowds").suggested_cache_size(bpy.context.scene, crowd)
    check(suggested is not None, "no suggested cache size once the crowd is built")
    check(
        any(re.search(rf"Suggested.*\b{suggested} slots", line["text"]) for line in lines),
        f"no line suggesting {suggested} slots",
    )
    text = "\n".join(line["text"] for line in lines)
    for label in ("Character", "Agents", "Keyframe Cache", "Statistics", "Tools"):
        check(
            re.search(rf"^.{{0,4}}\b{label}$", text, re.MULTILINE), f"no '{label}' sub-panel header"
        )
    words = " ".join(text.split())  # tesseract may break a button's text over two lines
    for button in ("Export Animation Texture", "Convert to Objects", "Benchmark"):
        check(button in words, f"the Tools sub-panel shows no '{button}' button")

    bpy.context.preferences.view.ui_scale = 1.0  # as a user sees it, for the record
    for _ in range(15):  # the panels slide to their new places, one redraw at a time
        ui.tag_redraw()
        yield 0.2
    guitest.screenshot("crowd_tab_scale_1")


guitest.run(steps)
