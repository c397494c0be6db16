/* Simple solid shading that reads well in a viewport. */

/* Linear light to display values with the exact sRGB curve, and back. */
vec3 srgb_encode(vec3 linear)
{
  linear = clamp(linear, 0.0, 1.0);
  return mix(linear * 12.92, 1.055 * pow(linear, vec3(1.0 / 2.4)) - 0.055,
             step(vec3(0.0031308), linear));
}

vec3 srgb_decode(vec3 display)
{
  return mix(display / 12.92, pow((display + 0.055) / 1.055, vec3(2.4)),
             step(vec3(0.04045), display));
}

/* What to write for a display colour: an sRGB framebuffer (Blender's viewport overlay, where
 * Blender sets srgbTarget) encodes on write itself, so it gets linear values. */
vec3 framebuffer_colour(vec3 display)
{
  return srgbTarget ? srgb_decode(display) : display;
}

/* Key light from u_light, a sky/ground hemisphere fill (world +Z is up), both sides lit; the
 * result is a display (sRGB-encoded) colour. */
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
