/* A cache entry: the exact float32 position bits and the packed normal, 16 bytes. */
void main()
{
  frag_texel = uvec4(floatBitsToUint(v_bake_position), pack_normal(v_bake_normal));
}
