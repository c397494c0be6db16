/* Blender backend only: split the copied words into exact 16-bit halves (see readback_vert.glsl). */
void main()
{
  frag_low = vec4(v_bits & 0xFFFFu);
  frag_high = vec4(v_bits >> 16u);
}
