"""``toonbake view`` options: bad ones exit 2 with one line and write nothing."""

import pytest

from toonbake import procedural
from toonbake.meshio import write_obj


@pytest.fixture(scope="module")
def low(tmp_path_factory):
    d = tmp_path_factory.mktemp("cliview")
    write_obj(d / "box.obj", procedural.relief_box(4))
    return d / "box.obj"


def test_writes_one_page(run, low, tmp_path):
    r = run("view", low, "-o", tmp_path / "box.html", "--size", "64x48")
    assert r.code == 0 and r.err.startswith("toonbake: wrote") and r.err.count("\n") == 1
    text = (tmp_path / "box.html").read_text()
    assert text.startswith("<!doctype html>") and "two-tone" in text and "cool-warm" in text
    assert [p.name for p in tmp_path.iterdir()] == ["box.html"]


def test_ramp_picker_lists_the_ramps_given(run, low, tmp_path):
    assert run("view", low, "-o", tmp_path / "p.html", "--ramp", "three-tone", "--ramp", "cool-warm", "-q").code == 0
    text = (tmp_path / "p.html").read_text()
    assert '"name":"three-tone"' in text and '"name":"cool-warm"' in text and '"name":"two-tone"' not in text


@pytest.mark.parametrize(
    "args, hint",
    [
        (["-o", "x.png"], "-o"),
        (["-o", "x.html", "--size", "0x3"], "--size"),
        (["-o", "x.html", "--view", "30"], "--view"),
        (["-o", "x.html", "--light", "0,0,0"], "--light"),
        (["-o", "x.html", "--bits", "8"], "--bits"),
        (["-o", "x.html", "--projection", "fisheye"], "--projection"),
        (["-o", "x.html", "--edge-width", "2"], "--edge-width"),
        (["-o", "x.html", "--ramp", "nope"], "--ramp"),
        (["-o", "x.html", "--crease-lines", "--crease-angle", "200"], "--crease-angle"),
        (["-o", "x.html", "--crease-lines", "--crease-angle", "-1"], "--crease-angle"),
        (["-o", "x.html", "--crease-lines", "--crease-angle", "sharp"], "--crease-angle"),
        (["-o", "x.html", "--crease-lines", "--outline-width", "0"], "--outline-width"),
        (["-o", "x.html", "--crease-lines", "--outline-width", "65"], "--outline-width"),
        (["-o", "x.html", "--crease-lines=yes"], "--crease-lines"),
    ],
)
def test_bad_options_exit_2_with_one_line(run, low, tmp_path, monkeypatch, args, hint):
    monkeypatch.chdir(tmp_path)
    r = run("view", low, *args)
    assert r.code == 2, r
    assert r.err.count("\n") == 1 and r.err.startswith("toonbake: error:") and hint in r.err
    assert list(tmp_path.iterdir()) == []


def test_maps_need_a_normal_map(run, low, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = run("view", low, "-o", "x.html", "--albedo", str(low))
    assert r.code == 2 and "--albedo" in r.err and "--normal-map" in r.err and r.err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def _config(path):
    import json

    return json.loads(path.read_text().split('id="config">', 1)[1].split("</script>", 1)[0])


@pytest.mark.parametrize("angle, count", [("89", 12), ("91", 0)])
def test_crease_lines_ship_the_edges_sharper_than_the_angle(run, tmp_path, angle, count):
    """A cube's 12 edges are 90-degree creases; its faces' diagonals are flat."""
    import trimesh

    from toonbake.meshio import Mesh

    cube = trimesh.creation.box()
    write_obj(tmp_path / "cube.obj", Mesh(vertices=cube.vertices, faces=cube.faces))
    assert (
        run(
            "view",
            tmp_path / "cube.obj",
            "-o",
            tmp_path / "on.html",
            "--size",
            "64x48",
            "--crease-lines",
            "--crease-angle",
            angle,
            "-q",
        ).code
        == 0
    )
    assert (
        run(
            "view", tmp_path / "cube.obj", "-o", tmp_path / "off.html", "--size", "64x48", "--crease-angle", angle, "-q"
        ).code
        == 0
    )
    on, off = _config(tmp_path / "on.html"), _config(tmp_path / "off.html")
    assert on["creases"]["count"] == off["creases"]["count"] == count
    assert on["creases"]["on"] and not off["creases"]["on"]
