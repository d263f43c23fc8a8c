"""The numpy rasteriser as it was before its loops were compiled (commit
803ba27 of toonbake/raster.py): the reference tests/test_raster_kernels.py
holds the compiled one to, array for array and bit for bit. The helpers
that did not change are imported from toonbake.raster."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from toonbake.conventions import ring_owners, uv_to_pixel
from toonbake.raster import (
    _CHUNK,
    _FAN_STEPS,
    BORDER_INSET,
    OVERLAP_DEPTH,
    Raster,
    SeamSamples,
    _barycentric,
    _closest_barycentric,
    _inset_floors,
    _inset_from_border,
    _narrow_spans,
    _overlaps,
    _plane_coefficients,
    chart_labels,
    sample_offsets,
)


def _row_spans(p: np.ndarray, height: int, width: int):
    """For triangles ``p`` (T, 3, 2) in pixel coordinates: every (triangle,
    row) pair and the first/last texel column the triangle touches in it."""
    ymin = p[:, :, 1].min(axis=1)
    ymax = p[:, :, 1].max(axis=1)
    r0 = np.clip(np.floor(ymin), 0, height - 1).astype(np.int64)
    r1 = np.clip(np.ceil(ymax) - 1, 0, height - 1).astype(np.int64)
    r1 = np.maximum(r1, r0)
    nrows = r1 - r0 + 1
    tri = np.repeat(np.arange(len(p)), nrows)
    row = np.repeat(r0, nrows) + (np.arange(len(tri)) - np.repeat(np.cumsum(nrows) - nrows, nrows))
    q = p[tri]  # (R, 3, 2)
    lo_y, hi_y = row.astype(np.float64), row + 1.0
    xs = [q[:, :, 0]]
    inside = [(q[:, :, 1] >= lo_y[:, None]) & (q[:, :, 1] <= hi_y[:, None])]
    a, b = q, np.roll(q, -1, axis=1)  # the three edges a -> b
    dy = b[:, :, 1] - a[:, :, 1]
    safe = np.where(dy == 0, 1.0, dy)
    for c in (lo_y, hi_y):
        t = (c[:, None] - a[:, :, 1]) / safe
        xs.append(a[:, :, 0] + t * (b[:, :, 0] - a[:, :, 0]))
        inside.append((dy != 0) & (t >= 0) & (t <= 1))
    xs = np.concatenate(xs, axis=1)
    ok = np.concatenate(inside, axis=1)
    xmin = np.where(ok, xs, np.inf).min(axis=1)
    xmax = np.where(ok, xs, -np.inf).max(axis=1)
    has = np.isfinite(xmin)
    c0 = np.floor(xmin[has])
    c1 = np.maximum(np.ceil(xmax[has]) - 1, c0)
    keep = (c1 >= 0) & (c0 <= width - 1)
    tri, row = tri[has][keep], row[has][keep]
    c0 = np.clip(c0[keep], 0, width - 1).astype(np.int64)
    c1 = np.clip(c1[keep], 0, width - 1).astype(np.int64)
    return tri, row, c0, c1


def _expand(tri, row, c0, c1):
    n = c1 - c0 + 1
    t = np.repeat(tri, n)
    r = np.repeat(row, n)
    c = np.repeat(c0, n) + (np.arange(len(t)) - np.repeat(np.cumsum(n) - n, n))
    return t, r, c


def rasterize(
    uv_corners: np.ndarray,
    width: int,
    height: int,
    *,
    samples: int = 1,
    border: np.ndarray | None = None,
    threads: int = 2,
    owners: tuple[np.ndarray, np.ndarray] | None = None,
    first_wins: bool = False,
) -> Raster:
    """Rasterise triangles given by their corner UVs ``(F, 3, 2)``.

    ``border`` (F, 3) bool marks chart-border edges (see
    :func:`toonbake.geometry.boundary_edges`); samples near them are moved
    inside (module notes). ``owners`` = ``(label (F,), texel_label (H, W))``
    int: a triangle samples only the texels whose label is its own (-1
    allows none); :func:`rasterize_seams` uses it.

    Degenerate (zero UV area) triangles are skipped. A sample several
    triangles claim goes to the triangle it lies deepest inside (ties: the
    lower index), so the result does not depend on chunking; but where it
    lies strictly inside (deeper than :data:`OVERLAP_DEPTH`) two or more,
    overlapping UVs, with ``first_wins`` the lowest index of those wins
    (mirrored halves then bake from one side, not texel by texel from
    either). Such texels are counted in :attr:`Raster.overlap_texels`.
    """
    uv_corners = np.asarray(uv_corners, dtype=np.float64)
    p_all = uv_to_pixel(uv_corners, width, height)
    e0 = p_all[:, 1] - p_all[:, 0]
    e1 = p_all[:, 2] - p_all[:, 0]
    area2 = np.abs(e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0])
    valid = np.flatnonzero((area2 > 1e-12) & np.all(np.isfinite(p_all), axis=(1, 2)))
    offsets = sample_offsets(samples)
    k = len(offsets)

    tri, row, c0, c1 = _row_spans(p_all[valid], height, width)
    tri = valid[tri]
    if owners is not None:
        tri, row, c0, c1 = _narrow_spans(tri, row, c0, c1, np.asarray(owners[1]).reshape(height, width) >= 0)
    per_span = (c1 - c0 + 1) * k
    bounds = np.searchsorted(np.cumsum(per_span), np.arange(_CHUNK, per_span.sum() + _CHUNK, _CHUNK))
    starts = np.r_[0, bounds[:-1] + 1] if len(bounds) else np.array([0])
    coef = np.zeros((len(p_all), 2, 3))
    coef[valid] = _plane_coefficients(p_all[valid])
    if owners is not None:
        own_label = np.asarray(owners[0], dtype=np.int64)
        texel_label = np.asarray(owners[1], dtype=np.int64).reshape(-1)

    def chunk(span):
        s0, s1 = span
        t, r, c = _expand(tri[s0:s1], row[s0:s1], c0[s0:s1], c1[s0:s1])
        texel = r * width + c
        if owners is not None:
            mine = texel_label[texel] == own_label[t]
            t, r, c, texel = t[mine], r[mine], c[mine], texel[mine]
        cf = coef[t]  # (N, 2, 3)
        claimed = np.zeros(len(t), dtype=bool)
        found = []
        for sid in range(k):
            x = c + offsets[sid, 0]
            y = r + offsets[sid, 1]
            b1 = cf[:, 0, 0] * x + cf[:, 0, 1] * y + cf[:, 0, 2]
            b2 = cf[:, 1, 0] * x + cf[:, 1, 1] * y + cf[:, 1, 2]
            ok = (b1 >= -1e-12) & (b2 >= -1e-12) & (b1 + b2 <= 1.0 + 1e-12)
            claimed |= ok
            inside = np.flatnonzero(ok)
            found.append((texel[inside] * k + sid, t[inside], b1[inside], b2[inside]))
        # Candidates none of whose sample points fell inside: their texel may
        # still need an edge sample (decided once every chunk is done).
        return found, (texel[~claimed], t[~claimed])

    spans = [(a, b) for a, b in zip(starts, np.r_[bounds[:-1] + 1, len(tri)] if len(bounds) else [len(tri)]) if b > a]
    # numpy releases the GIL in these array operations: chunks run on threads
    # (results in chunk order, so the output does not depend on scheduling).
    if threads > 1 and len(spans) > 1:
        with ThreadPoolExecutor(threads) as pool:
            results = list(pool.map(chunk, spans))
    else:
        results = [chunk(sp) for sp in spans]
    keys = [f[0] for found, _ in results for f in found]
    tris = [f[1] for found, _ in results for f in found]
    b1s = [f[2] for found, _ in results for f in found]
    b2s = [f[3] for found, _ in results for f in found]
    touch = [t for _, t in results]

    key = np.concatenate(keys) if keys else np.zeros(0, np.int64)
    t_in = np.concatenate(tris) if tris else np.zeros(0, np.int64)
    b1 = np.concatenate(b1s) if b1s else np.zeros(0)
    b2 = np.concatenate(b2s) if b2s else np.zeros(0)
    depth = np.minimum(np.minimum(1.0 - b1 - b2, b1), b2)
    # first_wins: where two faces overlap (a sample strictly inside both:
    # mirrored halves), the lower face index wins outright, not the deeper:
    # their depths are equal but for rounding, which would mix the halves
    # texel by texel. On shared edges (depth 0 in one) the deeper still wins.
    rank = np.where(depth > OVERLAP_DEPTH, np.inf, depth) if first_wins else depth
    keep, involved = _unique_owner(key, t_in, rank, width * height * k)
    overlap_texels, overlap_pair = _overlaps(key[involved], t_in[involved], depth[involved], k)
    key, t_in = key[keep], t_in[keep]
    b_in = np.empty((len(keep), 3), dtype=np.float32)
    b_in[:, 1] = b1[keep]
    b_in[:, 2] = b2[keep]
    b_in[:, 0] = 1.0 - b1[keep] - b2[keep]
    texel_in = key // k

    n_texels = width * height
    has_sample = np.zeros(n_texels, dtype=bool)
    has_sample[texel_in] = True
    centre_covered = int(has_sample.sum()) if k == 1 else _count_centres(p_all, valid, width, height)

    # Texels overlapped by a triangle but with no sample point inside any.
    touch_texel = np.concatenate([x[0] for x in touch]) if touch else np.zeros(0, np.int64)
    touch_tri = np.concatenate([x[1] for x in touch]) if touch else np.zeros(0, np.int64)
    edge = ~has_sample[touch_texel]
    touch_texel, touch_tri = touch_texel[edge], touch_tri[edge]
    if len(touch_texel):
        centre = np.stack([touch_texel % width + 0.5, touch_texel // width + 0.5], axis=1).astype(np.float64)
        b_edge, dist = _closest_barycentric(p_all[touch_tri], centre)
        order = np.lexsort((touch_tri, dist, touch_texel))
        touch_texel, touch_tri, b_edge = touch_texel[order], touch_tri[order], b_edge[order]
        first = np.r_[True, touch_texel[1:] != touch_texel[:-1]]
        touch_texel, touch_tri, b_edge = touch_texel[first], touch_tri[first], b_edge[first]

    texel = np.concatenate([texel_in, touch_texel])
    sample_id = np.concatenate([key % k, np.full(len(touch_texel), -1)]).astype(np.int16)
    triangle = np.concatenate([t_in, touch_tri]).astype(np.int32)
    bary = np.concatenate([b_in, b_edge.astype(np.float32) if len(touch_texel) else np.zeros((0, 3), np.float32)])
    if border is not None:
        border = np.asarray(border, dtype=bool)
        near = np.flatnonzero(border[triangle].any(axis=1))
        if len(near):
            # Only samples within the inset of a flagged edge move: find them
            # from per-triangle floors before gathering their triangles.
            floor = _inset_floors(p_all, border, BORDER_INSET)
            tri_near = triangle[near]
            close = np.zeros(len(near), dtype=bool)
            for k in range(3):
                close |= bary[near, (k + 2) % 3] < floor[tri_near, k]
            near = near[close]
            bary[near] = _inset_from_border(p_all[triangle[near]], bary[near], border[triangle[near]], BORDER_INSET)
    covered = np.zeros(n_texels, dtype=bool)
    covered[texel] = True
    return Raster(
        width=width,
        height=height,
        texel=texel,
        triangle=triangle,
        bary=bary,
        covered=covered.reshape(height, width),
        centre_covered=centre_covered,
        sample_id=sample_id,
        overlap_texels=overlap_texels,
        overlap_pair=overlap_pair,
    )


def _unique_owner(key, tri, depth, n_keys):
    """Indices keeping one entry per sample key: where several triangles claim
    a sample (a shared edge, overlapping UVs) the one it lies deepest in, then
    the lowest triangle index. Only the rare claimed-twice keys are sorted.
    Returns the kept indices and those of the claimed-twice entries."""
    if n_keys <= 1 << 26:
        counts = np.bincount(key, minlength=n_keys)
        shared = counts[key] > 1
    else:
        order = np.argsort(key, kind="stable")
        sk = key[order]
        dup = np.r_[False, sk[1:] == sk[:-1]] | np.r_[sk[1:] == sk[:-1], False]
        shared = np.zeros(len(key), dtype=bool)
        shared[order[dup]] = True
    involved = np.flatnonzero(shared)
    keep = ~shared
    if len(involved):
        sub = involved[np.lexsort((tri[involved], -depth[involved], key[involved]))]
        first = np.r_[True, key[sub][1:] != key[sub][:-1]]
        keep[sub[first]] = True
    return np.flatnonzero(keep), involved


def _count_centres(p_all, valid, width, height) -> int:
    """Number of texels whose centre is inside some triangle (for reports)."""
    return int(rasterize_centres(p_all[valid], width, height).sum())


def rasterize_centres(p: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) bool: texel centres inside any of the pixel-space triangles ``p``."""
    tri, row, c0, c1 = _row_spans(p, height, width)
    mask = np.zeros(width * height, dtype=bool)
    for s in range(0, len(tri), 1 << 18):
        t, r, c = _expand(tri[s : s + (1 << 18)], row[s : s + (1 << 18)], c0[s : s + (1 << 18)], c1[s : s + (1 << 18)])
        bary = _barycentric(p[t], np.stack([c + 0.5, r + 0.5], axis=1).astype(np.float64))
        inside = bary.min(axis=1) >= -1e-12
        mask[(r * width + c)[inside]] = True
    return mask.reshape(height, width)


def rasterize_seams(
    vertices: np.ndarray,
    faces: np.ndarray,
    uvs: np.ndarray,
    raster: Raster,
    *,
    rings: int,
    samples: int = 1,
    crease_angle: float = 60.0,
    threads: int = 2,
) -> SeamSamples:
    """The seam-aware gutter (../docs/method.md): samples for the gutter
    texels within ``rings`` texels (Chebyshev: the ``2 rings + 1`` window) of
    a chart, on the surface's continuation across the chart's border.

    For each chart-border edge of a face, the face across it on the welded
    surface is unfolded into the chart's UV plane about the shared edge
    (:func:`toonbake.geometry.unfold_across`), then the fan of faces about
    each end of the edge, and rasterised like chart triangles into the ring
    texels that belong to that chart (:func:`toonbake.conventions.ring_owners`:
    a gutter between two charts is split between them), and into the chart's
    own partly covered texels, at their sub-sample points outside it. The
    samples lie on the real neighbour triangles, with barycentrics there, so
    rays are cast from them as from any sample. Ring texels no unfolded
    triangle reaches (open boundaries, triangles smaller than the ring, the
    sliver a fan about a curved vertex leaves open) get no sample and are
    padded as before.
    """
    from scipy import ndimage

    from toonbake import geometry

    height, width = raster.height, raster.width
    empty = SeamSamples.none(height, width)
    if rings < 1 or not raster.covered.any():
        return empty
    faces = np.asarray(faces, dtype=np.int64)
    border = geometry.boundary_edges(faces)
    _, welded = geometry.weld(vertices)
    across = geometry.edge_neighbours(vertices, faces, welded)
    chart = chart_labels(faces)
    face, edge = np.nonzero(border & (across >= 0))
    if not len(face):
        return empty
    # First the faces across the charts' borders; then, around each end of
    # a border edge, the fan of faces about that vertex, unfolded on one by
    # one, which fills the wedge outside a chart's corner (up to the angle
    # the surface's curvature leaves open there). A face is unfolded for a
    # chart once (the first way it is reached).
    wf = welded[faces]
    uv_list, tri_list, corner_list, owner_list, root_list = [], [], [], [], []
    corner_uv = uvs[faces[face]]
    owner_chart = chart[face]
    root = face  # the chart's face each unfolding started from
    pivot = None  # the welded vertex a fan turns about (none for the first step)
    seen = set()
    for _ in range(_FAN_STEPS + 1):
        other = across[face, edge]
        uv, corners, ok = geometry.unfold_across(vertices, faces, corner_uv, face, edge, other, welded)
        ok &= (other >= 0) & (chart[np.maximum(other, 0)] != owner_chart)  # the chart's own faces are there already
        key = owner_chart * len(faces) + other
        # The first *valid* unfolding of each (chart, face) pair.
        valid = np.flatnonzero(ok)
        first = np.zeros(len(key), dtype=bool)
        first[valid[np.unique(key[valid], return_index=True)[1]]] = True
        ok &= first & ~np.isin(key, np.fromiter(seen, np.int64, len(seen)))
        seen.update(key[ok].tolist())
        uv, corners, other, owner_chart, root = uv[ok], corners[ok], other[ok], owner_chart[ok], root[ok]
        if not len(other):
            break
        (
            uv_list.append(uv),
            corner_list.append(corners),
            tri_list.append(other),
            owner_list.append(owner_chart),
            root_list.append(root),
        )
        rows = np.arange(len(other))
        own_uv = np.empty((len(other), 3, 2))
        for j in range(3):
            own_uv[rows, corners[:, j]] = uv[:, j]
        far = corners[:, 2]
        if pivot is None:  # both ends of the border edge start a fan
            pivot_corner = np.concatenate([corners[:, 0], corners[:, 1]])
            other, far, own_uv, owner_chart, root = (
                np.concatenate([a, a]) for a in (other, far, own_uv, owner_chart, root)
            )
        else:
            pivot_corner = np.argmax(wf[other] == pivot[ok][:, None], axis=1)
        pivot = wf[other, pivot_corner]
        # The face's edge joining the pivot and the far corner.
        edge = np.where((pivot_corner + 1) % 3 == far, pivot_corner, far)
        face, corner_uv = other, own_uv
    if not uv_list:  # no border face has an unfoldable neighbour
        return empty
    uv = np.concatenate(uv_list)
    corners = np.concatenate(corner_list)
    other = np.concatenate(tri_list)
    owner_chart = np.concatenate(owner_list)
    fn = geometry.face_normals(vertices, faces)
    fn /= np.maximum(np.linalg.norm(fn, axis=1), 1e-300)[:, None]
    root = np.concatenate(root_list)
    crease = np.einsum("ij,ij->i", fn[root], fn[other]) < np.cos(np.radians(crease_angle))

    covered = raster.covered
    window = 2 * rings + 1
    ring = ndimage.maximum_filter(covered, size=window, mode="constant") & ~covered
    label = np.zeros(covered.size, dtype=np.int64)
    label[raster.texel] = chart[raster.triangle] + 1
    label = label.reshape(height, width)
    # Each ring texel belongs to the chart nearest it (the rule shade's
    # stencil uses too); labels here are chart + 1, 0 for none.
    owner = ring_owners(label, ring) - 1
    # Chart texels the chart only partly covers take the points outside it
    # from the continuation too, so every texel is sampled where the stencil
    # assumes it is (its sub-sample points), not pulled to the chart's side.
    points = np.bincount(raster.texel[raster.sample_id >= 0], minlength=covered.size).reshape(height, width)
    partial = covered & (points < len(sample_offsets(samples)))
    owner = np.where(ring, owner, np.where(partial, label - 1, -1))
    # Edge 0 of an unfolded triangle is the edge it was unfolded across: the
    # chart's border for the first step (its samples move onto the
    # neighbour's side, as border samples do), an edge inside the fan after
    # (a fiftieth of a texel's bias there, harmless).
    rim = np.zeros((len(uv), 3), dtype=bool)
    rim[:, 0] = True
    seams = rasterize(uv, width, height, samples=samples, border=rim, threads=threads, owners=(owner_chart, owner))
    bary = np.empty_like(seams.bary)
    # Barycentrics over the unfolded corners -> over the neighbour's own corners.
    rows = np.arange(len(seams.triangle))
    for j in range(3):
        bary[rows, corners[seams.triangle, j]] = seams.bary[:, j]
    # Where each sample sits in the chart's UV plane, in its root face's frame.
    inst = seams.triangle
    point = np.einsum("nk,nkj->nj", seams.bary.astype(np.float64), uv[inst])
    root_bary = _barycentric(uvs[faces[root[inst]]], point).astype(np.float32)
    return SeamSamples(
        seams.texel,
        other[inst].astype(np.int32),
        bary,
        ring,
        seams.sample_id,
        crease[inst],
        root[inst].astype(np.int32),
        root_bary,
    )
