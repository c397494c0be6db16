/* Every draw program's fragment stage. In the material modes: the material's image times the
 * agent's varied base colour, alpha-clipped where the material clips, lit as Solid mode's Studio
 * lighting ("material") or not lit at all ("flat"). In the diagnostic modes: the instance's RGB8
 * colour (red in the low byte), lit the same way. */
void main()
{
  Look look = u_look_record(0);
  /* Derivatives first, where every fragment of the quad still runs. */
  ivec2 size = ivec2(look.images.xy);
  vec2 texels = v_uv * vec2(size);
  vec2 dx = dFdx(texels), dy = dFdy(texels);

  Surface surface = u_materials_record(int(v_material));
  vec3 base;
  if (u_colour_mode <= COLOUR_FLAT) {
    vec4 image = vec4(1.0);
    int layer = int(surface.image.x);
    if (layer >= 0) {
      image = image_anisotropic(layer, size, int(look.images.z), v_uv, dx, dy,
                                surface.image.z > 0.5, surface.image.w > 0.5);
      if (image.a < surface.image.y) {
        discard;
      }
    }
    base = varied(v_colour & 0xFFFFFFu, v_material, uint(look.images.w), image.rgb);
  }
  else {
    base = vec3(ivec3(uvec3(v_colour, v_colour >> 8, v_colour >> 16) & 255u)) / 255.0;
  }
  vec3 linear = base;
  if (u_colour_mode != COLOUR_FLAT) {
    vec3 n = normalize(gl_FrontFacing ? v_normal : -v_normal);
    vec3 eye = look.eye.w > 0.5 ? normalize(look.eye.xyz - v_position) : look.eye.xyz;
    linear = studio_lighting(look, base, surface.shading.x, surface.shading.y, n, eye);
  }
  frag_colour = vec4(framebuffer_colour(srgb_encode(linear)), 1.0);
}
