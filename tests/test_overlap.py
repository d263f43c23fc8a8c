"""Overlapping UVs (mirrored halves) and UDIM tiles."""

import numpy as np
import pytest

from toonbake import procedural
from toonbake.bake import BakeSettings, bake
from toonbake.errors import BakeError
from toonbake.meshio import Mesh
from toonbake.raster import rasterize


def grid(cells=8):
    """A flat cells x cells grid over [0, 1]^2 (z = 0, normal +z), UVs = (x, y)."""
    g = np.linspace(0.0, 1.0, cells + 1)
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    v = np.stack([x, y, np.zeros_like(x)], axis=1)
    return Mesh(
        vertices=v,
        faces=procedural.grid_faces(cells, cells),
        normals=np.tile([0.0, 0.0, 1.0], (len(v), 1)),
        uvs=v[:, :2].copy(),
    )


def half(cells=8):
    """The left half (x <= 0.5) of the grid, its UVs stretched over the map: u = 2x."""
    g = np.linspace(0.0, 0.5, cells // 2 + 1)
    h = np.linspace(0.0, 1.0, cells + 1)
    x, y = (a.ravel() for a in np.meshgrid(g, h))
    v = np.stack([x, y, np.zeros_like(x)], axis=1)
    return Mesh(
        vertices=v,
        faces=procedural.grid_faces(cells // 2, cells),
        normals=np.tile([0.0, 0.0, 1.0], (len(v), 1)),
        uvs=np.stack([2 * x, y], axis=1),
    )


def mirrored(cells=8):
    """The grid as a modelling tool's mirror leaves it: the left half, then
    its mirror image (x -> 1 - x, faces after the left half's, winding
    reversed so they still face +z) on the same UVs."""
    m = half(cells)
    right = m.vertices * [-1, 1, 1] + [1, 0, 0]
    n = len(m.vertices)
    return Mesh(
        vertices=np.concatenate([m.vertices, right]),
        faces=np.concatenate([m.faces, m.faces[:, ::-1] + n]),
        normals=np.concatenate([m.normals, m.normals]),
        uvs=np.concatenate([m.uvs, m.uvs]),
    )


def test_shared_edges_are_not_overlaps_but_mirrored_halves_are():
    m = grid(8)
    r = rasterize(m.uvs[m.faces], 32, 32, samples=4)
    assert r.overlap_texels == 0 and r.overlap_pair is None
    m = mirrored(8)
    r = rasterize(m.uvs[m.faces], 32, 32, samples=4)
    assert r.overlap_texels == 32 * 32  # every texel is under both halves
    a, b = r.overlap_pair
    # The pair really overlaps: a face of each half (x < 0.5 and x > 0.5).
    cx = m.vertices[m.faces, 0].mean(axis=1)
    assert a < b and (cx[a] < 0.5) != (cx[b] < 0.5)


def test_a_small_overlap_is_counted_in_texels():
    # Two triangles overlapping in a 4 x 4 texel square (plus the diagonal's
    # half texels): the count is that area, not the triangles'.
    n = 32
    a = np.array([[[0, 0], [0.5, 0], [0, 0.5]]])
    b = np.array([[[0.125, 0.125], [0.5, 0.125], [0.125, 0.5]]]) - [0.0, 0.0]
    r = rasterize(np.concatenate([a, b]), n, n)
    # Overlap region: the triangle (0.125,0.125)-(0.375,0.125)-(0.125,0.375), 8 texels a side.
    assert 8 * 8 / 2 - 8 <= r.overlap_texels <= 8 * 8 / 2 + 8
    assert r.overlap_pair == (0, 1)


def test_mirrored_halves_fail_with_the_share_and_a_face_pair_unless_allowed(relief):
    low = mirrored(8)
    with pytest.raises(BakeError) as info:
        bake(relief, low=low, settings=BakeSettings(size=32, max_distance=0.2))
    message = str(info.value)
    assert "--low: overlapping UVs: 1024 of 1024 covered texels (100.00%)" in message
    assert "--allow-overlap" in message and "\n" not in message
    a, b = (int(w) for w in message.split("e.g. faces ")[1].split(")")[0].split(" and "))
    assert {a, b} == {*rasterize(low.uvs[low.faces], 32, 32).overlap_pair}
    result = bake(relief, low=low, settings=BakeSettings(size=32, max_distance=0.2, allow_overlap=True))
    assert result.stats["texels"]["overlap"] == 1024
    assert result.normals[..., 3].min() == 1
    # The face first in the file wins where faces overlap: the left half,
    # exactly as baked alone.
    alone = bake(relief, low=half(8), settings=BakeSettings(size=32, max_distance=0.2))
    assert np.array_equal(result.normals, alone.normals)
    again = bake(relief, low=low, settings=BakeSettings(size=32, max_distance=0.2, allow_overlap=True))
    assert np.array_equal(result.normals, again.normals)


def test_no_overlap_reported_on_an_ordinary_bake(relief):
    result = bake(relief, low=grid(8), settings=BakeSettings(size=32, max_distance=0.2))
    assert result.stats["texels"]["overlap"] == 0


def test_cli_overlap_error_and_allow_overlap(run, mesh_dir, tmp_path):
    from toonbake.meshio import write_obj

    write_obj(tmp_path / "mirrored.obj", mirrored(8))
    out = tmp_path / "out"
    args = (
        "bake",
        mesh_dir / "relief.obj",
        "--low",
        tmp_path / "mirrored.obj",
        "--size",
        32,
        "--max-distance",
        0.2,
        "--out-dir",
        out,
        "-q",
    )
    r = run(*args)
    assert r.code == 1 and r.err.count("\n") == 1
    assert (
        r.err.startswith(
            f"toonbake: error: --low {tmp_path / 'mirrored.obj'}: overlapping UVs: 1024 of 1024 covered texels (100.00%)"
        )
        and "faces" in r.err
    )
    assert not out.exists() or not any(out.iterdir())
    r = run(*args, "--allow-overlap")
    assert r.code == 0, r.err
    import json

    report = json.loads((out / "relief.bake.json").read_text())
    assert report["options"]["allow_overlap"] is True and report["texels"]["overlap"] == 1024


def test_allow_overlap_tangent_map_is_the_first_halfs(relief):
    settings = BakeSettings(size=32, max_distance=0.2, allow_overlap=True, maps=("normals", "tangent"))
    result = bake(relief, low=mirrored(8), settings=settings)
    alone = bake(relief, low=half(8), settings=settings)
    assert np.abs(result.maps["tangent"] - alone.maps["tangent"]).max() < 1e-6
    # Listed first, the right half wins instead (and its map is another).
    m = mirrored(8)
    f = len(m.faces) // 2
    swapped = m.replace(faces=np.concatenate([m.faces[f:], m.faces[:f]]))
    right = bake(relief, low=swapped, settings=settings)
    right_alone = bake(
        relief, low=Mesh(vertices=m.vertices, faces=m.faces[f:], normals=m.normals, uvs=m.uvs), settings=settings
    )
    assert np.abs(right.maps["tangent"] - right_alone.maps["tangent"]).max() < 1e-6
    assert np.abs(right.maps["tangent"] - alone.maps["tangent"]).max() > 0.01


def two_tiles(cells=8):
    """The grid's left half in UDIM tile 1001 (u = 2x), its right half in
    tile 1002 (u = 2x, in [1, 2]); the halves do not share vertices (a seam)."""
    left = half(cells)
    right = Mesh(
        vertices=left.vertices + [0.5, 0, 0], faces=left.faces, normals=left.normals, uvs=left.uvs + [1.0, 0.0]
    )
    n = len(left.vertices)
    both = Mesh(
        vertices=np.concatenate([left.vertices, right.vertices]),
        faces=np.concatenate([left.faces, right.faces + n]),
        normals=np.concatenate([left.normals, right.normals]),
        uvs=np.concatenate([left.uvs, right.uvs]),
    )
    return both, left, right.replace(uvs=left.uvs)


def lopsided():
    """A relief that differs between the grid's halves (the shared relief
    repeats every half unit in x)."""
    h = lambda x, y: 0.04 * np.sin(2 * np.pi * 1.5 * x) * np.cos(2 * np.pi * y)
    g = lambda x, y: (
        0.04 * 3 * np.pi * np.cos(3 * np.pi * x) * np.cos(2 * np.pi * y),
        -0.04 * 2 * np.pi * np.sin(3 * np.pi * x) * np.sin(2 * np.pi * y),
    )
    return procedural.heightfield(h, g, 96)


def test_udim_tiles_bake_like_each_half_alone():
    from toonbake.udim import bake_tiles, face_tiles

    relief = lopsided()
    both, left, right = two_tiles(8)
    assert list(np.unique(face_tiles(both.uvs, both.faces))) == [1001, 1002]
    settings = BakeSettings(size=32, max_distance=0.2, maps=("normals", "height"))
    tiles = bake_tiles(relief, low=both, settings=settings)
    assert list(tiles) == [1001, 1002]
    for t, alone_low in ((1001, left), (1002, right)):
        alone = bake(relief, low=alone_low, settings=settings)
        got = tiles[t]
        assert np.array_equal(got.normals[..., 3], alone.normals[..., 3])
        cov = alone.normals[..., 3] > 0
        assert cov.all()
        assert np.abs(got.normals[cov] - alone.normals[cov]).max() < 1e-6, t
        assert np.abs(got.maps["height"][cov] - alone.maps["height"][cov]).max() < 1e-6
        assert got.stats["faces"]["low"] == len(both.faces)  # the whole mesh, its own UVs
        assert np.array_equal(got.low.mesh.uvs, both.uvs)
    # The two tiles are different parts of the relief.
    assert np.abs(tiles[1001].normals - tiles[1002].normals).max() > 0.01


def test_tile_numbers_and_the_out_of_range_errors():
    from toonbake.errors import MeshError
    from toonbake.udim import face_tiles

    faces = np.array([[0, 1, 2]])
    tri = np.array([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9]])
    assert face_tiles(tri, faces)[0] == 1001
    assert face_tiles(tri + [3, 2], faces)[0] == 1024
    assert face_tiles(np.array([[1.0, 0.0], [2.0, 0.0], [1.0, 1.0]]), faces)[0] == 1002  # corners on tile borders
    # With another tile in use, a face across a tile border is an error.
    two = np.array([[0, 1, 2], [3, 4, 5]])
    with pytest.raises(
        MeshError,
        match=r"^--low: face 0 straddles UDIM tiles \(corners at u,v = 0\.5,0\.1; 1\.3,0\.1; 0\.5,0\.9; 1 of 2 faces straddle\)",
    ):
        face_tiles(np.concatenate([tri + [0.4, 0], tri + [2, 0]]), two)
    # Within tile 1001 alone a small overhang is cropped as before (spot's UVs reach u = -0.05).
    assert list(face_tiles(tri + [0.4, 0], faces)) == [1001]
    assert list(face_tiles(tri - [0.2, 0], faces)) == [1001]
    with pytest.raises(MeshError, match=r"^--low: UVs below 0 \(face 0 lies wholly at u <= -0\.1"):
        face_tiles(tri - [1, 0], faces)
    with pytest.raises(MeshError, match=r"^--low: UVs at u >= 10 \(face 0 at u=10\.3"):
        face_tiles(tri + [10, 0], faces)


def test_cli_udim_writes_one_map_per_tile_and_records_them(run, tmp_path):
    import json

    from toonbake.imageio import read_image
    from toonbake.meshio import write_obj

    both, left, right = two_tiles(8)
    write_obj(tmp_path / "high.obj", lopsided())
    write_obj(tmp_path / "tiles.obj", both)
    write_obj(tmp_path / "left.obj", left)
    out = tmp_path / "out"
    args = (
        "bake",
        tmp_path / "high.obj",
        "--low",
        tmp_path / "tiles.obj",
        "--size",
        32,
        "--max-distance",
        0.2,
        "--out-dir",
        out,
        "--name",
        "t",
        "-q",
    )
    r = run(*args, "--print-outputs", "--depfile", out / "t.d")
    assert r.code == 0, r.err
    listed = r.out.split()
    names = [
        "t.1001.normals.exr",
        "t.1001.normals.png",
        "t.1002.normals.exr",
        "t.1002.normals.png",
        "t.low.obj",
        "t.bake.json",
        "t.d",
    ]
    assert [p.rsplit("/", 1)[1] for p in listed] == names
    r = run(*args, "--depfile", out / "t.d")
    assert r.code == 0, r.err
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    report = json.loads((out / "t.bake.json").read_text())
    assert [t["tile"] for t in report["tiles"]] == [1001, 1002]
    assert report["texels"]["covered"] == 2 * 32 * 32 == sum(t["texels"]["covered"] for t in report["tiles"])
    assert report["outputs"]["1002.normals.exr"] == "t.1002.normals.exr"
    dep = (out / "t.d").read_text()
    assert "t.1001.normals.png" in dep and "t.1002.normals.exr" in dep
    # Tile 1001 is the left half baked alone.
    r = run(
        "bake",
        tmp_path / "high.obj",
        "--low",
        tmp_path / "left.obj",
        "--size",
        32,
        "--max-distance",
        0.2,
        "--out-dir",
        tmp_path / "alone",
        "--name",
        "t",
        "-q",
    )
    assert r.code == 0, r.err
    a = read_image(out / "t.1001.normals.exr")
    b = read_image(tmp_path / "alone" / "t.normals.exr")
    assert np.abs(a.pixels - b.pixels).max() < 1e-6
    assert a.attributes["toonbake:udim"] == "1001" and "toonbake:udim" not in b.attributes


@pytest.mark.parametrize(
    "shift, message",
    [
        ((0.1, 0.0), "--low: face "),  # faces straddle u = 1 and u = 2
        ((-2.0, 0.0), "--low: UVs below 0 (face "),
        ((9.0, 0.0), "--low: UVs at u >= 10 (face "),
    ],
)
def test_cli_out_of_range_uvs_one_line_errors(run, mesh_dir, tmp_path, shift, message):
    from toonbake.meshio import write_obj

    both, _, _ = two_tiles(8)
    write_obj(tmp_path / "bad.obj", both.replace(uvs=both.uvs + shift))
    out = tmp_path / "out"
    for extra in ((), ("--print-outputs",)):
        r = run(
            "bake", mesh_dir / "relief.obj", "--low", tmp_path / "bad.obj", "--size", 16, "--out-dir", out, "-q", *extra
        )
        assert r.code == 1 and r.err.count("\n") == 1 and "Traceback" not in r.err, r.err
        assert r.err.startswith("toonbake: error: " + message.replace("--low", f"--low {tmp_path / 'bad.obj'}")), r.err
        assert not out.exists()


def test_a_few_texels_under_two_faces_are_not_an_error_but_counted(relief):
    # A tiny extra face, first in the file, inside face 10's UV triangle (a
    # copy of it, shrunk in UV to a tenth): a few texels, under OVERLAP_SHARE
    # of the map, are under both (as xatlas layouts re-used as --low have at
    # chart rims).
    from toonbake.bake import OVERLAP_SHARE

    low = grid(8)
    corners = low.uvs[low.faces[10]]
    small = corners.mean(axis=0) + 0.1 * (corners - corners.mean(axis=0))
    n = len(low.vertices)
    low = Mesh(
        vertices=np.concatenate([low.vertices, low.vertices[low.faces[10]]]),
        faces=np.concatenate([[[n, n + 1, n + 2]], low.faces]),
        normals=np.concatenate([low.normals, low.normals[:3]]),
        uvs=np.concatenate([low.uvs, small]),
    )
    r = rasterize(low.uvs[low.faces], 256, 256)
    assert 0 < r.overlap_texels <= OVERLAP_SHARE * 256 * 256
    assert r.overlap_pair == (0, 11)
    result = bake(relief, low=low, settings=BakeSettings(size=256, max_distance=0.2))
    assert result.stats["texels"]["overlap"] == r.overlap_texels
    # Without --allow-overlap the usual rule decides (the face a sample lies
    # deepest in: never the tiny one); with it the first face, the tiny one.
    first = rasterize(low.uvs[low.faces], 256, 256, first_wins=True)
    assert not (r.triangle == 0).any() and (first.triangle == 0).any()


def test_print_outputs_before_the_low_mesh_exists(run, mesh_dir, tmp_path):
    # Makefiles ask for a rule's outputs before its --low is made.
    r = run("bake", mesh_dir / "relief.obj", "--low", tmp_path / "later.obj", "--out-dir", tmp_path, "--print-outputs")
    assert r.code == 0 and [p.rsplit("/", 1)[1] for p in r.out.split()] == [
        "relief.normals.exr",
        "relief.normals.png",
        "relief.low.obj",
        "relief.bake.json",
    ]
