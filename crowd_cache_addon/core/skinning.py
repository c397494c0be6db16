"""Reference skinning on the CPU: the oracle the GPU passes are tested against.

Linear blend skinning: a vertex is sum_i w_i M[bone_i] (p, 1); normals are skinned by the
matrices' 3x3 part. Vertices flagged `dual_quaternion` (Blender's Preserve Volume) blend their
bones' dual quaternions instead (core/dual_quaternion.py), in Blender's order and with its sign
test; a weight on the character's object bone (what stays put moves with the armature object)
is mixed in linearly, as Blender mixes a vertex with where it stands. shaders/lib_skinning.glsl
is the same arithmetic.

The pose at blend weight w between keyframes k and k + 1 is the mix of the two skinned keyframe
positions; normals are normalised per keyframe, mixed and normalised again: exactly what blending
two baked cache entries does, so cache and skinning agree.
"""

from __future__ import annotations

import numpy as np

from .character import AnimationLibrary, Character


def _normalise(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)


def _linear(matrices, indices, weights, positions, normals):
    blended = np.einsum("vi,virc->vrc", weights, matrices[indices])  # (V, 3, 4)
    p = np.einsum("vrc,vc->vr", blended[:, :, :3], positions) + blended[:, :, 3]
    n = np.einsum("vrc,vc->vr", blended[:, :, :3], normals)
    return p, n


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """|q|^2 times v rotated by (V, 4) quaternions q (not normalised, as Blender's matrix M)."""
    w, u = q[:, :1], q[:, 1:]
    return v * (w * w - (u * u).sum(1, keepdims=True)) + 2 * (
        u * (u * v).sum(1, keepdims=True) + w * np.cross(u, v)
    )


def _dual_quaternion(matrices, blocks, indices, weights, positions, normals):
    """Blender's dual-quaternion blend of the four influences (mul_v3m3_dq), plus the linear part
    of object-bone weights (their quaternion row is zero)."""
    homogeneous = np.concatenate([positions, np.ones((len(positions), 1))], axis=1)
    real = np.zeros((len(positions), 4))
    dual = np.zeros((len(positions), 4))
    deformed = np.zeros((len(positions), 1))
    still_p = np.zeros_like(positions)
    still_n = np.zeros_like(normals)
    for i in range(indices.shape[1]):  # the four influence slots, in order; vertices vectorised
        block = blocks[indices[:, i]]  # (V, 5, 4)
        q = block[:, 0]
        w = weights[:, i : i + 1]
        is_bone = (q * q).sum(1, keepdims=True) > 0  # the object bone has no quaternion
        m = matrices[indices[:, i]]
        carried = np.where(is_bone, 0.0, w)
        still_p += carried * (np.einsum("vrc,vc->vr", m[:, :, :3], positions) + m[:, :, 3])
        still_n += carried * np.einsum("vrc,vc->vr", m[:, :, :3], normals)
        signed = np.where((q * real).sum(1, keepdims=True) < 0, -w, w) * is_bone
        real += signed * q
        dual += signed * np.einsum("vrc,vc->vr", block[:, 1:], homogeneous)
        deformed += w * is_bone
    length2 = (real * real).sum(1, keepdims=True)
    scale = np.where(length2 > 0, deformed / np.where(length2 > 0, length2, 1.0), 0.0)
    w, u = real[:, :1], real[:, 1:]
    translation = 2 * (w * dual[:, 1:] - dual[:, :1] * u + np.cross(u, dual[:, 1:]))
    p = still_p + scale * (_rotate(real, positions) + translation)
    n = still_n + scale * _rotate(real, normals)
    return p, n


def skin(
    character: Character, matrices: np.ndarray, dual_quaternions: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Skin the rest mesh with one keyframe's (B, 3, 4) matrices (and its (B, 5, 4) dual
    quaternion blocks, needed when the character has Preserve Volume vertices); returns (V, 3)
    positions and unit normals."""
    m = np.asarray(matrices, dtype=np.float64)
    indices = character.bone_indices.astype(np.int64)
    weights = character.bone_weights.astype(np.float64)
    positions = character.positions.astype(np.float64)
    normals = character.normals.astype(np.float64)
    p, n = _linear(m, indices, weights, positions, normals)
    flagged = character.dual_quaternion
    if flagged is not None and flagged.any():
        if dual_quaternions is None:
            raise ValueError(f"character '{character.name}': needs dual quaternion blocks")
        rows = np.flatnonzero(flagged)
        p[rows], n[rows] = _dual_quaternion(
            m,
            np.asarray(dual_quaternions, dtype=np.float64),
            indices[rows],
            weights[rows],
            positions[rows],
            normals[rows],
        )
    return p, _normalise(n)


def skin_positions(
    character: Character, matrices: np.ndarray, dual_quaternions: np.ndarray | None = None
) -> np.ndarray:
    """Skinned positions only, for many poses at once: (K, B, 3, 4) matrices (and (K, B, 5, 4)
    dual quaternion blocks when the character has Preserve Volume vertices) -> (K, V, 3) float32.

    Linear blend skinning of every pose is one matrix product: with A[v, 4b + c] = weight of bone
    b at v times (v, 1)[c] and M[4b + c, 3k + r] = row r, column c of bone b's matrix in pose k,
    the positions are A @ M. Preserve Volume vertices are then blended as skin() blends them, one
    pose at a time (a loop over poses, the vertices vectorised)."""
    m = np.asarray(matrices, dtype=np.float64)
    poses, bones = m.shape[:2]
    vertices = character.vertex_count
    weights = np.zeros((vertices, bones))
    rows = np.repeat(np.arange(vertices), character.bone_indices.shape[1])
    np.add.at(weights, (rows, character.bone_indices.ravel()), character.bone_weights.ravel())
    homogeneous = np.concatenate([character.positions, np.ones((vertices, 1))], axis=1)
    a = (weights[:, :, None] * homogeneous[:, None, :]).reshape(vertices, 4 * bones)
    stacked = m.transpose(1, 3, 0, 2).reshape(4 * bones, 3 * poses)
    out = (a @ stacked).reshape(vertices, poses, 3).transpose(1, 0, 2)
    if character.uses_dual_quaternions:
        if dual_quaternions is None:
            raise ValueError(f"character '{character.name}': needs dual quaternion blocks")
        flagged = np.flatnonzero(character.dual_quaternion)
        indices = character.bone_indices.astype(np.int64)[flagged]
        influence = character.bone_weights.astype(np.float64)[flagged]
        positions = character.positions.astype(np.float64)[flagged]
        blocks = np.asarray(dual_quaternions, dtype=np.float64)
        for k in range(poses):
            out[k, flagged] = _dual_quaternion(
                m[k], blocks[k], indices, influence, positions, positions
            )[0]
    return np.ascontiguousarray(out, dtype=np.float32)


def skin_keyframe(character: Character, library: AnimationLibrary, action: int, keyframe: int):
    blocks = library.dual_quaternions
    return skin(
        character,
        library.matrices[action][keyframe],
        None if blocks is None else blocks[action][keyframe],
    )


def skin_between(
    character: Character, library: AnimationLibrary, action: int, keyframe: int, weight: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pose at weight w in [0, 1] between keyframes k and k + 1 of an action."""
    p0, n0 = skin_keyframe(character, library, action, keyframe)
    if weight == 0.0:
        return p0, n0
    p1, n1 = skin_keyframe(character, library, action, keyframe + 1)
    return (1.0 - weight) * p0 + weight * p1, _normalise((1.0 - weight) * n0 + weight * n1)


def keyframe_poses(character, library, most: int = 8) -> np.ndarray:
    """(K, V, 3) skinned positions of up to `most` keyframes: a few of every action, spread over
    it (the poses a level of detail's error is measured in, core/lod.py)."""
    per_action = max(1, most // max(1, len(library.matrices)))
    matrices, blocks = [], []
    for a, keys in enumerate(library.matrices):  # a loop over actions
        for k in np.unique(np.linspace(0, len(keys) - 1, per_action + 1)[:-1].round().astype(int)):
            matrices.append(keys[k])
            if library.dual_quaternions is not None:
                blocks.append(library.dual_quaternions[a][k])
    matrices, blocks = matrices[:most], blocks[:most]
    return skin_positions(character, np.stack(matrices), np.stack(blocks) if blocks else None)
