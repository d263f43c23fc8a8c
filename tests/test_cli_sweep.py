"""``toonbake sweep`` end to end: frames equal ``shade``, sidecar, previews,
atomicity, bad input."""

import json
import math

import numpy as np
import pytest
from conftest import files_in
from PIL import Image
from test_cli_shade import normal_map
from test_shade import crease_map

from toonbake.imageio import read_image, write_image
from toonbake.outputs import depfile_text


@pytest.fixture
def normals(tmp_path):
    pixels = crease_map(20, 24)
    pixels[:2] = 0  # a transparent band: a billboard's background
    return normal_map(tmp_path / "rock.normals.png", pixels, kind="billboard")


def light(azimuth, elevation, up):
    a, e = math.radians(azimuth), math.radians(elevation)
    if up == "y":
        return [math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)]
    return [math.cos(e) * math.sin(a), -math.cos(e) * math.cos(a), math.sin(e)]


@pytest.mark.parametrize("up", ["y", "z"])
def test_every_frame_equals_shade_with_the_formulas_light(run, normals, tmp_path, up):
    out = tmp_path / "out"
    r = run(
        "sweep",
        normals,
        "-o",
        out / "rock.%03d.png",
        "--frames",
        6,
        "--elevation",
        20,
        "--start-azimuth",
        15,
        "--up",
        up,
        "--ramp",
        "three-tone",
        "--filter",
        "linear",
        "--bits",
        16,
    )
    assert r.code == 0, r.err
    assert r.out == "" and r.err.startswith("toonbake: wrote 6 frames")
    assert files_in(out) == [f"rock.{k:03d}.png" for k in range(6)] + ["rock.sweep.json"]
    sidecar = json.loads((out / "rock.sweep.json").read_text())
    assert sidecar["sweep"] == {"count": 6, "elevation": 20.0, "start_azimuth": 15.0, "up": up}
    assert sidecar["shading"]["silhouette"] is True and sidecar["shading"]["ramp"] == "three-tone"
    for k, frame in enumerate(sidecar["frames"]):
        assert frame["index"] == k and frame["file"] == f"rock.{k:03d}.png"
        assert frame["azimuth"] == pytest.approx(15 + 60 * k)
        np.testing.assert_allclose(frame["light"], light(15 + 60 * k, 20, up), atol=1e-15)
        vector = ",".join(repr(c) for c in frame["light"])
        one = tmp_path / f"shade{k}.png"
        r = run(
            "shade",
            normals,
            "-o",
            one,
            "--light",
            vector,
            "--ramp",
            "three-tone",
            "--filter",
            "linear",
            "--bits",
            16,
            "-q",
        )
        assert r.code == 0, r.err
        assert one.read_bytes() == (out / frame["file"]).read_bytes()


def test_sheet_apng_gif(run, normals, tmp_path):
    r = run(
        "sweep",
        normals,
        "-o",
        tmp_path / "f.%d.png",
        "--frames",
        5,
        "--sheet",
        tmp_path / "sheet.png",
        "--columns",
        2,
        "--apng",
        tmp_path / "anim.png",
        "--gif",
        tmp_path / "anim.gif",
        "--fps",
        10,
        "--preview-size",
        12,
        "-q",
    )
    assert r.code == 0, r.err
    frames = [read_image(tmp_path / f"f.{k}.png").pixels for k in range(5)]
    sheet = read_image(tmp_path / "sheet.png").pixels
    # 24 x 20 frames, box-filtered by 2 into 12 x 10 cells; 2 columns, 3 rows.
    assert sheet.shape == (30, 24, 4)
    cell = sheet[10:20, 12:24]  # frame 3: row 1, column 1
    a = frames[3].reshape(10, 2, 12, 2, 4)
    assert np.allclose(cell[..., 3], a[..., 3].mean(axis=(1, 3)), atol=1 / 255)
    assert np.all(sheet[20:, 12:] == 0)
    # Pillow merges a frame identical to the one before into it (the light
    # behind the object gives several all-shadow previews): the playback is
    # the same, 5 frames of 100 ms.
    for name in ("anim.png", "anim.gif"):
        animated = Image.open(tmp_path / name)
        assert animated.size == (12, 10) and animated.info["loop"] == 0
        durations = []
        for k in range(animated.n_frames):
            animated.seek(k)
            durations.append(animated.info["duration"])
        assert sum(durations) == 500 and set(durations) <= {100, 200, 300, 400}
    previews = json.loads((tmp_path / "f.sweep.json").read_text())["previews"]
    assert previews == {
        "sheet": "sheet.png",
        "columns": 2,
        "apng": "anim.png",
        "gif": "anim.gif",
        "fps": 10.0,
        "preview_factor": 2,
    }


def test_exr_frames(run, normals, tmp_path):
    assert (
        run("sweep", normals, "-o", tmp_path / "f%02d.exr", "--frames", 2, "--json", tmp_path / "s.json", "-q").code
        == 0
    )
    assert files_in(tmp_path) == ["f00.exr", "f01.exr", "rock.normals.png", "s.json"]
    assert read_image(tmp_path / "f01.exr").attributes["oiio:ColorSpace"] == "lin_rec709_scene"


def test_two_runs_are_byte_identical(run, normals, tmp_path):
    for d in (tmp_path / "1", tmp_path / "2"):
        r = run(
            "sweep",
            normals,
            "-o",
            d / "f%d.png",
            "--frames",
            4,
            "--sheet",
            d / "s.png",
            "--apng",
            d / "a.png",
            "--gif",
            d / "a.gif",
            "-q",
        )
        assert r.code == 0, r.err
    one, two = files_in(tmp_path / "1"), files_in(tmp_path / "2")
    assert one == two and len(one) == 8
    for name in one:
        assert (tmp_path / "1" / name).read_bytes() == (tmp_path / "2" / name).read_bytes(), name


def test_print_outputs_and_depfile(run, normals, tmp_path):
    ramp = tmp_path / "ramp.png"
    write_image(ramp, np.full((2, 4, 3), 0.5, np.float32), dtype="uint8")
    args = [
        "-o",
        tmp_path / "o" / "f%d.png",
        "--frames",
        3,
        "--gif",
        tmp_path / "o" / "a.gif",
        "--ramp",
        ramp,
        "--depfile",
        tmp_path / "o" / "f.d",
    ]
    r = run("sweep", normals, *args, "--print-outputs")
    expected = [str(tmp_path / "o" / n) for n in ("f0.png", "f1.png", "f2.png", "f.sweep.json", "a.gif", "f.d")]
    assert r.code == 0 and r.out.splitlines() == expected
    assert not (tmp_path / "o").exists()
    assert run("sweep", normals, *args, "-q").code == 0
    assert (tmp_path / "o" / "f.d").read_text() == depfile_text(expected[:-1], [str(normals), str(ramp)])


def test_a_failed_sweep_leaves_no_frame_behind(run, normals, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "f1.png").write_bytes(b"old frame")
    (tmp_path / "blocker").write_text("a file where a folder should be")
    before = files_in(tmp_path)
    r = run("sweep", normals, "-o", out / "f%d.png", "--frames", 4, "--gif", tmp_path / "blocker" / "a.gif")
    assert r.code == 1 and r.err.startswith("toonbake: error: ") and r.err.count("\n") == 1
    assert "a.gif" in r.err
    assert files_in(tmp_path) == before and (out / "f1.png").read_bytes() == b"old frame"


def test_an_interrupted_sweep_leaves_no_frame_behind(run, normals, tmp_path, monkeypatch):
    from toonbake import animation

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(animation, "write_apng", interrupted)
    before = files_in(tmp_path)
    r = run("sweep", normals, "-o", tmp_path / "f%d.png", "--frames", 3, "--apng", tmp_path / "a.png")
    assert r.code == 130 and files_in(tmp_path) == before


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["--frames", "0"], 2, "--frames"),
        (["-o", "{d}/frame.png"], 2, "has no frame field; put one like %04d"),
        (["-o", "{d}/f%d_%d.png"], 2, "2 frame fields"),
        (["-o", "{d}/f%d.jpg"], 2, "unknown output extension '.jpg'"),
        (["--sheet", "{d}/s.jpg"], 2, "--sheet"),
        (["--gif", "{d}/a.png"], 2, "--gif"),
        (["--json", "{d}/f1.png"], 2, "named twice"),
        (["--elevation", "95"], 2, "--elevation"),
        (["--up", "x"], 2, "--up"),
        (["--columns", "0"], 2, "--columns"),
        (["--fps", "0"], 2, "--fps"),
        (["--ramp", "nope"], 2, "--ramp"),
        # --light is sweep's fixed extra lights now (issue 12); a bad one is a usage error.
        (["--light", "1,0,0,0"], 2, "'--light': '1,0,0,0': the intensity I must be more than 0"),
        (["--light", "1,0"], 2, "'--light'"),
        (["--specular", "1"], 2, "'--specular'"),
        (["--rim", "0"], 2, "'--rim'"),
        (["--rim-color", "#ff0000"], 2, "--rim-color: applies to --rim, which is not given"),
        (["--view-vector", "0,0,0"], 2, "'--view-vector'"),
        (["--albedo", "{d}/none.png"], 1, "none.png: no such file"),
        (
            ["--occlusion", "{d}/small.png"],
            1,
            "small.png: occlusion map is 3 x 2, the normal map 24 x 20: not the same aspect ratio",
        ),
        (["NORMALS={d}/missing.png"], 1, "missing.png: no such file"),
        (["--edge-step", "0"], 2, "'--edge-step': '0' is not a positive number of texels"),
        (["--edge-step", "abc"], 2, "--edge-step"),
        (["--line-mask", "{d}/small.png"], 1, "small.png: line mask is 3 x 2, the normal map 24 x 20"),
    ],
)
def test_bad_input_one_line_error_nothing_written(run, normals, tmp_path, args, code, message):
    d = tmp_path / "o"
    d.mkdir()
    write_image(tmp_path / "small.png", np.zeros((2, 3, 1), np.float32), dtype="uint8")
    args = [a.format(d=tmp_path if "small" in a else d) for a in args]
    source = str(normals)
    if args and args[0].startswith("NORMALS="):
        source = args.pop(0).split("=", 1)[1]
    pattern = str(d / "f%d.png")
    if "-o" in args:
        pattern = args.pop(args.index("-o") + 1)
        args.remove("-o")
    (d / "f1.png").write_bytes(b"precious")
    before = files_in(tmp_path)
    r = run("sweep", source, "-o", pattern, "--frames", "3", *args)
    assert r.code == code, r
    assert r.err.startswith("toonbake: error: ") and r.err.count("\n") == 1 and "Traceback" not in r.err
    assert message in r.err
    assert files_in(tmp_path) == before and (d / "f1.png").read_bytes() == b"precious"


def test_frames_equal_shade_with_the_step_rings_and_line_mask(run, tmp_path):
    pixels = crease_map(20, 24)
    pixels[:, 10:12, 3] = 0
    normals = tmp_path / "n.normals.png"
    write_image(normals, pixels, dtype="uint16", attributes={"toonbake:kind": "atlas", "toonbake:seam_rings": "1"})
    mask = np.zeros((20, 24, 1), np.float32)
    mask[:, 3] = 1
    write_image(tmp_path / "n.lines.png", mask, dtype="uint8")
    options = ["--edge-step", "2", "--despeckle", "--line-mask", tmp_path / "n.lines.png"]
    r = run("sweep", normals, "-o", tmp_path / "f.%d.png", "--frames", 2, "--elevation", 0, *options)
    assert r.code == 0, r.err
    sidecar = json.loads((tmp_path / "f.sweep.json").read_text())
    shading = sidecar["shading"]
    assert (shading["edge_step"], shading["seam_rings"], shading["despeckle"]) == (2.0, 1, True)
    r = run("shade", normals, "-o", tmp_path / "one.png", "--light", "0,0,1", *options, "-q")
    assert r.code == 0, r.err
    assert (tmp_path / "one.png").read_bytes() == (tmp_path / "f.0.png").read_bytes()


@pytest.mark.parametrize("up, front", [("y", (0.0, 0.0, 1.0)), ("z", (0.0, -1.0, 0.0))])
def test_fixed_lights_and_bands_each_frame_equals_shade(run, normals, tmp_path, up, front):
    """Frame k = shade with [moving light, --light ...] and the view vector
    of the front view for --up; the sidecar records the controls and maps."""
    ao = tmp_path / "ao.png"
    write_image(ao, np.full((20, 24, 1), 0.6, np.float32), dtype="uint8")
    out = tmp_path / "out"
    toon = [
        "--specular",
        "0.8",
        "--rim",
        "0.3",
        "--rim-color",
        "#00ffff",
        "--shadow-color",
        "#404080",
        "--occlusion",
        str(ao),
    ]
    r = run(
        "sweep",
        normals,
        "-o",
        out / "f.%02d.png",
        "--frames",
        3,
        "--up",
        up,
        "--light",
        "-1,0,1,0.5",
        "--depfile",
        out / "f.d",
        "-q",
        *toon,
    )
    assert r.code == 0, r.err
    sidecar = json.loads((out / "f.sweep.json").read_text())
    (fixed,) = sidecar["shading"]["toon"]["lights"]
    assert fixed["intensity"] == 0.5 and fixed["direction"] == pytest.approx([-(0.5**0.5), 0.0, 0.5**0.5], abs=1e-12)
    assert sidecar["shading"]["toon"]["view_vector"] == pytest.approx(list(front), abs=1e-15)
    assert sidecar["shading"]["toon"]["rim"] == 0.3 and sidecar["shading"]["toon"]["specular"] == 0.8
    assert sidecar["inputs"]["occlusion"]["path"] == str(ao) and len(sidecar["inputs"]["occlusion"]["sha256"]) == 64
    assert sidecar["inputs"]["albedo"] is None
    assert str(ao) in (out / "f.d").read_text()
    for frame in sidecar["frames"]:
        vector = ",".join(repr(c) for c in frame["light"])
        one = tmp_path / "one.png"
        view = ",".join(repr(c) for c in front)
        r = run(
            "shade", normals, "-o", one, "--light", vector, "--light", "-1,0,1,0.5", "--view-vector", view, "-q", *toon
        )
        assert r.code == 0, r.err
        assert one.read_bytes() == (out / frame["file"]).read_bytes()
    if up == "z":
        return  # seen from the z-up front (0,-1,0), this +z-facing map is all rim band
    # The fixed light matters: without it frame 0 differs.
    alone = tmp_path / "alone.png"
    vector = ",".join(repr(c) for c in sidecar["frames"][0]["light"])
    view = ",".join(repr(c) for c in front)
    assert run("shade", normals, "-o", alone, "--light", vector, "--view-vector", view, "-q", *toon).code == 0
    assert alone.read_bytes() != (out / sidecar["frames"][0]["file"]).read_bytes()
