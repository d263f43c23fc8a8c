"""``export --material mtoon`` in a real browser: three.js's GLTFLoader with
three-vrm's MToon loader plugin (``@pixiv/three-vrm``, pinned in tests/node)
reads the material as an MToonMaterial with exactly the parameters toonbake
wrote, and a frame of a lit sphere shows the ramp's lit colour towards the
light and its shade colour away from it.

Needs Chromium (the ``browser`` fixture), three.js and three-vrm from
tests/node (``npm ci --prefix tests/node``); skips saying which is missing.
Files are served from a loopback http server (module scripts do not load
from file://), stopped after the test.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from browser import open_page, serve

from toonbake import gltf, procedural, ramps
from toonbake.imageio import write_image
from toonbake.meshio import write_obj

NODE = Path(__file__).resolve().parent / "node" / "node_modules"
SIZE = 128

PAGE = """<!doctype html><html><head><link rel="icon" href="data:,"></head><body style="margin:0">
<canvas width="%(size)d" height="%(size)d"></canvas>
<script type="importmap">{"imports": {"three": "./three/build/three.module.js", "three/addons/": "./three/examples/jsm/",
  "@pixiv/three-vrm": "./pixiv/three-vrm/lib/three-vrm.module.js",
  "@pixiv/three-vrm-materials-v0compat": "./pixiv/three-vrm-materials-v0compat/lib/three-vrm-materials-v0compat.module.js"}}</script>
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { MToonMaterial, MToonMaterialLoaderPlugin } from '@pixiv/three-vrm';
import { VRMMaterialsV0CompatPlugin } from '@pixiv/three-vrm-materials-v0compat';  // a VRM 0.x converter; a no-op on VRM 1.0 MToon
try {
  const size = %(size)d;
  const renderer = new THREE.WebGLRenderer({ canvas: document.querySelector('canvas'), antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(size, size, false);
  renderer.outputColorSpace = THREE.SRGBColorSpace;  // display values out, as toonbake's ramps hold
  renderer.setClearColor(0x000000, 1);
  const load = async (name) => {
    const loader = new GLTFLoader();
    loader.register((parser) => new VRMMaterialsV0CompatPlugin(parser));
    loader.register((parser) => new MToonMaterialLoaderPlugin(parser));
    const gltf = await loader.loadAsync(name);
    let mesh = null;
    gltf.scene.traverse((o) => { if (o.isMesh) mesh = o; });
    return { gltf, mesh };
  };
  const out = {};
  for (const name of ['plain', 'full']) {
    const { gltf, mesh } = await load(name + '.glb');
    const materials = Array.isArray(mesh.material) ? mesh.material : [mesh.material];
    const m = materials[0];
    out[name] = {
      mtoon: m instanceof MToonMaterial, count: materials.length, outline: materials.map((x) => !!x.isOutline),
      shadeColorFactor: m.shadeColorFactor.toArray(), litFactor: m.color.toArray(), shadingShiftFactor: m.shadingShiftFactor,
      shadingToonyFactor: m.shadingToonyFactor, parametricRimColorFactor: m.parametricRimColorFactor.toArray(),
      parametricRimFresnelPowerFactor: m.parametricRimFresnelPowerFactor, parametricRimLiftFactor: m.parametricRimLiftFactor,
      rimLightingMixFactor: m.rimLightingMixFactor, outlineWidthMode: m.outlineWidthMode, outlineWidthFactor: m.outlineWidthFactor,
      outlineColorFactor: m.outlineColorFactor.toArray(), outlineLightingMixFactor: m.outlineLightingMixFactor,
      map: !!m.map, shadeMultiplyTexture: !!m.shadeMultiplyTexture,
    };
    if (name === 'plain') {
      const scene = new THREE.Scene();
      scene.add(gltf.scene);
      // MToon's direct term is lightColor * BRDF_Lambert(mix(shade, lit, s)) = I / pi * ...: I = pi gives the colours as they are.
      const light = new THREE.DirectionalLight(0xffffff, Math.PI);
      light.position.set(1, 0, 0);  // towards +x: N.L = x on the unit sphere
      scene.add(light);
      const camera = new THREE.OrthographicCamera(-1.25, 1.25, 1.25, -1.25, 0.1, 10);
      camera.position.set(0, 0, 5);
      renderer.render(scene, camera);
      const gl = renderer.getContext();
      const px = new Uint8Array(size * size * 4);
      gl.readPixels(0, 0, size, size, gl.RGBA, gl.UNSIGNED_BYTE, px);
      let s = '';
      for (let i = 0; i < px.length; i += 0x8000) s += String.fromCharCode.apply(null, px.subarray(i, i + 0x8000));
      out.pixels = btoa(s);  // rows bottom-up
    }
  }
  window.__out = out;
  document.documentElement.dataset.ready = '1';
} catch (e) { window.__toonbakeError = String(e && e.stack || e); }
</script></body></html>"""


@pytest.fixture
def served(tmp_path):
    """A loopback http server on tmp_path (three.js and three-vrm linked in); its URL."""
    for package in (
        "three/build/three.module.js",
        "@pixiv/three-vrm/lib/three-vrm.module.js",
        "@pixiv/three-vrm-materials-v0compat/lib/three-vrm-materials-v0compat.module.js",
    ):
        if not (NODE / package).is_file():
            pytest.skip(f"{package} not installed in {NODE} (npm ci --prefix tests/node)")
    (tmp_path / "three").symlink_to(NODE / "three", target_is_directory=True)
    (tmp_path / "pixiv").symlink_to(NODE / "@pixiv", target_is_directory=True)
    with serve(tmp_path) as url:
        yield tmp_path, url


def _sphere():
    m = procedural.icosphere(4)
    v = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    return m.replace(vertices=v, normals=v, uvs=(v[:, :2] + 1.0) / 2.0)


def test_three_vrm_loads_toonbakes_mtoon_and_shades_the_sphere(browser, served, run):
    root, url = served
    write_obj(root / "ball.low.obj", _sphere())
    write_image(root / "white.png", np.ones((4, 4, 4), np.float32), dtype="uint8", colorspace="srgb")
    base = [root / "ball.low.obj", "--texture", root / "white.png", "--material", "mtoon", "-q"]
    assert run("export", *base, "-o", root / "plain.glb").code == 0
    full = [
        "--ramp",
        "three-tone",
        "--rim",
        "0.3",
        "--rim-color",
        "#ffd0a0",
        "--outline-width",
        "0.02",
        "--outline-color",
        "#203040",
    ]
    r = run("export", *base, *full, "-o", root / "full.glb")
    assert r.code == 0, r.err
    (root / "page.html").write_text(PAGE % {"size": SIZE})
    page = open_page(browser, f"{url}/page.html", width=SIZE, height=SIZE, timeout_ms=120000)
    out = page.evaluate("window.__out")
    page.close()

    for name, outlined in (("plain", False), ("full", True)):
        got = out[name]
        doc, _ = gltf.read_glb((root / f"{name}.glb").read_bytes())
        mat = doc["materials"][0]
        ext = mat["extensions"]["VRMC_materials_mtoon"]
        assert got["mtoon"] and got["map"] and got["shadeMultiplyTexture"], got
        # three keeps JSON numbers as they are (colours: linear in, linear working space).
        assert got["shadeColorFactor"] == ext["shadeColorFactor"]
        assert got["litFactor"] == mat["pbrMetallicRoughness"]["baseColorFactor"][:3]
        assert (
            got["shadingShiftFactor"] == ext["shadingShiftFactor"]
            and got["shadingToonyFactor"] == ext["shadingToonyFactor"]
        )
        assert (got["count"], got["outline"]) == ((2, [False, True]) if outlined else (1, [False]))
        if outlined:
            for key in (
                "parametricRimColorFactor",
                "parametricRimFresnelPowerFactor",
                "parametricRimLiftFactor",
                "rimLightingMixFactor",
                "outlineWidthMode",
                "outlineWidthFactor",
                "outlineColorFactor",
                "outlineLightingMixFactor",
            ):
                assert got[key] == ext[key], key
    print(
        "three-vrm MToonMaterial of full.glb:",
        json.dumps({k: out["full"][k] for k in ("shadingShiftFactor", "shadingToonyFactor", "outlineWidthMode")}),
    )

    pixels = np.frombuffer(base64.b64decode(out["pixels"]), np.uint8).reshape(SIZE, SIZE, 4)[::-1].astype(int)
    two = ramps.two_tone()
    lit, dark = (np.rint(two.values[i] * 255).astype(int) for i in (-1, 0))

    def at(x):  # pixel at (x, 0) on the sphere, in the camera's [-1.25, 1.25] frame
        col = int((x + 1.25) / 2.5 * SIZE)
        return pixels[SIZE // 2, col, :3]

    for x in (0.3, 0.6, 0.9):  # N.L = x > 0: lit
        assert np.abs(at(x) - lit).max() <= 2, (x, at(x), lit)
    for x in (-0.3, -0.6, -0.9):  # N.L < 0: the shade colour (the ramp's dark end)
        assert np.abs(at(x) - dark).max() <= 2, (x, at(x), dark)
    print(
        f"three-vrm frame: lit {at(0.6).tolist()} (ramp {lit.tolist()}), shade {at(-0.6).tolist()} (ramp {dark.tolist()})"
    )
