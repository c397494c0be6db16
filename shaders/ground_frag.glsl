/* Key light from u_light, a sky/ground hemisphere fill (world +Z is up): a display colour. */
vec3 shade(vec3 colour, vec3 normal, bool front_facing)
{
  vec3 n = normalize(normal);
  if (!front_facing) {
    n = -n;
  }
  float key = max(dot(n, u_light.xyz), 0.0);
  float sky = 0.5 + 0.5 * n.z;
  vec3 lit = colour * (0.18 + 0.32 * sky + 0.75 * key);
  return srgb_encode(lit);
}

/* The ground fades into the background towards its edge, with a faint metre grid for scale. */
void main()
{
  vec2 offset = v_ground_position.xy - u_ground_extent.xy;
  float fade = smoothstep(0.35, 1.0, length(offset) / u_ground_extent.z);
  vec2 cell = abs(fract(v_ground_position.xy + 0.5) - 0.5) / fwidth(v_ground_position.xy);
  float line = 1.0 - clamp(min(cell.x, cell.y), 0.0, 1.0);
  vec3 ground = u_ground_colour.rgb * (1.0 - 0.06 * line);
  vec3 lit = shade(ground, vec3(0.0, 0.0, 1.0), true);
  frag_colour = vec4(framebuffer_colour(mix(lit, u_background.rgb, fade)), 1.0);
}
