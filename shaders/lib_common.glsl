/* Addressing of row-wrapped textures and the 16-byte cache entry's normal packing. */

/* Texel of entry `index` in a texture `width` texels wide, filled row by row. Every such width
 * is a power of two, so this is a mask and a shift: vector integer division is slow on some
 * GPUs and on software rasterisers. */
ivec2 row_texel(int index, int width)
{
  return ivec2(index & (width - 1), index >> findMSB(width));
}

vec2 sign_not_zero(vec2 v)
{
  return vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0);
}

/* Octahedral map of a unit normal onto [-1, 1]^2, quantised to two 16-bit signed integers.
 * Written with integer arithmetic rather than packSnorm2x16 so that every backend and shading
 * language Blender translates to computes the same bits. */
uint pack_normal(vec3 n)
{
  n /= abs(n.x) + abs(n.y) + abs(n.z);
  vec2 p = n.z >= 0.0 ? n.xy : (1.0 - abs(n.yx)) * sign_not_zero(n.xy);
  ivec2 q = ivec2(round(clamp(p, -1.0, 1.0) * 32767.0));
  return (uint(q.x) & 0xFFFFu) | (uint(q.y) << 16);
}

vec3 unpack_normal(uint bits)
{
  /* Sign-extend each 16-bit half. */
  vec2 p = vec2(float(int(bits << 16) >> 16), float(int(bits) >> 16)) / 32767.0;
  vec3 n = vec3(p, 1.0 - abs(p.x) - abs(p.y));
  if (n.z < 0.0) {
    n.xy = (1.0 - abs(n.yx)) * sign_not_zero(n.xy);
  }
  return normalize(n);
}
