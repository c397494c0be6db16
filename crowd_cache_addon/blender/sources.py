"""Where a character comes from: a .blend's current scene, a .glb/.gltf/.fbx through Blender's own
importers, or the built-in demo. Each replaces the current file (the command line starts from an
empty one), so callers that must keep the user's file use blender.extract on it directly.
"""

from __future__ import annotations

import contextlib
import os
import sys

import bpy

from ..core.errors import CharacterError

IMPORTERS = {".glb": "gltf", ".gltf": "gltf", ".fbx": "fbx"}


def _empty_file():
    bpy.ops.wm.read_homefile(use_empty=True)


@contextlib.contextmanager
def _stdout_to_stderr():
    """Importers print progress on stdout; the command line keeps stdout for its JSON."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _silently(operator, **kwargs):
    """Run an importer with its chatter on stderr; a failure becomes one line of ours."""
    try:
        with _stdout_to_stderr():
            result = operator(**kwargs)
    except RuntimeError as error:
        first = str(error).strip().splitlines()[-1] if str(error).strip() else "import failed"
        raise CharacterError(f"file '{kwargs.get('filepath')}': cannot be read ({first})") from None
    if "FINISHED" not in result:
        raise CharacterError(f"file '{kwargs.get('filepath')}': the importer gave up ({', '.join(result)})")


def open_source(source: str):
    """Make `source` ("demo" or a path) the current file; returns the scene holding the character."""
    if source == "demo":
        from .demo_character import build_demo

        with _stdout_to_stderr():
            _empty_file()
            build_demo(bpy.context.scene)
        return bpy.context.scene
    path = os.path.abspath(source)
    if not os.path.isfile(path):
        raise CharacterError(f"file '{source}': does not exist")
    extension = os.path.splitext(path)[1].lower()
    if extension == ".blend":
        _silently(bpy.ops.wm.open_mainfile, filepath=path, load_ui=False)
    elif extension in IMPORTERS:
        with _stdout_to_stderr():
            _empty_file()
        _silently(getattr(bpy.ops.import_scene, IMPORTERS[extension]), filepath=path)
    else:
        raise CharacterError(f"file '{source}': unknown type '{extension}' "
                             "(use .blend, .glb, .gltf or .fbx, or 'demo')")
    return bpy.context.scene


def default_actions(source: str):
    """The demo's actions in their designed order; None (every action) for other sources."""
    if source == "demo":
        from .demo_character import DEMO_ACTIONS

        return list(DEMO_ACTIONS)
    return None
