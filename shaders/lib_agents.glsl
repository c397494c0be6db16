/* Per-agent placement, colour and per-instance state, read from the row-wrapped RGBA32F textures
 * u_agents and u_instances (layouts in render/interface.py). */

struct Instance {
  int agent;
  int action;
  int keyframe;
  float weight;
  int slot0;
  int slot1;
};

Instance fetch_instance(int instance)
{
  int first = instance * INSTANCE_TEXELS;
  vec4 state = texelFetch(u_instances, row_texel(first, ROW_WIDTH), 0);
  vec4 slots = texelFetch(u_instances, row_texel(first + 1, ROW_WIDTH), 0);
  Instance result;
  result.agent = int(state.x);
  result.action = int(state.y);
  result.keyframe = int(state.z);
  result.weight = state.w;
  result.slot0 = int(slots.x);
  result.slot1 = int(slots.y);
  return result;
}

/* The instance this vertex belongs to. Every draw starts at instance 0 and adds its offset into
 * u_instances itself, so the index means the same on every backend. */
Instance current_instance()
{
  return fetch_instance(gpu_InstanceIndex + u_instance_offset);
}

vec3 agent_tint(int agent)
{
  return texelFetch(u_agents, row_texel(agent * AGENT_TEXELS + 3, ROW_WIDTH), 0).rgb;
}

/* Character space to world space by the agent's 3x4 placement (rotation and uniform scale, so
 * normals transform by the same 3x3 part). */
void place_agent(int agent, vec3 position, vec3 normal, out vec3 world_position,
                 out vec3 world_normal)
{
  int first = agent * AGENT_TEXELS;
  vec4 row0 = texelFetch(u_agents, row_texel(first, ROW_WIDTH), 0);
  vec4 row1 = texelFetch(u_agents, row_texel(first + 1, ROW_WIDTH), 0);
  vec4 row2 = texelFetch(u_agents, row_texel(first + 2, ROW_WIDTH), 0);
  vec4 p = vec4(position, 1.0);
  world_position = vec3(dot(row0, p), dot(row1, p), dot(row2, p));
  world_normal = vec3(dot(row0.xyz, normal), dot(row1.xyz, normal), dot(row2.xyz, normal));
}

/* Distinct, muted hues for actions (colour mode "action"). */
vec3 action_colour(int action)
{
  /* Golden-ratio steps around the hue circle keep any number of actions apart. */
  float hue = fract(0.12 + 0.618034 * float(action));
  vec3 rgb = clamp(abs(mod(hue * 6.0 + vec3(0.0, 4.0, 2.0), 6.0) - 3.0) - 1.0, 0.0, 1.0);
  return mix(vec3(0.55), rgb, 0.65);
}

/* The colour of an agent's vertices. `blended` is 1 for agents drawn from the cache, 0 for
 * skinned ones and 0.5 for rest-pose (static) agents. */
vec3 agent_colour(int agent, int action, float blended)
{
  vec3 tint = agent_tint(agent);
  if (u_colour_mode == COLOUR_ACTION) {
    /* Keep a little of the agent's own tint so neighbours stay apart. */
    return mix(action_colour(action), tint, 0.2);
  }
  if (u_colour_mode == COLOUR_STATE) {
    vec3 state = blended > 0.75 ? vec3(0.20, 0.70, 0.45) :
                 (blended < 0.25 ? vec3(0.90, 0.45, 0.15) : vec3(0.55, 0.55, 0.60));
    return mix(state, tint, 0.15);
  }
  return tint;
}
