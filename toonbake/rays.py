"""Ray casting with Embree: the only module that talks to it.

The Embree library is the one the embreex wheel ships (its ``embreex.libs``
or ``.dylibs`` folder), called directly: ctypes builds the scene and
compiled kernels cast the rays (``rtcIntersect1`` / ``rtcOccluded1``,
reached through :func:`toonbake.jit.external`). Why not embreex's own
classes, which remain the fallback where that library cannot be found
(:func:`native` is None):

* ``TriangleMesh`` copies vertices and indices element by element (about
  1-3.5 us per face) holding the GIL: 0.36-0.5 s for the 328k-face bench
  mesh on this project's machine. Here Embree reads this module's own
  arrays in place (``rtcSetSharedGeometryBuffer``): 0.003 s.
* ``run`` casts one ray at a time with the GIL released, so batches had to
  be cut into chunks on a thread pool and each chunk's fresh result arrays
  converted; here a kernel without the GIL casts each piece of a batch on
  the scene's threads and writes the :class:`Hits` arrays directly.

The scene is made exactly as embreex makes it (a new device, scene flag
ROBUST, the default build quality, float3 vertices with a 16-byte stride,
uint3 indices), so the hits are bit for bit embreex's
(tests/test_rays.py checks them against embreex on the same rays).
Everything is float32 / int32 on the Embree side; callers use float64.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from toonbake import jit, kernels
from toonbake.jit import kernel

_CHUNK_RAYS = 1 << 16  # per embreex run() call (the fallback): small enough to balance two threads
_KERNEL_CHUNK = 1 << 15  # rays per native kernel call on a thread: small enough to balance two

# Embree 4's constants (rtcore_common.h, rtcore_buffer.h, rtcore_scene.h).
_INVALID_ID = 0xFFFFFFFF
_GEOMETRY_TRIANGLE = 0
_BUFFER_INDEX, _BUFFER_VERTEX = 0, 1
_FORMAT_UINT3, _FORMAT_FLOAT3 = 0x5003, 0x9003
_SCENE_FLAG_ROBUST = 1 << 2  # embreex's EmbreeScene(robust=True)
_DEVICE_VERSION_MAJOR = 1
# An RTCRayHit is 80 or 96 bytes (instPrimID is a build option), 16-byte
# aligned: a ray's slot is 32 floats, of which the aligned 24 are used.
# Float offsets: ray org 0-2, tnear 3, dir 4-6, time 7, tfar 8, mask 9, id
# 10, flags 11; hit Ng 12-14, u 15, v 16, primID 17, geomID 18, instID 19.
_SLOT_FLOATS = 32
_INTERSECT1 = jit.external(
    "toonbake_rtcIntersect1", jit.types.void(jit.types.voidptr, jit.types.voidptr, jit.types.voidptr)
)
_OCCLUDED1 = jit.external(
    "toonbake_rtcOccluded1", jit.types.void(jit.types.voidptr, jit.types.voidptr, jit.types.voidptr)
)


def _library_path(package_dir: str) -> str | None:
    """libembree4 as the embreex wheel ships it (auditwheel's
    ``embreex.libs``, delocate's ``.dylibs``, or beside the modules)."""
    for folder in (
        os.path.join(package_dir, os.pardir, "embreex.libs"),
        os.path.join(package_dir, ".dylibs"),
        package_dir,
    ):
        found = sorted(glob.glob(os.path.join(folder, "*embree4*")))
        found = [f for f in found if f.endswith((".so", ".dylib", ".dll")) or ".so." in f]
        if found:
            return found[0]
    return None


@functools.cache
def native():
    """The Embree library (ctypes) that the kernels call, its functions
    bound; None where it cannot be found or is not Embree 4 (RayScene then
    uses embreex's classes)."""
    import embreex
    import embreex.rtcore_scene  # noqa: F401  (loads the library, with its TBB, as embreex links it)

    path = _library_path(os.path.dirname(embreex.__file__))
    if path is None or os.environ.get("TOONBAKE_EMBREE") == "embreex":
        return None
    try:
        lib = ctypes.CDLL(path)
    except OSError:
        return None
    vp, ci, sz = ctypes.c_void_p, ctypes.c_int, ctypes.c_size_t
    for name, restype, argtypes in (
        ("rtcNewDevice", vp, [ctypes.c_char_p]),
        ("rtcReleaseDevice", None, [vp]),
        ("rtcGetDeviceError", ci, [vp]),
        ("rtcGetDeviceProperty", ctypes.c_ssize_t, [vp, ci]),
        ("rtcNewScene", vp, [vp]),
        ("rtcSetSceneFlags", None, [vp, ci]),
        ("rtcCommitScene", None, [vp]),
        ("rtcReleaseScene", None, [vp]),
        ("rtcNewGeometry", vp, [vp, ci]),
        ("rtcSetSharedGeometryBuffer", None, [vp, ci, ctypes.c_uint, ci, vp, sz, sz, sz]),
        ("rtcCommitGeometry", None, [vp]),
        ("rtcAttachGeometry", ctypes.c_uint, [vp, vp]),
        ("rtcReleaseGeometry", None, [vp]),
    ):
        fn = getattr(lib, name, None)
        if fn is None:
            return None
        fn.restype, fn.argtypes = restype, argtypes
    device = lib.rtcNewDevice(None)
    if not device:
        return None
    major = lib.rtcGetDeviceProperty(device, _DEVICE_VERSION_MAJOR)
    lib.rtcReleaseDevice(device)
    if major != 4:
        return None
    for name in ("rtcIntersect1", "rtcOccluded1"):
        jit.bind(f"toonbake_{name}", ctypes.cast(getattr(lib, name), ctypes.c_void_p).value)
    return lib


@kernel
def _ray_slot():
    """A 16-byte-aligned RTCRayHit's 24 floats (and their bits as uint32)."""
    buf = np.zeros(_SLOT_FLOATS, np.float32)
    at = ((16 - buf.ctypes.data % 16) % 16) // 4
    slot = buf[at : at + 24]
    return slot, slot.view(np.uint32)


@kernel
def _set_ray(slot, bits, origins, directions, tfar, i):
    """Ray ``i`` into the slot as embreex's run sets it: tnear 0, time 0,
    mask all ones, flags 0, no hit."""
    slot[0], slot[1], slot[2], slot[3] = origins[i, 0], origins[i, 1], origins[i, 2], 0.0
    slot[4], slot[5], slot[6], slot[7] = directions[i, 0], directions[i, 1], directions[i, 2], 0.0
    slot[8] = tfar[i]
    bits[9], bits[10], bits[11] = _INVALID_ID, 0, 0
    bits[17], bits[18], bits[19] = _INVALID_ID, _INVALID_ID, _INVALID_ID


@kernel
def _intersect(scene, origins, directions, tfar, first, stop, prim, u, v, t):
    """Nearest hits of float32 rays ``first .. stop`` into ``prim`` (int64,
    -1 on a miss), ``u``/``v`` (float32, 0 on a miss) and ``t`` (float64,
    inf on a miss). Serial, without the GIL: :meth:`RayScene._pieces` runs
    pieces on its threads (a parallel kernel took 2.7 s more to compile)."""
    slot, bits = _ray_slot()
    for i in range(first, stop):
        _set_ray(slot, bits, origins, directions, tfar, i)
        _INTERSECT1(scene, slot.ctypes.data, 0)
        if bits[18] == _INVALID_ID:
            prim[i], u[i], v[i], t[i] = -1, 0.0, 0.0, np.inf
        else:
            prim[i], u[i], v[i], t[i] = bits[17], slot[15], slot[16], slot[8]


@kernel
def _occluded(scene, origins, directions, tfar, first, stop, out):
    """Whether anything lies along rays ``first .. stop`` (Embree 4 sets
    tfar to -inf)."""
    slot, bits = _ray_slot()
    for i in range(first, stop):
        _set_ray(slot, bits, origins, directions, tfar, i)
        _OCCLUDED1(scene, slot.ctypes.data, 0)
        out[i] = slot[8] < 0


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
    ``commit_seconds`` record the two costs of building it; ``backend`` is
    ``"native"`` or ``"embreex"`` (see the module notes).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *, threads: int | None = None):
        self.threads = threads or default_threads()
        self.face_count = len(faces)
        lib = native()
        self.backend = "native" if lib is not None else "embreex"
        t0 = time.perf_counter()
        if lib is not None:
            self._lib = lib
            self._device = lib.rtcNewDevice(None)
            self._handle = lib.rtcNewScene(self._device)
            lib.rtcSetSceneFlags(self._handle, _SCENE_FLAG_ROBUST)
            # Embree reads these arrays in place for the scene's life.
            self._vertices = np.zeros((len(vertices), 4), np.float32)
            self._vertices[:, :3] = vertices
            self._faces = np.array(faces, dtype=np.uint32)  # a copy: the caller may change theirs
            if len(self._faces):
                geometry = lib.rtcNewGeometry(self._device, _GEOMETRY_TRIANGLE)
                lib.rtcSetSharedGeometryBuffer(
                    geometry, _BUFFER_VERTEX, 0, _FORMAT_FLOAT3, self._vertices.ctypes.data, 0, 16, len(self._vertices)
                )
                lib.rtcSetSharedGeometryBuffer(
                    geometry, _BUFFER_INDEX, 0, _FORMAT_UINT3, self._faces.ctypes.data, 0, 12, len(self._faces)
                )
                lib.rtcCommitGeometry(geometry)
                lib.rtcAttachGeometry(self._handle, geometry)
                lib.rtcReleaseGeometry(geometry)
            self.upload_seconds = time.perf_counter() - t0
            t0 = time.perf_counter()
            lib.rtcCommitScene(self._handle)  # the BVH build (ctypes releases the GIL)
            error = lib.rtcGetDeviceError(self._device)
            if error:
                raise RuntimeError(f"Embree could not build the scene (RTCError {error})")
        else:
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh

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

    def __del__(self):
        lib = getattr(self, "_lib", None)
        if lib is not None and getattr(self, "_handle", None):
            lib.rtcReleaseScene(self._handle)
            lib.rtcReleaseDevice(self._device)
            self._handle = None

    def _rays(self, origins, directions, tfar):
        """float32 contiguous origins, directions and per-ray tfar."""
        n = len(origins)
        tfar = (
            np.full(n, tfar, dtype=np.float32) if np.ndim(tfar) == 0 else np.ascontiguousarray(tfar, dtype=np.float32)
        )
        origins = np.ascontiguousarray(origins, dtype=np.float32)
        directions = np.ascontiguousarray(directions, dtype=np.float32)
        return origins, directions, tfar

    def _pieces(self, n: int, run, chunk: int) -> None:
        """``run(a, b)`` over pieces of ``range(n)`` of ``chunk`` rays, on
        the scene's threads (both backends' casts release the GIL)."""
        bounds = list(range(0, n, chunk)) + [n]
        pieces = list(zip(bounds[:-1], bounds[1:]))
        if self.threads > 1 and len(pieces) > 1:
            with ThreadPoolExecutor(self.threads) as pool:
                list(pool.map(lambda p: run(*p), pieces))
        else:
            for p in pieces:
                run(*p)

    def _cast(self, origins, directions, tfar, query, store):
        """Cast the rays through embreex in chunks on the thread pool;
        ``store(a, b, result)`` takes each chunk's result, in the worker
        thread that cast it."""
        origins, directions, tfar = self._rays(origins, directions, tfar)

        def cast(a, b):
            # run() overwrites the dists array it is given: pass a copy.
            result = self._scene.run(
                origins[a:b],
                directions[a:b],
                dists=tfar[a:b].copy(),
                query=query,
                output=1 if query == "INTERSECT" else None,
            )
            store(a, b, result)

        self._pieces(len(origins), cast, _CHUNK_RAYS)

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

        if n and self.backend == "native":
            o, d, f = self._rays(origins, directions, tfar)
            self._pieces(n, lambda a, b: _intersect(self._handle, o, d, f, a, b, prim, u, v, t), _KERNEL_CHUNK)
        elif n:
            self._cast(origins, directions, tfar, "INTERSECT", store)
        return Hits(prim=prim, u=u, v=v, t=t)

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar) -> np.ndarray:
        """(N,) bool: whether anything lies along each ray within ``[0, tfar]``."""
        out = np.zeros(len(origins), dtype=bool)

        def store(a, b, r):
            np.greater_equal(r, 0, out=out[a:b])

        if len(out) and self.backend == "native":
            o, d, f = self._rays(origins, directions, tfar)
            self._pieces(len(out), lambda a, b: _occluded(self._handle, o, d, f, a, b, out), _KERNEL_CHUNK)
        elif len(out):
            self._cast(origins, directions, tfar, "OCCLUDED", store)
        return out
