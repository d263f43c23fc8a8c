#version 300 es
// toonbake: a full-screen quad (one fragment per texel when the viewport is
// the normal map's size). Draw 3 vertices (gl_VertexID), no attributes.
precision highp float;
out highp vec2 v_uv;
void main() {
  // One triangle covering the viewport: clip x, y in {-1, 3}.
  vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
  // Fragment row y (from the bottom of the viewport) is image row y (row 0
  // at the top of the image = the first row uploaded): v = 1 - y / H.
  vec2 uv01 = p * 0.5 + 0.5;
  v_uv = vec2(uv01.x, 1.0 - uv01.y);
  gl_Position = vec4(p, 0.0, 1.0);
}
