"""Equations 1-5 (method.md) against an independent per-texel reference, and
the controls around them: alpha-aware stencil, degenerate texels, edge
threshold, width and colour, storage."""

import math

import numpy as np
import pytest

from toonbake import ramps, shade
from toonbake.errors import InputError, OptionError

# --- synthetic normal maps ---------------------------------------------------


def encode(normals):
    n = np.asarray(normals, np.float64)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    return (n + 1) / 2


def quantize8(encoded):
    """As an 8-bit PNG stores it and OpenImageIO reads it back: k * (1/255) in float32."""
    return np.rint(np.asarray(encoded) * 255).astype(np.float32) * np.float32(1 / 255)


def crease_map(height=14, width=17, alpha=None):
    """Encoded RGBA, 8-bit values: a ridge (two planes meeting at 90 degrees),
    a four-sided pyramid and a smooth bump, so the Laplacian sees sharp
    creases, a corner and gentle curvature."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    n = np.zeros((height, width, 3))
    n[..., 2] = 1.0
    ridge = x < width / 2
    n[ridge & (y < height / 2)] = [-1.0, 0.0, 1.0]
    n[ridge & (y >= height / 2)] = [1.0, 0.0, 1.0]
    cx, cy = width * 0.75, height * 0.3
    pyramid = (np.abs(x - cx) < 3) & (np.abs(y - cy) < 3)
    dx, dy = x - cx, y - cy
    facet = np.where(
        (np.abs(dx) > np.abs(dy))[..., None], np.sign(dx)[..., None] * [0.7, 0.0, 0.0], np.sign(dy)[..., None] * [0.0, -0.7, 0.0]
    )
    facet[..., 2] = 0.7
    n[pyramid] = facet[pyramid]
    bump = (~ridge) & (y > height * 0.6)
    n[bump, 0] = 0.3 * np.sin(x[bump] * 0.9)
    n[bump, 1] = 0.3 * np.cos(y[bump] * 0.7)
    out = np.ones((height, width, 4), np.float32)
    out[..., :3] = quantize8(encode(n))
    if alpha is not None:
        out[..., 3] = alpha
    return out


def flat_map(height, width, normal=(0.0, 0.0, 1.0)):
    out = np.ones((height, width, 4), np.float32)
    out[..., :3] = quantize8(encode(np.broadcast_to(normal, (height, width, 3))))
    return out


# --- the independent reference -------------------------------------------------


def ref_sample(values, t, filter):
    """method.md's sampling of an n-texel row, one texel at a time."""
    n = len(values)
    t = min(max(t, 0.0), 1.0)
    if filter == "nearest":
        return values[min(int(math.floor(t * n)), n - 1)]
    x = t * n - 0.5
    i0 = math.floor(x)
    f = x - i0
    a = values[min(max(i0, 0), n - 1)]
    b = values[min(max(i0 + 1, 0), n - 1)]
    return a * (1 - f) + b * f


def reference(pixels, light, shade_values, edge_values, filter, ndl="clamp", mode="literal"):
    """Equations 1-5 with explicit loops over texels and neighbours.

    mode: 'literal' (alpha ignored by the stencil), 'atlas' (alpha-0
    neighbours count as copies of X; M = 0 on alpha-0 texels), 'silhouette'
    (alpha-0 neighbours count as encoded 0; M = 0 on alpha-0 texels).
    Returns (rgba, M, t) in float64.
    """
    pixels = np.asarray(pixels, np.float64)
    height, width = pixels.shape[:2]
    light = np.asarray(light, np.float64) / np.linalg.norm(light)
    rgba = np.zeros((height, width, 4))
    response = np.zeros((height, width))
    coords = np.zeros((height, width))
    for i in range(height):
        for j in range(width):
            X = pixels[i, j, :3]
            alpha = pixels[i, j, 3]
            total = np.zeros(3)
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    if di == 0 and dj == 0:
                        continue
                    ii = min(max(i + di, 0), height - 1)
                    jj = min(max(j + dj, 0), width - 1)
                    value = pixels[ii, jj, :3]
                    if mode != "literal" and pixels[ii, jj, 3] == 0:
                        value = X if mode == "atlas" else np.zeros(3)
                    total += value
            L = (8 * X - total) / 3  # (1)
            M = max(L) / 3  # (2)
            if mode != "literal" and alpha == 0:
                M = 0.0
            N = 2 * X - 1
            length = np.linalg.norm(N)
            d = float(N @ light) / length if length >= 0.5 else 0.0  # a missing normal lights as N.L = 0
            t = min(max(d, 0.0), 1.0) if ndl == "clamp" else (1 + d) / 2
            C = ref_sample(shade_values, t, filter)  # (3)
            W = ref_sample(edge_values, min(max(1 - M, 0.0), 1.0), filter)  # (4)
            rgba[i, j, :3] = C * W  # (5)
            rgba[i, j, 3] = alpha
            response[i, j] = M
            coords[i, j] = t
    return rgba, response, coords


def _distance_to_texel_boundary(t, n):
    inside = (t > 0) & (t < 1)
    x = t[inside] * n
    return np.abs(x - np.rint(x)).min() if inside.any() else 1.0


RNG = np.random.default_rng(20240601)
SHADE_VALUES = RNG.random((7, 3))
EDGE_VALUES = RNG.random((16, 1))
SHADE_RAMP = ramps.Ramp(SHADE_VALUES)
EDGE_RAMP = ramps.Ramp(EDGE_VALUES)
LIGHT = (0.3, 0.6, 1.0)


# --- equations 1-5 -------------------------------------------------------------


@pytest.mark.parametrize("ndl", ["clamp", "half"])
@pytest.mark.parametrize("filter", ["nearest", "linear"])
def test_equations_1_to_5_every_pixel(filter, ndl):
    pixels = crease_map()
    got = shade.shade(pixels, LIGHT, ramp=SHADE_RAMP, edge_ramp=EDGE_RAMP, filter=filter, ndl=ndl)
    # The float32 ramp values are what the implementation samples.
    expected, M, t = reference(
        pixels, LIGHT, SHADE_RAMP.values.astype(np.float64), EDGE_RAMP.values.astype(np.float64), filter, ndl
    )
    # Guard: no texel sits on a ramp texel boundary, where float32 rounding
    # could legitimately pick the neighbouring texel. (8-bit inputs keep M a
    # multiple of 1/2295, and 16 is coprime with 2295.)
    assert _distance_to_texel_boundary(t, len(SHADE_VALUES)) > 1e-4
    assert _distance_to_texel_boundary(np.clip(1 - M, 0, 1), len(EDGE_VALUES)) > 1e-4
    # The map exercises the equations: outlines of several strengths, several tones.
    assert M.max() > 0.1 and M.min() < 0
    assert len(np.unique(np.round(expected[..., 0], 6))) >= 6
    assert got.shape == expected.shape and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, rtol=0, atol=2e-6)
    np.testing.assert_allclose(shade.edge_response(pixels[..., :3]), M, rtol=0, atol=1e-6)


def test_nearest_output_is_a_ramp_texel_times_an_edge_texel():
    pixels = crease_map()
    got = shade.shade(pixels, LIGHT, ramp=SHADE_RAMP, edge_ramp=EDGE_RAMP, filter="nearest")
    products = (SHADE_RAMP.values[:, None, :] * EDGE_RAMP.values[None, :, :]).reshape(-1, 3)
    for rgb in got[..., :3].reshape(-1, 3):
        assert np.any(np.all(products == rgb, axis=1))


def test_border_texels_repeat_the_edge_texel():
    # A ramp in x only: with clamp borders the first and last columns see a
    # copy of themselves outside, so their Laplacian is that of a one-sided edge.
    x = np.linspace(0.2, 0.8, 6)
    pixels = np.ones((3, 6, 4), np.float32)
    pixels[..., 0] = x
    pixels[..., 1] = 0.5
    pixels[..., 2] = 0.9
    M = shade.edge_response(pixels[..., :3])
    step = np.float32(x[1] - x[0])
    np.testing.assert_allclose(M[:, 1:-1], 0, atol=1e-6)
    # First column: L_R = (3 x0 - 3 x1) / 3 = -step, G and B flat: M = 0.
    np.testing.assert_allclose(M[:, 0], 0, atol=1e-6)
    # Last column: L_R = +step, M = step / 3.
    np.testing.assert_allclose(M[:, -1], step / 3, atol=1e-6)


# --- alpha-aware stencil --------------------------------------------------------


def _with_gutter():
    alpha = np.ones((14, 17), np.float32)
    alpha[:, 7:9] = 0  # a gutter through the ridge
    alpha[10:, 12:] = 0  # and a corner
    pixels = crease_map(alpha=alpha)
    pixels[alpha == 0, :3] = np.float32(0.5)  # unpadded gutter: grey
    return pixels


@pytest.mark.parametrize("mode", ["atlas", "silhouette"])
@pytest.mark.parametrize("filter", ["nearest", "linear"])
def test_alpha_aware_stencil_matches_reference(mode, filter):
    pixels = _with_gutter()
    got = shade.shade(
        pixels, LIGHT, ramp=SHADE_RAMP, edge_ramp=EDGE_RAMP, filter=filter, silhouette=(mode == "silhouette")
    )
    expected, M, _ = reference(pixels, LIGHT, SHADE_RAMP.values, EDGE_RAMP.values, filter, mode=mode)
    np.testing.assert_allclose(got, expected, rtol=0, atol=2e-6)


def _chart_on_gutter(rgb_of_gutter):
    pixels = flat_map(12, 12, (0.2, 0.3, 1.0))
    pixels[..., 3] = 0
    pixels[3:9, 2:10, 3] = 1
    gutter = pixels[..., 3] == 0
    pixels[gutter, :3] = rgb_of_gutter[gutter]
    return pixels


def test_atlas_chart_borders_draw_no_outline():
    rng = np.random.default_rng(0)
    pixels = _chart_on_gutter(rng.random((12, 12, 3)).astype(np.float32))
    edge = ramps.step_edge(0.02)
    out = shade.shade(pixels, LIGHT, ramp=SHADE_RAMP, edge_ramp=edge, silhouette=False)
    chart = pixels[..., 3] > 0
    assert np.all(out[chart, :3] == out[4, 4, :3]) and np.all(out[4, 4, :3] > 0)
    # The literal stencil (the same map, alpha ignored) would outline the border.
    literal = shade.shade(pixels[..., :3], LIGHT, ramp=SHADE_RAMP, edge_ramp=edge)
    assert np.any(literal[chart, 0] == 0)


@pytest.mark.parametrize("background", [0.0, 0.5, 1.0])
def test_billboard_silhouette_is_outlined_whatever_the_background_holds(background):
    pixels = _chart_on_gutter(np.full((12, 12, 3), background, np.float32))
    out = shade.shade(pixels, LIGHT, ramp=SHADE_RAMP, edge_ramp=ramps.step_edge(), silhouette=True)
    inside = pixels[..., 3] > 0
    from scipy import ndimage

    ring = inside & ~ndimage.binary_erosion(inside, np.ones((3, 3)))
    assert np.all(out[ring, :3] == 0)  # the whole silhouette, corners included
    assert np.all(out[inside & ~ring, :3] > 0)
    np.testing.assert_array_equal(out[..., 3], pixels[..., 3])


def test_detect_silhouette():
    atlas = _chart_on_gutter(np.random.default_rng(1).random((12, 12, 3)).astype(np.float32))
    billboard = _chart_on_gutter(np.zeros((12, 12, 3), np.float32))
    assert shade.detect_silhouette(billboard) is True
    assert shade.detect_silhouette(atlas) is False
    assert shade.detect_silhouette(billboard, {"toonbake:kind": "atlas"}) is False
    assert shade.detect_silhouette(atlas, {"toonbake:kind": "billboard"}) is True
    assert shade.detect_silhouette(billboard[..., :3]) is False  # no alpha
    assert shade.detect_silhouette(flat_map(4, 4)) is False  # nothing transparent


# --- degenerate texels ------------------------------------------------------------


@pytest.mark.parametrize("ndl, t0", [("clamp", 0.0), ("half", 0.5)])
def test_degenerate_texels_take_the_ramp_at_ndl_zero_and_spoil_no_neighbour(ndl, t0):
    pixels = flat_map(9, 9, (0.0, 0.0, 1.0))
    pixels[2, 2, :3] = np.nan
    pixels[2, 6, :3] = [0.5, 0.5, 0.5]  # zero normal
    pixels[6, 2, :3] = [128 / 255] * 3  # zero normal after 8-bit quantisation
    pixels[6, 6, :3] = [np.inf, 0.0, 0.5]
    pixels[4, 4, 3] = np.nan  # alpha
    edge = ramps.step_edge(0.01)
    out = shade.shade(pixels, (0, 0, 1), ramp=SHADE_RAMP, edge_ramp=edge, ndl=ndl)
    assert np.all(np.isfinite(out))
    at_zero = ramps.sample(SHADE_RAMP, np.array([t0]))[0]
    lit = ramps.sample(SHADE_RAMP, np.array([1.0]))[0]  # N = L: t = 1 for both mappings
    for ij in [(2, 2), (2, 6), (6, 2), (6, 6)]:
        np.testing.assert_array_equal(out[ij][:3], at_zero)
    # No outline anywhere: the holes are not features, nor are their neighbours.
    mask = np.ones((9, 9), bool)
    for ij in [(2, 2), (2, 6), (6, 2), (6, 6)]:
        mask[ij] = False
    np.testing.assert_array_equal(out[mask, :3], np.broadcast_to(lit, (mask.sum(), 3)))
    assert out[4, 4, 3] == 0.0


def test_degenerate_mask_and_decoding_agree_with_conventions():
    from toonbake.conventions import decode_normals

    pixels = crease_map()
    prepared = shade.prepare(pixels, edge_ramp=None)
    np.testing.assert_allclose(np.moveaxis(prepared.normals, 0, 2), decode_normals(pixels[..., :3]), atol=1e-6)
    assert not shade.degenerate_mask(pixels[..., :3]).any()


# --- edge controls ----------------------------------------------------------------


def _vertical_crease(width=21, column=10, angle=60.0):
    a = math.radians(angle / 2)
    n = np.zeros((5, width, 3))
    n[:, :column] = [-math.sin(a), 0, math.cos(a)]
    n[:, column:] = [math.sin(a), 0, math.cos(a)]
    out = np.ones((5, width, 4), np.float32)
    out[..., :3] = encode(n).astype(np.float32)
    return out


def test_edge_threshold_moves_where_lines_start():
    pixels = _vertical_crease(angle=40.0)
    M = shade.edge_response(pixels[..., :3]).max()
    lines_below = shade.prepare(pixels, edge_ramp=ramps.step_edge(M - 0.005)).factor[..., 0]
    lines_above = shade.prepare(pixels, edge_ramp=ramps.step_edge(M + 0.005)).factor[..., 0]
    assert (lines_below == 0).any() and (lines_above == 1).all()


def test_default_threshold_outlines_creases_and_leaves_smooth_bumps():
    # A 15-degree crease is outlined; a smooth bump of +-0.35 tilt over 24 texels is not.
    crease = shade.prepare(_vertical_crease(angle=15.0), edge_ramp=ramps.step_edge()).factor[..., 0]
    assert (crease == 0).any()
    y, x = np.mgrid[0:48, 0:48]
    n = np.stack([0.35 * np.sin(x * 2 * np.pi / 24), 0.35 * np.sin(y * 2 * np.pi / 24), np.ones_like(x, float)], -1)
    bumps = np.ones((48, 48, 4), np.float32)
    bumps[..., :3] = quantize8(encode(n))
    for width in (0, 3):
        assert (shade.prepare(bumps, edge_ramp=ramps.step_edge(), edge_width=width).factor[..., :3] == 1).all()


def test_edge_width_grows_lines_with_an_antialiased_falloff():
    pixels = _vertical_crease()
    thin = shade.prepare(pixels, edge_ramp=ramps.step_edge()).factor[2, :, 0]
    dark = np.flatnonzero(thin == 0)
    assert len(dark) >= 1
    wide = shade.prepare(pixels, edge_ramp=ramps.step_edge(), edge_width=1.5).factor[2, :, 0]
    distance = np.array([np.abs(dark - c).min() for c in range(len(thin))], np.float32)
    np.testing.assert_allclose(wide, np.clip(distance - 1.5, 0, 1), atol=1e-6)
    # Texel by texel: d = 0, 1 dark; d = 2 half; d >= 3 untouched.
    assert set(np.round(wide, 3)) == {0.0, 0.5, 1.0}


def test_edge_width_does_not_cross_into_another_chart():
    pixels = _vertical_crease(width=30, column=6)
    pixels[:, 8:10, 3] = 0  # gutter: chart A = columns 0..7, chart B = 10..
    wide = shade.prepare(pixels, edge_ramp=ramps.step_edge(), edge_width=8).factor[..., 0]
    assert (wide[:, :8] == 0).all()  # all of chart A is within 8 texels of the line
    assert (wide[:, 10:] == 1).all()


def test_edge_color_replaces_black_lines():
    pixels = _vertical_crease()
    color = (0.2, 0.4, 0.9)
    out = shade.shade(pixels, (0, 0, 1), ramp=SHADE_RAMP, edge_ramp=ramps.step_edge(), edge_color=color)
    black = shade.shade(pixels, (0, 0, 1), ramp=SHADE_RAMP, edge_ramp=ramps.step_edge())
    line = black[..., 0] == 0
    assert line.any()
    np.testing.assert_allclose(out[line, :3], np.broadcast_to(color, (line.sum(), 3)), atol=1e-7)
    np.testing.assert_array_equal(out[~line], black[~line])


def test_coloured_edge_ramp_multiplies_per_channel():
    pixels = _vertical_crease()
    tint = ramps.Ramp(np.array([[1.0, 0.0, 0.5]] * 900 + [[1.0, 1.0, 1.0]] * 100))
    out = shade.shade(pixels, (0, 0, 1), ramp=SHADE_RAMP, edge_ramp=tint)
    line = shade.edge_response(pixels[..., :3]) > 0.1
    c = ramps.sample(SHADE_RAMP, np.array([math.cos(math.radians(30))]))[0]
    np.testing.assert_allclose(out[line, :3], np.broadcast_to(c * [1.0, 0.0, 0.5], (line.sum(), 3)), atol=1e-7)


def test_no_edges_is_the_shade_ramp_alone():
    pixels = crease_map()
    out = shade.shade(pixels, LIGHT, ramp=SHADE_RAMP, edge_ramp=None)
    expected, _, _ = reference(pixels, LIGHT, SHADE_RAMP.values, np.ones((1, 1)), "nearest")
    np.testing.assert_allclose(out, expected, atol=2e-6)


def test_threads_do_not_change_a_bit():
    pixels = np.tile(crease_map(), (20, 12, 1))  # 280 x 204: several bands
    pixels[5:40, 30:90, 3] = 0
    kwargs = dict(ramp=SHADE_RAMP, edge_ramp=EDGE_RAMP, filter="linear", silhouette=True, edge_width=2)
    np.testing.assert_array_equal(shade.shade(pixels, LIGHT, jobs=1, **kwargs), shade.shade(pixels, LIGHT, jobs=3, **kwargs))


# --- inputs and outputs -------------------------------------------------------------


def test_light_must_have_a_direction():
    with pytest.raises(OptionError, match="--light: is a zero vector"):
        shade.shade(crease_map(), (0, 0, 0), ramp=SHADE_RAMP, edge_ramp=None)
    with pytest.raises(OptionError, match="--light"):
        shade.shade(crease_map(), (1, np.nan, 0), ramp=SHADE_RAMP, edge_ramp=None)


def test_normal_map_needs_three_channels():
    with pytest.raises(InputError, match="needs RGB or RGBA channels, not 2"):
        shade.prepare(np.zeros((4, 4, 2), np.float32), edge_ramp=None)


@pytest.mark.parametrize(
    "path, bits, expected",
    [("a.png", None, 8), ("a.PNG", 16, 16), ("a.exr", None, 16), ("a.exr", 32, 32)],
)
def test_output_bits(path, bits, expected):
    assert shade.output_bits(path, bits) == expected


@pytest.mark.parametrize("path, bits, option", [("a.jpg", None, "-o"), ("a", None, "-o"), ("a.png", 32, "--bits"), ("a.exr", 8, "--bits")])
def test_output_bits_rejects(path, bits, option):
    with pytest.raises(OptionError, match=f"^{option}:"):
        shade.output_bits(path, bits)


def test_exr_storage_is_linear_png_is_display():
    from toonbake.imageio import srgb_to_linear

    rgba = np.random.default_rng(2).random((3, 3, 4)).astype(np.float32)
    png, space = shade.for_storage(rgba, "x.png")
    assert space == "srgb" and png is rgba
    exr, space = shade.for_storage(rgba, "x.exr")
    assert space == "linear"
    np.testing.assert_array_equal(exr[..., :3], srgb_to_linear(rgba[..., :3]))
    np.testing.assert_array_equal(exr[..., 3], rgba[..., 3])
