"""toonbake/glsl/toon.glsl in a real browser (headless Chromium, WebGL2 on
SwiftShader) against ``toonbake shade`` (numpy) of the same maps: a
full-screen quad, one fragment per texel, read back at 8 bits."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from toonbake import live, procedural, ramps, shade
from toonbake.preview import Style

#: The fraction of pixels within 1/255 (every channel, straight alpha) required.
REQUIRED = 0.995

PAGE = """<!doctype html><meta charset=utf-8><canvas width=1 height=1></canvas>
<script id=vert type=x-shader>__VERT__</script><script id=frag type=x-shader>__FRAG__</script>
<script>
try {
  const cases = __CASES__;
  const gl = document.querySelector('canvas').getContext('webgl2');
  function compile(type, text) {
    const s = gl.createShader(type); gl.shaderSource(s, text); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error('compile: ' + gl.getShaderInfoLog(s));
    return s;
  }
  const prog = gl.createProgram();
  gl.attachShader(prog, compile(gl.VERTEX_SHADER, document.getElementById('vert').textContent));
  gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, document.getElementById('frag').textContent));
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error('link: ' + gl.getProgramInfoLog(prog));
  gl.useProgram(prog);
  gl.bindVertexArray(gl.createVertexArray());
  function floats(b64) {
    const s = atob(b64), u = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
    return new Float32Array(u.buffer);
  }
  function texture(unit, w, h, data) {
    const t = gl.createTexture();
    gl.activeTexture(gl.TEXTURE0 + unit); gl.bindTexture(gl.TEXTURE_2D, t);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, w, h, 0, gl.RGBA, gl.FLOAT, data);
    for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.NEAREST);
    for (const p of [gl.TEXTURE_WRAP_S, gl.TEXTURE_WRAP_T]) gl.texParameteri(gl.TEXTURE_2D, p, gl.CLAMP_TO_EDGE);
    return t;
  }
  const units = __UNITS__;
  const results = [];
  for (const c of cases) {
    for (const [name, unit] of Object.entries(units)) {
      const t = c.textures[name];
      texture(unit, t ? t.w : 1, t ? t.h : 1, t ? floats(t.data) : new Float32Array(4));
      gl.uniform1i(gl.getUniformLocation(prog, name), unit);
    }
    for (const [name, [kind, value]] of Object.entries(c.uniforms)) {
      const loc = gl.getUniformLocation(prog, name);
      if (loc === null) continue;  // optimised away
      if (kind.endsWith('v')) gl['uniform' + kind](loc, value);
      else if (kind === '3f') gl.uniform3f(loc, value[0], value[1], value[2]);
      else gl['uniform' + kind](loc, value);
    }
    const [w, h] = c.size || [c.textures.u_normal_map.w, c.textures.u_normal_map.h];
    const target = gl.createTexture();
    gl.activeTexture(gl.TEXTURE7); gl.bindTexture(gl.TEXTURE_2D, target);
    gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA8, w, h);
    const fb = gl.createFramebuffer(); gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, target, 0);
    gl.viewport(0, 0, w, h);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    let s = '';
    for (let i = 0; i < px.length; i += 0x8000) s += String.fromCharCode.apply(null, px.subarray(i, i + 0x8000));
    results.push(btoa(s));
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  }
  const err = gl.getError();
  if (err) throw new Error('gl error ' + err);
  window.__results = results;
  document.documentElement.dataset.ready = '1';
} catch (e) { window.__toonbakeError = String(e && e.stack || e); }
</script>"""


def _texture(array: np.ndarray) -> dict:
    a = np.ascontiguousarray(array, dtype="<f4")
    return {"w": a.shape[1], "h": a.shape[0], "data": base64.b64encode(a.tobytes()).decode()}


def render(
    browser, tmp_path, cases: list[live.Live], *, frag: str | None = None, extra: list[dict] | None = None
) -> list[np.ndarray]:
    """Each case drawn by quad.vert/quad.frag (or the fragment shader
    ``frag``) into an RGBA8 framebuffer of the map's size (or of the case's
    ``u_uvs`` texture in ``extra``, name -> float32 (H, W, 4), bound to
    unit 5): ``(H, W, 4)`` uint8, rows top-down (image row 0 is fragment
    row 0: no flip)."""
    from browser import open_page

    extra = extra or [{} for _ in cases]
    payload = []
    for c, more in zip(cases, extra):
        textures = {k: _texture(v) for k, v in {**c.textures, **more}.items()}
        item = {"textures": textures, "uniforms": c.uniforms}
        if "u_uvs" in more:
            item["size"] = [textures["u_uvs"]["w"], textures["u_uvs"]["h"]]
        payload.append(item)
    html = (
        PAGE.replace("__VERT__", live.source("quad.vert"))
        .replace("__FRAG__", frag or live.fragment_source())
        .replace("__UNITS__", json.dumps({**live.TEXTURE_UNITS, "u_uvs": 5}))
        .replace("__CASES__", json.dumps(payload))
    )
    path = tmp_path / "glsl.html"
    path.write_text(html, encoding="utf-8")
    page = open_page(browser, path.as_uri(), width=64, height=64, timeout_ms=300000)
    out = page.evaluate("window.__results")
    page.close()
    return [
        np.frombuffer(base64.b64decode(b), np.uint8).reshape(
            (more.get("u_uvs") if "u_uvs" in more else c.textures["u_normal_map"]).shape[:2] + (4,)
        )
        for b, c, more in zip(out, cases, extra)
    ]


def quantised(rgba: np.ndarray) -> np.ndarray:
    """float display values, straight alpha -> uint8 as the GPU stores them."""
    return np.round(np.clip(rgba, 0.0, 1.0) * 255.0).astype(np.uint8)


def agreement(got: np.ndarray, want: np.ndarray) -> float:
    """The fraction of pixels whose every channel is within 1/255."""
    return float(np.mean(np.all(np.abs(got.astype(int) - want.astype(int)) <= 1, axis=2)))


def to_8bit(pixels: np.ndarray) -> np.ndarray:
    """A normal map quantised to 8 bits as a PNG stores it (k / 255)."""
    return (np.round(np.clip(pixels, 0, 1) * 255) / 255).astype(np.float32)


# --- maps --------------------------------------------------------------------


def bumpy_map(size: int = 96) -> np.ndarray:
    """A fully covered 8-bit map: smooth bumps, a crease and a step (lines)."""
    y, x = np.mgrid[0:size, 0:size].astype(np.float64) / size
    h = 0.05 * np.sin(2 * np.pi * 3 * x) * np.cos(2 * np.pi * 2 * y)
    gx, gy = np.gradient(h, 1.0 / size)
    gx[:, size // 2 :] += 0.8  # a crease down the middle
    n = np.stack([-gx, gy, np.ones_like(gx)], axis=2)
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    enc = np.ones((size, size, 4), np.float32)
    enc[:, :, :3] = (n + 1) / 2
    enc[size // 4 : size // 3, size // 5 : size // 4, :3] = 0.5  # degenerate texels
    return to_8bit(enc)


def billboard_map(size: int = 96) -> np.ndarray:
    """A sphere's silhouette on a cleared (0.5 grey, alpha 0) background."""
    y, x = (np.mgrid[0:size, 0:size] + 0.5) / size * 2 - 1
    r2 = x * x + y * y
    inside = r2 < 0.8
    z = np.sqrt(np.clip(1 - r2, 0, 1))
    enc = np.full((size, size, 4), 0.5, np.float32)
    enc[:, :, 3] = 0
    enc[inside, 0], enc[inside, 1], enc[inside, 2] = (x[inside] + 1) / 2, (-y[inside] + 1) / 2, (z[inside] + 1) / 2
    enc[inside, 3] = 1
    return to_8bit(enc)


@pytest.fixture(scope="module")
def atlas_map():
    """A real small bake: procedural.relief_box at 128^2 (8-bit, as its PNG
    holds it) and its seam rings."""
    from toonbake.bake import BakeSettings, bake, ring_count

    settings = BakeSettings(size=128)
    result = bake(procedural.relief_box(32), settings=settings)
    return to_8bit(result.normals), ring_count(settings)


def packed_ramp() -> tuple[ramps.Ramp, ramps.Ramp]:
    """A painted n x 2 ramp image: 5 shade bands, row 1 dark below 0.96."""
    n = 64
    img = np.zeros((2, n, 3), np.float32)
    band = np.minimum(np.arange(n) * 5 // n, 4) / 4
    img[0] = np.stack([0.2 + 0.7 * band, 0.3 + 0.5 * band, 0.6 - 0.4 * band], axis=1)
    img[1] = (np.arange(n) >= int(0.96 * n))[:, None].astype(np.float32)
    img = np.round(img * 255) / 255
    return ramps.from_pixels(img, source="packed.png")


def reference(pixels, style: Style, light, *, silhouette: bool) -> np.ndarray:
    prepared = style.prepare(pixels, silhouette=silhouette)
    return quantised(style.shade(prepared, light))


LIGHT = (0.4, 0.5, 0.77)

SHADE_RAMPS = {
    "two-tone": lambda: (ramps.two_tone(), ramps.step_edge()),
    "three-tone": lambda: (ramps.three_tone(), ramps.step_edge()),
    "cool-warm": lambda: (ramps.cool_warm(), ramps.step_edge(0.02)),
    "packed": packed_ramp,
}


def test_sources_ship_and_compile_shape():
    """The package data is there and the wrapper inlines the library once."""
    frag = live.fragment_source()
    assert frag.startswith("#version 300 es") and frag.count("vec4 toon_fragment(") == 1
    assert not any(line.startswith("#version") for line in live.source("toon.glsl").splitlines())
    assert live.INCLUDE not in frag


def test_stencil_texture_marks_the_rings(atlas_map):
    pixels, rings = atlas_map
    assert rings > 0
    stencil = live.stencil_texture(pixels, silhouette=False, seam_rings=rings)
    covered = pixels[:, :, 3] > 0
    ring = shade.seam_ring(covered, rings)
    assert np.all(stencil[covered] == 1) and np.all(stencil[ring] > 0) and np.all(stencil[~(covered | ring)] == 0)
    assert live.stencil_texture(pixels, silhouette=True, seam_rings=rings) is None


def test_shader_equals_shade(browser, tmp_path, atlas_map):
    """Two-tone, three-tone, cool-warm and a packed ramp image, nearest and
    linear, on a covered map, an atlas with seam rings and a billboard, at
    S = 1, 1.5 and 2, with an edge colour: >= 99.5% of the pixels within 1/255."""
    atlas, rings = atlas_map
    maps = {"covered": (bumpy_map(), False, 0), "atlas": (atlas, False, rings), "billboard": (billboard_map(), True, 0)}
    cases, wants, names = [], [], []
    for i, (ramp_name, make) in enumerate(SHADE_RAMPS.items()):
        for filter in ("nearest", "linear"):
            for j, (map_name, (pixels, silhouette, seam)) in enumerate(maps.items()):
                step = (1.0, 1.5, 2.0)[(i + j) % 3]
                ramp, edge = make()
                colour = (0.1, 0.05, 0.3) if (i + j) % 2 else (0.0, 0.0, 0.0)
                style = Style(
                    ramp=ramp, edge_ramp=edge, filter=filter, edge_step=step, seam_rings=seam, edge_color=colour, jobs=1
                )
                cases.append(live.inputs(pixels, style, LIGHT, silhouette=silhouette))
                wants.append(reference(pixels, style, LIGHT, silhouette=silhouette))
                names.append(f"{ramp_name}/{filter}/{map_name}/S={step:g}")
    got = render(browser, tmp_path, cases)
    scores = {name: agreement(g, w) for name, g, w in zip(names, got, wants)}
    exact = min(float(np.mean(np.all(g == w, axis=2))) for g, w in zip(got, wants))
    worst = max(int(np.abs(g.astype(int) - w.astype(int)).max()) for g, w in zip(got, wants))
    print(
        "glsl == shade:",
        {k: round(v, 5) for k, v in scores.items()},
        f"identical bytes >= {exact:.5f}, max diff {worst}/255",
    )
    # The maps have lines and bands to get wrong (no vacuous agreement).
    for w in wants:
        assert len(np.unique(w.reshape(-1, 4), axis=0)) >= 3
    assert min(scores.values()) >= REQUIRED, {k: v for k, v in scores.items() if v < REQUIRED}


def test_no_edges_and_half_mapping(browser, tmp_path):
    """--no-edges (W = 1) and --ndl half on a two-tone ramp."""
    pixels = bumpy_map(64)
    styles = [
        Style(ramp=ramps.two_tone(), edge_ramp=None, jobs=1),
        Style(ramp=ramps.three_tone(), edge_ramp=ramps.step_edge(), ndl="half", filter="linear", edge_step=1.0, jobs=1),
    ]
    got = render(browser, tmp_path, [live.inputs(pixels, s, LIGHT) for s in styles])
    for g, s in zip(got, styles):
        assert agreement(g, reference(pixels, s, LIGHT, silhouette=False)) >= REQUIRED


def test_export_shader_writes_the_sources(run, tmp_path):
    """``toonbake export --shader DIR``: the GLB plus the shipped sources and
    the usage note, byte for byte."""
    from toonbake.imageio import write_image
    from toonbake.meshio import write_obj

    mesh = procedural.quad()
    write_obj(tmp_path / "q.low.obj", mesh)
    write_image(str(tmp_path / "t.png"), np.full((8, 8, 3), 0.5, np.float32), dtype="uint8", colorspace="srgb")
    r = run(
        "export",
        tmp_path / "q.low.obj",
        "--texture",
        tmp_path / "t.png",
        "-o",
        tmp_path / "q.glb",
        "--shader",
        tmp_path / "glsl",
    )
    assert r.code == 0, r.err
    written = sorted(p.name for p in (tmp_path / "glsl").iterdir())
    assert written == sorted(live.SOURCES)
    for name, text in live.shader_files().items():
        assert (tmp_path / "glsl" / name).read_text(encoding="utf-8") == text
    assert "ShaderMaterial" in (tmp_path / "glsl" / "USAGE.md").read_text()
    r = run(
        "export",
        tmp_path / "q.low.obj",
        "--texture",
        tmp_path / "t.png",
        "-o",
        tmp_path / "q.glb",
        "--shader",
        tmp_path / "g2",
        "--print-outputs",
    )
    assert r.code == 0 and len(r.out.split()) == 1 + len(live.SOURCES)


def test_toon_controls_equal_shade(browser, tmp_path, atlas_map):
    """Several lights with intensities, shadow colour, specular and rim
    bands, albedo and occlusion (the latter at half size: resampled
    bilinearly at the texel centres): shader == toonbake.shade."""
    atlas, rings = atlas_map
    h, w = atlas.shape[:2]
    y, x = np.mgrid[0:h, 0:w] / max(h, w)
    albedo = to_8bit(np.stack([0.6 + 0.4 * np.sin(9 * x), 0.7 + 0.3 * np.cos(7 * y), 0.5 + 0.5 * x * y], axis=2))
    occlusion = to_8bit(0.4 + 0.6 * np.cos(3 * x[::2, ::2]) * np.cos(2 * y[::2, ::2]))
    cases = [
        # (map, silhouette, rings, style options, lights, controls)
        (
            billboard_map(),
            True,
            0,
            dict(ramp=ramps.three_tone(), edge_ramp=ramps.step_edge(), edge_step=1.0),
            [(0.4, 0.5, 0.77), (-0.6, 0.2, 0.3, 0.6)],
            dict(
                shadow_color=(0.5, 0.4, 0.9),
                specular=0.9,
                specular_color=(1.0, 0.95, 0.8),
                rim=0.3,
                rim_color=(0.9, 0.9, 1.0),
            ),
        ),
        (
            atlas,
            False,
            rings,
            dict(ramp=ramps.cool_warm(), edge_ramp=ramps.step_edge(), filter="linear", edge_step=1.5),
            [(0.3, 0.8, 0.5, 0.7), (-0.5, -0.2, 0.8, 0.5), (0.0, -1.0, 0.1, 0.3)],
            dict(albedo=albedo, occlusion=occlusion, shadow_color=(0.6, 0.5, 0.8), view=(0.2, 0.3, 0.93)),
        ),
        (
            bumpy_map(),
            False,
            0,
            dict(ramp=ramps.two_tone(), edge_ramp=ramps.step_edge(), edge_step=2.0, edge_color=(0.2, 0.0, 0.1)),
            [(0.1, 0.2, 0.97), (0.8, 0.0, 0.6, 1.5)],
            dict(specular=0.97, rim=0.2, view=(0.3, 0.2, 0.93), occlusion=occlusion[:48, :48], albedo=albedo[:96, :96]),
        ),
    ]
    inputs, wants = [], []
    for pixels, silhouette, seam, options, lights, controls in cases:
        style = Style(seam_rings=seam, jobs=1, **options)
        inputs.append(live.inputs(pixels, style, lights, silhouette=silhouette, **controls))
        prepared = style.prepare(pixels, silhouette=silhouette)
        wants.append(
            quantised(
                shade.shade_prepared(
                    prepared, lights, ramp=style.ramp, filter=style.filter, ndl=style.ndl, jobs=1, **controls
                )
            )
        )
    got = render(browser, tmp_path, inputs)
    scores = [agreement(g, want) for g, want in zip(got, wants)]
    print("glsl == shade, toon controls:", [round(s, 5) for s in scores])
    # The controls show: the specular, rim and shadow colours are in the references.
    assert np.any(np.all(wants[0][:, :, :3] == quantised(np.array([1.0, 0.95, 0.8])), axis=2))
    assert np.any(np.all(wants[0][:, :, :3] == quantised(np.array([0.9, 0.9, 1.0])), axis=2))
    assert min(scores) >= REQUIRED, scores


def _three_build():
    """tests/node's three.js build folder (or $TOONBAKE_THREE), or a skip."""
    import os
    from pathlib import Path

    folder = Path(
        os.environ.get("TOONBAKE_THREE") or Path(__file__).parent / "node" / "node_modules" / "three" / "build"
    )
    if not (folder / "three.module.js").is_file():
        pytest.skip(f"no three.js at {folder} (npm ci --prefix tests/node)")
    return folder


def test_usage_note_runs_in_three(browser):
    """USAGE.md's ShaderMaterial, as written, in three.js's WebGLRenderer on a
    plane filling the canvas one pixel per texel: == toonbake shade."""
    import re

    build = _three_build()
    snippet = re.search(r"```js\n(.*?)```", live.source("USAGE.md"), re.S).group(1)
    snippet = snippet.replace("import * as THREE from 'three';", "")
    pixels = bumpy_map(64)
    style = Style(ramp=ramps.three_tone(), edge_ramp=ramps.step_edge(), edge_step=1.0, jobs=1)
    lights = [(0.4, 0.5, 0.77)]
    inputs = live.inputs(pixels, style, lights)
    want = reference(pixels, style, lights, silhouette=False)
    tex = {k: _texture(v) for k, v in inputs.textures.items()}
    page_js = """import * as THREE from './three.module.js';
try {
  const T = %s, U = %s, toonGlsl = %s;
  function floats(b64) { const s = atob(b64), u = new Uint8Array(s.length); for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i); return new Float32Array(u.buffer); }
  function data(t) { const d = new THREE.DataTexture(floats(t.data), t.w, t.h, THREE.RGBAFormat, THREE.FloatType);
    d.minFilter = d.magFilter = THREE.NearestFilter; d.flipY = false; d.needsUpdate = true; return d; }
  const normalTexture = data(T.u_normal_map), rampTexture = data(T.u_ramp), stencilTexture = null;
  %s
  for (const [name, [kind, value]] of Object.entries(U)) {
    if (kind === '3f') material.uniforms[name].value = new THREE.Vector3(...value);
    else if (kind === '3fv') material.uniforms[name].value = [0, 1, 2, 3].map(i => new THREE.Vector3(...value.slice(3 * i, 3 * i + 3)));
    else material.uniforms[name].value = typeof material.uniforms[name].value === 'boolean' ? !!value : value;
  }
  const canvas = document.querySelector('canvas');
  const renderer = new THREE.WebGLRenderer({ canvas, preserveDrawingBuffer: true });
  renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
  renderer.setPixelRatio(1); renderer.setSize(T.u_normal_map.w, T.u_normal_map.h, false);
  const scene = new THREE.Scene();
  scene.add(new THREE.Mesh(new THREE.PlaneGeometry(2, 2), material));
  const camera = new THREE.OrthographicCamera(-1, 1, 1, -1, 0.1, 10); camera.position.z = 1;
  renderer.render(scene, camera);
  const gl = renderer.getContext();
  if (gl.getError()) throw new Error('gl error');
  document.documentElement.dataset.ready = '1';
} catch (e) { window.__toonbakeError = String(e && e.stack || e); }
""" % (json.dumps(tex), json.dumps(inputs.uniforms), json.dumps(live.source("toon.glsl")), snippet)  # noqa: UP031 (the page is JavaScript: braces everywhere)
    html = f"<!doctype html><canvas width={pixels.shape[1]} height={pixels.shape[0]}></canvas><script type=module src=page.js></script>"
    files = {"index.html": (html, "text/html"), "page.js": (page_js, "text/javascript")}
    context = browser.new_context(viewport={"width": 128, "height": 128})
    errors = []

    def serve(route):
        name = route.request.url.rsplit("/", 1)[-1]
        if name in files:
            route.fulfill(body=files[name][0], content_type=files[name][1])
        elif (build / name).is_file():
            route.fulfill(body=(build / name).read_bytes(), content_type="text/javascript")
        else:
            route.fulfill(status=404, body="")

    context.route("http://toonbake.test/**", serve)
    page = context.new_page()
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.goto("http://toonbake.test/index.html")
    page.wait_for_function("document.documentElement.dataset.ready === '1' || window.__toonbakeError", timeout=120000)
    failure = page.evaluate("window.__toonbakeError || null")
    assert not failure and not errors, failure or errors
    from browser import canvas_pixels

    got = canvas_pixels(page)
    context.close()
    # The plane's v runs up the canvas and the note's uv flip takes glTF's
    # v-down convention: the canvas shows the map upside down.
    print("three.js ShaderMaterial == shade:", agreement(got[::-1], want), "unflipped:", agreement(got, want))
    assert agreement(got[::-1], want) >= REQUIRED, agreement(got[::-1], want)


# --- toon_smooth == preview --shading fragment --------------------------------

#: A wrapper that shades one sample per fragment: the sample's uv from the
#: RGBA32F texture u_uvs (xy) at the fragment, seen from u_view.
SMOOTH_FRAG = """#version 300 es
precision highp float;
precision highp int;
precision highp sampler2D;
uniform highp sampler2D u_uvs;
out highp vec4 o_color;
//#include toon.glsl
void main() {
  o_color = vec4(toon_smooth(texelFetch(u_uvs, ivec2(gl_FragCoord.xy), 0).xy, u_view).rgb, 1.0);
}
""".replace(live.INCLUDE, live.source("toon.glsl"))

#: The fraction of samples within 2/255 required of toon_smooth.
SMOOTH_REQUIRED = 0.99


def sample_uvs(shape, seed: int, rows: int = 48) -> np.ndarray:
    """``rows x 64`` sample UVs for a ``shape`` map: the first three quarters
    of the rows uniform at random, the last quarter at random texel centres;
    float32-exact (the GPU gets the same numbers numpy does). ``(rows, 64,
    2)`` float64."""
    h, w = shape
    rng = np.random.default_rng(seed)
    n = rows * 64
    uv = rng.random((n, 2))
    centres = n // 4
    i, j = rng.integers(0, w, centres), rng.integers(0, h, centres)
    uv[n - centres :] = np.stack([(i + 0.5) / w, 1.0 - (j + 0.5) / h], axis=1)
    return uv.astype(np.float32).astype(np.float64).reshape(rows, 64, 2)


def test_smooth_equals_preview_fragment(browser, tmp_path, atlas_map):
    """toon_smooth at random UVs and at texel centres == preview.fragment_shade
    at the same UVs (atlas with seam rings, billboard, covered map; nearest and
    linear, S = 1, 1.5, 2; an edge colour; several lights and the toon
    controls with albedo and occlusion): >= 99% of samples within 2/255."""
    from toonbake import preview as pv

    atlas, rings = atlas_map
    h, w = atlas.shape[:2]
    y, x = np.mgrid[0:h, 0:w] / max(h, w)
    albedo = to_8bit(np.stack([0.6 + 0.4 * np.sin(9 * x), 0.7 + 0.3 * np.cos(7 * y), 0.5 + 0.5 * x * y], axis=2))
    occlusion = to_8bit(0.4 + 0.6 * np.cos(3 * x[::2, ::2]) * np.cos(2 * y[::2, ::2]))
    view = (0.2, 0.3, 0.93)
    cases = {
        # name: (map, silhouette, rings, style options, lights, controls)
        "atlas/two-tone/nearest/S=1": (
            atlas,
            False,
            rings,
            dict(ramp=ramps.two_tone(), edge_ramp=ramps.step_edge(), edge_step=1.0),
            LIGHT,
            {},
        ),
        "atlas/three-tone/linear/S=1.5": (
            atlas,
            False,
            rings,
            dict(
                ramp=ramps.three_tone(),
                edge_ramp=ramps.step_edge(),
                filter="linear",
                edge_step=1.5,
                edge_color=(0.1, 0.05, 0.3),
            ),
            LIGHT,
            {},
        ),
        "atlas/cool-warm/controls/S=2": (
            atlas,
            False,
            rings,
            dict(ramp=ramps.cool_warm(), edge_ramp=ramps.step_edge(0.02), edge_step=2.0),
            [(0.3, 0.8, 0.5, 0.7), (-0.5, -0.2, 0.8, 0.5)],
            dict(
                albedo=albedo,
                occlusion=occlusion,
                shadow_color=(0.6, 0.5, 0.8),
                specular=0.95,
                rim=0.3,
                rim_color=(0.9, 0.9, 1.0),
            ),
        ),
        "billboard/packed/nearest/S=1": (
            billboard_map(),
            True,
            0,
            dict(zip(("ramp", "edge_ramp"), packed_ramp()), edge_step=1.0),
            LIGHT,
            {},
        ),
        "billboard/three-tone/controls/S=2": (
            billboard_map(),
            True,
            0,
            dict(ramp=ramps.three_tone(), edge_ramp=ramps.step_edge(), edge_step=2.0),
            [(0.4, 0.5, 0.77), (-0.6, 0.2, 0.3, 0.6)],
            dict(shadow_color=(0.5, 0.4, 0.9), specular=0.9, specular_color=(1.0, 0.95, 0.8), rim=0.3),
        ),
        "covered/two-tone/linear/S=1.5": (
            bumpy_map(),
            False,
            0,
            dict(ramp=ramps.two_tone(), edge_ramp=ramps.step_edge(), filter="linear", edge_step=1.5),
            LIGHT,
            {},
        ),
    }
    inputs, extra, wants = [], [], []
    for k, (pixels, silhouette, seam, options, lights, controls) in enumerate(cases.values()):
        textures = {key: controls[key] for key in ("albedo", "occlusion") if key in controls}
        bands = {key: v for key, v in controls.items() if key not in textures}
        style = Style(seam_rings=seam, jobs=1, **options, **bands, **textures)
        inputs.append(live.inputs(pixels, style, lights, silhouette=silhouette, view=view, **controls))
        uv = sample_uvs(pixels.shape[:2], seed=k)
        uvs = np.zeros(uv.shape[:2] + (4,), np.float32)
        uvs[..., :2] = uv
        extra.append({"u_uvs": uvs})
        colour, _ = pv.fragment_shade(
            pixels,
            uv.reshape(-1, 2),
            style,
            lights,
            silhouette=silhouette,
            view=np.asarray(view, np.float32) / np.linalg.norm(view),
        )
        wants.append(quantised(colour.reshape(uv.shape[:2] + (3,))))
    got = render(browser, tmp_path, inputs, frag=SMOOTH_FRAG, extra=extra)
    scores, random, centres, worst = {}, {}, {}, {}
    for name, g, want in zip(cases, got, wants):
        diff = np.abs(g[..., :3].astype(int) - want.astype(int)).max(-1)
        rows = diff.shape[0] * 3 // 4  # the random UVs; the rest are texel centres
        scores[name] = float(np.mean(diff <= 2))
        random[name], centres[name] = float(np.mean(diff[:rows] <= 2)), float(np.mean(diff[rows:] <= 2))
        worst[name] = int(diff[:rows].max())
        # The samples see bands and lines (no vacuous agreement).
        assert len(np.unique(want.reshape(-1, 3), axis=0)) >= 3, name
    print(
        "glsl toon_smooth == preview fragment_shade, within 2/255:",
        {k: round(v, 5) for k, v in scores.items()},
        "random UVs:",
        {k: round(v, 5) for k, v in random.items()},
        "max diff there /255:",
        worst,
        "texel centres:",
        {k: round(v, 5) for k, v in centres.items()},
    )
    assert min(scores.values()) >= SMOOTH_REQUIRED, scores
    # Off the texel-centre lines the lookup is continuous: float32 vs numpy's
    # float64 positions change nothing visible. At a texel centre next to
    # alpha-0 texels it is not: the alpha weighting turns a weight of 1e-7 on
    # a covered neighbour into that neighbour's whole value, and the two
    # round the tap positions (uv +- S / size) to opposite sides of the
    # centre. On a billboard that flips a tap between background (encoded 0)
    # and the silhouette's texel: a line there or not (~2% of the centres).
    assert min(random.values()) >= 0.999, random
