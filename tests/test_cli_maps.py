"""``toonbake bake --maps`` and ``toonbake shade --curvature``."""

import json

import numpy as np
import pytest
from conftest import assert_same_outputs, files_in

from toonbake.imageio import read_image
from toonbake.meshio import load_mesh
from toonbake.tangent import read_tangents, vertex_tangents

ALL = "normals,tangent,ao,curvature,height,position,misses,distance"
FILES = [
    "relief.ao.exr", "relief.ao.png", "relief.bake.json", "relief.curvature.exr", "relief.curvature.png",
    "relief.distance.exr", "relief.distance.png", "relief.height.exr", "relief.height.png", "relief.low.obj",
    "relief.low.tangents.txt", "relief.misses.exr", "relief.misses.png", "relief.normals.exr", "relief.normals.png",
    "relief.position.exr", "relief.tangent.exr", "relief.tangent.png",
]  # fmt: skip


def bake_maps(run, mesh_dir, out, *extra, maps=ALL):
    rays = ["--ao-rays", 16] if "ao" in maps.split(",") else []
    return run("bake", mesh_dir / "relief.obj", "--low", mesh_dir / "quad.obj", "--size", 32, "--max-distance", 0.2,
               "--out-dir", out, "-q", "--maps", maps, *rays, *extra)  # fmt: skip


@pytest.fixture(scope="module")
def baked(tmp_path_factory, mesh_dir):
    from toonbake_cli.main import main

    out = tmp_path_factory.mktemp("maps")
    try:
        main(["bake", str(mesh_dir / "relief.obj"), "--low", str(mesh_dir / "quad.obj"), "--size", "32", "--max-distance", "0.2",
              "--out-dir", str(out), "-q", "--maps", ALL, "--ao-rays", "16"])  # fmt: skip
    except SystemExit as exc:
        assert exc.code in (0, None)
    return out


def test_every_map_is_written_as_exr_and_16_bit_png(baked):
    assert files_in(baked) == FILES
    channels = {
        "normals": 4,
        "tangent": 4,
        "ao": 1,
        "curvature": 1,
        "height": 1,
        "position": 4,
        "misses": 1,
        "distance": 1,
    }
    for name, c in channels.items():
        exr = read_image(baked / f"relief.{name}.exr")
        assert exr.pixels.shape == (32, 32, c) and exr.bits == 32, name
        assert exr.attributes["toonbake:kind"] == "atlas"
        if name == "position":
            continue
        png = read_image(baked / f"relief.{name}.png")
        assert png.bits == 16, name
        if name in ("misses", "distance"):
            assert png.pixels.shape == (32, 32, 3)  # colour-coded
        elif name == "height":
            scale = float(exr.attributes["toonbake:height_scale"])
            assert np.abs(png.pixels - (0.5 + exr.pixels / (2 * scale))).max() <= 0.5 / 65535 + 1e-7
        else:
            assert np.abs(png.pixels - exr.pixels).max() <= 0.5 / 65535 + 1e-7, name


def test_report_records_the_maps(baked):
    report = json.loads((baked / "relief.bake.json").read_text())
    assert report["maps"] == ALL.split(",") and report["options"]["maps"] == ALL.split(",")
    info = report["map_info"]
    height = read_image(baked / "relief.height.exr").pixels
    assert info["height"]["min"] == pytest.approx(float(height.min())) and info["height"]["max"] == pytest.approx(
        float(height.max())
    )
    assert info["tangent"] == {"basis": "MikkTSpace", "green": "up"}
    assert info["ao"]["rays"] == 16 and report["ao"]["rays_cast"] == 16 * report["samples"]["total"]
    assert info["curvature"]["radius"] > 0
    assert {"map_tangent", "map_ao", "map_curvature", "map_height", "map_position", "tangents", "curvature"} <= set(
        report["seconds"]
    )
    assert set(report["outputs"]) == {f.split(".", 1)[1] for f in FILES}
    exr = read_image(baked / "relief.curvature.exr")
    assert float(exr.attributes["toonbake:curvature_radius"]) == info["curvature"]["radius"]


def test_tangents_companion_is_the_low_meshs_mikktspace(baked):
    low = load_mesh(baked / "relief.low.obj")
    assert np.array_equal(read_tangents(baked / "relief.low.tangents.txt"), vertex_tangents(low))


def test_outputs_are_byte_identical_between_runs(run, mesh_dir, tmp_path):
    for d in ("a", "b"):
        r = bake_maps(run, mesh_dir, tmp_path / d)
        assert r.code == 0, r.err
    assert_same_outputs(tmp_path / "a", tmp_path / "b", FILES)


def test_print_outputs_lists_the_maps_and_the_depfile_names_them(run, mesh_dir, tmp_path):
    r = run(
        "bake", mesh_dir / "relief.obj", "--out-dir", tmp_path / "x", "--maps", "ao,position,normals", "--print-outputs"
    )
    assert r.code == 0
    stem = tmp_path / "x" / "relief"
    assert r.out.splitlines() == [
        f"{stem}.{s}"
        for s in ("normals.exr", "normals.png", "ao.exr", "ao.png", "position.exr", "low.obj", "bake.json")
    ]
    r = bake_maps(run, mesh_dir, tmp_path / "o", "--depfile", tmp_path / "d.d", maps="height,tangent")
    assert r.code == 0, r.err
    targets = (tmp_path / "d.d").read_text().split(":")[0].split()
    assert [t.rsplit("/", 1)[1] for t in targets] == [
        "relief.tangent.exr", "relief.tangent.png", "relief.height.exr", "relief.height.png",
        "relief.low.obj", "relief.low.tangents.txt", "relief.bake.json",
    ]  # fmt: skip
    assert not (tmp_path / "o" / "relief.normals.exr").exists()  # not asked for


def test_green_down_flips_the_tangent_maps_green(run, mesh_dir, tmp_path, baked):
    r = bake_maps(run, mesh_dir, tmp_path, "--green", "down", maps="tangent")
    assert r.code == 0, r.err
    up = read_image(baked / "relief.tangent.exr").pixels
    down = read_image(tmp_path / "relief.tangent.exr").pixels
    assert np.abs(down[..., 1] - (1 - up[..., 1])).max() < 1e-6
    assert np.array_equal(down[..., [0, 2, 3]], up[..., [0, 2, 3]])


def test_stderr_summary_names_the_maps_and_ao_throughput(run, mesh_dir, tmp_path):
    r = run(
        "bake",
        mesh_dir / "relief.obj",
        "--low",
        mesh_dir / "quad.obj",
        "--size",
        16,
        "--max-distance",
        0.2,
        "--out-dir",
        tmp_path,
        "--maps",
        "ao,height",
    )
    assert r.code == 0 and r.out == ""
    assert "maps ao,height" in r.err and "Mrays/s" in r.err and "relief.ao.exr" in r.err


BAD = [
    (["--maps", "normals,bump"], 2, "unknown map 'bump'"),
    (["--maps", ","], 2, "names no map"),
    (["--maps", "ao", "--ao-rays", "0"], 2, "--ao-rays"),
    (["--maps", "ao", "--ao-rays", "-4"], 2, "--ao-rays"),
    (["--maps", "ao", "--ao-distance", "0"], 2, "--ao-distance"),
    (["--ao-rays", "32"], 2, "--ao-rays: applies to the ao map"),
    (["--ao-distance", "5%"], 2, "--ao-distance: applies to the ao map"),
    (["--green", "down"], 2, "--green: applies to the tangent map"),
    (["--curvature-radius", "0.1"], 2, "--curvature-radius: applies to the curvature map"),
    (["--maps", "curvature", "--curvature-radius", "-1"], 2, "--curvature-radius"),
    (["--maps", "tangent", "--green", "left"], 2, "--green"),
]


@pytest.mark.parametrize("args,code,message", BAD, ids=[" ".join(a) for a, _, _ in BAD])
def test_bad_map_options_one_line_error_and_nothing_written(run, mesh_dir, tmp_path, args, code, message):
    out = tmp_path / "out"
    r = run(
        "bake",
        mesh_dir / "relief.obj",
        "--low",
        mesh_dir / "quad.obj",
        "--size",
        8,
        "--max-distance",
        0.2,
        "--out-dir",
        out,
        *args,
    )
    assert r.code == code, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("toonbake: error: ") and message in lines[0], r.err
    assert not out.exists() or files_in(out) == []


def test_a_failed_map_bake_writes_nothing(run, mesh_dir, tmp_path):
    (tmp_path / "relief.ao.png").write_bytes(b"old")
    r = bake_maps(run, mesh_dir, tmp_path, "--max-distance", "0.001", maps="ao")
    assert r.code == 1 and "--max-miss" in r.err
    assert files_in(tmp_path) == ["relief.ao.png"] and (tmp_path / "relief.ao.png").read_bytes() == b"old"


# --- shade --curvature ------------------------------------------------------------------


def test_shade_draws_crease_lines_from_the_curvature_map(run, baked, tmp_path):
    normals, curvature = baked / "relief.normals.png", baked / "relief.curvature.png"
    plain, lined, only = (tmp_path / f"{n}.png" for n in ("plain", "lined", "only"))
    assert run("shade", normals, "-o", plain, "-q").code == 0
    r = run(
        "shade",
        normals,
        "-o",
        lined,
        "-q",
        "--curvature",
        curvature,
        "--curvature-threshold",
        0.6,
        "--depfile",
        tmp_path / "s.d",
    )
    assert r.code == 0, r.err
    assert str(curvature) in (tmp_path / "s.d").read_text()
    assert (
        run(
            "shade",
            normals,
            "-o",
            only,
            "-q",
            "--no-edges",
            "--curvature",
            baked / "relief.curvature.exr",
            "--curvature-threshold",
            0.6,
        ).code
        == 0
    )
    c = read_image(curvature).pixels[..., 0]
    lines = np.abs(2 * c - 1) > 0.6
    assert lines.any() and not lines.all()
    p, q, o = (read_image(x).pixels[..., :3] for x in (plain, lined, only))
    dark = q.sum(axis=2) == 0
    assert np.all(dark[lines])  # C' = C x 0 on every crease texel
    assert np.array_equal(q[~lines & (p.sum(axis=2) > 0)], p[~lines & (p.sum(axis=2) > 0)])
    assert np.array_equal(o.sum(axis=2) == 0, lines)


@pytest.mark.parametrize(
    "args,message",
    [
        (["--curvature-threshold", "0.3"], "--curvature-threshold: applies to --curvature"),
        (["--curvature", "{curvature}", "--curvature-threshold", "1"], "--curvature-threshold"),
        (["--curvature", "missing.png"], "missing.png: no such file"),
        (["--curvature", "{small}"], "curvature map is 4 x 4"),
        (["--curvature", "{curvature}", "-o", "{curvature}"], "is the --curvature map"),
    ],
)
def test_shade_curvature_bad_input(run, baked, tmp_path, args, message):
    from toonbake.imageio import write_image

    small = tmp_path / "small.png"
    write_image(small, np.zeros((4, 4, 1), np.float32), dtype="uint16")
    names = {"curvature": str(baked / "relief.curvature.png"), "small": str(small)}
    args = [a.format(**names) for a in args]
    out = [] if "-o" in args else ["-o", str(tmp_path / "out.png")]
    r = run("shade", baked / "relief.normals.png", *out, *args)
    assert r.code in (1, 2), r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.err
    assert not (tmp_path / "out.png").exists()
