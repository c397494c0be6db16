"""Helpers for the scripts in tests/blender/: repository on sys.path, checks that fail loudly."""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def check(condition, message):
    """Fail the script (exit status 1) with one line, as inside Blender a raise may not suffice."""
    if not condition:
        sys.stderr.write(f"FAILED: {message}\n")
        sys.stderr.flush()
        sys.exit(1)


def rss_bytes() -> int:
    """Resident memory now (Linux), or 0 where /proc is absent."""
    try:
        pages = int(pathlib.Path("/proc/self/statm").read_text().split()[1])
    except OSError:
        return 0
    import resource

    return pages * resource.getpagesize()
