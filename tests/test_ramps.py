"""Ramps: sampling conventions (method.md), built-ins, ramp images, choices."""

import numpy as np
import pytest

from toonbake import ramps
from toonbake.errors import InputError, OptionError
from toonbake.imageio import write_image

FOUR = ramps.Ramp(np.array([0.0, 0.25, 0.5, 1.0]))


@pytest.mark.parametrize(
    "t, expected",
    [
        (-0.5, 0.0),
        (0.0, 0.0),
        (0.2499, 0.0),
        (0.25, 0.25),
        (0.5, 0.5),
        (0.7499, 0.5),
        (0.75, 1.0),
        (1.0, 1.0),
        (1.5, 1.0),
    ],
)
def test_nearest_is_texel_floor_t_n_clamped(t, expected):
    assert ramps.sample(FOUR, np.array([t]), filter="nearest")[0, 0] == expected


@pytest.mark.parametrize(
    "t, expected",
    [
        (0.0, 0.0),  # below the first centre: clamp to edge
        (0.125, 0.0),  # centre of texel 0
        (0.25, 0.125),  # halfway between centres 0 and 1
        (0.3, 0.25 * 0.7),  # x = 0.7 of the way from texel 0 to 1
        (0.625, 0.5),  # centre of texel 2
        (0.75, 0.75),  # halfway between 0.5 and 1.0
        (0.875, 1.0),
        (1.0, 1.0),
    ],
)
def test_linear_is_gpu_style_with_texel_centres(t, expected):
    assert ramps.sample(FOUR, np.array([t]), filter="linear")[0, 0] == pytest.approx(expected, abs=1e-7)


def test_one_texel_ramp_is_constant_for_both_filters():
    ramp = ramps.Ramp(np.array([[0.2, 0.4, 0.6]]))
    t = np.linspace(-1, 2, 7)
    for f in ramps.FILTERS:
        assert np.array_equal(ramps.sample(ramp, t, filter=f), np.tile([[0.2, 0.4, 0.6]], (7, 1)).astype(np.float32))


@pytest.mark.parametrize("channels", [1, 3, 4])
def test_gather_matches_fancy_indexing(channels):
    rng = np.random.default_rng(3)
    table = rng.random((37, channels)).astype(np.float32)
    index = rng.integers(0, 37, size=(5, 6))
    assert np.array_equal(ramps.gather(table, index), table[index])


def test_unknown_filter_is_an_option_error():
    with pytest.raises(OptionError, match="filter"):
        ramps.sample(FOUR, np.array([0.5]), filter="cubic")


def test_ramp_values_are_frozen_and_checked():
    with pytest.raises(ValueError):
        FOUR.values[0] = 1.0
    with pytest.raises(ValueError):
        ramps.Ramp(np.zeros((4, 2)))
    with pytest.raises(ValueError):
        ramps.Ramp(np.array([0.0, np.nan]))


def test_two_tone_shadow_exactly_where_ndl_is_not_positive():
    base = np.array([0.8, 0.6, 0.4], np.float32)
    ramp = ramps.two_tone(base)
    assert ramp.ndl == "clamp" and ramp.size == ramps.BUILTIN_SIZE
    t = np.array([-1.0, -0.01, 0.0, 1.0 / ramps.BUILTIN_SIZE, 0.3, 1.0])
    got = ramps.sample(ramp, t)
    np.testing.assert_array_equal(got[:3], np.tile(0.5 * base, (3, 1)))
    np.testing.assert_array_equal(got[3:], np.tile(base, (3, 1)))


def test_three_tone_bands():
    base = np.array([1.0, 0.5, 0.25], np.float32)
    got = ramps.sample(ramps.three_tone(base), np.array([0.0, 0.01, 0.4999, 0.5, 0.9]))
    np.testing.assert_allclose(got, [0.45 * base, 0.72 * base, 0.72 * base, base, base], atol=1e-7)


def test_cool_warm_follows_gooch_with_the_half_mapping():
    kd = np.array([0.5, 0.3, 0.9])
    ramp = ramps.cool_warm(kd)
    assert ramp.ndl == "half"
    k_cool = np.array([0.0, 0.0, 0.4]) + 0.2 * kd
    k_warm = np.array([0.4, 0.4, 0.0]) + 0.6 * kd
    # At every texel centre the linear filter gives the formula exactly.
    t = (np.arange(0, ramp.size, 97) + 0.5) / ramp.size
    expected = t[:, None] * k_warm + (1 - t[:, None]) * k_cool
    np.testing.assert_allclose(ramps.sample(ramp, t, filter="linear"), expected, atol=1e-6)
    # Its ends: cool facing away from the light, warm towards it.
    ends = ramps.sample(ramp, np.array([0.0, 1.0]), filter="linear")
    np.testing.assert_allclose(ends, [k_cool, k_warm], atol=1e-3)


def test_base_color_tints_and_is_checked():
    assert np.allclose(ramps.builtin("two-tone", base_color=(1, 0, 0)).values[-1], [1, 0, 0])
    with pytest.raises(OptionError, match="base_color"):
        ramps.two_tone((2.0, 0.0, 0.0))


def test_unknown_builtin_names_the_option():
    with pytest.raises(OptionError, match="ramp: unknown ramp 'sepia'"):
        ramps.builtin("sepia")


@pytest.mark.parametrize("threshold", [0.05, 0.12, 0.3])
def test_step_edge_turns_from_dark_to_one_at_the_threshold(threshold):
    edge = ramps.step_edge(threshold)
    m = np.array([threshold + 0.002, threshold + 0.0005, threshold - 0.0005, threshold - 0.002, 0.0, -0.4])
    w = ramps.sample(edge, 1.0 - m)[:, 0]
    np.testing.assert_array_equal(w, [0, 0, 1, 1, 1, 1])


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan")])
def test_step_edge_rejects_thresholds_outside_0_1(bad):
    with pytest.raises(OptionError, match="edge_threshold"):
        ramps.step_edge(bad)


def test_packed_image_gives_shade_row_and_edge_row():
    pixels = np.zeros((2, 3, 4), np.float32)
    pixels[0, :, :3] = [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]]
    pixels[1, :, :3] = [[0.0] * 3, [0.5] * 3, [1.0] * 3]
    shade, edge = ramps.from_pixels(pixels, source="r.png")
    np.testing.assert_array_equal(shade.values, pixels[0, :, :3])
    assert edge.channels == 1
    np.testing.assert_array_equal(edge.values[:, 0], [0.0, 0.5, 1.0])


def test_grey_ramp_image_is_replicated_and_a_coloured_edge_row_kept():
    shade, edge = ramps.from_pixels(np.array([[0.2, 0.8]], np.float32), source="g.png")
    np.testing.assert_array_equal(shade.values, np.float32([[0.2] * 3, [0.8] * 3]))
    assert edge is None
    pixels = np.ones((2, 2, 3), np.float32)
    pixels[1, 0] = [0.0, 0.5, 1.0]
    assert ramps.from_pixels(pixels, source="c.png")[1].channels == 3


@pytest.mark.parametrize("shape", [(3, 8, 3), (8, 1, 3)])
def test_wrong_shape_ramp_image_is_an_input_error_naming_the_file(shape):
    with pytest.raises(InputError, match=r"bad\.png: a ramp image must be n x 1 or n x 2"):
        ramps.from_pixels(np.zeros(shape, np.float32), source="bad.png")


def test_edge_ramp_file_must_be_one_row(tmp_path):
    path = tmp_path / "edge.png"
    write_image(path, np.zeros((2, 8, 3), np.float32), dtype="uint8")
    with pytest.raises(InputError, match="must be n x 1 texels"):
        ramps.load_edge(path)


def test_ramp_png_is_used_as_stored(tmp_path):
    values = np.array([[[0, 64, 255], [17, 200, 3]]], np.uint8)
    path = tmp_path / "ramp.png"
    write_image(path, values.astype(np.float32) / 255, dtype="uint8", colorspace="srgb")
    shade, edge = ramps.load(path)
    assert edge is None
    np.testing.assert_array_equal(np.rint(shade.values * 255), values[0])


def _packed(tmp_path):
    pixels = np.ones((2, 4, 3), np.float32)
    pixels[1, 0] = 0.0
    path = tmp_path / "packed.png"
    write_image(path, pixels, dtype="uint8")
    return str(path)


def test_choose_precedence(tmp_path):
    packed = _packed(tmp_path)
    edge_file = tmp_path / "edge.png"
    write_image(edge_file, np.full((1, 5, 3), 0.5, np.float32), dtype="uint8")

    builtin = ramps.choose("three-tone")
    assert builtin.shade.name == "three-tone" and builtin.edge.name == "step(0.03)" and builtin.files == ()
    from_packed = ramps.choose(packed)
    assert from_packed.edge.name == "packed.png (row 1)" and from_packed.files == (packed,)
    assert ramps.choose(packed, edge_threshold=0.2).edge.name == "step(0.2)"
    chosen = ramps.choose(packed, edge_ramp=str(edge_file))
    assert chosen.edge.name == "edge.png" and chosen.edge.size == 5 and chosen.files == (packed, str(edge_file))
    assert ramps.choose(packed, no_edges=True).edge is None


@pytest.mark.parametrize(
    "kwargs, option",
    [
        ({"ramp": "sepia"}, "ramp"),
        ({"ramp": "two-tone", "edge_ramp": "e.png", "edge_threshold": 0.1}, "edge_threshold"),
        ({"ramp": "two-tone", "no_edges": True, "edge_threshold": 0.1}, "edge_threshold"),
        ({"ramp": "two-tone", "no_edges": True, "edge_ramp": "e.png"}, "edge_ramp"),
    ],
)
def test_choose_rejects_contradictions(kwargs, option):
    with pytest.raises(OptionError, match=f"^{option}:"):
        ramps.choose(**kwargs)


def test_base_color_with_a_ramp_file_is_rejected(tmp_path):
    with pytest.raises(OptionError, match="base_color"):
        ramps.choose(_packed(tmp_path), base_color=(1, 0, 0))
