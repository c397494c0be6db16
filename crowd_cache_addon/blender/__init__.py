"""Blender-side code: character sources, extraction, action sampling, version differences
(compat.py), nothing-lost snapshots, the demo character, the EXR writer (bpy, never gpu)."""
