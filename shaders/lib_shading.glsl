/* Display colours: the sRGB curve, and what a framebuffer gets. */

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
