#version 300 es
// toonbake view, the outline passes of `toonbake preview` (toonbake/outline.py)
// over the buffers of pass 1, one program, four stages (u_stage):
//   0: normal responses: M of eqs. 1-2 with |L_c| of the encoded face normals
//      (R) and of the interpolated mesh normals (G), each > NORMAL_THRESHOLD;
//   1: normal marks: R and the 3x3 dilation of G;
//   2: all marks: coverage and depth discontinuities with the 4 neighbours,
//      and the normal marks that have at least MIN_NORMAL_MARKS marks in
//      their 7x7 window (outline.py drops 8-connected groups of fewer than
//      that; a window count is the GPU's cheap stand-in);
//   3: the line coverage clamp(w/2 - d, 0, 1) at distance d from the nearest
//      mark, its max with the crease lines' coverage (crease.frag), composited
//      as preview's _resolve does, over the background.
precision highp float;
precision highp int;
precision highp sampler2D;
precision highp isampler2D;

uniform int u_stage;
uniform sampler2D u_colour;     // pass 1 colour
uniform sampler2D u_position;   // xyz, w = 1 where hit
uniform sampler2D u_normal;     // interpolated unit mesh normal
uniform isampler2D u_face;      // face index + 1, 0 = background
uniform sampler2D u_face_normals;   // per face: the welded mesh's unit geometric normal
uniform isampler2D u_face_ids;      // per face: its welded vertex indices
uniform int u_face_width;           // width of the two face tables
uniform sampler2D u_previous;   // the previous stage's output
uniform int u_perspective;
uniform vec3 u_eye;             // perspective eye
uniform vec3 u_direction;       // towards the camera (orthographic rays run along -direction)
uniform float u_tolerance;      // DEPTH_TOLERANCE x framing radius
uniform float u_threshold;      // NORMAL_THRESHOLD
uniform int u_min_marks;
uniform float u_width;          // line width, pixels
uniform vec3 u_line_colour;
uniform int u_outline;          // 0: no outlines
uniform sampler2D u_creases;    // crease lines' coverage (R), crease.frag
uniform int u_crease;           // 0: no crease lines
uniform vec4 u_background;      // rgb, a = 1 for an opaque background, 0 for none

out vec4 o_value;

ivec2 g_size;

bool inside(ivec2 p) { return p.x >= 0 && p.y >= 0 && p.x < g_size.x && p.y < g_size.y; }
ivec2 clamped(ivec2 p) { return clamp(p, ivec2(0), g_size - 1); }
int face_at(ivec2 p) { return texelFetch(u_face, p, 0).r - 1; }
ivec2 face_texel(int f) { return ivec2(f % u_face_width, f / u_face_width); }
vec3 face_normal(int f) { return texelFetch(u_face_normals, face_texel(f), 0).xyz; }

vec3 normal_of(ivec2 p, bool geometric) {
    int f = face_at(p);
    if (f < 0) return vec3(0.0);
    return geometric ? face_normal(f) : texelFetch(u_normal, p, 0).xyz;
}

// outline.normal_response at p: misses (and, by edge padding, the pixels
// beyond the image border replicated) count as copies of X.
float response(ivec2 p, bool geometric) {
    if (face_at(p) < 0) return 0.0;
    vec3 x = (normal_of(p, geometric) + 1.0) * 0.5;
    vec3 total = vec3(0.0);
    float count = 0.0;
    for (int dy = -1; dy <= 1; dy++) {
        for (int dx = -1; dx <= 1; dx++) {
            if (dx == 0 && dy == 0) continue;
            ivec2 q = clamped(p + ivec2(dx, dy));
            if (face_at(q) >= 0) {
                total += (normal_of(q, geometric) + 1.0) * 0.5;
                count += 1.0;
            }
        }
    }
    vec3 laplacian = (count * x - total) / 3.0;
    return max(max(abs(laplacian.x), abs(laplacian.y)), abs(laplacian.z)) / 3.0;
}

vec3 ray_to(vec3 point) { return u_perspective == 1 ? normalize(point - u_eye) : -u_direction; }

// outline._plane_gap: distance along q's ray from q's point to p's face plane.
float plane_gap(vec3 pp, vec3 np, vec3 pq) {
    float along = abs(dot(ray_to(pq), np));
    float offset = abs(dot(pq - pp, np));
    return along > 1e-9 ? offset / along : 1e30;
}

bool contour(ivec2 p, ivec2 q) {
    if (!inside(q)) return false;
    int fp = face_at(p), fq = face_at(q);
    if ((fp >= 0) != (fq >= 0)) return true;  // silhouette against the background
    if (fp < 0) return false;
    ivec3 a = texelFetch(u_face_ids, face_texel(fp), 0).xyz;
    ivec3 b = texelFetch(u_face_ids, face_texel(fq), 0).xyz;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            if (a[i] == b[j]) return false;  // faces sharing a vertex never count
    vec3 pp = texelFetch(u_position, p, 0).xyz, pq = texelFetch(u_position, q, 0).xyz;
    float gap = min(plane_gap(pp, face_normal(fp), pq), plane_gap(pq, face_normal(fq), pp));
    return gap > u_tolerance;
}

void main() {
    g_size = textureSize(u_face, 0);
    // Row 0 of the buffers is the image's bottom; preview's rows run down.
    // The stencils are symmetric, so nothing depends on the direction.
    ivec2 p = ivec2(gl_FragCoord.xy);
    if (u_stage == 0) {
        o_value = vec4(response(p, true) > u_threshold ? 1.0 : 0.0, response(p, false) > u_threshold ? 1.0 : 0.0, 0.0, 1.0);
    } else if (u_stage == 1) {
        bool shading = false;
        for (int dy = -1; dy <= 1; dy++)
            for (int dx = -1; dx <= 1; dx++) {
                ivec2 q = p + ivec2(dx, dy);
                if (inside(q) && texelFetch(u_previous, q, 0).g > 0.5) shading = true;
            }
        o_value = vec4(shading && texelFetch(u_previous, p, 0).r > 0.5 ? 1.0 : 0.0, 0.0, 0.0, 1.0);
    } else if (u_stage == 2) {
        bool marked = false;
        if (texelFetch(u_previous, p, 0).r > 0.5) {
            int count = 0;
            for (int dy = -3; dy <= 3; dy++)
                for (int dx = -3; dx <= 3; dx++) {
                    ivec2 q = p + ivec2(dx, dy);
                    if (inside(q) && texelFetch(u_previous, q, 0).r > 0.5) count++;
                }
            marked = count >= u_min_marks;
        }
        marked = marked || contour(p, p + ivec2(1, 0)) || contour(p, p - ivec2(1, 0)) || contour(p, p + ivec2(0, 1)) || contour(p, p - ivec2(0, 1));
        o_value = vec4(marked ? 1.0 : 0.0, 0.0, 0.0, 1.0);
    } else {
        float ink = 0.0;
        if (u_outline == 1) {
            int reach = int(ceil(u_width * 0.5));
            for (int dy = -reach; dy <= reach; dy++)
                for (int dx = -reach; dx <= reach; dx++) {
                    ivec2 q = p + ivec2(dx, dy);
                    if (inside(q) && texelFetch(u_previous, q, 0).r > 0.5)
                        ink = max(ink, clamp(u_width * 0.5 - length(vec2(dx, dy)), 0.0, 1.0));
                }
        }
        // preview takes the max of the two coverages (line_coverage).
        if (u_crease == 1) ink = max(ink, texelFetch(u_creases, p, 0).r);
        bool hit = face_at(p) >= 0;
        vec3 rgb = hit ? mix(texelFetch(u_colour, p, 0).rgb, u_line_colour, ink) : u_line_colour;
        float alpha = hit ? 1.0 : ink;
        if (u_background.a > 0.5) {
            rgb = rgb * alpha + u_background.rgb * (1.0 - alpha);
            alpha = 1.0;
        } else if (alpha <= 0.0) {
            rgb = vec3(0.0);
        }
        o_value = vec4(rgb, alpha);
    }
}
