"""Pure array geometry: welding, face and vertex normals, crease-aware corner
normals, barycentric interpolation. Vertices (V, 3) float64, faces (F, 3)
int64."""

from __future__ import annotations

import numpy as np


def weld(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge exactly coincident positions.

    Returns ``(unique (U, 3), index (V,))`` with ``unique[index] == vertices``.
    Files split a vertex wherever its UV or normal changes; everything that is
    about the *surface* (normals, decimation) must see it welded.

    Rows are grouped by a 64-bit hash of their bits (one sort of integers,
    several times faster than ``np.unique(axis=0)``), then checked exactly; a
    hash collision, never seen in practice, falls back to a full row sort.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64) + 0.0  # -0.0 == 0.0
    if len(v) == 0:
        return v.reshape(0, 3), np.zeros(0, dtype=np.int64)
    bits = v.view(np.uint64).reshape(-1, 3)
    h = bits[:, 0] * np.uint64(0x9E3779B97F4A7C15)
    h ^= (bits[:, 1] * np.uint64(0xC2B2AE3D27D4EB4F)) >> np.uint64(7)
    h ^= bits[:, 2] * np.uint64(0x165667B19E3779F9)
    order = np.argsort(h, kind="stable")
    hs, vs = h[order], v[order]
    same = hs[1:] == hs[:-1]
    if not np.array_equal(vs[1:][same], vs[:-1][same]):
        order = np.lexsort(v.T[::-1])
        vs = v[order]
        same = np.all(vs[1:] == vs[:-1], axis=1)
    group = np.concatenate([[0], np.cumsum(~same)])
    index = np.empty(len(v), dtype=np.int64)
    index[order] = group
    return vs[np.concatenate([[True], ~same])], index


def weld_groups(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`weld`'s groups of exactly coincident positions, numbered in
    an order of their own: ``(unique (U, 3), index (V,))`` as weld's, for
    what depends only on the groups (sums over each welded vertex).

    weld's hash cancels the sign of x against that of z, so on a mirror-
    symmetric mesh every (x, y, z), (-x, y, -z) pair collides and it falls
    back to its row sort (several times slower); this one is
    :func:`toonbake.kernels.weld_groups_of` (the bake's high normals weld
    with it too), which falls back to weld itself on a collision.
    """
    from toonbake.kernels import weld_groups_of

    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if len(v) == 0:
        return v.reshape(0, 3) + 0.0, np.zeros(0, dtype=np.int64)
    plus = np.empty_like(v)
    index = np.empty(len(v), dtype=np.int64)
    groups = weld_groups_of(v, plus, index)
    if groups < 0:
        return weld(vertices)
    unique = np.empty((groups, 3))
    unique[index] = plus
    return unique, index


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (np.cross is several times
    slower on long arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) float64 unnormalised face normals: length = twice the face area."""
    p0 = vertices[faces[:, 0]]
    return cross(vertices[faces[:, 1]] - p0, vertices[faces[:, 2]] - p0)


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.sqrt(np.einsum("ij,ij->i", v, v))[:, None]
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


def _scatter_add(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """(n, 3) sums of ``values`` (M, 3) rows by ``index`` (M,) (bincount:
    much faster than np.add.at)."""
    return np.stack([np.bincount(index, weights=values[:, k], minlength=n) for k in range(3)], axis=1)


def _vertex_sums(n_vertices: int, wf: np.ndarray, fn: np.ndarray) -> np.ndarray:
    return sum(_scatter_add(wf[:, k], fn, n_vertices) for k in range(3))


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit area-weighted vertex normals, computed on the welded surface
    so split copies of one position get the same normal."""
    unique, index = weld(vertices)
    wf = index[faces]
    return _unit(_vertex_sums(len(unique), wf, face_normals(unique, wf)))[index]


def corner_normals(vertices: np.ndarray, faces: np.ndarray, crease_angle: float) -> np.ndarray:
    """(F, 3, 3) unit normals per face corner, smooth except across creases.

    A corner's normal is the area-weighted sum of the normals of the faces
    around its (welded) vertex whose normal is within ``crease_angle`` degrees
    of its own face's normal, so sharp CAD edges stay sharp while smooth
    regions get ordinary smooth normals. ``crease_angle >= 180`` is fully
    smooth. Only vertices that have such a crease pay for the pairwise test.
    """
    from toonbake.kernels import smooth_corner_normals

    unique, index = weld_groups(vertices)  # the results do not depend on the groups' numbering
    wf = index[faces]  # (F, 3) welded vertex per corner
    n_faces = len(faces)
    # A vertex all of whose faces lie within crease/2 of its smooth normal has
    # all pairwise angles within crease: no split possible there.
    half = np.cos(np.radians(crease_angle) / 2.0) if crease_angle < 180.0 else -np.inf
    fn = np.empty((n_faces, 3))
    result = np.empty((n_faces, 3, 3))  # each corner's smooth normal
    off = np.empty((n_faces, 3), np.bool_)
    if not smooth_corner_normals(unique, wf, half, fn, result, off):
        return result
    fu = _unit(fn)
    sharp_vertex = np.zeros(len(unique), dtype=bool)
    sharp_vertex[wf[off]] = True
    corner_v = wf.reshape(-1)
    sel = np.flatnonzero(sharp_vertex[corner_v])
    if len(sel) == 0:
        return result
    result = result.reshape(-1, 3)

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
    fa, fb = order[a] // 3, order[b] // 3
    keep = np.einsum("ij,ij->i", fu[fa], fu[fb]) >= np.cos(np.radians(crease_angle))
    result[order] = _unit(_scatter_add(a[keep], fn[fb[keep]], len(order)))
    return result.reshape(n_faces, 3, 3)


def shading_normals(
    vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray | None, crease_angle: float
) -> np.ndarray:
    """(F, 3, 3) float32 a mesh's normals per corner: its file's ``normals``
    (V, 3), else :func:`corner_normals` with ``crease_angle``. float32 halves
    the memory traffic of the per-hit lookup and is as precise as Embree's
    float32 hits themselves."""
    if normals is not None:
        return np.asarray(normals).astype(np.float32)[faces]
    return corner_normals(vertices, faces, crease_angle).astype(np.float32)


def interpolate(corner_values: np.ndarray, triangle: np.ndarray, bary, *, dtype=None) -> np.ndarray:
    """Per-corner values interpolated at points given by barycentrics.

    Parameters
    ----------
    corner_values : (F, 3) or (F, 3, C) array
        The values at each face's three corners (``Mesh.corners`` for
        positions, ``uvs[faces]`` for texture coordinates, per-corner normals).
        Per-corner rather than per-vertex + faces, so values that split at a
        vertex (UV seams, creases) are interpolated as the face sees them.
    triangle : (N,) int
        The face of each point.
    bary : pair of (N,) arrays, or (N, 2) array
        Embree's barycentrics ``(u, v)``: the point is
        ``(1 - u - v) p0 + u p1 + v p2``.
    dtype : numpy dtype, optional
        The arithmetic's precision; by default that of ``corner_values``
        (float32 per-corner normals stay float32, as the bake computes
        them). ``np.float64`` widens first (the preview's hit points and UVs).

    Returns
    -------
    (N,) or (N, C) array of ``dtype``
        ``c0 + u (c1 - c0) + v (c2 - c0)``: exact for a field linear over
        each face, and written this one way so every caller gets the same
        bits.

    Examples
    --------
    >>> corners = np.array([[[0.0], [1.0], [2.0]]])  # f = x + 2 y on one face
    >>> interpolate(corners, np.array([0, 0]), (np.array([0.25, 0.5]), np.array([0.5, 0.0])))
    array([[1.25],
           [0.5 ]])
    """
    c = np.asarray(corner_values)[triangle]
    if dtype is not None:
        c = c.astype(dtype)
    if isinstance(bary, np.ndarray) and bary.ndim == 2:
        u, v = bary[:, 0], bary[:, 1]
    else:
        u, v = bary
    trailing = (1,) * (c.ndim - 2)  # broadcast u, v over the value's channels
    u = np.asarray(u, dtype=c.dtype)
    v = np.asarray(v, dtype=c.dtype)
    u, v = u.reshape(u.shape + trailing), v.reshape(v.shape + trailing)
    return c[:, 0] + u * (c[:, 1] - c[:, 0]) + v * (c[:, 2] - c[:, 0])


def interpolate_normals(corner_normals: np.ndarray, triangle: np.ndarray, bary) -> np.ndarray:
    """(N, 3) unit normals: per-corner normals (F, 3, 3) interpolated at
    Embree's barycentrics (:func:`interpolate`, in their own dtype) and
    normalised (a zero sum stays zero). The bake's and the billboard's hit
    normals."""
    n = interpolate(corner_normals, triangle, bary)
    return n / np.maximum(np.sqrt(np.einsum("ij,ij->i", n, n)), 1e-30)[:, None]


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """(F, 3) bool: whether edge k of each face (corner k to corner k+1) is
    used by that face only. On a UV-split mesh these are the chart borders."""
    faces = np.asarray(faces, dtype=np.int64)
    a = faces.reshape(-1)
    b = np.roll(faces, -1, axis=1).reshape(-1)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * (int(faces.max()) + 1) + hi
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    return (counts[inverse] == 1).reshape(-1, 3)


def edge_neighbours(vertices: np.ndarray, faces: np.ndarray, welded: np.ndarray | None = None) -> np.ndarray:
    """(F, 3) int64: for edge k of each face (corner k to corner k+1), the
    face across it on the *welded* surface, -1 on an open boundary.

    A UV-split mesh has copies of a vertex on either side of a chart seam;
    welding them finds the face a seam separates. Where more than two faces
    share an edge (non-manifold) the other one with the lowest index is
    taken, so the result is deterministic.
    """
    faces = np.asarray(faces, dtype=np.int64)
    index = weld(vertices)[1] if welded is None else welded
    w = index[faces]
    a = w.reshape(-1)
    b = np.roll(w, -1, axis=1).reshape(-1)
    key = np.minimum(a, b) * (int(w.max()) + 1) + np.maximum(a, b)
    order = np.lexsort((np.arange(len(key)) // 3, key))
    ks = key[order]
    face = order // 3
    out = np.full(len(key), -1, dtype=np.int64)
    # In each run of equal keys (sorted by face), every member takes the run's
    # first face, and the first takes the second: the other face, lowest index.
    start = np.r_[True, ks[1:] != ks[:-1]]
    run = np.cumsum(start) - 1
    first = np.flatnonzero(start)
    size = np.diff(np.r_[first, len(ks)])
    shared = size[run] > 1
    second = np.minimum(first + 1, len(ks) - 1)
    head = np.arange(len(ks)) == first[run]
    other = np.where(head, face[second[run]], face[first[run]])
    out[order[shared]] = other[shared]
    out[out == np.arange(len(key)) // 3] = -1  # a face folded onto itself
    return out.reshape(-1, 3)


def unfold_across(
    vertices: np.ndarray,
    faces: np.ndarray,
    corner_uv: np.ndarray,
    face: np.ndarray,
    edge: np.ndarray,
    other: np.ndarray,
    welded: np.ndarray | None = None,
):
    """The triangle ``other`` across edge ``edge`` of ``face`` (all (M,)),
    rotated about the shared edge into ``face``'s plane and mapped into its
    UV chart by ``face``'s own affine 3D -> UV map (the chart's scale and
    stretch there). ``corner_uv`` (M, 3, 2) are ``face``'s corner UVs (its
    own, or those of an earlier unfolding).

    Returns ``(uv (M, 3, 2) float64, corners (M, 3) int64, ok (M,) bool)``:
    the unfolded triangle's UVs for ``other``'s corners ``corners`` (the
    shared edge's two, in ``face``'s order, then the far one), so a point
    with barycentrics ``b`` in ``uv`` is the point of ``other`` with
    barycentrics ``b`` on ``corners``. ``ok`` is False where ``face`` is
    degenerate (a degenerate ``other`` unfolds to a zero-area triangle,
    which the rasteriser skips).
    """
    faces = np.asarray(faces, dtype=np.int64)
    f, g = faces[face], faces[other]
    k = np.asarray(edge, dtype=np.int64)
    rows = np.arange(len(f))
    ia, ib, ic = f[rows, k], f[rows, (k + 1) % 3], f[rows, (k + 2) % 3]
    if welded is None:  # (V,) the welded index of each vertex (weld's second result)
        welded = weld(vertices)[1]
    wg = welded[g]
    ca = np.argmax(wg == welded[ia][:, None], axis=1)
    cb = np.argmax(wg == welded[ib][:, None], axis=1)
    cw = 3 - ca - cb
    pa, pb, pc = vertices[ia], vertices[ib], vertices[ic]
    pw = vertices[g[rows, np.clip(cw, 0, 2)]]
    e = pb - pa
    ee = np.einsum("ij,ij->i", e, e)
    safe = np.maximum(ee, 1e-300)
    s = np.einsum("ij,ij->i", pw - pa, e) / safe
    h = np.linalg.norm(pw - pa - s[:, None] * e, axis=1)
    tc = np.einsum("ij,ij->i", pc - pa, e) / safe
    perp = np.linalg.norm(pc - pa - tc[:, None] * e, axis=1)
    ok = (ee > 0) & (perp > 1e-12 * np.sqrt(safe)) & (cw >= 0) & (cw <= 2) & (ca != cb)
    # The far corner rotated into face's plane, on the side away from face's
    # third corner, in face's affine frame A + beta (B - A) + gamma (C - A).
    q = h / np.where(ok, perp, 1.0)
    beta, gamma = s + q * tc, -q
    cuv = np.asarray(corner_uv, dtype=np.float64)
    ua, ub, uc = cuv[rows, k], cuv[rows, (k + 1) % 3], cuv[rows, (k + 2) % 3]
    uw = ua + beta[:, None] * (ub - ua) + gamma[:, None] * (uc - ua)
    uv = np.stack([ua, ub, uw], axis=1)
    corners = np.stack([ca, cb, cw], axis=1)
    return uv, corners, ok


def crease_edges(vertices: np.ndarray, faces: np.ndarray, crease_angle: float) -> np.ndarray:
    """(F, 3) bool: edge k of each face is a hard edge of the welded surface,
    where the faces on either side meet at more than ``crease_angle``
    degrees (open boundaries are not creases)."""
    across = edge_neighbours(vertices, faces)
    fn = _unit(face_normals(vertices, faces))
    has = across >= 0
    cosine = np.einsum("fkj,fj->fk", fn[np.where(has, across, 0)], fn)
    return has & (cosine < np.cos(np.radians(crease_angle)))
