/* Every draw program's fragment stage: the agent's colour, lit. */
void main()
{
  frag_colour = vec4(framebuffer_colour(shade(v_colour, v_normal, gl_FrontFacing)), 1.0);
}
