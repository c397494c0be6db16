/* Solid mode's Studio lighting, as Blender's Workbench engine computes its world lighting: four
 * lights fixed to the view (u_look, render/look.py, in world space here), each wrapping its
 * diffuse light round the surface by its "smooth" amount, with Workbench's own approximations
 * (its reciprocal, its Fresnel and its normalised Blinn highlight), so that a crowd sits in a
 * Solid mode picture as the set does. `base` is linear; the result is linear. */

/* Workbench's 1 / x: one integer subtraction on the float's bits ([Drobot2014a]). Matched
 * exactly, as it makes the key light about 7% dimmer than 1 / x would. */
float studio_reciprocal(float x)
{
  return intBitsToFloat(0x7eef370b - floatBitsToInt(x));
}

/* Diffuse light wrapped round by w (n_dot_l unclamped, w in [0, 1]). */
float studio_wrapped(float n_dot_l, float w)
{
  return clamp((n_dot_l + w) * studio_reciprocal((w + 1.0) * (w + 1.0)), 0.0, 1.0);
}

/* One light's highlight: a normalised Blinn lobe, blended towards a wrapped environment term
 * for smooth lights (which stand for large ones). */
float studio_highlight(vec3 l, float wrap, vec3 n, vec3 eye, vec3 r, float roughness)
{
  vec3 half_way = normalize(l + eye);
  float angle = clamp(dot(half_way, n), 0.0, 1.0);
  float n_dot_l = clamp(dot(l, n), 0.0, 1.0);
  float gloss = (1.0 - roughness) * (1.0 - wrap);
  float shininess = exp2(10.0 * gloss + 1.0);
  float lobe = pow(angle, shininess) * n_dot_l * (shininess * 0.125 + 1.0);
  float environment = studio_wrapped(dot(l, r), mix(wrap, 1.0, roughness));
  return mix(lobe, environment, wrap * wrap);
}

vec3 studio_lighting(Look look, vec3 base, float roughness, float metallic, vec3 n, vec3 eye)
{
  bool specular = look.ambient.w > 0.5;
  vec3 diffuse_colour = specular ? base * (1.0 - metallic) : base;
  vec3 specular_colour = specular ? mix(vec3(0.05), base, metallic) : vec3(0.0);
  vec4 lights[4] = vec4[4](look.light0, look.light1, look.light2, look.light3);
  vec3 diffuses[4] = vec3[4](look.diffuse0.rgb, look.diffuse1.rgb, look.diffuse2.rgb,
                             look.diffuse3.rgb);
  vec3 speculars[4] = vec3[4](look.specular0.rgb, look.specular1.rgb, look.specular2.rgb,
                              look.specular3.rgb);
  vec3 diffuse_light = look.ambient.rgb;
  vec3 specular_light = look.ambient.rgb;
  vec3 r = -reflect(eye, n);
  for (int i = 0; i < 4; i++) {
    diffuse_light += studio_wrapped(dot(lights[i].xyz, n), lights[i].w) * diffuses[i];
    if (specular) {
      specular_light += studio_highlight(lights[i].xyz, lights[i].w, n, eye, r, roughness) *
                        speculars[i];
    }
  }
  if (specular) {
    /* Fresnel, roughly: grazing views reflect more, rough surfaces less. */
    float fresnel = exp2(-8.35 * clamp(dot(n, eye), 0.0, 1.0)) * (1.0 - roughness);
    specular_colour = mix(specular_colour, vec3(1.0), fresnel);
  }
  specular_light *= specular_colour;
  /* Energy kept: what the highlight reflects the diffuse part does not (in grey, as Workbench
   * does, so coloured highlights do not tint the surface). */
  float reflected = dot(specular_colour, vec3(1.0 / 3.0));
  return diffuse_light * diffuse_colour * (1.0 - reflected) + specular_light;
}
