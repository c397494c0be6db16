/* Blend draw: a cached agent mixes its two baked keyframes, fetched at the draw vertex's source
 * (the skinned vertex it shows). The record's weights s0, s1 also scale and undo each slot's
 * quantisation (render/instances.py). */
void main()
{
  Instance instance = current_instance();
  int source = int(a_draw.w);
  int first0 = int(instance.state.z & 0xFFFFu) * u_vertex_count + source;
  int first1 = int(instance.state.z >> 16) * u_vertex_count + source;
  vec3 local0, normal0, local1, normal1;
  decode_entry(texelFetch(u_cache, row_texel(first0, u_cache_width), 0), local0, normal0);
  decode_entry(texelFetch(u_cache, row_texel(first1, u_cache_width), 0), local1, normal1);
  vec2 weights = uintBitsToFloat(instance.state.xy);
  vec3 local = weights.x * local0 + weights.y * local1;
  float weight = float(int(instance.state.w >> 24)) / 255.0;
  /* Unit normals mixed: the fragment stage normalises what it interpolates. */
  emit_vertex(instance, local, mix(normal0, normal1, weight));
}
