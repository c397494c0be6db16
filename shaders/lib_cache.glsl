/* A cache entry, in the format CACHE_COMPACT chooses (bit layouts: render/cache_layout.py, whose
 * numpy twin computes the same bits). Encoding is integer arithmetic with floor(x + 0.5), never
 * round() or packSnorm, so that every backend and shading language Blender translates to gives
 * the same bits. Decoding gives local coordinates: compact ones in steps of the key's bounds,
 * which the draw's instance record scales back (render/instances.py). */

#if CACHE_COMPACT

uvec4 encode_entry(vec3 position, vec3 normal, vec4 bounds)
{
  vec3 steps = clamp(floor((position - bounds.xyz) / bounds.w + 0.5), 0.0, 16383.0);
  uvec3 q = uvec3(steps);
  vec3 n = normal / (abs(normal.x) + abs(normal.y) + abs(normal.z));
  vec2 p = clamp(vec2(n.x + n.y, n.x - n.y), -1.0, 1.0);
  uvec2 h = uvec2(ivec2(floor(p * 255.0 + 0.5))) & 0x1FFu;
  uint down = normal.z < 0.0 ? 1u : 0u;
  return uvec4(q.x | (q.y << 14) | (down << 31), q.z | (h.x << 14) | (h.y << 23), 0u, 0u);
}

/* `direction` is (u, v, the signed height of the octahedron): it mixes linearly between two
 * entries, and entry_normal turns the mix into a unit normal. */
void decode_entry(uvec4 entry, out vec3 local, out vec3 direction)
{
  /* Signed conversions: the values fit, and unsigned ones are slow on some vector units. */
  local = vec3(ivec3(entry.x & 0x3FFFu, (entry.x >> 14) & 0x3FFFu, entry.y & 0x3FFFu));
  /* Arithmetic shifts sign-extend the two 9-bit halves. */
  vec2 p = vec2((int(entry.y) << 9) >> 23, int(entry.y) >> 23);
  float height = 255.0 - max(abs(p.x), abs(p.y));
  direction = vec3(p, uintBitsToFloat(floatBitsToUint(height) ^ (entry.x & 0x80000000u)));
}

vec3 entry_normal(vec3 direction)
{
  return normalize(vec3(direction.x + direction.y, direction.x - direction.y, 2.0 * direction.z));
}

#else

uvec4 encode_entry(vec3 position, vec3 normal, vec4 bounds)
{
  ivec2 q = ivec2(floor(octahedral(normal) * 32767.0 + 0.5));
  return uvec4(floatBitsToUint(position), (uint(q.x) & 0xFFFFu) | (uint(q.y) << 16));
}

void decode_entry(uvec4 entry, out vec3 local, out vec3 direction)
{
  local = uintBitsToFloat(entry.xyz);
  /* Sign-extend each 16-bit half. */
  vec2 p = vec2(float(int(entry.w << 16) >> 16), float(int(entry.w) >> 16)) / 32767.0;
  direction = from_octahedral(p);
}

vec3 entry_normal(vec3 direction)
{
  return normalize(direction);
}

#endif
