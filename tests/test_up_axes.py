"""Any up axis (toonbake.conventions, "Up axes"): the six signed frames,
and billboard, sweep, preview, view and export in them. A mesh turned so
that its up is axis U, seen with ``--up U``, is the unturned mesh seen with
``--up y``; y and z are exactly the frames they always were."""

import json
import math

import numpy as np
import pytest

from toonbake import billboard as bb, procedural, sweep as sweeping
from toonbake.conventions import UP_AXES, from_up_frame, up_axis, up_frame
from toonbake.errors import OptionError
from toonbake.meshio import Mesh

AXIS = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}


def turn(up):
    """(3, 3) rotation Q taking the y-up frame (x, y, z) to ``up``'s
    (R, U, F): its columns."""
    return np.stack(up_frame(up), axis=1)


@pytest.fixture(scope="module")
def lumpy():
    """An icosphere squashed and sheared so that no turn or mirror maps it
    onto itself, plus a nose towards +z (the front) and a hat towards +y."""
    m = procedural.icosphere(4)
    v = m.vertices * (1.0, 1.3, 0.8)
    v[:, 0] += 0.25 * v[:, 1] ** 2
    v[:, 2] += 0.5 * np.clip(v[:, 2], 0.6, None) - 0.3
    v[:, 1] += 0.6 * np.clip(v[:, 1] - 0.9, 0.0, None)
    return Mesh(vertices=v, faces=m.faces)


def turned(mesh, up):
    return Mesh(vertices=mesh.vertices @ turn(up).T, faces=mesh.faces)


# ---------------------------------------------------------------- frames


@pytest.mark.parametrize("up", UP_AXES)
def test_each_up_frame_is_a_right_handed_signed_axis_frame_with_that_up(up):
    right, upv, front = up_frame(up)
    np.testing.assert_array_equal(upv, AXIS[up])
    q = turn(up)
    np.testing.assert_array_equal(q.T @ q, np.eye(3))
    assert np.linalg.det(q) == 1.0
    np.testing.assert_array_equal(np.cross(right, upv), front)
    assert set(q.reshape(-1)) <= {0.0, 1.0, -1.0}
    # The shortest turn from +y to U: the axes perpendicular to both stay.
    kept = np.cross(AXIS["+y"], AXIS[up])
    if np.any(kept):
        np.testing.assert_array_equal(q @ kept, kept)


def test_y_and_z_are_the_frames_they_always_were():
    # (R, U, F) as the billboard and the viewer hard-coded them before.
    for up, frame in {"y": ((1, 0, 0), (0, 1, 0), (0, 0, 1)), "z": ((1, 0, 0), (0, 0, 1), (0, -1, 0))}.items():
        for a, b in zip(up_frame(up), frame):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(up_frame("+" + up), frame):
            np.testing.assert_array_equal(a, b)


def test_spellings():
    assert [up_axis(u) for u in ("y", "+y", "z", "+z", "+x", "-x", "-y", "-z")] == [
        "y",
        "y",
        "z",
        "z",
        "+x",
        "-x",
        "-y",
        "-z",
    ]
    for bad in ("x", "w", "", "+w", "Y", "++y", None):
        with pytest.raises(OptionError, match="up"):
            up_axis(bad)


@pytest.mark.parametrize("up", UP_AXES)
def test_a_vector_in_y_up_terms_is_placed_in_the_up_frame(up):
    v = (0.3, 0.6, 1.0)
    assert from_up_frame(v, up) == tuple(turn(up) @ v)
    assert from_up_frame(v, "y") == v


# ---------------------------------------------------------------- sweep


@pytest.mark.parametrize("up", UP_AXES)
def test_the_sweep_circles_the_up_axis(up):
    right, upv, front = up_frame(up)
    for az in (0, 37, 180, 300):
        np.testing.assert_allclose(sweeping.light_direction(az, 90, up), upv, atol=1e-15)
        np.testing.assert_allclose(sweeping.light_direction(az, -90, up), -upv, atol=1e-15)
    np.testing.assert_array_equal(sweeping.light_direction(0, 0, up), front)
    np.testing.assert_allclose(sweeping.light_direction(90, 0, up), right, atol=1e-15)
    assert sweeping.front_view(up) == tuple(front)
    # Always the y formula turned: L(a, E) = Q L_y(a, E).
    for az, el in ((20, 30), (250, -60)):
        np.testing.assert_allclose(
            sweeping.light_direction(az, el, up), turn(up) @ sweeping.light_direction(az, el, "y"), atol=0
        )


def test_the_sweep_keeps_cli_md_formulas_to_the_bit():
    for az, el in ((0, 30), (10, 30), (123.4, -17), (350, 89)):
        a, e = math.radians(az), math.radians(el)
        assert sweeping.light_direction(az, el, "y") == (
            math.cos(e) * math.sin(a),
            math.sin(e),
            math.cos(e) * math.cos(a),
        )
        assert sweeping.light_direction(az, el, "z") == (
            math.cos(e) * math.sin(a),
            -math.cos(e) * math.cos(a),
            math.sin(e),
        )


# ---------------------------------------------------------------- billboard


@pytest.mark.parametrize("up", UP_AXES)
def test_view_frames_turn_with_the_up_axis(up):
    q = turn(up)
    for az, el in ((0, 0), (90, 0), (30, 20), (200, -75), (0, 90), (0, -90)):
        for a, b in zip(bb.view_basis(az, el, up), bb.view_basis(az, el, "y")):
            np.testing.assert_array_equal(a, q @ b)
        direction = bb.view_direction(az, el, up)
        assert bb.view_angles(direction, up) == pytest.approx(
            bb.view_angles(bb.view_direction(az, el, "y"), "y"), abs=1e-9
        )


@pytest.mark.parametrize("up", UP_AXES)
def test_a_billboard_of_the_turned_mesh_about_its_up_is_the_y_up_billboard(lumpy, up):
    """Coverage equal but for a few silhouette pixels at most (Embree need
    not be bit-symmetric under axis permutations; measured: none differ);
    normals, turned back, equal to float32 rounding."""
    q = turn(up)
    views = ["front", "left", "top", "30,20", "200,-45"]
    reference = bb.render_sheet(lumpy, views, size=48, up="y", samples=4).pixels
    other = bb.render_sheet(turned(lumpy, up), views, size=48, up=up, samples=4).pixels
    alpha_a, alpha_b = reference[..., 3], other[..., 3]
    assert alpha_a.sum() > 0.2 * alpha_a.size  # the views see the mesh
    assert np.abs(alpha_a - alpha_b).max() <= 0.25 + 1e-6  # at most one sample of four
    assert (alpha_a != alpha_b).mean() < 0.001
    both = (alpha_a > 0) & (alpha_b > 0)
    # Turned back in float64 before decoding (arccos near 1 of float32 would
    # show 0.03 deg of noise): measured agreement 4e-6.
    n_a = 2.0 * reference[..., :3].astype(np.float64)[both] - 1.0
    n_b = (2.0 * other[..., :3].astype(np.float64)[both] - 1.0) @ q  # Q^T n
    assert np.abs(n_a - n_b).max() < 1e-4


@pytest.mark.parametrize("up", ["+y", "+z"])
def test_plus_y_and_plus_z_billboards_are_y_and_z_to_the_bit(lumpy, up):
    a = bb.render(lumpy, "30,20", size=24, up=up)
    b = bb.render(lumpy, "30,20", size=24, up=up[1])
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("up", UP_AXES)
def test_octahedral_atlases_turn_with_the_up_axis(up):
    q = turn(up)
    for a, b in zip(bb.octahedral_views(5, up), bb.octahedral_views(5, "y")):
        np.testing.assert_allclose(a.direction, q @ b.direction, atol=1e-15)
        assert a.view.name == b.view.name


# ---------------------------------------------------------------- commands


@pytest.fixture(scope="module")
def lumpy_files(tmp_path_factory, lumpy):
    """The lumpy mesh turned to each up axis, as OBJ files."""
    from toonbake.meshio import write_obj

    d = tmp_path_factory.mktemp("up-axes")
    for up in UP_AXES:
        write_obj(d / f"lumpy{up}.obj", turned(lumpy, up))
    return d


@pytest.mark.parametrize("up", UP_AXES)
def test_preview_defaults_turn_with_the_up_axis(run, lumpy_files, tmp_path, up):
    """The default camera (30,20) and the default light are in the up frame:
    the turned mesh previews exactly as the unturned one does with y."""
    from toonbake.imageio import read_image

    for name, axis in (("ref", "y"), ("up", up)):
        mesh = lumpy_files / f"lumpy{'+y' if name == 'ref' else up}.obj"
        r = run("preview", mesh, "-o", tmp_path / f"{name}.png", "--size", "48", "--up", axis, "-q")
        assert r.code == 0, r.err
    reference, image = (read_image(tmp_path / f"{n}.png").pixels for n in ("ref", "up"))
    assert reference[..., 3].mean() > 0.2
    difference = np.abs(reference.astype(np.float64) - image.astype(np.float64)).max(axis=-1)
    assert (difference > 1.5 / 255).mean() < 0.002
    (frame,) = json.loads((tmp_path / "up.json").read_text())["frames"]
    right, upv, front = up_frame(up)
    # The up axis at the image's top: image up is U tilted by the 20 deg elevation.
    assert np.dot(frame["camera"]["up"], upv) == pytest.approx(math.cos(math.radians(20)))
    assert np.dot(frame["camera"]["right"], upv) == pytest.approx(0.0, abs=1e-12)
    assert frame["light"] == pytest.approx(list(from_up_frame((0.3, 0.6, 1.0), up)))


def test_preview_light_space_view_keeps_the_default_in_the_camera_frame(run, lumpy_files, tmp_path):
    r = run(
        "preview",
        lumpy_files / "lumpy-x.obj",
        "-o",
        tmp_path / "v.png",
        "--size",
        "16",
        "--up",
        "-x",
        "--light-space",
        "view",
        "-q",
    )
    assert r.code == 0, r.err
    (frame,) = json.loads((tmp_path / "v.json").read_text())["frames"]
    expected = (
        0.3 * np.array(frame["camera"]["right"])
        + 0.6 * np.array(frame["camera"]["up"])
        + np.array(frame["camera"]["direction"])
    )
    np.testing.assert_allclose(frame["light"], expected, atol=1e-12)


@pytest.mark.parametrize("up", ["-x", "-z"])
def test_billboard_cli_of_the_turned_mesh(run, lumpy_files, tmp_path, up):
    from toonbake.imageio import read_image

    r = run(
        "billboard",
        lumpy_files / f"lumpy{up}.obj",
        "-o",
        tmp_path / "b.png",
        "--view",
        "30,20",
        "--size",
        "32",
        "--up",
        up,
        "-q",
    )
    assert r.code == 0, r.err
    report = json.loads((tmp_path / "b.json").read_text())
    assert report["camera"]["up"] == up
    image = read_image(tmp_path / "b.png")
    assert image.attributes["toonbake:up"] == up
    r = run(
        "billboard", lumpy_files / "lumpy+y.obj", "-o", tmp_path / "ref.png", "--view", "30,20", "--size", "32", "-q"
    )
    reference = read_image(tmp_path / "ref.png")
    np.testing.assert_array_equal(reference.pixels[..., 3], image.pixels[..., 3])


@pytest.mark.parametrize("command", ["billboard", "preview"])
def test_plus_y_writes_the_bytes_of_y(run, lumpy_files, tmp_path, command):
    for up in ("y", "+y"):
        (tmp_path / up).mkdir()
        extra = ["--view", "front"] if command == "billboard" else []
        r = run(
            command,
            lumpy_files / "lumpy+y.obj",
            "-o",
            tmp_path / up / "out.png",
            "--size",
            "16",
            "--up",
            up,
            *extra,
            "-q",
        )
        assert r.code == 0, r.err
    for name in ("out.png", "out.json"):
        assert (tmp_path / "y" / name).read_bytes() == (tmp_path / "+y" / name).read_bytes()


def test_sweep_about_minus_x(run, tmp_path):
    """Frame k of a sweep about -x is shade with that frame's light."""
    from toonbake.imageio import write_image

    normals = np.zeros((8, 8, 4), np.float32)
    normals[..., :3] = (np.array(up_frame("-x")[1]) + 1) / 2  # every texel faces -x
    normals[..., 3] = 1
    write_image(tmp_path / "n.exr", normals, dtype="half", colorspace="linear")
    r = run(
        "sweep",
        tmp_path / "n.exr",
        "-o",
        tmp_path / "f.%d.exr",
        "--frames",
        2,
        "--elevation",
        90,
        "--up",
        "-x",
        "--ramp",
        "two-tone",
        "-q",
    )
    assert r.code == 0, r.err
    r = run("shade", tmp_path / "n.exr", "-o", tmp_path / "lit.exr", "--light", "-1,0,0", "--ramp", "two-tone", "-q")
    assert r.code == 0, r.err
    from toonbake.imageio import read_image

    lit = read_image(tmp_path / "lit.exr").pixels
    for k in range(2):
        np.testing.assert_array_equal(read_image(tmp_path / f"f.{k}.exr").pixels, lit)


@pytest.mark.parametrize("command", ["billboard", "preview", "sweep", "view", "export"])
@pytest.mark.parametrize("bad", ["x", "w", "+w", "Y", "--", "y,z"])
def test_bad_up_spellings_exit_2_with_one_line(run, lumpy_files, tmp_path, monkeypatch, command, bad):
    monkeypatch.chdir(tmp_path)
    mesh = lumpy_files / "lumpy+y.obj"
    args = {
        "billboard": [mesh, "-o", "b.png"],
        "preview": [mesh, "-o", "p.png"],
        "sweep": [mesh, "-o", "f.%d.png"],
        "view": [mesh, "-o", "v.html"],
        "export": [mesh, "--texture", mesh, "-o", "e.glb"],
    }[command]
    r = run(command, *args, f"--up={bad}")
    assert r.code == 2, r
    assert r.err.count("\n") == 1 and r.err.startswith("toonbake: error:") and "--up" in r.err and "+x, -x" in r.err
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- view and export


@pytest.mark.parametrize("up", UP_AXES)
def test_the_viewer_page_carries_the_up_frame_and_the_default_light(run, lumpy_files, tmp_path, up):
    out = tmp_path / "v.html"
    assert run("view", lumpy_files / f"lumpy{up}.obj", "-o", out, "--size", "32x24", "--up", up, "-q").code == 0
    config = json.loads(out.read_text().split('id="config">', 1)[1].split("</script>", 1)[0])
    assert config["up"] == up_axis(up)
    for key, axis in zip("RUF", up_frame(up)):
        assert config["axes"][key] == list(axis)
    light = np.array(from_up_frame((0.3, 0.6, 1.0), up))
    np.testing.assert_allclose(config["light"], light / np.linalg.norm(light), atol=1e-7)


@pytest.mark.parametrize("up", UP_AXES)
def test_export_node_rotation_stands_the_up_frame_in_gltf_axes(up):
    from toonbake import gltf

    q = gltf.UP_ROTATIONS.get(up_axis(up), [0.0, 0.0, 0.0, 1.0])
    x, y, z, w = q
    # The rotation matrix of the unit quaternion (x, y, z, w).
    m = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    right, upv, front = up_frame(up)
    np.testing.assert_allclose([m @ right, m @ upv, m @ front], np.eye(3), atol=1e-15)


@pytest.mark.parametrize("up", ["-x", "+z"])
def test_the_viewer_orbits_about_the_up_axis(browser, run, lumpy_files, tmp_path, up):
    """The page's own camera formulas (after a drag) and light sliders use
    the up frame: the turned mesh orbits and relights as the unturned one
    does with y."""
    from browser import canvas_pixels, open_page

    shots = []
    for name, axis in (("ref", "y"), ("up", up)):
        out = tmp_path / f"{name}.html"
        mesh = lumpy_files / f"lumpy{'+y' if name == 'ref' else up}.obj"
        assert run("view", mesh, "-o", out, "--size", "160x120", "--up", axis, "-q").code == 0
        page = open_page(browser, out.as_uri())
        first = canvas_pixels(page, "#view").copy()
        box = page.locator("#view").bounding_box()
        x, y = box["x"] + 0.5 * box["width"], box["y"] + 0.5 * box["height"]
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x + 30, y + 10, steps=4)
        page.mouse.up()
        page.evaluate("""() => { const s = document.getElementById('light-az');
            s.value = String((+s.value + 150) % 360); s.dispatchEvent(new Event('input')); }""")
        page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        assert page.evaluate("window.__toonbake.state.moved")
        shots.append((first, canvas_pixels(page, "#view").copy()))
        page.close()
    (ref_first, ref_moved), (up_first, up_moved) = shots
    assert (np.abs(ref_moved.astype(int) - ref_first).max(-1) > 8).mean() > 0.02  # the drag and the slider changed it
    for a, b in ((ref_first, up_first), (ref_moved, up_moved)):
        assert (np.abs(a.astype(int) - b).max(-1) > 8).mean() < 0.005
