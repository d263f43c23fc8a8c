#version 300 es
// toonbake: the full-screen quad's fragment program. toon.glsl is inserted
// at the marker line below (toonbake.live.fragment_source does it).
precision highp float;
precision highp int;
precision highp sampler2D;
in highp vec2 v_uv;
out highp vec4 o_color;
//#include toon.glsl
void main() {
  // The texel under the fragment centre, by gl_FragCoord (exact at any
  // viewport of the map's size, no interpolation error in v_uv).
  ivec2 size = textureSize(u_normal_map, 0);
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec2 uv = vec2((float(p.x) + 0.5) / float(size.x), 1.0 - (float(p.y) + 0.5) / float(size.y));
  o_color = toon_texel(p, uv, u_view);
}
