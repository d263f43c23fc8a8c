"""``toonbake view``'s page in a real browser (tests/browser.py): it loads
from file:// with no request, draws what ``preview --shading fragment``
draws, and answers the mouse and the sliders. Plus the camera matrices."""

import json

import numpy as np
import pytest
from browser import canvas_pixels, open_page
from conftest import cli
from scipy import ndimage

from toonbake import preview as pv, procedural, viewer
from toonbake.imageio import read_image
from toonbake.meshio import load_mesh, write_obj


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    """procedural.relief_box baked at 256, a page of it and preview's image."""
    d = tmp_path_factory.mktemp("view")
    write_obj(d / "box.obj", procedural.relief_box(48))
    cli("bake", d / "box.obj", "--faces", 300, "--size", 256, "--out-dir", d, "-q")
    common = [
        d / "box.low.obj",
        "--normal-map",
        d / "box.normals.exr",
        "--view",
        "30,20",
        "--size",
        "800x600",
        "--light",
        "0.8,0.5,0.3",
        "--background",
        "1,1,1",
        "-q",
    ]
    cli("view", *common, "-o", d / "box.html")
    cli("preview", *common, "--shading", "fragment", "-o", d / "box.png")
    return d


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_camera_matrices_project_as_preview_does(projection):
    mesh = procedural.relief_box(8)
    sphere = pv.framing_sphere(mesh)
    camera = pv.make_camera("30,20", sphere, width=400, height=300, projection=projection)
    got = viewer.project(viewer.camera_matrices(camera), mesh.vertices, 400, 300)
    assert np.abs(got - camera.project(mesh.vertices)).max() < 1e-9


def test_page_is_deterministic_and_self_contained(box, tmp_path):
    cli(
        "view",
        box / "box.low.obj",
        "--normal-map",
        box / "box.normals.exr",
        "--size",
        "800x600",
        "--view",
        "30,20",
        "--light",
        "0.8,0.5,0.3",
        "--background",
        "1,1,1",
        "-o",
        tmp_path / "again.html",
        "-q",
    )
    text = (box / "box.html").read_text()
    assert (tmp_path / "again.html").read_text() == text
    assert (
        "http://" not in text.replace("http://www.w3.org", "") and "https://" not in text and "<script src" not in text
    )


def test_page_loads_offline_and_matches_preview(browser, box):
    requests = []
    page = open_page(browser, (box / "box.html").as_uri())
    # Every request of a fresh load: reload with the listener attached.
    page.on("request", lambda r: requests.append(r.url))
    page.reload()
    page.wait_for_function("document.documentElement.dataset.ready === '1'", timeout=60000)
    assert requests and all(u == (box / "box.html").as_uri() or u.startswith("data:") for u in requests), requests
    share, count = _agreement(canvas_pixels(page, "#view"), box / "box.png", box / "box.low.obj")
    print(f"view vs preview: {share:.4f} of {count} covered pixels within 4/255 (2 px around silhouettes excluded)")
    # toon_smooth is preview's per-sample arithmetic (measured 0.9998; 0.988
    # with toon_texel, the texel under the fragment): what is left is the
    # GPU's rasterisation and interpolated UVs against Embree's hits.
    assert count > 80000 and share >= 0.995


def _agreement(gl, preview_png, low):
    """The share of covered pixels (either image not white) 2 px or more
    from the mesh's silhouette where the page and preview's PNG agree within
    4/255, and how many such pixels there are."""
    gl = gl.astype(int)
    ref = (read_image(preview_png).pixels * 255 + 0.5).astype(int)
    assert gl.shape == ref.shape
    covered = (ref[..., :3] != 255).any(-1) | (gl[..., :3] != 255).any(-1)
    silhouette = _silhouette(pv.MeshScene(load_mesh(low)), ref.shape[1], ref.shape[0])
    keep = covered & ~ndimage.binary_dilation(silhouette, iterations=2)
    close = np.abs(gl[..., :3] - ref[..., :3]).max(-1) <= 4
    return float(close[keep].mean()), int(keep.sum())


def test_toon_controls_match_preview(browser, box, tmp_path):
    """Two lights, specular and rim bands: the page == preview --shading
    fragment within 4/255 on >= 97% of the covered pixels."""
    common = [
        box / "box.low.obj",
        "--normal-map",
        box / "box.normals.exr",
        "--view",
        "30,20",
        "--size",
        "800x600",
        "--background",
        "1,1,1",
        "-q",
        "--light",
        "0.8,0.5,0.3",
        "--light",
        "-0.6,0.3,0.5,0.6",
        "--specular",
        "0.93",
        "--specular-color",
        "1,0.95,0.7",
        "--rim",
        "0.25",
        "--rim-color",
        "0.7,0.8,1",
    ]
    cli("view", *common, "-o", tmp_path / "controls.html")
    cli("preview", *common, "--shading", "fragment", "-o", tmp_path / "controls.png")
    ref = read_image(tmp_path / "controls.png").pixels[..., :3]
    # The bands show: the specular and rim colours are in preview's image.
    for colour in ((1, 0.95, 0.7), (0.7, 0.8, 1)):
        assert (np.abs(ref - np.array(colour)).max(-1) < 1 / 255).sum() > 200, colour
    share, count = _agreement(
        canvas_pixels(open_page(browser, (tmp_path / "controls.html").as_uri()), "#view"),
        tmp_path / "controls.png",
        box / "box.low.obj",
    )
    print(f"view vs preview, two lights + specular + rim: {share:.4f} of {count} covered pixels within 4/255")
    assert count > 80000 and share >= 0.97


def _silhouette(scene, width, height):
    camera = pv.make_camera("30,20", pv.framing_sphere(scene.mesh), width=width, height=height)
    hit = scene.trace(camera).hit[:, :, 0]
    edge = np.zeros_like(hit)
    edge[:-1] |= hit[:-1] != hit[1:]
    edge[1:] |= hit[:-1] != hit[1:]
    edge[:, :-1] |= hit[:, :-1] != hit[:, 1:]
    edge[:, 1:] |= hit[:, :-1] != hit[:, 1:]
    return edge


def test_dragging_orbits_and_the_slider_moves_the_light(browser, box):
    page = open_page(browser, (box / "box.html").as_uri())
    before = canvas_pixels(page, "#view").copy()
    page.mouse.move(400, 300)
    page.mouse.down()
    page.mouse.move(460, 320, steps=4)
    page.mouse.up()
    page.wait_for_timeout(300)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    orbited = canvas_pixels(page, "#view").copy()
    state = page.evaluate("window.__toonbake.state")
    assert state["moved"] and abs(state["az"] - 30) > 10
    assert (np.abs(orbited.astype(int) - before).max(-1) > 8).mean() > 0.02
    coverage_before = (orbited[..., :3] != 255).any(-1)
    light_before = page.evaluate("window.__toonbake.state.light")
    page.evaluate("""() => { const s = document.getElementById('light-az');
        s.value = String((+s.value + 150) % 360); s.dispatchEvent(new Event('input')); }""")
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    lit = canvas_pixels(page, "#view")
    assert page.evaluate("window.__toonbake.state.light") != light_before
    # Same camera, same coverage; the shading changed.
    assert np.array_equal((lit[..., :3] != 255).any(-1), coverage_before)
    assert (np.abs(lit.astype(int) - orbited).max(-1) > 8).mean() > 0.02


def test_toon_controls_and_lights_reach_the_page(browser, box, tmp_path):
    """--rim 1 paints every lit fragment the rim colour (N.V < 1 off the exact
    facing point); two lights give two entries of u_lights."""
    out = tmp_path / "rim.html"
    cli(
        "view",
        box / "box.low.obj",
        "--normal-map",
        box / "box.normals.exr",
        "--size",
        "160x120",
        "--background",
        "1,1,1",
        "--no-outline",
        "--no-edges",
        "--rim",
        "1",
        "--rim-color",
        "1,0,0",
        "--light",
        "0,1,0",
        "--light",
        "1,0,0,0.5",
        "-o",
        out,
        "-q",
    )
    config = json.loads(out.read_text().split('id="config">', 1)[1].split("</script>", 1)[0])
    assert config["uniforms"]["u_light_count"][1] == 2 and config["uniforms"]["u_light_intensity"][1][:2] == [1.0, 0.5]
    px = canvas_pixels(open_page(browser, out.as_uri()), "#view").astype(int)
    covered = (px[..., :3] != 255).any(-1)
    red = (px[..., 0] == 255) & (px[..., 1] == 0) & (px[..., 2] == 0)
    assert covered.sum() > 3000 and red[covered].mean() > 0.95


def test_shift_drag_moves_the_light_and_the_wheel_zooms(browser, box):
    page = open_page(browser, (box / "box.html").as_uri())
    state = page.evaluate("window.__toonbake.state")
    page.keyboard.down("Shift")
    page.mouse.move(400, 300)
    page.mouse.down()
    page.mouse.move(480, 300, steps=4)
    page.mouse.up()
    page.keyboard.up("Shift")
    after = page.evaluate("window.__toonbake.state")
    assert after["light"] != state["light"] and after["az"] == state["az"] and not after["moved"]
    page.mouse.wheel(0, 300)
    assert page.evaluate("window.__toonbake.state.zoom") > 1.2


def test_texel_sampling_and_no_map(browser, box, tmp_path):
    """--sampling texel (toon_texel: the texel under the fragment) still
    draws preview's picture but for the texel steps; without a map the mesh's
    own normals go through the lights and the toon controls as in preview."""
    base = [box / "box.low.obj", "--view", "30,20", "--size", "800x600", "--background", "1,1,1", "-q"]
    textured = base + ["--normal-map", box / "box.normals.exr", "--light", "0.8,0.5,0.3"]
    cli("view", *textured, "--sampling", "texel", "-o", tmp_path / "texel.html")
    share, _ = _agreement(
        canvas_pixels(open_page(browser, (tmp_path / "texel.html").as_uri()), "#view"),
        box / "box.png",
        box / "box.low.obj",
    )
    print(f"view --sampling texel vs preview: {share:.4f}")
    assert 0.97 <= share < 0.999
    plain = base + [
        "--light",
        "0.8,0.5,0.3",
        "--light",
        "-0.6,0.3,0.5,0.6",
        "--specular",
        "0.9",
        "--rim",
        "0.3",
        "--rim-color",
        "0.7,0.8,1",
        "--shadow-color",
        "0.5,0.5,0.9",
    ]
    cli("view", *plain, "-o", tmp_path / "plain.html")
    cli("preview", *plain, "--shading", "fragment", "-o", tmp_path / "plain.png")
    ref = read_image(tmp_path / "plain.png").pixels[..., :3]
    assert (np.abs(ref - np.array((0.7, 0.8, 1))).max(-1) < 1 / 255).sum() > 200
    share, count = _agreement(
        canvas_pixels(open_page(browser, (tmp_path / "plain.html").as_uri()), "#view"),
        tmp_path / "plain.png",
        box / "box.low.obj",
    )
    print(f"view vs preview without a map, two lights + controls: {share:.4f} of {count}")
    assert count > 80000 and share >= 0.97


# Crease lines (issue 12): small renders, no map edges, lights from the camera so every
# visible face is lit (no shade is darker than half), black lines.
CREASE_COMMON = [
    "--no-edges",
    "--size",
    "320x240",
    "--background",
    "1,1,1",
    "--light-space",
    "view",
    "--light",
    "0,0,1",
    "--no-outline",
    "-q",
]


@pytest.fixture(scope="module")
def creases(tmp_path_factory):
    """A cube baked tiny (its low mesh unwrapped, with UVs and a 64^2 map),
    a cube with a smaller one in front of it (no map), an icosphere."""
    import trimesh

    from toonbake.meshio import Mesh

    d = tmp_path_factory.mktemp("creases")
    cube = trimesh.creation.box(extents=(2, 2, 2))
    write_obj(d / "cube.obj", Mesh(vertices=cube.vertices, faces=cube.faces))
    cli("bake", d / "cube.obj", "--low", d / "cube.obj", "--size", 64, "--out-dir", d, "-q")
    small = trimesh.creation.box(extents=(1, 1, 1))
    small.apply_translation((0.4, 0.3, 1.6))
    two = trimesh.util.concatenate([cube, small])
    write_obj(d / "two.obj", Mesh(vertices=two.vertices, faces=two.faces))
    sphere = trimesh.creation.icosphere(3)
    write_obj(d / "sphere.obj", Mesh(vertices=sphere.vertices, faces=sphere.faces))
    return d


def _dark(rgb):
    """Pixels the black lines cover by more than about half: (H, W) bool."""
    return np.asarray(rgb)[..., :3].astype(float).max(-1) < 128


def _preview_dark(tmp_path, args, name):
    cli("preview", *args, "--shading", "fragment", "-o", tmp_path / f"{name}.png")
    return _dark(read_image(tmp_path / f"{name}.png").pixels * 255)


def _view_dark(browser, tmp_path, args, name, script=None):
    cli("view", *args, "-o", tmp_path / f"{name}.html")
    page = _page_of(browser, tmp_path / f"{name}.html")
    if script:
        page.evaluate(script)
        page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return _dark(canvas_pixels(page, "#view")), page


def _page_of(browser, path):
    return open_page(browser, path.as_uri(), width=320, height=240)


def _crease_agreement(page_dark, preview_dark):
    """(share of preview's line pixels dark in the page, share of the page's
    dark pixels within a pixel of preview's)."""
    near = ndimage.binary_dilation(preview_dark, iterations=1)
    return float(page_dark[preview_dark].mean()), float(near[page_dark].mean())


@pytest.mark.parametrize(
    "mesh, extra",
    [
        ("cube", ["--view", "30,20"]),
        ("cube", ["--view", "200,-35", "--projection", "perspective", "--outline-width", "3"]),
        ("two", ["--view", "30,20"]),  # the small cube hides parts of the big one's edges
    ],
)
def test_crease_lines_agree_with_preview(browser, creases, tmp_path, mesh, extra):
    args = (
        [creases / f"{mesh}.obj"]
        + (["--normal-map", creases / "cube.normals.exr"] if mesh == "cube" else [])
        + CREASE_COMMON
        + extra
    )
    if mesh == "cube":
        args[0] = creases / "cube.low.obj"
    # Dark pixels are lines, not shade (but for a few silhouette pixels
    # where the tiny map's charts end).
    plain = _preview_dark(tmp_path, args, "plain")
    assert plain.sum() < 20
    ref = _preview_dark(tmp_path, args + ["--crease-lines"], "lines") & ~plain
    got, _ = _view_dark(browser, tmp_path, args + ["--crease-lines"], "lines")
    drawn, extra_share = _crease_agreement(got, ref)
    # And the anti-aliasing: the colours around the lines (1 px either side).
    around = ndimage.binary_dilation(ref, iterations=1)
    page_rgb = canvas_pixels(_page_of(browser, tmp_path / "lines.html"), "#view")[..., :3].astype(int)
    preview_rgb = (read_image(tmp_path / "lines.png").pixels[..., :3] * 255 + 0.5).astype(int)
    close = float((np.abs(page_rgb - preview_rgb).max(-1)[around] <= 8).mean())
    print(
        f"crease lines {mesh} {' '.join(extra)}: {ref.sum()} preview line pixels, {drawn:.4f} dark in the page; {extra_share:.4f} of the page's within 1 px of preview's; {close:.4f} of {around.sum()} pixels around them within 8/255"
    )
    assert ref.sum() > 800 and drawn >= 0.9 and extra_share >= 0.9 and close >= 0.99


def test_crease_lines_follow_the_camera_and_toggle(browser, creases, tmp_path):
    """Orbiting redraws the lines where preview draws them from the new view
    (the light moved to the new camera, as preview's view-space light); the
    page's checkbox turns them off and on."""
    args = [creases / "two.obj"] + CREASE_COMMON + ["--view", "30,20"]
    ref = _preview_dark(
        tmp_path, [creases / "two.obj"] + CREASE_COMMON + ["--view", "130,-25", "--crease-lines"], "orbit"
    )
    got, page = _view_dark(
        browser,
        tmp_path,
        args + ["--crease-lines"],
        "orbit",
        "() => { const s = window.__toonbake.state; s.az = 130; s.el = -25; s.moved = true; window.__toonbake.setLight(130, -25); }",
    )
    drawn, extra_share = _crease_agreement(got, ref)
    print(
        f"crease lines after orbiting to 130,-25: {drawn:.4f} of {ref.sum()} dark in the page, {extra_share:.4f} within 1 px"
    )
    assert ref.sum() > 800 and drawn >= 0.9 and extra_share >= 0.9
    page.evaluate("() => document.getElementById('creases').click()")
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    assert not page.evaluate("window.__toonbake.state.creases") and not _dark(canvas_pixels(page, "#view")).any()
    # Without --crease-lines the page starts without them and the box shows them.
    off, page = _view_dark(browser, tmp_path, args, "off")
    assert not off.any()
    page.evaluate("() => document.getElementById('creases').click()")
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    on = _dark(canvas_pixels(page, "#view"))
    ref = _preview_dark(tmp_path, args + ["--crease-lines"], "on")
    assert _crease_agreement(on, ref)[0] >= 0.9


def test_a_sphere_has_no_crease_lines(browser, creases, tmp_path):
    """No edge of an icosphere is sharper than 60 degrees: the page with
    --crease-lines is the page without them (its shadow side is dark shade,
    not lines); at a crease angle of 1 degree every facet edge is a line."""
    args = [creases / "sphere.obj"] + CREASE_COMMON + ["--view", "30,20"]
    got, page = _view_dark(browser, tmp_path, args + ["--crease-lines"], "sphere")
    with_lines = canvas_pixels(page, "#view").copy()
    config = json.loads((tmp_path / "sphere.html").read_text().split('id="config">', 1)[1].split("</script>", 1)[0])
    assert config["creases"] == {"count": 0, "on": True, "angle": 60.0, "slack": config["creases"]["slack"]}
    plain, page = _view_dark(browser, tmp_path, args, "plain")
    assert np.array_equal(with_lines, canvas_pixels(page, "#view"))
    few, _ = _view_dark(browser, tmp_path, args + ["--crease-lines", "--crease-angle", "1"], "facets")
    assert (few & ~plain).sum() > 2000
