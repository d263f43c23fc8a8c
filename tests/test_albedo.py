"""``toonbake bake --maps albedo``: the high mesh's colour (texture or vertex
colours) at each hit, and :mod:`toonbake.albedo`."""

import json

import numpy as np
from conftest import assert_same_outputs, files_in

from toonbake import procedural
from toonbake.albedo import sample_bilinear, texture_image
from toonbake.gltf import glb_bytes, png_bytes
from toonbake.imageio import read_image, srgb_to_linear, write_image
from toonbake.meshio import load_mesh, write_obj

SIZE = 32


def texture_pixels(size=SIZE, seed=3):
    """(size, size, 3) 8-bit sRGB values as floats: a smooth gradient plus noise."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / (size - 1)
    rgb = np.stack([x, y, 0.5 + 0.5 * np.sin(6 * x * y)], axis=2) * 0.7 + rng.uniform(0, 0.3, (size, size, 3))
    return np.rint(np.clip(rgb, 0, 1) * 255) / 255


def write_textured_quad(folder, texture_name="wood.png", z=0.01):
    """A quad 0.01 above the low quad, UVs = (x, y), textured by an OBJ+MTL map_Kd."""
    pixels = texture_pixels()
    write_image(folder / texture_name, pixels.astype(np.float32), dtype="uint8", colorspace="srgb")
    (folder / "wood.mtl").write_text(f"newmtl wood\nKd 1 1 1\nmap_Kd {texture_name}\n")
    obj = folder / "high.obj"
    write_obj(obj, procedural.quad(z=z))
    obj.write_text("mtllib wood.mtl\nusemtl wood\n" + obj.read_text())
    return obj, pixels


def bake(run, high, low, out, *extra, size=SIZE):
    return run("bake", high, "--low", low, "--size", size, "--max-distance", 0.05, "--padding", 2,
               "--out-dir", out, "--name", "t", "-q", "--maps", "normals,albedo", *extra)  # fmt: skip


def test_sample_bilinear_hits_texel_centres_and_repeats():
    tex = np.arange(2 * 4 * 1, dtype=np.float32).reshape(2, 4, 1)
    # Texel (row 0, column 1) centre: u = 1.5/4, v = 1 - 0.5/2 (v up, row 0 on top).
    uv = np.array([[1.5 / 4, 0.75], [1.5 / 4 + 1, 0.75 - 2], [2 / 4, 0.75], [0.0, 0.75]])
    got = sample_bilinear(tex, uv)[:, 0]
    np.testing.assert_allclose(got, [1.0, 1.0, 1.5, 1.5], atol=1e-6)  # u = 0: halfway between columns 3 and 0


def test_textured_obj_quad_reproduces_its_texture(run, mesh_dir, tmp_path):
    high, pixels = write_textured_quad(tmp_path)
    mesh = load_mesh(high)
    assert mesh.colour.texture == str(tmp_path / "wood.png") and mesh.colour.source == "wood.png"
    assert texture_image(mesh.colour).shape == (SIZE, SIZE, 4)
    out = tmp_path / "out"
    r = bake(run, high, mesh_dir / "quad.obj", out)
    assert r.code == 0, r.err
    png = read_image(out / "t.albedo.png")
    assert png.bits == 8 and png.pixels.shape == (SIZE, SIZE, 4)
    assert "srgb" in png.attributes["oiio:ColorSpace"].lower()
    close = np.abs(png.pixels[..., :3] - pixels).max(axis=2) <= 1 / 255 + 1e-6
    assert close.mean() > 0.99, close.mean()
    np.testing.assert_array_equal(png.pixels[..., 3], 1.0)  # an opaque texture
    exr = read_image(out / "t.albedo.exr")
    assert exr.bits == 32 and "lin" in exr.attributes["oiio:ColorSpace"].lower()
    # The EXR is linear: the texture's sRGB values decoded.
    lin_close = np.abs(exr.pixels[..., :3] - srgb_to_linear(pixels)).max(axis=2) <= 2e-3
    assert lin_close.mean() > 0.99
    report = json.loads((out / "t.bake.json").read_text())
    assert report["map_info"]["albedo"]["source"] == "wood.png"
    assert report["outputs"]["albedo.png"] == "t.albedo.png"


def test_exr_texture_is_taken_as_linear(run, mesh_dir, tmp_path):
    high, pixels = write_textured_quad(tmp_path)
    linear = srgb_to_linear(pixels)
    write_image(tmp_path / "wood.exr", linear, dtype="float", colorspace="linear")
    (tmp_path / "wood.mtl").write_text("newmtl wood\nmap_Kd wood.exr\n")
    out = tmp_path / "out"
    assert bake(run, high, mesh_dir / "quad.obj", out).code == 0
    png = read_image(out / "t.albedo.png").pixels[..., :3]
    assert (np.abs(png - pixels).max(axis=2) <= 1 / 255 + 1e-6).mean() > 0.99


def test_gltf_base_colour_texture(run, mesh_dir, tmp_path):
    pixels = texture_pixels(seed=8)
    rgba = np.concatenate([pixels, np.full((SIZE, SIZE, 1), 0.6)], axis=2).astype(np.float32)
    glb = tmp_path / "high.glb"
    glb.write_bytes(glb_bytes(procedural.quad(z=0.01), png_bytes(rgba, dtype="uint8"), material="pbr"))
    document = json.loads(glb.read_bytes()[20 : 20 + int.from_bytes(glb.read_bytes()[12:16], "little")])
    assert "baseColorTexture" in document["materials"][0]["pbrMetallicRoughness"]
    out = tmp_path / "out"
    r = bake(run, glb, mesh_dir / "quad.obj", out)
    assert r.code == 0, r.err
    png = read_image(out / "t.albedo.png").pixels
    factor = document["materials"][0]["pbrMetallicRoughness"].get("baseColorFactor", [1, 1, 1, 1])
    expected = np.clip(np.concatenate([srgb_to_linear(pixels), rgba[..., 3:]], axis=2) * np.float32(factor), 0, 1)
    from toonbake.imageio import linear_to_srgb

    expected[..., :3] = linear_to_srgb(expected[..., :3])
    close = np.abs(png - expected).max(axis=2) <= 1 / 255 + 1e-6
    assert close.mean() > 0.99, close.mean()
    assert np.abs(png[..., 3] - 0.6).max() <= 1 / 255  # straight alpha: the texture's own


def containing_triangles(corners, points):
    """Brute force: for each point (N, 3) the triangle of ``corners`` (F, 3, 3)
    it lies on (nearest plane among those whose barycentrics are all >= 0),
    and its barycentrics (N, 3)."""
    a, e1, e2 = corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    n = np.cross(e1, e2)
    d = points[:, None, :] - a[None]  # (N, F, 3)
    # Cramer's rule in the plane, and the distance off it.
    nn = np.einsum("fk,fk->f", n, n)
    v = np.einsum("nfk,fk->nf", np.cross(e1[None], d), n) / nn
    u = np.einsum("nfk,fk->nf", np.cross(d, e2[None]), n) / nn
    off = np.abs(np.einsum("nfk,fk->nf", d, n)) / np.sqrt(nn)
    inside = (u >= -1e-6) & (v >= -1e-6) & (u + v <= 1 + 1e-6)
    tri = np.argmin(np.where(inside, off, np.inf), axis=1)
    i = np.arange(len(points))
    return tri, np.stack([1 - u[i, tri] - v[i, tri], u[i, tri], v[i, tri]], axis=1)


def test_ply_vertex_colours_interpolate_at_the_hits(run, tmp_path):
    import trimesh

    sphere = procedural.icosphere(3)
    c = sphere.vertices
    colours = np.rint(
        np.clip(np.stack([0.5 + 0.5 * c[:, 0], 0.5 + 0.5 * c[:, 1] * c[:, 2], 0.5 - 0.4 * c[:, 2]], 1), 0, 1) * 255
    )
    tm = trimesh.Trimesh(sphere.vertices, sphere.faces, process=False)
    tm.visual.vertex_colors = np.concatenate([colours, np.full((len(c), 1), 255)], axis=1).astype(np.uint8)
    ply = tmp_path / "ball.ply"
    tm.export(ply)
    out = tmp_path / "out"
    r = run("bake", ply, "--faces", 200, "--size", 64, "--out-dir", out, "-q", "--maps", "albedo,position")
    assert r.code == 0, r.err
    albedo = read_image(out / "ball.albedo.exr").pixels
    position = read_image(out / "ball.position.exr").pixels
    covered = position[..., 3] > 0
    points = position[covered][:, :3].astype(np.float64)
    # Independently: each hit's triangle and barycentrics, the sRGB colours decoded.
    tri, bary = containing_triangles(sphere.vertices[sphere.faces], points)
    linear = srgb_to_linear(colours / 255).astype(np.float64)
    expected = np.einsum("nk,nkc->nc", bary, linear[sphere.faces[tri]])
    err = np.abs(albedo[covered][:, :3] - expected).max(axis=1)
    # One sample per texel, so each covered texel is its hit's colour (~1e-7 here).
    assert err.max() < 1e-5, err.max()
    assert expected.std(axis=0).min() > 0.05  # the colours vary: the test can fail
    np.testing.assert_allclose(albedo[covered][:, 3], 1.0)


def test_obj_vertex_colours_are_loaded(tmp_path):
    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 0 1 0 0\nv 1 0 0 0 0.5 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    colour = load_mesh(path).colour
    np.testing.assert_allclose(
        colour.vertex[:, :3], srgb_to_linear(np.array([[1, 0, 0], [0, 128 / 255, 0], [0, 0, 1]])), atol=1e-6
    )


def test_no_colour_source_is_a_one_line_error_naming_the_file(run, mesh_dir, tmp_path):
    out = tmp_path / "out"
    r = bake(run, mesh_dir / "relief.obj", mesh_dir / "quad.obj", out)
    assert r.code == 1
    assert r.err.count("\n") == 1 and r.err.startswith("toonbake: error: ")
    assert f"{mesh_dir / 'relief.obj'}: has no colour for --maps albedo" in r.err
    assert not out.exists() or files_in(out) == []


def test_missing_texture_is_reported_when_albedo_is_asked(run, mesh_dir, tmp_path):
    high, _ = write_textured_quad(tmp_path)
    (tmp_path / "wood.png").unlink()
    assert load_mesh(high).colour.texture  # the mesh still loads: the texture is read when baked
    r = bake(run, high, mesh_dir / "quad.obj", tmp_path / "out")
    assert r.code == 1 and r.err.count("\n") == 1
    assert f"{high}: base-colour texture" in r.err and "wood.png: no such file" in r.err
    assert (
        run(
            "bake",
            high,
            "--low",
            mesh_dir / "quad.obj",
            "--size",
            8,
            "--max-distance",
            0.05,
            "--out-dir",
            tmp_path / "n",
            "-q",
        ).code
        == 0
    )


def test_albedo_reruns_are_byte_identical_and_shade_takes_the_png(run, mesh_dir, tmp_path):
    high, pixels = write_textured_quad(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    assert bake(run, high, mesh_dir / "quad.obj", a).code == 0
    assert bake(run, high, mesh_dir / "quad.obj", b).code == 0
    assert_same_outputs(a, b, files_in(a))
    toon = tmp_path / "toon.png"
    r = run("shade", a / "t.normals.png", "-o", toon, "--albedo", a / "t.albedo.png", "-q")
    assert r.code == 0, r.err
    plain = tmp_path / "plain.png"
    assert run("shade", a / "t.normals.png", "-o", plain, "-q").code == 0
    # The albedo multiplies the ramp colour: darker texels shade darker.
    got, ref = read_image(toon).pixels[..., :3], read_image(plain).pixels[..., :3]
    inside = ref.max(axis=2) > 0.2
    ratio = got[inside] / np.maximum(ref[inside], 1e-3)
    assert np.corrcoef(ratio[:, 0], pixels[inside][:, 0])[0, 1] > 0.9


def test_new_vertices_drop_the_old_vertex_colours(tmp_path):
    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 0 1 0 0\nv 1 0 0 0 0.5 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    mesh = load_mesh(path)
    assert mesh.replace(normals=None).colour is mesh.colour
    assert mesh.replace(vertices=mesh.vertices[[0, 1, 2, 2]]).colour is None


def test_gltf_color_0_is_linear(tmp_path):
    import trimesh

    sphere = procedural.icosphere(1)
    colours = np.tile(np.array([[10, 128, 250, 255]], np.uint8), (len(sphere.vertices), 1))
    tm = trimesh.Trimesh(sphere.vertices, sphere.faces, vertex_colors=colours, process=False)
    tm.export(tmp_path / "ball.glb")
    colour = load_mesh(tmp_path / "ball.glb").colour
    assert colour.texture is None
    np.testing.assert_allclose(colour.vertex, colours / 255, atol=1e-6)  # no sRGB decoding: COLOR_0 is linear


def test_gltf_text_file_with_an_external_texture(run, mesh_dir, tmp_path):
    import base64

    pixels = texture_pixels(seed=11)
    image = png_bytes(pixels.astype(np.float32), dtype="uint8")
    data = glb_bytes(procedural.quad(z=0.01), image, material="pbr")
    from toonbake.gltf import read_glb, view_bytes

    document, binary = read_glb(data)
    view = document["images"][0].pop("bufferView")
    assert view_bytes(document, binary, view) == image
    (tmp_path / "paint me.png").write_bytes(image)
    document["images"][0] = {"uri": "paint%20me.png"}
    document["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(binary).decode()
    gltf = tmp_path / "high.gltf"
    gltf.write_text(json.dumps(document))
    assert load_mesh(gltf).colour.texture == str(tmp_path / "paint me.png")
    out = tmp_path / "out"
    r = bake(run, gltf, mesh_dir / "quad.obj", out)
    assert r.code == 0, r.err
    png = read_image(out / "t.albedo.png").pixels[..., :3]
    assert (np.abs(png - pixels).max(axis=2) <= 1 / 255 + 1e-6).mean() > 0.99
