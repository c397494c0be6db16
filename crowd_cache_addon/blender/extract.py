"""Reading a character out of the current Blender file: rest mesh, top-4 weights, sampled actions.

The character is what blender/binding.py says: the armature, every mesh its Armature modifiers
deform, and every mesh it carries (parented to a bone, or to the armature object). Weights are
what Blender's Armature modifier computes (blender/weights.py). Everything is in the scene's
world space as it stands before extraction (call it time 0): a bone's skinning matrix at time t is
    S_b(t) = A(t) P_b(t) R_b^-1 A(0)^-1
with A the armature's world matrix, P_b the posed and R_b the rest bone matrix (armature space),
so that S_b(t) applied to a rest vertex gives Blender's deformed vertex in world space. A mesh
parented to a bone is stored where it sits in the rest pose, so the same formula moves it. What
stays put (as Blender leaves unweighted vertices) or is carried by the armature object follows
the object bone, S(t) = A(t) A(0)^-1. Preserve Volume vertices also get the bones' dual
quaternion blocks (core/dual_quaternion.py). docs/characters.md lists every case.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from .. import simplify
from ..core import lod, root_motion
from ..core.animation import DEFAULT_RATE, Action, ActionTable
from ..core.character import (
    INFLUENCES,
    OBJECT_BONE,
    AnimationLibrary,
    Character,
    DrawVertices,
    WeightReport,
)
from ..core.dual_quaternion import BLOCK_ROWS, dual_quaternion_blocks
from ..core.errors import CharacterError
from ..core.skinning import keyframe_poses
from ..core.texture import TextureLayout, rows_per_bone
from . import binding, materials, sampling, snapshot, weights
from .binding import ARMATURE, BONE, MeshBinding, character_meshes

LOOP_TOLERANCE = (
    1e-3  # first and last pose this close (matrix entries, translation / diagonal) loop
)
CARRY_TOLERANCE = 1e-5  # a part off its carrier by more than this (of the diagonal) is refused
BEFORE_TOLERANCE = 1e-5  # modifiers before the armature changing the shape by more: a warning
FLOAT_STEP = 2.0**-23  # float32 spacing near 1, relative: positions far out round this much
FAR_TOLERANCE = 1e-4  # verify's threshold; rounding beyond it out there earns a warning


@dataclass
class Part:
    """One mesh object of the character and where its vertices sit in Character.positions."""

    object: bpy.types.Object
    start: int
    count: int
    bone: str | None = None  # the parent bone of a rigid part; None otherwise
    binding: MeshBinding | None = None
    placed: np.ndarray | None = None  # (4, 4) the object's matrix the rest positions used
    corners: np.ndarray | None = None  # (8, 3) its local bounding box, to check it is carried


# --- finding the character --------------------------------------------------------------------


def _deforms_no_mesh(armature) -> CharacterError:
    return CharacterError(
        f"armature '{armature.name}': deforms no mesh (no Armature modifier "
        "points at it and no mesh is parented to it)"
    )


def find_armature(scene, name: str | None = None):
    """The scene's character armature: the one named, or the only one that has meshes."""
    armatures = [ob for ob in scene.objects if ob.type == "ARMATURE"]
    if name is not None:
        for ob in armatures:
            if ob.name == name:
                return ob
        raise CharacterError(
            f"armature '{name}': not in scene '{scene.name}' (armatures: "
            f"{', '.join(a.name for a in armatures) or 'none'})"
        )
    rigs = [a for a in armatures if character_meshes(a, scene)]
    if len(rigs) == 1:
        return rigs[0]
    if len(rigs) > 1:
        raise CharacterError(
            f"scene '{scene.name}': {len(rigs)} characters "
            f"({', '.join(a.name for a in rigs)}); choose one with --armature"
        )
    if armatures:
        raise _deforms_no_mesh(armatures[0])
    meshes = [ob.name for ob in scene.objects if ob.type == "MESH"]
    if meshes:
        raise CharacterError(
            f"mesh '{meshes[0]}': no armature in scene '{scene.name}' to animate it"
        )
    raise CharacterError(f"scene '{scene.name}': no armature and no mesh")


# --- rest mesh and weights --------------------------------------------------------------------


def _vectors(collection, name: str, width: int = 3, dtype=np.float32) -> np.ndarray:
    flat = np.empty(len(collection) * width, dtype=dtype)
    collection.foreach_get(name, flat)
    return flat.reshape(-1, width).astype(np.float64 if dtype == np.float32 else np.int64)


def _rest_coordinates(mesh) -> np.ndarray:
    keys = mesh.shape_keys
    if keys is not None and keys.reference_key is not None:
        return _vectors(keys.reference_key.data, "co")
    return _vectors(mesh.vertices, "co")


def _transform(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def _transform_normals(matrix: np.ndarray, normals: np.ndarray) -> np.ndarray:
    n = normals @ np.linalg.inv(matrix[:3, :3])  # inverse transpose, applied to row vectors
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


@dataclass
class _Geometry:
    positions: np.ndarray  # (V, 3) local
    normals: np.ndarray
    triangles: np.ndarray  # (T, 3) local indices
    groups: weights.Memberships
    group_names: list[str]
    corners: materials.Corners  # the triangles' corners: material slots and UVs


def _read(mesh, group_names, positions) -> _Geometry:
    mesh.calc_loop_triangles()
    return _Geometry(
        positions,
        _vectors(mesh.vertices, "normal"),
        _vectors(mesh.loop_triangles, "vertices", dtype=np.int32),
        weights.memberships(mesh),
        group_names,
        materials.read_corners(mesh),
    )


def _geometry(part: MeshBinding) -> _Geometry:
    """The geometry Blender gives the Armature modifier: the mesh data, or where modifiers come
    before it, the object evaluated with them alone (shape keys at their basis)."""
    ob = part.object
    if not part.before:
        return _read(ob.data, [g.name for g in ob.vertex_groups], _rest_coordinates(ob.data))
    later = [m for m in ob.modifiers if m.show_viewport and m.name not in part.before]
    saved = (ob.show_only_shape_key, ob.active_shape_key_index)
    try:
        for m in later:
            m.show_viewport = False
        ob.show_only_shape_key, ob.active_shape_key_index = True, 0
        evaluated = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
        mesh = evaluated.to_mesh()
        try:
            names = [g.name for g in evaluated.vertex_groups]
            return _read(mesh, names, _vectors(mesh.vertices, "co"))
        finally:
            evaluated.to_mesh_clear()
    finally:
        for m in later:
            m.show_viewport = True
        ob.show_only_shape_key, ob.active_shape_key_index = saved


def top_influences(dense: np.ndarray, order: np.ndarray):
    """Top-4 bone indices and weights per vertex of (V, B) weights, renormalised, in Blender's
    order of accumulation (`order`, smaller first); and what trimming cost."""
    count, bones = dense.shape
    if bones < INFLUENCES:  # padding columns stay zero
        dense = np.pad(dense, ((0, 0), (0, INFLUENCES - bones)))
        order = np.pad(order, ((0, 0), (0, INFLUENCES - bones)), constant_values=1 << 30)
    total = dense.sum(axis=1)
    ranked = np.argsort(-dense, axis=1, kind="stable")
    indices = ranked[:, :INFLUENCES]
    report = WeightReport()
    trimmed = (dense > 0).sum(axis=1) > INFLUENCES
    report.vertices_trimmed = int(trimmed.sum())
    if report.vertices_trimmed:
        dropped = np.take_along_axis(dense, ranked[:, INFLUENCES : INFLUENCES + 1], axis=1)[:, 0]
        report.max_dropped_weight = float((dropped / np.where(total > 0, total, 1.0)).max())
    kept = np.take_along_axis(dense, indices, axis=1)
    rank = np.where(kept > 0, np.take_along_axis(order, indices, axis=1), 1 << 31)
    resort = np.argsort(rank, axis=1, kind="stable")  # Blender's order among the kept four
    indices = np.take_along_axis(indices, resort, axis=1)
    kept = np.take_along_axis(kept, resort, axis=1)
    kept = kept / kept.sum(axis=1, keepdims=True)
    indices = np.where(kept > 0, indices, 0)
    return indices.astype(np.uint16), kept.astype(np.float32), report


def _driven_keys(mesh, armature) -> list[str]:
    """Names of the shape keys whose drivers read the armature (correctives)."""
    keys = mesh.shape_keys
    anim = keys.animation_data if keys is not None else None
    if anim is None:
        return []
    found = []
    for fcurve in anim.drivers:
        targets = (t.id for v in fcurve.driver.variables for t in v.targets)
        if any(t == armature for t in targets) and fcurve.data_path.startswith("key_blocks["):
            name = fcurve.data_path.split('"')[1]
            if name not in found:
                found.append(name)
    return found


# --- the whole character ----------------------------------------------------------------------


class Rig:
    """The armature, its parts and rest data, gathered from the file's current state."""

    def __init__(self, armature, scene=None):
        self.scene = scene or bpy.context.scene
        self.armature = armature
        if armature.type != "ARMATURE":
            raise CharacterError(
                f"object '{armature.name}': is a {armature.type.lower()}, not an armature"
            )
        bones = armature.data.bones
        if len(bones) == 0:
            raise CharacterError(f"armature '{armature.name}': has no bones")
        self.bone_names = [b.name for b in bones]
        self.bone_index = {name: i for i, name in enumerate(self.bone_names)}
        self.rest = sampling.matrices(bones, "matrix_local")
        self.parents = np.array([self.bone_index[b.parent.name] if b.parent else -1 for b in bones])
        self.deform = np.array([b.use_deform for b in bones], dtype=bool)
        self.bindings = character_meshes(armature, self.scene)
        if not self.bindings:
            raise _deforms_no_mesh(armature)
        for problem in binding.problems(self.bindings):
            raise CharacterError(problem)
        # Evaluated, not the object's own matrix_world: right after an undo or redo that one can
        # still be stale (docs/characters.md).
        depsgraph = bpy.context.evaluated_depsgraph_get()
        self.world0 = np.array(armature.evaluated_get(depsgraph).matrix_world, dtype=np.float64)
        scale = np.linalg.norm(self.world0[:3, :3], axis=0)
        if scale.min() <= 1e-8 * max(scale.max(), 1e-30):
            raise CharacterError(
                f"armature '{armature.name}': its world scale "
                f"({', '.join(f'{x:g}' for x in scale)}) is zero on an axis"
            )
        self.scale_warning = None
        if scale.max() > scale.min() * (1 + 1e-4):
            self.scale_warning = (
                f"armature '{armature.name}': non-uniform world scale "
                f"({', '.join(f'{x:.3g}' for x in scale)}); shading normals "
                "are approximate"
            )
        bone_bind = np.linalg.inv(self.world0 @ self.rest)  # R_b^-1 A(0)^-1
        self.inverse_bind = np.concatenate([bone_bind, np.linalg.inv(self.world0)[None]])
        self.object_bone: int | None = None  # set by character(): the index when used
        self.dual_quaternions = False  # set by character(): some vertex uses them
        self.parts: list[Part] = []

    @property
    def palette(self) -> list[str]:
        """Bone names of the skinning palette: the armature's, then the object bone if used."""
        return self.bone_names + ([OBJECT_BONE] if self.object_bone is not None else [])

    def _posed(self, armature_eval):
        return (
            np.array(armature_eval.matrix_world, dtype=np.float64),
            sampling.matrices(armature_eval.pose.bones, "matrix"),
        )

    def pose(self, armature_eval) -> np.ndarray:
        """(palette, 3, 4) skinning matrices of the evaluated armature's current pose."""
        world, posed = self._posed(armature_eval)
        matrices = world @ np.concatenate([posed, np.eye(4)[None]]) @ self.inverse_bind
        return matrices[: len(self.palette), :3, :]

    def dual_quaternion_pose(self, armature_eval) -> np.ndarray:
        """(palette, 5, 4) dual quaternion blocks of the current pose; the object bone's is zero
        (it is mixed in linearly)."""
        world, posed = self._posed(armature_eval)
        blocks = np.zeros((len(self.palette), BLOCK_ROWS, 4))
        blocks[: len(self.bone_names)] = dual_quaternion_blocks(
            posed, self.rest, world, self.world0
        )
        return blocks

    def _weights(self, part: MeshBinding, geometry: _Geometry, world, warnings, report):
        """(V, B + 1) weights of one part (the last column: stays put) and its warnings."""
        ob, count = part.object, len(geometry.positions)
        dense = np.zeros((count, len(self.bone_names) + 1))
        order = np.zeros(dense.shape, dtype=np.int64)
        if part.follows == BONE:
            dense[:, self.bone_index[part.bone]] = 1.0
            return dense, order
        if part.follows == ARMATURE:
            dense[:, -1] = 1.0
            return dense, order
        points = _transform(np.linalg.inv(self.world0) @ world, geometry.positions)
        found = weights.influence(
            part.modifiers, geometry.groups, geometry.group_names, self.bones, points
        )
        deforming = {n for n, d in zip(self.bone_names, self.bones.deform) if d}
        if found.non_finite:
            warnings.append(
                f"mesh '{ob.name}': {found.non_finite} vertices have NaN or infinite bone "
                "weights; they stay put, as in Blender"
            )
        if geometry.group_names and not deforming.intersection(geometry.group_names):
            warnings.append(
                f"mesh '{ob.name}': none of its vertex groups "
                f"({', '.join(geometry.group_names)}) names a deforming "
                f"bone of armature '{self.armature.name}'"
            )
        unweighted = found.unweighted - found.non_finite
        if unweighted:
            warnings.append(
                f"mesh '{ob.name}': {unweighted} of {count} vertices have no "
                "bone weight; they stay put, as in Blender"
            )
        report.vertices_unweighted += unweighted
        return found.weights, found.order

    def character(self) -> Character:
        """The rest mesh and weights of every part (fills self.parts)."""
        self.parts = []
        self.object_bone, self.dual_quaternions = None, False
        self.bones = weights.bones_of(self.armature)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        evaluated = self.armature.evaluated_get(depsgraph)
        world_now, posed_now = self._posed(evaluated)
        current = world_now @ posed_now @ self.inverse_bind[:-1]  # S_b(0), places rigid parts
        positions, normals, triangles, influences, flags = [], [], [], [], []
        corner_materials, corner_uvs = [], []
        looks = materials.Collector()
        start, warnings, report = 0, [], WeightReport()
        for part in self.bindings:
            ob = part.object
            if ob.mode == "EDIT":
                raise CharacterError(
                    f"mesh '{ob.name}': is in edit mode; leave it to read the mesh"
                )
            geometry = _geometry(part)
            count = len(geometry.positions)
            if count == 0 or len(geometry.triangles) == 0:
                warnings.append(
                    f"mesh '{ob.name}': has no {'faces' if count else 'vertices'}, left out"
                )
                continue
            world = np.array(ob.evaluated_get(depsgraph).matrix_world, dtype=np.float64)
            if part.follows == BONE:  # rigid: undo the bone's current pose so S_b(0) puts it back
                world = np.linalg.inv(current[self.bone_index[part.bone]]) @ world
            tris = geometry.triangles
            material, uv = looks.part(ob, geometry.corners)
            if np.linalg.det(world[:3, :3]) < 0:  # mirrored: keep the faces turned outwards
                tris, uv = tris[:, [0, 2, 1]], uv[:, [0, 2, 1]]
            corner_materials.append(np.repeat(material[:, None], 3, axis=1))
            corner_uvs.append(uv)
            positions.append(_transform(world, geometry.positions))
            normals.append(_transform_normals(world, geometry.normals))
            triangles.append(tris + start)
            influences.append(self._weights(part, geometry, world, warnings, report))
            flags.append(np.full(count, part.preserve_volume))
            lo, hi = geometry.positions.min(axis=0), geometry.positions.max(axis=0)
            corners = np.array([[(lo, hi)[(i >> a) & 1][a] for a in range(3)] for i in range(8)])
            self.parts.append(Part(ob, start, count, part.bone, part, world, corners))
            start += count
            if part.after:
                warnings.append(
                    f"mesh '{ob.name}': modifiers after the Armature modifier are left out: "
                    f"{', '.join(part.after)}"
                )
        if not self.parts:
            raise CharacterError(
                f"armature '{self.armature.name}': nothing to draw ({'; '.join(warnings)})"
            )
        dense = np.concatenate([d for d, _ in influences])
        order = np.concatenate([o for _, o in influences])
        if not dense[:, -1].any():  # nothing stays put and nothing rides the object: no bone
            dense, order = dense[:, :-1], order[:, :-1]
        else:
            self.object_bone = len(self.bone_names)
        indices, kept, trimmed = top_influences(dense, order)
        for part in self.parts:
            rows = slice(part.start, part.start + part.count)
            over = int(((dense[rows] > 0).sum(axis=1) > INFLUENCES).sum())
            if over:
                worst = np.sort(dense[rows], axis=1)[:, -INFLUENCES - 1]
                share = worst / dense[rows].sum(axis=1)
                warnings.append(
                    f"mesh '{part.object.name}': {over} vertices have more than "
                    f"{INFLUENCES} bone influences; kept the top {INFLUENCES} "
                    f"(largest dropped weight {share.max():.3g})"
                )
        report.vertices_trimmed = trimmed.vertices_trimmed
        report.max_dropped_weight = trimmed.max_dropped_weight
        all_positions = np.concatenate(positions)
        self.diagonal = float(np.linalg.norm(all_positions.max(axis=0) - all_positions.min(axis=0)))
        reach = float(np.abs(all_positions).max())
        if FLOAT_STEP * reach > FAR_TOLERANCE * self.diagonal:
            warnings.append(
                f"armature '{self.armature.name}': the character reaches {reach:,.0f} units from "
                f"the world origin ({reach / self.diagonal:,.0f} times its size), where single "
                f"precision keeps positions to {FLOAT_STEP * reach / self.diagonal:.1g} of its "
                "size only"
            )
        dual_quaternion = np.concatenate(flags)
        self.dual_quaternions = bool(dual_quaternion.any())
        if self.scale_warning:
            warnings.append(self.scale_warning)
        warnings += self._shape_key_warnings()
        if looks.warning():
            warnings.append(looks.warning())
        all_triangles = np.concatenate(triangles).astype(np.uint32)
        draw = DrawVertices.of_corners(
            all_triangles, np.concatenate(corner_uvs), np.concatenate(corner_materials)
        )
        return Character(
            name=self.armature.name,
            positions=all_positions.astype(np.float32),
            normals=np.concatenate(normals).astype(np.float32),
            triangles=all_triangles,
            bone_indices=indices,
            bone_weights=kept,
            bone_names=list(self.palette),
            inverse_bind=self.inverse_bind[: len(self.palette)].astype(np.float32),
            weights=report,
            warnings=warnings,
            dual_quaternion=dual_quaternion if self.dual_quaternions else None,
            object_bone=self.object_bone,
            materials=looks.materials,
            images=looks.images,
            draw=draw,
        )

    def _shape_key_warnings(self) -> list[str]:
        keyed = [
            p.object.name
            for p in self.parts
            if p.object.data.shape_keys is not None and len(p.object.data.shape_keys.key_blocks) > 1
        ]
        out = []
        if keyed:
            out.append(
                f"shape keys are not part of matrix-palette skinning, left out: {', '.join(keyed)}"
            )
        for part in self.parts:
            driven = _driven_keys(part.object.data, self.armature)
            if driven:
                out.append(
                    f"mesh '{part.object.name}': shape keys driven by armature "
                    f"'{self.armature.name}' (correctives) are left out, so the look changes: "
                    f"{', '.join(driven)}"
                )
        return out

    def samplings(self, rate, actions=None, rates=None) -> list[sampling.Sampling]:
        """Where each chosen action is sampled (validated before anything is evaluated)."""
        available = sampling.armature_actions(self.armature)
        if actions is None:
            chosen = available
            if not chosen:
                raise CharacterError(
                    f"armature '{self.armature.name}': has no actions (no active "
                    "action and no NLA strips)"
                )
        else:
            slots = {a.name: s for a, s in available}
            chosen = []
            for name in actions:
                action = bpy.data.actions.get(name)
                if action is None:
                    raise CharacterError(
                        f"action '{name}': not in the file (actions: "
                        f"{', '.join(a.name for a, _ in available) or 'none'})"
                    )
                chosen.append((action, slots.get(name)))
            if not chosen:
                raise CharacterError(f"armature '{self.armature.name}': no actions chosen")
        fps = sampling.fps_of(self.scene)
        return [
            sampling.keyframe_times(
                action,
                sampling.slot_for(self.armature, action, slot),
                sampling.action_rate(action, rate, rates),
                fps,
            )
            for action, slot in chosen
        ]

    def _check_carried(self, action_sampling, frame, depsgraph, matrices):
        """Refuse a part that leaves what carries it (its bone, or the armature object): the
        crowd moves it by that bone's matrix alone."""
        world = np.array(self.armature.evaluated_get(depsgraph).matrix_world, dtype=np.float64)
        by_object = world @ np.linalg.inv(self.world0)
        for part in self.parts:
            carrier = by_object
            if part.bone is not None:
                carrier = np.vstack([matrices[self.bone_index[part.bone]], [0, 0, 0, 1]])
            now = np.array(part.object.evaluated_get(depsgraph).matrix_world, dtype=np.float64)
            expected = _transform(carrier @ part.placed, part.corners)
            if np.abs(_transform(now, part.corners) - expected).max() > CARRY_TOLERANCE * (
                self.diagonal
            ):
                what = f"bone '{part.bone}'" if part.bone else f"armature '{self.armature.name}'"
                raise CharacterError(
                    f"mesh '{part.object.name}': moves away from {what} in action "
                    f"'{action_sampling.action.name}' (frame {frame:g}); the crowd can only "
                    "carry a mesh that stays with its armature or its bone"
                )

    def sample(self, action_sampling: sampling.Sampling, on_keyframe=None):
        """(keyframes, palette, 3, 4) skinning matrices of one action, and its (keyframes,
        palette, 5, 4) dual quaternion blocks or None; on_keyframe(k, depsgraph) is called at
        each keyframe while the pose is there (verify reads Blender's mesh in it)."""
        sampling.play_alone(self.armature, action_sampling.action, action_sampling.slot)
        out = np.empty((len(action_sampling.frames), len(self.palette), 3, 4))
        blocks = None
        if self.dual_quaternions:
            blocks = np.empty((len(action_sampling.frames), len(self.palette), BLOCK_ROWS, 4))
        for k, frame in enumerate(
            action_sampling.frames
        ):  # a loop over keyframes; bones are vectorised
            sampling.go_to(self.scene, frame)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            evaluated = self.armature.evaluated_get(depsgraph)
            out[k] = self.pose(evaluated)
            if blocks is not None:
                try:
                    blocks[k] = self.dual_quaternion_pose(evaluated)
                except ValueError:
                    mesh = next(p.object.name for p in self.parts if p.binding.preserve_volume)
                    raise CharacterError(
                        f"mesh '{mesh}': Preserve Volume needs armature "
                        f"'{self.armature.name}' to keep its scale, but action "
                        f"'{action_sampling.action.name}' changes it (frame {frame:g})"
                    ) from None
            self._check_carried(action_sampling, frame, depsgraph, out[k])
            if on_keyframe is not None:
                on_keyframe(k, depsgraph)
        return out, blocks


def detect_loop(m: np.ndarray, diagonal: float) -> bool:
    """First and last pose equal within LOOP_TOLERANCE (translations relative to the diagonal)."""
    first, last = m[0], m[-1]
    rotation = np.abs(first[:, :, :3] - last[:, :, :3]).max()
    translation = np.abs(first[:, :, 3] - last[:, :, 3]).max() / max(diagonal, 1e-12)
    return bool(rotation <= LOOP_TOLERANCE and translation <= LOOP_TOLERANCE)


def build_library(
    rig: Rig, character: Character, samplings, sampled, motions=None, loops=None
) -> AnimationLibrary:
    actions, matrices, blocks, found = [], [], [], []
    for action_sampling, (m, d) in zip(samplings, sampled):
        m, d, motion, loop = _root_motion(rig, character, action_sampling, m, d, motions, loops)
        name = action_sampling.action.name
        actions.append(Action(name, len(action_sampling.frames), action_sampling.rate, loop))
        matrices.append(m.astype(np.float32))
        blocks.append(None if d is None else d.astype(np.float32))
        found.append(motion)
    return AnimationLibrary(
        ActionTable(actions),
        list(rig.palette),
        matrices,
        blocks if rig.dual_quaternions else None,
        found,
    )


# --- root motion (core/root_motion.py does the work; docs/characters.md, "Root motion") ---------


def _root_motion(rig: Rig, character: Character, action_sampling, m, blocks, motions, loops):
    """(matrices and dual quaternion blocks for the crowd, Motion, loop) of one sampled action:
    its travel found, its mode (motions[name], else the action's crowd_cache_motion property,
    else AUTO) applied. A travelling action loops when its poses repeat once the straight travel
    is taken out; a loop whose ends still differ (marked as one) is closed first
    (root_motion.close_loop). The object bone, when the palette has it, is one more root."""
    palette = len(rig.palette)
    heads = root_motion.bone_heads(rig.inverse_bind[:palette])
    parents = np.append(rig.parents, -1)[:palette]
    deform = np.append(rig.deform, False)[:palette]
    action = action_sampling.action
    loop = sampling.action_loop(action, loops)
    if loop is None:
        loop = detect_loop(root_motion.straightened(m, heads, parents), character.diagonal)
    if loop:
        m, blocks = root_motion.close_loop(m, heads, parents, blocks)
    mode = sampling.action_motion(action, motions)
    if mode not in root_motion.MODES:
        raise CharacterError(
            f"action '{action.name}': root motion mode must be one of "
            f"{', '.join(root_motion.MODES)}, got '{mode}'"
        )
    return root_motion.analyse(
        m, heads, parents, deform, action_sampling.duration, loop, mode, blocks
    ) + (loop,)


def extract(
    armature_obj,
    rate=DEFAULT_RATE,
    actions=None,
    rates=None,
    progress=None,
    motions=None,
    loops=None,
):
    """(Character, AnimationLibrary) of an armature in the current file, which is left exactly as
    it was (also when extraction fails halfway). progress(done, total) is called per action.
    motions[name]: the action's root motion mode (core/root_motion.MODES; default AUTO);
    loops[name]: whether it loops (default: its crowd_cache_loop property, else detected)."""
    with snapshot.preserved():
        rig = Rig(armature_obj)
        character = rig.character()
        samplings = rig.samplings(rate, actions, rates)
        TextureLayout(
            max(len(p.frames) for p in samplings),
            rows_per_bone(rig.dual_quaternions) * len(rig.palette),
            len(samplings),
            rows_per_bone(rig.dual_quaternions),
        ).check()  # refuse before sampling what the GPU cannot hold
        sampled = []
        for i, action_sampling in enumerate(samplings):
            sampled.append(rig.sample(action_sampling))
            if progress is not None:
                progress(i + 1, len(samplings))
        character.warnings += watch_before(rig, samplings)
    _check_finite(character, sampled, samplings)
    library = build_library(rig, character, samplings, sampled, motions, loops)
    if simplify.available():  # where the simplifier's wheel is missing: the full mesh only
        poses = keyframe_poses(character, library)
        character.detail = lod.make_levels(
            character.positions, character.triangles, simplify.simplify, poses
        )
    return character, library


def _check_finite(character, sampled, samplings):
    if not np.isfinite(character.positions).all():
        raise CharacterError(f"armature '{character.name}': mesh positions contain NaN or infinity")
    for action_sampling, (m, d) in zip(samplings, sampled):
        if not np.isfinite(m).all() or (d is not None and not np.isfinite(d).all()):
            raise CharacterError(
                f"action '{action_sampling.action.name}': the sampled pose contains NaN or infinity"
            )


def watch_before(rig: Rig, samplings) -> list[str]:
    """Warnings for parts whose modifiers before the Armature modifier change their shape in an
    action: the crowd keeps the shape they had at extraction. Evaluates the parts with their
    Armature modifiers (and what follows) off, at every keyframe; only where such modifiers are.
    Call inside snapshot.preserved()."""
    watched = [p for p in rig.parts if p.binding.before]
    if not watched:
        return []
    rest = {}
    for part in watched:
        ob = part.object
        for m in ob.modifiers:
            if m.show_viewport and m.name not in part.binding.before:
                m.show_viewport = False
        ob.show_only_shape_key, ob.active_shape_key_index = True, 0
        rest[ob.name] = _evaluated_coordinates(ob)
    warnings = []
    for action_sampling in samplings:
        sampling.play_alone(rig.armature, action_sampling.action, action_sampling.slot)
        for frame in action_sampling.frames:  # a loop over keyframes
            sampling.go_to(rig.scene, frame)
            for part in list(watched):
                now = _evaluated_coordinates(part.object)
                before = rest[part.object.name]
                size = max(float(np.linalg.norm(before.max(0) - before.min(0))), 1e-12)
                if (
                    now.shape != before.shape
                    or np.abs(now - before).max() > BEFORE_TOLERANCE * size
                ):
                    watched.remove(part)
                    warnings.append(
                        f"mesh '{part.object.name}': modifiers before the Armature modifier "
                        f"({', '.join(part.binding.before)}) change its shape in action "
                        f"'{action_sampling.action.name}'; the crowd keeps the shape it had "
                        "when read"
                    )
            if not watched:
                return warnings
    return warnings


def _evaluated_coordinates(ob) -> np.ndarray:
    evaluated = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    try:
        return _vectors(mesh.vertices, "co")
    finally:
        evaluated.to_mesh_clear()


def deformed_positions(parts, depsgraph=None) -> np.ndarray:
    """(V, 3) world positions of Blender's own evaluated meshes, in Character vertex order."""
    depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
    out = []
    for part in parts:
        evaluated = part.object.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        try:
            if len(mesh.vertices) != part.count:
                raise CharacterError(
                    f"mesh '{part.object.name}': its modifiers change the vertex count "
                    f"({part.count} to {len(mesh.vertices)}); only the Armature "
                    "modifier can be compared"
                )
            out.append(
                _transform(
                    np.array(evaluated.matrix_world, dtype=np.float64),
                    _vectors(mesh.vertices, "co"),
                )
            )
        finally:
            evaluated.to_mesh_clear()
    return np.concatenate(out)


def pin_shape_keys(parts) -> list[str]:
    """Show only the basis shape of every part with shape keys (the snapshot restores it)."""
    pinned = []
    for part in parts:
        keys = part.object.data.shape_keys
        if keys is not None and len(keys.key_blocks) > 1:
            part.object.show_only_shape_key = True
            part.object.active_shape_key_index = 0
            pinned.append(part.object.name)
    return pinned


def leave_out_after(parts) -> list[str]:
    """Turn off the modifiers after each part's Armature modifier, which the crowd leaves out
    (the snapshot turns them back on); returns 'mesh: modifier' of each."""
    off = []
    for part in parts:
        for name in part.binding.after:
            part.object.modifiers[name].show_viewport = False
            off.append(f"{part.object.name}: {name}")
    return off
