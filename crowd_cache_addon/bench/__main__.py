"""One benchmark section in its own process:
python -m crowd_cache_addon.bench NAME PARAMS.json OUT.json

The bench command starts one of these per section, so that moderngl's standalone context and
Blender never share a process and a crash in one section leaves the others' results.
"""

import importlib
import json
import sys

MODULES = {
    "memory": "memory",
    "skin_ops": "simulation",
    "prefetch": "simulation",
    "planners": "simulation",
    "planner": "simulation",
    "residency": "residency",
    "blender_way": "blender_way",
    "project_way": "gpu",
    "figure4": "gpu",
    "scalability": "gpu",
    "locomotion": "locomotion",
    "blender_modes": "gpu",
    "lod": "lod",
}


def main(argv) -> int:
    from ..core import files
    from ..core.errors import CrowdCacheError

    name, params_path, out_path = argv
    module = importlib.import_module(f".{MODULES[name]}", __package__)
    with open(params_path, encoding="utf-8") as f:
        params = json.load(f)
    try:
        result = module.SECTIONS[name](params)
    except CrowdCacheError as error:  # no GPU, a limit...: the one line the report shows
        sys.stderr.write(f"{error}\n")
        return 2
    files.write_json(out_path, result)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
