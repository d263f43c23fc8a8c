"""The GLB writer: structure, exact data, read back by trimesh, errors."""

import json
import math
import struct

import numpy as np
import pytest

from toonbake import gltf, procedural
from toonbake.errors import ImageError, MeshError, OptionError
from toonbake.imageio import write_image
from toonbake.meshio import Mesh


def uv_sphere_mesh(subdivisions=2):
    """An icosphere with simple planar UVs (any UVs do for the writer)."""
    m = procedural.icosphere(subdivisions)
    uvs = (m.vertices[:, :2] + 1.0) / 2.0
    return m.replace(uvs=uvs)


@pytest.fixture(scope="module")
def png(tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "toon.png"
    pixels = np.zeros((8, 16, 4), np.float32)
    pixels[..., 0] = np.linspace(0, 1, 16)
    pixels[..., 3] = 1
    pixels[:, 8:, 3] = 0  # a gutter
    write_image(path, pixels, dtype="uint8", colorspace="srgb")
    return path


@pytest.fixture(scope="module")
def normals_png(tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "map.normals.png"
    pixels = np.full((4, 4, 4), 0.5, np.float32)
    pixels[..., 2:] = 1.0
    write_image(path, pixels, dtype="uint16", colorspace="linear")
    return path


def test_glb_layout_and_exact_data(png):
    mesh = uv_sphere_mesh()
    texture = png.read_bytes()
    data = gltf.glb_bytes(mesh, texture, name="ball", generator="toonbake test")
    assert data[:4] == b"glTF" and int.from_bytes(data[8:12], "little") == len(data) and len(data) % 4 == 0
    doc, binary = gltf.read_glb(data)
    assert doc["asset"] == {"version": "2.0", "generator": "toonbake test"}
    assert doc["extensionsUsed"] == ["KHR_materials_unlit"] and "extensionsRequired" not in doc
    (prim,) = doc["meshes"][0]["primitives"]
    assert prim["mode"] == 4 and set(prim["attributes"]) == {"POSITION", "NORMAL", "TEXCOORD_0"}
    positions = gltf.accessor_array(doc, binary, prim["attributes"]["POSITION"])
    np.testing.assert_array_equal(positions, mesh.vertices.astype(np.float32))
    acc = doc["accessors"][prim["attributes"]["POSITION"]]
    assert acc["min"] == positions.min(axis=0).tolist() and acc["max"] == positions.max(axis=0).tolist()
    normals = gltf.accessor_array(doc, binary, prim["attributes"]["NORMAL"])
    np.testing.assert_allclose(normals, mesh.normals, atol=1e-7)
    uv = gltf.accessor_array(doc, binary, prim["attributes"]["TEXCOORD_0"])
    np.testing.assert_array_equal(uv[:, 0], mesh.uvs[:, 0].astype(np.float32))
    np.testing.assert_array_equal(uv[:, 1], (1.0 - mesh.uvs[:, 1]).astype(np.float32))  # glTF's v points down
    indices = gltf.accessor_array(doc, binary, prim["indices"])
    assert doc["accessors"][prim["indices"]]["componentType"] == 5123  # uint16: 162 vertices
    np.testing.assert_array_equal(indices.reshape(-1, 3), mesh.faces)
    (material,) = doc["materials"]
    assert material["extensions"] == {"KHR_materials_unlit": {}}
    assert material["alphaMode"] == "OPAQUE" and "alphaCutoff" not in material and "normalTexture" not in material
    pbr = material["pbrMetallicRoughness"]
    assert pbr["baseColorTexture"] == {"index": 0, "texCoord": 0} and pbr["metallicFactor"] == 0.0
    texture_source = doc["textures"][0]["source"]
    image = doc["images"][texture_source]
    assert image["mimeType"] == "image/png"
    assert gltf.view_bytes(doc, binary, image["bufferView"]) == texture
    assert doc["samplers"][doc["textures"][0]["sampler"]]["wrapS"] == 33071
    for view in doc["bufferViews"]:
        assert view["byteOffset"] % 4 == 0
    assert doc["nodes"] == [{"mesh": 0, "name": "ball"}]


def test_bytes_are_deterministic(png):
    mesh = uv_sphere_mesh()
    assert gltf.glb_bytes(mesh, png.read_bytes()) == gltf.glb_bytes(mesh, png.read_bytes())


def test_trimesh_reads_it_back(png, tmp_path):
    import trimesh

    mesh = uv_sphere_mesh()
    path = tmp_path / "ball.glb"
    path.write_bytes(gltf.glb_bytes(mesh, png.read_bytes(), name="ball"))
    scene = trimesh.load(path, process=False)
    (geometry,) = scene.geometry.values()
    np.testing.assert_allclose(geometry.vertices, mesh.vertices, atol=1e-7)
    np.testing.assert_array_equal(geometry.faces, mesh.faces)
    # trimesh flips v back to the OBJ convention on import.
    np.testing.assert_allclose(geometry.visual.uv, mesh.uvs, atol=1e-7)
    material = geometry.visual.material
    assert material.baseColorTexture.size == (16, 8)
    assert material.alphaMode == "OPAQUE"


def test_normal_map_goes_into_extras_not_normal_texture(png, normals_png):
    data = gltf.glb_bytes(uv_sphere_mesh(), png.read_bytes(), normal_map=normals_png.read_bytes())
    doc, binary = gltf.read_glb(data)
    (material,) = doc["materials"]
    assert "normalTexture" not in material
    entry = material["extras"]["toonbake"]
    assert entry["objectSpaceNormalTexture"] == {"index": 1, "texCoord": 0}
    assert (
        "object-space" in entry["objectSpaceNormalEncoding"]
        and "not a glTF tangent-space" in entry["objectSpaceNormalEncoding"]
    )
    image = doc["images"][doc["textures"][1]["source"]]
    assert gltf.view_bytes(doc, binary, image["bufferView"]) == normals_png.read_bytes()


def test_options_alpha_up_double_sided(png):
    doc, _ = gltf.read_glb(
        gltf.glb_bytes(
            uv_sphere_mesh(), png.read_bytes(), alpha_mode="mask", alpha_cutoff=0.25, up="z", double_sided=True
        )
    )
    material = doc["materials"][0]
    assert material["alphaMode"] == "MASK" and material["alphaCutoff"] == 0.25 and material["doubleSided"] is True
    x, y, z, w = doc["nodes"][0]["rotation"]
    # The rotation takes +z (the mesh's up) to +y (glTF's up).
    v = np.array([0.0, 0.0, 1.0])
    q = np.array([x, y, z])
    rotated = v + 2 * w * np.cross(q, v) + 2 * np.cross(q, np.cross(q, v))
    np.testing.assert_allclose(rotated, [0, 1, 0], atol=1e-15)


def test_large_meshes_use_32_bit_indices(png):
    n = 70000
    vertices = np.random.default_rng(0).random((n, 3))
    faces = np.arange(n - n % 3).reshape(-1, 3)
    mesh = Mesh(vertices=vertices, faces=faces, uvs=vertices[:, :2])
    doc, binary = gltf.read_glb(gltf.glb_bytes(mesh, png.read_bytes()))
    prim = doc["meshes"][0]["primitives"][0]
    assert doc["accessors"][prim["indices"]]["componentType"] == 5125
    np.testing.assert_array_equal(gltf.accessor_array(doc, binary, prim["indices"]).reshape(-1, 3), faces)
    normals = gltf.accessor_array(doc, binary, prim["attributes"]["NORMAL"])
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)  # computed; unit everywhere


def test_errors(png, tmp_path):
    with pytest.raises(MeshError, match="texture coordinates"):
        gltf.glb_bytes(procedural.icosphere(1), png.read_bytes())
    with pytest.raises(ImageError, match="--texture: not a PNG or JPEG"):
        gltf.glb_bytes(uv_sphere_mesh(1), b"GIF89a....")
    with pytest.raises(OptionError, match="alpha_mode"):
        gltf.glb_bytes(uv_sphere_mesh(1), png.read_bytes(), alpha_mode="additive")
    with pytest.raises(OptionError, match="alpha_cutoff"):
        gltf.glb_bytes(uv_sphere_mesh(1), png.read_bytes(), alpha_cutoff=math.nan)
    truncated = tmp_path / "cut.png"
    truncated.write_bytes(png.read_bytes()[:40])
    with pytest.raises(ImageError, match="--texture .*cut.png"):
        gltf.read_embeddable(truncated)
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    with pytest.raises(ImageError, match="not a PNG or JPEG"):
        gltf.read_embeddable(text)
    with pytest.raises(ImageError, match="no such file"):
        gltf.read_embeddable(tmp_path / "missing.png")
    grey = tmp_path / "grey.png"
    write_image(grey, np.zeros((2, 2, 1), np.float32), dtype="uint8")
    with pytest.raises(ImageError, match="needs RGB or RGBA"):
        gltf.read_embeddable(grey, option="--normal-map", min_channels=3)
    image = gltf.read_embeddable(png)
    assert (image.width, image.height, image.channels, image.mime) == (16, 8, 4, "image/png")
    with pytest.raises(MeshError, match="not a glTF"):
        gltf.read_glb(b"x" * 40)


# --- glTF-Validator and the tangent-space normal texture -------------------

import io

import gltf_scene
from gltf_validate import assert_clean, validate


def _tangent_glb(material="pbr", **kwargs):
    mesh = gltf_scene.mirrored_relief()
    split, tangents, pixels = gltf.object_to_tangent_map(mesh, gltf_scene.object_map(128))
    return (
        split,
        tangents,
        gltf.glb_bytes(
            split, _white_png(), normal_texture=gltf.png_bytes(pixels), tangents=tangents, material=material, **kwargs
        ),
    )


def _white_png():
    buf = io.BytesIO()
    from PIL import Image

    Image.new("RGBA", (4, 4), (255, 255, 255, 255)).save(buf, format="PNG")
    return buf.getvalue()


def test_every_variant_is_validator_clean(png, normals_png, tmp_path):
    from PIL import Image

    jpeg = io.BytesIO()
    Image.new("RGB", (8, 8), (200, 100, 50)).save(jpeg, format="JPEG")
    mesh = uv_sphere_mesh()
    texture = png.read_bytes()
    n = 70000
    rng = np.random.default_rng(0)
    big = Mesh(vertices=rng.random((n, 3)), faces=np.arange(n - n % 3).reshape(-1, 3), uvs=rng.random((n, 2)))
    variants = {
        "default": gltf.glb_bytes(mesh, texture),
        "extras": gltf.glb_bytes(mesh, texture, normal_map=normals_png.read_bytes()),
        "mask-z-double": gltf.glb_bytes(mesh, texture, alpha_mode="mask", alpha_cutoff=0.3, up="z", double_sided=True),
        "blend": gltf.glb_bytes(mesh, texture, alpha_mode="blend"),
        "pbr": gltf.glb_bytes(mesh, texture, material="pbr"),
        "jpeg": gltf.glb_bytes(mesh, jpeg.getvalue()),
        "uint32": gltf.glb_bytes(big, texture),
        "tangent-pbr": _tangent_glb()[2],
        "tangent-unlit-extras": _tangent_glb("unlit", normal_map=normals_png.read_bytes(), up="z")[2],
        "mtoon": gltf.glb_bytes(mesh, texture, material="mtoon"),
        "mtoon-all-tangent": _tangent_glb("mtoon", mtoon=_full_mtoon(), alpha_mode="mask")[2],
        **{f"up{up}": gltf.glb_bytes(mesh, texture, up=up) for up in ("+x", "-x", "-y", "-z")},
    }
    paths = []
    for name, data in variants.items():
        paths.append(tmp_path / f"{name}.glb")
        paths[-1].write_bytes(data)
    assert_clean(*paths)


def test_the_validator_finds_a_broken_file(png, tmp_path):
    """The check above can fail: a wrong accessor bound is an error."""
    doc, binary = gltf.read_glb(gltf.glb_bytes(uv_sphere_mesh(), png.read_bytes()))
    doc["accessors"][0]["max"] = [9.0, 9.0, 9.0]
    text = json.dumps(doc).encode()
    text += b" " * ((-len(text)) % 4)
    data = (
        struct.pack("<III", 0x46546C67, 2, 28 + len(text) + len(binary))
        + struct.pack("<II", len(text), 0x4E4F534A)
        + text
    )
    data += struct.pack("<II", len(binary), 0x004E4942) + binary
    (tmp_path / "broken.glb").write_bytes(data)
    (report,) = validate(tmp_path / "broken.glb")
    assert report["numErrors"] > 0


def _reconstruct(data: bytes, *, flip_sign: bool = False):
    """Object-space normals (H*W texel centres, 3) rebuilt from a GLB by
    glTF's rules alone: image row r, column c at uv' = ((c + .5) / W,
    (r + .5) / H) (v' down), T and N interpolated, B = cross(N, T) * w,
    n = normalize(x T + y B + z N). Also returns each texel's uv' and which
    texels lie on a triangle."""
    import os
    import tempfile

    from toonbake.imageio import read_image
    from toonbake.raster import rasterize

    doc, binary = gltf.read_glb(data)
    prim = doc["meshes"][0]["primitives"][0]
    get = lambda name: gltf.accessor_array(doc, binary, prim["attributes"][name]).astype(np.float64)
    normals, tangents, uvp = get("NORMAL"), get("TANGENT"), get("TEXCOORD_0")
    faces = gltf.accessor_array(doc, binary, prim["indices"]).reshape(-1, 3).astype(np.int64)
    material = doc["materials"][prim["material"]]
    image = doc["images"][doc["textures"][material["normalTexture"]["index"]]["source"]]
    with tempfile.TemporaryDirectory() as d:  # Pillow reads 16-bit RGB(A) as 8-bit: OpenImageIO
        path = os.path.join(d, "normal.png")
        with open(path, "wb") as fh:
            fh.write(gltf.view_bytes(doc, binary, image["bufferView"]))
        encoded = read_image(path).pixels[..., :3].astype(np.float64)
    h, w = encoded.shape[:2]
    # Pixel rows are v' * H: rasterize's (1 - v) * H with v = 1 - v'.
    raster = rasterize(np.stack([uvp[:, 0], 1.0 - uvp[:, 1]], 1)[faces], w, h, samples=1)
    tri, bary, texel = raster.triangle, raster.bary.astype(np.float64), raster.texel
    corners = faces[tri]
    t = np.einsum("si,sij->sj", bary, tangents[corners][:, :, :3])
    n = np.einsum("si,sij->sj", bary, normals[corners])
    sign = np.where(np.einsum("si,si->s", bary, tangents[corners][:, :, 3]) < 0, -1.0, 1.0) * (-1 if flip_sign else 1)
    b = sign[:, None] * np.cross(n, t)
    x = encoded.reshape(-1, 3)[texel] * 2 - 1
    out = x[:, 0:1] * t + x[:, 1:2] * b + x[:, 2:3] * n
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    rows, cols = np.divmod(texel, w)
    return out, np.stack([(cols + 0.5) / w, (rows + 0.5) / h], 1)


def test_tangent_texture_round_trips_by_gltf_rules():
    from conftest import angle_deg

    split, tangents, data = _tangent_glb()
    doc, binary = gltf.read_glb(data)
    prim = doc["meshes"][0]["primitives"][0]
    assert (
        doc["materials"][0]["normalTexture"] == {"index": 1, "texCoord": 0} and "extensions" not in doc["materials"][0]
    )
    assert "extensionsUsed" not in doc
    written = gltf.accessor_array(doc, binary, prim["attributes"]["TANGENT"])
    np.testing.assert_allclose(written, tangents, atol=1e-7)
    assert set(np.unique(written[:, 3])) == {-1.0, 1.0}  # the mirrored half
    rebuilt, uvp = _reconstruct(data)
    x, y = gltf_scene.surface_xy(uvp[:, 0], 1.0 - uvp[:, 1])
    expected = gltf_scene.object_normals(x, y)
    error = angle_deg(rebuilt, expected)
    assert error.mean() < 0.05 and np.percentile(error, 99) < 0.2, (error.mean(), error.max())
    # The check can fail: with glTF's w taken as the sign of the flipped v', the mirrored bumps come back wrong.
    wrong, _ = _reconstruct(data, flip_sign=True)
    assert angle_deg(wrong, expected).mean() > 5


def test_check_tangents():
    good = np.tile([0.0, 2.0, 0.0, -1.0], (3, 1)) * [1, 0.5, 1, 1]
    np.testing.assert_array_equal(gltf.check_tangents(good, 3), good)
    with pytest.raises(MeshError, match="2 tangents for 3 vertices"):
        gltf.check_tangents(good[:2], 3, source="t.txt")
    with pytest.raises(MeshError, match=r"\+1 or -1"):
        gltf.check_tangents(good * [1, 1, 1, 0.5], 3)
    with pytest.raises(MeshError, match="not unit"):
        gltf.check_tangents(good * [2, 2, 2, 1], 3)
    with pytest.raises(MeshError, match="rows of 4"):
        gltf.check_tangents(good[:, :3], 3)
    with pytest.raises(ValueError, match="go together"):
        gltf.glb_bytes(uv_sphere_mesh(1), _white_png(), normal_texture=_white_png())
    with pytest.raises(OptionError, match="material"):
        gltf.glb_bytes(uv_sphere_mesh(1), _white_png(), material="toon")


def _full_mtoon():
    from toonbake import ramps

    return gltf.mtoon_from_ramp(
        ramps.three_tone(),
        shadow_color=(0.5, 0.5, 1.0),
        rim=0.3,
        rim_color=(1.0, 0.5, 0.0),
        outline_mode="screenCoordinates",
        outline_width=0.004,
        outline_color=(0.2, 0.1, 0.0),
    )


def test_mtoon_material_extension(png):
    from toonbake import ramps
    from toonbake.imageio import srgb_to_linear

    doc, _ = gltf.read_glb(gltf.glb_bytes(uv_sphere_mesh(), png.read_bytes(), material="mtoon"))
    assert doc["extensionsUsed"] == ["VRMC_materials_mtoon"] and "extensionsRequired" not in doc
    (mat,) = doc["materials"]
    assert list(mat["extensions"]) == ["VRMC_materials_mtoon"]  # no unlit: the PBR fallback keeps a dark side
    ext = mat["extensions"]["VRMC_materials_mtoon"]
    ramp = ramps.two_tone()
    np.testing.assert_allclose(ext["shadeColorFactor"], srgb_to_linear(ramp.values[0]), atol=1e-7)
    np.testing.assert_allclose(
        mat["pbrMetallicRoughness"]["baseColorFactor"][:3], srgb_to_linear(ramp.values[-1]), atol=1e-7
    )
    assert mat["pbrMetallicRoughness"]["baseColorTexture"]["index"] == ext["shadeMultiplyTexture"]["index"] == 0
    assert ext["specVersion"] == "1.0"
    # two-tone steps at t = 1/1024: MToon's band is centred there, one texel wide.
    assert ext["shadingShiftFactor"] == round(-1 / 1024, 7) and ext["shadingToonyFactor"] == round(1 - 1 / 2048, 7)
    assert not any(k.startswith(("parametricRim", "outline")) for k in ext)


@pytest.mark.parametrize(
    "ramp, shift, toony",
    [
        ("two-tone", -1 / 1024, 1 - 1 / 2048),
        ("three-tone", -(1 / 1024 + 0.5) / 2, 1 - (0.5 - 1 / 1024 + 1 / 1024) / 2),
        ("cool-warm", 0.0, 1 / 1024),  # half mapping: s = (1 + N.L) / 2, Gooch's blend
    ],
)
def test_ramp_terminator_maps_the_ramp_to_mtoons_band(ramp, shift, toony):
    from toonbake import ramps

    s, k = gltf.ramp_terminator(ramps.builtin(ramp))
    assert s == pytest.approx(shift, abs=1e-12) and k == pytest.approx(toony, abs=1e-12)


def test_ramp_terminator_matches_the_ramp_where_mtoon_is_sharp():
    """A step ramp at N.L = 0.3: MToon's shading crosses 1/2 there, as the ramp changes colour."""
    from toonbake.ramps import Ramp

    values = np.zeros((100, 3), np.float32)
    values[30:] = 1.0
    s, k = gltf.ramp_terminator(Ramp(values))
    ndl = np.linspace(-1, 1, 20001)
    shading = np.clip((ndl + s - (-1 + k)) / (2 - 2 * k), 0, 1)
    assert abs(ndl[np.argmin(np.abs(shading - 0.5))] - 0.3) < 1e-3
    assert s == pytest.approx(-0.3) and k == pytest.approx(1 - 0.005)
    assert gltf.ramp_terminator(Ramp(np.ones((4, 3), np.float32))) == (0.0, 0.9)


def test_mtoon_rim_and_outline(png):
    doc, _ = gltf.read_glb(gltf.glb_bytes(uv_sphere_mesh(), png.read_bytes(), material="mtoon", mtoon=_full_mtoon()))
    ext = doc["materials"][0]["extensions"]["VRMC_materials_mtoon"]
    assert ext["parametricRimColorFactor"] == [1.0, round(float(np.float32(0.21404114)), 7), 0.0]
    assert ext["parametricRimLiftFactor"] == 0.3 and ext["rimLightingMixFactor"] == 0.0
    # pow(1 - N.V + lift, p): 1 where N.V <= W, 1/2 at N.V = W + 0.05.
    assert 0.95 ** ext["parametricRimFresnelPowerFactor"] == pytest.approx(0.5, abs=1e-6)
    assert ext["outlineWidthMode"] == "screenCoordinates" and ext["outlineWidthFactor"] == 0.004
    assert ext["outlineLightingMixFactor"] == 0.0 and ext["outlineColorFactor"][2] == 0.0


def test_mtoon_errors(png):
    from toonbake import ramps

    with pytest.raises(ValueError):
        gltf.glb_bytes(uv_sphere_mesh(), png.read_bytes(), material="pbr", mtoon=_full_mtoon())
    with pytest.raises(OptionError, match="rim"):
        gltf.mtoon_from_ramp(ramps.two_tone(), rim=1.5)
    with pytest.raises(OptionError, match="outline_width"):
        gltf.mtoon_from_ramp(ramps.two_tone(), outline_mode="worldCoordinates", outline_width=0.0)
    with pytest.raises(OptionError, match="outline_mode"):
        gltf.mtoon_from_ramp(ramps.two_tone(), outline_mode="pixels", outline_width=1.0)
