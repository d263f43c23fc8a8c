"""``toonbake preview`` end to end: files, live shading equals `shade`, the
similarity figure, turntables, contact sheets, determinism, bad input."""

import json

import numpy as np
import pytest
from conftest import cli, files_in

from toonbake import animation, procedural
from toonbake.imageio import read_image
from toonbake.meshio import Mesh, write_obj


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """A sphere baked onto 500 faces, and two toon atlases of it."""
    d = tmp_path_factory.mktemp("preview-inputs")
    write_obj(d / "ball.obj", procedural.icosphere(4))
    cli("bake", d / "ball.obj", "--faces", 500, "--size", 128, "--out-dir", d, "-q")
    cli("shade", d / "ball.normals.png", "-o", d / "ball.three-tone.png", "--ramp", "three-tone", "-q")
    cli("shade", d / "ball.normals.png", "-o", d / "ball.cool-warm.png", "--ramp", "cool-warm", "-q")
    return d


def test_texture_preview_writes_the_image_and_a_sidecar(run, baked, tmp_path):
    out = tmp_path / "ball.preview.png"
    r = run("preview", baked / "ball.low.obj", "--texture", baked / "ball.three-tone.png", "-o", out, "--size", "40x30")
    assert r.code == 0, r.err
    assert r.out == "" and r.err.startswith("toonbake: wrote") and r.err.count("\n") == 1
    assert files_in(tmp_path) == ["ball.preview.json", "ball.preview.png"]
    image = read_image(out)
    assert image.bits == 8 and image.pixels.shape == (30, 40, 4)
    assert image.attributes["oiio:ColorSpace"] == "srgb_rec709_scene"
    alpha = image.pixels[..., 3]
    assert alpha[15, 20] == 1 and alpha[0, 0] == 0  # transparent background
    report = json.loads((tmp_path / "ball.preview.json").read_text())
    assert report["kind"] == "preview" and report["image"]["low"] == "texture"
    assert report["inputs"]["textures"][0]["path"] == str(baked / "ball.three-tone.png")
    (frame,) = report["frames"]
    assert (
        frame["file"] == "ball.preview.png"
        and frame["camera"]["azimuth"] == 30.0
        and frame["camera"]["elevation"] == 20.0
    )
    assert "compare" not in report


def test_live_shading_equals_a_preview_of_shades_output(run, baked, tmp_path):
    """--normal-map with shade options == --texture of what `shade` wrote
    with the same options (up to that 8-bit file's rounding)."""
    options = ["--ramp", "three-tone", "--edge-threshold", "0.01", "--edge-width", "1", "--light", "-0.5,0.4,1"]
    assert run("shade", baked / "ball.normals.png", "-o", tmp_path / "toon.png", *options).code == 0
    common = [
        baked / "ball.low.obj",
        "--size",
        "64x48",
        "--view",
        "200,-10",
        "--projection",
        "perspective",
        "--shading",
        "atlas",
        "-q",
    ]
    assert (
        run("preview", *common, "--normal-map", baked / "ball.normals.png", *options, "-o", tmp_path / "live.png").code
        == 0
    )
    assert run("preview", *common, "--texture", tmp_path / "toon.png", "-o", tmp_path / "file.png").code == 0
    live = read_image(tmp_path / "live.png").pixels
    textured = read_image(tmp_path / "file.png").pixels
    assert np.abs(live - textured).max() <= 1.5 / 255
    assert np.array_equal(live[..., 3], textured[..., 3])


def test_compare_reports_the_figure_on_stderr_and_in_the_sidecar(run, baked, tmp_path):
    out = tmp_path / "cmp.png"
    r = run(
        "preview",
        baked / "ball.low.obj",
        "--normal-map",
        baked / "ball.normals.png",
        "--compare",
        baked / "ball.obj",
        "-o",
        out,
        "--size",
        "64x64",
        "--difference",
        tmp_path / "diff.png",
    )
    assert r.code == 0, r.err
    lines = r.err.splitlines()
    assert len(lines) == 2 and "normals differ from" in lines[1] and "(normal map)" in lines[1]
    report = json.loads((tmp_path / "cmp.json").read_text())
    figure = report["compare"]
    assert figure["low_normals"] == "normal map" and figure["pixels"] > 1500
    assert 0 < figure["mean_deg"] < 0.6  # the sphere: near zero
    assert f"{figure['mean_deg']:.3f} deg" in lines[1]
    assert report["frames"][0]["compare"] == {
        k: figure[k] for k in ("pixels", "mean_deg", "median_deg", "p95_deg", "max_deg")
    }
    assert read_image(out).pixels.shape == (64, 128, 4)  # low | high
    assert read_image(tmp_path / "diff.png").pixels.shape == (64, 64, 4)

    r = run(
        "preview",
        baked / "ball.low.obj",
        "--compare",
        baked / "ball.obj",
        "-o",
        tmp_path / "bare.png",
        "--size",
        "64x64",
        "-q",
    )
    assert r.code == 0 and r.err == ""
    bare = json.loads((tmp_path / "bare.json").read_text())["compare"]
    assert bare["low_normals"].startswith("low mesh normals") and bare["mean_deg"] > 2 * figure["mean_deg"]


def test_turntable_frames_sheet_and_apng(run, baked, tmp_path):
    from PIL import Image

    pattern = tmp_path / "spin" / "ball.%03d.png"
    r = run(
        "preview",
        baked / "ball.low.obj",
        "--texture",
        baked / "ball.cool-warm.png",
        "-o",
        pattern,
        "--turntable",
        6,
        "--size",
        "24x20",
        "--sheet",
        tmp_path / "sheet.png",
        "--columns",
        3,
        "--apng",
        tmp_path / "spin.apng",
        "--background",
        "#336699",
        "-q",
    )
    assert r.code == 0, r.err
    assert files_in(tmp_path / "spin") == [f"ball.{k:03d}.png" for k in range(6)] + ["ball.preview.json"]
    report = json.loads((tmp_path / "spin" / "ball.preview.json").read_text())
    assert [f["camera"]["azimuth"] for f in report["frames"]] == [30.0 + 60.0 * k for k in range(6)]
    assert [f["file"] for f in report["frames"]] == [f"ball.{k:03d}.png" for k in range(6)]
    assert report["turntable"] == {"count": 6, "azimuth": 30.0, "elevation": 20.0}
    frame = read_image(tmp_path / "spin" / "ball.002.png").pixels
    assert frame.shape == (20, 24, 4) and np.all(frame[..., 3] == 1)  # opaque background
    np.testing.assert_allclose(frame[0, 0, :3], [0x33 / 255, 0x66 / 255, 0x99 / 255], atol=1e-6)
    assert read_image(tmp_path / "sheet.png").pixels.shape == (2 * 20, 3 * 24, 4)
    with Image.open(tmp_path / "spin.apng") as apng:
        assert apng.n_frames == 6 and apng.size == (24, 20)


def test_view_space_light_follows_the_camera(run, baked, tmp_path):
    """A headlight (0,0,1 in the camera's frame): every turntable frame
    shows the same lit centre; an object-space light does not."""
    args = [
        baked / "ball.low.obj",
        "--normal-map",
        baked / "ball.normals.png",
        "--turntable",
        4,
        "--size",
        "32x32",
        "--ramp",
        "cool-warm",
        "--no-edges",
        "-q",
    ]
    assert run("preview", *args, "--light", "0,0,1", "--light-space", "view", "-o", tmp_path / "head.%d.png").code == 0
    assert run("preview", *args, "--light", "0,0,1", "-o", tmp_path / "fixed.%d.png").code == 0
    head = [read_image(tmp_path / f"head.{k}.png").pixels[16, 16] for k in range(4)]
    fixed = [read_image(tmp_path / f"fixed.{k}.png").pixels[16, 16] for k in range(4)]
    assert max(np.abs(h - head[0]).max() for h in head) <= 2 / 255
    assert max(np.abs(f - fixed[0]).max() for f in fixed) > 0.1
    for frame in json.loads((tmp_path / "head.preview.json").read_text())["frames"]:
        assert frame["light"] == pytest.approx(frame["camera"]["direction"], abs=1e-12)  # the headlight in object space


def test_contact_sheet_has_a_labelled_cell_per_variant(run, baked, tmp_path):
    r = run(
        "preview",
        baked / "ball.low.obj",
        "-o",
        tmp_path / "p.png",
        "--size",
        "48x32",
        "-q",
        "--normal-map",
        baked / "ball.normals.png",
        "--compare",
        baked / "ball.obj",
        "--texture",
        baked / "ball.three-tone.png",
        "--texture",
        baked / "ball.cool-warm.png",
        "--contact-sheet",
        tmp_path / "sheet.png",
    )
    assert r.code == 0, r.err
    sheet = read_image(tmp_path / "sheet.png").pixels
    cell = 32 + animation.LABEL_HEIGHT
    assert sheet.shape == (2 * cell, 2 * 48, 4)  # high, low + map, two toons: 2 x 2
    report = json.loads((tmp_path / "p.json").read_text())
    assert report["previews"]["contact_sheet_panels"] == [
        "high: ball.obj",
        "low + normal map (two-tone)",
        "ball.three-tone.png",
        "ball.cool-warm.png",
    ]
    strip = sheet[: animation.LABEL_HEIGHT, :48]
    assert np.all(strip[..., 3] == 1) and (strip[..., 0] < 0.5).any()  # a label is drawn
    r = run(
        "preview",
        baked / "ball.low.obj",
        "-o",
        tmp_path / "q.png",
        "--size",
        "16",
        "--columns",
        1,
        "-q",
        "--texture",
        baked / "ball.three-tone.png",
        "--texture",
        baked / "ball.cool-warm.png",
        "--contact-sheet",
        tmp_path / "col.png",
    )
    assert r.code == 0, r.err
    assert read_image(tmp_path / "col.png").pixels.shape == (2 * (16 + animation.LABEL_HEIGHT), 16, 4)


def test_two_runs_are_byte_identical(run, baked, tmp_path):
    args = [
        baked / "ball.low.obj",
        "--normal-map",
        baked / "ball.normals.png",
        "--compare",
        baked / "ball.obj",
        "--size",
        "40x32",
        "--samples",
        4,
        "--turntable",
        3,
        "--sheet",
        "SHEET",
        "--contact-sheet",
        "CONTACT",
        "-q",
    ]
    outputs = []
    for k in range(2):
        folder = tmp_path / f"run{k}"
        resolved = [
            str(a).replace("SHEET", str(folder / "sheet.png")).replace("CONTACT", str(folder / "contact.png"))
            for a in args
        ]
        assert run("preview", *resolved, "-o", folder / "f.%02d.png").code == 0
        outputs.append({name: (folder / name).read_bytes() for name in files_in(folder)})
    assert outputs[0].keys() == outputs[1].keys() and len(outputs[0]) == 6
    assert outputs[0] == outputs[1]


def test_print_outputs_and_depfile(run, baked, tmp_path):
    args = [
        baked / "ball.low.obj",
        "--normal-map",
        baked / "ball.normals.png",
        "--texture",
        baked / "ball.three-tone.png",
        "--compare",
        baked / "ball.obj",
        "-o",
        tmp_path / "t.%d.png",
        "--turntable",
        2,
        "--apng",
        tmp_path / "t.apng",
        "--contact-sheet",
        tmp_path / "c.png",
        "--depfile",
        tmp_path / "t.d",
        "--size",
        "16",
    ]
    r = run("preview", *args, "--print-outputs")
    listed = [str(tmp_path / n) for n in ("t.0.png", "t.1.png", "t.preview.json", "t.apng", "c.png", "t.d")]
    assert r.code == 0 and r.out.splitlines() == listed
    assert files_in(tmp_path) == []
    assert run("preview", *args, "-q").code == 0
    assert files_in(tmp_path) == sorted(p.rsplit("/", 1)[1] for p in listed)
    depfile = (tmp_path / "t.d").read_text()
    target_line = depfile.splitlines()[0]
    for name in listed[:-1]:
        assert name in target_line
    for name in ("ball.low.obj", "ball.normals.png", "ball.three-tone.png", "ball.obj"):
        assert f" {baked / name}" in depfile


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["--size", "12x"], 2, "--size"),
        (["--size", "0x10"], 2, "--size"),
        (["--view", "sideways"], 2, "--view"),
        (["--turntable", "0"], 2, "--turntable"),
        (["-o", "OUT/p.jpg"], 2, "unknown output extension '.jpg'"),
        (["-o", "OUT/p.%04d.png"], 2, "--turntable"),
        (["--turntable", "3"], 2, "frame field"),
        (["--sheet", "OUT/s.png"], 2, "--sheet: needs --turntable"),
        (["--difference", "OUT/d.png"], 2, "--difference: needs --compare"),
        (["--contact-sheet", "OUT/c.jpg"], 2, "--contact-sheet"),
        (["--texture", "OUT/../notes.txt"], 1, "notes.txt"),
        (["--texture", "OUT/../missing.png"], 1, "missing.png: no such file"),
        (["--normal-map", "OUT/../notes.txt"], 1, "notes.txt"),
        (["--compare", "OUT/../notes.txt"], 1, "notes.txt"),
        (["--fov", "200", "--projection", "perspective"], 2, "--fov"),
        (["--light", "0,0,0"], 2, "--light"),
        (["--max-memory", "1M", "--size", "2048"], 1, "--max-memory"),
        (["--texture", "TEX", "-o", "TEX"], 2, "one of the inputs"),
        (["--json", "LOW"], 2, "one of the inputs"),
        (["--outline-width", "-1"], 2, "--outline-width"),
        (["--outline-width", "0"], 2, "--outline-width"),
        (["--shading", "foo"], 2, "--shading"),
        (["--outline-color", "#12"], 2, "--outline-color"),
    ],
)
def test_bad_input_one_line_error_nothing_written(run, baked, tmp_path, args, code, message):
    (tmp_path / "notes.txt").write_text("not an image or mesh")
    out = tmp_path / "out"
    out.mkdir()
    low = baked / "ball.low.obj"
    resolved = [
        str(a).replace("OUT", str(out)).replace("LOW", str(low)).replace("TEX", str(baked / "ball.three-tone.png"))
        for a in args
    ]
    if "-o" not in resolved:
        resolved += ["-o", str(out / "p.png")]
    r = run("preview", low, "--size", "16", *resolved)
    assert r.code == code, r
    assert r.out == "" and r.err.startswith("toonbake: error: ") and r.err.count("\n") == 1, r.err
    assert message in r.err, r.err
    assert files_in(out) == []


def test_a_low_mesh_without_uvs_or_a_broken_mesh_fails_cleanly(run, baked, tmp_path):
    r = run("preview", baked / "ball.obj", "--texture", baked / "ball.three-tone.png", "-o", tmp_path / "p.png")
    assert r.code == 1 and "ball.obj: has no texture coordinates" in r.err and r.err.count("\n") == 1
    (tmp_path / "broken.obj").write_text("v 0 0 0\nf 1 2 3\n")
    r = run("preview", tmp_path / "broken.obj", "-o", tmp_path / "p.png")
    assert r.code == 1 and "broken.obj" in r.err and r.err.count("\n") == 1
    assert files_in(tmp_path) == ["broken.obj"]
    # Without a map or texture the mesh's own normals are shaded: no UVs needed.
    assert run("preview", baked / "ball.obj", "-o", tmp_path / "plain.png", "--size", "16", "-q").code == 0


@pytest.mark.parametrize("error", [KeyboardInterrupt, OSError])
def test_a_failed_or_interrupted_turntable_leaves_nothing_behind(run, baked, tmp_path, monkeypatch, error):
    from toonbake import imageio

    real, calls = imageio.write_shaded, []

    def failing(path, rgba, *, bits):
        calls.append(path)
        if len(calls) == 3:
            raise error("disk full" if error is OSError else None)
        real(path, rgba, bits=bits)

    monkeypatch.setattr(imageio, "write_shaded", failing)
    out = tmp_path / "out"
    out.mkdir()
    (out / "f.1.png").write_bytes(b"old frame")
    r = run(
        "preview",
        baked / "ball.low.obj",
        "--texture",
        baked / "ball.three-tone.png",
        "-o",
        out / "f.%d.png",
        "--turntable",
        5,
        "--size",
        "16",
        "--sheet",
        out / "s.png",
    )
    assert r.code == (130 if error is KeyboardInterrupt else 1), r
    assert r.err.strip().count("\n") == 0 and "toonbake: error: " in r.err
    assert len(calls) == 3 and files_in(out) == ["f.1.png"] and (out / "f.1.png").read_bytes() == b"old frame"


def ring_darkness(path, size):
    """Over a white background: the fraction of the pixels on the sphere's
    projected circle (radius 1, framed as a billboard: half extent 1.04)
    that are dark."""
    pixels = read_image(path).pixels
    ys, xs = np.mgrid[0:size, 0:size]
    scale = 0.5 * size / 1.04
    ring = np.abs(np.hypot(xs + 0.5 - size / 2, ys + 0.5 - size / 2) - scale) < 0.5
    return (pixels[..., :3].max(axis=-1)[ring] < 0.3).mean()


@pytest.mark.parametrize("shading", ["fragment", "atlas"])
def test_outlines_on_by_default_and_off_with_no_outline(run, baked, tmp_path, shading):
    """The sphere, orthographic, --no-edges, outline width 2: its
    silhouette ring is dark; with --no-outline it is not."""
    args = [
        baked / "ball.obj",
        "--size",
        "96",
        "--no-edges",
        "--shading",
        shading,
        "--background",
        "#ffffff",
        "--samples",
        4,
        "-q",
    ]
    assert run("preview", *args, "--outline-width", 2, "-o", tmp_path / "lined.png").code == 0
    assert run("preview", *args, "--no-outline", "-o", tmp_path / "plain.png").code == 0
    assert ring_darkness(tmp_path / "lined.png", 96) >= 0.98
    assert ring_darkness(tmp_path / "plain.png", 96) < 0.02
    report = json.loads((tmp_path / "lined.json").read_text())
    assert report["lines"] == {
        "outline": True,
        "creases": False,
        "crease_angle": None,
        "width": 2.0,
        "color": [0.0, 0.0, 0.0],
    }
    assert report["shading"]["mode"] == shading


def test_atlas_without_outlines_is_todays_preview(run, baked, tmp_path):
    """--shading atlas --no-outline: the atlas shaded as `shade` and looked
    up, nothing drawn over it."""
    from toonbake import preview as pv, ramps
    from toonbake.imageio import read_normal_map
    from toonbake.meshio import load_mesh

    assert (
        run(
            "preview",
            baked / "ball.low.obj",
            "--normal-map",
            baked / "ball.normals.png",
            "--size",
            "48",
            "--shading",
            "atlas",
            "--no-outline",
            "--bits",
            "16",
            "-o",
            tmp_path / "a.png",
            "-q",
        ).code
        == 0
    )
    mesh = load_mesh(baked / "ball.low.obj")
    pixels, _ = read_normal_map(baked / "ball.normals.png")
    choice = ramps.choose("two-tone")
    style = pv.Style(choice.shade, choice.edge)
    camera = pv.make_camera("30,20", pv.framing_sphere(mesh), width=48, height=48)
    render = pv.render_texture(pv.MeshScene(mesh), camera, pv.shade_atlas(pixels, style, (0.3, 0.6, 1.0)))
    assert np.abs(read_image(tmp_path / "a.png").pixels - render.rgba).max() < 1e-4


def test_crease_lines_and_outline_colour(run, tmp_path):
    """A cube with --crease-lines and a red outline: red on its edges."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))], np.int64)
    write_obj(tmp_path / "cube.obj", Mesh(vertices=corners, faces=faces))
    r = run(
        "preview",
        tmp_path / "cube.obj",
        "--size",
        "64",
        "--crease-lines",
        "--no-outline",
        "--outline-color",
        "#ff0000",
        "-o",
        tmp_path / "c.png",
        "-q",
    )
    assert r.code == 0, r.err
    pixels = read_image(tmp_path / "c.png").pixels
    red = (pixels[..., 0] > 0.9) & (pixels[..., 1] < 0.2) & (pixels[..., 3] > 0.9)
    assert red.sum() > 6 * 20  # nine edges, each over 20 pixels long
    assert json.loads((tmp_path / "c.json").read_text())["lines"]["crease_angle"] == 60.0


def test_toon_controls_are_recorded_and_bad_ones_write_nothing(run, baked, tmp_path):
    from toonbake.imageio import write_image

    albedo = tmp_path / "albedo.png"
    write_image(albedo, np.full((4, 4, 3), 0.5, np.float32), dtype="uint8", colorspace="srgb")
    out, dep = tmp_path / "p.png", tmp_path / "p.d"
    args = ["preview", baked / "ball.low.obj", "--normal-map", baked / "ball.normals.png", "--size", "40x30"]
    r = run(
        *args,
        "-o",
        out,
        "--light",
        "0,0,1,0.5",
        "--light",
        "1,0,0",
        "--rim",
        "0.3",
        "--albedo",
        albedo,
        "--depfile",
        dep,
        "-q",
    )
    assert r.code == 0, r.err
    sidecar = json.loads((tmp_path / "p.json").read_text())
    assert [l["intensity"] for l in sidecar["frames"][0]["lights"]] == [0.5, 1.0]
    assert sidecar["inputs"]["albedo"]["path"] == str(albedo) and sidecar["shading"]["toon"]["rim"] == 0.3
    assert str(albedo) in dep.read_text()
    before = sorted(p.name for p in tmp_path.iterdir())
    for bad in (["--light", "0,0,1,0"], ["--specular", "2"], ["--rim-color", "#ffffff"]):
        r = run(*args, "-o", tmp_path / "q.png", *bad)
        assert r.code == 2 and r.err.startswith("toonbake: error: ") and r.err.count("\n") == 1, (bad, r)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
