"""The tangent-space GLB in a real browser: three.js's own GLTFLoader and
its standard normal-map path (vertex TANGENT, normalTexture), on a mesh with
mirrored UVs; the shaded normals equal the object-space map's.

Needs Chromium (the ``browser`` fixture) and three.js from tests/node
(``npm install --prefix tests/node``); skips saying which is missing. The
page is served from a loopback http server (module scripts do not load from
file://), stopped after the test.
"""

from __future__ import annotations

import base64
from pathlib import Path

import gltf_scene
import numpy as np
import pytest
from browser import open_page, serve

from toonbake import gltf
from toonbake.conventions import decode_normals
from toonbake.imageio import write_image
from toonbake.meshio import write_obj

THREE = Path(__file__).resolve().parent / "node" / "node_modules" / "three"
SIZE = 256  # map and render size: one texel per pixel

PAGE = """<!doctype html><html><head><link rel="icon" href="data:,"></head><body style="margin:0">
<canvas width="%(size)d" height="%(size)d"></canvas>
<script type="importmap">{"imports": {"three": "./three/build/three.module.js", "three/addons/": "./three/examples/jsm/"}}</script>
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
try {
  const size = %(size)d;
  const canvas = document.querySelector('canvas');
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true, alpha: true });
  renderer.setPixelRatio(1);
  renderer.setSize(size, size, false);
  renderer.outputColorSpace = THREE.LinearSRGBColorSpace;  // raw values out: normals, not colours
  renderer.setClearColor(0x000000, 0);
  // Looking down -z at the unit square: view space is object space.
  const camera = new THREE.OrthographicCamera(0, 1, 1, 0, 0.1, 10);
  camera.position.set(0, 0, 5);
  const gl = renderer.getContext();
  const read = () => {
    const px = new Uint8Array(size * size * 4);
    gl.readPixels(0, 0, size, size, gl.RGBA, gl.UNSIGNED_BYTE, px);
    let s = '';
    for (let i = 0; i < px.length; i += 0x8000) s += String.fromCharCode.apply(null, px.subarray(i, i + 0x8000));
    return btoa(s);  // rows bottom-up
  };
  const objectMap = await new THREE.TextureLoader().loadAsync('object.png');
  objectMap.flipY = false;  // glTF's convention, as the loader sets for its own textures
  objectMap.colorSpace = THREE.NoColorSpace;
  const out = {};
  for (const name of ['asset', 'flipped']) {
    const gltf = await new GLTFLoader().loadAsync(name + '.glb');
    let mesh = null;
    gltf.scene.traverse((o) => { if (o.isMesh) mesh = o; });
    const standard = mesh.material;
    const scene = new THREE.Scene();
    scene.add(gltf.scene);
    // three's standard normal-map path (USE_TANGENT, normal_fragment_maps) with the loaded map and scale,
    // writing the perturbed normal instead of lighting it.
    mesh.material = new THREE.MeshNormalMaterial({ normalMap: standard.normalMap, normalScale: standard.normalScale.clone() });
    renderer.render(scene, camera);
    const shaded = read();
    mesh.material = new THREE.MeshBasicMaterial({ map: objectMap });
    renderer.render(scene, camera);
    out[name] = {
      material: standard.type, normalMap: !!standard.normalMap, tangent: !!mesh.geometry.attributes.tangent,
      normalScale: [standard.normalScale.x, standard.normalScale.y], shaded, expected: read(),
    };
  }
  window.__out = out;
  document.documentElement.dataset.ready = '1';
} catch (e) { window.__toonbakeError = String(e && e.stack || e); }
</script></body></html>"""


def _pixels(data: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(data), np.uint8).reshape(SIZE, SIZE, 4)[::-1]


@pytest.fixture
def served(tmp_path):
    """A loopback http server on tmp_path (with three.js linked in); its URL."""
    if not (THREE / "build" / "three.module.js").is_file():
        pytest.skip(f"three.js not installed at {THREE} (npm install --prefix tests/node)")
    (tmp_path / "three").symlink_to(THREE, target_is_directory=True)
    with serve(tmp_path) as url:
        yield tmp_path, url


def _angles(shaded: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """Degrees between the rendered and the expected normals at the covered
    pixels, 2 px from the image border kept out (clamped filtering there)."""
    a = decode_normals(shaded[..., :3].astype(np.float32) / 255)
    b = decode_normals(expected[..., :3].astype(np.float32) / 255)
    covered = (expected[..., 3] > 0) & (np.einsum("...i,...i", a, a) > 0) & (np.einsum("...i,...i", b, b) > 0)
    covered[:2], covered[-2:], covered[:, :2], covered[:, -2:] = False, False, False, False
    cos = np.clip(np.einsum("...i,...i", a, b), -1.0, 1.0)
    return np.degrees(np.arccos(cos))[covered], covered


def test_three_shades_the_tangent_glb_like_the_object_space_map(browser, served, run):
    root, url = served
    mesh = gltf_scene.mirrored_relief()
    write_obj(root / "plate.low.obj", mesh)
    write_image(root / "object.png", gltf_scene.object_map(SIZE), dtype="uint16", colorspace="linear")
    write_image(root / "toon.png", np.ones((4, 4, 4), np.float32), dtype="uint8", colorspace="srgb")
    r = run(
        "export",
        root / "plate.low.obj",
        "--texture",
        root / "toon.png",
        "--normal-map",
        "tangent",
        "--normals",
        root / "object.png",
        "--material",
        "pbr",
        "-o",
        root / "asset.glb",
        "-q",
    )
    assert r.code == 0, r.err
    # The negative control: the same file with every bitangent sign flipped.
    doc, binary = gltf.read_glb((root / "asset.glb").read_bytes())
    prim = doc["meshes"][0]["primitives"][0]
    tangents = gltf.accessor_array(doc, binary, prim["attributes"]["TANGENT"]).astype(np.float64)
    assert set(np.unique(tangents[:, 3])) == {-1.0, 1.0}  # the mirrored half has sign -1
    flipped = tangents * [1, 1, 1, -1]
    split = mesh  # no vertex of this mesh needs a copy
    assert len(tangents) == len(mesh.vertices)
    (root / "flipped.glb").write_bytes(
        gltf.glb_bytes(
            split,
            (root / "toon.png").read_bytes(),
            normal_texture=gltf.view_bytes(doc, binary, doc["images"][1]["bufferView"]),
            tangents=flipped,
            material="pbr",
        )
    )
    (root / "page.html").write_text(PAGE % {"size": SIZE})
    page = open_page(browser, f"{url}/page.html", width=SIZE, height=SIZE, timeout_ms=120000)
    out = page.evaluate("window.__out")
    page.close()
    result = out["asset"]
    assert result["material"] == "MeshStandardMaterial" and result["normalMap"] and result["tangent"]
    assert result["normalScale"] == [1, 1]  # with TANGENT the loader keeps green as it is
    angles, covered = _angles(_pixels(result["shaded"]), _pixels(result["expected"]))
    assert covered.sum() > 0.95 * (SIZE - 4) ** 2
    mean = float(angles.mean())
    print(
        f"three.js tangent GLB vs object-space map: mean {mean:.3f} deg, p99 {np.percentile(angles, 99):.3f} deg over {covered.sum()} px"
    )
    assert mean < 1.0
    wrong, _ = _angles(_pixels(out["flipped"]["shaded"]), _pixels(out["flipped"]["expected"]))
    print(f"  with the bitangent signs flipped: mean {wrong.mean():.3f} deg")
    assert wrong.mean() > 5.0
