"""Signed mean curvature of a surface mesh, per vertex, for the curvature map.

Method: the cotangent Laplace-Beltrami operator with mixed Voronoi areas
(Meyer, Desbrun, Schroeder and Barr, "Discrete Differential-Geometry
Operators for Triangulated 2-Manifolds", 2003), on the mesh welded by
position (copies of a vertex at UV or normal seams are one point of the
surface). At vertex i

    K(i) = 1 / (2 A_i) * sum_j (cot a_ij + cot b_ij) (x_j - x_i)  = -2 H n,

so ``H = -K . n / 2`` with n the area-weighted vertex normal: positive where
the surface is convex (bends away from its normal, a sphere of radius r
with outward faces has H = 1/r), negative in creases and cavities. A vertex
on an open boundary has no full ring (K is meaningless there): it takes
the mean of its interior neighbours' H (0 without any).

The bake interpolates the vertex values at each hit with the hit's
barycentrics (a smooth field, unlike the normal map's derivatives, which
would need the UV layout's metric and break at chart seams), and maps
them to [0, 1] with :func:`encode`.
"""

from __future__ import annotations

import numpy as np

from toonbake import geometry


def mean_curvature(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) float64 signed mean curvature at each vertex (1/length units;
    copies of a position get the same value). See the module notes."""
    unique, index = geometry.weld(np.asarray(vertices, dtype=np.float64))
    wf = index[np.asarray(faces, dtype=np.int64)]
    h = _welded_mean_curvature(unique, wf)
    return h[index]


def _welded_mean_curvature(x: np.ndarray, f: np.ndarray) -> np.ndarray:
    nv = len(x)
    corner = [np.ascontiguousarray(f[:, k]) for k in range(3)]
    p = [x[c] for c in corner]
    e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]]  # e[k]: the edge opposite corner k
    cross = geometry.cross(e[2], -e[1])  # (p1 - p0) x (p2 - p0)
    double_area = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    inv = np.divide(1.0, double_area, out=np.zeros_like(double_area), where=double_area > 1e-300)
    # cot of corner k = (a . b) / |a x b|, a and b its two edges (-e[k+1], e[k+2]).
    cot = [-np.einsum("ij,ij->i", e[(k + 1) % 3], e[(k + 2) % 3]) * inv for k in range(3)]
    sq = [np.einsum("ij,ij->i", ek, ek) for ek in e]
    area = 0.5 * double_area
    any_obtuse = (cot[0] < 0) | (cot[1] < 0) | (cot[2] < 0)
    laplace = np.zeros((nv, 3))
    normal = np.zeros((nv, 3))
    mixed = np.zeros(nv)
    for m in range(3):
        # Corner m adds to its vertex: the Laplacian terms of its two edges
        # (it is endpoint i of the edge opposite m-1 and endpoint j of the
        # edge opposite m+1); its mixed area (Voronoi in a non-obtuse
        # triangle, else area/2 at the obtuse corner, area/4 at the others);
        # the face's area-weighted normal.
        a, b = (m - 1) % 3, (m + 1) % 3
        term = cot[a][:, None] * e[a] - cot[b][:, None] * e[b]
        voronoi = (sq[b] * cot[b] + sq[a] * cot[a]) * 0.125
        share = np.where(any_obtuse, np.where(cot[m] < 0, 0.5, 0.25) * area, voronoi)
        mixed += np.bincount(corner[m], weights=share, minlength=nv)
        for c in range(3):
            laplace[:, c] += np.bincount(corner[m], weights=np.ascontiguousarray(term[:, c]), minlength=nv)
            normal[:, c] += np.bincount(corner[m], weights=np.ascontiguousarray(cross[:, c]), minlength=nv)
    length = np.sqrt(np.einsum("ij,ij->i", normal, normal))
    unit = np.divide(normal, length[:, None], out=np.zeros_like(normal), where=(length > 0)[:, None])
    k_vec = np.divide(laplace, (2.0 * mixed)[:, None], out=np.zeros_like(laplace), where=(mixed > 0)[:, None])
    h = -0.5 * np.einsum("ij,ij->i", k_vec, unit)
    boundary = _boundary_vertices(f, nv)
    if boundary.any():
        h = _fill_boundary(h, f, boundary)
    return h


def _boundary_vertices(f: np.ndarray, nv: int) -> np.ndarray:
    """(V,) bool: vertices on an edge that only one face uses."""
    a = f.reshape(-1)
    b = np.roll(f, -1, axis=1).reshape(-1)
    key = np.sort(np.minimum(a, b) * np.int64(nv) + np.maximum(a, b))
    single = np.ones(len(key), dtype=bool)
    same = key[1:] == key[:-1]
    single[1:] &= ~same
    single[:-1] &= ~same
    out = np.zeros(nv, dtype=bool)
    out[key[single] // nv] = True
    out[key[single] % nv] = True
    return out


def _fill_boundary(h: np.ndarray, f: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """Boundary vertices take the mean H of their interior neighbours."""
    a = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    b = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    use = boundary[a] & ~boundary[b]
    nv = len(h)
    total = np.bincount(a[use], weights=h[b[use]], minlength=nv)
    count = np.bincount(a[use], minlength=nv)
    out = h.copy()
    out[boundary] = np.where(count[boundary] > 0, total[boundary] / np.maximum(count[boundary], 1), 0.0)
    return out


def encode(h: np.ndarray, radius: float) -> np.ndarray:
    """Mean curvature ``h`` to map values in [0, 1]: ``0.5 + 0.5 clamp(h R, -1, 1)``
    with ``R = radius`` (mesh units): 0.5 flat, 1 convex with a radius of
    curvature of R or less, 0 concave with R or less. float32."""
    return (0.5 + 0.5 * np.clip(np.asarray(h, dtype=np.float64) * radius, -1.0, 1.0)).astype(np.float32)


def auto_radius(h: np.ndarray, *, percentile: float = 99.0, fallback: float = 1.0) -> float:
    """A radius that maps the ``percentile`` of ``|h|`` to the map's ends
    (``fallback`` when the surface is flat)."""
    h = np.abs(np.asarray(h, dtype=np.float64))
    h = h[np.isfinite(h)]
    if len(h) == 0:
        return float(fallback)
    top = float(np.percentile(h, percentile))
    return 1.0 / top if top > 0 else float(fallback)
