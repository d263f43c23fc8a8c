"""Meshes that exercise every rule of MikkTSpace, for tests/test_tangent.py
and for bench/blender_goldens.py (which stores Blender's tangents of them in
tests/data/blender_tangents.npz). Deterministic: fixed formulas only."""

from __future__ import annotations

import numpy as np

from toonbake import procedural
from toonbake.geometry import vertex_normals
from toonbake.meshio import Mesh


def _relief(cells: int) -> Mesh:
    return procedural.heightfield(
        lambda x, y: 0.05 * np.sin(5 * x + 1) * np.cos(4 * y),
        lambda x, y: (0.25 * np.cos(5 * x + 1) * np.cos(4 * y), -0.2 * np.sin(5 * x + 1) * np.sin(4 * y)),
        cells,
    )


def mirrored() -> Mesh:
    """A relief whose right half has mirrored UVs (u -> 1 - u), sharing the
    middle column: orientation flips there with no UV seam."""
    m = _relief(8)
    uv = m.uvs.copy()
    right = uv[:, 0] > 0.5
    uv[right, 0] = 1.0 - uv[right, 0]
    return m.replace(uvs=uv)


def gwa_fan() -> Mesh:
    """Two fans of 8 triangles around one vertex whose UVs make one triangle
    zero-area ("group with anything") between triangles of both UV
    orientations: the order-dependent rule of MikkTSpace."""
    meshes = []
    # In the first fan a face before the zero-area one comes first (it takes
    # their orientation), in the second the mirrored face does.
    for shift, collapse in ((0.0, 2), (3.0, 7)):
        k = np.arange(8)
        angle = 2 * np.pi * k / 8
        ring = np.stack([np.cos(angle) + shift, np.sin(angle), 0.1 * np.cos(3 * angle)], axis=1)
        centre = np.array([[shift, 0.0, 0.15]])
        v = np.concatenate([centre, ring])
        uv = np.concatenate([[[0.5, 0.5]], 0.5 + 0.4 * np.stack([np.cos(angle), np.sin(angle)], axis=1)])
        # Ring vertex j = collapse + 1 moved to the far side of the centre on
        # the line centre -> ring[collapse]: triangle (centre, collapse, j)
        # has zero UV area, the triangle after it is mirrored.
        uv[1 + (collapse + 1) % 8] = 0.5 - 0.3 * (uv[1 + collapse] - 0.5)
        f = np.stack([np.zeros(8, int), 1 + k, 1 + (k + 1) % 8], axis=1)
        meshes.append((v, f, uv))
    return _join(meshes)


def degenerate() -> Mesh:
    """A strip with a triangle whose two corners share a position (different
    UVs), and one whose corners all coincide with no good twin."""
    m = _relief(3)
    v, f, uv = m.vertices, m.faces, m.uvs
    # A sliver glued on vertex 5: corners 5, a copy of 5 with another UV, and 6.
    nv = len(v)
    lone = v[[9, 9, 9]] + [0, 0, 0.3]
    v2 = np.concatenate([v, v[[5]], lone])
    uv2 = np.concatenate([uv, uv[[5]] + [0.01, 0.02], [[0.9, 0.1], [0.8, 0.2], [0.85, 0.3]]])
    f2 = np.concatenate([f, [[5, nv, 6]], [[nv + 1, nv + 2, nv + 3]]])
    n2 = np.concatenate([m.normals, m.normals[[5]], np.tile([0, 0, 1.0], (3, 1))])
    return Mesh(vertices=v2, faces=f2, normals=n2, uvs=uv2)


def non_manifold() -> Mesh:
    """Three triangles on one edge (a fin), and two wound the same way on another."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1], [1.5, 1, 0.2], [1.5, -0.5, 0.3]], float)
    uv = np.array([[0, 0], [1, 0], [0.5, 1], [0.5, -1], [0.4, 0.6], [1.4, 0.9], [1.3, -0.4]], float) * 0.4 + 0.4
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 5, 2], [1, 5, 6], [1, 6, 3]])
    return Mesh(vertices=v, faces=f, normals=vertex_normals(v, f), uvs=uv)


def hard_cube() -> Mesh:
    """A cube with one chart and one normal per side (24 vertices); the two
    sides across the y axis have mirrored UVs."""
    vs, fs, ns, uvs = [], [], [], []
    for axis in range(3):
        for s in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = s
            u_axis, v_axis = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
            corners = [0.5 * n + a * u_axis * 0.5 + b * v_axis * 0.5 for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
            base = len(vs)
            vs += corners
            ns += [n] * 4
            side = 2 * axis + (s > 0)
            cell = np.array([side % 3, side // 3]) / 3.0
            local = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
            if axis == 1:
                local[:, 0] = 1 - local[:, 0]
            uvs += list(cell + 0.05 + 0.23 * local)
            quad = [[0, 1, 2], [0, 2, 3]] if s > 0 else [[0, 2, 1], [0, 3, 2]]
            fs += [[base + i for i in t] for t in quad]
    return Mesh(vertices=np.array(vs), faces=np.array(fs), normals=np.array(ns), uvs=np.array(uvs))


def _join(parts) -> Mesh:
    v, f, uv = [], [], []
    offset = 0
    for pv, pf, puv in parts:
        v.append(pv)
        f.append(pf + offset)
        uv.append(puv)
        offset += len(pv)
    v, f = np.concatenate(v), np.concatenate(f)
    return Mesh(vertices=v, faces=f, normals=vertex_normals(v, f), uvs=np.concatenate(uv))


def unwrapped_sphere() -> Mesh:
    """A decimated, xatlas-unwrapped sphere, as the bake makes its low meshes."""
    from toonbake.bake import BakeSettings, prepare_low

    return prepare_low(procedural.icosphere(3), None, BakeSettings(size=128, faces=300)).mesh


MESHES = {
    "mirrored": mirrored,
    "gwa_fan": gwa_fan,
    "degenerate": degenerate,
    "non_manifold": non_manifold,
    "hard_cube": hard_cube,
}
