"""Blender-side code: extraction, action sampling, the demo character (bpy, never gpu)."""
