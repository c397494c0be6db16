/* Bake pass: one point per rest vertex, one instance per key baked this frame. Each point lands
 * on the cache texel of (slot, vertex) and carries the vertex skinned at the key's keyframe,
 * encoded as a cache entry. */
void main()
{
  Bake bake = u_bakes_record(gpu_InstanceIndex);
  int action = int(bake.key.x & 0xFFFFu);
  int keyframe = int(bake.key.x >> 16);
  int slot = int(bake.key.y);
  vec3 position, normal;
  skin_keyframe(action, keyframe, a_position, a_normal, a_bones, a_weights, a_dual_quaternion,
                position, normal);
  v_entry = encode_entry(position, normal, bake.bounds);
  /* Any width (a slot per row is V wide): the bake skins, so a division here costs nothing. */
  int index = slot * u_vertex_count + gl_VertexID;
  ivec2 texel = ivec2(index % u_target_width, index / u_target_width);
  vec2 ndc = (vec2(texel) + 0.5) / vec2(u_target_width, u_target_height) * 2.0 - 1.0;
  gl_Position = vec4(ndc, 0.0, 1.0);
  gl_PointSize = 1.0;
}
