"""Light sweeps: the formula of cli.md, frames equal to shade, previews."""

import math

import numpy as np
import pytest
from PIL import Image
from test_shade import SHADE_RAMP, crease_map

from toonbake import animation, ramps, shade, sweep
from toonbake.errors import OptionError
from toonbake.imageio import read_image, write_shaded


def formula(azimuth, elevation, up):
    a, e = math.radians(azimuth), math.radians(elevation)
    if up == "y":
        return (math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a))
    return (math.cos(e) * math.sin(a), -math.cos(e) * math.cos(a), math.sin(e))


@pytest.mark.parametrize("up", ["y", "z"])
def test_lights_follow_the_formula(up):
    lights = sweep.sweep_lights(7, elevation=25.0, start_azimuth=10.0, up=up)
    assert [l.index for l in lights] == list(range(7))
    for k, light in enumerate(lights):
        assert light.azimuth == pytest.approx(10.0 + 360.0 * k / 7)
        assert light.elevation == 25.0
        np.testing.assert_allclose(light.light, formula(10.0 + 360.0 * k / 7, 25.0, up), atol=1e-15)
        assert np.linalg.norm(light.light) == pytest.approx(1.0)


def test_axes_of_the_formula():
    np.testing.assert_allclose(sweep.light_direction(0, 0, "y"), (0, 0, 1), atol=1e-15)
    np.testing.assert_allclose(sweep.light_direction(90, 0, "y"), (1, 0, 0), atol=1e-15)
    np.testing.assert_allclose(sweep.light_direction(0, 90, "y"), (0, 1, 0), atol=1e-15)
    np.testing.assert_allclose(sweep.light_direction(0, 0, "z"), (0, -1, 0), atol=1e-15)
    np.testing.assert_allclose(sweep.light_direction(90, 0, "z"), (1, 0, 0), atol=1e-15)
    np.testing.assert_allclose(sweep.light_direction(0, 90, "z"), (0, 0, 1), atol=1e-15)


@pytest.mark.parametrize(
    "kwargs, option",
    [
        ({"frames": 0, "elevation": 30}, "frames"),
        ({"frames": 4, "elevation": 91}, "elevation"),
        ({"frames": 4, "elevation": 30, "up": "x"}, "up"),
        ({"frames": 4, "elevation": 30, "start_azimuth": float("inf")}, "start_azimuth"),
    ],
)
def test_bad_sweep_options(kwargs, option):
    frames = kwargs.pop("frames")
    with pytest.raises(OptionError, match=f"^{option}:"):
        sweep.sweep_lights(frames, **kwargs)


@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("jobs", [1, 2])
def test_every_frame_equals_shade_with_its_light(tmp_path, up, jobs):
    pixels = crease_map(40, 36)
    pixels[:4, :, 3] = 0
    edge = ramps.step_edge()
    lights = sweep.sweep_lights(5, elevation=35.0, start_azimuth=-20.0, up=up)
    prepared = shade.prepare(pixels, edge_ramp=edge, filter="linear")
    paths = [str(tmp_path / f"f{k}.png") for k in range(5)]
    previews = sweep.render_frames(
        prepared, lights, paths, ramp=SHADE_RAMP, filter="linear", bits=16, preview=lambda rgba: rgba, jobs=jobs
    )
    for k, _light in enumerate(lights):
        alone = shade.shade(
            pixels, formula(-20.0 + 72.0 * k, 35.0, up), ramp=SHADE_RAMP, edge_ramp=edge, filter="linear"
        )
        np.testing.assert_array_equal(previews[k], alone)
        write_shaded(str(tmp_path / "alone.png"), alone, bits=16)
        assert (tmp_path / "alone.png").read_bytes() == (tmp_path / f"f{k}.png").read_bytes()
    # The frames differ: the light moved.
    assert not np.array_equal(previews[0], previews[2])


def test_frames_are_16_bit_png_or_linear_exr(tmp_path):
    pixels = crease_map()
    prepared = shade.prepare(pixels, edge_ramp=None)
    lights = sweep.sweep_lights(2, elevation=10.0)
    paths = [str(tmp_path / "a.exr"), str(tmp_path / "b.png")]
    sweep.render_frames(prepared, lights[:1], paths[:1], ramp=SHADE_RAMP, bits=16)
    sweep.render_frames(prepared, lights[1:], paths[1:], ramp=SHADE_RAMP, bits=16)
    exr, png = read_image(paths[0]), read_image(paths[1])
    assert exr.attributes["oiio:ColorSpace"] == "lin_rec709_scene" and exr.bits == 16
    assert png.attributes["oiio:ColorSpace"] == "srgb_rec709_scene" and png.bits == 16


@pytest.mark.parametrize("pattern", ["out/rock.%04d.png", "f%d.exr", "100%%/x.%3d.png"])
def test_pattern_with_one_frame_field(pattern):
    assert sweep.check_pattern(pattern) == pattern


def test_frame_paths_and_sidecar():
    assert sweep.frame_path("out/rock.%04d.png", 7) == "out/rock.0007.png"
    assert sweep.frame_path("100%%/x.%d.png", 12) == "100%/x.12.png"
    assert sweep.sidecar_path("out/rock.%04d.png") == "out/rock.sweep.json"
    assert sweep.sidecar_path("out/%04d.png") == "out/sweep.sweep.json"
    assert sweep.sidecar_path("rock_%d.exr") == "rock.sweep.json"


@pytest.mark.parametrize("pattern", ["out/rock.png", "a%04d_%d.png", "a%s.png", "a%.png", "a%%d.png"])
def test_pattern_needs_exactly_one_frame_field(pattern):
    with pytest.raises(OptionError, match="^pattern:"):
        sweep.check_pattern(pattern)


# --- previews ------------------------------------------------------------------


def test_downsample_weights_colour_by_alpha():
    rgba = np.zeros((2, 4, 4), np.float32)
    rgba[0, 0] = [1, 0, 0, 1]  # one opaque red texel ...
    rgba[0, 1] = rgba[1, 0] = rgba[1, 1] = [0, 1, 0, 0]  # ... and transparent green
    rgba[:, 2:] = [0.2, 0.4, 0.6, 1.0]
    small = animation.downsample(rgba, 2)
    np.testing.assert_allclose(small, [[[1, 0, 0, 0.25], [0.2, 0.4, 0.6, 1.0]]], atol=1e-7)


def test_preview_factor():
    assert animation.preview_factor((1024, 512), 256) == 4
    assert animation.preview_factor((300, 200), 256) == 2
    assert animation.preview_factor((100, 80), 256) == 1
    assert animation.preview_factor((1024, 1024), 0) == 1


def test_contact_sheet_left_to_right_then_top_to_bottom():
    frames = [np.full((2, 3, 4), k / 10, np.float32) for k in range(5)]
    sheet = animation.contact_sheet(frames, columns=2)
    assert sheet.shape == (6, 6, 4)
    for k in range(5):
        r, c = divmod(k, 2)
        assert np.all(sheet[2 * r : 2 * r + 2, 3 * c : 3 * c + 3] == np.float32(k / 10))
    assert np.all(sheet[4:, 3:] == 0)  # the empty cell is transparent
    assert animation.sheet_layout(36, None) == (6, 6)
    assert animation.sheet_layout(5, 9) == (5, 1)


def _frames():
    out = []
    for k in range(3):
        f = np.zeros((8, 8, 4), np.float32)
        f[:, :, :3] = [0.9, 0.7, 0.5]
        f[:, : 2 * k + 1, :3] = [0.4, 0.3, 0.2]
        f[:, :, 3] = 1.0
        f[0] = 0.0  # transparent top row
        f[4, 4, :3] = 0.0  # a black outline texel stays black, not transparent
        out.append(f)
    return out


def test_apng_holds_every_frame_and_loops(tmp_path):
    frames = _frames()
    animation.write_apng(str(tmp_path / "a.png"), frames, fps=10)
    image = Image.open(tmp_path / "a.png")
    assert image.n_frames == 3 and image.info["loop"] == 0 and image.info["duration"] == 100
    for k, f in enumerate(frames):
        image.seek(k)
        np.testing.assert_array_equal(np.array(image.convert("RGBA")), np.rint(f * 255).astype(np.uint8))


def test_gif_holds_every_frame_with_transparency(tmp_path):
    frames = _frames()
    animation.write_gif(str(tmp_path / "a.gif"), frames, fps=12.5)
    image = Image.open(tmp_path / "a.gif")
    assert image.n_frames == 3 and image.info["loop"] == 0 and image.info["duration"] == 80
    for k, f in enumerate(frames):
        image.seek(k)
        got = np.array(image.convert("RGBA"))
        assert np.all(got[0, :, 3] == 0)
        np.testing.assert_array_equal(got[1:], np.rint(f[1:] * 255).astype(np.uint8))  # few colours: exact


def test_previews_are_deterministic(tmp_path):
    for name, write in (("a.png", animation.write_apng), ("a.gif", animation.write_gif)):
        write(str(tmp_path / name), _frames(), fps=12)
        first = (tmp_path / name).read_bytes()
        write(str(tmp_path / name), _frames(), fps=12)
        assert (tmp_path / name).read_bytes() == first


def test_bad_preview_values():
    with pytest.raises(OptionError, match="fps"):
        animation.write_gif("x.gif", _frames(), fps=0)
    with pytest.raises(OptionError, match="columns"):
        animation.sheet_layout(4, 0)
