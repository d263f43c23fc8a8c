"""A low mesh with mirrored UVs and an analytic object-space normal map on
it, for the tangent-space round trips (tests/test_export.py,
tests/test_gltf_browser.py).

The mesh is a gentle relief z = h(x, y) over the unit square, cut at
x = 0.5: the left half maps to u in [0, 0.48] as it is, the right half to
u in [0.52, 1] mirrored (u decreases with x), so its MikkTSpace sign is -1.
The map holds the normals of the relief plus finer bumps g (the "high
mesh"), analytic at every texel centre (extended beyond the charts by the
same formulas, so the gutter is continuous).
"""

from __future__ import annotations

import numpy as np

from toonbake.meshio import Mesh

CELLS = 32  # even: x = 0.5 is a grid line
SCALE = 0.96  # u per unit x in each half


def _h(x, y):
    return 0.05 * np.sin(np.pi * x) * np.sin(2 * np.pi * y)


def _h_grad(x, y):
    return 0.05 * np.pi * np.cos(np.pi * x) * np.sin(2 * np.pi * y), 0.05 * 2 * np.pi * np.sin(np.pi * x) * np.cos(
        2 * np.pi * y
    )


def _g_grad(x, y):
    gx = -0.02 * 6 * np.pi * np.sin(6 * np.pi * x) * np.cos(5 * np.pi * y)
    gy = -0.02 * 5 * np.pi * np.cos(6 * np.pi * x) * np.sin(5 * np.pi * y)
    return gx, gy


def _unit(x, y, z):
    v = np.stack([x, y, z], axis=-1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def mirrored_relief() -> Mesh:
    """The low mesh: (CELLS + 1) * (CELLS + 2) vertices (the cut doubled),
    exact normals, UVs as in the module notes; faces counter-clockwise from +z."""
    g = CELLS
    half = g // 2
    verts, normals, uvs, faces = [], [], [], []
    offset = 0
    for side in (0, 1):
        cols = np.arange(half + 1) + (half if side else 0)
        xs = cols / g
        ys = np.arange(g + 1) / g
        x, y = np.meshgrid(xs, ys)  # (g + 1, half + 1)
        z = _h(x, y)
        hx, hy = _h_grad(x, y)
        u = SCALE * x if side == 0 else 1.0 - SCALE * (x - 0.5)
        verts.append(np.stack([x, y, z], -1).reshape(-1, 3))
        normals.append(_unit(-hx, -hy, np.ones_like(x)).reshape(-1, 3))
        uvs.append(np.stack([u, y], -1).reshape(-1, 2))
        w = half + 1
        j, i = np.meshgrid(np.arange(g), np.arange(half), indexing="ij")
        a = offset + j * w + i
        b, c, d = a + 1, a + w + 1, a + w
        faces.append(np.stack([a, b, c], -1).reshape(-1, 3))
        faces.append(np.stack([a, c, d], -1).reshape(-1, 3))
        offset += (g + 1) * w
    return Mesh(
        vertices=np.concatenate(verts),
        faces=np.concatenate(faces),
        normals=np.concatenate(normals),
        uvs=np.concatenate(uvs),
    )


def surface_xy(u, v):
    """The (x, y) of the surface point at UV (u, v), extended beyond the charts."""
    x = np.where(u < 0.5, u / SCALE, 0.5 + (1.0 - u) / SCALE)
    return x, v


def object_normals(x, y):
    """(..., 3) the object-space normal of relief plus bumps at (x, y)."""
    hx, hy = _h_grad(x, y)
    gx, gy = _g_grad(x, y)
    return _unit(-(hx + gx), -(hy + gy), np.ones_like(x))


def object_map(size: int) -> np.ndarray:
    """(size, size, 4) float32 encoded object-space map, alpha 1 (all covered)."""
    from toonbake.conventions import encode_normals, texel_centers_uv

    uv = texel_centers_uv(size, size)
    x, y = surface_xy(uv[..., 0], uv[..., 1])
    out = np.ones((size, size, 4), np.float32)
    out[..., :3] = encode_normals(object_normals(x, y))
    return out
