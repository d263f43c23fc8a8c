"""``toonbake shade`` end to end: outputs, ramp files, silhouettes, real
baked maps, bad input."""

import numpy as np
import pytest
from conftest import files_in
from test_shade import TILT, _seam_atlas, crease_map, flat_map, quantize8, reference

from toonbake import imageio, procedural, ramps, shade
from toonbake.imageio import read_image, srgb_to_linear, write_image
from toonbake.meshio import write_obj
from toonbake.outputs import depfile_text


def normal_map(path, pixels, *, dtype="uint16", kind="atlas"):
    attributes = {"toonbake:kind": kind} if kind else None
    write_image(path, pixels, dtype=dtype, colorspace="linear", attributes=attributes)
    return path


@pytest.fixture
def atlas(tmp_path):
    """A 16-bit PNG atlas (toonbake:kind = atlas) with a gutter."""
    pixels = crease_map(24, 30)
    pixels[:, 13:16, 3] = 0
    pixels[:, 13:16, :3] = 0.5
    return normal_map(tmp_path / "atlas.normals.png", pixels)


@pytest.fixture
def billboard(tmp_path):
    pixels = crease_map(24, 30)
    pixels[:3] = 0
    pixels[:, -4:] = 0
    return normal_map(tmp_path / "sprite.normals.png", pixels, kind="billboard")


def library(path, **kwargs):
    """What the library gives for the map at ``path`` with the CLI's defaults."""
    kwargs.setdefault("ramp", ramps.builtin("two-tone"))
    kwargs.setdefault("edge_ramp", ramps.step_edge())
    pixels = read_image(path).pixels
    return shade.shade(pixels, kwargs.pop("light", (0.3, 0.6, 1.0)), **kwargs)


def test_png_is_8_bit_rgba_srgb_straight_alpha(run, atlas, tmp_path):
    r = run("shade", atlas, "-o", tmp_path / "out.png")
    assert r.code == 0, r.err
    assert r.out == "" and r.err.startswith("toonbake: wrote") and r.err.count("\n") == 1
    image = read_image(tmp_path / "out.png")
    assert image.bits == 8 and image.pixels.shape == (24, 30, 4)
    assert image.attributes["oiio:ColorSpace"] == "srgb_rec709_scene"
    expected = library(atlas)
    np.testing.assert_array_equal(np.rint(image.pixels * 255), np.rint(expected * 255))
    # Straight alpha: the gutter keeps its colour although its alpha is 0.
    gutter = image.pixels[:, 14]
    assert np.all(gutter[:, 3] == 0) and np.all(gutter[:, :3].sum(axis=1) > 0)


def test_png_16_bit(run, atlas, tmp_path):
    assert run("shade", atlas, "-o", tmp_path / "out.png", "--bits", "16", "-q").code == 0
    image = read_image(tmp_path / "out.png")
    assert image.bits == 16
    np.testing.assert_array_equal(np.rint(image.pixels * 65535), np.rint(library(atlas) * 65535))


def test_exr_is_linear_half(run, atlas, tmp_path):
    assert run("shade", atlas, "-o", tmp_path / "out.exr", "-q").code == 0
    image = read_image(tmp_path / "out.exr")
    assert image.bits == 16 and image.attributes["oiio:ColorSpace"] == "lin_rec709_scene"
    expected = library(atlas)
    np.testing.assert_allclose(image.pixels[..., :3], srgb_to_linear(expected[..., :3]), rtol=1e-3, atol=1e-4)
    np.testing.assert_array_equal(image.pixels[..., 3], expected[..., 3])


def test_ramp_file_with_nearest_gives_ramp_texels_times_w(run, tmp_path):
    rng = np.random.default_rng(7)
    ramp_bytes = np.zeros((2, 9, 3), np.uint8)
    ramp_bytes[0] = rng.integers(0, 256, (9, 3))
    ramp_bytes[1] = np.array([0, 0, 40, 128, 128, 200, 255, 255, 255])[:, None]  # the edge row, grey
    write_image(tmp_path / "ramp.png", ramp_bytes.astype(np.float32) / 255, dtype="uint8", colorspace="srgb")
    pixels = crease_map()
    normals = normal_map(tmp_path / "n.png", pixels, dtype="uint8", kind=None)  # an ordinary 8-bit PNG
    r = run(
        "shade", normals, "-o", tmp_path / "out.png", "--ramp", tmp_path / "ramp.png", "--light", "0.2,-0.3,1", "-q"
    )
    assert r.code == 0, r.err
    got = np.rint(read_image(tmp_path / "out.png").pixels * 255)
    shade_values = ramp_bytes[0].astype(np.float64) / 255
    edge_values = ramp_bytes[1, :, :1].astype(np.float64) / 255
    expected, M, _ = reference(pixels, (0.2, -0.3, 1.0), shade_values, edge_values, "nearest")
    np.testing.assert_array_equal(got, np.rint(expected * 255))
    # Where W = 1 the PNG holds the painted ramp bytes themselves.
    unlit = np.clip(1 - M, 0, 1) * 9 >= 6
    assert unlit.any()
    assert all(any((got[ij][:3] == row).all() for row in ramp_bytes[0]) for ij in zip(*np.nonzero(unlit)))


def test_exr_input_with_nan_gives_defined_colours(run, tmp_path):
    pixels = crease_map()
    pixels[3, 3, :3] = np.nan
    pixels[5, 5, :3] = 0.5
    normals = normal_map(tmp_path / "n.exr", pixels, dtype="float")
    for out in ("out.png", "out.exr"):
        assert run("shade", normals, "-o", tmp_path / out, "-q").code == 0
        assert np.all(np.isfinite(read_image(tmp_path / out).pixels))


def _black(path):
    p = read_image(path).pixels
    return np.all(p[..., :3] == 0, axis=-1) & (p[..., 3] > 0)


def test_billboard_silhouette_outlined_by_default_and_on_request(run, billboard, tmp_path):
    assert run("shade", billboard, "-o", tmp_path / "b.png", "-q").code == 0
    assert run("shade", billboard, "-o", tmp_path / "b0.png", "--no-silhouette", "-q").code == 0
    edge_row = _black(tmp_path / "b.png")[3, :-4]  # the covered row below the transparent top
    assert edge_row.all() and not _black(tmp_path / "b0.png")[3, :-4].all()


def test_atlas_gutter_draws_no_line_unless_asked(run, tmp_path):
    pixels = flat_map(16, 20, (0.2, 0.3, 1.0))
    pixels[:, 8:11, 3] = 0
    pixels[:, 8:11, :3] = np.random.default_rng(5).random((16, 3, 3))
    atlas = normal_map(tmp_path / "flat.png", pixels)
    assert run("shade", atlas, "-o", tmp_path / "a.png", "-q").code == 0
    assert run("shade", atlas, "-o", tmp_path / "a1.png", "--silhouette", "-q").code == 0
    assert not _black(tmp_path / "a.png").any()
    assert _black(tmp_path / "a1.png")[:, [7, 11]].all()


def test_plain_png_with_a_cleared_background_counts_as_a_billboard(run, tmp_path):
    pixels = crease_map(24, 30)
    pixels[:3] = [0.5, 0.5, 0.5, 0.0]
    normals = normal_map(tmp_path / "sprite.png", pixels, dtype="uint8", kind=None)
    r = run("shade", normals, "-o", tmp_path / "out.png")
    assert r.code == 0 and "silhouette on" in r.err
    assert _black(tmp_path / "out.png")[3].all()


def test_two_runs_are_byte_identical(run, atlas, tmp_path):
    for ext in ("png", "exr"):
        run("shade", atlas, "-o", tmp_path / f"1.{ext}", "--ramp", "cool-warm", "--filter", "linear", "-q")
        run("shade", atlas, "-o", tmp_path / f"2.{ext}", "--ramp", "cool-warm", "--filter", "linear", "-q")
        assert (tmp_path / f"1.{ext}").read_bytes() == (tmp_path / f"2.{ext}").read_bytes()


def test_print_outputs_and_depfile(run, atlas, tmp_path):
    ramp = tmp_path / "ramp.png"
    write_image(ramp, np.full((1, 4, 3), 0.5, np.float32), dtype="uint8")
    out, dep = tmp_path / "o" / "out.png", tmp_path / "o" / "out.d"
    r = run("shade", atlas, "-o", out, "--ramp", ramp, "--depfile", dep, "--print-outputs")
    assert r.code == 0 and r.out.splitlines() == [str(out), str(dep)]
    assert not (tmp_path / "o").exists()
    assert run("shade", atlas, "-o", out, "--ramp", ramp, "--depfile", dep, "-q").code == 0
    assert dep.read_text() == depfile_text([str(out)], [str(atlas), str(ramp)])


# --- real baked maps --------------------------------------------------------------


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """Maps baked by `toonbake bake`: a brick wall and a smooth relief on a
    quad, and an icosphere on its own simplified, unwrapped mesh (charts)."""
    from toonbake_cli.main import main

    d = tmp_path_factory.mktemp("baked")
    write_obj(d / "quad.obj", procedural.quad())
    write_obj(d / "brick.obj", procedural.brick_wall(128))
    from conftest import relief_gradient, relief_height

    write_obj(d / "relief.obj", procedural.heightfield(relief_height, relief_gradient, 96))
    write_obj(d / "sphere.obj", procedural.icosphere(4))
    jobs = [
        ["bake", d / "brick.obj", "--low", d / "quad.obj", "--size", 128, "--max-distance", 0.2],
        ["bake", d / "relief.obj", "--low", d / "quad.obj", "--size", 64, "--max-distance", 0.2],
        ["bake", d / "sphere.obj", "--size", 128, "--faces", 300],
    ]
    for args in jobs:
        try:
            main([str(a) for a in args] + ["--out-dir", str(d), "-q"])
        except SystemExit as exc:
            assert exc.code == 0, args
    return d


def test_real_bake_creases_outlined_smooth_relief_left_alone(run, baked, tmp_path):
    for name in ("brick", "relief", "sphere"):
        assert run("shade", baked / f"{name}.normals.exr", "-o", tmp_path / f"{name}.png", "-q").code == 0
    assert _black(tmp_path / "brick.png").mean() > 0.02  # the carved brick edges
    assert not _black(tmp_path / "relief.png").any()  # smooth sine relief
    sphere = read_image(baked / "sphere.normals.exr")
    assert sphere.attributes["toonbake:kind"] == "atlas" and (sphere.pixels[..., 3] == 0).any()
    assert not _black(tmp_path / "sphere.png").any()  # no lines along chart borders
    assert run("shade", baked / "sphere.normals.exr", "-o", tmp_path / "s1.png", "--silhouette", "-q").code == 0
    assert _black(tmp_path / "s1.png").sum() > 100  # ... which a silhouette reading would draw


def test_real_bake_png_and_exr_shade_alike(run, baked, tmp_path):
    assert run("shade", baked / "brick.normals.exr", "-o", tmp_path / "a.png", "-q").code == 0
    assert run("shade", baked / "brick.normals.png", "-o", tmp_path / "b.png", "-q").code == 0
    a, b = read_image(tmp_path / "a.png").pixels, read_image(tmp_path / "b.png").pixels
    assert (np.abs(a - b).max(axis=-1) > 1 / 255).mean() < 0.002  # 16-bit quantisation flips a few texels


# --- bad input ---------------------------------------------------------------------


@pytest.fixture
def bad(tmp_path):
    write_image(tmp_path / "tall.png", np.zeros((3, 8, 3), np.float32), dtype="uint8")
    write_image(tmp_path / "two.png", np.zeros((2, 8, 3), np.float32), dtype="uint8")
    write_image(tmp_path / "grey.png", np.zeros((4, 4, 2), np.float32), dtype="uint8")
    write_image(tmp_path / "in.png", crease_map(), dtype="uint8")
    (tmp_path / "text.png").write_text("not an image\n")
    write_image(tmp_path / "rings.png", crease_map(), dtype="uint8", attributes={"toonbake:seam_rings": "many"})
    return tmp_path


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["--ramp", "sepia"], 2, "--ramp: 'sepia' is neither a built-in ramp"),
        (["--ramp", "{d}/tall.png"], 1, "tall.png: a ramp image must be n x 1 or n x 2"),
        (["--edge-ramp", "{d}/two.png"], 1, "two.png: a ramp image must be n x 1 texels"),
        (["--edge-ramp", "{d}/missing.png"], 1, "missing.png: no such file"),
        (["--light", "0,0,0"], 2, "zero vector"),
        (["--light", "1,2"], 2, "is not three finite numbers"),
        (["--light", "a,b,c"], 2, "is not three numbers"),
        (["-o", "{d}/out.jpg"], 2, "-o: {d}/out.jpg: unknown output extension '.jpg'"),
        (["--bits", "32"], 2, "--bits: .png output holds 8 or 16 bits, not 32"),
        (["--edge-threshold", "0"], 2, "--edge-threshold: must be in (0, 1]"),
        (["--edge-threshold", "0.1", "--edge-ramp", "{d}/two.png"], 2, "--edge-threshold: applies to the built-in"),
        (["--ramp", "{d}/two.png", "--base-color", "#ff0000"], 2, "--base-color: tints the built-in ramps only"),
        (["--no-edges", "--edge-width", "2"], 2, "--edge-width"),
        (["--edge-width", "-1"], 2, "--edge-width"),
        (["--filter", "cubic"], 2, "--filter"),
        (["--depfile", "{d}/out.png"], 2, "-o: {d}/out.png is named twice as an output"),
        (["NORMALS={d}/in.png", "-o", "{d}/in.png"], 2, "-o: {d}/in.png is the input NORMALS"),
        (["NORMALS={d}/missing.png"], 1, "missing.png: no such file"),
        (["NORMALS={d}/text.png"], 1, "text.png: cannot read image"),
        (["NORMALS={d}/grey.png"], 1, "grey.png: a normal map needs RGB or RGBA channels, not 2"),
        (["--edge-step", "0"], 2, "'--edge-step': '0' is not a positive number of texels"),
        (["--edge-step", "abc"], 2, "'--edge-step': 'abc' is neither auto nor a number of texels"),
        (["--no-edges", "--despeckle"], 2, "--despeckle: contradicts --no-edges"),
        (["--line-mask", "{d}/tall.png"], 1, "{d}/tall.png: line mask is 8 x 3, the normal map 30 x 24"),
        (["--line-mask", "{d}/missing.png"], 1, "missing.png: no such file"),
        (["--line-mask", "{d}/out.png"], 2, "-o: {d}/out.png is the --line-mask map"),
        (["--curvature", "{d}/tall.png"], 1, "{d}/tall.png: curvature map is 8 x 3, the normal map 30 x 24"),
        (["NORMALS={d}/rings.png"], 1, "rings.png: header toonbake:seam_rings = 'many' is not a whole number"),
        # The toon controls (issue 12).
        (["--light", "0,0,1,0"], 2, "'--light': '0,0,1,0': the intensity I must be more than 0"),
        (["--light", "0,0,1,-2"], 2, "the intensity I must be more than 0"),
        (["--light", "0,0,1", "--light", "1,2,3,4,5"], 2, "'--light': '1,2,3,4,5' is not three finite numbers"),
        (["--specular", "1"], 2, "'--specular'"),
        (["--specular", "0"], 2, "'--specular'"),
        (["--rim", "0"], 2, "'--rim'"),
        (["--rim", "1.5"], 2, "'--rim'"),
        (["--specular-color", "#00ff00"], 2, "--specular-color: applies to --specular, which is not given"),
        (["--shadow-color", "red"], 2, "'--shadow-color'"),
        (["--view-vector", "0,0,0"], 2, "'--view-vector': '0,0,0' is a zero vector"),
        (["--albedo", "{d}/missing.png"], 1, "{d}/missing.png: no such file"),
        (["--albedo", "{d}/text.png"], 1, "{d}/text.png: cannot read image"),
        (
            ["--albedo", "{d}/tall.png"],
            1,
            "{d}/tall.png: albedo map is 8 x 3, the normal map 30 x 24: not the same aspect ratio",
        ),
        (
            ["--occlusion", "{d}/tall.png"],
            1,
            "{d}/tall.png: occlusion map is 8 x 3, the normal map 30 x 24: not the same aspect ratio",
        ),
        (["--occlusion", "{d}/missing.png"], 1, "{d}/missing.png: no such file"),
        (["--occlusion", "{d}/out.png"], 2, "-o: {d}/out.png is the --occlusion map"),
    ],
)
def test_bad_input_one_line_error_nothing_written(run, bad, atlas, args, code, message):
    args = [a.format(d=bad) for a in args]
    normals = str(atlas)
    if args and args[0].startswith("NORMALS="):
        normals = args.pop(0).split("=", 1)[1]
    out = str(bad / "out.png")
    if "-o" in args:
        out = args.pop(args.index("-o") + 1)
        args.remove("-o")
    (bad / "out.png").write_bytes(b"precious")
    before = files_in(bad)
    r = run("shade", normals, "-o", out, *args)
    assert r.code == code, r
    assert r.err.startswith("toonbake: error: ") and r.err.count("\n") == 1 and "Traceback" not in r.err
    assert message.format(d=bad) in r.err
    assert r.out == ""
    assert files_in(bad) == before
    assert (bad / "out.png").read_bytes() == b"precious"


def test_interrupted_write_leaves_existing_output(run, atlas, tmp_path, monkeypatch):
    (tmp_path / "out.png").write_bytes(b"precious")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(imageio, "for_storage", interrupted)
    before = files_in(tmp_path)
    r = run("shade", atlas, "-o", tmp_path / "out.png")
    assert r.code == 130 and "interrupted" in r.err
    assert files_in(tmp_path) == before and (tmp_path / "out.png").read_bytes() == b"precious"


def test_quantize8_helper_is_what_an_8_bit_png_holds(tmp_path):
    pixels = crease_map()
    write_image(tmp_path / "n.png", pixels, dtype="uint8")
    np.testing.assert_array_equal(read_image(tmp_path / "n.png").pixels, quantize8(pixels))


# --- edge step, seam rings, line masks, despeckle -------------------------------------


@pytest.mark.parametrize("ext, dtype", [("png", "uint16"), ("exr", "half")])
def test_seam_rings_come_from_the_header(run, tmp_path, ext, dtype):
    normal = {"a": (-TILT[0], 0.0, TILT[1]), "b": (0.0, -TILT[0], TILT[1])}
    pixels, (rows, _, a1, b0, _, _) = _seam_atlas(lambda side: normal[side])
    path = tmp_path / f"seam.normals.{ext}"
    write_image(path, pixels, dtype=dtype, attributes={"toonbake:kind": "atlas", "toonbake:seam_rings": 2})
    r = run("shade", path, "-o", tmp_path / "out.png")
    assert r.code == 0, r.err
    assert "edge step 1, silhouette off, 2 seam rings" in r.err
    got = np.rint(read_image(tmp_path / "out.png").pixels * 255)
    read = read_image(path).pixels
    np.testing.assert_array_equal(got, np.rint(library(path, seam_rings=2) * 255))
    assert (got[rows, a1, :3] == 0).all() and (got[rows, b0, :3] == 0).all()  # the seam's lines, ring texels included
    assert not np.array_equal(
        got,
        np.rint(shade.shade(read, (0.3, 0.6, 1.0), ramp=ramps.builtin("two-tone"), edge_ramp=ramps.step_edge()) * 255),
    )


def test_edge_step_despeckle_and_line_mask(run, atlas, tmp_path):
    mask = np.zeros((24, 30), np.float32)
    mask[5, :] = 1.0
    write_image(tmp_path / "atlas.lines.png", mask[..., None], dtype="uint8")
    args = ["--edge-step", "1.5", "--despeckle", "--line-mask", tmp_path / "atlas.lines.png", "--edge-width", "1"]
    r = run("shade", atlas, "-o", tmp_path / "out.png", *args)
    assert r.code == 0, r.err
    assert "edge step 1.5" in r.err
    got = np.rint(read_image(tmp_path / "out.png").pixels * 255)
    expected = library(atlas, edge_step=1.5, despeckle=True, line_mask=mask, edge_width=1)
    np.testing.assert_array_equal(got, np.rint(expected * 255))
    covered = read_image(atlas).pixels[..., 3] > 0
    assert (got[4:7][covered[4:7], :3] == 0).all()  # the mask's line, grown by one step


# --- toon controls (issue 12) -------------------------------------------------


def test_toon_controls_equal_the_library(run, atlas, tmp_path):
    """Several lights, the bands, albedo (half size, resampled) and occlusion
    through the CLI give the library's pixels; the depfile lists the maps."""
    rng = np.random.default_rng(5)
    albedo = tmp_path / "albedo.png"
    write_image(albedo, quantize8(rng.uniform(0.3, 1, (12, 15, 3))), dtype="uint8", colorspace="srgb")
    ao = tmp_path / "ao.png"
    ao_pixels = quantize8(rng.uniform(0.2, 1, (24, 30, 1)))
    write_image(ao, ao_pixels, dtype="uint8")
    out, dep = tmp_path / "toon.png", tmp_path / "toon.d"
    r = run(
        "shade",
        atlas,
        "-o",
        out,
        "--bits",
        16,
        "--light",
        "0.3,0.6,1",
        "--light",
        "-1,0.2,0.3,0.5",
        "--view-vector",
        "0.2,0,1",
        "--shadow-color",
        "#3040a0",
        "--specular",
        "0.9",
        "--specular-color",
        "#ffff00",
        "--rim",
        "0.35",
        "--albedo",
        albedo,
        "--occlusion",
        ao,
        "--depfile",
        dep,
        "-q",
    )
    assert r.code == 0, r.err
    expected = library(
        atlas,
        light=[(0.3, 0.6, 1.0), (-1.0, 0.2, 0.3, 0.5)],
        view=(0.2, 0.0, 1.0),
        shadow_color=(0x30 / 255, 0x40 / 255, 0xA0 / 255),
        specular=0.9,
        specular_color=(1.0, 1.0, 0.0),
        rim=0.35,
        albedo=imageio.read_albedo(albedo, (24, 30)),
        occlusion=ao_pixels[:, :, 0],
    )
    got = read_image(out).pixels
    np.testing.assert_array_equal(np.rint(got * 65535), np.rint(expected * 65535))
    plain = library(atlas)
    assert np.abs(expected - plain).max() > 0.3  # the controls did something
    assert dep.read_text() == depfile_text([str(out)], [str(atlas), str(albedo), str(ao)])


def test_default_view_vector_is_the_front_of_a_y_up_map(run, atlas, tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert run("shade", atlas, "-o", a, "--rim", "0.5", "-q").code == 0
    assert run("shade", atlas, "-o", b, "--rim", "0.5", "--view-vector", "0,0,1", "-q").code == 0
    assert a.read_bytes() == b.read_bytes()
    np.testing.assert_array_equal(np.rint(read_image(a).pixels * 255), np.rint(library(atlas, rim=0.5) * 255))


def test_one_light_of_intensity_one_is_the_default_output(run, atlas, tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert run("shade", atlas, "-o", a, "-q").code == 0
    assert run("shade", atlas, "-o", b, "--light", "0.3,0.6,1.0,1", "-q").code == 0
    assert a.read_bytes() == b.read_bytes()
