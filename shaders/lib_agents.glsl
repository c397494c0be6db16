/* The instance a vertex belongs to: its record in the draw's uniform block u_instances
 * (render/interface.py INSTANCE, read by the generated u_instances_record), its placement and
 * its colour. */

/* Every draw starts at instance 0 of its own block, so the index means the same on every
 * backend. */
Instance current_instance()
{
  return u_instances_record(gpu_InstanceIndex);
}

/* v rotated by the unit quaternion q (x, y, z, w). */
vec3 rotate(vec4 q, vec3 v)
{
  return v + 2.0 * cross(q.xyz, cross(q.xyz, v) + q.w * v);
}

/* What every draw program's vertex stage ends with: `local` is the vertex relative to the
 * instance's origin, already scaled, so world = place.xyz + R(local); normals turn with R. The
 * draw vertex's UV and material pass on (a_draw, render/interface.py). */
void emit_vertex(Instance instance, vec3 local, vec3 normal)
{
  vec3 world_position = instance.place.xyz + rotate(instance.rotation, local);
  v_normal = rotate(instance.rotation, normal);
  v_position = world_position;
  gl_Position = u_view_projection * vec4(world_position, 1.0);
  /* RGB8 or the agent's variation row, read by the fragment stage (the blend weight's byte on
   * top is never read there). */
  v_colour = instance.state.w;
  v_uv = a_draw.xy;
  v_material = uint(a_draw.z);
}
