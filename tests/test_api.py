"""The public top level (toonbake/__init__.py) and its friendly functions
(toonbake/api.py): lazy, complete, and equal to the commands of their names."""

import importlib.util
import subprocess
import sys

import numpy as np
import pytest

import toonbake
from toonbake import procedural, ramps
from toonbake.errors import OptionError
from toonbake.imageio import read_image, write_image, write_shaded


@pytest.fixture(scope="module")
def sphere_map(tmp_path_factory):
    """A billboard of a sphere (silhouette, every normal direction facing
    the camera) as the billboard command writes it: 16-bit PNG with its kind."""
    path = tmp_path_factory.mktemp("api") / "sphere.normals.png"
    pixels = toonbake.billboard(procedural.icosphere(3), "front", size=48)
    write_image(path, pixels, dtype="uint16", attributes={"toonbake:kind": "billboard"})
    return path


def test_import_is_lazy():
    """``import toonbake`` loads no stage and no native backend (``--help`` stays instant)."""
    code = "import sys, toonbake; print(sorted(m for m in sys.modules if m.startswith('toonbake') or m in ('numpy', 'OpenImageIO', 'embreex')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['toonbake']"


def test_every_exported_name_resolves_and_is_listed():
    for name in toonbake.__all__:
        assert getattr(toonbake, name) is not None
        assert name in dir(toonbake)
    expected = {
        "load_mesh",
        "bake",
        "BakeSettings",
        "shade",
        "sweep",
        "billboard",
        "preview",
        "export_glb",
        "read_image",
        "write_image",
        "write_shaded",
        "ramps",
    }
    assert expected <= set(toonbake.__all__)
    assert ("write_bake" in toonbake.__all__) == (importlib.util.find_spec("toonbake.bakefiles") is not None)
    star = subprocess.run(
        [sys.executable, "-c", "from toonbake import *; print(callable(shade), ramps.__name__)"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert star.stdout.split() == ["True", "toonbake.ramps"]
    with pytest.raises(AttributeError, match="no attribute 'nonesuch'"):
        toonbake.nonesuch  # noqa: B018


def test_stage_names_stay_modules_and_are_callable():
    from toonbake import shade as shading

    assert shading is toonbake.shade and shading.prepare is toonbake.shade.prepare
    for name in ("bake", "shade", "sweep", "billboard", "preview"):
        stage = getattr(toonbake, name)
        assert stage.__name__ == f"toonbake.{name}" and callable(stage)
    assert toonbake.bake.__wrapped__ is toonbake.bake.bake


def test_shade_of_a_file_equals_the_command(run, sphere_map, tmp_path):
    """Same defaults (light, edge step auto, silhouette from the header), same bytes."""
    assert run("shade", sphere_map, "-o", tmp_path / "cli.png", "--ramp", "three-tone", "-q").code == 0
    write_shaded(tmp_path / "api.png", toonbake.shade(sphere_map, ramp="three-tone"))
    assert (tmp_path / "api.png").read_bytes() == (tmp_path / "cli.png").read_bytes()


def test_shade_takes_a_ramp_as_name_object_texels_or_image_file(sphere_map, tmp_path):
    pixels = read_image(sphere_map)
    by_name = toonbake.shade(pixels, ramp="cool-warm")
    assert np.array_equal(by_name, toonbake.shade(pixels, ramp=ramps.builtin("cool-warm")))
    texels = ramps.builtin("two-tone").values
    assert np.array_equal(toonbake.shade(pixels, ramp=texels), toonbake.shade(pixels, ramp="two-tone"))
    ramp_file = tmp_path / "ramp.png"
    write_image(ramp_file, texels[None, ::8], dtype="uint8")
    assert np.array_equal(toonbake.shade(pixels, ramp=ramp_file), toonbake.shade(pixels, ramp=ramps.load(ramp_file)[0]))
    with pytest.raises(OptionError, match="neither a built-in ramp"):
        toonbake.shade(pixels, ramp="pastel")


def test_the_array_function_takes_a_ramp_name():
    """shade.shade and shade_prepared took only Ramp objects (a name raised AttributeError)."""
    flat = np.tile(np.float32([0.5, 0.5, 1.0, 1.0]), (6, 6, 1))
    by_name = toonbake.shade.shade(flat, (0, 0, 1), ramp="three-tone", edge_ramp=None)
    assert np.array_equal(
        by_name, toonbake.shade.shade(flat, (0, 0, 1), ramp=ramps.builtin("three-tone"), edge_ramp=None)
    )
    with pytest.raises(OptionError, match="unknown ramp 'pastel'"):
        toonbake.shade.shade(flat, (0, 0, 1), ramp="pastel", edge_ramp=None)


def test_shade_rejects_an_unknown_keyword(sphere_map):
    with pytest.raises(TypeError, match="'colour'"):
        toonbake.shade(sphere_map, colour=(1, 0, 0))


def test_sweep_frames_are_shade_with_each_light(sphere_map):
    from toonbake.sweep import front_view, sweep_lights

    frames = toonbake.sweep(sphere_map, 3, elevation=20.0, up="z", specular=0.9)
    for frame, light in zip(frames, sweep_lights(3, elevation=20.0, up="z"), strict=True):
        assert np.array_equal(frame, toonbake.shade(sphere_map, light.light, specular=0.9, view=front_view("z")))


def test_sweep_frames_equal_the_command(run, sphere_map, tmp_path):
    assert run("sweep", sphere_map, "-o", tmp_path / "f.%d.png", "--frames", 2, "-q").code == 0
    for k, frame in enumerate(toonbake.sweep(sphere_map, 2)):
        write_shaded(tmp_path / "api.png", frame)
        assert (tmp_path / "api.png").read_bytes() == (tmp_path / f"f.{k}.png").read_bytes()


def test_billboard_of_a_path_equals_the_command(run, tmp_path):
    from toonbake.meshio import write_obj

    write_obj(tmp_path / "ball.obj", procedural.icosphere(2))
    assert (
        run("billboard", tmp_path / "ball.obj", "-o", tmp_path / "cli.exr", "--view", "30,10", "--size", 24, "-q").code
        == 0
    )
    cli = read_image(tmp_path / "cli.exr").pixels
    api = toonbake.billboard(tmp_path / "ball.obj", "30,10", size=24)
    np.testing.assert_array_equal(api, cli)  # the command's EXR is float: nothing is rounded


def test_preview_of_a_flat_map_on_a_quad():
    """A quad facing the camera with a flat map lit head-on is the ramp's lit
    colour where the quad covers the pixel fully."""
    flat = np.tile(np.float32([0.5, 0.5, 1.0, 1.0]), (8, 8, 1))
    rgba = toonbake.preview(procedural.quad(), flat, view="front", size=16, light=(0, 0, 1), no_edges=True)
    full = rgba[..., 3] == 1.0
    # The unit quad spans 16 / (sqrt(2) (1 + 2 margin)) = 10.9 px of the
    # framing sphere's diameter: at least 9 x 9 pixels lie wholly inside it.
    assert full.sum() >= 81
    np.testing.assert_array_equal(
        rgba[full][:, :3], np.broadcast_to(ramps.builtin("two-tone").values[-1], (full.sum(), 3))
    )


def test_export_glb_embeds_a_texture_file_as_is(tmp_path):
    from toonbake.gltf import check_document, read_glb

    texture = tmp_path / "atlas.png"
    write_shaded(texture, np.full((4, 4, 4), 0.25, np.float32))
    size = toonbake.export_glb(tmp_path / "quad.glb", procedural.quad(), texture)
    document, binary = read_glb((tmp_path / "quad.glb").read_bytes())
    check_document(document, binary)
    assert size == (tmp_path / "quad.glb").stat().st_size and texture.read_bytes() in binary
    assert document["meshes"][0]["name"] == "quad"


def test_help_of_a_stage_opens_with_its_functions_numpydoc_docstring():
    """``help(toonbake.bake)``: the function's Parameters/Returns/Examples
    first (the examples run in tests/test_doctests.py), the module's notes after."""
    import pydoc

    text = pydoc.render_doc(toonbake.bake, renderer=pydoc.plaintext)
    head = text[: text.index("The module")]
    for section in ("Parameters\n", "Returns\n", "Examples\n", ">>> result = bake("):
        assert section in head, section
    assert "Stages (each a function over arrays" in text  # the module's own notes follow
