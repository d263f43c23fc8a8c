#version 300 es
// toonbake view, pass 1: the toon colour of every fragment (toon.glsl's
// toon_texel at the fragment's texel, as toon_fragment, with V per fragment:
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
uniform int u_perspective;
uniform highp vec3 u_eye;       // perspective: the eye; orthographic: V is u_view

//#include toon.glsl

// Without a map: the interpolated mesh normal through the shade ramp, the
// lights combined as toon_texel combines them (no edges: the outline pass
// draws the lines).
vec3 toon_shade_normal(vec3 normal) {
    float t = 0.0;
    for (int i = 0; i < TOON_MAX_LIGHTS; i++) {
        if (i >= u_light_count) break;
        float ndl = dot(normal, u_lights[i]);
        t += u_light_intensity[i] * (u_ndl == 0 ? clamp(ndl, 0.0, 1.0) : (1.0 + ndl) * 0.5);
    }
    return toon_ramp(0, u_shade_size, clamp(t, 0.0, 1.0) * float(u_shade_size));
}

layout(location = 0) out vec4 o_colour;
layout(location = 1) out vec4 o_position;
layout(location = 2) out vec4 o_normal;
layout(location = 3) out int o_face;

void main() {
    vec3 n = normalize(v_normal);
    if (u_has_map == 1) {
        // V towards the viewer per fragment (spec: preview and view).
        vec3 view = u_perspective == 1 ? normalize(u_eye - v_position) : u_view;
        o_colour = vec4(toon_texel(toon_texel_at(v_uv), v_uv, view).rgb, 1.0);
    } else {
        o_colour = vec4(toon_shade_normal(n), 1.0);
    }
    o_position = vec4(v_position, 1.0);
    o_normal = vec4(n, 1.0);
    o_face = v_face + 1;  // 0 is the background
}
