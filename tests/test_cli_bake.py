import json

import numpy as np
import pytest
from conftest import assert_same_outputs, files_in

from toonbake.imageio import read_image
from toonbake.meshio import load_mesh
from toonbake.outputs import file_sha256

OUTPUTS = ["relief.bake.json", "relief.low.obj", "relief.normals.exr", "relief.normals.png"]


def bake_relief(run, mesh_dir, out, *extra):
    return run(
        "bake",
        mesh_dir / "relief.obj",
        "--low",
        mesh_dir / "quad.obj",
        "--size",
        32,
        "--max-distance",
        0.2,
        "--out-dir",
        out,
        "-q",
        *extra,
    )


def test_bake_writes_the_four_outputs_consistently(run, mesh_dir, tmp_path):
    r = bake_relief(run, mesh_dir, tmp_path)
    assert r.code == 0, r.err
    assert r.out == "" and r.err == ""  # --quiet, and nothing on stdout
    assert files_in(tmp_path) == OUTPUTS
    exr = read_image(tmp_path / "relief.normals.exr")
    png = read_image(tmp_path / "relief.normals.png")
    assert exr.pixels.shape == png.pixels.shape == (32, 32, 4)
    assert exr.attributes["toonbake:kind"] == "atlas"
    assert png.bits == 16
    # The 16-bit PNG holds the same map, quantised to 1/65535.
    assert np.abs(exr.pixels - png.pixels).max() <= 0.5 / 65535 + 1e-7
    report = json.loads((tmp_path / "relief.bake.json").read_text())
    assert report["inputs"]["high"]["sha256"] == file_sha256(mesh_dir / "relief.obj")
    assert report["faces"] == {"high": 2 * 96 * 96, "low": 2}
    t = report["texels"]
    assert t["total"] == 32 * 32 == t["covered"] == int(exr.pixels[..., 3].sum())
    assert report["samples"]["total"] == t["covered"] * report["samples"]["per_texel"]
    assert report["rays"]["cast"] == 2 * report["samples"]["total"]
    assert report["rays"]["missed"] == report["samples"]["missed"] == 0
    assert {"rays", "raster", "padding", "write", "total", "load_high"} <= set(report["seconds"])
    # The low mesh is the given one, UVs exactly kept.
    low, given = load_mesh(tmp_path / "relief.low.obj"), load_mesh(mesh_dir / "quad.obj")
    assert np.array_equal(low.uvs, given.uvs) and np.array_equal(low.vertices, given.vertices)


def test_texel_position_matches_its_uv(run, mesh_dir, tmp_path):
    # A normal that varies with x only: the map's columns must follow u.
    from toonbake import procedural
    from toonbake.meshio import write_obj

    ramp = procedural.heightfield(lambda x, y: 0.02 * np.sin(3 * x), lambda x, y: (0.06 * np.cos(3 * x), 0 * y), 64)
    write_obj(tmp_path / "ramp.obj", ramp)
    r = run(
        "bake",
        tmp_path / "ramp.obj",
        "--low",
        mesh_dir / "quad.obj",
        "--size",
        16,
        "--max-distance",
        0.2,
        "--out-dir",
        tmp_path / "o",
        "-q",
    )
    assert r.code == 0, r.err
    n = read_image(tmp_path / "o" / "ramp.normals.exr").pixels[..., :3] * 2 - 1
    u = (np.arange(16) + 0.5) / 16
    expected_x = -0.06 * np.cos(3 * u) / np.sqrt(1 + (0.06 * np.cos(3 * u)) ** 2)
    assert np.abs(n[:, :, 0] - expected_x[None, :]).max() < 2e-3  # rows identical, columns follow u
    assert np.abs(n[:, :, 1]).max() < 1e-5


def test_two_runs_give_byte_identical_outputs(run, mesh_dir, tmp_path):
    for d in ("a", "b"):
        r = run(
            "bake",
            mesh_dir / "relief.obj",
            "--faces",
            300,
            "--size",
            32,
            "--samples",
            4,
            "--out-dir",
            tmp_path / d,
            "-q",
            "--allow-misses",
        )
        assert r.code == 0, r.err
    assert_same_outputs(tmp_path / "a", tmp_path / "b", OUTPUTS)


def test_print_outputs_and_depfile(run, mesh_dir, tmp_path):
    r = run("bake", mesh_dir / "relief.obj", "--out-dir", tmp_path / "x", "--name", "rock", "--print-outputs")
    assert r.code == 0
    assert r.out.splitlines() == [
        str(tmp_path / "x" / f"rock.{s}") for s in ("normals.exr", "normals.png", "low.obj", "bake.json")
    ]
    assert not (tmp_path / "x").exists()
    dep = tmp_path / "rock.d"
    r = bake_relief(run, mesh_dir, tmp_path / "o", "--depfile", dep, "--name", "rock")
    assert r.code == 0, r.err
    o = tmp_path / "o"
    assert dep.read_text() == (
        f"{o}/rock.normals.exr {o}/rock.normals.png {o}/rock.low.obj {o}/rock.bake.json: \\\n"
        f" {mesh_dir}/relief.obj \\\n {mesh_dir}/quad.obj\n\n{mesh_dir}/relief.obj:\n\n{mesh_dir}/quad.obj:\n"
    )


def test_miss_mask(run, mesh_dir, tmp_path):
    r = bake_relief(run, mesh_dir, tmp_path, "--miss-mask", tmp_path / "miss.png")
    assert r.code == 0, r.err
    mask = read_image(tmp_path / "miss.png")
    assert mask.pixels.shape == (32, 32, 1) and mask.pixels.max() == 0


BAD = [
    (["bake", "missing.obj"], 1, "missing.obj: no such file"),
    (["bake", "{empty}"], 1, "file is empty"),
    (["bake", "{garbage}"], 1, "no mesh found"),
    (["bake", "{nan}"], 1, "non-finite vertex"),
    (["bake", "{points}"], 1, "no faces"),
    (["bake", "{flat}"], 1, "zero total area"),
    (["bake", "{truncated}"], 1, "cannot read mesh"),
    (["bake", "{broken_fbx}"], 1, "broken.fbx: cannot read mesh"),
    (["bake", "{relief}", "--low", "{broken_fbx}"], 1, "broken.fbx: cannot read mesh"),
    (["bake", "{relief}", "--size", "0"], 2, "--size"),
    (["bake", "{relief}", "--size", "-5"], 2, "--size"),
    (["bake", "{relief}", "--faces", "0"], 2, "--faces"),
    (["bake", "{relief}", "--faces", "99999999"], 2, "--faces"),
    (["bake", "{relief}", "--faces", "10", "--ratio", "0.5"], 2, "--faces"),
    (["bake", "{relief}", "--max-distance", "-1"], 2, "--max-distance"),
    (["bake", "{relief}", "--size", "40000"], 1, "--max-memory"),
    (["bake", "{relief}", "--low", "nope.obj"], 1, "nope.obj: no such file"),
    (["bake", "{relief}", "--low", "{quad}", "--cage", "{sphere}"], 1, "--cage"),
    (["bake", "{relief}", "--low", "{quad}", "--faces", "10"], 2, "--low"),
    (["bake", "{relief}", "--low", "{quad}", "--max-distance", "0.001"], 1, "--max-miss"),
    (["bake", "{relief}", "--bogus"], 2, "--bogus"),
]


@pytest.fixture
def bad_files(tmp_path, mesh_dir):
    files = {
        "empty": "",
        "garbage": "hello\nthis is not a mesh\n",
        "nan": "v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n",
        "points": "v 0 0 0\nv 1 0 0\nv 0 1 0\n",
        "flat": "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
    }
    paths = {}
    for name, text in files.items():
        p = tmp_path / f"{name}.obj"
        p.write_text(text)
        paths[name] = str(p)
    ply = tmp_path / "truncated.ply"
    ply.write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\nproperty float z\nelement face 50\nproperty list uchar int vertex_indices\nend_header\n"
        + b"\0" * 40
    )
    paths["truncated"] = str(ply)
    fbx = tmp_path / "broken.fbx"  # a binary FBX header, then nothing that parses
    fbx.write_bytes(b"Kaydara FBX Binary  \x00\x1a\x00\xe8\x1c\x00\x00" + b"\xff" * 40)
    paths["broken_fbx"] = str(fbx)
    for name in ("relief", "quad", "sphere"):
        paths[name] = str(mesh_dir / f"{name}.obj")
    return paths


@pytest.mark.parametrize("args,code,message", BAD, ids=[" ".join(a[1:]) for a, _, _ in BAD])
def test_bad_input_one_line_error_and_nothing_written(run, bad_files, tmp_path, args, code, message):
    out = tmp_path / "out"
    out.mkdir()
    (out / "relief.normals.exr").write_bytes(b"old")  # an earlier output must survive
    args = [a.format(**bad_files) for a in args] + ["--out-dir", str(out)]
    r = run(*args)
    assert r.code == code, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("toonbake: error: "), r.err
    assert message in lines[0]
    assert "Traceback" not in r.err
    assert files_in(out) == ["relief.normals.exr"]
    assert (out / "relief.normals.exr").read_bytes() == b"old"


def test_interrupt_leaves_no_output(run, mesh_dir, tmp_path, monkeypatch):
    import toonbake.meshio as meshio

    real = meshio.write_obj

    def interrupted(*a, **k):
        real(*a, **k)
        raise KeyboardInterrupt

    monkeypatch.setattr(meshio, "write_obj", interrupted)
    r = bake_relief(run, mesh_dir, tmp_path)
    assert r.code == 130 and "interrupted" in r.err
    assert files_in(tmp_path) == []


def test_debug_shows_the_traceback(run, tmp_path):
    r = run("--debug", "bake", tmp_path / "missing.obj")
    assert r.code == 1 and "Traceback" in r.err and r.err.strip().endswith("no such file")


def test_version_and_help(run):
    from toonbake import __version__

    r = run("--version")
    assert r.code == 0 and r.out.strip() == f"toonbake {__version__}"
    r = run("bake", "--help")
    assert r.code == 0 and "--max-distance" in r.out


def test_normals_facing_into_the_low_surface_are_counted_and_warned_about(run, tmp_path):
    from toonbake import procedural
    from toonbake.meshio import write_obj

    sphere = procedural.icosphere(3)
    write_obj(tmp_path / "inside.obj", sphere.replace(normals=-sphere.normals))  # every normal faces in
    args = ("bake", tmp_path / "inside.obj", "--faces", 300, "--size", 128)
    r = run(*args, "--out-dir", tmp_path / "a")
    assert r.code == 0, r.err
    warnings = [line for line in r.err.splitlines() if line.startswith("toonbake: warning: ")]
    assert len(warnings) == 1 and "facing into the low surface" in warnings[0], r.err
    report = json.loads((tmp_path / "a" / "inside.bake.json").read_text())
    assert report["texels"]["backfacing"] == report["texels"]["covered"] > 0
    assert report["samples"]["wrong_side"] == report["samples"]["total"]
    r = run(*args, "--out-dir", tmp_path / "b", "-q")
    assert r.code == 0 and r.err == ""


def test_exr_half_writes_half_floats_of_the_same_map(run, mesh_dir, tmp_path):
    assert bake_relief(run, mesh_dir, tmp_path / "f").code == 0
    r = bake_relief(run, mesh_dir, tmp_path / "h", "--exr-half")
    assert r.code == 0, r.err
    full, half = read_image(tmp_path / "f" / "relief.normals.exr"), read_image(tmp_path / "h" / "relief.normals.exr")
    assert full.bits == 32 and half.bits == 16
    assert np.abs(half.pixels - full.pixels).max() <= 2.0**-11  # values in [0, 1]: half's rounding
    # The PNG does not change.
    assert (tmp_path / "f" / "relief.normals.png").read_bytes() == (tmp_path / "h" / "relief.normals.png").read_bytes()
    assert json.loads((tmp_path / "h" / "relief.bake.json").read_text())["options"]["exr"] == "half"


def test_decimator_meshoptimizer_bakes_the_automatic_path(run, mesh_dir, tmp_path):
    pytest.importorskip("meshoptimizer")
    r = run(
        "bake",
        mesh_dir / "relief.obj",
        "--faces",
        300,
        "--decimator",
        "meshoptimizer",
        "--size",
        32,
        "--out-dir",
        tmp_path,
        "-q",
        "--allow-misses",
    )
    assert r.code == 0, r.err
    report = json.loads((tmp_path / "relief.bake.json").read_text())
    assert report["options"]["decimator"] == "meshoptimizer"
    assert abs(report["faces"]["low"] - 300) <= 6
    # meshoptimizer keeps a subset of the input vertices: every low vertex is a high one.
    low, high = load_mesh(tmp_path / "relief.low.obj"), load_mesh(mesh_dir / "relief.obj")
    high_rows = {tuple(v) for v in high.vertices.tolist()}
    assert all(tuple(v) in high_rows for v in low.vertices.tolist())
    r = run("bake", mesh_dir / "relief.obj", "--decimator", "nope", "--out-dir", tmp_path / "x")
    assert r.code == 2 and "--decimator" in r.err


def test_low_rasterised_beside_the_high_meshs_load_bakes_the_same(run, tmp_path, monkeypatch):
    """From EARLY_LOW_BYTES of HIGH on, --low is loaded and rasterised in a
    forked process while this one loads HIGH: the outputs are the same bytes
    as rasterising it in the bake, and a --low that cannot be read is still
    one line naming it, with nothing written and no process left behind."""
    import multiprocessing

    import toonbake_cli.bake as cli_bake
    from toonbake import procedural
    from toonbake.meshio import write_obj

    high = tmp_path / "rock.obj"
    write_obj(high, procedural.noisy_rock(12))
    made = tmp_path / "made"
    assert run("bake", high, "--faces", 400, "--size", 64, "--out-dir", made, "-q").code == 0
    low = made / "rock.low.obj"
    outputs = {}
    for name, threshold in (("inline", 1 << 62), ("beside", 0)):
        monkeypatch.setattr(cli_bake, "EARLY_LOW_BYTES", threshold)
        out = tmp_path / name
        r = run("bake", high, "--low", low, "--size", 64, "--out-dir", out, "-q")
        assert r.code == 0, r.err
        outputs[name] = out
        seconds = json.loads((out / "rock.bake.json").read_text())["seconds"]
        assert ("low_beside" in seconds) == (name == "beside")
    assert_same_outputs(
        outputs["inline"], outputs["beside"], ["rock.normals.exr", "rock.normals.png", "rock.bake.json"]
    )
    junk = tmp_path / "junk.obj"
    junk.write_text("this is not a mesh\n")
    bad = tmp_path / "bad"
    r = run("bake", high, "--low", junk, "--size", 64, "--out-dir", bad, "-q")
    assert r.code == 1 and r.err.count("\n") == 1 and r.err.startswith("toonbake: error: ") and "junk.obj" in r.err
    assert not bad.exists() or files_in(bad) == []
    assert multiprocessing.active_children() == []
