"""The moderngl backend: a standalone headless OpenGL context (EGL), for the command line, tests and
benchmarks without Blender. Never use it in a process that also draws with Blender's gpu module.

OpenGL reports a failed upload or draw only through glGetError (a texture over the size limit is
made empty, with GL_INVALID_VALUE, and draws nothing): sizes are checked before each texture is
made (render/limits.py), and the error flag is read after every upload and after each frame's
draws (`check_errors`), so that no GL error is ever ignored.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import GPUError, GPUUnavailableError, LimitError
from .backend import Backend, signals_blocked, uniform_value
from .interface import PROGRAMS, UNIFORM_BLOCK_BYTES
from .limits import check_texture
from .shader_source import glsl_sources

# Backend texture format -> (moderngl dtype, numpy dtype, components)
_FORMATS = {
    "RGBA32F": ("f4", np.float32, 4),
    "RGBA32UI": ("u4", np.uint32, 4),
    "RG32UI": ("u4", np.uint32, 2),
}


class _Mesh:
    def __init__(self, ctx, attributes, triangles, levels=()):
        self.ctx = ctx
        self.buffers = {
            name: ctx.buffer(np.ascontiguousarray(a, dtype=np.float32).tobytes())
            for name, a in attributes.items()
        }
        self.components = {name: a.shape[1] for name, a in attributes.items()}
        # One index buffer per level of detail, all over the same vertex buffers.
        sets = [triangles, *levels]
        self.indices = [
            ctx.buffer(np.ascontiguousarray(t, dtype=np.uint32).tobytes()) for t in sets
        ]
        # What one draw covers: every index of a level's triangles, or every vertex as a point.
        self.index_counts = [3 * len(t) for t in sets]
        self.point_count = len(next(iter(attributes.values())))
        self.vertex_arrays = {}  # (program, primitive, level) -> VertexArray, made on first draw

    def vertex_array(self, program, primitive, level=0):
        key = (program, primitive, level if primitive == "TRIS" else 0)
        if key not in self.vertex_arrays:
            content = [
                (self.buffers[name], f"{self.components[name]}f", name)
                for name in self.buffers
                if name in program
            ]
            index = self.indices[level] if primitive == "TRIS" else None
            self.vertex_arrays[key] = self.ctx.vertex_array(
                program, content, index_buffer=index, index_element_size=4
            )
        return self.vertex_arrays[key]

    def count(self, primitive, level=0):
        return self.index_counts[level] if primitive == "TRIS" else self.point_count

    def release(self):
        for vao in self.vertex_arrays.values():
            vao.release()
        for buffer in (*self.buffers.values(), *self.indices):
            buffer.release()


class _Program:
    def __init__(self, ctx, spec):
        vertex, fragment = glsl_sources(spec)
        self.gl = ctx.program(vertex_shader=vertex, fragment_shader=fragment)
        self.spec = spec
        # Only the uniforms the compiler kept: the renderer may pass some a program does not use.
        self.uniform_types = {name: kind for name, kind in spec.uniforms if name in self.gl}

    def set_uniform(self, name, value):
        kind = self.uniform_types.get(name)
        if kind is None:
            return
        value = uniform_value(kind, value)
        if kind == "MAT4":  # OpenGL reads matrices column by column
            self.gl[name].write(np.ascontiguousarray(value.T).tobytes())
        else:
            self.gl[name].value = value

    def release(self):
        self.gl.release()


class _Target:
    def __init__(self, ctx, width, height):
        self.colour = ctx.renderbuffer((width, height), 4)
        self.depth = ctx.depth_renderbuffer((width, height))
        self.framebuffer = ctx.framebuffer([self.colour], self.depth)
        self.size = (width, height)

    def release(self):
        for thing in (self.framebuffer, self.colour, self.depth):
            thing.release()


class ModernGLBackend(Backend):
    name = "moderngl"

    def __init__(self, ctx=None):
        import moderngl

        self._mgl = moderngl
        if ctx is None:
            try:
                ctx = moderngl.create_standalone_context(backend="egl", require=430)
            except Exception as error:  # the driver's own words, on one line
                message = " ".join(str(error).split())
                raise GPUUnavailableError(
                    f"moderngl: no OpenGL 4.3 context through EGL ({message})"
                ) from None
            self._owns_context = True
        else:
            self._owns_context = False
        self.ctx = ctx
        self.max_texture_size = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
        self.max_texture_layers = int(ctx.info["GL_MAX_ARRAY_TEXTURE_LAYERS"])
        # Targets are renderbuffers drawn through the viewport: both limits apply.
        self.max_target_size = min(
            int(ctx.info["GL_MAX_RENDERBUFFER_SIZE"]), *map(int, ctx.info["GL_MAX_VIEWPORT_DIMS"])
        )
        # Every draw binds whole blocks of per-instance records (interface.UNIFORM_BLOCK_BYTES).
        block_size = int(ctx.info["GL_MAX_UNIFORM_BLOCK_SIZE"])
        if block_size < UNIFORM_BLOCK_BYTES:
            raise LimitError(
                f"GPU: its uniform blocks hold {block_size} bytes, under the "
                f"{UNIFORM_BLOCK_BYTES} that a block of per-instance records takes"
            )
        self._query = None
        self._timing = False  # the query is running
        if self._owns_context:
            self.check_errors("creating the OpenGL context")

    def check_errors(self, what: str):
        """Raise GPUError naming `what` if OpenGL has recorded an error since the last check."""
        errors = []
        while len(errors) < 8:  # each call returns and clears one recorded flag
            error = self.ctx.error
            if error == "GL_NO_ERROR":
                break
            errors.append(error)
        if errors:
            raise GPUError(f"GPU: OpenGL reported {', '.join(errors)} after {what}")
        self._programs = {}  # name -> _Program: compiled once, shared by every renderer

    def program(self, name):
        if name not in self._programs:
            with signals_blocked():
                self._programs[name] = _Program(self.ctx, PROGRAMS[name])
        return self._programs[name]

    def texture(self, data, format, layered=False):
        kind, dtype, components = _FORMATS[format]
        data = np.ascontiguousarray(data, dtype=dtype)
        layers, (height, width) = (data.shape[0] if layered else 0), data.shape[-3:-1]
        what = f"a {width}x{height}{f'x{layers}' if layered else ''} {format} texture"
        check_texture(width, height, layers, self.max_texture_size, self.max_texture_layers, what)
        if layered:
            texture = self.ctx.texture_array(
                (width, height, layers), components, data.tobytes(), dtype=kind
            )
        else:
            texture = self.ctx.texture((width, height), components, data.tobytes(), dtype=kind)
        # Only texelFetch reads these; nearest filtering keeps integer textures complete.
        texture.filter = (self._mgl.NEAREST, self._mgl.NEAREST)
        self.check_errors(f"uploading {what}")
        return texture

    def image_texture(self, data):
        data = np.ascontiguousarray(data, dtype=np.uint8)
        layers, height, width = data.shape[:3]
        what = f"a {width}x{height}x{layers} RGBA8 texture"
        check_texture(width, height, layers, self.max_texture_size, self.max_texture_layers, what)
        texture = self.ctx.texture_array((width, height, layers), 4, data.tobytes(), dtype="f1")
        texture.filter = (self._mgl.NEAREST, self._mgl.NEAREST)  # only texelFetch reads it
        self.check_errors(f"uploading {what}")
        return texture

    def update_texture(self, texture, data):
        dtype = np.uint32 if texture.dtype == "u4" else np.float32
        texture.write(np.ascontiguousarray(data, dtype=dtype))
        self.check_errors(f"writing a {texture.width}x{texture.height} texture")
        return texture

    def block(self, data):
        block = self.ctx.buffer(np.ascontiguousarray(data).tobytes())
        self.check_errors(f"uploading a uniform block of {data.nbytes} bytes")
        return block

    def update_block(self, block, data):
        block.write(np.ascontiguousarray(data).tobytes())
        self.check_errors(f"writing a uniform block of {data.nbytes} bytes")
        return block

    def mesh(self, attributes, triangles, levels=()):
        mesh = _Mesh(self.ctx, attributes, triangles, levels)
        self.check_errors(f"uploading a mesh of {len(triangles)} triangles")
        return mesh

    def target(self, width, height):
        target = _Target(self.ctx, width, height)
        self.check_errors(f"making a {width}x{height} render target")
        return target

    def texture_target(self, texture):
        framebuffer = self.ctx.framebuffer([texture])
        self.check_errors("making a framebuffer over a texture")
        return framebuffer

    def clear(self, target, colour=(0.0, 0.0, 0.0, 1.0)):
        framebuffer = target.framebuffer if isinstance(target, _Target) else target
        framebuffer.use()
        framebuffer.clear(*colour, depth=1.0)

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
        framebuffer = target.framebuffer if isinstance(target, _Target) else target
        framebuffer.use()
        self.ctx.viewport = (0, 0, *framebuffer.size)
        mgl = self._mgl
        self.ctx.disable(mgl.CULL_FACE | mgl.BLEND)
        self.ctx.enable_only(mgl.PROGRAM_POINT_SIZE | (mgl.DEPTH_TEST if depth else mgl.NOTHING))
        # The GLSL declares layout(binding = position) for samplers and blocks alike.
        for binding, (name, _kind) in enumerate(program.spec.samplers):
            textures[name].use(location=binding)
        for binding, (name, _struct) in enumerate(program.spec.blocks):
            blocks[name].bind_to_uniform_block(binding)
        for name, value in uniforms.items():
            program.set_uniform(name, value)
        mode = mgl.TRIANGLES if primitive == "TRIS" else mgl.POINTS
        mesh.vertex_array(program.gl, primitive, level).render(
            mode, vertices=mesh.count(primitive, level), instances=instances
        )

    def read_pixels(self, target):
        width, height = target.size
        raw = target.framebuffer.read(components=4, alignment=1)
        self.check_errors(f"reading back a {width}x{height} picture")
        return np.frombuffer(raw, dtype=np.uint8).reshape(height, width, 4)[::-1].copy()

    def read_texture(self, texture):
        dtype = np.uint32 if texture.dtype == "u4" else np.float32
        raw = texture.read(alignment=1)
        shape = (texture.height, texture.width, texture.components)
        return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()

    def finish(self):
        self.ctx.finish()

    def gpu_timer_begin(self):
        if self._query is None:
            self._query = self.ctx.query(time=True)
        if self._timing:  # a frame that failed (a GPUError) never ended its query
            self._query.__exit__(None, None, None)
        self._query.__enter__()
        self._timing = True

    def gpu_timer_end(self):
        self._query.__exit__(None, None, None)
        self._timing = False
        elapsed = self._query.elapsed  # nanoseconds in a 32-bit result; all ones: no result
        return None if elapsed >= 0xFFFFFFFF else elapsed / 1e6

    def free(self, resource):
        if resource is None or isinstance(resource, _Program):  # programs are ours
            return
        framebuffer = resource.framebuffer if isinstance(resource, _Target) else resource
        if framebuffer is self.ctx.fbo:
            # moderngl binds the last bound framebuffer again when it makes the next one: a
            # released name there is GL_INVALID_OPERATION. Framebuffer 0 is always valid.
            self.ctx.detect_framebuffer(0).use()
        resource.release()

    def driver_info(self):
        info = self.ctx.info
        return {name: str(info.get(name)) for name in ("GL_RENDERER", "GL_VERSION", "GL_VENDOR")}

    def close(self):
        for program in self._programs.values():
            program.release()
        self._programs.clear()
        if self._owns_context and self.ctx is not None:
            self.ctx.release()
        self.ctx = None
