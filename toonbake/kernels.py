"""Compiled loops of the bake's per-sample and per-texel stages.

Pure functions over flat arrays, called from the bodies of the stage
functions in :mod:`toonbake.bake` and :mod:`toonbake.dilate` (which keep
their names, signatures and documentation). Each one does in one pass what
the numpy form did in several whole-array temporaries, and does the same
arithmetic in the same order and precision (no fastmath, no fused
multiply-adds: LLVM does not contract without fast-math flags), so the
results are the numpy forms' to the last bit; tests/test_kernels.py checks.

Compiled by :mod:`toonbake.jit` (numba, cached on disk). Only the kernels
with the most work per element run on threads (``parallel=True``): a
parallel kernel costs several times a serial one's compile on first use,
and the memory-bound gathers gain little from a second core.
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


@kernel
def two_sided_rays(point, normal, length, eps, origins, directions):
    """Normalise ``normal`` (N, 3) in place by ``length`` (at least 1e-30)
    and write the two rays of each sample: ``origins[i] = point - eps n``
    outwards (``directions[i] = n``) and ``origins[N + i] = point + eps n``
    inwards (``-n``)."""
    n_samples = len(point)
    tiny = np.float32(1e-30)
    for i in range(n_samples):
        scale = max(length[i], tiny)
        for k in range(3):
            d = normal[i, k] / scale
            normal[i, k] = d
            step = eps * d
            origins[i, k] = point[i, k] - step
            origins[n_samples + i, k] = point[i, k] + step
            directions[i, k] = d
            directions[n_samples + i, k] = -d


@kernel(parallel=True)
def interpolate_unit(corners, prim, u, v, tiny, out):
    """``out[i]`` the unit vector along ``c0 + u (c1 - c0) + v (c2 - c0)``
    of the corner values ``corners[prim[i]]`` (F, 3, 3), its length taken
    as at least ``tiny`` (u, v and tiny of the corners' dtype)."""
    for i in prange(len(prim)):
        c = corners[prim[i]]
        ui = u[i]
        vi = v[i]
        x = c[0, 0] + ui * (c[1, 0] - c[0, 0]) + vi * (c[2, 0] - c[0, 0])
        y = c[0, 1] + ui * (c[1, 1] - c[0, 1]) + vi * (c[2, 1] - c[0, 1])
        z = c[0, 2] + ui * (c[1, 2] - c[0, 2]) + vi * (c[2, 2] - c[0, 2])
        s = max(np.sqrt(x * x + y * y + z * z), tiny)
        out[i, 0] = x / s
        out[i, 1] = y / s
        out[i, 2] = z / s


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


@kernel
def nearest_of_two(t, prim, u, v, ray, out_prim, out_u, out_v, out_t):
    """Per sample i of N (two rays each: i outwards, N + i inwards, ``t``
    inf where a ray missed): the ray with the nearer hit (ties outwards)
    and that hit's triangle, barycentrics and distance."""
    n = len(ray)
    for i in range(n):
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
