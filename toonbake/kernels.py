"""Compiled loops of the bake's per-sample and per-texel stages.

Pure functions over flat arrays, called from the bodies of the stage
functions in :mod:`toonbake.bake` and :mod:`toonbake.dilate` (which keep
their names, signatures and documentation). Each one does in one pass what
the numpy form did in several whole-array temporaries, and does the same
arithmetic in the same order and precision (no fastmath, no fused
multiply-adds: LLVM does not contract without fast-math flags), so the
results are the numpy forms' to the last bit; tests/test_kernels.py checks.

Compiled by :mod:`toonbake.jit` (numba, cached on disk). Only the kernels
with the most work per element, and those on the bake's path between ray
blocks, where the second core would otherwise wait (the per-hit choice and
the texel store: 0.40 -> 0.27 s at 2048^2), run on threads
(``parallel=True``): a parallel kernel costs several times a serial one's
compile on first use, and elsewhere the memory-bound gathers gain little
from a second core.
"""

from __future__ import annotations

import numpy as np

from toonbake.jit import kernel, prange


@kernel(parallel=True)
def corner_points_normals(vertices, normals, faces, tri, bary, point, normal, length):
    """Per sample i: ``point[i]`` and ``normal[i]`` the barycentric sums
    ``b0 x[f0] + b1 x[f1] + b2 x[f2]`` of ``vertices`` / ``normals`` (V, 3)
    float32 over face ``faces[tri[i]]``; ``length[i]`` the normal's length."""
    for i in prange(len(tri)):
        f = faces[tri[i]]
        b0, b1, b2 = bary[i, 0], bary[i, 1], bary[i, 2]
        for k in range(3):
            p = b0 * vertices[f[0], k]
            p += b1 * vertices[f[1], k]
            p += b2 * vertices[f[2], k]
            point[i, k] = p
            n = b0 * normals[f[0], k]
            n += b1 * normals[f[1], k]
            n += b2 * normals[f[2], k]
            normal[i, k] = n
        length[i] = np.sqrt(normal[i, 0] * normal[i, 0] + normal[i, 1] * normal[i, 1] + normal[i, 2] * normal[i, 2])


@kernel(parallel=True)
def two_sided_rays(point, normal, length, eps, origins, directions):
    """Normalise ``normal`` (N, 3) in place by ``length`` (at least 1e-30)
    and write the two rays of each sample: ``origins[i] = point - eps n``
    outwards (``directions[i] = n``) and ``origins[N + i] = point + eps n``
    inwards (``-n``)."""
    n_samples = len(point)
    tiny = np.float32(1e-30)
    for i in prange(n_samples):
        scale = max(length[i], tiny)
        for k in range(3):
            d = normal[i, k] / scale
            normal[i, k] = d
            step = eps * d
            origins[i, k] = point[i, k] - step
            origins[n_samples + i, k] = point[i, k] + step
            directions[i, k] = d
            directions[n_samples + i, k] = -d


@kernel
def _unit_lerp(c, ui, vi, tiny, out, i):
    """``out[i]`` the unit vector along ``c0 + u (c1 - c0) + v (c2 - c0)``
    of one triangle's corner values ``c`` (3, 3), its length at least ``tiny``."""
    x = c[0, 0] + ui * (c[1, 0] - c[0, 0]) + vi * (c[2, 0] - c[0, 0])
    y = c[0, 1] + ui * (c[1, 1] - c[0, 1]) + vi * (c[2, 1] - c[0, 1])
    z = c[0, 2] + ui * (c[1, 2] - c[0, 2]) + vi * (c[2, 2] - c[0, 2])
    s = max(np.sqrt(x * x + y * y + z * z), tiny)
    out[i, 0] = x / s
    out[i, 1] = y / s
    out[i, 2] = z / s


@kernel(parallel=True)
def interpolate_unit(corners, prim, u, v, tiny, out):
    """``out[i]`` the unit vector along ``c0 + u (c1 - c0) + v (c2 - c0)``
    of the corner values ``corners[prim[i]]`` (F, 3, 3), its length taken
    as at least ``tiny`` (u, v and tiny of the corners' dtype)."""
    for i in prange(len(prim)):
        _unit_lerp(corners[prim[i]], u[i], v[i], tiny, out, i)


@kernel(parallel=True)
def interpolate_unit_at(corners, prim, u, v, index, tiny, out):
    """:func:`interpolate_unit` of the hits ``index`` (``out[i]`` from
    ``prim[index[i]]``, ``u[index[i]]``, ``v[index[i]]``): the same values
    without gathering the three arrays first."""
    for i in prange(len(index)):
        j = index[i]
        _unit_lerp(corners[prim[j]], u[j], v[j], tiny, out, i)


@kernel(parallel=True)
def side_distances(ray, n, offset, dist):
    """In place, per sample: its hit's distance from the low surface, signed
    (``dist - offset`` for the outward ray ``ray < n``, ``offset - dist``
    for the inward one), in ``dist``'s dtype (``offset`` given in it), as
    numpy's ``np.where`` of the two."""
    for i in prange(len(dist)):
        if ray[i] < n:
            dist[i] = dist[i] - offset
        else:
            dist[i] = offset - dist[i]


@kernel
def interpolate_points(corners, prim, u, v, point, geometric):
    """Hit points ``c0 + u e1 + v e2`` of the triangles ``corners[prim]``
    (F, 3, 3) float32 and their unit geometric normals ``e1 x e2``."""
    tiny = np.float32(1e-30)
    for i in range(len(prim)):
        c = corners[prim[i]]
        ui = np.float32(u[i])
        vi = np.float32(v[i])
        e1x, e1y, e1z = c[1, 0] - c[0, 0], c[1, 1] - c[0, 1], c[1, 2] - c[0, 2]
        e2x, e2y, e2z = c[2, 0] - c[0, 0], c[2, 1] - c[0, 1], c[2, 2] - c[0, 2]
        point[i, 0] = c[0, 0] + ui * e1x + vi * e2x
        point[i, 1] = c[0, 1] + ui * e1y + vi * e2y
        point[i, 2] = c[0, 2] + ui * e1z + vi * e2z
        gx = e1y * e2z - e1z * e2y
        gy = e1z * e2x - e1x * e2z
        gz = e1x * e2y - e1y * e2x
        s = max(np.sqrt(gx * gx + gy * gy + gz * gz), tiny)
        geometric[i, 0] = gx / s
        geometric[i, 1] = gy / s
        geometric[i, 2] = gz / s


@kernel
def interpolate_scalars(corners, prim, u, v, out):
    """``out[i] = c0 + u (c1 - c0) + v (c2 - c0)`` of ``corners[prim[i]]``
    (F, 3) (u, v of the corners' dtype)."""
    for i in range(len(prim)):
        c = corners[prim[i]]
        ui = u[i]
        vi = v[i]
        out[i] = c[0] + ui * (c[1] - c[0]) + vi * (c[2] - c[0])


@kernel
def add_rows(sums, counts, texel, values):
    """``sums[texel[i]] += values[i]`` (texel-major (T, C) float64) and
    ``counts[texel[i]] += 1``, in sample order (one thread: samples of a
    texel may be anywhere in the block)."""
    for i in range(len(texel)):
        t = texel[i]
        for k in range(values.shape[1]):
            sums[t, k] += np.float64(values[i, k])
        counts[t] += 1


@kernel
def add_channels(sums, texel, values):
    """``sums[:, texel[i]] += values[i]`` into channel-major (C, T) sums."""
    for i in range(len(texel)):
        t = texel[i]
        for k in range(values.shape[1]):
            sums[k, t] += values[i, k]


@kernel(parallel=True)
def nearest_of_two(t, prim, u, v, ray, out_prim, out_u, out_v, out_t):
    """Per sample i of N (two rays each: i outwards, N + i inwards, ``t``
    inf where a ray missed): the ray with the nearer hit (ties outwards)
    and that hit's triangle, barycentrics and distance."""
    n = len(ray)
    for i in prange(n):
        r = np.int64(i)
        if t[i + n] < t[i]:
            r += n
        ray[i] = r
        out_prim[i] = prim[r]
        out_u[i] = u[r]
        out_v[i] = v[r]
        out_t[i] = t[r]


@kernel
def facing(normals, side, index, out):
    """``out[j] = normals[j] . side[index[j]] > 0``: whether a hit's normal
    faces the side of its sample's low normal."""
    for j in range(len(index)):
        s = side[index[j]]
        out[j] = normals[j, 0] * s[0] + normals[j, 1] * s[1] + normals[j, 2] * s[2] > 0


# Nearest-texel fill (dilate.py). The rule is the exact Euclidean feature
# transform of Maurer, Qi and Raghavan (PAMI 2003), the algorithm and tie
# order of scipy.ndimage.distance_transform_edt: first along each column the
# nearest known texel (ties: the upper), then along each row the lower
# envelope of those candidates' distance parabolas (ties: the leftmost in
# the envelope). Only rows holding texels to fill are swept, and a column's
# candidate farther than the fill's reach from a row is no candidate there.


@kernel(parallel=True)
def column_nearest(known, reach, feat):
    """``feat[r, c]``: the known row of column c nearest row r within
    ``reach`` rows (ties: the upper), -1 where there is none. Swept row by
    row over blocks of columns, so every pass reads memory in order."""
    height, width = known.shape
    block = 256
    for k in prange((width + block - 1) // block):
        c0 = k * block
        c1 = min(c0 + block, width)
        last = np.full(c1 - c0, -1, np.int64)
        for r in range(height):
            for c in range(c0, c1):
                if known[r, c]:
                    last[c - c0] = r
                a = last[c - c0]
                feat[r, c] = a if a >= 0 and r - a <= reach else -1
        last[:] = -1
        for r in range(height - 1, -1, -1):
            for c in range(c0, c1):
                if known[r, c]:
                    last[c - c0] = r
                b = last[c - c0]
                if b >= 0 and b - r <= reach:
                    a = feat[r, c]
                    if a < 0 or b - r < r - a:
                        feat[r, c] = b


@kernel(parallel=True)
def row_nearest(column, target, rows, max_distance, nearest):
    """For the rows ``rows`` holding targets: ``nearest[r * W + c]`` the flat
    index of each ``target`` texel's nearest known texel, from the column
    candidates (:func:`column_nearest`); left alone where there is none
    within ``max_distance`` texels (any distance when it is negative)."""
    height, width = target.shape
    for j in prange(len(rows)):
        r = rows[j]
        feat = column[r].astype(np.int64)
        g = np.empty(width, np.int64)
        # Lower envelope of the parabolas (c - x)^2 + (feat - r)^2.
        top = -1
        for c in range(width):
            if feat[c] < 0:
                continue
            w2 = (feat[c] - r) * (feat[c] - r)
            while top >= 1:
                i1 = g[top]
                i0 = g[top - 1]
                a = i1 - i0
                b = c - i1
                cc = a + b
                u2 = (feat[i0] - r) * (feat[i0] - r)
                v2 = (feat[i1] - r) * (feat[i1] - r)
                if cc * v2 - b * u2 - a * w2 - a * b * cc <= 0:
                    break
                top -= 1
            top += 1
            g[top] = c
        if top < 0:
            continue
        l = 0
        for c in range(width):
            d1 = (feat[g[l]] - r) * (feat[g[l]] - r) + (g[l] - c) * (g[l] - c)
            while l < top:
                d2 = (feat[g[l + 1]] - r) * (feat[g[l + 1]] - r) + (g[l + 1] - c) * (g[l + 1] - c)
                if d1 <= d2:
                    break
                d1 = d2
                l += 1
            if target[r, c] and (max_distance < 0 or np.sqrt(np.float64(d1)) <= max_distance):
                nearest[r * width + c] = feat[g[l]] * width + g[l]


# UV rasterisation (raster.py). The numpy form expanded every (triangle,
# row) span into per-candidate arrays, per sample point, and sorted the
# claimed-twice keys; these walk the spans in place. The arithmetic is the
# numpy form's, term by term, so samples, barycentrics and the owner of a
# shared sample are the same to the last bit.


@kernel
def row_spans(p, height, width, tri, row, c0, c1, ok):
    """For pixel-space triangles ``p`` (T, 3, 2) float64: each of their
    (triangle, row) pairs in order (``tri``, ``row`` preallocated to the sum
    of the row counts) and the first/last column the triangle touches in
    that row; ``ok[j]`` False where it touches none inside the map."""
    j = 0
    for t in range(len(p)):
        ymin = min(p[t, 0, 1], min(p[t, 1, 1], p[t, 2, 1]))
        ymax = max(p[t, 0, 1], max(p[t, 1, 1], p[t, 2, 1]))
        r0 = np.int64(min(max(np.floor(ymin), 0.0), height - 1.0))
        r1 = max(np.int64(min(max(np.ceil(ymax) - 1.0, 0.0), height - 1.0)), r0)
        for r in range(r0, r1 + 1):
            lo = np.float64(r)
            hi = r + 1.0
            xmin = np.inf
            xmax = -np.inf
            for k in range(3):
                y = p[t, k, 1]
                if y >= lo and y <= hi:
                    xmin = min(xmin, p[t, k, 0])
                    xmax = max(xmax, p[t, k, 0])
            for k in range(3):
                ax, ay = p[t, k, 0], p[t, k, 1]
                bx, by = p[t, (k + 1) % 3, 0], p[t, (k + 1) % 3, 1]
                dy = by - ay
                if dy == 0:
                    continue
                for c in (lo, hi):
                    s = (c - ay) / dy
                    if s >= 0 and s <= 1:
                        x = ax + s * (bx - ax)
                        xmin = min(xmin, x)
                        xmax = max(xmax, x)
            tri[j] = t
            row[j] = r
            good = np.isfinite(xmin)
            if good:
                f0 = np.floor(xmin)
                f1 = max(np.ceil(xmax) - 1.0, f0)
                good = f1 >= 0 and f0 <= width - 1
                c0[j] = np.int64(min(max(f0, 0.0), width - 1.0))
                c1[j] = np.int64(min(max(f1, 0.0), width - 1.0))
            ok[j] = good
            j += 1


@kernel
def _plane_b(coef, t, x, y):
    b1 = coef[t, 0, 0] * x + coef[t, 0, 1] * y + coef[t, 0, 2]
    b2 = coef[t, 1, 0] * x + coef[t, 1, 1] * y + coef[t, 1, 2]
    return b1, b2


@kernel
def _rank(b1, b2, first_wins, overlap_depth):
    depth = min(min(1.0 - b1 - b2, b1), b2)
    if first_wins and depth > overlap_depth:
        return np.inf
    return depth


@kernel
def claim_samples(
    tri, row, c0, c1, coef, offsets, width, own_label, texel_label, first_wins, overlap_depth, winner, shared
):
    """First pass of :func:`toonbake.raster.rasterize`: ``winner[key]`` (-1
    before) the triangle owning each claimed sample key ``texel * k + sid``
    (the deepest, by ``_rank``; ties: the lower triangle), ``shared[key]``
    whether two or more claimed it. Returns (claimed keys, claims on shared
    keys, candidates with no point inside: an upper bound of edge texels)."""
    k = len(offsets)
    owned = len(own_label) > 0
    keys = 0
    involved = 0
    unclaimed = 0
    for j in range(len(tri)):
        t = tri[j]
        r = row[j]
        base = r * width
        for c in range(c0[j], c1[j] + 1):
            texel = base + c
            if owned and texel_label[texel] != own_label[t]:
                continue
            claimed = False
            for sid in range(k):
                b1, b2 = _plane_b(coef, t, c + offsets[sid, 0], r + offsets[sid, 1])
                if not (b1 >= -1e-12 and b2 >= -1e-12 and b1 + b2 <= 1.0 + 1e-12):
                    continue
                claimed = True
                key = texel * k + sid
                w = winner[key]
                if w < 0:
                    winner[key] = t
                    keys += 1
                    continue
                if not shared[key]:
                    shared[key] = True
                    involved += 1
                involved += 1
                o1, o2 = _plane_b(coef, w, c + offsets[sid, 0], r + offsets[sid, 1])
                mine = _rank(b1, b2, first_wins, overlap_depth)
                theirs = _rank(o1, o2, first_wins, overlap_depth)
                if mine > theirs or (mine == theirs and t < w):
                    winner[key] = t
            if not claimed:
                unclaimed += 1
    return keys, involved, unclaimed


@kernel
def emit_samples(
    tri,
    row,
    c0,
    c1,
    cuts,
    coef,
    offsets,
    width,
    own_label,
    texel_label,
    winner,
    shared,
    texel_out,
    sid_out,
    tri_out,
    bary_out,
    inv_key,
    inv_tri,
    inv_depth,
    touch_texel,
    touch_tri,
):
    """Second pass: the owned samples in the numpy form's order (chunks of
    spans ``cuts``, in each the sample points one after another, spans in
    order): texel, sub-sample point, triangle, barycentrics (float32 of the
    float64 plane values, b0 = 1 - b1 - b2 before rounding); the claims on
    shared keys (key, triangle, depth), and the candidates none of whose
    points is inside whose texel has no sample at all. Returns how many of
    those last, of samples and of shared claims it wrote (a range of chunks
    at a time: :func:`toonbake.raster.rasterize` runs two on two threads)."""
    k = len(offsets)
    owned = len(own_label) > 0
    n = 0
    m = 0
    e = 0
    for q in range(len(cuts) - 1):
        for sid in range(k):
            for j in range(cuts[q], cuts[q + 1]):
                t = tri[j]
                r = row[j]
                base = r * width
                for c in range(c0[j], c1[j] + 1):
                    texel = base + c
                    if owned and texel_label[texel] != own_label[t]:
                        continue
                    if sid == 0:  # (edge candidates in any order: they are sorted later)
                        empty = True
                        for s in range(k):
                            if winner[texel * k + s] >= 0:
                                empty = False
                                break
                        if empty:
                            touch_texel[e] = texel
                            touch_tri[e] = t
                            e += 1
                            continue
                    key = texel * k + sid
                    w = winner[key]
                    if w < 0:
                        continue
                    if w != t and not shared[key]:
                        continue
                    b1, b2 = _plane_b(coef, t, c + offsets[sid, 0], r + offsets[sid, 1])
                    if not (b1 >= -1e-12 and b2 >= -1e-12 and b1 + b2 <= 1.0 + 1e-12):
                        continue
                    if shared[key]:
                        inv_key[m] = key
                        inv_tri[m] = t
                        inv_depth[m] = min(min(1.0 - b1 - b2, b1), b2)
                        m += 1
                    if w == t:
                        texel_out[n] = texel
                        sid_out[n] = sid
                        tri_out[n] = t
                        bary_out[n, 0] = np.float32(1.0 - b1 - b2)
                        bary_out[n, 1] = np.float32(b1)
                        bary_out[n, 2] = np.float32(b2)
                        n += 1
    return e, n, m


@kernel
def centres_inside(p, tri, row, c0, c1, width, mask):
    """``mask[texel]`` True where the texel's centre is inside triangle
    ``p[tri[j]]`` of a span (the barycentric test of raster._barycentric)."""
    for j in range(len(tri)):
        t = tri[j]
        r = row[j]
        x0, y0 = p[t, 0, 0], p[t, 0, 1]
        e0x, e0y = p[t, 1, 0] - x0, p[t, 1, 1] - y0
        e1x, e1y = p[t, 2, 0] - x0, p[t, 2, 1] - y0
        det = e0x * e1y - e0y * e1x
        for c in range(c0[j], c1[j] + 1):
            dx = (c + 0.5) - x0
            dy = (r + 0.5) - y0
            b1 = (dx * e1y - dy * e1x) / det
            b2 = (e0x * dy - e0y * dx) / det
            if min(min(1.0 - b1 - b2, b1), b2) >= -1e-12:
                mask[r * width + c] = True


@kernel
def near_border(triangle, bary, border, floor, out):
    """``out[i]``: sample i lies closer to a flagged ``border`` edge of its
    triangle than that edge's ``floor`` (edge k, opposite corner k+2)."""
    for i in range(len(triangle)):
        t = triangle[i]
        close = False
        for k in range(3):
            if border[t, k] and bary[i, (k + 2) % 3] < floor[t, k]:
                close = True
        out[i] = close


@kernel
def square_dilate(mask, radius, out):
    """``out`` (H, W) bool: some ``mask`` texel within ``radius`` rows and
    columns (scipy's maximum_filter of size 2 radius + 1, constant 0
    outside). Rows first by a running count, then columns. One thread: it
    runs in the bake's forked low-mesh process, where numba's thread pool,
    started in the parent, must not be used."""
    height, width = mask.shape
    rows = np.zeros((height, width), np.bool_)
    for r in range(height):
        count = 0
        for c in range(min(radius, width)):
            count += mask[r, c]
        for c in range(width):
            if c + radius < width:
                count += mask[r, c + radius]
            if c - radius - 1 >= 0:
                count -= mask[r, c - radius - 1]
            rows[r, c] = count > 0
    block = 256
    for b in range((width + block - 1) // block):
        c0 = b * block
        c1 = min(c0 + block, width)
        count = np.zeros(c1 - c0, np.int64)
        for r in range(min(radius, height)):
            for c in range(c0, c1):
                count[c - c0] += rows[r, c]
        for r in range(height):
            for c in range(c0, c1):
                if r + radius < height:
                    count[c - c0] += rows[r + radius, c]
                if r - radius - 1 >= 0:
                    count[c - c0] -= rows[r - radius - 1, c]
                out[r, c] = count[c - c0] > 0


@kernel
def sample_labels(texel, triangle, sample_id, chart, label, points):
    """``label[texel[i]] = chart[triangle[i]] + 1`` (the last sample's, as a
    numpy assignment leaves it) and ``points[texel[i]]`` the count of true
    sub-sample points (``sample_id >= 0``)."""
    for i in range(len(texel)):
        t = texel[i]
        label[t] = chart[triangle[i]] + 1
        if sample_id[i] >= 0:
            points[t] += 1


@kernel
def seam_owners(ring, ring_label, covered, points, n_points, label, out):
    """The texel owners of the seam rasterisation (flat): a ring texel its
    ring owner's chart (``ring_label - 1``), a chart texel with fewer than
    ``n_points`` own points its chart (``label - 1``), others -1."""
    for t in range(len(out)):
        if ring[t]:
            out[t] = ring_label[t] - 1
        elif covered[t] and points[t] < n_points:
            out[t] = label[t] - 1
        else:
            out[t] = -1


# The normal map from the per-texel sums (bake._pad): the numpy form made
# the unit normals, gathered them by the fill index and encoded them, three
# whole-map float64 (T, 3) arrays and their temporaries; this writes the
# float32 RGBA in one pass, the same arithmetic (|s| as ((x x + y y) + z z),
# as numpy's norm sums, s / max(|s|, 1e-300), then (n + 1) / 2 rounded once).


@kernel
def _unit(sums, hit, s, k):
    if not hit[s]:
        return 0.0
    x, y, z = sums[s, 0], sums[s, 1], sums[s, 2]
    length = np.sqrt(x * x + y * y + z * z)
    return sums[s, k] / max(length, 1e-300)


@kernel
def encode_filled_normals(sums, hit, source, covered, rgba):
    """``rgba`` (T, 4) float32: RGB the encoded unit normal of texel
    ``source[t]``'s sums (T, 3) float64 (0 where it has no hit: grey), A
    ``covered[t]``."""
    for t in range(len(source)):
        s = source[t]
        for k in range(3):
            rgba[t, k] = np.float32((_unit(sums, hit, s, k) + 1.0) * 0.5)
        rgba[t, 3] = np.float32(covered[t])


@kernel
def unit_rows(sums, hit, source, out):
    """``out[i]`` (n, 3) float64 the unit normal of texel ``source[i]``."""
    for i in range(len(source)):
        for k in range(3):
            out[i, k] = _unit(sums, hit, source[i], k)


@kernel
def miss_fractions(texel, counts, out):
    """``out[t]`` float32 ``1 - counts[t] / n`` for the n samples
    ``texel[i] == t`` (0 where a texel has none): counted in ``out`` (zeros;
    exact in float32 far beyond any sample count), then turned in place."""
    for i in range(len(texel)):
        out[texel[i]] += 1
    for t in range(len(out)):
        n = out[t]
        out[t] = np.float32(1.0 - counts[t] / max(n, np.float32(1.0))) if n > 0 else np.float32(0.0)


@kernel
def store_hits(prim, u, v, tfar, out_prim, out_u, out_v, out_t):
    """One chunk of Embree's hits (``prim`` int32 -1 on a miss, ``u``,
    ``v``, ``tfar`` float32) into a batch's arrays: ``out_prim`` int64,
    ``out_u``/``out_v`` 0 and ``out_t`` (float64) inf on a miss."""
    for i in range(len(prim)):
        p = prim[i]
        out_prim[i] = p
        if p >= 0:
            out_u[i] = u[i]
            out_v[i] = v[i]
            out_t[i] = tfar[i]
        else:
            out_u[i] = 0
            out_v[i] = 0
            out_t[i] = np.inf


@kernel
def _unit3(x, y, z):
    """A row over its length (0 where the length is 0), as
    :func:`toonbake.geometry._unit` computes it: numpy's einsum sums a row
    of three in two SIMD lanes, (x x + z z) + y y."""
    length = np.sqrt((x * x + z * z) + y * y)
    if length > 0:
        return x / length, y / length, z / length
    return 0.0, 0.0, 0.0


@kernel
def smooth_corner_normals(vertices, faces, cos_half, fn, result, off):
    """The smooth part of :func:`toonbake.geometry.corner_normals` on the
    welded mesh (``vertices`` (U, 3) float64, ``faces`` (F, 3)) in one pass
    per step, without its whole-array temporaries: ``fn`` (F, 3) the face
    normals (twice the area long), ``result`` (F, 3, 3) each corner's unit
    area-weighted vertex normal, ``off`` (F, 3) the corners whose face
    normal is ``cos_half`` or further from it. Returns whether any is.

    The vertex sums add the faces corner by corner (all first corners, then
    all second ones, then all third ones, in face order), as numpy's three
    ``bincount`` sums and their total do, so the results are its bits."""
    n_faces, n_vertices = len(faces), len(vertices)
    for f in range(n_faces):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ax, ay, az = vertices[a, 0], vertices[a, 1], vertices[a, 2]
        e1x, e1y, e1z = vertices[b, 0] - ax, vertices[b, 1] - ay, vertices[b, 2] - az
        e2x, e2y, e2z = vertices[c, 0] - ax, vertices[c, 1] - ay, vertices[c, 2] - az
        fn[f, 0] = e1y * e2z - e1z * e2y
        fn[f, 1] = e1z * e2x - e1x * e2z
        fn[f, 2] = e1x * e2y - e1y * e2x
    sums = np.zeros((3, n_vertices, 3))
    for k in range(3):
        for f in range(n_faces):
            w = faces[f, k]
            for j in range(3):
                sums[k, w, j] += fn[f, j]
    unit = np.empty((n_vertices, 3))
    for w in range(n_vertices):
        x = (sums[0, w, 0] + sums[1, w, 0]) + sums[2, w, 0]
        y = (sums[0, w, 1] + sums[1, w, 1]) + sums[2, w, 1]
        z = (sums[0, w, 2] + sums[1, w, 2]) + sums[2, w, 2]
        unit[w, 0], unit[w, 1], unit[w, 2] = _unit3(x, y, z)
    anyoff = False
    for f in range(n_faces):
        ux, uy, uz = _unit3(fn[f, 0], fn[f, 1], fn[f, 2])
        for k in range(3):
            w = faces[f, k]
            rx, ry, rz = unit[w, 0], unit[w, 1], unit[w, 2]
            result[f, k, 0], result[f, k, 1], result[f, k, 2] = rx, ry, rz
            o = ux * rx + uy * ry + uz * rz < cos_half
            off[f, k] = o
            anyoff |= o
    return anyoff


@kernel
def copy_kept(keep, row_words, src, out):
    """``out`` = the rows of ``src`` where ``keep``, word for word: ``src``
    and ``out`` are flat unsigned views of C-contiguous arrays whose rows are
    ``row_words`` words. numpy's ``compress(keep, a, axis=0)`` in one pass,
    one compiled signature per word size (the bake's join keeps all but
    ~0.3% of its chart samples: 10M rows of 12 bytes 0.12 s -> 0.05 s). A
    plain loop: a slice assignment per run was faster still but took 5 s
    to compile."""
    j = 0
    for i in range(len(keep)):
        if keep[i]:
            at = i * row_words
            for w in range(row_words):
                out[j + w] = src[at + w]
            j += row_words


@kernel
def _unit_level(x, maxval):
    """rint(clip(x, 0, 1) * maxval) of one float32 (NaN as 0), in float32."""
    if x != x or x < 0:
        x = np.float32(0.0)
    elif x > 1:
        x = np.float32(1.0)
    return np.rint(x * maxval)


@kernel
def quantize_unit(pixels, maxval, out):
    """``out[i] = rint(clip(pixels[i], 0, 1) * maxval)`` over flat float32
    ``pixels`` (NaN as 0) into an unsigned integer ``out``: numpy's
    ``nan_to_num``, ``clip``, multiply (in float32), ``rint`` and cast, in
    one pass instead of four whole-image temporaries. Serial: it runs on a
    writer thread beside the other image's compression, and a parallel
    kernel's first compile costs several times a serial one's."""
    for i in range(len(pixels)):
        out[i] = _unit_level(pixels[i], maxval)


@kernel
def png_up_rows(pixels, first, maxval, wide, out):
    """PNG scanlines with the "up" filter (type 2) for rows ``first ..
    first + len(out)`` of ``pixels`` ((H, W*C) float32): each out row is
    the byte 2, then the row's samples quantised as :func:`quantize_unit`
    does, big-endian (two bytes each where ``wide``), each byte minus the
    byte above it modulo 256 (the row above ``first`` re-quantised; zeros
    above row 0). Quantising, byte order and filter in one pass over the
    float map, with no integer copy of it. Serial: it runs on a writer
    thread beside the EXR's compression (0.03 s a 2048^2 map), and a
    parallel kernel took 1.9 s to compile against 0.3 s."""
    n = pixels.shape[1]
    for r in range(out.shape[0]):
        y = first + r
        out[r, 0] = 2
        for i in range(n):
            q = np.int64(_unit_level(pixels[y, i], maxval))
            p = np.int64(_unit_level(pixels[y - 1, i], maxval)) if y > 0 else np.int64(0)
            if wide:
                out[r, 1 + 2 * i] = ((q >> 8) - (p >> 8)) & 255
                out[r, 2 + 2 * i] = ((q & 255) - (p & 255)) & 255
            else:
                out[r, 1 + i] = (q - p) & 255


@kernel
def exr_zip_chunk(src, order, out):
    """One OpenEXR ZIP chunk's bytes as the codec deflates them
    (:mod:`toonbake.exrfile`), from ``src`` ((lines, W, C, B) uint16: the
    lines' pixels, each sample's bytes little-endian, B pairs of them). The raw
    chunk is the lines one after another, each channel by channel
    (channels ``order[0]``, ``order[1]``, ...); ``out`` gets its even
    bytes, then its odd ones, each minus the one before plus 128, modulo
    256 (the first as it is). One pass over the pixels, then one over
    ``out``. Serial: chunks run on the writer's threads."""
    lines, w, c, b = src.shape
    half = len(out) // 2
    q = 0
    for r in range(lines):
        for k in range(c):
            ch = order[k]
            for x in range(w):
                for j in range(b):  # each pair of bytes: the first to the even half, the second to the odd
                    v = src[r, x, ch, j]
                    out[q] = v & 255
                    out[half + q] = v >> 8
                    q += 1
    previous = np.int64(out[0])
    for i in range(1, len(out)):
        current = np.int64(out[i])
        out[i] = (current - previous + 128) & 255
        previous = current


@kernel
def _root(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]  # path halving
        x = parent[x]
    return x


@kernel
def _union(parent, x, y):
    """Join the sets of x and y under the lower root (so that labels come
    out numbered as the callers document)."""
    x = _root(parent, x)
    y = _root(parent, y)
    if x != y:
        if y < x:
            x, y = y, x
        parent[y] = x


@kernel
def face_components(faces, n_vertices, out):
    """``out[f]`` the connected component of face ``f`` (faces sharing a
    vertex index are connected), numbered by each component's first face,
    as scipy's ``connected_components`` of the face-vertex graph numbers
    them (faces are its first nodes): a union-find over the vertices."""
    parent = np.arange(n_vertices)
    for f in range(len(faces)):
        for k in range(1, faces.shape[1]):
            _union(parent, faces[f, 0], faces[f, k])
    _number_components(parent, faces[:, 0], out)


@kernel
def node_components(a, b, out):
    """``out[i]`` the connected component of node ``i`` of ``len(out)``
    nodes joined by the edges ``(a[e], b[e])``, numbered in order of each
    component's lowest node: a union-find (toonbake.unwrap's charts, a few
    hundred small graphs per merge, where scipy's setup is the cost)."""
    parent = np.arange(len(out))
    for e in range(len(a)):
        _union(parent, a[e], b[e])
    _number_components(parent, np.arange(len(out)), out)


@kernel
def _number_components(parent, nodes, out):
    """``out[k]`` the component of ``nodes[k]`` in the union-find
    ``parent``, components numbered in the order they are first met."""
    label = np.full(len(parent), -1, np.int64)
    count = 0
    for k in range(len(nodes)):
        r = _root(parent, nodes[k])
        if label[r] < 0:
            label[r] = count
            count += 1
        out[k] = label[r]


@kernel
def ring_texels(ring, i, j):
    """``i``, ``j``: the rows and columns of ``ring``'s set texels, plus one
    (coordinates in the labels padded by one texel), in row-major order
    (``np.nonzero``'s, without its two index passes over the map)."""
    n = 0
    for r in range(ring.shape[0]):
        for c in range(ring.shape[1]):
            if ring[r, c]:
                i[n] = r + 1
                j[n] = c + 1
                n += 1


@kernel
def ring_owners(padded, i, j):
    """:func:`toonbake.conventions.ring_owners` on ``padded`` (the labels
    with a border of one 0 texel), in place: ``i``, ``j`` (n,) int64 the
    ring texels (padded coordinates; overwritten). Each pass reads every
    remaining texel's 3x3 neighbourhood before it writes any (the numpy
    form's whole-array pass), gives the texels one chart reaches that
    chart's label, drops those two or more reach (they keep 0), and goes on
    with the rest until a pass reaches none."""
    n = len(i)
    owner = np.empty(n, padded.dtype)
    while n:
        reached = False
        for k in range(n):
            highest = padded[i[k] - 1, j[k] - 1]
            lowest = highest
            for dy in range(-1, 2):
                for dx in range(-1, 2):
                    near = padded[i[k] + dy, j[k] + dx]
                    if near > highest:
                        highest = near
                    if near > 0 and (lowest <= 0 or near < lowest):
                        lowest = near
            if highest > 0:
                reached = True
                owner[k] = highest if lowest == highest else 0
            else:
                owner[k] = -1
        if not reached:
            break
        m = 0
        for k in range(n):
            if owner[k] < 0:
                i[m], j[m] = i[k], j[k]
                m += 1
            elif owner[k] > 0:
                padded[i[k], j[k]] = owner[k]
        n = m


# Compact per-texel accumulation (bake._trace, bake._pad). With one sample
# in a texel (nearly every texel with --samples 1) the float64 sum of its
# one float32 normal is that normal, exactly: it is kept as float32 in the
# normal map's own RGB until the map is encoded there, in place. Only the
# texels with several samples (``multi``, sorted) keep float64 sums, in a
# table of their own. ``samples`` (T,) float32 counts each texel's samples
# (exact far beyond any count); ``counts`` its hits.


@kernel
def _slot(multi, t):
    return np.searchsorted(multi, t)


@kernel
def _raw_unit(rgba, samples, multi, multi_sums, t):
    """The unit mean normal of hit texel t (``_unit``'s arithmetic), as a tuple."""
    if samples[t] == 1:
        x, y, z = np.float64(rgba[t, 0]), np.float64(rgba[t, 1]), np.float64(rgba[t, 2])
    else:
        s = _slot(multi, t)
        x, y, z = multi_sums[s, 0], multi_sums[s, 1], multi_sums[s, 2]
    length = max(np.sqrt(x * x + y * y + z * z), 1e-300)
    return x / length, y / length, z / length


@kernel
def count_samples(texel, samples):
    """``samples[texel[i]] += 1`` (float32 (T,) zeros)."""
    for i in range(len(texel)):
        samples[texel[i]] += 1


def accumulate_texels(texel, hit, normals, low, samples, covered, multi, rgba, counts, multi_sums, multi_low):
    """One block of samples into the compact texel store: sample i (texel
    ``texel[i]``, low normal ``low[i]``, a hit where ``hit[i]``, whose
    normal is the next row of ``normals`` (N_hit, 3) float32). A texel of
    one sample keeps that hit normal in ``rgba[t, :3]`` (or, when it missed,
    its low normal); a texel of several adds the hit normal to its float64
    ``multi_sums`` row and its low normal to ``multi_low`` (float32, as the
    dense sums added them). Returns how many covered one-sample texels hit
    a normal facing into the low surface (their final normal is their own).

    The one-sample texels (nearly all at one sample a texel) on threads:
    each is written by its one sample, so no two threads share a texel;
    then the samples of texels of several, in sample order on one thread,
    so their float64 sums add up as the serial loop added them."""
    row = np.cumsum(hit, dtype=np.int64)
    row -= 1  # each hit's row of normals
    several = np.empty(len(texel), np.bool_)
    back = _accumulate_single(texel, hit, row, normals, low, samples, covered, rgba, counts, several)
    _accumulate_several(texel, hit, row, normals, low, several, multi, counts, multi_sums, multi_low)
    return back


@kernel(parallel=True)
def _accumulate_single(texel, hit, row, normals, low, samples, covered, rgba, counts, several):
    """:func:`accumulate_texels`'s one-sample texels; ``several[i]``: sample
    i's texel has several samples (left for :func:`_accumulate_several`)."""
    back = 0
    for i in prange(len(texel)):
        t = texel[i]
        if samples[t] != 1:
            several[i] = True
            continue
        several[i] = False
        if hit[i]:
            j = row[i]
            for k in range(3):
                rgba[t, k] = normals[j, k]
            counts[t] += 1
            if covered[t]:
                # _raw_unit's one-sample arithmetic, from the float32 just stored.
                x, y, z = np.float64(rgba[t, 0]), np.float64(rgba[t, 1]), np.float64(rgba[t, 2])
                length = max(np.sqrt(x * x + y * y + z * z), 1e-300)
                if x / length * low[i, 0] + y / length * low[i, 1] + z / length * low[i, 2] < 0:
                    back += 1
        else:
            for k in range(3):
                rgba[t, k] = low[i, k]
    return back


@kernel
def _accumulate_several(texel, hit, row, normals, low, several, multi, counts, multi_sums, multi_low):
    """:func:`accumulate_texels`'s texels of several samples, in sample order."""
    for i in range(len(texel)):
        if not several[i]:
            continue
        t = texel[i]
        s = _slot(multi, t)
        if hit[i]:
            j = row[i]
            for k in range(3):
                multi_sums[s, k] += np.float64(normals[j, k])
            counts[t] += 1
        for k in range(3):
            multi_low[s, k] += low[i, k]


@kernel
def multi_backfacing(multi, multi_sums, multi_low, counts, covered, rgba, samples):
    """How many covered texels of several samples that hit have a mean
    normal facing into the low surface (against their low normals' sum)."""
    back = 0
    for s in range(len(multi)):
        t = multi[s]
        if counts[t] > 0 and covered[t]:
            x, y, z = _raw_unit(rgba, samples, multi, multi_sums, t)
            if x * multi_low[s, 0] + y * multi_low[s, 1] + z * multi_low[s, 2] < 0:
                back += 1
    return back


@kernel
def filled_backfacing(targets, sources, rgba, samples, multi, multi_sums, multi_low):
    """How many missed chart texels ``targets`` whose normal comes from
    ``sources`` (hit texels) face into the low surface; read before the
    map is encoded (a missed one-sample texel holds its low normal)."""
    back = 0
    for i in range(len(targets)):
        t = targets[i]
        x, y, z = _raw_unit(rgba, samples, multi, multi_sums, sources[i])
        if samples[t] == 1:
            d = x * rgba[t, 0] + y * rgba[t, 1] + z * rgba[t, 2]
        else:
            s = _slot(multi, t)
            d = x * multi_low[s, 0] + y * multi_low[s, 1] + z * multi_low[s, 2]
        if d < 0:
            back += 1
    return back


@kernel(parallel=True)
def encode_texels(rgba, counts, samples, multi, multi_sums, covered):
    """The normal map in place: RGB of each texel that hit its encoded unit
    mean normal, (n + 1) / 2 rounded once (``encode_filled_normals``'s
    arithmetic), grey where none did; A ``covered``."""
    for t in prange(len(counts)):
        if counts[t] > 0:
            x, y, z = _raw_unit(rgba, samples, multi, multi_sums, t)
            rgba[t, 0] = np.float32((x + 1.0) * 0.5)
            rgba[t, 1] = np.float32((y + 1.0) * 0.5)
            rgba[t, 2] = np.float32((z + 1.0) * 0.5)
        else:
            for k in range(3):
                rgba[t, k] = np.float32(0.5)
        rgba[t, 3] = np.float32(covered[t])


@kernel
def copy_rgb(rgba, targets, sources):
    """``rgba[targets[i], :3] = rgba[sources[i], :3]`` (the fills, after encoding)."""
    for i in range(len(targets)):
        for k in range(3):
            rgba[targets[i], k] = rgba[sources[i], k]


@kernel
def to_miss_fractions(counts, samples):
    """``samples`` (T,) float32 counts -> in place ``1 - counts / samples``
    (0 without samples), in float64 as ``miss_fractions``."""
    for t in range(len(samples)):
        n = samples[t]
        samples[t] = np.float32(1.0 - np.float64(counts[t]) / np.float64(max(n, np.float32(1.0)))) if n > 0 else 0.0


@kernel
def own_chart_sources(targets, owner, label, ring, reached, width, offsets, sources):
    """For each seam-ring texel ``targets[k]`` (flat) that no seam sample
    reached: the nearest texel of its own chart (``owner[t]`` the chart's
    index), a chart texel (``label`` = chart + 1) or a reached ring texel of
    that chart, searched in ``offsets`` (m, 2) (dy, dx) order (nearest
    first); ``sources[k]`` is it, or stays -1. One thread (the forked
    low-mesh process)."""
    height = len(owner) // width
    for k in range(len(targets)):
        t = targets[k]
        o = owner[t]
        r, c = t // width, t % width
        for m in range(offsets.shape[0]):
            rr, cc = r + offsets[m, 0], c + offsets[m, 1]
            if rr < 0 or rr >= height or cc < 0 or cc >= width:
                continue
            n = rr * width + cc
            if label[n] == o + 1 or (ring[n] and reached[n] and owner[n] == o):
                sources[k] = n
                break


# The weld of geometry.weld_groups, and high-mesh corner normals in one call
# that holds no GIL (bake._prepare runs it on a thread while Embree builds
# the scene): that weld and
# the smooth part of geometry.corner_normals. Any exact grouping of
# coincident positions gives the same sums (each welded vertex adds its
# faces corner by corner in face order, whatever its number), so the result
# is corner_normals' to the bit.


@kernel
def weld_groups_of(vertices, v, index):
    """:func:`toonbake.geometry.weld_groups`' grouping: ``v`` (V, 3) float64
    gets ``vertices + 0.0`` (-0.0 as 0.0), ``index`` (V,) each vertex's
    group of exactly equal positions, numbered in the order of their
    hashes. Returns the group count, or -1 when two unequal positions share
    a hash (the caller falls back to geometry.weld's row sort). The hash
    mixes each coordinate in after the last, so mirror pairs (x, y, z),
    (-x, y, -z) do not collide as they do in weld's."""
    n = len(vertices)
    h = np.empty(n, np.uint64)
    for i in range(n):
        for k in range(3):
            v[i, k] = vertices[i, k] + 0.0
        bits = v[i].view(np.uint64)
        x = bits[0] * np.uint64(0x9E3779B97F4A7C15)
        x ^= x >> np.uint64(31)
        x *= np.uint64(0xBF58476D1CE4E5B9)
        x ^= bits[1] * np.uint64(0xC2B2AE3D27D4EB4F)
        x ^= x >> np.uint64(31)
        x *= np.uint64(0xBF58476D1CE4E5B9)
        x ^= bits[2] * np.uint64(0x165667B19E3779F9)
        x ^= x >> np.uint64(29)
        h[i] = x
    order = np.argsort(h)
    groups = 0
    for r in range(n):
        i = order[r]
        if r > 0 and h[i] == h[order[r - 1]]:
            j = order[r - 1]
            if v[i, 0] != v[j, 0] or v[i, 1] != v[j, 1] or v[i, 2] != v[j, 2]:
                return -1
            index[i] = index[j]
        else:
            index[i] = groups
            groups += 1
    return groups


@kernel
def welded_smooth_normals(vertices, faces, cos_half, out):
    """``out`` (F, 3, 3) float32 the corner normals of
    :func:`toonbake.geometry.corner_normals` where no corner is a crease
    corner, on the vertices welded by :func:`weld_groups_of`. Returns 0
    when ``out`` holds them, 1 on a hash collision of unequal positions and
    2 when some corner's face is ``cos_half`` or further from its vertex
    normal (the caller then takes the numpy path, which splits such
    vertices)."""
    n = len(vertices)
    v = np.empty((n, 3))
    index = np.empty(n, np.int64)
    groups = weld_groups_of(vertices, v, index)
    if groups < 0:
        return 1
    unique = np.empty((groups, 3))
    for i in range(n):
        for k in range(3):
            unique[index[i], k] = v[i, k]
    wf = np.empty(faces.shape, np.int64)
    for f in range(len(faces)):
        for k in range(3):
            wf[f, k] = index[faces[f, k]]
    fn = np.empty((len(faces), 3))
    result = np.empty((len(faces), 3, 3))
    off = np.empty((len(faces), 3), np.bool_)
    if smooth_corner_normals(unique, wf, cos_half, fn, result, off):
        return 2
    for f in range(len(faces)):
        for k in range(3):
            for j in range(3):
                out[f, k, j] = np.float32(result[f, k, j])
    return 0
