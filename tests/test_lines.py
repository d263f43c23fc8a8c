"""Lines on real atlases, end to end (bake, then shade): creases across chart
seams are drawn, smooth seams are not, and the same surface gets the same
lines at every map size (../docs/method.md, "On an atlas and at any map size")."""

import numpy as np
import pytest
from scipy import ndimage

from toonbake import geometry, procedural, ramps, shade
from toonbake.bake import BakeSettings, bake
from toonbake.meshio import Mesh


def line_mask(normals: np.ndarray, *, rings: int, edge_step="auto") -> np.ndarray:
    """(H, W) bool: the outlined texels (W < 0.5) of the default shading."""
    edge = ramps.choose("two-tone").edge
    factor = shade.prepare(normals, edge_ramp=edge, edge_step=edge_step, seam_rings=rings).factor
    return factor[..., :3].mean(axis=-1) < 0.5


def edge_texels(low: Mesh, size: int, edges: np.ndarray) -> np.ndarray:
    """(P, 2) texel (column, row) of points along the UV images of the flagged
    (F, 3) edges, each image of a seam edge (both charts) on its own."""
    face, edge = np.nonzero(edges)
    uv = low.uvs[low.faces]
    a, b = uv[face, edge], uv[face, (edge + 1) % 3]
    t = np.linspace(0.05, 0.95, 19)
    p = a[:, None] + t[None, :, None] * (b - a)[:, None]
    return np.floor(np.stack([p[..., 0] * size, (1 - p[..., 1]) * size], axis=-1)).astype(int).reshape(-1, 2)


def lined_fraction(lines: np.ndarray, texels: np.ndarray, step: int) -> float:
    """Fraction of the points with a line within ``step`` texels (the
    stencil's reach): eq. 2's signed max draws a crease's line on the side
    whose encoded normal is the larger, in that chart or in its seam ring."""
    near = ndimage.maximum_filter(lines, size=2 * step + 1)
    return float(near[texels[:, 1], texels[:, 0]].mean())


def test_a_boxs_creases_are_outlined_along_both_charts_images_of_them():
    size = 1024
    result = bake(procedural.relief_box(48), settings=BakeSettings(size=size))
    low = result.low.mesh
    creases = geometry.crease_edges(low.vertices, low.faces, 60.0)
    texels = edge_texels(low, size, creases)
    rings = result.stats["seam_rings"]
    # Measured: 0.93 with the seam rings; 0.36 with plain padding, whose
    # copies hide the crease from the chart on its lower side.
    assert lined_fraction(line_mask(result.normals, rings=rings), texels, 1) >= 0.9
    assert lined_fraction(line_mask(result.normals, rings=0), texels, 1) < 0.5


def test_the_smooth_seams_of_a_decimated_sphere_draw_no_line():
    size = 512
    result = bake(procedural.icosphere(5), settings=BakeSettings(size=size, faces=2000))
    low = result.low.mesh
    seams = geometry.boundary_edges(low.faces) & ~geometry.crease_edges(low.vertices, low.faces, 60.0)
    texels = edge_texels(low, size, seams)
    lines = line_mask(result.normals, rings=result.stats["seam_rings"])
    assert len(texels) > 1000
    assert lines[texels[:, 1], texels[:, 0]].mean() <= 0.01


def folds(width: float = 0.0015, slope: float = 1.0, xs=(0.3, 0.7), ys=(0.45,)) -> Mesh:
    """A relief over the unit square with smooth folds of fixed world width:
    z = sum slope w log cosh((t - c) / w) along x = c and y = c (the
    surface turns by 2 atan(slope) across about 3 w). The grid is fine only
    across the folds, with analytic normals, so a 4096^2 bake resolves them."""

    def axis(centres):
        return np.unique(
            np.concatenate([np.linspace(0, 1, 101)] + [c + np.linspace(-5 * width, 5 * width, 81) for c in centres])
        )

    def profile(t, centres):
        h = sum(slope * width * np.log(np.cosh((t - c) / width)) for c in centres)
        return h, sum(slope * np.tanh((t - c) / width) for c in centres)

    gx, gy = axis(xs), axis(ys)
    x, y = np.meshgrid(gx, gy)
    hx, dx = profile(x, xs)
    hy, dy = profile(y, ys)
    n = np.stack([-dx, -dy, np.ones_like(x)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return Mesh(
        vertices=np.stack([x, y, hx + hy], axis=-1).reshape(-1, 3),
        faces=procedural.grid_faces(len(gx) - 1, len(gy) - 1),
        normals=n.reshape(-1, 3),
        uvs=np.stack([x, y], axis=-1).reshape(-1, 2),
    )


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def box_down(mask: np.ndarray, size: int) -> np.ndarray:
    k = mask.shape[0] // size
    return mask.reshape(size, k, size, k).mean(axis=(1, 3)) >= 0.5


@pytest.mark.slow
def test_the_same_folds_get_the_same_lines_at_1024_2048_and_4096():
    high = folds()
    masks = {}
    for size in (1024, 2048, 4096):
        result = bake(high, low=procedural.quad(), settings=BakeSettings(size=size, max_distance=2.0))
        masks[size] = line_mask(result.normals, rings=0)
        if size == 2048:
            literal = line_mask(result.normals, rings=0, edge_step=1)
    assert masks[1024].mean() > 5e-4  # the folds are drawn
    for size in (2048, 4096):
        # Measured: IoU 0.993 (2048) and 0.995 (4096).
        assert iou(box_down(masks[size], 1024), masks[1024]) >= 0.7
    # The paper's one-texel stencil on the 2048^2 map: the folds' change per
    # texel halves and their lines fade (measured: none left).
    assert iou(box_down(literal, 1024), masks[1024]) < 0.3
