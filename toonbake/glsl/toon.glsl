// toonbake: the paper's fragment program (Lee, Lee & Lee, "Cartoon Rendering
// for Bump Mapped Object"), eqs. 1-5, in GLSL ES 3.00, plus the toon
// controls of docs/cli.md (lights, occlusion, albedo, shadow colour,
// specular and rim bands). A function library: no #version line; prepend
// "#version 300 es" and a precision statement (the quad.frag wrapper does).
//
// It computes what `toonbake shade` (toonbake/shade.py) computes, texel by
// texel, with texelFetch on float textures so the results are bit-close to
// numpy's float32:
//
//   L_c = (8 X_c - A_c - ... - H_c) / 3   on the ENCODED normal (in [0, 1])
//   M   = max(L_R, L_G, L_B) / 3          (signed max: 9 M = max_c(9 X_c - window sum))
//   t   = clamp(N.L, 0, 1) or (1 + N.L) / 2, summed over the lights
//   C   = ShadeRamp(t),  W = EdgeRamp(clamp(1 - M, 0, 1))
//   C'  = C W + E (1 - W),  alpha = the normal map's alpha.
//
// toon_smooth(uv, view) instead computes what `toonbake preview --shading
// fragment` (toonbake.preview.fragment_shade) computes at one sample: the
// same equations on 9 alpha-weighted bilinear lookups at uv +- S / size, so
// bands and lines stay smooth under magnification; at texel centres it is
// toon_texel's value (up to rounding: see tests/test_glsl.py).
//
// Textures (all sampled with texelFetch, no filtering needed; the bilinear
// lookups are done here):
//   u_normal_map  RGBA32F (or RGBA16F/RGBA8): rgb the encoded normal, a the
//                 map's alpha. Row 0 of the image is uploaded first (t = 0):
//                 uv is the mesh's (v up), texel row = (1 - v) H.
//   u_stencil     R channel, when u_has_stencil: which texels the 9 taps see
//                 (toonbake.live.stencil_texture): 1 seen, 0.5 seen by its
//                 neighbours but draws no line itself (a seam-ring texel
//                 whose window reaches another chart), 0 unseen (a copy of
//                 X). Without it a texel is seen where alpha > 0.
//   u_ramp        RGBA32F, width >= both ramp sizes, 2 rows: row 0 the shade
//                 ramp (rgb), row 1 the edge ramp (rgb; a 1-channel edge
//                 ramp repeated). The paper's packed n x 2 ramp is this.
//   u_albedo, u_occlusion  optional, bilinear at uv (texel centres).

const int TOON_MAX_LIGHTS = 4;

uniform highp sampler2D u_normal_map;
uniform highp sampler2D u_stencil;
uniform bool u_has_stencil;
uniform bool u_silhouette;      // billboard: alpha-0 texels are background = encoded 0
uniform highp float u_edge_step; // S in texels (toonbake.shade.resolve_edge_step)

uniform highp sampler2D u_ramp;
uniform int u_shade_size;       // n of the shade ramp (row 0)
uniform int u_edge_size;        // n of the edge ramp (row 1)
uniform bool u_edges;           // false: W = 1 (--no-edges)
uniform int u_filter;           // 0 nearest: texel min(floor(t n), n - 1); 1 linear: texel centres
uniform int u_ndl;              // 0 clamp: t = clamp(N.L, 0, 1); 1 half: t = (1 + N.L) / 2
uniform highp vec3 u_edge_color;

uniform int u_light_count;      // 1 .. TOON_MAX_LIGHTS
uniform highp vec3 u_lights[TOON_MAX_LIGHTS];            // unit, object space
uniform highp float u_light_intensity[TOON_MAX_LIGHTS];  // default 1

uniform bool u_has_occlusion;
uniform highp sampler2D u_occlusion;  // the bake's ao map, channel 0
uniform bool u_has_albedo;
uniform highp sampler2D u_albedo;     // display RGB
uniform bool u_has_shadow_color;
uniform highp vec3 u_shadow_color;
uniform highp float u_specular;       // threshold T in (0, 1); <= 0: no specular band
uniform highp vec3 u_specular_color;
uniform highp float u_rim;            // width W in (0, 1]; <= 0: no rim band
uniform highp vec3 u_rim_color;
uniform highp vec3 u_view;            // unit view vector (towards the viewer), for toon_fragment

// The texel p of u_normal_map, clamped to the image (clamp-to-edge).
highp vec4 toon_map(ivec2 p) {
  ivec2 size = textureSize(u_normal_map, 0);
  return texelFetch(u_normal_map, clamp(p, ivec2(0), size - 1), 0);
}

// The map's alpha, clamped to [0, 1]; NaN is 0.
highp float toon_alpha(highp float a) {
  return isnan(a) ? 0.0 : clamp(a, 0.0, 1.0);
}

// Degenerate: a normal that is non-finite or shorter than 0.5 before
// normalising (toonbake.shade.MIN_NORMAL_LENGTH).
bool toon_degenerate(highp vec3 encoded) {
  highp vec3 n = encoded * 2.0 - 1.0;
  highp float length2 = n.x * n.x + n.y * n.y + n.z * n.z;
  return !(length2 >= 0.25) || isinf(length2) || isnan(length2);
}

// What the stencil takes from texel p: rgb the encoded value it sees (0 if
// none), a its count (1: it takes part, as itself or as silhouette
// background = encoded 0; 0: it is a copy of X and contributes X - X = 0).
highp vec4 toon_tap_texel(ivec2 p) {
  ivec2 size = textureSize(u_normal_map, 0);
  ivec2 q = clamp(p, ivec2(0), size - 1);
  highp vec4 m = texelFetch(u_normal_map, q, 0);
  highp float a = toon_alpha(m.a);
  bool seen = u_has_stencil ? texelFetch(u_stencil, q, 0).r > 0.25 : a > 0.0;
  seen = seen && !toon_degenerate(m.rgb);
  if (seen) return vec4(m.rgb, 1.0);
  return vec4(0.0, 0.0, 0.0, (u_silhouette && a == 0.0) ? 1.0 : 0.0);
}

// M of eqs. 1-2 at texel p: the 8 neighbours at +-S texels (corners at
// (+-S, +-S)), bilinear (texel centres) when S is fractional. Like numpy,
// the 3x3 window sum is taken down the rows ((up + X) + down), then along
// them ((left + centre) + right); each texel of a bilinear tap is replaced
// on its own with its weight.
highp float toon_edge_response(ivec2 p) {
  // A texel that is not seen itself (degenerate, outside the charts and
  // their rings, silhouette background, a blind ring texel) gets M = 0.
  ivec2 size = textureSize(u_normal_map, 0);
  ivec2 q = clamp(p, ivec2(0), size - 1);
  highp vec4 m = texelFetch(u_normal_map, q, 0);
  bool seen = u_has_stencil ? texelFetch(u_stencil, q, 0).r > 0.75 : toon_alpha(m.a) > 0.0;
  if (!seen || toon_degenerate(m.rgb)) return 0.0;

  int k = int(floor(u_edge_step));
  highp float f = u_edge_step - float(k);
  bool two = f != 0.0;          // a fractional step: two texels per tap
  highp float w0 = two ? 1.0 - f : 1.0;
  highp vec4 cols[3];           // window sums down the rows at -S, 0, +S
  for (int sx = 0; sx < 3; sx++) {
    int sign = sx - 1;
    int ntx = (sx == 1 || !two) ? 1 : 2;
    highp vec4 acc = vec4(0.0);
    for (int ix = 0; ix < ntx; ix++) {
      ivec2 c = p + ivec2(sign * (k + ix), 0);
      highp vec4 up = toon_tap_texel(c - ivec2(0, k));
      highp vec4 down = toon_tap_texel(c + ivec2(0, k));
      if (two) {
        up = up * w0 + toon_tap_texel(c - ivec2(0, k + 1)) * f;
        down = down * w0 + toon_tap_texel(c + ivec2(0, k + 1)) * f;
      }
      highp vec4 v = (up + toon_tap_texel(c)) + down;
      if (sx == 1 || !two) acc = v;
      else acc += v * (ix == 0 ? w0 : f);
    }
    cols[sx] = acc;
  }
  highp vec4 box = (cols[0] + cols[1]) + cols[2];
  highp vec3 x = vec3(m.rgb);
  highp vec3 r = box.a * x - box.rgb;
  return max(max(r.r, r.g), r.b) * (1.0 / 9.0);
}

// Sample row `row` of u_ramp (n texels) at the texel position x = t n
// (any value: clamping t to [0, 1] is clamping x to [0, n]).
highp vec3 toon_ramp(int row, int n, highp float x) {
  if (u_filter == 0) {
    int i = clamp(int(x), 0, n - 1);  // int() truncates: floor for x >= 0
    return texelFetch(u_ramp, ivec2(i, row), 0).rgb;
  }
  highp float c = clamp(x - 0.5, 0.0, float(n - 1));
  int i = int(c);
  highp float frac = c - float(i);
  highp vec3 v = texelFetch(u_ramp, ivec2(i, row), 0).rgb;
  highp vec3 d = i + 1 < n ? texelFetch(u_ramp, ivec2(i + 1, row), 0).rgb - v : vec3(0.0);
  return d * frac + v;
}

// An RGBA texture bilinear at uv (texel centres, clamp-to-edge; v up as
// u_normal_map), by texelFetch so a float texture needs no filtering.
highp vec4 toon_bilinear(highp sampler2D tex, highp vec2 uv) {
  ivec2 size = textureSize(tex, 0);
  highp vec2 pos = vec2(uv.x, 1.0 - uv.y) * vec2(size) - 0.5;
  highp vec2 base = floor(pos);
  highp vec2 w = pos - base;
  ivec2 p = ivec2(base);
  ivec2 hi = size - 1;
  highp vec4 a = texelFetch(tex, clamp(p, ivec2(0), hi), 0);
  highp vec4 b = texelFetch(tex, clamp(p + ivec2(1, 0), ivec2(0), hi), 0);
  highp vec4 c = texelFetch(tex, clamp(p + ivec2(0, 1), ivec2(0), hi), 0);
  highp vec4 d = texelFetch(tex, clamp(p + ivec2(1, 1), ivec2(0), hi), 0);
  return mix(mix(a, b, w.x), mix(c, d, w.x), w.y);
}

// The unit normal of texel p (zero where degenerate: N.L = 0).
highp vec3 toon_normal(ivec2 p) {
  highp vec3 encoded = toon_map(p).rgb;
  if (toon_degenerate(encoded)) return vec3(0.0);
  highp vec3 n = encoded * 2.0 - 1.0;
  highp float length2 = n.x * n.x + n.y * n.y + n.z * n.z;
  return n * (1.0 / sqrt(length2));
}

// Steps 1-6 of the toon controls (toonbake.shade.toon_colour, everything
// but the edges) for the unit normal `normal` (zero: N.L = 0) seen from the
// unit view vector `view`; uv is where albedo and occlusion are sampled.
highp vec3 toon_colour(highp vec3 normal, highp vec2 uv, highp vec3 view) {
  highp float n = float(u_shade_size);
  // 1. Ramp coordinate: t = clamp(sum_i I_i t_i, 0, 1).
  highp float t = 0.0;
  bool lit = false;
  highp float spec = -2.0;
  for (int i = 0; i < TOON_MAX_LIGHTS; i++) {
    if (i >= u_light_count) break;
    highp vec3 l = u_lights[i];
    highp float ndl = normal.x * l.x + normal.y * l.y + normal.z * l.z;
    highp float ti = u_ndl == 0 ? clamp(ndl, 0.0, 1.0) : (1.0 + ndl) * 0.5;
    t += u_light_intensity[i] * ti;
    lit = lit || ndl > 0.0;
    // A light opposite the viewer (L = -V) has no half vector: no highlight.
    highp vec3 h = l + view;
    highp float hl = sqrt(dot(h, h));
    if (hl > 1e-6) spec = max(spec, dot(normal, h / hl));
  }
  t = clamp(t, 0.0, 1.0);
  // 2. Occlusion darkens the ramp coordinate.
  // (NaN occlusion counts as 1, as in toonbake.shade.)
  if (u_has_occlusion) {
    highp float a = toon_bilinear(u_occlusion, uv).r;
    t *= isnan(a) ? 1.0 : clamp(a, 0.0, 1.0);
  }
  // 3. C = ShadeRamp(t) x albedo.
  highp vec3 colour = toon_ramp(0, u_shade_size, t * n);
  if (u_has_albedo) colour *= toon_bilinear(u_albedo, uv).rgb;
  // 4. Shadow colour where no light reaches (every N.L_i <= 0).
  if (u_has_shadow_color && !lit) colour *= u_shadow_color;
  // 5. Specular band, 6. rim band (after it).
  if (u_specular > 0.0 && spec > u_specular) colour = u_specular_color;
  highp float ndv = dot(normal, view);
  if (u_rim > 0.0 && ndv < u_rim && ndv > -1.0) colour = u_rim_color;
  return colour;
}

// Eqs. 1-5 with the toon controls at texel p of the normal map, seen from
// the unit view vector `view`; uv is where albedo and occlusion are sampled.
// Display RGB, straight alpha.
highp vec4 toon_texel(ivec2 p, highp vec2 uv, highp vec3 view) {
  highp vec3 colour = toon_colour(toon_normal(p), uv, view);
  // 7. Edges: W = EdgeRamp(1 - M) at the texel position n - M n.
  highp vec3 weight = vec3(1.0);
  if (u_edges) {
    highp float ne = float(u_edge_size);
    weight = toon_ramp(1, u_edge_size, toon_edge_response(p) * -ne + ne);
  }
  highp float alpha = toon_alpha(toon_map(p).a);
  return vec4(colour * weight + u_edge_color * (1.0 - weight), alpha);
}

// The texel under uv (v up: row (1 - v) H), as toon_texel.
ivec2 toon_texel_at(highp vec2 uv) {
  ivec2 size = textureSize(u_normal_map, 0);
  ivec2 p = ivec2(floor(vec2(uv.x, 1.0 - uv.y) * vec2(size)));
  return clamp(p, ivec2(0), size - 1);
}

// The paper's fragment program at uv, seen from u_view.
highp vec4 toon_fragment(highp vec2 uv) {
  return toon_texel(toon_texel_at(uv), uv, u_view);
}

// --- Smooth: eqs. 1-5 per sample on bilinear taps (preview --shading fragment)

// Texel q as the smooth lookup sees it: a seam-ring texel (u_stencil > 0
// where the map's alpha is 0) counts as alpha 1, as a chart texel: it holds
// the surface continued across the chart's border (toonbake.preview.fragment_shade).
highp vec4 toon_lookup_texel(ivec2 q) {
  highp vec4 m = texelFetch(u_normal_map, q, 0);
  if (u_has_stencil && !(m.a > 0.0) && texelFetch(u_stencil, q, 0).r > 0.25) m.a = 1.0;
  return m;
}

// The normal map at uv as toonbake.preview.sample_bilinear looks it up:
// bilinear (texel centres, clamp to edge), the four texels weighted by their
// alpha too, so a lookup on a chart border reads the chart and never an
// unpadded gutter (all four alpha 0: the plain bilinear value). rgb that
// value, a the plain bilinear alpha. The sums run in numpy's order.
highp vec4 toon_lookup(highp vec2 uv) {
  ivec2 size = textureSize(u_normal_map, 0);
  highp vec2 pos = vec2(uv.x * float(size.x) - 0.5, (1.0 - uv.y) * float(size.y) - 0.5);
  pos = clamp(pos, vec2(0.0), vec2(size - 1));
  ivec2 p0 = min(ivec2(pos), size - 1);
  ivec2 p1 = min(p0 + 1, size - 1);
  highp vec2 f = pos - vec2(p0);
  highp vec4 c0 = toon_lookup_texel(p0);
  highp vec4 c1 = toon_lookup_texel(ivec2(p1.x, p0.y));
  highp vec4 c2 = toon_lookup_texel(ivec2(p0.x, p1.y));
  highp vec4 c3 = toon_lookup_texel(p1);
  highp float w0 = (1.0 - f.x) * (1.0 - f.y);
  highp float w1 = f.x * (1.0 - f.y);
  highp float w2 = (1.0 - f.x) * f.y;
  highp float w3 = f.x * f.y;
  highp vec4 plain = ((c0 * w0 + c1 * w1) + c2 * w2) + c3 * w3;
  highp float a0 = w0 * toon_alpha(c0.a);
  highp float a1 = w1 * toon_alpha(c1.a);
  highp float a2 = w2 * toon_alpha(c2.a);
  highp float a3 = w3 * toon_alpha(c3.a);
  highp float total = ((a0 + a1) + a2) + a3;
  if (total > 0.0) plain.rgb = (((c0.rgb * a0 + c1.rgb * a1) + c2.rgb * a2) + c3.rgb * a3) / total;
  return plain;
}

// A lookup is usable where its alpha is > 0 and its decoded normal n is at
// least MIN_NORMAL_LENGTH (0.5) long; `len` gets |n|.
bool toon_usable(highp vec4 tap, out highp float len) {
  highp vec3 n = tap.rgb * 2.0 - 1.0;
  len = sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
  return tap.a > 0.0 && len >= 0.5;
}

// Eqs. 1-5 with the toon controls at one sample uv, seen from `view`, as
// toonbake.preview.fragment_shade computes them: N from the bilinear centre
// lookup, the 9 taps of eq. 1 bilinear at uv + (dx, dy) S / size (an
// unusable tap a copy of X; a billboard's background, alpha 0, encoded 0),
// so M is the atlas's M interpolated and band edges and lines stay smooth
// under magnification. At texel centres it is toon_texel's value. Display
// RGB, a the lookup's alpha.
highp vec4 toon_smooth(highp vec2 uv, highp vec3 view) {
  highp vec4 centre = toon_lookup(uv);
  highp float len;
  bool valid = toon_usable(centre, len);
  highp vec3 normal = valid ? (centre.rgb * 2.0 - 1.0) / len : vec3(0.0);
  highp vec3 colour = toon_colour(normal, uv, view);
  if (u_edges) {
    highp vec3 x = valid ? centre.rgb : vec3(0.0);
    highp vec2 size = vec2(textureSize(u_normal_map, 0));
    highp vec3 total = vec3(0.0);
    for (int dy = -1; dy <= 1; dy++) {
      for (int dx = -1; dx <= 1; dx++) {
        if (dx == 0 && dy == 0) continue;
        highp vec4 tap = toon_lookup(uv + vec2(float(dx) * u_edge_step / size.x, float(dy) * u_edge_step / size.y));
        highp float unused;
        highp vec3 missing = (u_silhouette && tap.a <= 0.0) ? vec3(0.0) : x;
        total += toon_usable(tap, unused) ? tap.rgb : missing;
      }
    }
    highp vec3 r = 8.0 * x - total;
    highp float m = valid ? max(max(r.r, r.g), r.b) / 9.0 : 0.0;
    highp vec3 weight = toon_ramp(1, u_edge_size, clamp(1.0 - m, 0.0, 1.0) * float(u_edge_size));
    colour = colour * weight + u_edge_color * (1.0 - weight);
  }
  return vec4(colour, toon_alpha(centre.a));
}
