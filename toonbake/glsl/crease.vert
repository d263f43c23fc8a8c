#version 300 es
// toonbake view: the crease edges (toonbake.outline.crease_edges) as
// screen-space quads, one instance per edge, four vertices (a triangle
// strip): WebGL lines are one pixel wide at most. Each quad is the edge's
// capsule of radius u_reach = width / 2 + 0.5 px in window coordinates;
// crease.frag computes the coverage and the visibility per fragment.
precision highp float;

in vec3 a_p0;   // the edge's ends, object space (per instance)
in vec3 a_p1;

uniform mat4 u_view_matrix;
uniform mat4 u_projection_matrix;
uniform vec2 u_size;    // canvas width, height (pixels)
uniform float u_reach;  // width / 2 + 0.5 pixels

flat out vec3 v_p0;
flat out vec3 v_p1;
flat out vec2 v_s0;     // the ends in window coordinates (gl_FragCoord's)
flat out vec2 v_s1;
flat out vec2 v_w;      // their clip w (perspective-correct parameter in crease.frag)

void main() {
    mat4 m = u_projection_matrix * u_view_matrix;
    vec4 c0 = m * vec4(a_p0, 1.0), c1 = m * vec4(a_p1, 1.0);
    vec2 s0 = (c0.xy / c0.w * 0.5 + 0.5) * u_size, s1 = (c1.xy / c1.w * 0.5 + 0.5) * u_size;
    vec2 d = s1 - s0;
    float len = length(d);
    d = len > 1e-6 ? d / len : vec2(1.0, 0.0);  // an edge seen end-on is a disc
    vec2 n = vec2(-d.y, d.x);
    bool end = (gl_VertexID & 1) == 1;
    float side = (gl_VertexID & 2) == 2 ? 1.0 : -1.0;
    vec2 corner = (end ? s1 : s0) + u_reach * ((end ? 1.0 : -1.0) * d + side * n);
    v_p0 = a_p0; v_p1 = a_p1; v_s0 = s0; v_s1 = s1; v_w = vec2(c0.w, c1.w);
    gl_Position = vec4(corner / u_size * 2.0 - 1.0, 0.0, 1.0);
}
