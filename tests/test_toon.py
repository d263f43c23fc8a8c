"""toonbake.toon: the equations are written once, and the stages that shade
use that one copy (their behaviour is tested in test_shade.py, test_sweep.py,
test_preview.py and test_glsl.py)."""

import numpy as np

from toonbake import preview, ramps, shade, sweep, toon, viewer


def test_the_stages_names_are_toons_own_objects():
    for name in (
        "prepare",
        "shade_prepared",
        "light_list",
        "toon_colour",
        "seam_ring",
        "resolve_edge_step",
        "Prepared",
        "DEFAULT_VIEW",
        "WHITE",
    ):
        assert getattr(shade, name) is getattr(toon, name), name
    assert preview.Style is toon.Style and viewer.Style is toon.Style
    assert sweep.shade_prepared is toon.shade_prepared


def test_shade_is_prepare_then_shade_prepared_bit_for_bit():
    # A crease between two planes 60 degrees apart, chart coverage with a
    # gutter, several lights and bands: every path of both functions runs.
    rng = np.random.default_rng(7)
    normals = rng.normal(size=(24, 20, 3))
    normals[:, :10] = (0.0, 0.0, 1.0)
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    pixels = np.concatenate([(normals + 1) / 2, np.ones((24, 20, 1))], axis=2).astype(np.float32)
    pixels[:3, :, 3] = 0.0
    three, edge = ramps.builtin("three-tone"), ramps.step_edge()
    for light, extra in (((0.3, 0.6, 1.0), {}), ([(0, 0, 1), (1, 0, 0, 0.5)], dict(specular=0.9, rim=0.2))):
        style = toon.Style(three, edge, edge_width=1.0, edge_step=1.5, **extra)
        expected = style.shade(style.prepare(pixels, silhouette=False), light)
        got = shade.shade(pixels, light, ramp=three, edge_ramp=edge, edge_width=1.0, edge_step=1.5, **extra)
        assert got.dtype == np.float32 and np.array_equal(got, expected)
