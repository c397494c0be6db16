"""GLSL source of a program: its shaders/ files, with declarations generated from interface.py.

`library_source` is what every backend compiles (function libraries, then the main() body);
`glsl_sources` prefixes the declarations a plain OpenGL context (moderngl) needs, the ones Blender
generates itself from GPUShaderCreateInfo.
"""

from __future__ import annotations

import functools

from ..paths import shaders_dir
from .interface import DEFINES, Program

GLSL_VERSION = "#version 430 core"
GLSL_TYPES = {
    "BOOL": "bool",
    "INT": "int",
    "UINT": "uint",
    "FLOAT": "float",
    "VEC2": "vec2",
    "VEC3": "vec3",
    "VEC4": "vec4",
    "MAT4": "mat4",
    "UVEC4": "uvec4",
}
SAMPLER_TYPES = {
    "FLOAT_2D": "sampler2D",
    "FLOAT_2D_ARRAY": "sampler2DArray",
    "UINT_2D": "usampler2D",
}


@functools.cache
def _read(name: str) -> str:
    return (shaders_dir() / name).read_text()


def library_source(files) -> str:
    """The named shaders/ files, concatenated in order (no declarations)."""
    return "\n".join(_read(name) for name in files)


def defines(program: Program) -> dict:
    """Every #define of a program: the shared ones, then its own."""
    return {**DEFINES, **dict(program.defines)}


def readers(program: Program) -> list[str]:
    """The `<array>_record(i)` functions, one per uniform block (both stages read blocks)."""
    return [struct.reader(name) for name, struct in program.blocks]


def _declarations(program: Program, stage: str) -> list[str]:
    lines = [GLSL_VERSION]
    lines += [f"#define {name} {value}" for name, value in defines(program).items()]
    # Blender's name for the instance index; draws here always start at instance 0.
    lines.append("#define gpu_InstanceIndex gl_InstanceID")
    lines += [struct.glsl for struct in program.structs]
    lines += [
        f"layout(std140, binding = {binding}) uniform {name}_block "
        f"{{ uvec4 {name}[{struct.words}]; }};"
        for binding, (name, struct) in enumerate(program.blocks)
    ]
    lines += readers(program)
    lines += [f"uniform {GLSL_TYPES[kind]} {name};" for name, kind in program.uniforms]
    lines += [
        f"layout(binding = {binding}) uniform highp {SAMPLER_TYPES[kind]} {name};"
        for binding, (name, kind) in enumerate(program.samplers)
    ]
    direction = "out" if stage == "vertex" else "in"
    lines += [
        f"{'flat ' if v.interpolation == 'flat' else ''}{direction} {GLSL_TYPES[v.type]} {v.name};"
        for v in program.varyings
    ]
    if stage == "vertex":
        lines += [
            f"layout(location = {i}) in {GLSL_TYPES[kind]} {name};"
            for i, (name, kind) in enumerate(program.inputs)
        ]
    else:
        lines += [
            f"layout(location = {i}) out {GLSL_TYPES[kind]} {name};"
            for i, (name, kind) in enumerate(program.outputs)
        ]
    return lines


def glsl_sources(program: Program) -> tuple[str, str]:
    """(vertex, fragment) sources for a plain OpenGL 4.3+ context."""
    return tuple(
        "\n".join(_declarations(program, stage)) + "\n" + library_source(files)
        for stage, files in (("vertex", program.vertex), ("fragment", program.fragment))
    )
