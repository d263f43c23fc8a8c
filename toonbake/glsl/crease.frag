#version 300 es
// toonbake view: a crease edge's coverage at this pixel, as preview draws
// it (toonbake.outline.segment_coverage: clamp(w / 2 + 0.5 - d, 0, 1) at
// distance d from the segment), where the edge is visible. Visibility is
// tested at the edge's point nearest the pixel centre (preview tests the
// midpoint of every piece of at most a pixel): the mesh drawn at the pixel
// under that point must not lie in front of it by more than u_slack along
// the ray. The test is against the plane of that pixel's face (its welded
// geometric normal and the buffer's position), not its depth value: the
// faces either side of the edge contain it exactly, at any slant, whereas
// a depth bias that lets a grazing face's own edge through would also let
// a hidden edge show. Coverage goes to the crease target (blend MAX).
precision highp float;
precision highp int;
precision highp sampler2D;
precision highp isampler2D;

flat in vec3 v_p0;
flat in vec3 v_p1;
flat in vec2 v_s0;
flat in vec2 v_s1;
flat in vec2 v_w;

uniform sampler2D u_position;      // pass 1: object-space position
uniform isampler2D u_face;         // pass 1: face index + 1, 0 = background
uniform sampler2D u_face_normals;  // per face: the welded mesh's unit geometric normal
uniform int u_face_width;
uniform int u_perspective;
uniform vec3 u_eye;
uniform vec3 u_direction;          // towards the camera (orthographic)
uniform float u_reach;             // width / 2 + 0.5 pixels
uniform float u_slack;             // depth bias, object units (preview's 1e-3 R)

out vec4 o_value;

void main() {
    vec2 p = gl_FragCoord.xy, d = v_s1 - v_s0;
    float s = clamp(dot(p - v_s0, d) / max(dot(d, d), 1e-12), 0.0, 1.0);
    vec2 nearest = v_s0 + s * d;
    float coverage = clamp(u_reach - length(p - nearest), 0.0, 1.0);
    if (coverage <= 0.0) discard;
    ivec2 size = textureSize(u_face, 0);
    ivec2 under = clamp(ivec2(floor(nearest)), ivec2(0), size - 1);
    int f = texelFetch(u_face, under, 0).r - 1;
    if (f >= 0) {
        // Screen-space parameter s to the edge's own (perspective-correct) t.
        float t = (s / v_w.y) / ((1.0 - s) / v_w.x + s / v_w.y);
        vec3 point = mix(v_p0, v_p1, t);
        vec3 n = texelFetch(u_face_normals, ivec2(f % u_face_width, f / u_face_width), 0).xyz;
        vec3 q = texelFetch(u_position, under, 0).xyz;
        vec3 towards = u_perspective == 1 ? normalize(u_eye - point) : u_direction;
        // The plane meets the ray from the point towards the camera at
        // distance -dot(point - q, n) / dot(towards, n); in front by more
        // than the slack hides the edge (no division: grazing planes pass).
        float along = dot(towards, n), offset = dot(point - q, n);
        if (-offset * sign(along) > u_slack * abs(along)) discard;
    }
    o_value = vec4(coverage, 0.0, 0.0, 1.0);
}
