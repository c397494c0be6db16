/* Blend draw: a cached agent mixes its two baked keyframes, fetched by vertex index. */
void main()
{
  Instance instance = current_instance();
  int width = textureSize(u_cache, 0).x;
  int first0 = instance.slot0 * u_vertex_count, first1 = instance.slot1 * u_vertex_count;
  uvec4 entry0 = texelFetch(u_cache, row_texel(first0 + gl_VertexID, width), 0);
  uvec4 entry1 = texelFetch(u_cache, row_texel(first1 + gl_VertexID, width), 0);
  vec3 position = mix(uintBitsToFloat(entry0.xyz), uintBitsToFloat(entry1.xyz), instance.weight);
  vec3 normal = normalize(mix(unpack_normal(entry0.w), unpack_normal(entry1.w), instance.weight));
  vec3 world_position, world_normal;
  place_agent(instance.agent, position, normal, world_position, world_normal);
  v_normal = world_normal;
  gl_Position = u_view_projection * vec4(world_position, 1.0);
  v_colour = agent_colour(instance.agent, instance.action, 1.0);
}
