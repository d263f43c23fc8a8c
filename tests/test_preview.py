"""The preview library: cameras, texture lookups, live shading against the
analytic sphere, the similarity figure, labelled sheets."""

import math

import numpy as np
import pytest
from conftest import shared_mesh

from toonbake import animation, billboard, preview as pv, procedural, ramps
from toonbake.bake import BakeSettings, bake
from toonbake.conventions import decode_normals
from toonbake.errors import BudgetError, MeshError, OptionError
from toonbake.meshio import load_mesh

LIGHT = np.array([0.3, 0.6, 1.0]) / np.linalg.norm([0.3, 0.6, 1.0])


@pytest.fixture(scope="module")
def sphere_bake():
    """The unit icosphere (exact radial normals) baked onto 500 faces."""
    high = procedural.icosphere(4)
    result = bake(high, settings=BakeSettings(size=256, faces=500))
    return high, result.low.mesh, result.normals


def style_for(name, *, filter="nearest", edges=True):
    choice = ramps.choose(name, no_edges=not edges)
    return pv.Style(choice.shade, choice.edge, filter=filter)


def expected_colour(style, ndl):
    t = np.clip(ndl, 0.0, 1.0) if style.ramp.ndl == "clamp" else (1.0 + ndl) / 2.0
    return ramps.sample(style.ramp, t, filter=style.filter)


# --- sizes and cameras -------------------------------------------------------


@pytest.mark.parametrize("text, size", [("640x480", (640, 480)), ("512", (512, 512)), (" 3X2 ", (3, 2))])
def test_parse_size(text, size):
    assert pv.parse_size(text) == size


@pytest.mark.parametrize("text", ["", "0x5", "axb", "10x", "1x2x3", "-5x5", "5.5x4", "40000x2"])
def test_parse_size_refuses(text):
    with pytest.raises(OptionError, match="size"):
        pv.parse_size(text)


def test_orthographic_camera_is_the_billboards():
    """A square orthographic preview sees what the billboard sees, pixel for pixel."""
    mesh = procedural.icosphere(3)
    mesh = mesh.replace(vertices=mesh.vertices * [1.0, 0.7, 0.5] + [0.3, -1.0, 2.0], normals=None)
    sprite = billboard.render(mesh, "30,20", size=40)
    scene = pv.MeshScene(mesh)
    camera = pv.make_camera("30,20", billboard.bounding_sphere(mesh.vertices, mesh.faces), width=40, height=40)
    normals, coverage = scene.normals(scene.trace(camera))
    assert np.sum(coverage != sprite[..., 3]) <= 2  # rounding of the pixel positions at the silhouette
    both = (coverage > 0) & (sprite[..., 3] > 0)
    assert np.abs(normals[both] - decode_normals(sprite[..., :3])[both]).max() < 1e-5


def test_a_wide_image_frames_the_sphere_across_its_height():
    sphere = (np.zeros(3), 1.0)
    camera = pv.make_camera("front", sphere, width=60, height=20, margin=0.0)
    plane = camera.plane(np.array([[0.0, 0.0], [60.0, 20.0], [30.0, 10.0]]))
    np.testing.assert_allclose(plane, [[-3.0, 1.0], [3.0, -1.0], [0.0, 0.0]], atol=1e-12)


@pytest.mark.parametrize("fov", [20.0, 35.0, 90.0])
def test_perspective_frames_the_bounding_sphere(fov):
    """The eye sits at R / sin(fov/2): rays along the frame's shorter edges
    graze the sphere."""
    centre, radius = np.array([1.0, 2.0, 3.0]), 2.0
    camera = pv.make_camera(
        "right", (centre, radius), width=30, height=20, projection="perspective", fov=fov, margin=0.0
    )
    assert camera.distance == pytest.approx(radius / math.sin(math.radians(fov) / 2))
    np.testing.assert_allclose(camera.eye, centre + camera.distance * np.array([1.0, 0.0, 0.0]))
    origins, directions, tfar = camera.rays(np.array([[15.0, 0.0], [15.0, 20.0], [0.0, 10.0]]))
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)
    to_centre = centre - origins
    along = np.einsum("ij,ij->i", to_centre, directions)
    miss = np.linalg.norm(to_centre - along[:, None] * directions, axis=1)
    np.testing.assert_allclose(miss[:2], radius, rtol=1e-12)  # top and bottom edges graze it
    assert miss[2] > radius  # the left edge of a wide frame passes outside
    assert tfar >= camera.distance + radius


def test_camera_errors():
    sphere = (np.zeros(3), 1.0)
    with pytest.raises(OptionError, match="projection"):
        pv.make_camera("front", sphere, width=4, height=4, projection="fisheye")
    with pytest.raises(OptionError, match="fov"):
        pv.make_camera("front", sphere, width=4, height=4, projection="perspective", fov=180)
    with pytest.raises(OptionError, match="view"):
        pv.make_camera("sideways", sphere, width=4, height=4)
    with pytest.raises(OptionError, match="up"):
        pv.make_camera("front", sphere, width=4, height=4, up="x")


def test_view_space_light_turns_with_the_camera():
    camera = pv.make_camera("90,0", (np.zeros(3), 1.0), width=4, height=4)
    np.testing.assert_allclose(camera.to_object([0, 0, 1]), [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(camera.to_object([0, 1, 0]), [0, 1, 0], atol=1e-15)


def test_turntable_views():
    views = pv.turntable_views("30,20", 8)
    assert [v.azimuth for v in views] == [30.0 + 45.0 * k for k in range(8)]
    assert {v.elevation for v in views} == {20.0}
    assert pv.turntable_views("top", 1)[0].name == "top"
    with pytest.raises(OptionError, match="turntable"):
        pv.turntable_views("front", 0)


def test_budget():
    with pytest.raises(BudgetError, match="--max-memory"):
        pv.check_budget(8192, 8192, 16, panels=2, max_memory=1 << 30)
    assert pv.check_budget(64, 64, 1, panels=1, max_memory=1 << 30) > 0


# --- texture lookups ---------------------------------------------------------


def test_bilinear_texel_centres_midpoints_and_clamp():
    tex = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)  # 3 wide, 2 high
    centres = np.array([[(i + 0.5) / 3, 1 - (j + 0.5) / 2] for j in range(2) for i in range(3)])
    np.testing.assert_allclose(pv.sample_bilinear(tex, centres), tex.reshape(-1, 3), atol=1e-5)
    mid = pv.sample_bilinear(tex, np.array([[1 / 3, 0.75]]))  # between texels (0,0) and (1,0)
    np.testing.assert_allclose(mid[0], (tex[0, 0] + tex[0, 1]) / 2, atol=1e-5)
    outside = pv.sample_bilinear(tex, np.array([[-3.0, 5.0], [0.0, 1.0], [1.0, 0.0]]))
    np.testing.assert_allclose(outside, [tex[0, 0], tex[0, 0], tex[1, 2]], atol=1e-5)


def test_bilinear_ignores_uncovered_texels():
    tex = np.zeros((1, 2, 4), np.float32)
    tex[0, 0] = (1.0, 0.5, 0.25, 1.0)
    tex[0, 1] = (0.0, 0.0, 0.0, 0.0)  # an unpadded gutter
    got = pv.sample_bilinear(tex, np.array([[0.5, 0.5]]))
    np.testing.assert_allclose(got[0, :3], tex[0, 0, :3], atol=1e-6)
    tex[0, 0, 3] = 0.0  # nothing covered: plain bilinear
    got = pv.sample_bilinear(tex, np.array([[0.5, 0.5]]))
    np.testing.assert_allclose(got[0, :3], tex[0, 0, :3] / 2, atol=1e-6)


def test_texture_on_a_quad_lands_where_its_uvs_say():
    """A 2x2 checker on the unit quad seen from the front: each image
    quadrant shows its texel (UV origin bottom-left, row 0 at the top)."""
    quad = procedural.quad()
    tex = np.ones((2, 2, 4), np.float32)
    tex[0, 0, :3], tex[0, 1, :3], tex[1, 0, :3], tex[1, 1, :3] = (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0)
    scene = pv.MeshScene(quad)
    camera = pv.make_camera("front", ((0.5, 0.5, 0.0), math.sqrt(0.5)), width=32, height=32, margin=0.0)
    render = pv.render_texture(scene, camera, tex)
    rgba = render.rgba
    # The quad spans pixels 5.4 .. 26.6; look well inside each quadrant.
    np.testing.assert_allclose(rgba[8, 8], (1, 0, 0, 1), atol=1e-6)
    np.testing.assert_allclose(rgba[8, 23], (0, 1, 0, 1), atol=1e-6)
    np.testing.assert_allclose(rgba[23, 8], (0, 0, 1, 1), atol=1e-6)
    np.testing.assert_allclose(rgba[23, 23], (1, 1, 0, 1), atol=1e-6)
    assert np.all(rgba[0, 0] == 0) and render.coverage[0, 0] == 0
    np.testing.assert_allclose(render.normals[16, 16], (0, 0, 1), atol=1e-6)


def test_a_mesh_without_uvs_cannot_be_textured():
    scene = pv.MeshScene(procedural.icosphere(1))
    camera = pv.make_camera("front", (np.zeros(3), 1.0), width=8, height=8)
    with pytest.raises(MeshError, match="texture coordinates"):
        pv.render_texture(scene, camera, np.ones((2, 2, 4), np.float32))
    with pytest.raises(MeshError, match="sphere.obj: has no texture coordinates"):
        pv.require_uvs(procedural.icosphere(1), "sphere.obj")


def test_load_texture_expands_grey_and_converts_exr(tmp_path):
    from toonbake.imageio import srgb_to_linear, write_image

    grey = np.linspace(0, 1, 6, dtype=np.float32).reshape(2, 3, 1)
    write_image(tmp_path / "grey.png", grey, dtype="uint8", colorspace="srgb")
    texture = pv.load_texture(tmp_path / "grey.png")
    assert texture.shape == (2, 3, 4) and np.all(texture[..., 3] == 1)
    np.testing.assert_allclose(texture[..., 0], grey[..., 0], atol=0.5 / 255)
    np.testing.assert_array_equal(texture[..., 0], texture[..., 2])
    display = np.random.default_rng(1).random((4, 4, 4)).astype(np.float32)
    linear = display.copy()
    linear[..., :3] = srgb_to_linear(display[..., :3])
    write_image(tmp_path / "toon.exr", linear, dtype="float")
    np.testing.assert_allclose(pv.load_texture(tmp_path / "toon.exr"), display, atol=1e-5)


# --- the sphere against analytic shading --------------------------------------


def analytic_sphere(camera):
    """Each pixel centre's ray against the exact unit sphere: (normal (H, W, 3), hit, facing)."""
    ys, xs = np.mgrid[0 : camera.height, 0 : camera.width]
    origins, directions, _ = camera.rays(np.stack([xs + 0.5, ys + 0.5], axis=-1))
    b = np.einsum("ij,ij->i", origins, directions)
    disc = b * b - (np.einsum("ij,ij->i", origins, origins) - 1.0)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    normal = (origins + t[:, None] * directions).reshape(camera.height, camera.width, 3)
    facing = -np.einsum("ijk,ijk->ij", directions.reshape(normal.shape), normal)
    return normal, (disc > 0).reshape(facing.shape), facing


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_live_shading_of_the_baked_sphere_matches_analytic_shading(sphere_bake, projection):
    high, low, normal_map = sphere_bake
    style = style_for("cool-warm", filter="linear", edges=False)  # smooth: every error shows
    scene = pv.MeshScene(low)
    camera = pv.make_camera("30,20", pv.framing_sphere(low, high), width=80, height=64, projection=projection)
    render = pv.render_texture(scene, camera, pv.shade_atlas(normal_map, style, LIGHT), normal_map=normal_map)
    full = render.coverage >= 1

    # Against the truth at the low surface's own hit: the radial direction
    # there is what a perfect bake stores (Blender gets within 0.002 deg).
    points = scene.points(render.surface)[:, :, 0]
    radial = points / np.maximum(np.linalg.norm(points, axis=-1, keepdims=True), 1e-30)
    angle = np.degrees(np.arccos(np.clip(np.sum(radial * render.normals, axis=-1), -1, 1)))[full]
    assert angle.mean() < 0.02 and angle.max() < 0.6  # measured 0.006 mean, 0.35 max (chart seams)
    colour = np.abs(render.rgba[..., :3] - expected_colour(style, radial @ LIGHT)).max(axis=-1)[full]
    assert colour.mean() < 2e-4 and colour.max() < 4e-3  # measured 3e-5, 1.3e-3

    # Against the exact sphere hit by the same ray, away from the rim (where
    # the 500-face low surface's silhouette differs from the sphere's).
    normal, hit, facing = analytic_sphere(camera)
    inner = hit & (facing > 0.5) & full
    assert inner.sum() > 2000
    angle = np.degrees(np.arccos(np.clip(np.sum(normal * render.normals, axis=-1), -1, 1)))[inner]
    assert angle.mean() < 0.3 and angle.max() < 1.5  # measured 0.19 mean, 1.13 max
    colour = np.abs(render.rgba[..., :3] - expected_colour(style, normal @ LIGHT)).max(axis=-1)[inner]
    assert colour.mean() < 2e-3 and colour.max() < 1e-2  # measured 8e-4, 6e-3
    assert np.all(render.rgba[..., 3][full] == 1) and np.all(render.rgba[~hit & (render.coverage == 0)] == 0)


def test_two_tone_with_edges_on_the_sphere_is_the_analytic_two_tone(sphere_bake):
    """The shade defaults (two-tone, nearest, built-in edges): a smooth
    sphere draws no outline, and the bands are where N.L puts them."""
    high, low, normal_map = sphere_bake
    style = style_for("two-tone")
    scene = pv.MeshScene(low)
    camera = pv.make_camera("30,20", pv.framing_sphere(low, high), width=80, height=64)
    render = pv.render_texture(scene, camera, pv.shade_atlas(normal_map, style, LIGHT))
    normal, hit, facing = analytic_sphere(camera)
    inner = hit & (facing > 0.5) & (render.coverage >= 1)
    wrong = np.abs(render.rgba[..., :3] - expected_colour(style, normal @ LIGHT)).max(axis=-1)[inner] > 1e-5
    assert wrong.mean() < 0.01  # pixels on the terminator may fall either side


def test_live_shading_is_the_shade_modules_output(sphere_bake):
    """shade_atlas is shade.shade with the same options, texel for texel."""
    from toonbake import shade

    _, _, normal_map = sphere_bake
    style = pv.Style(
        ramps.builtin("three-tone"), ramps.step_edge(0.02), filter="linear", edge_width=1.5, edge_color=(0.2, 0.1, 0.0)
    )
    got = pv.shade_atlas(normal_map, style, LIGHT)
    expected = shade.shade(
        normal_map,
        LIGHT,
        ramp=style.ramp,
        edge_ramp=style.edge_ramp,
        filter="linear",
        edge_width=1.5,
        edge_color=(0.2, 0.1, 0.0),
    )
    np.testing.assert_array_equal(got, expected)


# --- the similarity figure ---------------------------------------------------


def compare_figures(high, low, normal_map, view="30,20", size=96):
    style = style_for("two-tone")
    low_scene, high_scene = pv.MeshScene(low), pv.MeshScene(high)
    camera = pv.make_camera(view, pv.framing_sphere(low, high), width=size, height=size)
    high_render = pv.render_normals(high_scene, camera, style, LIGHT)
    with_map = pv.render_texture(low_scene, camera, pv.shade_atlas(normal_map, style, LIGHT), normal_map=normal_map)
    without = pv.render_normals(low_scene, camera, style, LIGHT)
    return pv.compare(with_map, high_render).summary(), pv.compare(without, high_render).summary()


def test_compare_on_the_sphere_is_near_zero(sphere_bake):
    high, low, normal_map = sphere_bake
    with_map, without = compare_figures(high, low, normal_map)
    assert with_map["pixels"] > 4000
    assert with_map["mean_deg"] < 0.5 and with_map["median_deg"] < 0.25  # measured 0.29, 0.16
    assert without["mean_deg"] > 1.2  # the low mesh's own normals: measured 1.5


@pytest.fixture(scope="module")
def bunny_bake():
    high = load_mesh(shared_mesh("stanford-bunny.obj"))
    result = bake(high, settings=BakeSettings(size=512, faces=3000, allow_misses=True))
    return high, result.low.mesh, result.normals


def test_compare_on_the_bunny_small_with_its_bake_large_without(bunny_bake):
    high, low, normal_map = bunny_bake
    with_map, without = compare_figures(high, low, normal_map, view="front", size=128)
    assert with_map["pixels"] > 4000
    assert with_map["mean_deg"] < 2.5  # measured 1.6 (parallax between the surfaces, grazing pixels)
    assert without["mean_deg"] > 7.0  # measured 10.4
    assert without["mean_deg"] > 4 * with_map["mean_deg"]


def test_compare_counts_only_pixels_both_cover():
    ones = np.zeros((2, 3, 3), np.float32)
    ones[..., 2] = 1
    tilted = ones.copy()
    tilted[..., :] = (0, math.sin(math.radians(10)), math.cos(math.radians(10)))
    a = pv.Render(np.zeros((2, 3, 4)), ones, np.array([[1, 1, 0], [1, 1, 1]], np.float32), None)
    b = pv.Render(np.zeros((2, 3, 4)), tilted, np.array([[1, 0.5, 1], [1, 1, 1]], np.float32), None)
    comparison = pv.compare(a, b)
    assert comparison.pixels == 4
    assert np.isnan(comparison.angles[0, 1]) and np.isnan(comparison.angles[0, 2])
    summary = comparison.summary()
    assert summary["mean_deg"] == pytest.approx(10.0, abs=1e-4) and summary["max_deg"] == pytest.approx(10.0, abs=1e-4)
    assert pv.merge_summaries([comparison, comparison])["pixels"] == 8


def test_difference_image_composite_side_by_side():
    angles = np.array([[0.0, 5.0, 20.0, np.nan]], np.float32)
    heat = pv.difference_image(angles, 10.0)
    np.testing.assert_allclose(heat[0, :, 1], [1.0, 0.5, 0.0, 0.0])
    np.testing.assert_array_equal(heat[0, :, 3], [1, 1, 1, 0])
    rgba = np.array([[[1.0, 0.0, 0.0, 0.25]]], np.float32)
    np.testing.assert_allclose(pv.composite(rgba, (0.0, 0.0, 1.0)), [[[0.25, 0.0, 0.75, 1.0]]])
    assert pv.composite(rgba, None) is rgba
    assert pv.side_by_side([np.zeros((3, 2, 4)), np.ones((3, 5, 4))]).shape == (3, 7, 4)


# --- labelled sheets ---------------------------------------------------------


def test_labelled_sheet_dimensions_and_labels():
    frames = [np.full((20, 40, 4), k / 5, np.float32) for k in range(5)]
    sheet = animation.labelled_sheet(frames, [f"panel {k}" for k in range(5)])
    h = 20 + animation.LABEL_HEIGHT
    assert sheet.shape == (2 * h, 3 * 40, 4)
    strip = sheet[: animation.LABEL_HEIGHT, :40]
    assert np.all(strip[..., 3] == 1) and (strip[..., 0] < 0.5).sum() > 20  # black text on white
    np.testing.assert_array_equal(sheet[h - 20 : h, 40:80], frames[1])
    assert np.all(sheet[h:, 80:] == 0)  # the empty cell
    np.testing.assert_array_equal(sheet, animation.labelled_sheet(frames, [f"panel {k}" for k in range(5)]))
    dark = animation.label_strip("x", 30, color=(0.0, 0.0, 0.1))
    assert dark[..., 0].max() > 0.9  # white text on a dark strip
    long = animation.label_strip("a very long label that cannot fit", 30)
    assert long.shape == (animation.LABEL_HEIGHT, 30, 4)


# --- fragment shading --------------------------------------------------------


def sphere_normal_map(size, extent=0.7):
    """A quad's normal map of a sphere cap: at u, v the normal
    (x, y, sqrt(1 - x^2 - y^2)) with x, y = (2u - 1, 2v - 1) * extent,
    encoded, (size, size, 4) with alpha 1; and that function."""

    def normal(u, v):
        x, y = (2 * u - 1) * extent, (2 * v - 1) * extent
        return np.stack([x, y, np.sqrt(1 - x * x - y * y)], axis=-1)

    c = (np.arange(size) + 0.5) / size
    u, v = np.meshgrid(c, 1 - c)  # row 0 at the top: v = 1 - (j + 0.5) / size
    pixels = np.ones((size, size, 4), np.float32)
    pixels[..., :3] = (normal(u, v) + 1) / 2
    return pixels, normal


def quad_camera(pixels_per_unit, margin=0.0):
    """The unit quad seen from the front, orthographic, ``pixels_per_unit``
    pixels across it (the quad's bounding sphere spans the image)."""
    size = int(round(pixels_per_unit * math.sqrt(2)))
    return pv.make_camera("front", ((0.5, 0.5, 0.0), math.sqrt(0.5)), width=size, height=size, margin=margin)


def terminator_errors(render, camera, light, normal, shadow, lit, rows):
    """Per image row: the measured terminator (the lit fraction of the
    row's pixels summed over a window, lit to the right) minus the analytic
    N.L = 0 crossing, in pixels."""
    half = 0.5 * camera.width
    scale = half / camera.frame.half_extent  # pixels per mesh unit
    errors = []
    for j in rows:
        v = 0.5 + (half - (j + 0.5)) / scale  # the quad's y at the row centre = its v
        us = np.linspace(0, 1, 20001)
        ndl = normal(us, np.full_like(us, v)) @ light
        u0 = us[np.argmax(ndl > 0)]
        x0 = half + (u0 - 0.5) * scale
        lo, hi = int(x0) - 8, int(x0) + 9
        channel = np.argmax(np.abs(lit - shadow))
        f = (render.rgba[j, lo:hi, channel] - shadow[channel]) / (lit[channel] - shadow[channel])
        errors.append((hi - f.sum()) - x0)
    return np.array(errors)


def test_fragment_terminator_is_smooth_at_four_pixels_per_texel():
    """A 32^2 sphere-cap map on a quad, 4 screen pixels per texel: the
    two-tone terminator follows the analytic N.L = 0 line within 0.5 px on
    every row (no texel steps); the atlas path shows its texels."""
    pixels, normal = sphere_normal_map(32)
    light = np.array([1.0, 0.5, -0.4]) / np.linalg.norm([1.0, 0.5, -0.4])
    style = style_for("two-tone", edges=False)
    scene = pv.MeshScene(procedural.quad())
    camera = quad_camera(4 * 32)
    surface = scene.trace(camera, samples=16)
    fragment = pv.render_fragment(scene, camera, style, light, normal_map=pixels, surface=surface)
    atlas = pv.render_texture(scene, camera, pv.shade_atlas(pixels, style, light), surface=surface)
    shadow, lit = style.ramp.values[0], style.ramp.values[-1]
    rows = range(camera.height // 2 - 50, camera.height // 2 + 50)
    errors = terminator_errors(fragment, camera, light, normal, shadow, lit, rows)
    assert np.abs(errors).max() < 0.5  # measured 0.13 (mean 0.07)
    steps = terminator_errors(atlas, camera, light, normal, shadow, lit, rows)
    assert np.abs(steps).max() > 3 * np.abs(errors).max()  # measured 1.85 (mean 0.67): the texel staircase


def test_fragment_equals_shade_at_texel_centres_and_near_it_between():
    """On a flat quad: at texel centres the fragment program is `shade`
    exactly (edges included); between them it is shade's atlas looked up
    bilinearly, up to interpolation where the map is smooth."""
    from conftest import relief_gradient

    from toonbake import shade

    size = 48
    c = (np.arange(size) + 0.5) / size
    u, v = np.meshgrid(c, 1 - c)
    hx, hy = relief_gradient(u, v)
    n = np.stack([-hx, -hy, np.ones_like(hx)], axis=-1)
    n[:, size // 2 :] = (0.5, 0.0, 0.8)  # a crease down the middle: a line
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    pixels = np.ones((size, size, 4), np.float32)
    pixels[..., :3] = (n + 1) / 2
    style = pv.Style(ramps.builtin("three-tone"), ramps.step_edge(0.03), filter="nearest", edge_color=(0.2, 0.0, 0.4))
    expected = shade.shade(
        pixels, LIGHT, ramp=style.ramp, edge_ramp=style.edge_ramp, filter="nearest", edge_color=(0.2, 0.0, 0.4)
    )
    colour, normals = pv.fragment_shade(pixels, np.stack([u, v], axis=-1).reshape(-1, 2), style, LIGHT)
    np.testing.assert_allclose(colour, expected[..., :3].reshape(-1, 3), atol=1e-5)
    assert np.isclose(expected[..., 0], 0.2).sum() > size // 2  # the crease draws a line
    np.testing.assert_allclose(normals, n.reshape(-1, 3), atol=1e-6)

    smooth = pv.Style(ramps.builtin("cool-warm"), ramps.step_edge(0.03), filter="linear")
    scene = pv.MeshScene(procedural.quad())
    camera = quad_camera(100)
    render = pv.render_fragment(scene, camera, smooth, LIGHT, normal_map=pixels)
    uv = scene.uvs(render.surface)[:, :, 0]
    looked_up = pv.sample_bilinear(
        shade.shade(pixels, LIGHT, ramp=smooth.ramp, edge_ramp=smooth.edge_ramp, filter="linear"), uv
    )
    inside = (render.coverage >= 1) & (uv[..., 0] < 0.45)  # the relief half, away from the crease
    difference = np.abs(render.rgba[..., :3] - looked_up[..., :3]).max(axis=-1)[inside]
    assert inside.sum() > 3000 and difference.mean() < 2e-3 and difference.max() < 1e-2  # measured 4e-4, 2e-3


def test_fragment_mesh_normals_are_shaded_per_sample():
    """No map: the interpolated normal per sample, the ramp at its N.L."""
    mesh = procedural.icosphere(4)
    style = style_for("cool-warm", filter="linear", edges=False)
    scene = pv.MeshScene(mesh)
    camera = pv.make_camera("30,20", pv.framing_sphere(mesh), width=64, height=64)
    render = pv.render_fragment(scene, camera, style, LIGHT)
    normal, hit, facing = analytic_sphere(camera)
    inner = hit & (facing > 0.3) & (render.coverage >= 1)
    colour = np.abs(render.rgba[..., :3] - expected_colour(style, normal @ LIGHT)).max(axis=-1)[inner]
    assert colour.max() < 5e-3


# --- outlines and crease lines -----------------------------------------------


def ring_pixels(camera, radius=1.0):
    """Pixels whose centres lie within half a pixel of the projected circle
    of the unit sphere at the origin (orthographic)."""
    ys, xs = np.mgrid[0 : camera.height, 0 : camera.width]
    scale = 0.5 * min(camera.width, camera.height) / camera.frame.half_extent
    r = np.hypot(xs + 0.5 - camera.width / 2, ys + 0.5 - camera.height / 2) / scale
    return np.abs(r - radius) * scale < 0.5


@pytest.mark.parametrize("samples", [1, 4])
def test_the_silhouette_ring_is_dark(samples):
    mesh = procedural.icosphere(4)
    scene = pv.MeshScene(mesh)
    camera = pv.make_camera("30,20", pv.framing_sphere(mesh), width=96, height=96)
    render = pv.render_fragment(
        scene, camera, style_for("two-tone", edges=False), LIGHT, samples=samples, lines=pv.Lines(width=2.0)
    )
    ring = ring_pixels(camera)
    over_white = pv.composite(render.rgba, (1.0, 1.0, 1.0))[..., :3].max(axis=-1)
    assert ring.sum() > 0.9 * 2 * math.pi * 46 and (over_white[ring] < 0.3).mean() >= 0.98
    assert render.rgba[..., 3][ring].min() > 0.9  # outside the silhouette too: alpha is the line's
    plain = pv.render_fragment(scene, camera, style_for("two-tone", edges=False), LIGHT, samples=samples)
    assert (pv.composite(plain.rgba, (1.0, 1.0, 1.0))[..., :3].max(axis=-1)[ring] < 0.3).mean() < 0.02


@pytest.mark.parametrize("samples, width", [(1, 1.5), (16, 1.5), (16, 3.0)])
def test_outline_ink_across_an_edge_is_the_width(samples, width):
    """Each column across the quad's straight top edge holds ``width``
    pixels of ink, anti-aliased with supersampling."""
    scene = pv.MeshScene(procedural.quad())
    camera = pv.make_camera("front", ((0.5, 0.5, 0.0), 0.83), width=64, height=64)
    ink = pv.line_coverage(scene, camera, scene.trace(camera, samples=samples), pv.Lines(width=width)).mean(axis=2)
    columns = ink[:20, 24:40].sum(axis=0)  # the top edge only, away from the corners
    np.testing.assert_allclose(columns, width, atol=0.15 if samples > 1 else 0.3)
    assert ink[28:36, 28:36].max() == 0  # the flat inside draws nothing
    if samples > 1:
        assert ((ink > 0.05) & (ink < 0.95)).any()  # anti-aliased


def cube(centre=(0.0, 0.0, 0.0), half=1.0):
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))], np.int64)
    return Mesh_(corners * half + centre, faces)


def Mesh_(vertices, faces):
    from toonbake.meshio import Mesh

    return Mesh(vertices=vertices, faces=faces)


def edge_ink(ink, camera, a, b, *, away_from=()):
    """Ink at the pixels under points 10% to 90% along the segment a-b
    (those more than 3 pixels from the segments ``away_from``, where given)."""
    points = np.asarray(a, float) + np.linspace(0.1, 0.9, 25)[:, None] * (np.asarray(b, float) - a)
    xy = camera.project(points)
    keep = np.ones(len(xy), bool)
    for p, q in away_from:
        p, q = camera.project(np.array([p, q], float))
        t = np.clip((xy - p) @ (q - p) / ((q - p) @ (q - p)), 0, 1)
        keep &= np.linalg.norm(xy - p - t[:, None] * (q - p), axis=1) > 3
    xy = np.floor(xy[keep]).astype(int)
    return ink[xy[:, 1], xy[:, 0]]


CUBE_VISIBLE = [((1, 1, 1), (-1, 1, 1)), ((1, 1, 1), (1, -1, 1)), ((1, 1, 1), (1, 1, -1))]  # between the visible faces
CUBE_HIDDEN = [((-1, -1, -1), (1, -1, -1)), ((-1, -1, -1), (-1, 1, -1)), ((-1, -1, -1), (-1, -1, 1))]


@pytest.mark.parametrize("kind", ["creases", "outline"])
def test_a_cubes_visible_edges_are_drawn_and_its_hidden_ones_not(kind):
    """From 30,20 the faces +x, +y, +z show. --crease-lines draws the
    edges between them (and the silhouette's); the outline's normal test
    finds the same interior edges; the back corner's edges stay clean."""
    mesh = cube()
    scene = pv.MeshScene(mesh)
    camera = pv.make_camera("30,20", pv.framing_sphere(mesh), width=96, height=96)
    lines = pv.Lines(outline=False, creases=True) if kind == "creases" else pv.Lines()
    ink = pv.line_coverage(scene, camera, scene.trace(camera, samples=4), lines).mean(axis=2)
    for a, b in CUBE_VISIBLE:
        assert edge_ink(ink, camera, a, b).min() > 0.5, (a, b)
    for a, b in CUBE_HIDDEN:  # where no visible edge crosses them
        hidden = edge_ink(ink, camera, a, b, away_from=CUBE_VISIBLE)
        assert len(hidden) > 10 and hidden.max() == 0, (a, b)
    if kind == "creases":  # the six silhouette edges too
        for a, b in [((-1, 1, 1), (-1, -1, 1)), ((1, -1, 1), (1, -1, -1)), ((1, 1, -1), (-1, 1, -1))]:
            assert edge_ink(ink, camera, a, b).min() > 0.3, (a, b)


def test_a_sphere_has_no_crease_lines():
    mesh = procedural.icosphere(3)
    scene = pv.MeshScene(mesh)
    camera = pv.make_camera("30,20", pv.framing_sphere(mesh), width=64, height=64)
    assert pv.line_coverage(scene, camera, scene.trace(camera), pv.Lines(outline=False, creases=True)).max() == 0
    inside = pv.line_coverage(scene, camera, scene.trace(camera), pv.Lines())
    assert inside[20:44, 20:44].max() == 0  # nor outlines inside a smooth silhouette


def test_depth_outline_of_a_box_in_front_of_a_wall():
    """A box in front of a wall seen from the front: the box's outline
    over the wall is a depth discontinuity only (the front face and the
    wall share their normal); a slanted wall draws nothing inside."""
    from toonbake.meshio import Mesh

    wall = cube((0.0, 0.0, -2.0), 1.0)
    box = cube((0.0, 0.0, 0.0), 0.3)
    wall_slant = (
        wall.vertices @ np.array([[1, 0, 0], [0, math.cos(1.2), -math.sin(1.2)], [0, math.sin(1.2), math.cos(1.2)]]).T
    )
    for walls in (wall.vertices, wall_slant):
        mesh = Mesh(np.concatenate([walls, box.vertices]), np.concatenate([wall.faces, box.faces + 8]))
        scene = pv.MeshScene(mesh)
        camera = pv.make_camera("front", ((0, 0, 0), 1.1), width=88, height=88, margin=0.0)
        ink = pv.line_coverage(scene, camera, scene.trace(camera), pv.Lines(width=2.0))[..., 0]
        corner = camera.project(np.array([[-0.3, -0.3, 0.3], [0.3, 0.3, 0.3]]))
        (x0, y1), (x1, y0) = corner
        mid = int((x0 + x1) / 2)
        assert ink[int(y0) - 1 : int(y0) + 1, mid].max() == 1 and ink[int(y1) - 1 : int(y1) + 1, mid].max() == 1
        assert ink[int(y0) + 3 : int(y1) - 3, int(x0) + 3 : int(x1) - 3].max() == 0  # the box's front face
        beside = ink[int(y0) : int(y1), int(x1) + 3 : int(x1) + 12]
        assert beside.max() == 0  # the wall beside the box


def test_lines_refuse_bad_values():
    with pytest.raises(OptionError, match="outline_width"):
        pv.Lines(width=-1)
    with pytest.raises(OptionError, match="outline_width"):
        pv.Lines(width=float("nan"))
    with pytest.raises(OptionError, match="shading"):
        pv.check_shading("foo")


# --- toon controls per fragment (view vector from the camera) -----------------

MAGENTA = (1.0, 0.0, 1.0)


def _view_of(camera, points):
    if camera.projection == "perspective":
        v = camera.eye - points
        return v / np.linalg.norm(v, axis=-1, keepdims=True)
    return np.broadcast_to(camera.frame.direction, points.shape)


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_fragment_specular_centre_is_the_n_equals_h_point(sphere_bake, projection):
    high, low, normal_map = sphere_bake
    light = np.array([0.7, 0.5, 0.6]) / np.linalg.norm([0.7, 0.5, 0.6])
    style = pv.Style(ramps.builtin("two-tone"), None, specular=0.99, specular_color=MAGENTA)
    scene = pv.MeshScene(low)
    camera = pv.make_camera("30,20", pv.framing_sphere(low, high), width=96, height=96, projection=projection)
    render = pv.render_fragment(scene, camera, style, light, normal_map=normal_map)
    band = np.all(render.rgba[..., :3] == np.float32(MAGENTA), axis=2) & (render.coverage >= 1)
    assert band.sum() > 10
    ys, xs = np.nonzero(band)
    centre = np.array([xs.mean() + 0.5, ys.mean() + 0.5])
    # The unit sphere's point p whose normal p equals H = normalize(L + V(p)).
    p = light.copy()
    for _ in range(50):
        h = light + _view_of(camera, p[None])[0]
        p = h / np.linalg.norm(h)
    expected = camera.project(p[None])[0]
    assert np.linalg.norm(centre - expected) < 1.0, (centre, expected)
    # A band on N.L instead would sit at the light's own point, far away.
    assert np.linalg.norm(centre - camera.project(light[None])[0]) > 5.0


def test_fragment_rim_follows_the_view_vector_per_fragment(sphere_bake):
    """Perspective: the rim band is N.V(p) < W with V = normalize(eye - p),
    not with the camera's axis."""
    high, low, normal_map = sphere_bake
    style = pv.Style(ramps.builtin("two-tone"), None, rim=0.5, rim_color=MAGENTA)
    scene = pv.MeshScene(low)
    camera = pv.make_camera(
        "30,20", pv.framing_sphere(low, high), width=96, height=96, projection="perspective", fov=60
    )
    render = pv.render_fragment(scene, camera, style, LIGHT, normal_map=normal_map)
    rim = np.all(render.rgba[..., :3] == np.float32(MAGENTA), axis=2)
    normal, hit, _ = analytic_sphere(camera)
    nv = np.sum(normal * _view_of(camera, normal), axis=-1)
    axis = normal @ camera.frame.direction
    clear = hit & (render.coverage >= 1) & (np.abs(nv - 0.5) > 0.03)
    assert clear.sum() > 3000
    assert np.mean(rim[clear] == (nv < 0.5)[clear]) > 0.995
    differ = clear & ((axis < 0.5) != (nv < 0.5))
    assert differ.sum() > 100  # the camera's axis alone would give another band


def test_fragment_lights_albedo_and_occlusion_at_the_uvs(sphere_bake):
    """Two lights, a constant albedo and occlusion texture: the colour is the
    ramp at clamp(sum I t) a, times the albedo (mesh normals, no edges)."""
    high, low, normal_map = sphere_bake
    ramp = ramps.Ramp(np.repeat(((np.arange(256) + 0.5) / 256)[:, None], 3, axis=1), name="gradient")
    albedo = np.broadcast_to(np.float32([0.5, 1.0, 0.25]), (8, 8, 3))
    occlusion = np.full((8, 8), 0.5, np.float32)
    lights = [(0.8, 0.2, 0.5, 0.7), (-0.6, 0.3, 0.7, 0.6)]
    style = pv.Style(ramp, None, filter="linear", albedo=albedo, occlusion=occlusion)
    scene = pv.MeshScene(low)
    camera = pv.make_camera("30,20", pv.framing_sphere(low, high), width=64, height=64)
    render = pv.render_fragment(scene, camera, style, lights, normal_map=normal_map)
    full = render.coverage >= 1
    n = render.normals[full]
    t = np.zeros(len(n))
    for *d, i in lights:
        t += i * np.clip(n @ (np.array(d) / np.linalg.norm(d)), 0, 1)
    expected = ramps.sample(ramp, (np.clip(t, 0, 1) * 0.5).astype(np.float32), filter="linear") * albedo[0, 0]
    assert np.abs(render.rgba[..., :3][full] - expected).max() < 1e-3
