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
        (np.abs(dx) > np.abs(dy))[..., None],
        np.sign(dx)[..., None] * [0.7, 0.0, 0.0],
        np.sign(dy)[..., None] * [0.0, -0.7, 0.0],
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
    np.testing.assert_array_equal(
        shade.shade(pixels, LIGHT, jobs=1, **kwargs), shade.shade(pixels, LIGHT, jobs=3, **kwargs)
    )


# --- inputs and outputs -------------------------------------------------------------


def test_light_must_have_a_direction():
    with pytest.raises(OptionError, match="light: is a zero vector"):
        shade.shade(crease_map(), (0, 0, 0), ramp=SHADE_RAMP, edge_ramp=None)
    with pytest.raises(OptionError, match="light"):
        shade.shade(crease_map(), (1, np.nan, 0), ramp=SHADE_RAMP, edge_ramp=None)


def test_normal_map_needs_three_channels():
    with pytest.raises(InputError, match="needs RGB or RGBA channels, not 2"):
        shade.prepare(np.zeros((4, 4, 2), np.float32), edge_ramp=None)


# --- edge step ----------------------------------------------------------------------


def literal_response(pixels, valid=None):
    """M at step 1 as the module computed it before the step existed (sums
    in the same order), frozen: step 1 must keep these bits."""
    planes = np.moveaxis(np.asarray(pixels, np.float32)[..., :3], 2, 0).copy()
    count = None
    if valid is not None:
        planes[:, ~valid] = 0
        count = valid.astype(np.float32)

    def box3(p):
        up, down = np.vstack([p[:1], p[:-1]]), np.vstack([p[1:], p[-1:]])
        v = up + p
        v += down
        out = np.empty_like(v)
        np.add(v[:, :-2], v[:, 1:-1], out=out[:, 1:-1])
        out[:, 1:-1] += v[:, 2:]
        out[:, 0] = v[:, 0] + v[:, 0] + v[:, 1]
        out[:, -1] = v[:, -1] + v[:, -1] + v[:, -2]
        return out

    n = np.float32(9) if count is None else box3(count)
    best = None
    for p in planes:
        r = n * p
        r -= box3(p)
        best = r if best is None else np.maximum(best, r)
    out = best * np.float32(1 / 9)
    if valid is not None:
        out[~valid] = 0
    return out


def test_step_one_keeps_the_bits_of_the_literal_equation():
    pixels = np.tile(crease_map(), (3, 2, 1))
    np.testing.assert_array_equal(shade.edge_response(pixels[..., :3], edge_step=1), literal_response(pixels))
    alpha = np.ones(pixels.shape[:2], np.float32)
    alpha[:, 7:9] = 0
    np.testing.assert_array_equal(shade.edge_response(pixels[..., :3], alpha), literal_response(pixels, alpha > 0))


def step_reference(pixels, step, alpha=None):
    """M at ``step`` from scipy's bilinear sampling (texel centres at integer
    coordinates, clamped): each texel of a tap that the stencil does not see
    (alpha 0) is replaced by X, with its bilinear weight."""
    from scipy import ndimage

    pixels = np.asarray(pixels, np.float64)[..., :3]
    height, width = pixels.shape[:2]
    valid = np.ones((height, width)) if alpha is None else (np.asarray(alpha) > 0).astype(np.float64)
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)

    def sample(plane, dy, dx):
        return ndimage.map_coordinates(plane, [y + dy, x + dx], order=1, mode="nearest")

    L = np.zeros((3, height, width))
    for dy in (-step, 0, step):
        for dx in (-step, 0, step):
            if dy == 0 and dx == 0:
                continue
            seen = sample(valid, dy, dx)
            for c in range(3):
                X = pixels[..., c]
                L[c] += X - (sample(pixels[..., c] * valid, dy, dx) + X * (1 - seen))
    M = L.max(axis=0) / 9
    return np.where(valid > 0, M, 0.0)


@pytest.mark.parametrize("step", [0.6, 1.5, 2.0, 2.25, 3.0, 7.5])
@pytest.mark.parametrize("gutter", [False, True])
def test_fractional_step_is_bilinear_taps(step, gutter):
    pixels = crease_map(14, 17)
    alpha = None
    if gutter:
        alpha = np.ones((14, 17), np.float32)
        alpha[:, 7:9] = 0
        alpha[10:, 12:] = 0
    got = shade.edge_response(pixels[..., :3], alpha, edge_step=step)
    np.testing.assert_allclose(got, step_reference(pixels, step, alpha), rtol=0, atol=2e-6)


def test_step_s_on_a_replicated_map_is_step_one_on_the_original():
    # Each texel repeated S x S: the taps at +-S land on the original's
    # neighbours (and the clamp on its border), so M is the same, bit for bit.
    pixels = crease_map(14, 17)
    pixels[:, 7:9, 3] = 0
    for s in (2, 3):
        big = np.repeat(np.repeat(pixels, s, axis=0), s, axis=1)
        for silhouette in (False, True):
            small = shade.prepare(pixels, edge_ramp=EDGE_RAMP, silhouette=silhouette, despeckle=True).response
            got = shade.prepare(big, edge_ramp=EDGE_RAMP, silhouette=silhouette, edge_step=s, despeckle=True)
            np.testing.assert_array_equal(got.response, np.repeat(np.repeat(small, s, axis=0), s, axis=1))


def upsample2(pixels):
    """A normal map resampled to twice its size, bilinear (texel centres
    aligned) and renormalised, as a bake at twice the size would see it."""
    from scipy import ndimage

    height, width = pixels.shape[:2]
    y, x = np.meshgrid((np.arange(2 * height) + 0.5) / 2 - 0.5, (np.arange(2 * width) + 0.5) / 2 - 0.5, indexing="ij")
    out = np.ones((2 * height, 2 * width, 4), np.float32)
    n = np.stack(
        [ndimage.map_coordinates(pixels[..., c].astype(np.float64), [y, x], order=1, mode="nearest") for c in range(3)],
        -1,
    )
    out[..., :3] = encode(2 * n - 1)
    return out


def test_step_two_on_a_2x_map_draws_the_lines_of_step_one():
    pixels = tile = np.tile(crease_map(), (3, 3, 1))
    edge = ramps.step_edge(0.08)
    small = shade.prepare(pixels, edge_ramp=edge, edge_width=2).factor[..., 0]
    fine = upsample2(tile)

    def iou(step):
        w = shade.prepare(fine, edge_ramp=edge, edge_width=2, edge_step=step).factor[..., 0]
        down = w.reshape(small.shape[0], 2, small.shape[1], 2).mean(axis=(1, 3))  # box-filtered to the original size
        a, b = small < 0.5, down < 0.5
        return (a & b).sum() / (a | b).sum()

    # Bilinear upsampling spreads a crease's response to the fine texels
    # beside it at a quarter of its peak; with the threshold above that, what
    # differs is the box filter's half-texel phase at the lines' sides
    # (measured IoU 0.98). The literal step on the 2x map draws other lines.
    assert iou(2.0) >= 0.9
    assert iou(1.0) < 0.5


def test_edge_width_counts_steps():
    pixels = np.repeat(_vertical_crease(), 2, axis=1)
    thin = shade.prepare(pixels, edge_ramp=ramps.step_edge(), edge_step=2).factor[2, :, 0]
    dark = np.flatnonzero(thin == 0)
    assert len(dark) >= 2
    wide = shade.prepare(pixels, edge_ramp=ramps.step_edge(), edge_step=2, edge_width=1.5).factor[2, :, 0]
    distance = np.array([np.abs(dark - c).min() for c in range(len(thin))], np.float32)
    # 1.5 steps = 3 texels, then a falloff one step (2 texels) wide.
    np.testing.assert_allclose(wide, np.clip((distance - 3) / 2, 0, 1), atol=1e-6)


@pytest.mark.parametrize("step", [0, -1, np.nan, np.inf, "big"])
def test_bad_edge_step(step):
    with pytest.raises(OptionError, match="^edge_step:"):
        shade.prepare(crease_map(), edge_ramp=EDGE_RAMP, edge_step=step)


def test_auto_step_follows_the_map_size():
    assert shade.resolve_edge_step("auto", (1024, 1024)) == 1.0
    assert shade.resolve_edge_step("auto", (3072, 1536)) == 3.0
    pixels = np.repeat(np.repeat(crease_map(), 2, axis=0), 2, axis=1)
    pixels = np.pad(pixels, ((0, 1100 - pixels.shape[0]), (0, 0), (0, 0)), mode="edge")
    np.testing.assert_array_equal(
        shade.prepare(pixels, edge_ramp=EDGE_RAMP, edge_step="auto").response,
        shade.prepare(pixels, edge_ramp=EDGE_RAMP, edge_step=1100 / 1024).response,
    )


# --- seam-aware gutters ---------------------------------------------------------------


def _seam_atlas(across, rings=2, gap=6):
    """Two charts of one surface side by side in the atlas: chart A (rows
    2..9, columns 2..9) and chart B (columns 10 + gap ..), A's right border
    and B's left border one edge of the mesh, and a third, flat chart C
    below. ``across(side)`` is the normal on either side of that edge ("a",
    "b"). Each chart's ring (``rings`` gutter texels around it) holds the
    surface continued across its borders: the other chart's side across the
    shared edge, its own side elsewhere; the gutter beyond is random."""
    rng = np.random.default_rng(5)
    pixels = np.zeros((24, 20 + gap, 4), np.float32)
    pixels[..., :3] = rng.random(pixels.shape[:2] + (3,))
    a0, a1, b0, b1, c0 = 2, 10, 10 + gap, 18 + gap, 10 + 2 * rings + 1
    rows, ringed = slice(2, 10), slice(2 - rings, 10 + rings)
    for own, other, cols, seam in (
        ("a", "b", slice(a0, a1), slice(a1, a1 + rings)),
        ("b", "a", slice(b0, b1), slice(b0 - rings, b0)),
    ):
        pixels[ringed, cols.start - rings : cols.stop + rings, :3] = encode(across(own))
        pixels[ringed, seam, :3] = encode(across(other))
        pixels[rows, cols, 3] = 1
    pixels[c0 - rings :, :, :3] = encode((0.0, 0.0, 1.0))  # C and its ring: flat
    pixels[c0:-2, 2:-2, 3] = 1
    return pixels, (rows, a0, a1, b0, b1, c0)


TILT = math.sin(math.radians(30)), math.cos(math.radians(30))


def test_smooth_seam_draws_no_line_across_the_gutter():
    pixels, (rows, a0, a1, b0, b1, _) = _seam_atlas(lambda side: (0.0, 0.0, 1.0))
    # The surface is flat across the edge: with its rings the stencil sees no jump.
    factor = shade.prepare(pixels, edge_ramp=ramps.step_edge(), seam_rings=2).factor
    assert (factor[..., :3] == 1).all()


@pytest.mark.parametrize("step", [1.0, 2.0])
def test_chart_borders_with_rings_read_the_surface_across_the_seam(step):
    # One bending surface, cut at a seam into charts A (its columns 0..7) and
    # B (8..15), each laid out with 2 rings of the surface around it: the
    # stencil at every chart texel sees what it sees on the uncut surface.
    y, x = np.mgrid[-2:12, -2:18].astype(np.float64)
    surface = np.ones((14, 20, 4), np.float32)
    surface[..., :3] = encode(np.stack([0.4 * np.sin(x / 3), 0.3 * np.cos(y / 2 + x / 5), np.ones_like(x)], -1))
    atlas = np.random.default_rng(9).random((14, 26, 4)).astype(np.float32)
    atlas[..., 3] = 0
    atlas[:, 0:12] = surface[:, 0:12]  # A and its rings: surface columns -2..9
    atlas[:, 14:26] = surface[:, 8:20]  # B and its rings: surface columns 6..17
    atlas[:, :, 3] = 0
    atlas[2:12, 2:10, 3] = atlas[2:12, 16:24, 3] = 1
    uncut = shade.edge_response(surface[..., :3], edge_step=step)
    got = shade.edge_response(atlas[..., :3], atlas[..., 3], edge_step=step, seam_rings=2)
    np.testing.assert_allclose(got[2:12, 2:10], uncut[2:12, 2:10], atol=1e-6)
    np.testing.assert_allclose(got[2:12, 16:24], uncut[2:12, 10:18], atol=1e-6)
    assert (got[:, 12:14] == 0).all()  # beyond the rings
    # A plain gutter (no rings) reads copies of X at the borders instead.
    plain = shade.edge_response(atlas[..., :3], atlas[..., 3], edge_step=step)
    assert np.abs(plain[2:12, 9] - uncut[2:12, 9]).max() > 1e-3


def test_crease_at_a_seam_draws_lines_on_both_sides_and_in_the_rings():
    # A crease along the chart border: A tilts to -x, B to -y (each side's
    # signed response is positive in some channel, so both sides draw).
    normal = {"a": (-TILT[0], 0.0, TILT[1]), "b": (0.0, -TILT[0], TILT[1])}
    pixels, (rows, a0, a1, b0, b1, c0) = _seam_atlas(lambda side: normal[side])
    edge = ramps.step_edge()
    factor = shade.prepare(pixels, edge_ramp=edge, seam_rings=2).factor[..., 0]
    line = factor < 0.5
    for column in (a1 - 1, a1, b0 - 1, b0):  # both border columns and both ring columns next to them
        assert line[rows, column].all(), column
    assert not line[rows, a0 : a1 - 1].any() and not line[rows, b0 + 1 : b1].any()
    # Beyond the rings (A's third gutter column, B's), whatever they hold: no line.
    covered = pixels[..., 3] > 0
    from scipy import ndimage

    beyond = ~ndimage.binary_dilation(covered, np.ones((5, 5), bool))
    assert beyond.any() and not line[beyond].any()
    response = shade.prepare(pixels, edge_ramp=edge, seam_rings=2).response
    assert (response[beyond] == 0).all()
    # Without rings (a plain padded gutter) the seam is invisible.
    assert (shade.prepare(pixels, edge_ramp=edge).factor[rows, a0:b1, 0] == 1).all()


def test_edge_width_grows_a_seams_lines_into_each_chart_and_its_ring_only():
    normal = {"a": (-TILT[0], 0.0, TILT[1]), "b": (0.0, -TILT[0], TILT[1])}
    pixels, (rows, a0, a1, b0, b1, c0) = _seam_atlas(lambda side: normal[side])
    factor = shade.prepare(pixels, edge_ramp=ramps.step_edge(), seam_rings=2, edge_width=3).factor[..., 0]
    assert (factor[rows, a1 - 4 : a1 + 2] == 0).all()  # A's border and its ring, 3 texels in
    assert (factor[rows, b0 - 2 : b0 + 4] == 0).all()
    assert (factor[rows, a0 : a1 - 5] == 1).all() and (factor[rows, b0 + 5 : b1] == 1).all()
    assert (factor[rows, a1 + 2 : b0 - 2] == 1).all()  # the gutter beyond the rings
    assert (factor[c0 - 2 :] == 1).all()  # chart C, 3 texels below, and its ring


def test_seam_rings_leave_billboards_and_ringless_maps_alone():
    normal = {"a": (-TILT[0], 0.0, TILT[1]), "b": (0.0, -TILT[0], TILT[1])}
    pixels, _ = _seam_atlas(lambda side: normal[side])
    for silhouette in (False, True):
        plain = shade.prepare(pixels, edge_ramp=EDGE_RAMP, silhouette=silhouette, edge_width=1)
        ringed = shade.prepare(
            pixels, edge_ramp=EDGE_RAMP, silhouette=silhouette, edge_width=1, seam_rings=0 if not silhouette else 3
        )
        np.testing.assert_array_equal(plain.factor, ringed.factor)
    with pytest.raises(InputError, match="seam rings"):
        shade.prepare(pixels, edge_ramp=EDGE_RAMP, seam_rings=-1)


@pytest.mark.parametrize(
    "attributes, rings",
    [({}, 0), ({"toonbake:seam_rings": "3"}, 3), ({"toonbake:seam_rings": 2}, 2), ({"toonbake:seam_rings": "0"}, 0)],
)
def test_header_seam_rings(attributes, rings):
    assert shade.header_seam_rings(attributes) == rings


@pytest.mark.parametrize("value", ["-1", "two", "1.5"])
def test_header_seam_rings_rejects(value):
    with pytest.raises(InputError, match="^m.png: header toonbake:seam_rings"):
        shade.header_seam_rings({"toonbake:seam_rings": value}, source="m.png")


def test_threads_do_not_change_a_bit_at_any_step():
    pixels = np.tile(crease_map(), (20, 12, 1))
    pixels[5:40, 30:90, 3] = 0
    for step in (2.0, 1.5):
        kwargs = dict(
            ramp=SHADE_RAMP,
            edge_ramp=EDGE_RAMP,
            filter="linear",
            edge_width=2,
            edge_step=step,
            seam_rings=2,
            despeckle=True,
        )
        np.testing.assert_array_equal(
            shade.shade(pixels, LIGHT, jobs=1, **kwargs), shade.shade(pixels, LIGHT, jobs=3, **kwargs)
        )


# --- despeckle and line masks ------------------------------------------------------------


def test_despeckle_removes_isolated_texels_and_keeps_lines():
    weight = np.ones((12, 12, 1), np.float32)
    weight[2, 2] = 0.0  # a speckle
    weight[8, 1:11] = 0.2  # a line
    weight[4:7, 6] = [[0.1], [0.6], [0.1]]  # two texels two apart: isolated at step 1
    got = shade.despeckle_lines(weight)
    assert got[2, 2, 0] == 1 and (got[8, 1:11] == 0.2).all()
    assert got[4, 6, 0] == 1 and got[6, 6, 0] == 1 and got[5, 6, 0] == np.float32(0.6)
    # At step 2 the neighbours sit 2 apart: that pair is a line, an S x S blob a speckle.
    big = np.ones((12, 12, 1), np.float32)
    big[2:4, 2:4] = 0.0
    big[8:10, 1:11] = 0.0
    big[4:7, 6] = [[0.1], [0.6], [0.1]]
    got = shade.despeckle_lines(big, 2)
    assert (got[2:4, 2:4] == 1).all() and (got[8:10, 1:11] == 0).all() and got[4, 6, 0] == np.float32(0.1)
    # Fractional steps: both texels of a tap are neighbours.
    assert (shade.despeckle_lines(weight, 1.5)[4:7:2, 6] == 0.1).all()


def test_despeckle_in_prepare_drops_a_one_texel_spike():
    pixels = _vertical_crease(width=21)
    pixels = np.concatenate([pixels, pixels, pixels], axis=0)  # 15 rows
    pixels[2, 3, :3] = encode((0.6, 0.0, 0.8))  # one odd texel: its response is an isolated dot
    edge = ramps.step_edge()
    kept = shade.prepare(pixels, edge_ramp=edge).factor[..., 0] < 0.5
    clean = shade.prepare(pixels, edge_ramp=edge, despeckle=True).factor[..., 0] < 0.5
    assert kept[2, 3] and not kept[1:4, 2:5].sum() - 1
    assert not clean[1:4, 2:5].any()
    np.testing.assert_array_equal(clean[:, 6:], kept[:, 6:])  # the crease line stays


def test_line_mask_joins_the_edges():
    pixels = flat_map(6, 12)
    pixels[:, 10:, 3] = 0  # a gutter: no lines there
    mask = np.zeros((6, 12), np.float32)
    mask[:, 3] = 1.0
    mask[:, 6] = 0.25  # anti-aliased
    mask[:, 11] = 1.0
    mask[0, 0] = np.nan
    factor = shade.prepare(pixels, edge_ramp=ramps.step_edge(), line_mask=mask).factor[..., 0]
    assert (factor[:, 3] == 0).all() and np.allclose(factor[:, 6], 0.75) and (factor[:, 11] == 1).all()
    assert (factor[:, [0, 1, 2, 4, 5, 7, 8, 9, 10]] == 1).all()
    # Also with the stencil's edges off, through the edge width and colour.
    out = shade.prepare(pixels, edge_ramp=None, line_mask=mask[..., None], edge_width=1, edge_color=(1, 0, 0))
    assert (out.factor[:, 2:5, 0] == 0).all() and (out.factor[:, 0, 0] == 1).all()
    np.testing.assert_allclose(out.offset[:, 3, :3], np.broadcast_to((1, 0, 0), (6, 3)))
    with pytest.raises(InputError, match="line mask is 11 x 6, the normal map 12 x 6"):
        shade.prepare(pixels, edge_ramp=None, line_mask=mask[:, :11])


def test_merged_lines_fill_gaps_of_up_to_two_steps_and_nothing_else():
    from toonbake.shade import merged_lines

    w = np.ones((32, 32, 3), np.float32)
    w[5:20, 10] = 0.0
    w[5:20, 12] = 0.2  # a second line one texel away: a doubled line
    w[5:20, 25] = 0.0  # a line of its own
    out = merged_lines(w, 1.0)
    assert np.allclose(out[5:20, 11], 0.2)  # the lighter of the two sides
    assert np.array_equal(np.delete(out, 11, axis=1), np.delete(w, 11, axis=1))
    w[5:20, 12] = 1.0
    w[5:20, 13] = 0.0  # two texels apart: merged at step 2, not at step 1
    assert np.array_equal(merged_lines(w, 1.0), w)
    merged = merged_lines(w, 2.0)
    assert np.allclose(merged[5:20, 11:13], 0.0)
    region = np.ones((32, 32), bool)
    region[:, 11] = False
    assert np.allclose(merged_lines(w, 2.0, region)[5:20, 11], 1.0)


def test_merge_lines_is_off_by_default_and_joins_a_dashed_line():
    n = np.full((24, 24, 3), 0.5, np.float32)
    n[..., 2] = 1.0
    n[:, 12:, 0] = 0.9  # a crease along column 12, broken every fourth row
    n[::4, 12:, 0] = 0.5
    n[::4, 12:, 2] = 1.0
    edge = ramps.choose("two-tone").edge
    plain = shade.prepare(n, edge_ramp=edge).factor[..., 0]
    merged = shade.prepare(n, edge_ramp=edge, merge_lines=True).factor[..., 0]
    column = np.argmin(plain[1])
    assert (plain[:, column] > 0.5).any()  # dashed
    assert (merged[1:-1, column] < 0.5).all()  # joined


def test_where_two_charts_rings_meet_neither_ring_draws_a_line():
    # Two flat charts two texels apart, each gutter texel holding its own
    # chart's continuation: a smooth surface on both sides, so no line, even
    # though the two rings (+z and +x) touch.
    n = np.zeros((16, 32, 4), np.float32)
    n[:, :15, :3] = (0.5, 0.5, 1.0)
    n[:, 15:, :3] = (1.0, 0.5, 0.5)
    n[:, :14, 3] = 1.0
    n[:, 16:, 3] = 1.0
    edge = ramps.choose("two-tone").edge
    weight = shade.prepare(n, edge_ramp=edge, seam_rings=2).factor[..., :3]
    assert weight.min() == 1.0


# --- toon controls on an analytic sphere (module notes, "Toon controls") ------

SPHERE_N = 129  # odd: the middle row and column pass through the centre
MAGENTA = (1.0, 0.0, 1.0)  # a band colour no ramp below produces
CYAN = (0.0, 1.0, 1.0)


def sphere_normals(n=SPHERE_N):
    """An orthographic front view of the unit sphere filling an n x n image:
    (N (n, n, 3) float64 unit normals, inside (n, n) bool). Pixel (x, y) sits
    at u = 2 (x + 0.5)/n - 1, v = 1 - 2 (y + 0.5)/n."""
    y, x = np.mgrid[0:n, 0:n].astype(np.float64)
    u, v = 2 * (x + 0.5) / n - 1, 1 - 2 * (y + 0.5) / n
    r2 = u * u + v * v
    inside = r2 < 0.999
    normals = np.stack([u, v, np.sqrt(np.clip(1 - r2, 0, 1))], axis=-1)
    normals[~inside] = (0.0, 0.0, 1.0)
    return normals, inside


def sphere_map(n=SPHERE_N):
    """The sphere as a float32 (N + 1)/2 billboard normal map (alpha 0
    outside), and its inside mask."""
    normals, inside = sphere_normals(n)
    pixels = np.zeros((n, n, 4), np.float32)
    pixels[..., :3] = (normals + 1) / 2
    pixels[..., 3] = inside
    return pixels, inside


def pixel_of(direction, n=SPHERE_N):
    """Image position (x, y) in pixels of the sphere point with normal ``direction``."""
    d = np.asarray(direction, np.float64) / np.linalg.norm(direction)
    return (d[0] + 1) / 2 * n - 0.5, (1 - d[1]) / 2 * n - 0.5


def gradient_ramp(ndl="clamp", n=256):
    """A ramp whose colour is its coordinate in all channels: linear sampling
    makes C an affine function of t, so t can be read back."""
    k = (np.arange(n) + 0.5) / n
    return ramps.Ramp(np.repeat(k[:, None], 3, axis=1), name="gradient", ndl=ndl)


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


@pytest.mark.parametrize(
    "light, view",
    [((0.5, 0.4, 0.77), (0.0, 0.0, 1.0)), ((-0.6, -0.2, 0.5), (0.0, 0.0, 1.0)), ((0.2, 0.7, 0.6), (0.4, -0.3, 1.0))],
)
def test_specular_highlight_centre_is_the_n_equals_h_point(light, view):
    pixels, inside = sphere_map()
    out = shade.shade(
        pixels, light, ramp=ramps.two_tone(), edge_ramp=None, specular=0.995, specular_color=MAGENTA, view=view
    )
    band = np.all(out[..., :3] == np.float32(MAGENTA), axis=2) & inside
    assert 20 < band.sum() < 2000
    ys, xs = np.nonzero(band)
    hx, hy = pixel_of(unit(light) + unit(view))
    assert math.hypot(xs.mean() - hx, ys.mean() - hy) < 1.0
    # The light's own point (what a band on N.L would give) is far off.
    lx, ly = pixel_of(light)
    assert math.hypot(xs.mean() - lx, ys.mean() - ly) > 5.0


@pytest.mark.parametrize("width, tilt", [(0.4, 0.0), (0.25, 0.0), (0.5, 20.0)])
def test_rim_band_inner_edge_is_n_dot_v_equals_w(width, tilt):
    n = SPHERE_N
    pixels, inside = sphere_map()
    a = math.radians(tilt)
    view = (math.sin(a), 0.0, math.cos(a))
    out = shade.shade(
        pixels, (0.3, 0.6, 1.0), ramp=ramps.two_tone(), edge_ramp=None, rim=width, rim_color=CYAN, view=view
    )
    rim = np.all(out[..., :3] == np.float32(CYAN), axis=2) & inside
    row = rim[n // 2]  # v = 0: N = (sin b, 0, cos b), N.V = cos(b - a)
    centre = n // 2
    for side in (1, -1):
        xs = np.arange(centre, n) if side > 0 else np.arange(centre, -1, -1)
        first = xs[np.argmax(row[xs])]
        assert row[first] and not row[xs[0]]
        b = a + side * math.acos(width)
        expected = (math.sin(b) + 1) / 2 * n - 0.5  # the pixel of N.V = W
        assert abs(first - expected) <= 1.0, (side, first, expected)
    # Everywhere: rim exactly where N.V < W on the sphere (up to the pixels
    # straddling the band's edge).
    normals, _ = sphere_normals()
    nv = normals @ np.asarray(view)
    clear = np.abs(nv - width) > 1e-4
    assert np.array_equal(rim[clear & inside], (nv < width)[clear & inside])


@pytest.mark.parametrize("ndl", ["clamp", "half"])
def test_two_lights_add_their_ramp_coordinates_with_intensities(ndl):
    pixels, inside = sphere_map()
    normals, _ = sphere_normals()
    lights = [(0.8, 0.1, 0.6, 1.2), (-0.5, 0.5, 0.7, 0.6)]
    ramp = gradient_ramp(ndl)
    out = shade.shade(pixels, lights, ramp=ramp, filter="linear", edge_ramp=None)
    t = np.zeros(normals.shape[:2])
    for *direction, intensity in lights:
        d = normals @ unit(direction)
        t += intensity * (np.clip(d, 0, 1) if ndl == "clamp" else (1 + d) / 2)
    t = np.clip(t, 0, 1)
    expected = ramps.sample(ramp, t.astype(np.float32), filter="linear")
    assert np.allclose(out[..., :3][inside], expected[inside], atol=2e-5)
    assert (t[inside] == 1).any() and (t[inside] < 1).any()  # both the sum and its clamp are tested
    # Not the brighter light alone, nor the mean.
    single = shade.shade(pixels, lights[0][:3], ramp=ramp, filter="linear", edge_ramp=None)
    assert np.abs(single[..., :3] - out[..., :3])[inside].max() > 0.1


def test_one_light_of_intensity_one_is_eq_3_bit_for_bit():
    pixels, _ = sphere_map()
    ramp = ramps.three_tone()
    plain = shade.shade(pixels, (0.3, 0.6, 1.0), ramp=ramp, edge_ramp=ramps.step_edge())
    assert np.array_equal(shade.shade(pixels, [(0.3, 0.6, 1.0, 1.0)], ramp=ramp, edge_ramp=ramps.step_edge()), plain)


def test_shadow_colour_only_where_every_light_faces_away():
    pixels, inside = sphere_map()
    normals, _ = sphere_normals()
    lights = [(1.0, 0.0, 0.3), (-0.2, 1.0, 0.0, 0.5)]
    ramp = ramps.two_tone()
    shadow = (0.2, 0.4, 0.9)
    base = shade.shade(pixels, lights, ramp=ramp, edge_ramp=None)
    out = shade.shade(pixels, lights, ramp=ramp, edge_ramp=None, shadow_color=shadow)
    dark = np.ones(inside.shape, bool)
    for light in lights:
        dark &= normals @ unit(light[:3]) <= 0
    clear = inside.copy()
    for light in lights:
        clear &= np.abs(normals @ unit(light[:3])) > 1e-4
    assert dark[clear].any() and (~dark[clear]).any()
    assert np.array_equal(out[clear & ~dark], base[clear & ~dark])
    assert np.allclose(out[..., :3][clear & dark], base[..., :3][clear & dark] * np.float32(shadow), atol=1e-7)
    assert not np.allclose(out[..., :3][clear & dark], base[..., :3][clear & dark])


def test_occlusion_scales_the_ramp_coordinate():
    pixels, inside = sphere_map()
    normals, _ = sphere_normals()
    ramp = gradient_ramp()
    ao = np.ones(inside.shape, np.float32)
    ao[:, : SPHERE_N // 2] = 0.5
    light = (0.2, 0.3, 1.0)
    out = shade.shade(pixels, light, ramp=ramp, filter="linear", edge_ramp=None, occlusion=ao)
    t = np.clip(normals @ unit(light), 0, 1) * ao
    expected = ramps.sample(ramp, t.astype(np.float32), filter="linear")
    assert np.allclose(out[..., :3][inside], expected[inside], atol=2e-5)
    plain = shade.shade(pixels, light, ramp=ramp, filter="linear", edge_ramp=None)
    half = inside & (ao == 0.5) & (normals @ unit(light) > 0.2)
    assert np.abs(out[..., :3] - plain[..., :3])[half].min() > 0.05


def test_albedo_multiplies_the_ramp_colour_and_may_be_another_size():
    pixels, inside = sphere_map()
    rng = np.random.default_rng(3)
    albedo = rng.uniform(0.2, 1.0, (SPHERE_N, SPHERE_N, 3)).astype(np.float32)
    ramp = ramps.three_tone()
    light = [(0.3, 0.6, 1.0), (-1.0, 0.0, 0.2, 0.4)]
    base = shade.shade(pixels, light, ramp=ramp, edge_ramp=ramps.step_edge())
    out = shade.shade(pixels, light, ramp=ramp, edge_ramp=ramps.step_edge(), albedo=albedo)
    # Edges and alpha as before: C' = (C albedo) W.
    assert np.allclose(out[..., :3], base[..., :3] * albedo, atol=1e-6)
    assert np.array_equal(out[..., 3], base[..., 3])
    # A constant albedo at half the size (same aspect ratio) is that colour.
    small = np.broadcast_to(np.float32([0.5, 0.25, 1.0]), (65, 65, 3))
    half = shade.shade(pixels, light, ramp=ramp, edge_ramp=None, albedo=small)
    plain = shade.shade(pixels, light, ramp=ramp, edge_ramp=None)
    assert np.allclose(half[..., :3], plain[..., :3] * np.float32([0.5, 0.25, 1.0]), atol=1e-6)
    with pytest.raises(InputError, match="albedo map is 40 x 65"):
        shade.shade(pixels, light, ramp=ramp, edge_ramp=None, albedo=np.ones((65, 40, 3)))


def test_texel_map_samples_bilinearly_at_texel_centres():
    image = np.zeros((2, 2, 3), np.float32)
    image[:, 1] = 1.0  # left column 0, right column 1
    up = shade.texel_map(image, (4, 4), what="albedo map")
    # Target centres at x = 0.5..3.5 of 4 -> source 0.25, 0.75, 1.25, 1.75 - 0.5, clamped.
    assert np.allclose(up[0, :, 0], [0.0, 0.25, 0.75, 1.0])


def test_rim_is_applied_after_the_specular_band():
    pixels, inside = sphere_map()
    light = (0.9, 0.0, 0.2)  # H near the limb: the highlight reaches the rim band
    args = dict(ramp=ramps.two_tone(), edge_ramp=None, specular=0.9, specular_color=MAGENTA)
    spec = np.all(shade.shade(pixels, light, **args)[..., :3] == np.float32(MAGENTA), axis=2) & inside
    both = shade.shade(pixels, light, rim=0.6, rim_color=CYAN, **args)
    rim = np.all(both[..., :3] == np.float32(CYAN), axis=2) & inside
    assert (spec & rim).any()
    assert not (np.all(both[..., :3] == np.float32(MAGENTA), axis=2) & rim).any()


@pytest.mark.parametrize(
    "kwargs, option",
    [
        (dict(specular=1.0), "specular"),
        (dict(specular=0.0), "specular"),
        (dict(rim=0.0), "rim"),
        (dict(rim=1.5), "rim"),
        (dict(shadow_color=(2.0, 0.0, 0.0)), "shadow_color"),
        (dict(view=(0.0, 0.0, 0.0)), "view_vector"),
    ],
)
def test_bad_toon_controls_name_their_option(kwargs, option):
    pixels, _ = sphere_map(9)
    with pytest.raises(OptionError, match=option):
        shade.shade(pixels, (0, 0, 1), ramp=ramps.two_tone(), edge_ramp=None, **kwargs)


@pytest.mark.parametrize("light", [(0, 0, 1, 0), (0, 0, 1, -1), (0, 0), [(0, 0, 1), (0, 0, 0)], []])
def test_bad_lights_are_option_errors(light):
    with pytest.raises(OptionError, match="light"):
        shade.light_list(light)
