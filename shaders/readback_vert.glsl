/* Blender backend only: bpy 5.0 cannot read integer textures back to the CPU, so a test copies an
 * RGBA32UI texture into two RGBA32F ones, the low and high 16 bits of every channel as exact
 * floats (no float bit patterns travel, so NaN-shaped words survive). One point per texel. */
void main()
{
  ivec2 size = textureSize(u_source, 0);
  ivec2 texel = ivec2(gl_VertexID % size.x, gl_VertexID / size.x);  /* any width */
  v_bits = texelFetch(u_source, texel, 0);
  gl_Position = vec4((vec2(texel) + 0.5) / vec2(size) * 2.0 - 1.0, 0.0, 1.0);
  gl_PointSize = 1.0;
}
