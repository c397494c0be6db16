"""Where the add-on's files are: the one place that knows the shipped layout.

The repository and the installed extension zip share the same relative layout (shaders/ beside the
crowd_cache_addon package; tools/build_extension.py stages it that way), so one rule finds
shaders/ in both.
"""

import pathlib

PACKAGE_DIR = pathlib.Path(__file__).resolve().parent


def shaders_dir() -> pathlib.Path:
    """The shaders/ folder, in a repository checkout and in an installed extension alike."""
    return PACKAGE_DIR.parent / "shaders"
