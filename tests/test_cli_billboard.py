"""``toonbake billboard`` end to end: files, headers, sheets, the sidecar,
shading billboards and atlases, bad input."""

import json

import numpy as np
import pytest
from conftest import files_in
from scipy import ndimage

from toonbake import billboard as bb, procedural
from toonbake.imageio import read_image
from toonbake.meshio import load_mesh, write_obj


@pytest.fixture(scope="module")
def sphere_obj(tmp_path_factory):
    path = tmp_path_factory.mktemp("billboard") / "sphere.obj"
    write_obj(path, procedural.icosphere(4))
    return path


@pytest.fixture(scope="module")
def blob_obj(tmp_path_factory):
    """An asymmetric closed mesh without normals in its file."""
    m = procedural.icosphere(3)
    v = m.vertices * [1.0, 0.7, 0.5] + [0.4, -2.0, 1.0]
    v[:, 0] += 0.2 * m.vertices[:, 1] ** 2
    path = tmp_path_factory.mktemp("billboard") / "blob.obj"
    write_obj(path, m.replace(vertices=v, normals=None))
    return path


def edge_of(covered):
    """Covered pixels with an uncovered 8-neighbour (or on the image border)."""
    return covered & ~ndimage.binary_erosion(covered, np.ones((3, 3), bool), border_value=0)


def test_billboard_writes_a_tagged_16_bit_png_and_a_sidecar(run, blob_obj, tmp_path):
    out = tmp_path / "sprite.png"
    r = run("billboard", blob_obj, "-o", out, "--view", "30,20", "--size", 48, "--samples", 4)
    assert r.code == 0, r.err
    assert r.out == "" and "rendered" in r.err
    assert files_in(tmp_path) == ["sprite.json", "sprite.png"]
    image = read_image(out)
    assert image.bits == 16 and image.pixels.shape == (48, 48, 4)
    assert image.attributes["toonbake:kind"] == "billboard"
    assert image.attributes["toonbake:layout"] == "single" and image.attributes["toonbake:views"] == "30,20"
    assert image.attributes["oiio:ColorSpace"] == "lin_rec709_scene"
    # The file holds the library's render, quantised to 16 bits.
    expected = bb.render(load_mesh(blob_obj), "30,20", size=48, samples=4)
    assert np.abs(image.pixels - expected).max() <= 0.5 / 65535 + 1e-7
    background = image.pixels[..., 3] == 0
    assert background.any() and np.all(image.pixels[background][:, :3] == np.float32(32768 / 65535))
    report = json.loads((tmp_path / "sprite.json").read_text())
    assert report["kind"] == "billboard" and report["image"]["file"] == "sprite.png"
    assert (report["image"]["width"], report["image"]["height"]) == (48, 48)
    assert report["layout"] == {"kind": "single", "columns": 1, "rows": 1, "cell_size": 48}
    assert report["input"]["path"] == str(blob_obj) and len(report["input"]["sha256"]) == 64
    (cell,) = report["cells"]
    d, right, up = bb.view_basis(30, 20, "y")
    np.testing.assert_allclose(cell["direction"], d, atol=1e-14)
    np.testing.assert_allclose(cell["right"], right, atol=1e-14)
    np.testing.assert_allclose(cell["up"], up, atol=1e-14)
    cam = report["camera"]
    assert cam["projection"] == "orthographic" and cam["margin"] == 0.02
    assert cam["half_extent"] == pytest.approx(cam["radius"] * 1.04)
    assert report["pixels"]["covered"] == int((image.pixels[..., 3] > 0).sum())
    assert report["normals"].startswith("computed")


def test_exr_holds_the_render_exactly(run, sphere_obj, tmp_path):
    out = tmp_path / "sprite.exr"
    r = run("billboard", sphere_obj, "-o", out, "--view", "left", "--size", 32, "--up", "z", "-q")
    assert r.code == 0 and r.err == "" and r.out == ""
    image = read_image(out)
    assert image.bits == 32 and image.attributes["toonbake:kind"] == "billboard"
    np.testing.assert_array_equal(image.pixels, bb.render(load_mesh(sphere_obj), "left", size=32, up="z"))


def test_two_runs_give_byte_identical_outputs(run, blob_obj, tmp_path):
    digests = []
    for k in range(2):
        folder = tmp_path / f"run{k}"
        for ext in ("png", "exr"):
            assert (
                run(
                    "billboard",
                    blob_obj,
                    "-o",
                    folder / f"b.{ext}",
                    "--views",
                    "front,10:30",
                    "--size",
                    40,
                    "--samples",
                    3,
                ).code
                == 0
            )
        digests.append({name: (folder / name).read_bytes() for name in files_in(folder)})
    assert digests[0].keys() == {"b.png", "b.exr", "b.json"}
    assert digests[0] == digests[1]


def test_views_make_a_row_equal_to_single_views(run, blob_obj, tmp_path):
    r = run("billboard", blob_obj, "-o", tmp_path / "row.exr", "--views", "front,right,back,left", "--size", 24)
    assert r.code == 0, r.err
    sheet = read_image(tmp_path / "row.exr").pixels
    assert sheet.shape == (24, 96, 4)
    report = json.loads((tmp_path / "row.json").read_text())
    assert [c["name"] for c in report["cells"]] == ["front", "right", "back", "left"]
    assert [(c["x"], c["y"]) for c in report["cells"]] == [(0, 0), (24, 0), (48, 0), (72, 0)]
    mesh = load_mesh(blob_obj)
    for k, name in enumerate(["front", "right", "back", "left"]):
        np.testing.assert_array_equal(sheet[:, 24 * k : 24 * (k + 1)], bb.render(mesh, name, size=24))
    # --view repeated is the same sheet.
    assert (
        run(
            "billboard",
            blob_obj,
            "-o",
            tmp_path / "again.exr",
            *sum((["--view", v] for v in ["front", "90,0", "back", "270,0"]), []),
            "--size",
            24,
        ).code
        == 0
    )
    np.testing.assert_array_equal(read_image(tmp_path / "again.exr").pixels, sheet)


def test_octahedral_atlas_and_its_cell_directions(run, blob_obj, tmp_path):
    n, size = 5, 16
    r = run("billboard", blob_obj, "-o", tmp_path / "octa.exr", "--octahedral", n, "--size", size)
    assert r.code == 0, r.err
    image = read_image(tmp_path / "octa.exr")
    assert image.pixels.shape == (n * size, n * size, 4) and image.attributes["toonbake:layout"] == "octahedral"
    report = json.loads((tmp_path / "octa.json").read_text())
    assert report["layout"]["kind"] == "octahedral" and (report["layout"]["columns"], report["layout"]["rows"]) == (
        n,
        n,
    )
    cells = report["cells"]
    assert len(cells) == n * n
    mesh = load_mesh(blob_obj)
    for cell in cells:
        d = np.array(cell["direction"])
        assert abs(np.linalg.norm(d) - 1) < 1e-12
        p, q = cell["octahedral"]
        assert (p, q) == (2 * cell["column"] / (n - 1) - 1, 1 - 2 * cell["row"] / (n - 1))
        np.testing.assert_allclose(
            d, bb.octahedral_direction(p, q) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]), atol=1e-12
        )
        np.testing.assert_allclose(d, bb.view_direction(cell["azimuth"], cell["elevation"]), atol=1e-9)
    by_grid = {(c["column"], c["row"]): c for c in cells}
    assert by_grid[2, 2]["name"] == "top" and by_grid[2, 4]["name"] == "front" and by_grid[0, 0]["name"] == "bottom"
    # A cell is the single view of its direction.
    k = 7
    x, y = cells[k]["x"], cells[k]["y"]
    single = bb.render(mesh, bb.View(cells[k]["azimuth"], cells[k]["elevation"]), size=size)
    assert np.abs(image.pixels[y : y + size, x : x + size] - single).max() < 1e-5


def test_billboard_then_shade_outlines_the_silhouette(run, sphere_obj, tmp_path):
    sprite = tmp_path / "sprite.png"
    assert run("billboard", sphere_obj, "-o", sprite, "--size", 64).code == 0
    assert run("shade", sprite, "-o", tmp_path / "lit.png").code == 0
    assert run("shade", sprite, "-o", tmp_path / "plain.png", "--no-edges").code == 0
    lit, plain = read_image(tmp_path / "lit.png").pixels, read_image(tmp_path / "plain.png").pixels
    covered = read_image(sprite).pixels[..., 3] > 0
    edge = edge_of(covered)
    inside = ndimage.binary_erosion(covered, np.ones((3, 3), bool), iterations=3)
    assert edge.sum() > 100 and inside.sum() > 1500
    # Every silhouette pixel is drawn black; the smooth inside is not outlined.
    assert np.all(lit[edge][:, :3] == 0)
    np.testing.assert_array_equal(lit[inside], plain[inside])
    assert plain[edge][:, :3].min() > 0.1
    np.testing.assert_array_equal(lit[..., 3], covered.astype(np.float32))


def test_atlas_then_shade_draws_no_chart_borders(run, sphere_obj, tmp_path):
    assert run("bake", sphere_obj, "--size", 128, "--out-dir", tmp_path, "-q").code == 0
    atlas = tmp_path / "sphere.normals.png"
    assert run("shade", atlas, "-o", tmp_path / "lit.png").code == 0
    assert run("shade", atlas, "-o", tmp_path / "plain.png", "--no-edges").code == 0
    assert run("shade", atlas, "-o", tmp_path / "forced.png", "--silhouette").code == 0
    covered = read_image(atlas).pixels[..., 3] > 0
    border = edge_of(covered)
    lit, plain, forced = (read_image(tmp_path / f).pixels for f in ("lit.png", "plain.png", "forced.png"))
    assert border.sum() > 500
    np.testing.assert_array_equal(lit, plain)  # a smooth sphere: no line anywhere
    # ... whereas treating the atlas as a billboard would outline every chart.
    assert np.mean(np.all(forced[border][:, :3] == 0, axis=1)) > 0.9


def test_a_real_scan_billboard_and_octahedral_sheet_as_in_the_readme(run, tmp_path):
    """The README's pictures: a two-tone billboard of a scan at two light
    positions with its outline, and an octahedral impostor sheet."""
    from conftest import shared_mesh

    bunny = shared_mesh("stanford-bunny.obj")
    sprite = tmp_path / "bunny.billboard.png"
    assert run("billboard", bunny, "-o", sprite, "--size", 96, "--samples", 4).code == 0
    shaded = []
    for k, light in enumerate(["0.3,0.6,1", "-1,0.4,-0.2"]):
        assert run("shade", sprite, "-o", tmp_path / f"lit{k}.png", "--ramp", "two-tone", "--light", light).code == 0
        shaded.append(read_image(tmp_path / f"lit{k}.png").pixels)
    alpha = read_image(sprite).pixels[..., 3]
    edge = edge_of(alpha > 0)
    for image in shaded:
        assert np.mean(np.all(image[edge][:, :3] < 0.05, axis=1)) > 0.9
    assert np.mean(np.any(shaded[0] != shaded[1], axis=2)[alpha > 0]) > 0.2  # the bands moved
    assert run("billboard", bunny, "-o", tmp_path / "bunny.octahedral.png", "--octahedral", 4, "--size", 24).code == 0
    assert run("shade", tmp_path / "bunny.octahedral.png", "-o", tmp_path / "octa.lit.png").code == 0
    assert read_image(tmp_path / "octa.lit.png").pixels.shape == (96, 96, 4)


def test_print_outputs_and_depfile(run, sphere_obj, tmp_path):
    out, dep = tmp_path / "s.png", tmp_path / "s.d"
    r = run("billboard", sphere_obj, "-o", out, "--depfile", dep, "--print-outputs")
    assert r.code == 0 and r.out.splitlines() == [str(out), str(tmp_path / "s.json"), str(dep)]
    assert files_in(tmp_path) == []
    r = run("billboard", sphere_obj, "-o", out, "--json", tmp_path / "cam.json", "--depfile", dep, "--size", 8, "-q")
    assert r.code == 0
    assert files_in(tmp_path) == ["cam.json", "s.d", "s.png"]
    assert dep.read_text().startswith(f"{out} {tmp_path / 'cam.json'}: \\\n {sphere_obj}\n")


@pytest.fixture
def bad_files(tmp_path):
    (tmp_path / "empty.obj").write_text("")
    (tmp_path / "junk.obj").write_text("this is not a mesh\n")
    return tmp_path


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["missing.obj"], 1, "missing.obj: no such file"),
        (["empty.obj"], 1, "empty.obj: file is empty"),
        (["junk.obj"], 1, "junk.obj"),
        (["SPHERE", "--size", "0"], 2, "--size"),
        (["SPHERE", "--size", "-3"], 2, "--size"),
        (["SPHERE", "--size", "200000"], 1, "--max-memory"),
        (["SPHERE", "--size", "4096", "--samples", "64", "--max-memory", "1G"], 1, "--max-memory 1.0 GiB"),
        (["SPHERE", "--view", "sideways"], 2, "'sideways' is neither a view name"),
        (["SPHERE", "--view", "0,abc"], 2, "--view"),
        (["SPHERE", "--view", "10,95"], 2, "elevation 95 is outside [-90, 90]"),
        (["SPHERE", "--view", "1,2,3"], 2, "--view"),
        (["SPHERE", "--views", "front,diagonal"], 2, "--views"),
        (["SPHERE", "--views", "front,30,10"], 2, "--views"),
        (["SPHERE", "--octahedral", "2"], 2, "--octahedral"),
        (["SPHERE", "--view", "top", "--octahedral", "4"], 2, "give one of --view, --views and --octahedral"),
        (["SPHERE", "--up", "x"], 2, "--up"),
        (["SPHERE", "--margin", "-1"], 2, "--margin"),
        (["SPHERE", "--samples", "0"], 2, "--samples"),
    ],
)
def test_bad_input_one_line_error_and_nothing_written(run, bad_files, sphere_obj, args, code, message):
    out_dir = bad_files / "out"
    mesh = sphere_obj if args[0] == "SPHERE" else bad_files / args[0]
    size = [] if "--size" in args else ["--size", "8"]
    r = run("billboard", mesh, *args[1:], *size, "-o", out_dir / "b.png")
    assert r.code == code, r
    assert message in r.err
    assert r.err.startswith("toonbake: error: ") and r.err.count("\n") == 1 and "Traceback" not in r.err
    assert not out_dir.exists() or files_in(out_dir) == []


def test_bad_output_extension_is_a_usage_error(run, sphere_obj, tmp_path):
    r = run("billboard", sphere_obj, "-o", tmp_path / "b.jpg")
    assert r.code == 2 and "b.jpg: unknown image extension '.jpg'" in r.err and files_in(tmp_path) == []


def test_failure_leaves_existing_outputs_untouched(run, sphere_obj, tmp_path, monkeypatch):
    out = tmp_path / "b.png"
    assert run("billboard", sphere_obj, "-o", out, "--size", 8).code == 0
    before = {f: (tmp_path / f).read_bytes() for f in files_in(tmp_path)}

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("toonbake.outputs.write_json", broken)
    r = run("billboard", sphere_obj, "-o", out, "--size", 16)
    assert r.code == 1 and "No space left on device" in r.err
    assert {f: (tmp_path / f).read_bytes() for f in files_in(tmp_path)} == before


def test_help_lists_the_command_and_its_options(run):
    r = run("--help")
    assert r.code == 0 and "billboard" in r.out
    r = run("billboard", "--help")
    assert r.code == 0
    for option in [
        "--view",
        "--views",
        "--octahedral",
        "--up",
        "--size",
        "--margin",
        "--samples",
        "--back-faces",
        "--json",
        "--max-memory",
        "--depfile",
        "--print-outputs",
        "--quiet",
    ]:
        assert option in r.out
    assert "-z (top)" in " ".join(r.out.split())
