"""Pure array geometry: welding, face and vertex normals, crease-aware corner
normals. Vertices (V, 3) float64, faces (F, 3) int64."""

from __future__ import annotations

import numpy as np


def weld(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge exactly coincident positions.

    Returns ``(unique (U, 3), index (V,))`` with ``unique[index] == vertices``.
    Files split a vertex wherever its UV or normal changes; everything that is
    about the *surface* (normals, decimation) must see it welded.
    """
    unique, index = np.unique(np.asarray(vertices, dtype=np.float64), axis=0, return_inverse=True)
    return unique, index.reshape(-1)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) float64 unnormalised face normals: length = twice the face area."""
    c = vertices[faces]
    return np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit area-weighted vertex normals, computed on the welded surface
    so split copies of one position get the same normal."""
    unique, index = weld(vertices)
    fn = face_normals(unique, index[faces])
    acc = np.zeros_like(unique)
    for k in range(3):
        np.add.at(acc, index[faces[:, k]], fn)
    return _unit(acc)[index]


def corner_normals(vertices: np.ndarray, faces: np.ndarray, crease_angle: float) -> np.ndarray:
    """(F, 3, 3) unit normals per face corner, smooth except across creases.

    A corner's normal is the area-weighted sum of the normals of the faces
    around its (welded) vertex whose normal is within ``crease_angle`` degrees
    of its own face's normal, so sharp CAD edges stay sharp while smooth
    regions get ordinary smooth normals. ``crease_angle >= 180`` is fully
    smooth. Only vertices that have such a crease pay for the pairwise test.
    """
    unique, index = weld(vertices)
    wf = index[faces]  # (F, 3) welded vertex per corner
    fn = face_normals(unique, wf)
    fu = _unit(fn)
    n_faces = len(faces)
    corner_v = wf.reshape(-1)
    corner_f = np.repeat(np.arange(n_faces), 3)
    smooth = np.zeros_like(unique)
    np.add.at(smooth, corner_v, fn[corner_f])
    smooth = _unit(smooth)
    result = smooth[corner_v]  # (3F, 3)
    if crease_angle >= 180.0:
        return result.reshape(n_faces, 3, 3)

    # A vertex all of whose faces lie within crease/2 of its smooth normal has
    # all pairwise angles within crease: no split possible there.
    half = np.cos(np.radians(crease_angle) / 2.0)
    off = np.einsum("ij,ij->i", fu[corner_f], smooth[corner_v]) < half
    sharp_vertex = np.zeros(len(unique), dtype=bool)
    sharp_vertex[corner_v[off]] = True
    sel = np.flatnonzero(sharp_vertex[corner_v])
    if len(sel) == 0:
        return result.reshape(n_faces, 3, 3)

    order = sel[np.argsort(corner_v[sel], kind="stable")]
    verts = corner_v[order]
    starts = np.flatnonzero(np.r_[True, verts[1:] != verts[:-1]])
    sizes = np.diff(np.r_[starts, len(order)])
    group = np.repeat(np.arange(len(starts)), sizes)
    # Every ordered pair (a, b) of corners around the same vertex.
    pair_count = sizes[group]
    a = np.repeat(np.arange(len(order)), pair_count)
    first = np.repeat(starts[group], pair_count)
    b = first + (np.arange(len(a)) - np.repeat(np.cumsum(pair_count) - pair_count, pair_count))
    fa, fb = corner_f[order[a]], corner_f[order[b]]
    keep = np.einsum("ij,ij->i", fu[fa], fu[fb]) >= np.cos(np.radians(crease_angle))
    acc = np.zeros((len(order), 3))
    np.add.at(acc, a[keep], fn[fb[keep]])
    result[order] = _unit(acc)
    return result.reshape(n_faces, 3, 3)
