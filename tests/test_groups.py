"""Bake groups (bake --match names): each low object's rays hit only its
own high objects."""

import json

import numpy as np
import pytest

from toonbake.bake import BakeSettings, bake
from toonbake.errors import MeshError
from toonbake.meshio import load_mesh

# Two stacked plates: low A at z=0 (UVs on the left half), low B at
# z=0.04 (right half). High A lies 0.05-0.1 below A, tilted in x; high B
# 0-0.05 above B, tilted in y. A's outward rays meet high B (0.04-0.09
# away) before its inward rays meet high A: without pairing, A bakes B.
SLOPE = 0.05
N_A = np.array([-SLOPE, 0.0, 1.0]) / np.hypot(SLOPE, 1)
N_B = np.array([0.0, -SLOPE, 1.0]) / np.hypot(SLOPE, 1)


def _grid(z, n=8):
    x, y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    v = np.stack([x.ravel(), y.ravel(), z(x.ravel(), y.ravel())], axis=1)
    i = np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]
    a, b, c, d = i.ravel(), (i + n + 1).ravel(), (i + n + 2).ravel(), (i + 1).ravel()
    return v, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def _write(path, objects):
    lines, base, tbase = [], 1, 1
    for name, (v, f, uv) in objects:
        lines.append(f"o {name}")
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
        if uv is not None:
            lines += [f"vt {s!r} {t!r}" for s, t in uv.tolist()]
            lines += ["f " + " ".join(f"{k + base}/{k + tbase}" for k in tri) for tri in f.tolist()]
            tbase += len(uv)
        else:
            lines += ["f " + " ".join(str(k + base) for k in tri) for tri in f.tolist()]
        base += len(v)
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def _low(z, u0):
    v, f = _grid(lambda x, y: np.full_like(x, z), n=2)
    uv = np.stack([u0 + 0.45 * v[:, 0] + 0.025, 0.05 + 0.9 * v[:, 1]], axis=1)
    return v, f, uv


@pytest.fixture
def plates(tmp_path):
    high = _write(
        tmp_path / "high.obj",
        [
            ("A_high", (*_grid(lambda x, y: -0.1 + SLOPE * x), None)),
            ("b_HI", (*_grid(lambda x, y: 0.04 + SLOPE * y), None)),
        ],
    )
    low = _write(tmp_path / "low.obj", [("a_low", _low(0.0, 0.0)), ("B_lo", _low(0.04, 0.5))])
    return high, low


def _share_right(result, size):
    """Share of each half's covered texels whose normal is its own object's."""
    n = result.normals[..., :3].astype(np.float64) * 2 - 1
    covered = result.normals[..., 3] > 0
    u = (np.arange(size) + 0.5) / size
    left = np.broadcast_to(u[None, :] < 0.5, covered.shape)  # image column = u
    ok_a = (n @ N_A > n @ N_B)[covered & left]
    ok_b = (n @ N_B > n @ N_A)[covered & ~left]
    return ok_a.mean(), ok_b.mean()


def test_load_records_objects(plates):
    high, low = plates
    h, l = load_mesh(high), load_mesh(low)
    assert h.groups == ("A_high", "b_HI") and l.groups == ("a_low", "B_lo")
    assert np.array_equal(np.bincount(h.face_group), [128, 128])
    # face objects follow the faces: object 0's faces are the z < 0 plate
    assert (h.corners[h.face_group == 0][..., 2] < 0).all() and (h.corners[h.face_group == 1][..., 2] > 0).all()


@pytest.mark.parametrize("match", [None, "names"])
def test_pairs_bake_their_own_objects(plates, match):
    high, low = plates
    size = 64
    settings = BakeSettings(size=size, max_distance=0.15, allow_misses=True, match=match)
    result = bake(load_mesh(high), low=load_mesh(low), settings=settings)
    a, b = _share_right(result, size)
    if match is None:  # the test can fail: without pairing A bakes B's normals
        assert a < 0.5
        assert "groups" not in result.stats
    else:
        assert a > 0.999 and b > 0.999
        groups = result.stats["groups"]
        assert [g["low"] for g in groups] == ["a_low", "B_lo"]
        assert [g["high"] for g in groups] == [["A_high"], ["b_HI"]]
        assert all(g["missed"] == 0 and g["texels"] > 500 and g["faces"] == {"low": 8, "high": 128} for g in groups)


def test_unmatched_objects_listed(run, tmp_path, plates):
    high, _ = plates
    low = _write(tmp_path / "low2.obj", [("a_low", _low(0.0, 0.0)), ("rock", _low(0.04, 0.5))])
    r = run("bake", high, "--low", low, "--match", "names", "--size", "32", "--out-dir", tmp_path / "o")
    assert r.code == 1, r
    line = r.err.strip()
    assert "\n" not in line and line.startswith("toonbake: error:")
    assert "'rock'" in line and "'b_HI'" in line and "'A_high'" not in line
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_cli_report_groups(run, tmp_path, plates):
    high, low = plates
    out = tmp_path / "o"
    r = run("bake", high, "--low", low, "--match", "names", "--size", "32", "--max-distance", "0.15", "--out-dir", out)
    assert r.code == 0, r
    report = json.loads((out / "high.bake.json").read_text())
    assert [g["low"] for g in report["groups"]] == ["a_low", "B_lo"]
    r = run("bake", high, "--match", "names", "--out-dir", out)
    assert r.code == 2 and "--match" in r.err


def test_glb_named_nodes(tmp_path):
    import trimesh

    def tm(v, f):
        return trimesh.Trimesh(v, f, process=False)

    scene = trimesh.Scene()
    scene.add_geometry(tm(*_grid(lambda x, y: -0.1 + SLOPE * x)), node_name="A_high", geom_name="mesh_a")
    scene.add_geometry(tm(*_grid(lambda x, y: 0.04 + SLOPE * y)), node_name="B_high", geom_name="mesh_b")
    path = tmp_path / "high.glb"
    path.write_bytes(scene.export(file_type="glb"))
    h = load_mesh(path)
    assert sorted(h.groups) == ["A_high", "B_high"]
    low = _write(tmp_path / "low.obj", [("a_low", _low(0.0, 0.0)), ("b_low", _low(0.04, 0.5))])
    result = bake(
        h, low=load_mesh(low), settings=BakeSettings(size=64, max_distance=0.15, allow_misses=True, match="names")
    )
    a, b = _share_right(result, 64)
    assert a > 0.999 and b > 0.999


def test_single_objects_pair_and_named_ones_do_not():
    from toonbake.groups import base_name, match_names

    assert base_name("Rock_LOW") == base_name("rock_high") == base_name("rock") == "rock"
    assert [p.tolist() for p in match_names(("",), ("",))] == [[0]]
    with pytest.raises(MeshError, match="low 'x'"):
        match_names(("x",), ("",))


# Two flat plates facing +z, B 0.1 above A (AO reaches 10% of the diagonal,
# 0.14): baked together, B darkens A; in bake groups nothing occludes a flat
# plate, so its AO is exactly 1.
def _stacked_plates(tmp_path, a="A_high", b="B_high"):
    return _write(
        tmp_path / "stack.obj", [(a, (*_grid(lambda x, y: 0 * x), None)), (b, (*_grid(lambda x, y: 0.1 + 0 * x), None))]
    )


def test_split_objects_bakes_each_object_against_itself(tmp_path):
    high = load_mesh(_stacked_plates(tmp_path))
    together = bake(high, settings=BakeSettings(size=64, faces=64, maps=("normals", "ao")))
    result = bake(high, settings=BakeSettings(size=64, faces=64, maps=("normals", "ao"), split="objects"))
    covered = result.normals[..., 3] > 0
    ao_together = together.maps["ao"][..., 0][together.normals[..., 3] > 0]
    assert (ao_together < 0.75).mean() > 0.3  # the test can fail: merged, A is occluded by B
    assert np.array_equal(result.maps["ao"][..., 0][covered], np.ones(covered.sum(), np.float32))
    low = result.low.mesh
    assert low.groups == ("A_high", "B_high")
    # each low object is its own plate, decimated on its own (the budget split evenly)
    for k, z in enumerate((0.0, 0.1)):
        assert np.allclose(low.vertices[low.faces[low.face_group == k]][..., 2], z)
    groups = result.stats["groups"]
    assert [(g["low"], g["high"]) for g in groups] == [("A_high", ["A_high"]), ("B_high", ["B_high"])]
    assert [g["faces"]["high"] for g in groups] == [128, 128] and sum(g["faces"]["low"] for g in groups) == len(
        low.faces
    )
    assert all(g["missed"] == 0 and g["texels"] > 0 for g in groups)
    assert sum(g["texels"] for g in groups) >= covered.sum()  # a texel two charts touch counts for both
    # one atlas: the two objects' charts never share a texel
    assert result.stats["texels"]["overlap"] == 0


def test_match_names_ao_sees_only_the_groups_objects(tmp_path):
    high = load_mesh(_stacked_plates(tmp_path))
    low = load_mesh(_write(tmp_path / "low.obj", [("a_low", _low(0.0, 0.0)), ("b_low", _low(0.1, 0.5))]))
    settings = BakeSettings(size=32, maps=("ao",), max_distance=0.05)
    grouped = bake(high, low=low, settings=BakeSettings(**{**settings.__dict__, "match": "names"}))
    merged = bake(high, low=low, settings=settings)
    left = np.broadcast_to((np.arange(32) + 0.5)[None, :] / 32 < 0.5, (32, 32))  # object A's half of the map
    covered = merged.normals[..., 3] > 0
    # The test can fail: merged, A lies under B, whose plane at h = 0.1 blocks
    # the cosine-weighted directions within acos(h / d) of the normal, for
    # AO distance d: 1 - (h / d)^2 of them (64 stratified rays: within 1/64).
    expected = 1 - (0.1 / merged.stats["ao"]["distance"]) ** 2
    assert abs(np.median(merged.maps["ao"][..., 0][covered & left]) - expected) < 1 / 64
    assert np.array_equal(grouped.maps["ao"][..., 0][covered], np.ones(covered.sum(), np.float32))


def test_match_names_thickness_sees_only_the_groups_objects(tmp_path):
    """Baked together, the ray behind plate B (z = 0.1) meets plate A 0.1
    below; in bake groups A is not B's, and an open sheet has nothing behind."""
    high = load_mesh(_stacked_plates(tmp_path))
    low = load_mesh(_write(tmp_path / "low.obj", [("a_low", _low(0.0, 0.0)), ("b_low", _low(0.1, 0.5))]))
    settings = BakeSettings(size=32, maps=("thickness",), max_distance=0.05)
    grouped = bake(high, low=low, settings=BakeSettings(**{**settings.__dict__, "match": "names"}))
    merged = bake(high, low=low, settings=settings)
    right = np.broadcast_to((np.arange(32) + 0.5)[None, :] / 32 > 0.5, (32, 32))  # object B's half of the map
    covered = merged.normals[..., 3] > 0
    t = merged.maps["thickness"][..., 0][covered & right]
    assert t.size and np.abs(t - 0.1).max() < 1e-5  # float32 rays over a unit-size scene
    assert not grouped.maps["thickness"][..., 0][covered].any()


def test_split_budget_shares_faces_by_count():
    from toonbake.groups import SPLIT_MIN_FACES, split_budget

    # 100 x (100, 300, 5) / 405 = 24.7, 74.1, 1.2: floors 24, 74, 1, the one
    # left over to the largest remainder; the small object keeps its 5.
    assert split_budget([100, 300, 5], 100).tolist() == [25, 74, 5]
    assert split_budget([1000, 1000], 40).tolist() == [SPLIT_MIN_FACES, SPLIT_MIN_FACES]
    assert split_budget([30, 10], 20).tolist() == [SPLIT_MIN_FACES, 10]


def test_cli_split_objects_writes_objects_and_rebakes(run, tmp_path):
    high = _stacked_plates(tmp_path, "Lid", "Base")
    out = tmp_path / "o"
    r = run("bake", high, "--split", "objects", "--faces", "64", "--size", "32", "--out-dir", out)
    assert r.code == 0, r
    text = (out / "stack.low.obj").read_text()
    assert [line for line in text.splitlines() if line.startswith("o ")] == ["o Lid", "o Base"]
    assert load_mesh(out / "stack.low.obj").groups == ("Lid", "Base")
    report = json.loads((out / "stack.bake.json").read_text())
    assert [g["low"] for g in report["groups"]] == ["Lid", "Base"] and report["options"]["split"] == "objects"
    # The low mesh written is the one baked: with --match names it bakes the same map.
    again = tmp_path / "again"
    r = run("bake", high, "--low", out / "stack.low.obj", "--match", "names", "--size", "32", "--out-dir", again)
    assert r.code == 0, r
    assert (again / "stack.normals.png").read_bytes() == (out / "stack.normals.png").read_bytes()
    r = run("bake", high, "--split", "objects", "--low", out / "stack.low.obj", "--out-dir", again)
    assert r.code == 2 and "--split" in r.err and "\n" not in r.err.strip()


def test_match_names_with_udim_tiles(run, tmp_path, plates):
    """Objects in tiles of their own and one object over two tiles: each
    tile's map holds its faces' own objects, the report sums each group's
    counts over its tiles."""
    high, _ = plates
    a = _low(0.0, 0.0)
    b = _low(0.04, 1.0)  # tile 1002
    v, f, uv = b
    uv_b = uv.copy()
    left = uv_b[f].mean(axis=1)[:, 0] < 1.25  # B's faces left of its middle go to tile 1012 (v + 1)
    uv_b2 = np.concatenate([uv_b, uv_b + [0.0, 1.0]])
    f2 = np.where(left[:, None], f + len(uv_b), f)
    v2 = np.concatenate([v, v])
    low = _write(tmp_path / "low_udim.obj", [("a_low", a), ("B_lo", (v2, f2, uv_b2))])
    out = tmp_path / "o"
    r = run("bake", high, "--low", low, "--match", "names", "--size", "32", "--max-distance", "0.15", "--out-dir", out)
    assert r.code == 0, r
    report = json.loads((out / "high.bake.json").read_text())
    assert [t["tile"] for t in report["tiles"]] == [1001, 1002, 1012]
    groups = {g["low"]: g for g in report["groups"]}
    assert groups["a_low"]["missed"] == groups["B_lo"]["missed"] == 0
    assert groups["a_low"]["texels"] + groups["B_lo"]["texels"] >= sum(t["texels"]["covered"] for t in report["tiles"])
    from toonbake.imageio import read_image

    for tile, own, other in ((1001, N_A, N_B), (1002, N_B, N_A), (1012, N_B, N_A)):
        img = read_image(str(out / f"high.{tile}.normals.exr")).pixels
        n = img[..., :3].astype(np.float64) * 2 - 1
        covered = img[..., 3] > 0
        assert covered.sum() > 20
        assert ((n @ own)[covered] > (n @ other)[covered]).all()


def test_sample_prop_pairs_and_bakes_without_misses():
    from toonbake import procedural
    from toonbake.groups import check_names

    high, low = procedural.prop(8, low_n=3)
    assert high.groups == ("Slab_high", "Stone_high", "Crystal_high") and low.groups == (
        "Slab_low",
        "Stone_low",
        "Crystal_low",
    )
    assert np.array_equal(np.bincount(high.face_group), [12 * 8**2] * 3)
    assert [p.tolist() for p in check_names(low, high)] == [[0], [1], [2]]
    result = bake(high, low=low, settings=BakeSettings(size=64, match="names"))
    assert all(g["missed"] == 0 for g in result.stats["groups"])


def test_split_objects_refuses_an_object_without_faces(tmp_path):
    v, f = _grid(lambda x, y: 0 * x, n=2)
    degenerate = np.zeros((3, 3))  # three copies of one point: a face of no corners at all
    high = _write(tmp_path / "h.obj", [("plate", (v, f, None)), ("dust", (degenerate, np.array([[0, 1, 2]]), None))])
    with pytest.raises(MeshError, match="--split objects: object 'dust' has no faces"):
        bake(load_mesh(high), settings=BakeSettings(size=32, faces=4, split="objects"))
