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
    np.testing.assert_array_equal(gltf.accessor_array(doc, binary, prim["attributes"]["POSITION"]), low.vertices.astype(np.float32))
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

    np.testing.assert_array_equal(np.rint(texture * 255), np.rint(read_image(baked / "rock.three-tone.png").pixels * 255))


def test_normal_map_is_embedded_as_an_object_space_extra(run, baked, tmp_path):
    out = tmp_path / "rock.glb"
    r = run("export", baked / "rock.low.obj", "--texture", baked / "rock.three-tone.png", "--normal-map", baked / "rock.normals.png", "-o", out, "--name", "boulder", "-q")
    assert r.code == 0 and r.err == ""
    doc, binary = gltf.read_glb(out.read_bytes())
    material = doc["materials"][0]
    assert "normalTexture" not in material
    index = material["extras"]["toonbake"]["objectSpaceNormalTexture"]["index"]
    image = doc["images"][doc["textures"][index]["source"]]
    assert gltf.view_bytes(doc, binary, image["bufferView"]) == (baked / "rock.normals.png").read_bytes()
    assert doc["nodes"][0]["name"] == "boulder"


def test_two_exports_are_byte_identical_and_depfile(run, baked, tmp_path):
    args = [baked / "rock.low.obj", "--texture", baked / "rock.three-tone.png", "--normal-map", baked / "rock.normals.png", "--alpha-mode", "mask", "--up", "z", "-q"]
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
