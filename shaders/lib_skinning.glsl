/* Four-bone linear blend skinning from the matrix-palette animation texture u_anim.
 * Layer = action, x = keyframe, y = 3 * bone + row: row `row` of the bone's 3x4 skinning matrix.
 * Every read is an exact texelFetch; poses between keyframes are mixed in the shader, never by
 * hardware filtering (which uses low-precision weights on some GPUs). */

/* The weighted sum of the four influencing bones' matrices at one keyframe, as three rows. */
void blended_rows(int action, int keyframe, vec4 bones, vec4 weights,
                  out vec4 row0, out vec4 row1, out vec4 row2)
{
  row0 = vec4(0.0);
  row1 = vec4(0.0);
  row2 = vec4(0.0);
  for (int i = 0; i < 4; i++) {
    int y = 3 * int(bones[i]);
    row0 += weights[i] * texelFetch(u_anim, ivec3(keyframe, y, action), 0);
    row1 += weights[i] * texelFetch(u_anim, ivec3(keyframe, y + 1, action), 0);
    row2 += weights[i] * texelFetch(u_anim, ivec3(keyframe, y + 2, action), 0);
  }
}

/* Skinned position and unit normal of a rest vertex at one keyframe. */
void skin_keyframe(int action, int keyframe, vec3 position, vec3 normal, vec4 bones,
                   vec4 weights, out vec3 skinned_position, out vec3 skinned_normal)
{
  vec4 row0, row1, row2;
  blended_rows(action, keyframe, bones, weights, row0, row1, row2);
  vec4 p = vec4(position, 1.0);
  skinned_position = vec3(dot(row0, p), dot(row1, p), dot(row2, p));
  skinned_normal = normalize(vec3(dot(row0.xyz, normal), dot(row1.xyz, normal),
                                  dot(row2.xyz, normal)));
}

/* The pose at weight w between keyframes k and k + 1: the two keyframe poses mixed, the same
 * arithmetic the blend draw applies to two baked cache entries, so both paths agree. */
void skin_between(int action, int keyframe, float w, vec3 position, vec3 normal, vec4 bones,
                  vec4 weights, out vec3 skinned_position, out vec3 skinned_normal)
{
  vec3 p0, n0, p1, n1;
  skin_keyframe(action, keyframe, position, normal, bones, weights, p0, n0);
  skin_keyframe(action, keyframe + 1, position, normal, bones, weights, p1, n1);
  skinned_position = mix(p0, p1, w);
  skinned_normal = normalize(mix(n0, n1, w));
}
