from pathlib import Path

import mesh_files
import numpy as np
import pytest
from conftest import shared_mesh

from toonbake import procedural
from toonbake.errors import MeshError
from toonbake.meshio import load_mesh, strip_triangles, write_obj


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
    assert np.allclose(
        np.sort(back.vertices[back.faces].reshape(-1, 3), axis=0),
        np.sort(m.vertices[m.faces].reshape(-1, 3), axis=0),
        atol=1e-6,
    )


def test_gltf_scene_is_merged_in_world_space(tmp_path):
    import trimesh

    m = procedural.icosphere(1)
    scene = trimesh.Scene()
    scene.add_geometry(
        trimesh.Trimesh(m.vertices, m.faces, process=False),
        transform=trimesh.transformations.translation_matrix([3, 0, 0]),
    )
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
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n",
            r"cannot read mesh \(a face index is out of range; the list it indexes holds 3\)",
        ),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", r"a face index is out of range; the list it indexes holds 3\)$"),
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
    with pytest.raises(
        MeshError, match=r"short.stl: not an STL file .* 184 bytes where the 3 triangles its header declares need 234"
    ):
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
    with pytest.raises(
        MeshError, match=r"ref.glb: glTF meshes\[0\].primitives\[0\].indices is 99, not an integer in \[0, "
    ):
        load_mesh(tmp_path / "ref.glb")


def _textured_sphere():
    rng = np.random.default_rng(0)
    m = procedural.icosphere(2)
    return m.replace(uvs=rng.uniform(size=(len(m.vertices), 2)), vertices=m.vertices * np.pi)


def _same_corners(back, m, *, atol):
    # assimp keeps the file's faces in order but not its vertex numbering:
    # compare corner by corner, and the welding by the vertex count.
    assert back.faces.shape == m.faces.shape
    assert len(back.vertices) == len(m.vertices)
    assert np.abs(back.corners - m.corners).max() <= atol * np.abs(m.vertices).max()
    assert np.abs(back.normals[back.faces] - m.normals[m.faces]).max() <= atol
    assert np.abs(back.uvs[back.faces] - m.uvs[m.faces]).max() <= atol


F32 = 2.0**-23  # float32's relative precision: assimp stores float32


@pytest.mark.parametrize("ext", ["dae", "fbx"])
def test_assimp_formats_equal_the_same_asset_as_obj(tmp_path, ext):
    m = _textured_sphere()
    write_obj(tmp_path / "m.obj", m)
    (mesh_files.write_dae if ext == "dae" else mesh_files.write_fbx)(tmp_path / f"m.{ext}", m)
    obj = load_mesh(tmp_path / "m.obj")
    back = load_mesh(tmp_path / f"m.{ext}")
    _same_corners(back, obj, atol=F32)
    # Welding joined exactly the corners the OBJ shares: no seam appears.
    assert np.array_equal(np.unique(back.faces), np.arange(len(obj.vertices)))


def _rotation(rx, ry, rz):
    # FBX's Lcl Rotation, degrees, XYZ order: R = Rz @ Ry @ Rx.
    cx, cy, cz = np.cos(np.radians([rx, ry, rz]))
    sx, sy, sz = np.sin(np.radians([rx, ry, rz]))
    rx_ = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry_ = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz_ = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz_ @ ry_ @ rx_


def test_fbx_node_transform_is_applied_to_positions_and_normals(tmp_path):
    m = _textured_sphere()
    r = _rotation(30, 50, 70)
    s = np.array([2.0, 0.5, 1.5])
    t = np.array([1.0, -2.0, 3.0])
    mesh_files.write_fbx(tmp_path / "t.fbx", m, translation=t, rotation=(30, 50, 70), scale=s)
    back = load_mesh(tmp_path / "t.fbx")
    linear = r * s  # R @ diag(S)
    want = m.corners @ linear.T + t
    assert np.abs(back.corners - want).max() < 1e-5
    n = m.normals[m.faces] @ np.linalg.inv(linear)  # inverse transpose, row vectors
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    assert np.abs(back.normals[back.faces] - n).max() < 1e-5
    assert np.abs(back.uvs[back.faces] - m.uvs[m.faces]).max() <= F32


def test_dae_node_matrix_is_applied(tmp_path):
    m = _textured_sphere()
    matrix = np.eye(4)
    matrix[:3, :3] = _rotation(0, 0, 90) * [1.0, 2.0, 1.0]
    matrix[:3, 3] = [5.0, 0.0, -1.0]
    mesh_files.write_dae(tmp_path / "t.dae", m, matrix=matrix)
    back = load_mesh(tmp_path / "t.dae")
    assert np.abs(back.corners - (m.corners @ matrix[:3, :3].T + matrix[:3, 3])).max() < 1e-5


@pytest.mark.parametrize(
    "data,message",
    [
        (b"Kaydara FBX Binary  \x00\x1a\x00\xe8\x1c\x00\x00" + b"\xff" * 40, "cannot read mesh"),
        (b'; FBX 7.4.0 project file\nObjects:  {\n\tGeometry: 1, "Geometry::", "Mesh" {\n', "cannot read mesh"),
        (b"; FBX 7.4.0 project file\nObjects:  {\n}\n", "cannot read mesh"),
        # No mesh: assimp fails without a reason of its own (and may repeat
        # an earlier file's), so only the file name and one line are certain.
        (
            b"; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n\tFBXHeaderVersion: 1003\n\tFBXVersion: 7400\n}\nObjects:  {\n}\nConnections:  {\n}\n",
            None,
        ),
    ],
)
def test_broken_fbx_raises_a_mesh_error_naming_the_file(tmp_path, data, message):
    p = tmp_path / "bad.fbx"
    p.write_bytes(data)
    with pytest.raises(MeshError, match=message) as exc:
        load_mesh(p)
    assert str(exc.value).startswith(f"{p}: ") and "\n" not in str(exc.value)


def test_strip_triangles_alternate_winding_restart_and_drop_degenerates():
    # 10, 10 adds two degenerates (dropped), so (10, 11, 12) is the strip's
    # 4th triangle after the restart: odd, its first two corners swapped.
    tri = strip_triangles([np.array([0, 1, 2, 3, 4]), np.array([5, 6, 7, -1, 8, 9, 10, 10, 11, 12])])
    assert tri.tolist() == [[0, 1, 2], [2, 1, 3], [2, 3, 4], [5, 6, 7], [8, 9, 10], [11, 10, 12]]


def test_strip_ply_equals_its_triangle_list_winding_included(tmp_path):
    # A 3 x 4 grid of quads as one strip per row, joined by degenerates into
    # two strips and restarted with -1 once: the triangles and their
    # orientation must equal the grid's own triangle list.
    nx, ny = 4, 3
    x, y = np.meshgrid(np.arange(nx + 1, dtype=float), np.arange(ny + 1, dtype=float))
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    uvs = vertices[:, :2] / [nx, ny]
    vid = np.arange(x.size).reshape(ny + 1, nx + 1)
    rows = []
    for j in range(ny):
        rows.append(np.stack([vid[j + 1], vid[j]], axis=1).ravel())  # up, down, up, ...: CCW seen from +z
    joined = np.concatenate([rows[0], [rows[0][-1], rows[1][0]], rows[1]])  # degenerates; row 1 starts at even parity
    strips = [np.concatenate([joined, [-1], rows[2]])]
    path = tmp_path / "strips.ply"
    mesh_files.write_ply_strips(path, vertices, strips, normals=np.tile([0.0, 0.0, 1.0], (len(vertices), 1)), uvs=uvs)
    m = load_mesh(path)
    assert len(m.faces) == 2 * nx * ny
    assert np.array_equal(m.vertices, vertices)
    assert np.array_equal(m.normals, np.tile([0.0, 0.0, 1.0], (len(vertices), 1)))
    assert np.allclose(m.uvs, uvs, atol=F32)
    # Same set of triangles, each with a positive (counter-clockwise) area.
    c = m.corners
    assert np.all(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])[:, 2] > 0)
    want = []
    for j in range(ny):
        for i in range(nx):
            a, b, cc, d = vid[j, i], vid[j, i + 1], vid[j + 1, i + 1], vid[j + 1, i]
            want += [(d, a, cc), (cc, a, b)]  # the strip's diagonal: a to cc
    canon = lambda f: sorted(tuple(np.roll(t, -int(np.argmin(t)))) for t in np.asarray(f).tolist())  # noqa: E731
    assert canon(m.faces) == canon(want)


@pytest.mark.parametrize("token", ["nan", "1.5", "-1", "1e3"])
def test_dae_index_list_with_a_non_integer_is_refused_at_once(tmp_path, token):
    # assimp's COLLADA parser does not advance past such a token and appends
    # indices until std::bad_alloc (~1 min); found by the fuzz suite.
    import re
    import time

    path = tmp_path / "m.dae"
    mesh_files.write_dae(path, procedural.quad())
    text = path.read_text()
    text = re.sub(r"<p>(\d+)", lambda m: f"<p>{token} ", text, count=1)
    path.write_text(text)
    start = time.perf_counter()
    with pytest.raises(MeshError, match=rf"{re.escape(str(path))}: .*<p> holds '{re.escape(token)}"):
        load_mesh(path)
    assert time.perf_counter() - start < 1.0


# Axes and units as assimp reads them (kept: a COLLADA scene then agrees
# with Blender's OBJ and glTF exports of it, which are Y up): COLLADA's
# <up_axis> and FBX's axis settings are turned to Y up, COLLADA's <unit> to
# metres; FBX's UnitScaleFactor is not applied (coordinates as stored).
Y_UP_FROM = {"Z_UP": [[1, 0, 0], [0, 0, 1], [0, -1, 0]], "X_UP": [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}


@pytest.mark.parametrize("up", ["Z_UP", "X_UP"])
def test_dae_up_axis_turns_the_scene_to_y_up(tmp_path, up):
    m = _textured_sphere()
    node = np.eye(4)
    node[:3, :3] = _rotation(10, 20, 30) * [1.0, 2.0, 0.5]
    node[:3, 3] = [1.0, 2.0, 3.0]
    mesh_files.write_dae(tmp_path / "m.dae", m, matrix=node, up_axis=up)
    turn = np.eye(4)
    turn[:3, :3] = Y_UP_FROM[up]
    world = turn @ node  # the up-axis turn is the scene root's, above the node
    normals = m.normals @ np.linalg.inv(world[:3, :3])  # inverse transpose, row vectors
    want = m.replace(
        vertices=m.vertices @ world[:3, :3].T + world[:3, 3],
        normals=normals / np.linalg.norm(normals, axis=1, keepdims=True),
    )
    write_obj(tmp_path / "m.obj", want)
    # float32 storage and a float32 transform: a few float32 steps.
    _same_corners(load_mesh(tmp_path / "m.dae"), load_mesh(tmp_path / "m.obj"), atol=4 * F32)


def test_dae_unit_scales_to_metres_and_fbx_unit_scale_is_not_applied(tmp_path):
    m = _textured_sphere()
    mesh_files.write_dae(tmp_path / "m.dae", m)
    text = (tmp_path / "m.dae").read_text().replace('meter="1"', 'meter="0.01"')
    (tmp_path / "m.dae").write_text(text)
    assert np.abs(load_mesh(tmp_path / "m.dae").corners - 0.01 * m.corners).max() <= 4 * F32 * 0.01 * np.pi
    mesh_files.write_fbx(tmp_path / "m.fbx", m)
    text = (
        (tmp_path / "m.fbx")
        .read_text()
        .replace('"UnitScaleFactor", "double", "Number", "",1', '"UnitScaleFactor", "double", "Number", "",100')
    )
    (tmp_path / "m.fbx").write_text(text)
    assert np.abs(load_mesh(tmp_path / "m.fbx").corners - m.corners).max() <= 4 * F32 * np.pi


DATA = Path(__file__).parent / "data"


def test_binary_fbx_from_blender_equals_blenders_data():
    """tests/data/blender_ico.fbx is Blender's own binary FBX export of a
    placed, scaled ico sphere with hard edges and a cube; blender_ico.obj
    the same objects' corners as Blender held them, in the FBX's axes and
    units (bench/blender_fbx.py)."""
    fbx = load_mesh(DATA / "blender_ico.fbx")
    obj = load_mesh(DATA / "blender_ico.obj")
    assert fbx.faces.shape == obj.faces.shape == (92, 3)
    # The objects are the FBX's nodes (for bake groups), faces in order.
    assert fbx.groups == obj.groups == ("Base", "Gem")
    assert np.array_equal(fbx.face_group, obj.face_group)
    # float32 coordinates, the node transform applied in float64: within
    # two float32 steps of the size.
    assert np.abs(fbx.corners - obj.corners).max() <= 2 * F32 * np.abs(obj.vertices).max()
    assert np.abs(fbx.normals[fbx.faces] - obj.normals[obj.faces]).max() <= 2 * F32
    assert np.array_equal(
        fbx.uvs[fbx.faces].astype(np.float32), obj.uvs[obj.faces].astype(np.float32)
    )  # stored, untouched
    # Corners joined where position, normal and UV agree, and only there:
    # the hard ring and the UV seams stay split.
    rows = np.concatenate([obj.vertices, obj.normals, obj.uvs], axis=1).astype(np.float32)
    assert len(fbx.vertices) == len(np.unique(rows, axis=0)) < len(obj.vertices)


def test_obj_vertex_colours_round_trip_as_8_bit_srgb(tmp_path):
    m = procedural.mossy_rock(6)
    write_obj(tmp_path / "c.obj", m)
    back = load_mesh(tmp_path / "c.obj")
    # 8-bit sRGB in the file both ways: the same bytes, so the same linear values.
    assert np.array_equal(back.colour.vertex, m.colour.vertex)
    assert back.colour.vertex[:, :3].std(axis=0).min() > 0.01  # painted, not one colour
