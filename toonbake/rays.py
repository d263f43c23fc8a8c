"""Ray casting with Embree through embreex: the only module that imports it.

embreex quirks handled here:

* ``TriangleMesh`` copies vertices and indices element by element in Python
  (about 1-3.5 us per face) and holds the GIL while doing so; the BVH itself
  is built on the first ``run`` (the commit). :class:`RayScene` times both.
* ``run`` casts one ray at a time (``rtcIntersect1``) but releases the GIL,
  so batches are cut into chunks cast on a thread pool. Each chunk's
  result (fresh int32/float32 arrays, ``Ng`` too) is stored into the
  batch's arrays by a GIL-free kernel in the thread that cast it: converted
  and concatenated serially afterwards, it cost 0.1-0.3 s of a 2048^2 bake
  (the ray phase at 0.82 of raw embreex on the same rays; now ~1.0,
  bench/bench_floors.py).
* ``run(dists=array)`` writes the hit distances *into* the array it was
  given; every chunk gets its own copy.
* Everything is float32 / int32 on the Embree side; callers use float64.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from toonbake import kernels

_CHUNK_RAYS = 1 << 16  # per run() call: small enough to balance two threads


def default_threads() -> int:
    """Threads for ray casting: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Hits:
    """Result of a batch of rays.

    prim : (N,) int64 triangle index, -1 where the ray missed
    u, v : (N,) float32 barycentrics of the hit (point = (1-u-v) p0 + u p1 + v p2), 0 on a miss
    t : (N,) float64 distance along the (unit) direction, inf on a miss
    """

    prim: np.ndarray
    u: np.ndarray
    v: np.ndarray
    t: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.prim >= 0


class RayScene:
    """An Embree scene of one triangle mesh.

    vertices : (V, 3) float, faces : (F, 3) int. ``upload_seconds`` and
    ``commit_seconds`` record the two costs of building it.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *, threads: int | None = None):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.threads = threads or default_threads()
        t0 = time.perf_counter()
        self._scene = rtcore_scene.EmbreeScene()
        self._mesh = TriangleMesh(
            self._scene,
            np.ascontiguousarray(vertices, dtype=np.float32),
            np.ascontiguousarray(faces, dtype=np.int32),
        )
        self.upload_seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        # The BVH is built on the first run(); do it now, on one ray, so its
        # cost is not charged to the first batch (nor raced by two threads).
        self._scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32), dists=np.zeros(1, np.float32))
        self.commit_seconds = time.perf_counter() - t0
        self.face_count = len(faces)

    def _cast(self, origins, directions, tfar, query, store):
        """Cast the rays in chunks on the thread pool; ``store(a, b, result)``
        takes each chunk's result, in the worker thread that cast it."""
        n = len(origins)
        if np.ndim(tfar) == 0:
            tfar = np.full(n, tfar, dtype=np.float32)
        origins = np.ascontiguousarray(origins, dtype=np.float32)
        directions = np.ascontiguousarray(directions, dtype=np.float32)
        tfar = np.asarray(tfar, dtype=np.float32)
        bounds = list(range(0, n, _CHUNK_RAYS)) + [n]
        pieces = list(zip(bounds[:-1], bounds[1:]))

        def cast(piece):
            a, b = piece
            # run() overwrites the dists array it is given: pass a copy.
            result = self._scene.run(
                origins[a:b],
                directions[a:b],
                dists=tfar[a:b].copy(),
                query=query,
                output=1 if query == "INTERSECT" else None,
            )
            store(a, b, result)

        if self.threads > 1 and len(pieces) > 1:
            with ThreadPoolExecutor(self.threads) as pool:
                list(pool.map(cast, pieces))
        else:
            for p in pieces:
                cast(p)

    def intersect(self, origins: np.ndarray, directions: np.ndarray, tfar) -> Hits:
        """Nearest hit along each ray within ``[0, tfar]`` (scalar or (N,)).
        Both sides of a triangle are hit (no culling). Directions should be
        unit length for ``t`` to be a distance."""
        n = len(origins)
        prim = np.empty(n, np.int64)
        u, v = np.empty(n, np.float32), np.empty(n, np.float32)
        t = np.empty(n, np.float64)

        def store(a, b, r):
            # Each chunk's hits go straight into the batch's arrays in the
            # thread that cast them (a kernel without the GIL): no serial
            # concatenation and conversion of the whole batch afterwards.
            kernels.store_hits(r["primID"], r["u"], r["v"], r["tfar"], prim[a:b], u[a:b], v[a:b], t[a:b])

        if n:
            self._cast(origins, directions, tfar, "INTERSECT", store)
        return Hits(prim=prim, u=u, v=v, t=t)

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar) -> np.ndarray:
        """(N,) bool: whether anything lies along each ray within ``[0, tfar]``."""
        out = np.zeros(len(origins), dtype=bool)

        def store(a, b, r):
            np.greater_equal(r, 0, out=out[a:b])

        if len(out):
            self._cast(origins, directions, tfar, "OCCLUDED", store)
        return out
