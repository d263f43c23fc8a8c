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
    high = _write(tmp_path / "high.obj", [
        ("A_high", (*_grid(lambda x, y: -0.1 + SLOPE * x), None)),
        ("b_HI", (*_grid(lambda x, y: 0.04 + SLOPE * y), None)),
    ])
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
    result = bake(h, low=load_mesh(low), settings=BakeSettings(size=64, max_distance=0.15, allow_misses=True, match="names"))
    a, b = _share_right(result, 64)
    assert a > 0.999 and b > 0.999


def test_single_objects_pair_and_named_ones_do_not():
    from toonbake.groups import base_name, match_names

    assert base_name("Rock_LOW") == base_name("rock_high") == base_name("rock") == "rock"
    assert [p.tolist() for p in match_names(("",), ("",))] == [[0]]
    with pytest.raises(MeshError, match="low 'x'"):
        match_names(("x",), ("",))
