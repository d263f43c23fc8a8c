#version 300 es
// toonbake view, pass 1: the toon colour of every fragment (toon.glsl's
// toon_smooth at the fragment's UV, as preview --shading fragment, or with
// u_smooth 0 toon_texel at the texel under it, as toonbake shade; V per
// fragment: the paper's eqs. 1-5 on the normal map; the mesh's own normal
// through the toon controls when there is no map), and the buffers the
// outline pass reads: object-space position, the interpolated mesh normal,
// the face index.
precision highp float;
precision highp int;
precision highp sampler2D;

in vec3 v_position;
in vec2 v_uv;
in vec3 v_normal;
flat in int v_face;

uniform int u_has_map;   // 0: shade the interpolated mesh normal (no map edges)
uniform int u_smooth;    // 1: toon_smooth (bilinear taps per fragment); 0: toon_texel
uniform int u_perspective;
uniform highp vec3 u_eye;       // perspective: the eye; orthographic: V is u_view

//#include toon.glsl

layout(location = 0) out vec4 o_colour;
layout(location = 1) out vec4 o_position;
layout(location = 2) out vec4 o_normal;
layout(location = 3) out int o_face;

void main() {
    vec3 n = normalize(v_normal);
    // V towards the viewer per fragment (spec: preview and view).
    vec3 view = u_perspective == 1 ? normalize(u_eye - v_position) : u_view;
    if (u_has_map == 0) {
        // The mesh's own normal through the lights and the toon controls
        // (no albedo or occlusion without a map: the page gets none; no map
        // edges: the outline pass draws the lines), as preview does.
        o_colour = vec4(toon_colour(n, v_uv, view), 1.0);
    } else if (u_smooth == 1) {
        o_colour = vec4(toon_smooth(v_uv, view).rgb, 1.0);
    } else {
        o_colour = vec4(toon_texel(toon_texel_at(v_uv), v_uv, view).rgb, 1.0);
    }
    o_position = vec4(v_position, 1.0);
    o_normal = vec4(n, 1.0);
    o_face = v_face + 1;  // 0 is the background
}
