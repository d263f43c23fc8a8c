#version 300 es
// toonbake view, pass 1: the toon colour of every fragment (toon_fragment,
// the paper's eqs. 1-5 on the normal map; the mesh's own normal through the
// shade ramp when there is no map), and the buffers the outline pass reads:
// object-space position, the interpolated mesh normal, the face index.
precision highp float;
precision highp int;
precision highp sampler2D;

in vec3 v_position;
in vec2 v_uv;
in vec3 v_normal;
flat in int v_face;

uniform int u_has_map;   // 0: shade the interpolated mesh normal (no map edges)

//TOON_FRAGMENT//

layout(location = 0) out vec4 o_colour;
layout(location = 1) out vec4 o_position;
layout(location = 2) out vec4 o_normal;
layout(location = 3) out int o_face;

void main() {
    vec3 n = normalize(v_normal);
    if (u_has_map == 1) {
        o_colour = vec4(toon_fragment(v_uv).rgb, 1.0);
    } else {
        o_colour = vec4(toon_shade_normal(n), 1.0);
    }
    o_position = vec4(v_position, 1.0);
    o_normal = vec4(n, 1.0);
    o_face = v_face + 1;  // 0 is the background
}
