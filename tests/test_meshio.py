import numpy as np
import pytest

from conftest import shared_mesh
from toonbake import procedural
from toonbake.errors import MeshError
from toonbake.meshio import load_mesh, write_obj


def test_obj_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(0)
    m = procedural.icosphere(2)
    m = m.replace(uvs=rng.uniform(size=(len(m.vertices), 2)), vertices=m.vertices * np.pi)
    write_obj(tmp_path / "m.obj", m)
    back = load_mesh(tmp_path / "m.obj")
    assert np.array_equal(back.vertices, m.vertices)
    assert np.array_equal(back.uvs, m.uvs)
    assert np.array_equal(back.faces, m.faces)
    assert np.abs(back.normals - m.normals).max() < 1e-15


def test_file_normals_are_kept_and_absent_ones_reported_as_none(tmp_path):
    m = procedural.icosphere(1)
    write_obj(tmp_path / "n.obj", m)
    write_obj(tmp_path / "plain.obj", m.replace(normals=None))
    assert load_mesh(tmp_path / "n.obj").normals is not None
    assert load_mesh(tmp_path / "plain.obj").normals is None


@pytest.mark.parametrize("ext", ["ply", "stl", "off", "glb"])
def test_other_formats_load_the_same_surface(tmp_path, ext):
    import trimesh

    m = procedural.icosphere(2)
    tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
    tm.export(tmp_path / f"s.{ext}")
    back = load_mesh(tmp_path / f"s.{ext}")
    assert len(back.faces) == len(m.faces)
    assert np.allclose(np.sort(back.vertices[back.faces].reshape(-1, 3), axis=0), np.sort(m.vertices[m.faces].reshape(-1, 3), axis=0), atol=1e-6)


def test_gltf_scene_is_merged_in_world_space(tmp_path):
    import trimesh

    m = procedural.icosphere(1)
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.Trimesh(m.vertices, m.faces, process=False), transform=trimesh.transformations.translation_matrix([3, 0, 0]))
    scene.add_geometry(trimesh.Trimesh(m.vertices, m.faces, process=False))
    scene.export(tmp_path / "scene.glb")
    back = load_mesh(tmp_path / "scene.glb")
    assert len(back.faces) == 2 * len(m.faces)
    assert np.allclose(back.vertices.min(axis=0), [-1, -1, -1], atol=1e-6)
    assert np.allclose(back.vertices.max(axis=0), [4, 1, 1], atol=1e-6)


def test_spot_keeps_its_uvs_paired_with_the_right_positions():
    path = shared_mesh("spot.obj")
    m = load_mesh(path)
    assert m.uvs is not None and len(m.uvs) == len(m.vertices)
    # Independent parse: every face corner's (position, uv) as the file pairs them.
    pos, uv, corners = [], [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            pos.append([float(t) for t in line.split()[1:4]])
        elif line.startswith("vt "):
            uv.append([float(t) for t in line.split()[1:3]])
        elif line.startswith("f "):
            corners += [tuple(int(x) - 1 for x in c.split("/")[:2]) for c in line.split()[1:]]
    pos, uv, corners = np.array(pos), np.array(uv), np.array(corners)
    assert len(corners) == 3 * len(m.faces)
    assert np.array_equal(m.vertices[m.faces].reshape(-1, 3), pos[corners[:, 0]])
    assert np.array_equal(m.uvs[m.faces].reshape(-1, 2), uv[corners[:, 1]])


@pytest.mark.parametrize(
    "text,message",
    [
        ("", "file is empty"),
        ("garbage\n", "no mesh found"),
        ("v 0 0 0\nv 1 0 inf\nv 0 1 0\nf 1 2 3\n", "non-finite"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "cannot read mesh"),
        ("v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n", "zero total area"),
    ],
)
def test_bad_meshes_raise_a_mesh_error_naming_the_file(tmp_path, text, message):
    p = tmp_path / "bad.obj"
    p.write_text(text)
    with pytest.raises(MeshError, match=message) as exc:
        load_mesh(p)
    assert str(p) in str(exc.value)


def test_unknown_extension_and_missing_file(tmp_path):
    (tmp_path / "m.xyz").write_text("1 2 3")
    with pytest.raises(MeshError, match="unknown mesh type"):
        load_mesh(tmp_path / "m.xyz")
    with pytest.raises(MeshError, match="no such file"):
        load_mesh(tmp_path / "none.obj")


def test_malformed_files_give_mesh_errors_that_say_why(tmp_path):
    import re
    import struct

    from toonbake.meshio import MAX_COORDINATE

    quad = procedural.quad()
    # A binary STL whose size does not match its triangle count.
    stl = tmp_path / "short.stl"
    stl.write_bytes(b"\0" * 80 + struct.pack("<I", 3) + b"\0" * 100)
    with pytest.raises(MeshError, match=r"short.stl: not an STL file .* 184 bytes where the 3 triangles its header declares need 234"):
        load_mesh(stl)
    # Latin-1 bytes in an OBJ comment are not the geometry's business.
    write_obj(tmp_path / "q.obj", quad)
    latin = tmp_path / "latin.obj"
    latin.write_bytes(b"# caf\xe9\n" + (tmp_path / "q.obj").read_bytes())
    assert np.array_equal(load_mesh(latin).vertices, quad.vertices)
    # Finite but past what float32 ray casting can take.
    write_obj(tmp_path / "huge.obj", quad.replace(vertices=quad.vertices * 1e20))
    with pytest.raises(MeshError, match=re.escape(f"beyond the {MAX_COORDINATE:g}")):
        load_mesh(tmp_path / "huge.obj")


def test_glb_references_out_of_range_are_mesh_errors(tmp_path):
    import json
    import struct

    from toonbake import gltf

    data = gltf.glb_bytes(procedural.quad(), gltf.png_bytes(np.ones((2, 2, 4), np.float32), dtype="uint8"))
    doc, binary = gltf.read_glb(data)
    gltf.check_document(doc, binary)  # the writer's own output passes
    doc["accessors"][0]["count"] = 1000
    with pytest.raises(MeshError, match=r"x.glb: glTF accessors\[0\] needs \d+ bytes of its buffer view"):
        gltf.check_document(doc, binary, source="x.glb")
    with pytest.raises(MeshError, match="BIN chunk's length"):
        length = struct.unpack_from("<I", data, 12)[0]
        gltf.read_glb(data[: 20 + length] + struct.pack("<I", 10**6) + data[24 + length :])
    doc["accessors"][0]["count"] = 4
    doc["meshes"][0]["primitives"][0]["indices"] = 99
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(binary), 0x004E4942) + binary
    (tmp_path / "ref.glb").write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    with pytest.raises(MeshError, match=r"ref.glb: glTF meshes\[0\].primitives\[0\].indices is 99, not an integer in \[0, "):
        load_mesh(tmp_path / "ref.glb")
