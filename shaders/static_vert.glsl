/* Static draw: the rest mesh, placed per agent (the cost floor every other draw is compared to). */
void main()
{
  Instance instance = current_instance();
  vec3 world_position, world_normal;
  place_agent(instance.agent, a_position, a_normal, world_position, world_normal);
  v_normal = world_normal;
  gl_Position = u_view_projection * vec4(world_position, 1.0);
  v_colour = agent_colour(instance.agent, instance.action, 0.5);
}
