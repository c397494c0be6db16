"""The mesh simplifier behind the levels of detail: zeux's meshoptimizer, through its Python
package (pinned in requirements.txt and shipped in the extension as a wheel), behind one function
so that another simplifier could replace it (docs/rendering.md, "Levels of detail").

`simplify(positions, triangles, target)` returns triangles over a subset of the vertices (the
simplifier only ever keeps original vertices, so every level indexes the one vertex buffer and
the one baked cache slot) and the geometric error it estimates, in the units of `positions`.
`available()` says whether the simplifier loads here (a platform without its wheel gets one
level of detail, the full mesh).
"""

from __future__ import annotations

import numpy as np

NAME = "meshoptimizer"


def _library():
    import meshoptimizer  # the compiled library is loaded on first use, never at import time

    return meshoptimizer


def available() -> bool:
    try:
        _library()
    except (ImportError, OSError):
        return False
    return True


def simplify(positions, triangles, target: int) -> tuple[np.ndarray, float]:
    """((t, 3) uint32 triangles of about `target` triangles over a subset of the vertices the
    input triangles use, meshoptimizer's own estimate of the error made, in the units of
    `positions`; core/lod.py measures the error itself, in the rest pose and skinned poses).

    Edge collapse (the topology kept, no error limit) first; where it stops short of 1.5 times
    the target (meshes cut by seams and borders), the sloppy simplifier (vertices merged on a
    grid) is taken if it comes nearer."""
    meshopt = _library()
    # Only the vertices the triangles use are handed over: the sloppy simplifier may otherwise
    # pick a vertex of the buffer that the triangles never reach (another level's).
    used, local = np.unique(np.asarray(triangles, dtype=np.int64).reshape(-1), return_inverse=True)
    points = np.ascontiguousarray(np.asarray(positions)[used], dtype=np.float32)
    indices = np.ascontiguousarray(local, dtype=np.uint32)
    wanted = max(3, 3 * int(target))
    scale = float(meshopt.simplify_scale(points))  # relative errors are fractions of this
    out, error = np.zeros_like(indices), np.zeros(1, dtype=np.float32)
    count = meshopt.simplify(
        out, indices, points, target_index_count=wanted, target_error=1.0, result_error=error
    )
    kept, estimate = out[:count].copy(), float(error[0]) * scale
    if count > 1.5 * wanted:
        sloppy = np.zeros_like(indices)
        count = meshopt.simplify_sloppy(
            sloppy, indices, points, target_index_count=wanted, target_error=1.0, result_error=error
        )
        if 3 <= count < len(kept):
            kept, estimate = sloppy[:count].copy(), float(error[0]) * scale
    if len(kept) < 3:
        return np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1, 3), 0.0
    return used[kept].astype(np.uint32).reshape(-1, 3), estimate
