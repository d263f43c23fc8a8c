"""Ambient occlusion of the high mesh at the bake's hit points.

AO at a point p with normal n is the cosine-weighted fraction of the
hemisphere around n from which nothing lies within ``distance``:

    AO(p) = (1 / pi) * integral over the hemisphere of V(p, w) (n . w) dw

(1 on an open plane, 0 fully enclosed). It is estimated with ``rays``
occlusion rays per sample (Embree occlusion queries through
:mod:`toonbake.rays`, threaded):

* **Directions.** A stratified set of ``rays`` points ``(u1, u2)`` in the
  unit square (:func:`base_points`: multi-jittered for a square count,
  Hammersley otherwise) mapped to the cosine-weighted
  hemisphere (Malley's method: ``r = sqrt(u1)``, ``phi = 2 pi u2``,
  ``z = sqrt(1 - u1)``), so each ray carries the same weight.
* **Decorrelation.** Every sample shifts that set toroidally (a
  Cranley-Patterson rotation): in ``u1`` by one of :data:`ELEVATION_SHIFTS`
  fractions of the set's elevation spacing, in ``u2`` by any amount, which
  is a turn about the normal. Both
  come from a 64-bit integer hash of the sample's index. The pattern stays
  stratified, neighbouring texels no longer share one (banding becomes fine
  noise), over many samples the set covers 64 K elevations (bias below
  1/(64 K)), and there is no random generator, global or seeded: same
  inputs, same bits. The shifted sets are a table made once, so a ray costs
  one small matrix product (its direction in the sample's turned frame).
* **Frame and origin.** The hemisphere is around the high mesh's shading
  normal at the hit (the normal the normal map holds), the frame from it by
  Duff et al.'s branchless construction. Rays start ``offset`` above the
  hit along the triangle's geometric normal (turned to the shading normal's
  side), so the surface does not occlude itself.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from toonbake.raster import sample_offsets

#: Rays per occlusion call: one embreex chunk, so the call casts in the
#: calling thread and this module's pool is the only one.
_TASK_RAYS = 1 << 16


def base_points(rays: int) -> np.ndarray:
    """(K, 2) float64 stratified points in [0, 1)^2 (u1 radial, u2 turn).

    A square count K = m^2 is the canonical multi-jittered arrangement
    (Chiu, Shirley and Wang 1994, without the jitter): one point in each of
    the m x m cells *and* K distinct, evenly spaced values along each axis,
    so an occluder's elevation is resolved to 1/K, not 1/m. Other counts
    are a Hammersley set (also K values per axis)."""
    if rays < 1:
        raise ValueError("rays must be >= 1")
    m = int(round(np.sqrt(rays)))
    if m * m != rays:
        return sample_offsets(rays)
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    x = (i + (j + 0.5) / m) / m
    y = (j + (i + 0.5) / m) / m
    return np.stack([x.ravel(), y.ravel()], axis=1)


def cosine_directions(u: np.ndarray) -> np.ndarray:
    """(..., 3) unit directions in the frame of +z for points ``u`` (..., 2)."""
    r = np.sqrt(u[..., 0])
    phi = 2.0 * np.pi * u[..., 1]
    return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1.0 - u[..., 0], 0.0))], axis=-1)


def _splitmix64(x: np.ndarray) -> np.ndarray:
    z = x.astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def sample_shifts(ids: np.ndarray) -> np.ndarray:
    """(N, 2) float64 offsets in [0, 1) from integer sample ``ids`` (N,)."""
    h = _splitmix64(np.asarray(ids, dtype=np.int64))
    lo = (h & np.uint64(0xFFFFFFFF)).astype(np.float64)
    hi = (h >> np.uint64(32)).astype(np.float64)
    return np.stack([lo, hi], axis=1) / 4294967296.0


def orthonormal_frames(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit ``t``, ``b`` (N, 3) completing unit normals ``n`` (N, 3) to a
    right-handed frame (Duff et al. 2017, no branch, no singularity)."""
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0).astype(n.dtype)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + sign * n[:, 0] * n[:, 0] * a, sign * b, -sign * n[:, 0]], axis=1)
    bb = np.stack([b, sign + n[:, 1] * n[:, 1] * a, -n[:, 1]], axis=1)
    return t, bb


#: Elevation shifts of the direction set (see the module notes).
ELEVATION_SHIFTS = 64


def direction_table(base: np.ndarray) -> np.ndarray:
    """(ELEVATION_SHIFTS, K, 3) float32: the set ``base`` (K, 2), whose
    ``u1`` values are (q + 0.5) / K, with ``u1`` moved to (q + (i + 0.5) / S) / K
    for shift i of S = ELEVATION_SHIFTS (a shift by whole steps of 1/K would
    only permute the set), as directions about +z. Over all shifts the
    elevations are S K evenly spaced values."""
    k = len(base)
    shifts = ((np.arange(ELEVATION_SHIFTS) + 0.5) / ELEVATION_SHIFTS - 0.5) / k
    u = np.empty((ELEVATION_SHIFTS, k, 2))
    u[..., 0] = np.mod(base[None, :, 0] + shifts[:, None], 1.0)
    u[..., 1] = base[None, :, 1]
    return cosine_directions(u).astype(np.float32)


def directions(normals: np.ndarray, ids: np.ndarray, base: np.ndarray, table: np.ndarray | None = None) -> np.ndarray:
    """(N, K, 3) float32 cosine-weighted directions around unit ``normals``
    (N, 3): the set ``base`` (K, 2) shifted per sample by :func:`sample_shifts`
    (``table``: :func:`direction_table` of ``base``, if already made)."""
    if table is None:
        table = direction_table(base)
    shift = sample_shifts(ids)
    row = np.minimum((shift[:, 0] * ELEVATION_SHIFTS).astype(np.int64), ELEVATION_SHIFTS - 1)
    delta = 2.0 * np.pi * shift[:, 1]
    cd = np.cos(delta).astype(np.float32)[:, None]
    sd = np.sin(delta).astype(np.float32)[:, None]
    n = np.asarray(normals, dtype=np.float32)
    t, b = orthonormal_frames(n)
    # The sample's frame turned by delta about n, rows (t', b', n): a
    # direction (x, y, z) about +z is x t' + y b' + z n.
    frame = np.empty((len(n), 3, 3), np.float32)
    frame[:, 0] = cd * t + sd * b
    frame[:, 1] = cd * b - sd * t
    frame[:, 2] = n
    return np.matmul(table[row], frame)


def occlusion(
    scene,
    points: np.ndarray,
    normals: np.ndarray,
    geometric: np.ndarray,
    ids: np.ndarray,
    *,
    rays: int,
    distance: float,
    offset: float,
) -> np.ndarray:
    """Ambient occlusion at ``points`` (N, 3) with unit shading ``normals``
    and unit ``geometric`` normals (N, 3) of the surface hit, for samples
    ``ids`` (N,) (see the module notes).

    ``scene`` is a :class:`toonbake.rays.RayScene` (its ``threads`` are
    used). Returns ao (N,) float32 in [0, 1].
    """
    n = len(points)
    ao = np.ones(n, dtype=np.float32)
    if n == 0:
        return ao
    base = base_points(rays)
    g = np.asarray(geometric, dtype=np.float32)
    s = np.asarray(normals, dtype=np.float32)
    # The geometric normal on the shading normal's side.
    g = g * np.where(np.einsum("ij,ij->i", g, s) < 0, np.float32(-1.0), np.float32(1.0))[:, None]
    origins = (np.asarray(points, dtype=np.float32) + np.float32(offset) * g).astype(np.float32)
    table = direction_table(base)
    per_task = max(1, _TASK_RAYS // rays)
    ids = np.asarray(ids, dtype=np.int64)

    def task(a: int) -> None:
        b = min(a + per_task, n)
        d = directions(s[a:b], ids[a:b], base, table).reshape(-1, 3)
        o = np.repeat(origins[a:b], rays, axis=0)
        blocked = scene.occluded(o, d, distance)
        ao[a:b] = 1.0 - blocked.reshape(b - a, rays).mean(axis=1, dtype=np.float64)

    starts = range(0, n, per_task)
    threads = max(1, getattr(scene, "threads", 1))
    if threads > 1 and len(starts) > 1:
        with ThreadPoolExecutor(threads) as pool:
            for future in [pool.submit(task, a) for a in starts]:
                future.result()
    else:
        for a in starts:
            task(a)
    return ao
