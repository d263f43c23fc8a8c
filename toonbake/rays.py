"""Ray casting with Embree through embreex: the only module that imports it.

embreex quirks handled here:

* ``TriangleMesh`` copies vertices and indices element by element in Python
  (about 1-3.5 us per face) and holds the GIL while doing so; the BVH itself
  is built on the first ``run`` (the commit). :class:`RayScene` times both.
* ``run`` casts one ray at a time (``rtcIntersect1``) but releases the GIL,
  so batches are cut into chunks cast on a thread pool.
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

    def _run(self, origins, directions, tfar, query):
        n = len(origins)
        if n == 0:
            return None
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
            return self._scene.run(
                origins[a:b],
                directions[a:b],
                dists=tfar[a:b].copy(),
                query=query,
                output=1 if query == "INTERSECT" else None,
            )

        if self.threads > 1 and len(pieces) > 1:
            with ThreadPoolExecutor(self.threads) as pool:
                return list(pool.map(cast, pieces))
        return [cast(p) for p in pieces]

    def intersect(self, origins: np.ndarray, directions: np.ndarray, tfar) -> Hits:
        """Nearest hit along each ray within ``[0, tfar]`` (scalar or (N,)).
        Both sides of a triangle are hit (no culling). Directions should be
        unit length for ``t`` to be a distance."""
        results = self._run(origins, directions, tfar, "INTERSECT")
        if results is None:
            empty = np.zeros(0)
            return Hits(np.zeros(0, np.int64), empty, empty, empty)
        prim = np.concatenate([r["primID"] for r in results]).astype(np.int64)
        hit = prim >= 0
        t = np.where(hit, np.concatenate([r["tfar"] for r in results]).astype(np.float64), np.inf)
        u = np.concatenate([r["u"] for r in results])
        v = np.concatenate([r["v"] for r in results])
        return Hits(prim=prim, u=np.where(hit, u, np.float32(0)), v=np.where(hit, v, np.float32(0)), t=t)

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar) -> np.ndarray:
        """(N,) bool: whether anything lies along each ray within ``[0, tfar]``."""
        results = self._run(origins, directions, tfar, "OCCLUDED")
        if results is None:
            return np.zeros(0, dtype=bool)
        return np.concatenate(results) >= 0
