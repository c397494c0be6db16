/* A draw vertex's material colour: its image (u_images, laid out by core/images.py), its
 * material (u_materials) and the agent's colour variation (u_variation, core/variation.py).
 *
 * Images are filtered here, the same on both backends: Blender's gpu module gives a texture one
 * mip level and clamps it at its edges, so each layer holds its mip chain beside level 0 and
 * these functions do what OpenGL's trilinear filtering does (bilinear within a level, linear
 * between two, the level from the screen-space derivatives), wrapping on texel indices, with
 * the 2x anisotropic filtering of Blender's default preferences (System > Anisotropic
 * Filtering), which Workbench samples images with. Texels
 * are sRGB-encoded bytes, decoded before they are filtered: filtering happens in linear light,
 * as OpenGL does for sRGB textures. */

vec4 image_texel(ivec2 texel, int layer)
{
  vec4 encoded = texelFetch(u_images, ivec3(texel, layer), 0);
  return vec4(srgb_decode(encoded.rgb), encoded.a);
}

/* (x, y, width, height) of mip level `level` in a layer whose level 0 is `size` (powers of two):
 * level 0 at the origin, levels 1 and up in a column to its right (core/images.MipLayout). */
ivec4 mip_area(ivec2 size, int level)
{
  ivec2 here = max(size >> level, ivec2(1));
  if (level == 0) {
    return ivec4(0, 0, here);
  }
  /* The heights of levels 1 .. level-1: size.y - (size.y >> (level-1)) while they halve, then
   * one texel each. */
  int halving = min(level - 1, findMSB(size.y));
  int y = size.y - (size.y >> halving) + (level - 1 - halving);
  return ivec4(size.x, y, here);
}

/* Texel index i of a level `size` texels wide: tiled (sizes are powers of two) or clamped. */
ivec2 wrap_texel(ivec2 i, ivec2 size, bool extend)
{
  return extend ? clamp(i, ivec2(0), size - 1) : (i & (size - 1));
}

vec4 image_level(int layer, ivec2 size, int level, vec2 uv, bool closest, bool extend)
{
  ivec4 area = mip_area(size, level);
  vec2 p = uv * vec2(area.zw);
  if (closest) {
    ivec2 t = wrap_texel(ivec2(floor(p)), area.zw, extend);
    return image_texel(area.xy + t, layer);
  }
  p -= 0.5;
  ivec2 i = ivec2(floor(p));
  vec2 f = p - vec2(i);
  ivec2 a = wrap_texel(i, area.zw, extend) + area.xy;
  ivec2 b = wrap_texel(i + 1, area.zw, extend) + area.xy;
  vec4 t00 = image_texel(ivec2(a.x, a.y), layer);
  vec4 t10 = image_texel(ivec2(b.x, a.y), layer);
  vec4 t01 = image_texel(ivec2(a.x, b.y), layer);
  vec4 t11 = image_texel(ivec2(b.x, b.y), layer);
  return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
}

/* The image at uv with the level of detail `lod` (log2 of texels per pixel). */
vec4 image_colour(int layer, ivec2 size, int levels, float lod, vec2 uv, bool closest,
                  bool extend)
{
  float level = clamp(lod, 0.0, float(levels - 1));
  int first = int(floor(level));
  float between = level - float(first);
  vec4 colour = image_level(layer, size, first, uv, closest, extend);
  if (between > 0.0 && !closest) {
    colour = mix(colour, image_level(layer, size, first + 1, uv, closest, extend), between);
  }
  return colour;
}

/* The image at uv as Workbench's 2x anisotropic filtering sees it: `dx`, `dy` are the screen
 * derivatives of uv in texels of level 0. Two trilinear samples along the footprint's longer
 * axis, each at the level of half that axis (OpenGL's N = min(ceil(major / minor), 2)); one
 * sample where the image is magnified. */
vec4 image_anisotropic(int layer, ivec2 size, int levels, vec2 uv, vec2 dx, vec2 dy,
                       bool closest, bool extend)
{
  float x2 = dot(dx, dx), y2 = dot(dy, dy);
  vec2 major = x2 > y2 ? dx : dy;
  float major2 = max(x2, y2), minor2 = min(x2, y2);
  float samples = major2 > minor2 * 1.0001 ? 2.0 : 1.0;
  float lod = 0.5 * log2(max(major2, 1e-20)) - log2(samples);
  /* Magnified (OpenGL's lambda <= 0): one bilinear sample of level 0, no anisotropy. */
  if (samples < 2.0 || lod <= 0.0) {
    return image_colour(layer, size, levels, lod, uv, closest, extend);
  }
  vec2 step = 0.25 * major / vec2(size);
  return 0.5 * (image_colour(layer, size, levels, lod, uv - step, closest, extend) +
                image_colour(layer, size, levels, lod, uv + step, closest, extend));
}

/* The variation matrix of one agent's material, applied to a linear colour. */
vec3 varied(uint row, uint material, uint materials, vec3 colour)
{
  int first = int((row * materials + material) * uint(VARIATION_TEXELS));
  vec3 r0 = texelFetch(u_variation, row_texel(first, u_variation_width), 0).rgb;
  vec3 r1 = texelFetch(u_variation, row_texel(first + 1, u_variation_width), 0).rgb;
  vec3 r2 = texelFetch(u_variation, row_texel(first + 2, u_variation_width), 0).rgb;
  return max(vec3(dot(r0, colour), dot(r1, colour), dot(r2, colour)), vec3(0.0));
}
