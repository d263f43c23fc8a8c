// Stand-in for toonbake/glsl/toon.glsl (the glsl branch's fragment program):
// eqs. 1-5 exactly as toonbake.preview.fragment_shade does them, per fragment.
// Textures are read with texelFetch only (no float filtering needed): the
// bilinear lookups are preview's sample_bilinear (texel centres, clamp to
// edge, alpha-weighted), the ramp lookups ramps.sample_table (nearest or
// linear, texel centres, clamp to edge).
uniform sampler2D u_normal_map;   // encoded (N + 1) / 2, alpha = coverage; row 0 = the image's top
uniform float u_edge_step;        // S, texels
uniform vec3 u_light;             // unit, object space
uniform sampler2D u_ramps;        // row k: shade ramp k (RGB)
uniform int u_ramp_row;
uniform int u_ramp_size;
uniform int u_half;               // 1: t = (1 + N.L) / 2, 0: clamp(N.L, 0, 1)
uniform int u_linear;             // 1: linear ramp sampling
uniform sampler2D u_edge_ramp;    // row 0: edge weights (RGB)
uniform int u_edge_ramp_size;
uniform int u_edges;              // 0: no edges (W = 1)
uniform vec3 u_edge_color;
uniform int u_silhouette;         // 1: a billboard (alpha-0 texels are encoded 0)
uniform sampler2D u_grown;        // --edge-width: the atlas's grown weight
uniform int u_has_grown;

vec4 toon_bilinear(sampler2D tex, vec2 uv) {
    ivec2 size = textureSize(tex, 0);
    float x = clamp(uv.x * float(size.x) - 0.5, 0.0, float(size.x - 1));
    float y = clamp((1.0 - uv.y) * float(size.y) - 0.5, 0.0, float(size.y - 1));
    int x0 = min(int(x), size.x - 1), y0 = min(int(y), size.y - 1);
    int x1 = min(x0 + 1, size.x - 1), y1 = min(y0 + 1, size.y - 1);
    float fx = x - float(x0), fy = y - float(y0);
    vec4 c00 = texelFetch(tex, ivec2(x0, y0), 0), c10 = texelFetch(tex, ivec2(x1, y0), 0);
    vec4 c01 = texelFetch(tex, ivec2(x0, y1), 0), c11 = texelFetch(tex, ivec2(x1, y1), 0);
    float w00 = (1.0 - fx) * (1.0 - fy), w10 = fx * (1.0 - fy), w01 = (1.0 - fx) * fy, w11 = fx * fy;
    vec4 plain = c00 * w00 + c10 * w10 + c01 * w01 + c11 * w11;
    // A chart border's lookup reads the chart, never the unpadded gutter.
    float a00 = w00 * clamp(c00.a, 0.0, 1.0), a10 = w10 * clamp(c10.a, 0.0, 1.0);
    float a01 = w01 * clamp(c01.a, 0.0, 1.0), a11 = w11 * clamp(c11.a, 0.0, 1.0);
    float total = a00 + a10 + a01 + a11;
    if (total > 0.0) plain.rgb = (c00.rgb * a00 + c10.rgb * a10 + c01.rgb * a01 + c11.rgb * a11) / total;
    return plain;
}

vec3 toon_table(sampler2D table, int row, int n, float t) {
    float x = clamp(t, 0.0, 1.0) * float(n);
    if (u_linear == 0) return texelFetch(table, ivec2(clamp(int(x), 0, n - 1), row), 0).rgb;
    x = clamp(x - 0.5, 0.0, float(n - 1));
    int i = int(x);
    float f = x - float(i);
    vec3 a = texelFetch(table, ivec2(i, row), 0).rgb;
    vec3 b = texelFetch(table, ivec2(min(i + 1, n - 1), row), 0).rgb;
    return a + f * (b - a);
}

vec3 toon_shade_normal(vec3 n) {
    float ndl = dot(n, u_light);
    float t = u_half == 1 ? (1.0 + ndl) * 0.5 : clamp(ndl, 0.0, 1.0);
    return toon_table(u_ramps, u_ramp_row, u_ramp_size, t);
}

bool toon_usable(vec4 tap) {
    vec3 n = 2.0 * tap.rgb - 1.0;
    return tap.a > 0.0 && length(n) >= 0.5;
}

vec4 toon_fragment(vec2 uv) {
    vec4 centre = toon_bilinear(u_normal_map, uv);
    bool valid = toon_usable(centre);
    vec3 n = valid ? normalize(2.0 * centre.rgb - 1.0) : vec3(0.0);
    vec3 shaded = toon_shade_normal(n);
    if (u_edges == 1) {
        vec3 x = valid ? centre.rgb : vec3(0.0);
        vec3 total = vec3(0.0);
        vec2 size = vec2(textureSize(u_normal_map, 0));
        for (int dy = -1; dy <= 1; dy++) {
            for (int dx = -1; dx <= 1; dx++) {
                if (dx == 0 && dy == 0) continue;
                vec4 tap = toon_bilinear(u_normal_map, uv + vec2(float(dx), float(dy)) * u_edge_step / size);
                // An unusable tap is a copy of X (an atlas's gutter), or
                // encoded 0 (a billboard's cleared background), as in shade.
                vec3 missing = (u_silhouette == 1 && tap.a <= 0.0) ? vec3(0.0) : x;
                total += toon_usable(tap) ? tap.rgb : missing;
            }
        }
        vec3 l = 8.0 * x - total;
        float m = valid ? max(max(l.r, l.g), l.b) / 9.0 : 0.0;
        vec3 weight = toon_table(u_edge_ramp, 0, u_edge_ramp_size, clamp(1.0 - m, 0.0, 1.0));
        if (u_has_grown == 1) weight = min(weight, toon_bilinear(u_grown, uv).rgb);
        shaded = shaded * weight + u_edge_color * (1.0 - weight);
    }
    return vec4(shaded, centre.a);
}
