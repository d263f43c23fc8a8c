"""The fast OBJ/PLY readers give exactly what the trimesh path gives, and
leave to it every form they do not take on."""

import numpy as np
import pytest

from toonbake import fastload, meshio
from toonbake.meshio import load_mesh

FIELDS = ("vertices", "faces", "normals", "uvs", "groups", "face_group")

QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\n"
UVS = "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
NORMALS = "vn 0 0 1\nvn 0 0.6 0.8\nvn 0.6 0 0.8\n"

# Every form the fast reader takes on.
FAST = {
    "triangles": QUAD + "f 1 2 3\nf 1 3 4\nf 1 2 5\n",
    "uv corners": QUAD + UVS + "f 1/5 2/4 3/3\nf 1/1 3/3 4/4\nf 1/2 2/2 5/5\n",
    "normal corners": QUAD + NORMALS + "f 1//3 2//2 3//1\nf 1//1 3//1 4//2\n",
    "separate v/vt/vn indices": QUAD
    + UVS
    + NORMALS
    + "f 1/5/1 2/4/2 3/3/3\nf 1/1/3 3/3/3 4/4/1\nf 4/2/2 3/1/1 5/5/1\n",
    "a position split by two uvs": QUAD + UVS + "f 1/1 2/2 3/3\nf 1/5 3/3 4/4\n",
    "negative indices": QUAD + UVS + "f -5/-5 -4/-4 -3/-3\nf -5/-1 -3/-3 -2/-2\n",
    "all quads": QUAD + UVS + "f 1/1 2/2 3/3 4/4\nf 5/5 4/4 3/3 2/2\n",
    "mixed polygons": QUAD + "v 2 2 2\nf 1 2 3\nf 1 2 3 4\nf 1 2 3 4 5\nf 6 1 2 3 4 5\n",
    "unreferenced vertices": QUAD + "v 9 9 9\nf 1 2 3\nf 1 3 5\n",
    "vt with w": QUAD + "vt 0 0 0\nvt 1 0 0\nvt 1 1 0\nf 1/1 2/2 3/3\n",
    "number forms": "v +1.5 -0.0 .5\nv 5. 1e2 -2.5E-3\nv 0.12345678901234567 1.0000000000000002 3.0000000000000004e-300\nv 123456789012345678901e-20 7e-22 1e-23\nf 1 2 3\nf 2 3 4\n",
    "CRLF, blanks, comments and trailing spaces": "# \xe9l\xe8ve\r\n\r\nv 0 0 0  \r\nv 1 0 0\r\n# mid\r\nv 0 1 0\r\ns off\r\n\r\nf 1 2 3   \r\n",
    "objects": "o a\n" + QUAD + "f 1 2 3\nf 1 3 4\no b\nf 1 2 5\nf 2 3 5\no c\n",
    "groups without objects": QUAD + "g left\nf 1 2 3\ng right\nf 1 3 4\nf 1 2 5\n",
    "one object": "o only\n" + QUAD + "f 1 2 3\nf 1 3 4\n",
    "faces before the first object": QUAD + "f 1 2 3\no a\nf 1 3 4\no b\nf 1 2 5\n",
    "an object name used twice": "o a\n" + QUAD + "f 1 2 3\no b\nf 1 3 4\no a\nf 1 2 5\n",
    "a face repeated in two objects": "o a\n" + QUAD + "f 1 2 3\no b\nf 2 3 1\nf 1 2 5\n",
    "quads in objects": "o a\n" + QUAD + "f 1 2 3 4\no b\nf 1 2 5 4\n",
    "one material": "mtllib none.mtl\nusemtl skin\n" + QUAD + "f 1 2 3\nusemtl skin\nf 1 3 4\n",
}

# Forms left to trimesh.
FALLBACK = {
    "vertex colours": "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n",
    "v with w": "v 0 0 0 1\nv 1 0 0 1\nv 0 1 0 1\nf 1 2 3\n",
    "rows of different lengths": "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0 0\nf 1/1 2/2 3/1\n",
    "two materials": QUAD + "usemtl a\nf 1 2 3\nusemtl b\nf 1 3 4\n",
    "faces before a material": QUAD + "f 1 2 3\nusemtl b\nf 1 3 4\n",
    "usemtl in a comment": QUAD + "# usemtl x\nf 1 2 3\n",
    "a tab after the keyword": "v\t0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "an indented line": QUAD + "  f 1 2 3\n",
    "line continuation": QUAD + "f 1 2 \\\n3\n",
    "lines": QUAD + "l 1 2\nf 1 2 3\n",
    "a trailing comment": QUAD + "f 1 2 3 # tri\n",
    "index 0": QUAD + "f 0 1 2\n",
    "mixed corner forms": QUAD + UVS + "f 1/1 2/2 3/3\nf 1 3 4\n",
    "uniform pentagons": QUAD + "f 1 2 3 4 5\n",
    "a face of two corners": QUAD + "f 1 2\nf 1 2 3 4\n",
    "nan": "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "no faces": QUAD,
    "a lone CR": QUAD + "f 1 2 3\rf 1 3 4\n",
    "a non-ASCII name": "o caf\xe9\n" + QUAD + "f 1 2 3\no b\nf 1 3 4\n",
}


def trimesh_path(monkeypatch, path):
    with monkeypatch.context() as m:
        m.setattr(meshio, "_load_fast", lambda path, ext: None)
        return load_mesh(path)


def assert_same(a, b):
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert x is not None and y is not None and x.dtype == y.dtype and np.array_equal(x, y), name
        else:
            assert x == y, name
    assert (a.colour is None) == (b.colour is None)


@pytest.mark.parametrize("name", sorted(FAST))
def test_fast_obj_forms_equal_the_trimesh_path(tmp_path, monkeypatch, name):
    path = tmp_path / "m.obj"
    path.write_bytes(FAST[name].encode("latin-1"))
    assert fastload.read_obj(path.read_bytes()) is not None
    assert_same(load_mesh(path), trimesh_path(monkeypatch, path))


@pytest.mark.parametrize("name", sorted(FALLBACK))
def test_unusual_obj_forms_go_to_trimesh(tmp_path, monkeypatch, name):
    path = tmp_path / "m.obj"
    path.write_bytes(FALLBACK[name].encode("latin-1"))
    assert fastload.read_obj(path.read_bytes()) is None


@pytest.mark.parametrize(
    "face,message",
    [
        ("f 1 2 9", "a face names vertex 9, but the file has 5 vertices"),
        ("f 1 2 -6", "a face names vertex -6, but the file has 5 vertices"),
        ("f 1/1 2/2 3/6", "a face names UV 6, but the file has 5 UVs"),
    ],
)
def test_an_index_past_its_list_is_a_broken_file_not_an_unusual_one(face, message):
    with pytest.raises(fastload.BadIndex, match=f"^{message}$"):
        fastload.read_obj((QUAD + UVS + face + "\n").encode())


def test_objects_are_found_and_ordered_by_name():
    path_text = FAST["objects"].encode()
    arrays = fastload.read_obj(path_text)
    names, ids = fastload.object_groups(path_text, arrays[4], len(arrays[1]))
    assert names == ("a", "b")  # c holds no face
    assert ids.tolist() == [0, 0, 1, 1]


def test_numbers_are_parsed_as_numpy_parses_them():
    # Every digit count from 1 to 20, exponents across the fast path's edge
    # (1e22) and beyond: the fast path and numpy's parser must agree bit
    # for bit (Python's float() is correctly rounded, as both are).
    rng = np.random.default_rng(1)
    tokens = []
    for digits in range(1, 21):
        for _ in range(40):
            mantissa = "".join(rng.choice(list("0123456789"), size=digits))
            point = int(rng.integers(0, digits + 1))
            exp = int(rng.integers(-30, 30))
            sign = rng.choice(["", "-", "+"])
            tokens.append(f"{sign}{mantissa[:point]}.{mantissa[point:]}e{exp}")
            tokens.append(f"{sign}{mantissa}")
    # What repr writes (17 digits: the 128-bit exact path), its neighbours
    # one ulp away, float32 values widened, over ten decades.
    x = 10 ** rng.uniform(-6, 4, 4000) * rng.choice([-1, 1], 4000)
    x = np.concatenate([x, np.nextafter(x, np.inf), x.astype(np.float32).astype(np.float64)])
    tokens += [repr(float(t)) for t in x] + [f"{t:.18e}" for t in x[:1000]]
    rows = [tokens[i : i + 3] for i in range(0, len(tokens) - len(tokens) % 3, 3)]
    want = np.array([[float(t) for t in r] for r in rows])
    # One degenerate face per row keeps every row, in order (the unmerge
    # keeps referenced vertices only).
    text = "".join(f"v {' '.join(r)}\n" for r in rows) + "".join(
        f"f {i + 1} {i + 1} {i + 1}\n" for i in range(len(rows))
    )
    vertices = fastload.read_obj(text.encode())[0]
    assert vertices.tobytes() == want.tobytes()


def test_binary_ply_equals_the_trimesh_path(tmp_path, monkeypatch):
    import trimesh

    from toonbake import procedural

    m = procedural.icosphere(2)
    tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
    tm.export(tmp_path / "plain.ply")
    _ = tm.vertex_normals  # computed: the export then stores them
    tm.export(tmp_path / "normals.ply")
    for name in ("plain.ply", "normals.ply"):
        assert fastload.read_ply(str(tmp_path / name)) is not None
        assert_same(load_mesh(tmp_path / name), trimesh_path(monkeypatch, tmp_path / name))
    assert load_mesh(tmp_path / "normals.ply").normals is not None
    tm.export(tmp_path / "ascii.ply", encoding="ascii")
    assert fastload.read_ply(str(tmp_path / "ascii.ply")) is None


def test_ply_of_polygons_or_extra_properties_goes_to_trimesh(tmp_path):
    head = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    )
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], "<f4").tobytes()
    quad = head + "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    (tmp_path / "quad.ply").write_bytes(
        quad.encode() + v + np.array([4], "u1").tobytes() + np.array([0, 1, 2, 3], "<i4").tobytes()
    )
    assert fastload.read_ply(str(tmp_path / "quad.ply")) is None
    coloured = head.replace("property float z\n", "property float z\nproperty uchar red\n")
    (tmp_path / "c.ply").write_bytes(coloured.encode() + b"element face 0\nend_header\n")
    assert fastload.read_ply(str(tmp_path / "c.ply")) is None
    assert len(load_mesh(tmp_path / "quad.ply").faces) == 2
