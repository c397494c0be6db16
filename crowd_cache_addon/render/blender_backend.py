"""The Blender backend: the crowd renderer's GPU calls on Blender's `gpu` module.

Programs are declared through GPUShaderCreateInfo generated from interface.PROGRAMS (so they also
build on Vulkan and Metal); nothing here is written twice. Blender's GPU is initialised headless on
the first backend made (headless_gpu), never at import. Per-instance records travel in
GPUUniformBuf blocks, updated in place every frame (there is no storage buffer in the Python API
of Blender 4.2 to 5.0). What bpy 5.0 cannot do is worked around here: no partial texture uploads
(update_texture makes a new texture), no integer texture data at creation (an integer texture
starts cleared) and no integer read-back (a GPU copy into float halves, see
shaders/readback_*.glsl).

The gpu module has no glGetError: a texture it cannot make raises RuntimeError ("unknown error.
See console"), so every size is checked first (render/limits.py) and what it still refuses
becomes one GPUError line; nothing is left to draw empty.

Besides offscreen targets, CURRENT_FRAMEBUFFER draws into whatever framebuffer is bound with its
viewport as it is: what the 3D viewport's draw handler needs (viewport.py).
"""

from __future__ import annotations

import contextlib
import time

import bpy  # noqa: F401  (gpu and mathutils exist once bpy is imported)
import gpu
import mathutils
import numpy as np

from ..core.errors import CrowdCacheError, GPUError
from ..core.texture import DEFAULT_MAX_LAYERS, DEFAULT_MAX_SIZE
from .backend import Backend, signals_blocked, uniform_value
from .headless_gpu import ensure_gpu
from .interface import PROGRAMS, Program, Varying
from .limits import check_texture
from .shader_source import defines, library_source, readers

_INTEGER_FORMATS = ("RGBA32UI", "RG32UI")

# Test-only copy of an RGBA32UI texture into two RGBA32F ones (integer read-back is broken).
_READBACK = Program(
    name="readback",
    vertex=("lib_common.glsl", "readback_vert.glsl"),
    fragment=("readback_frag.glsl",),
    samplers=(("u_source", "UINT_2D"),),
    uniforms=(),
    inputs=(),
    varyings=(Varying("v_bits", "UVEC4", "flat"),),
    outputs=(("frag_low", "VEC4"), ("frag_high", "VEC4")),
    interface_name="readback_iface",
)


def create_info(program: Program) -> gpu.types.GPUShaderCreateInfo:
    """Blender's declaration of a program, generated from its interface entry."""
    info = gpu.types.GPUShaderCreateInfo()
    for name, value in defines(program).items():
        info.define(name, str(value))
    if program.structs:
        info.typedef_source("\n".join(struct.glsl for struct in program.structs))
    for binding, (name, struct) in enumerate(program.blocks):
        info.uniform_buf(binding, "uvec4", f"{name}[{struct.words}]")
    for binding, (name, kind) in enumerate(program.samplers):
        info.sampler(binding, kind, name)
    for name, kind in program.uniforms:
        info.push_constant(kind, name)
    for location, (name, kind) in enumerate(program.inputs):
        info.vertex_in(location, kind, name)
    if program.varyings:
        stage_interface = gpu.types.GPUStageInterfaceInfo(program.interface_name)
        for varying in program.varyings:
            getattr(stage_interface, varying.interpolation)(varying.type, varying.name)
        info.vertex_out(stage_interface)
    for location, (name, kind) in enumerate(program.outputs):
        info.fragment_out(location, kind, name)
    info.vertex_source("\n".join([*readers(program), library_source(program.vertex)]))
    info.fragment_source("\n".join([*readers(program), library_source(program.fragment)]))
    return info


class _Program:
    def __init__(self, spec: Program):
        self.spec = spec
        try:
            self.shader = gpu.shader.create_from_info(create_info(spec))
        except Exception as error:  # Blender prints the compiler log; ours names the program
            raise CrowdCacheError(
                f"shader '{spec.name}': Blender could not compile it ({error})"
            ) from None
        # Only the uniforms the compiler kept: setting one it optimised away raises.
        self.uniform_types = {name: kind for name, kind in spec.uniforms if self._active(name)}
        self.samplers = [name for name, _kind in spec.samplers]
        self.blocks = [name for name, _struct in spec.blocks]

    def _active(self, name) -> bool:
        try:
            self.shader.uniform_from_name(name)
        except ValueError:
            return False
        return True

    def set_uniform(self, name, value):
        kind = self.uniform_types.get(name)
        if kind is None:  # the renderer may pass uniforms a program does not use
            return
        value = uniform_value(kind, value)
        if kind == "INT":
            self.shader.uniform_int(name, value)
        elif kind == "BOOL":
            self.shader.uniform_bool(name, value)
        elif kind == "MAT4":
            self.shader.uniform_float(name, mathutils.Matrix(value.astype(np.float64).tolist()))
        else:
            self.shader.uniform_float(name, value)


class _Mesh:
    def __init__(self, attributes: dict, triangles: np.ndarray, levels=()):
        layout = gpu.types.GPUVertFormat()
        arrays = {}
        for name, values in attributes.items():
            arrays[name] = np.ascontiguousarray(values, dtype=np.float32)
            layout.attr_add(id=name, comp_type="F32", len=arrays[name].shape[1], fetch_mode="FLOAT")
        self.vertex_count = len(next(iter(arrays.values())))
        self.vertices = gpu.types.GPUVertBuf(layout, self.vertex_count)
        for name, values in arrays.items():
            self.vertices.attr_fill(name, values)
        # One index buffer and batch per level of detail, all over the same vertex buffer.
        self.indices = [
            gpu.types.GPUIndexBuf(type="TRIS", seq=np.ascontiguousarray(t, dtype=np.uint32))
            for t in (triangles, *levels)
        ]
        self.levels = [
            gpu.types.GPUBatch(type="TRIS", buf=self.vertices, elem=indices)
            for indices in self.indices
        ]
        self.points = gpu.types.GPUBatch(type="POINTS", buf=self.vertices)


def _new_texture(size, format, what, **options):
    """gpu.types.GPUTexture, its refusal as one line (sizes were checked before)."""
    try:
        return gpu.types.GPUTexture(size, format=format, **options)
    except (RuntimeError, ValueError) as error:
        raise GPUError(f"GPU: Blender could not make {what} ({error})") from None


# A framebuffer is made at each bind, over the target's textures, rather than kept: a GPU
# framebuffer belongs to the GPU context it was made in (textures are shared between contexts,
# framebuffers are not), and a target made by the viewport's draw is also drawn into from an
# operator (a playblast). Kept across them, Blender 4.3 in a real window failed the bind ("Level of
# bind mismatch"). Making one costs microseconds.


class _Target:
    """RGBA8 colour and a float depth buffer, as textures; a framebuffer over them at each bind."""

    def __init__(self, width: int, height: int, max_size: int):
        what = f"a {width}x{height} render target"
        check_texture(width, height, 0, max_size, None, what)
        self.size = (width, height)
        self.colour = _new_texture((width, height), "RGBA8", what)
        self.depth = _new_texture((width, height), "DEPTH_COMPONENT32F", what)
        self.has_depth = True

    def framebuffer(self):
        return gpu.types.GPUFrameBuffer(depth_slot=self.depth, color_slots=self.colour)


class _TextureTarget:
    def __init__(self, texture):
        self.size = (texture.width, texture.height)
        self.colour, self.depth = texture, None
        self.has_depth = False

    def framebuffer(self):
        return gpu.types.GPUFrameBuffer(color_slots=self.colour)


class _CurrentFramebuffer:
    """The framebuffer bound by the caller (a viewport), drawn into with the caller's viewport."""

    has_depth = True


CURRENT_FRAMEBUFFER = _CurrentFramebuffer()


@contextlib.contextmanager
def _bound(target):
    """Bind an offscreen target with a viewport of its size; put back the caller's afterwards."""
    if target is CURRENT_FRAMEBUFFER:
        yield
        return
    viewport = gpu.state.viewport_get()
    with target.framebuffer().bind():
        gpu.state.viewport_set(0, 0, *target.size)
        try:
            yield
        finally:
            gpu.state.viewport_set(*viewport)


class BlenderBackend(Backend):
    name = "blender"

    def __init__(self):
        ensure_gpu()
        self.max_texture_size = _limit(gpu.capabilities.max_texture_size_get(), DEFAULT_MAX_SIZE)
        self.max_texture_layers = _limit(
            gpu.capabilities.max_texture_layers_get(), DEFAULT_MAX_LAYERS
        )
        self.max_target_size = self.max_texture_size  # targets are textures here
        self._readback = None
        self._point_batches = {}  # texel count -> POINTS batch for the read-back copy
        self._last_target = None  # finish() reads a pixel of it
        self._timer_start = 0.0
        self._programs = {}  # name -> _Program: compiled once per backend, shared by its renderers

    def program(self, name):
        # Shaders never change, and every undo or file load makes new renderers: compiling again
        # each time was the largest cost of an undo step.
        if name not in self._programs:
            with signals_blocked():
                self._programs[name] = _Program(PROGRAMS[name])
        return self._programs[name]

    def texture(self, data, format, layered=False):
        data = np.asarray(data)
        if layered:
            layers, height, width = data.shape[:3]
            size, extra = (width, height), {"layers": layers}
        else:
            layers, (height, width) = 0, data.shape[:2]
            size, extra = (width, height), {}
        what = f"a {width}x{height}{f'x{layers}' if layered else ''} {format} texture"
        check_texture(width, height, layers, self.max_texture_size, self.max_texture_layers, what)
        if format in _INTEGER_FORMATS:
            # Blender takes only FLOAT data at creation; the one integer texture (the cache)
            # starts as zeros and is written by bake draws.
            if data.any():
                raise ValueError(f"Blender backend: an {format} texture can only start as zeros")
            texture = _new_texture(size, format, what, **extra)
            texture.clear(format="UINT", value=(0,) * data.shape[-1])
            return texture
        flat = np.ascontiguousarray(data, dtype=np.float32).ravel()
        buffer = gpu.types.Buffer("FLOAT", flat.size, flat)  # copied into the texture right away
        return _new_texture(size, format, what, data=buffer, **extra)

    def image_texture(self, data):
        layers, height, width = data.shape[:3]
        what = f"a {width}x{height}x{layers} RGBA8 texture"
        check_texture(width, height, layers, self.max_texture_size, self.max_texture_layers, what)
        # Blender takes float data only; the driver stores k / 255 as k again.
        flat = np.ascontiguousarray(data, dtype=np.float32).ravel() / 255.0
        buffer = gpu.types.Buffer("FLOAT", flat.size, flat)
        return _new_texture((width, height), "RGBA8", what, data=buffer, layers=layers)

    def update_texture(self, texture, data):
        # No partial uploads in bpy: a new texture of the same size replaces the old one.
        return self.texture(data, texture.format)

    def block(self, data):
        return gpu.types.GPUUniformBuf(np.ascontiguousarray(data))

    def update_block(self, block, data):
        block.update(np.ascontiguousarray(data))  # copies exactly the block's own size
        return block

    def mesh(self, attributes, triangles, levels=()):
        return _Mesh(attributes, triangles, levels)

    def target(self, width, height):
        return _Target(width, height, self.max_texture_size)

    def texture_target(self, texture):
        return _TextureTarget(texture)

    def clear(self, target, colour=(0.0, 0.0, 0.0, 1.0)):
        if target is CURRENT_FRAMEBUFFER:  # a viewport's picture is Blender's, never ours to clear
            return
        with _bound(target):
            framebuffer = gpu.state.active_framebuffer_get()
            if target.has_depth:
                framebuffer.clear(color=tuple(colour), depth=1.0)
            else:
                framebuffer.clear(color=tuple(colour))

    def draw(
        self,
        program,
        mesh,
        primitive,
        instances,
        target,
        textures,
        uniforms,
        depth=True,
        blocks=None,
        level=0,
    ):
        if instances <= 0:
            return
        self._last_target = target
        with _bound(target):
            gpu.state.depth_test_set("LESS_EQUAL" if depth else "NONE")
            gpu.state.depth_mask_set(bool(depth))
            gpu.state.face_culling_set("NONE")
            gpu.state.blend_set("NONE")
            gpu.state.program_point_size_set(primitive == "POINTS")
            shader = program.shader
            shader.bind()
            for name in program.samplers:
                shader.uniform_sampler(name, textures[name])
            for name in program.blocks:
                shader.uniform_block(name, blocks[name])
            for name, value in uniforms.items():
                program.set_uniform(name, value)
            batch = mesh.levels[level] if primitive == "TRIS" else mesh.points
            batch.draw_instanced(shader, instance_start=0, instance_count=int(instances))
            gpu.state.program_point_size_set(False)

    def read_pixels(self, target):
        width, height = target.size
        with _bound(target):
            framebuffer = gpu.state.active_framebuffer_get()
            pixels = framebuffer.read_color(0, 0, width, height, 4, 0, "UBYTE")
        return _buffer_array(pixels, (height, width, 4)).astype(np.uint8)[::-1].copy()

    def read_texture(self, texture):
        height, width = texture.height, texture.width
        if texture.format not in _INTEGER_FORMATS:
            return _buffer_array(texture.read(), (height, width, 4)).astype(np.float32)
        low, high = self._copy_to_float_halves(texture)
        channels = 2 if texture.format == "RG32UI" else 4
        words = low.astype(np.uint32) | (high.astype(np.uint32) << 16)
        return words[..., :channels].copy()

    def _copy_to_float_halves(self, texture):
        if self._readback is None:
            self._readback = _Program(_READBACK)
        size = (texture.width, texture.height)
        halves = [gpu.types.GPUTexture(size, format="RGBA32F") for _ in range(2)]
        framebuffer = gpu.types.GPUFrameBuffer(color_slots=halves)
        count = size[0] * size[1]
        if count not in self._point_batches:
            layout = gpu.types.GPUVertFormat()
            layout.attr_add(id="a_unused", comp_type="F32", len=1, fetch_mode="FLOAT")
            vertices = gpu.types.GPUVertBuf(layout, count)
            vertices.attr_fill("a_unused", np.zeros(count, dtype=np.float32))
            self._point_batches[count] = gpu.types.GPUBatch(type="POINTS", buf=vertices)
        viewport = gpu.state.viewport_get()
        with framebuffer.bind():
            gpu.state.viewport_set(0, 0, *size)
            gpu.state.depth_test_set("NONE")
            gpu.state.blend_set("NONE")
            gpu.state.program_point_size_set(True)
            self._readback.shader.bind()
            self._readback.shader.uniform_sampler("u_source", texture)
            self._point_batches[count].draw(self._readback.shader)
            gpu.state.program_point_size_set(False)
            gpu.state.viewport_set(*viewport)
        return [_buffer_array(half.read(), (size[1], size[0], 4)) for half in halves]

    def finish(self):
        # The gpu module has no glFinish; reading a pixel back waits for the queued work.
        if self._last_target is not None:
            with _bound(self._last_target):
                gpu.state.active_framebuffer_get().read_color(0, 0, 1, 1, 4, 0, "UBYTE")

    def gpu_timer_begin(self):
        self._timer_start = time.perf_counter()

    def gpu_timer_end(self):
        # The gpu module has no timer queries: this is the wall-clock time from the first command
        # to the end of finish(), an upper bound of the GPU time that includes issuing the draws.
        return (time.perf_counter() - self._timer_start) * 1e3

    def free(self, resource):
        # GPU objects are released when their last Python reference goes, so dropping ours is all.
        if resource is self._last_target:
            self._last_target = None
        if isinstance(resource, (_Target, _TextureTarget)):
            resource.colour = resource.depth = None
        elif isinstance(resource, _Mesh):
            resource.levels = resource.points = resource.vertices = resource.indices = None

    def driver_info(self):
        return {
            "GL_RENDERER": gpu.platform.renderer_get(),
            "GL_VERSION": gpu.platform.version_get(),
            "GL_VENDOR": gpu.platform.vendor_get(),
        }

    def close(self):
        self._readback = None
        self._point_batches.clear()
        self._programs.clear()


def _limit(reported, fallback: int) -> int:
    """A GPU limit as reported; some drivers report 0 or a negative number (Metal has), which
    means unknown: then the limit every desktop GPU meets."""
    reported = int(reported)
    return reported if reported > 0 else fallback


def _buffer_array(buffer, shape) -> np.ndarray:
    """A gpu.types.Buffer as a numpy array of `shape`, in memory order.

    np.asarray of a multi-dimensional Buffer is a scrambled view (its strides are reversed), so
    flatten it in Fortran order, which walks the memory in order.
    """
    return np.asarray(buffer).ravel(order="F").reshape(shape)
