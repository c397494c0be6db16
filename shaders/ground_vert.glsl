/* Ground: one quad under the crowd, so that agents stand on something. */
void main()
{
  v_ground_position = a_position;
  gl_Position = u_view_projection * vec4(a_position, 1.0);
}
