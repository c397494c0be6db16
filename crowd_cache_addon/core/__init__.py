"""The numpy-only core: animation model, crowd, keyframe cache, policies, planners, formats.

Nothing in this package may import bpy or gpu (tests/unit/test_layers.py checks it), so the whole
caching logic runs and is tested without Blender.
"""
