"""``toonbake export`` end to end: a sample's bake and toon atlas as GLB,
read back by trimesh and by our own chunk parser; bad input."""

import numpy as np
import pytest
from conftest import cli, files_in

from toonbake import gltf, procedural
from toonbake.imageio import write_image
from toonbake.meshio import load_mesh, write_obj


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """The sample rock (small scale) baked and shaded."""
    d = tmp_path_factory.mktemp("export-inputs")
    write_obj(d / "rock.obj", procedural.noisy_rock(24))
    cli("bake", d / "rock.obj", "--faces", 600, "--size", 128, "--out-dir", d, "-q")
    cli("shade", d / "rock.normals.png", "-o", d / "rock.three-tone.png", "--ramp", "three-tone", "-q")
    return d


def test_export_writes_a_glb_that_reads_back_with_the_right_texture(run, baked, tmp_path):
    import trimesh

    out = tmp_path / "rock.glb"
    r = run("export", baked / "rock.low.obj", "--texture", baked / "rock.three-tone.png", "-o", out)
    assert r.code == 0, r.err
    assert r.out == "" and r.err.startswith("toonbake: wrote") and r.err.count("\n") == 1
    assert files_in(tmp_path) == ["rock.glb"]
    low = load_mesh(baked / "rock.low.obj")

    doc, binary = gltf.read_glb(out.read_bytes())
    prim = doc["meshes"][0]["primitives"][0]
    np.testing.assert_array_equal(
        gltf.accessor_array(doc, binary, prim["attributes"]["POSITION"]), low.vertices.astype(np.float32)
    )
    uv = gltf.accessor_array(doc, binary, prim["attributes"]["TEXCOORD_0"])
    np.testing.assert_array_equal(uv, np.stack([low.uvs[:, 0], 1.0 - low.uvs[:, 1]], axis=1).astype(np.float32))
    np.testing.assert_allclose(gltf.accessor_array(doc, binary, prim["attributes"]["NORMAL"]), low.normals, atol=1e-7)
    material = doc["materials"][prim["material"]]
    assert material["extensions"] == {"KHR_materials_unlit": {}} and "KHR_materials_unlit" in doc["extensionsUsed"]
    assert material["alphaMode"] == "OPAQUE" and "extras" not in material
    image = doc["images"][doc["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"]]["source"]]
    assert gltf.view_bytes(doc, binary, image["bufferView"]) == (baked / "rock.three-tone.png").read_bytes()
    assert doc["nodes"][0]["name"] == "rock" and doc["asset"]["generator"].startswith("toonbake ")

    scene = trimesh.load(out, process=False)
    (geometry,) = scene.geometry.values()
    np.testing.assert_allclose(geometry.vertices, low.vertices, atol=1e-6)
    np.testing.assert_allclose(geometry.visual.uv, low.uvs, atol=1e-7)
    texture = np.asarray(geometry.visual.material.baseColorTexture.convert("RGBA"), dtype=np.float32) / 255
    from toonbake.imageio import read_image

    np.testing.assert_array_equal(
        np.rint(texture * 255), np.rint(read_image(baked / "rock.three-tone.png").pixels * 255)
    )


def test_normal_map_is_embedded_as_an_object_space_extra(run, baked, tmp_path):
    out = tmp_path / "rock.glb"
    r = run(
        "export",
        baked / "rock.low.obj",
        "--texture",
        baked / "rock.three-tone.png",
        "--normal-map",
        baked / "rock.normals.png",
        "-o",
        out,
        "--name",
        "boulder",
        "-q",
    )
    assert r.code == 0 and r.err == ""
    doc, binary = gltf.read_glb(out.read_bytes())
    material = doc["materials"][0]
    assert "normalTexture" not in material
    index = material["extras"]["toonbake"]["objectSpaceNormalTexture"]["index"]
    image = doc["images"][doc["textures"][index]["source"]]
    assert gltf.view_bytes(doc, binary, image["bufferView"]) == (baked / "rock.normals.png").read_bytes()
    assert doc["nodes"][0]["name"] == "boulder"


def test_two_exports_are_byte_identical_and_depfile(run, baked, tmp_path):
    args = [
        baked / "rock.low.obj",
        "--texture",
        baked / "rock.three-tone.png",
        "--normal-map",
        baked / "rock.normals.png",
        "--alpha-mode",
        "mask",
        "--up",
        "z",
        "-q",
    ]
    assert run("export", *args, "-o", tmp_path / "a.glb", "--depfile", tmp_path / "a.d").code == 0
    assert run("export", *args, "-o", tmp_path / "b.glb").code == 0
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()
    depfile = (tmp_path / "a.d").read_text()
    assert depfile.startswith(f"{tmp_path / 'a.glb'}:")
    for name in ("rock.low.obj", "rock.three-tone.png", "rock.normals.png"):
        assert str(baked / name) in depfile
    r = run("export", *args, "-o", tmp_path / "c.glb", "--depfile", tmp_path / "c.d", "--print-outputs")
    assert r.code == 0 and r.out.splitlines() == [str(tmp_path / "c.glb"), str(tmp_path / "c.d")]
    assert not (tmp_path / "c.glb").exists()


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["-o", "OUT/rock.gltf"], 2, "must end in .glb"),
        (["--texture", "OUT/../notes.txt"], 1, "--texture"),
        (["--texture", "OUT/../missing.png"], 1, "missing.png: no such file"),
        (["--texture", "OUT/../toon.exr"], 1, "not a PNG or JPEG"),
        (["--texture", "OUT/../cut.png"], 1, "cut.png: cannot read image"),
        (["--normal-map", "OUT/../grey.png"], 1, "--normal-map"),
        (["--alpha-mode", "add"], 2, "--alpha-mode"),
        (["-o", "TEX"], 2, "-o"),
    ],
)
def test_bad_input_one_line_error_nothing_written(run, baked, tmp_path, args, code, message):
    (tmp_path / "notes.txt").write_text("not an image")
    write_image(tmp_path / "toon.exr", np.ones((2, 2, 4), np.float32), dtype="half")
    write_image(tmp_path / "grey.png", np.ones((2, 2, 1), np.float32), dtype="uint8")
    (tmp_path / "cut.png").write_bytes((baked / "rock.three-tone.png").read_bytes()[:60])
    out = tmp_path / "out"
    out.mkdir()
    texture = baked / "rock.three-tone.png"
    resolved = [str(a).replace("OUT", str(out)).replace("TEX", str(texture)) for a in args]
    if "--texture" not in resolved:
        resolved += ["--texture", str(texture)]
    if "-o" not in resolved:
        resolved += ["-o", str(out / "rock.glb")]
    r = run("export", baked / "rock.low.obj", *resolved)
    assert r.code == code, r
    assert r.out == "" and r.err.startswith("toonbake: error: ") and r.err.count("\n") == 1, r.err
    assert message in r.err, r.err
    assert files_in(out) == []


def test_a_mesh_without_uvs_is_refused(run, baked, tmp_path):
    r = run("export", baked / "rock.obj", "--texture", baked / "rock.three-tone.png", "-o", tmp_path / "rock.glb")
    assert r.code == 1 and "rock.obj: has no texture coordinates" in r.err and r.err.count("\n") == 1
    r = run("export", tmp_path / "nothing.obj", "--texture", baked / "rock.three-tone.png", "-o", tmp_path / "rock.glb")
    assert r.code == 1 and "nothing.obj: no such file" in r.err
    assert files_in(tmp_path) == []


# --- --normal-map tangent ----------------------------------------------------

from gltf_validate import assert_clean


@pytest.fixture(scope="module")
def baked_tangent(tmp_path_factory):
    """The sample rock baked with its tangent map (and NAME.low.tangents.txt)."""
    d = tmp_path_factory.mktemp("export-tangent")
    write_obj(d / "rock.obj", procedural.noisy_rock(24))
    cli("bake", d / "rock.obj", "--faces", 600, "--size", 128, "--maps", "normals,tangent", "--out-dir", d, "-q")
    cli("shade", d / "rock.normals.png", "-o", d / "rock.toon.png", "-q")
    return d


def _normal_texture(path):
    from toonbake.imageio import read_image

    doc, binary = gltf.read_glb(path.read_bytes())
    material = doc["materials"][0]
    image = doc["images"][doc["textures"][material["normalTexture"]["index"]]["source"]]
    data = gltf.view_bytes(doc, binary, image["bufferView"])
    png = path.with_suffix(".normal.png")
    png.write_bytes(data)
    prim = doc["meshes"][0]["primitives"][0]
    return doc, data, read_image(png).pixels, gltf.accessor_array(doc, binary, prim["attributes"]["TANGENT"])


def test_tangent_from_the_baked_tangent_map_and_from_the_object_space_map(run, baked_tangent, tmp_path):
    from conftest import angle_deg

    from toonbake.conventions import decode_normals
    from toonbake.tangent import read_tangents

    d = baked_tangent
    base = ["export", d / "rock.low.obj", "--texture", d / "rock.toon.png", "--normal-map", "tangent"]
    r = run(*base, "--normals", d / "rock.tangent.png", "-o", tmp_path / "baked.glb")
    assert r.code == 0, r.err
    assert "tangent-space normalTexture (as baked) and TANGENT" in r.err and r.err.count("\n") == 1
    r = run(
        *base,
        "--normals",
        d / "rock.normals.png",
        "--material",
        "pbr",
        "-o",
        tmp_path / "converted.glb",
        "--depfile",
        tmp_path / "c.d",
        "-q",
    )
    assert r.code == 0 and r.err == ""
    assert str(d / "rock.normals.png") in (tmp_path / "c.d").read_text()
    assert_clean(tmp_path / "baked.glb", tmp_path / "converted.glb")

    doc, data, baked_map, baked_tangents = _normal_texture(tmp_path / "baked.glb")
    assert data == (d / "rock.tangent.png").read_bytes()  # embedded as it is
    np.testing.assert_allclose(baked_tangents, read_tangents(d / "rock.low.tangents.txt"), atol=1e-7)
    assert doc["materials"][0]["extensions"] == {"KHR_materials_unlit": {}}
    doc, _, converted_map, converted_tangents = _normal_texture(tmp_path / "converted.glb")
    assert "extensions" not in doc["materials"][0]
    # The conversion computes the bake's own tangents, and nearly its map.
    np.testing.assert_allclose(converted_tangents, baked_tangents, atol=1e-7)
    covered = baked_map[..., 3] > 0
    error = angle_deg(decode_normals(converted_map[..., :3]), decode_normals(baked_map[..., :3]))[covered]
    assert error.mean() < 0.25 and np.median(error) < 0.02, (error.mean(), np.median(error))


def test_tangent_exports_are_byte_identical(run, baked_tangent, tmp_path):
    d = baked_tangent
    args = [
        d / "rock.low.obj",
        "--texture",
        d / "rock.toon.png",
        "--normal-map",
        "tangent",
        "--normals",
        d / "rock.normals.png",
        "-q",
    ]
    assert run("export", *args, "-o", tmp_path / "a.glb").code == 0
    assert run("export", *args, "-o", tmp_path / "b.glb").code == 0
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--normal-map", "tangent"], "--normal-map tangent needs --normals"),
        (["--normals", "D/rock.normals.png"], "--normals is the map of --normal-map tangent"),
        (
            ["--normal-map", "tangent", "--normals", "D/rock.tangent.png", "--tangents", "D/none.txt"],
            "none.txt: no such file",
        ),
        (
            ["--normal-map", "tangent", "--normals", "D/rock.normals.png", "--tangents", "D/rock.low.tangents.txt"],
            "its tangents are computed on LOW",
        ),
        (
            ["--normal-map", "tangent", "--normals", "D/rock.tangent.png", "--tangents", "D/short.txt"],
            "tangents for {low_vertices} vertices",
        ),
        (["--normal-map", "tangent", "--normals", "D/down.png"], "green-down tangent map"),
        (["--rim", "0.3"], "--rim is an MToon parameter: it needs --material mtoon"),
        (["--material", "mtoon", "--ramp", "no-such-ramp"], "no-such-ramp"),
        (["--material", "mtoon", "--outline-color", "#ff0000"], "--outline-color goes with --outline-width"),
    ],
)
def test_tangent_bad_input(run, baked_tangent, tmp_path, args, message):
    from toonbake.imageio import read_image
    from toonbake.tangent import read_tangents, write_tangents

    d = baked_tangent
    if not (d / "short.txt").exists():
        write_tangents(str(d / "short.txt"), read_tangents(d / "rock.low.tangents.txt")[:5])
        image = read_image(d / "rock.tangent.png")
        write_image(
            d / "down.png",
            image.pixels,
            dtype="uint16",
            colorspace="linear",
            attributes={"toonbake:map": "tangent", "toonbake:tangent_green": "down"},
        )
    resolved = [str(a).replace("D/", f"{d}/") for a in args]
    if "{low_vertices}" in message:  # the low mesh's own count, whatever its unwrap
        message = message.format(low_vertices=len(read_tangents(d / "rock.low.tangents.txt")))
    r = run("export", d / "rock.low.obj", "--texture", d / "rock.toon.png", *resolved, "-o", tmp_path / "x.glb")
    assert r.code in (1, 2) and r.err.startswith("toonbake: error: ") and r.err.count("\n") == 1, r.err
    assert message in r.err, r.err
    assert files_in(tmp_path) == []


def test_export_mtoon_from_a_ramp_file(run, baked, tmp_path):
    from gltf_validate import assert_clean

    from toonbake.imageio import srgb_to_linear

    ramp = np.zeros((1, 8, 3), np.float32)
    ramp[0, :2] = (0.2, 0.3, 0.6)  # dark end: t < 2/8
    ramp[0, 2:] = (1.0, 0.9, 0.8)
    write_image(tmp_path / "ramp.png", ramp, dtype="uint8", colorspace="srgb")
    args = [
        baked / "rock.low.obj",
        "--texture",
        baked / "rock.three-tone.png",
        "--material",
        "mtoon",
        "--ramp",
        tmp_path / "ramp.png",
        "--rim",
        "0.2",
        "--rim-color",
        "#ffeecc",
        "--outline-width",
        "0.01",
        "--outline-color",
        "#102030",
    ]
    r = run("export", *args, "-o", tmp_path / "a.glb", "--depfile", tmp_path / "a.d")
    assert r.code == 0 and "MToon from ramp ramp.png" in r.err, r.err
    assert str(tmp_path / "ramp.png") in (tmp_path / "a.d").read_text()
    assert run("export", *args, "-o", tmp_path / "b.glb", "-q").code == 0
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()
    doc, _ = gltf.read_glb((tmp_path / "a.glb").read_bytes())
    ext = doc["materials"][0]["extensions"]["VRMC_materials_mtoon"]
    stored = np.rint(ramp[0] * 255) / 255
    np.testing.assert_allclose(ext["shadeColorFactor"], srgb_to_linear(stored[0]), atol=1e-7)
    assert ext["shadingShiftFactor"] == -0.25 and ext["shadingToonyFactor"] == 1 - 1 / 16
    assert ext["outlineWidthMode"] == "worldCoordinates" and ext["outlineWidthFactor"] == 0.01
    assert ext["parametricRimLiftFactor"] == 0.2
    assert_clean(tmp_path / "a.glb")
