/* Blend draw: a cached agent mixes its two baked keyframes, fetched at the draw vertex's source
 * (the skinned vertex it shows). The record's weights s0, s1 also scale and undo each slot's
 * quantisation (render/instances.py). */

/* The cache texel of `vertex` in `slot` (render/cache_layout.py): row `slot` where a slot is one
 * row, else the wrapped run of texels slot * V + vertex. */
ivec2 cache_texel(int slot, int vertex)
{
#if CACHE_WRAPPED
  return row_texel(slot * u_vertex_count + vertex, u_cache_width);
#else
  return ivec2(vertex, slot);
#endif
}

void main()
{
  Instance instance = current_instance();
  int source = int(a_draw.w);
  vec3 local0, direction0, local1, direction1;
  decode_entry(texelFetch(u_cache, cache_texel(int(instance.state.z & 0xFFFFu), source), 0),
               local0, direction0);
  decode_entry(texelFetch(u_cache, cache_texel(int(instance.state.z >> 16), source), 0),
               local1, direction1);
  vec2 weights = uintBitsToFloat(instance.state.xy);
  vec3 local = weights.x * local0 + weights.y * local1;
  float weight = float(int(instance.state.w >> 24)) * (1.0 / 255.0);
  emit_vertex(instance, local, entry_normal(mix(direction0, direction1, weight)));
}
