/* Simple solid shading that reads well in a viewport. */

/* Key light from u_light, a sky/ground hemisphere fill (world +Z is up), both sides lit. */
vec3 shade(vec3 colour, vec3 normal, bool front_facing)
{
  vec3 n = normalize(normal);
  if (!front_facing) {
    n = -n;
  }
  float key = max(dot(n, u_light.xyz), 0.0);
  float sky = 0.5 + 0.5 * n.z;
  vec3 lit = colour * (0.18 + 0.32 * sky + 0.75 * key);
  return pow(clamp(lit, 0.0, 1.0), vec3(1.0 / 2.2));
}
