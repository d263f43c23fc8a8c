"""The bake: an object-space normal map of a high mesh on a low mesh's UVs.

Stages (each a function over arrays; :func:`bake` runs them in order):

1. :func:`prepare_low` - the low mesh: given (its UVs kept exactly, or
   unwrapped), or the high mesh decimated and unwrapped. Its vertex normals
   (from its file, else smooth area-weighted on the welded surface) are the
   ray directions, and are what ``NAME.low.obj`` stores, so re-baking with
   that file as ``--low`` reproduces the map.
2. :func:`toonbake.raster.rasterize` - texel samples (triangle, barycentrics).
3. :func:`sample_rays`, :func:`nearest_hits` - from each sample's low-surface point, the nearest
   high surface along the interpolated low normal on *both* sides within the
   search distance (two rays, outwards and inwards), or from a cage's point
   towards the low surface; hits on the back of the high surface (its
   normal facing into the low surface) are passed over for the next one.
4. :func:`hit_normals` - the high mesh's normals interpolated at the hits.
5. :func:`accumulate` - sample normals averaged per texel and renormalised.
6. :func:`toonbake.dilate.fill_nearest` - missed texels from the nearest hit,
   then gutters padded from the nearest chart texel. Alpha stays coverage.

More maps come from the same samples and hits (``BakeSettings.maps``, see
:mod:`toonbake.maps`): each adds its per-sample values to the texel sums
of stage 5, and all are padded by one dilation in stage 6.

* ``tangent``: the hit normal in the low mesh's MikkTSpace basis
  (:mod:`toonbake.tangent`); the tangents are computed once per low mesh.
* ``ao``: ambient occlusion of the high mesh at the hit (:mod:`toonbake.ao`).
* ``curvature``: the high mesh's vertex mean curvature
  (:mod:`toonbake.curvature`) interpolated at the hit.
* ``height``: the signed distance from the low surface to the hit along
  the ray (positive outside, along the low normal).
* ``albedo``: the high mesh's colour at the hit (:mod:`toonbake.albedo`).
* ``position``: the hit point. ``misses``, ``distance``: diagnostics.

For large high meshes the low-mesh preparation and rasterisation (and the
low mesh's tangents, when asked for) run in a forked process while this one
uploads the high mesh to Embree (the upload holds the GIL, so a thread
would not overlap it) and computes what it needs of the high mesh alone
(its normals, and its curvature when asked for).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
import traceback
from dataclasses import asdict, dataclass, field

import numpy as np

from toonbake import geometry
from toonbake.conventions import encode_normals
from toonbake.dilate import fill_nearest
from toonbake.errors import BakeError, BudgetError, MeshError, OptionError
from toonbake.maps import parse_maps
from toonbake.meshio import Mesh
from toonbake.conventions import auto_edge_step, seam_rings
from toonbake.raster import rasterize, rasterize_seams, with_seams

#: Default search distance, as a fraction of the high mesh's bounding-box diagonal.
DEFAULT_DISTANCE_FRACTION = 0.04
#: Default decimation: this fraction of the high mesh's faces, within the bounds.
DEFAULT_FACE_FRACTION = 0.05
DEFAULT_FACE_BOUNDS = (500, 8000)
#: Offset of the ray origins behind the low surface, as a fraction of the
#: diagonal, so that high geometry lying exactly on it is found from both sides.
_ORIGIN_OFFSET = 1e-6
_BLOCK_SAMPLES = 1 << 20  # samples per ray block (bounds temporary memory)
#: Rays cast again past wrong-side hits start this far (fraction of the
#: diagonal) beyond them, clear of the rejected triangle in float32.
_SIDE_STEP = 1e-5
_SIDE_ROUNDS = 4  # at most this many wrong-side hits passed over per ray
_OVERLAP_MIN_FACES = 150_000  # below this, forking costs more than it hides
#: Default AO search distance, as a fraction of the high mesh's diagonal.
DEFAULT_AO_FRACTION = 0.1
DEFAULT_AO_RAYS = 64
#: AO rays start this far (fraction of the diagonal) above the hit, along
#: the geometric normal, so the surface does not occlude itself in float32.
_AO_OFFSET = 1e-5
#: Samples per pass of the maps' per-sample work (temporaries stay in cache).
_SAMPLE_CHUNK = 1 << 16
#: Per-sample channels each map adds to the texel sums.
_CHANNELS = {"tangent": 3, "ao": 1, "curvature": 1, "height": 1, "position": 3, "albedo": 4}


@dataclass(frozen=True)
class BakeSettings:
    """Every option of a bake. Distances are in mesh units."""

    size: int = 1024
    samples: int = 1
    padding: int = 8
    max_distance: float | None = None  # mesh units; None: max_distance_fraction of the diagonal
    max_distance_fraction: float = DEFAULT_DISTANCE_FRACTION
    max_miss: float = 0.01
    allow_misses: bool = False
    allow_overlap: bool = False  # bake overlapping UVs (the deepest face wins) instead of failing
    faces: int | None = None
    ratio: float | None = None
    crease_angle: float = 60.0
    charts: str | float = "xatlas"  # toonbake.unwrap.CHART_PRESETS name, or xatlas max_cost
    threads: int | None = None
    max_memory: int = 8 << 30
    overlap: bool | None = None  # None: when the high mesh is large
    maps: tuple = ("normals",)  # see toonbake.maps.MAP_NAMES
    green: str = "up"  # tangent map: "up" (OpenGL) or "down" (DirectX)
    ao_rays: int = DEFAULT_AO_RAYS
    ao_distance: float | None = None  # mesh units; None: ao_distance_fraction of the diagonal
    ao_distance_fraction: float = DEFAULT_AO_FRACTION
    curvature_radius: float | None = None  # mesh units; None: curvature_radius_fraction, else automatic
    curvature_radius_fraction: float | None = None  # of the diagonal; None (and no radius): automatic
    seam_rings: int | None = None  # seam-aware gutter rings; None: conventions.seam_rings(size), at most padding
    match: str | None = None  # "names": rays of each low object hit only its high objects (toonbake.groups)
    decimator: str = "fast-simplification"  # toonbake.simplify.DECIMATORS (no --low)


@dataclass(frozen=True)
class LowMesh:
    """The low mesh as baked: ``mesh`` has UVs and (ray-direction) normals."""

    mesh: Mesh
    unwrapped: bool
    charts: int | None = None
    texels_per_unit: float | None = None


@dataclass(frozen=True)
class BakeResult:
    """normals : (H, W, 4) float32, RGB = (N + 1) / 2, A = coverage
    miss_fraction : (H, W) float32, fraction of each texel's samples that found no surface
    maps : name -> (H, W, C) float32, each map asked for, as its EXR holds it
        (:mod:`toonbake.maps`); ``maps["normals"] is normals`` when asked for
    map_info : name -> dict of what the map's values mean (ranges, scales),
        for the report and the image headers; deterministic (no timings)
    tangents : (V, 4) float64 MikkTSpace tangents (xyz, sign) of ``low.mesh``'s
        vertices when the tangent map was baked, else None
    """

    normals: np.ndarray
    low: LowMesh
    miss_fraction: np.ndarray
    stats: dict
    seconds: dict = field(default_factory=dict)
    maps: dict = field(default_factory=dict)
    map_info: dict = field(default_factory=dict)
    tangents: np.ndarray | None = None


def ring_count(settings: BakeSettings) -> int:
    """Rings of seam-aware gutter the bake writes (never more than the padding)."""
    rings = seam_rings(settings.size) if settings.seam_rings is None else int(settings.seam_rings)
    return max(0, min(rings, settings.padding))


def default_face_count(high_faces: int) -> int:
    lo, hi = DEFAULT_FACE_BOUNDS
    return int(min(max(round(high_faces * DEFAULT_FACE_FRACTION), lo), hi))


def target_faces(high_faces: int, settings: BakeSettings) -> int:
    """The decimation target from --faces / --ratio / the default."""
    if settings.faces is not None:
        n, option = settings.faces, "--faces"
    elif settings.ratio is not None:
        n, option = int(round(high_faces * settings.ratio)), "--ratio"
    else:
        n, option = default_face_count(high_faces), None
        if n >= high_faces:
            n = high_faces // 4
    if option and n >= high_faces:
        raise OptionError(option, f"asks for {n} faces, but the high mesh has only {high_faces}; pass --low to bake onto a mesh of your own")
    if n < 4:
        raise OptionError(option or "--faces", f"a low mesh of {n} faces is too small (the high mesh has {high_faces})")
    return n


def estimate_bytes(size: int, samples: int, high_faces: int, high_vertices: int, maps=("normals",)) -> int:
    """An upper estimate of the bake's peak memory, before allocating any of it."""
    texels = size * size
    # Raster sample + rasteriser temporaries, + 26 for the seam-aware gutter:
    # chart and seam samples together are at most `samples` per texel, and
    # joining them copies the sample arrays once (with their sample ids).
    per_sample = 24 + 40 + 26
    per_texel = 4 * 4 * 4 + 4 * 3 + 8 * 2 + 16  # RGBA buffers, sums, EDT indices, masks
    block = _BLOCK_SAMPLES * 2 * 120  # two rays per sample in flight
    high = high_faces * (72 + 24 + 48) + high_vertices * (24 + 16 + 24)
    extra = sum(_CHANNELS.get(m, 0) for m in maps)
    if extra:
        # Per channel: texel sums, the padded image and its copy (float64),
        # the float32 map; per sample in a block: its values in flight.
        per_texel += extra * (8 + 8 + 8 + 4) + 16
        block += _BLOCK_SAMPLES * extra * 16
    per_texel += 12  # float32 low-normal sums, for texels.backfacing
    if "position" in maps or "ao" in maps:
        high += high_faces * 36  # float32 corner positions
    if "albedo" in maps:
        high += high_faces * 3 * 16  # corner UVs (float64) or colours (float32 RGBA)
    if "curvature" in maps:
        high += high_faces * (12 + 72 + 8 * 3 * 7) + high_vertices * 120  # corner values, curvature temporaries
    return int(texels * samples * per_sample + texels * per_texel + block + high)


def check_settings(settings: BakeSettings) -> tuple[str, ...]:
    """The maps to bake; OptionError for a bad map list or map option."""
    maps = parse_maps(settings.maps)
    if settings.green not in ("up", "down"):
        raise OptionError("--green", f"must be up (OpenGL) or down (DirectX), not {settings.green!r}")
    if not isinstance(settings.ao_rays, (int, np.integer)) or settings.ao_rays < 1:
        raise OptionError("--ao-rays", f"must be a whole number of rays, 1 or more, not {settings.ao_rays!r}")
    for option, value in (("--ao-distance", settings.ao_distance), ("--curvature-radius", settings.curvature_radius), ("--curvature-radius", settings.curvature_radius_fraction)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise OptionError(option, f"must be a positive length, not {value!r}")
    return maps


def check_budget(size: int, samples: int, high: Mesh, max_memory: int, maps=("normals",)) -> int:
    need = estimate_bytes(size, samples, len(high.faces), len(high.vertices), maps)
    if need > max_memory:
        raise BudgetError(
            f"--size {size} with --samples {samples} needs about {need / 2**30:.1f} GiB, "
            f"more than --max-memory {max_memory / 2**30:.1f} GiB"
        )
    return need


def ray_normals(mesh: Mesh) -> np.ndarray:
    """(V, 3) the low mesh's normals: its file's, else smooth on the welded surface."""
    if mesh.normals is not None:
        return mesh.normals
    return geometry.vertex_normals(mesh.vertices, mesh.faces)


def prepare_low(high: Mesh, low: Mesh | None, settings: BakeSettings) -> LowMesh:
    """Stage 1: the low mesh, with UVs and ray-direction normals."""
    from toonbake.simplify import decimate
    from toonbake.unwrap import unwrap

    if low is not None and low.uvs is not None:
        return LowMesh(mesh=low.replace(normals=ray_normals(low)), unwrapped=False)
    if low is not None:
        # Unwrap the given mesh as it is: copies of a vertex (hard edges in
        # its file) are seams for xatlas, and keep their own normals.
        vertices, faces, normals = low.vertices, low.faces, ray_normals(low)
    else:
        vertices, faces = decimate(high.vertices, high.faces, target_faces(len(high.faces), settings), decimator=settings.decimator)
        normals = geometry.vertex_normals(vertices, faces)
    # A gutter of padding/4 texels between charts (at least 1): the dilation
    # fills gutters from both sides, and wider gutters would cost coverage;
    # but wide enough that the auto edge step's taps on either side of a
    # gutter read their own chart's seam ring (a gutter texel belongs to the
    # nearer chart), not the other chart's.
    step = int(np.ceil(auto_edge_step(settings.size, settings.size))) if ring_count(settings) else 0
    gutter = max(1, settings.padding // 4, 2 * step)
    uw = unwrap(vertices, faces, resolution=settings.size, padding=gutter, crease_angle=settings.crease_angle, charts=settings.charts)
    mesh = Mesh(vertices=vertices[uw.source], faces=uw.faces, normals=normals[uw.source], uvs=uw.uvs)
    if low is not None and low.face_group is not None and len(uw.faces) == len(low.faces):
        mesh = mesh.replace(groups=low.groups, face_group=low.face_group)  # xatlas keeps the face order
    return LowMesh(mesh=mesh, unwrapped=True, charts=uw.charts, texels_per_unit=uw.texels_per_unit)


#: Overlapping UVs are an error above this share of the covered texels.
OVERLAP_SHARE = 0.001


def check_overlap(raster, settings: BakeSettings, *, given: bool = True) -> None:
    """BakeError when faces of the low mesh share texels (overlapping UVs,
    e.g. mirrored halves on one UV island), unless ``allow_overlap``: then
    where faces overlap the one first in the mesh (lowest index) wins, for
    every map (see :func:`toonbake.raster.rasterize`)."""
    share = raster.overlap_texels / max(int(raster.covered.sum()), 1)
    # Our own unwrap is not the user's to fix; and a layout's few texels
    # under two faces' rims (xatlas's output, re-used as --low, has some)
    # are not overlapping UVs.
    if not given or share <= OVERLAP_SHARE or settings.allow_overlap:
        return
    a, b = raster.overlap_pair
    raise BakeError(
        f"--low: overlapping UVs: {raster.overlap_texels} of {int(raster.covered.sum())} covered texels ({100 * share:.2f}%) "
        f"are inside more than one face (e.g. faces {a} and {b}); give each face its own UV space, or pass --allow-overlap "
        "(the face first in the file then wins)"
    )


def check_cage(low: Mesh, cage: Mesh) -> None:
    """A cage must have the low mesh's faces, vertex for vertex."""
    if len(cage.faces) != len(low.faces):
        raise MeshError(f"--cage: has {len(cage.faces)} faces, the low mesh {len(low.faces)}; it must be a copy of the low mesh with moved vertices")
    wl = geometry.weld(low.vertices)[1][low.faces].reshape(-1)
    wc = geometry.weld(cage.vertices)[1][cage.faces].reshape(-1)
    pairs = np.unique(np.stack([wl, wc], axis=1), axis=0)
    if len(pairs) != len(np.unique(wl)) or len(pairs) != len(np.unique(wc)):
        raise MeshError("--cage: its faces do not connect the same vertices as the low mesh's")


def texel_samples(low: Mesh, settings: BakeSettings, seconds: dict | None = None, *, tile: int | None = None):
    """Stage 2: the texel samples of the low mesh (with UVs) that the bake
    casts rays from: the charts' (:func:`toonbake.raster.rasterize`) and
    the seam-aware gutter's (:func:`toonbake.raster.rasterize_seams`).
    Records ``raster`` and ``seams`` seconds in ``seconds``. With ``tile``
    (a UDIM number) only that tile's faces, their UVs shifted into [0, 1]
    (:func:`toonbake.udim.tile_uvs`)."""
    uvs = low.uvs
    if tile is not None:
        from toonbake.udim import tile_uvs

        uvs = tile_uvs(low.uvs, low.faces, tile)
    t0 = time.perf_counter()
    raster = rasterize(uvs[low.faces], settings.size, settings.size, samples=settings.samples, border=geometry.boundary_edges(low.faces), first_wins=settings.allow_overlap)
    t1 = time.perf_counter()
    rings = ring_count(settings)
    if rings:
        seams = rasterize_seams(low.vertices, low.faces, uvs, raster, rings=rings, samples=settings.samples, crease_angle=settings.crease_angle)
        raster = with_seams(raster, seams)
    if seconds is not None:
        seconds["raster"] = t1 - t0
        if rings:
            seconds["seams"] = time.perf_counter() - t1
    return raster


def basis_samples(raster, block: slice) -> tuple[np.ndarray, np.ndarray]:
    """``(triangle, bary)`` of the samples ``block`` for a tangent basis:
    their own, except across a seam, where a tangent-space value must be in
    its chart's basis (the neighbour's is another chart's): the chart face's,
    continued (:attr:`toonbake.raster.Raster.basis`)."""
    tri, bary = raster.triangle[block], raster.bary[block]
    if raster.basis is None:
        return tri, bary
    start, btri, bbary = raster.basis
    first, stop, _ = block.indices(len(raster.texel))
    if stop <= start:
        return tri, bary
    tri, bary = tri.copy(), bary.copy()
    lo = max(first, start)
    tri[lo - first :] = btri[lo - start : stop - start]
    bary[lo - first :] = bbary[lo - start : stop - start]
    return tri, bary


def _prepare_and_rasterize(high, low, settings, tile=None):
    """Stages 1-2, and the low mesh's tangents when the tangent map is
    asked for. Returns ``(prepared, raster, extras, seconds)``."""
    maps = parse_maps(settings.maps)
    t0 = time.perf_counter()
    prepared = prepare_low(high, low, settings)
    t1 = time.perf_counter()
    mesh = prepared.mesh
    raster = texel_samples(mesh, settings, seconds := {"low": t1 - t0}, tile=tile)
    t2 = time.perf_counter()
    extras = {}
    if "tangent" in maps:
        from toonbake.tangent import corner_tangents, split_tangent_seams

        corners = corner_tangents(mesh.vertices, mesh.faces, mesh.normals, mesh.uvs)
        # Where a vertex's corners got different tangents (a UV fold), copies
        # of it let the tangents be stored per vertex; faces keep their order,
        # so the raster stays valid.
        split, tangents = split_tangent_seams(mesh, corners)
        if split is not mesh:
            prepared = LowMesh(mesh=split, unwrapped=prepared.unwrapped, charts=prepared.charts, texels_per_unit=prepared.texels_per_unit)
        extras["tangent_corners"] = corners.astype(np.float32)
        extras["tangents"] = tangents
        seconds["tangents"] = time.perf_counter() - t2
    return prepared, raster, extras, seconds


def _child_main(conn, fn, args):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent ends us on Ctrl-C
    try:
        conn.send(("ok", fn(*args)))
    except BaseException as exc:  # report everything, the parent re-raises
        try:
            conn.send(("error", exc))
        except Exception:
            conn.send(("error", RuntimeError("".join(traceback.format_exception(exc)))))
    finally:
        conn.close()
        os._exit(0)


class _Beside:
    """Run ``fn(*args)`` in a forked child while the caller works on."""

    def __init__(self, fn, args):
        ctx = multiprocessing.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child_main, args=(send, fn, args), daemon=True)
        self._proc.start()
        send.close()

    def result(self):
        try:
            status, value = self._recv.recv()
        except EOFError:
            raise BakeError("the low-mesh worker process died (out of memory?)") from None
        finally:
            self._proc.join()
        if status == "error":
            raise value
        return value

    def cancel(self):
        if self._proc.is_alive():
            self._proc.kill()
        self._proc.join()


@dataclass(frozen=True)
class SampleRays:
    """The rays of one block of samples: ``origins``, ``directions`` (R, 3)
    float32, ``tfar`` (R,) float32. Without a cage R = 2N: first the N rays
    outwards (along the low normal), then the N inwards, each starting
    ``offset`` behind the low surface; with a cage R = N, from the cage
    inwards. ``normal`` (N, 3) float32 is each sample's unit interpolated low
    normal (the side a right-side hit faces, see :func:`nearest_hits`)."""

    origins: np.ndarray
    directions: np.ndarray
    tfar: np.ndarray
    two_sided: bool
    offset: float
    normal: np.ndarray
    reach: np.ndarray | None = None  # with a cage: (N,) distance from the cage to the low surface


@dataclass(frozen=True)
class SampleHits:
    """Per sample of a block, the hit :func:`nearest_hits` chose.

    prim : (N,) int64 high triangle, -1 where nothing was found
    u, v : (N,) float32 Embree barycentrics; distance : (N,) float64, signed
        for two-sided search (positive outside, along the low normal), the
        distance from the cage otherwise
    normals : (N_hit, 3) float32 the high mesh's unit normals at the hits (``prim >= 0``)
    cast : rays cast again past rejected hits, in ``seconds``; rejected :
        wrong-side hits passed over; wrong_side : (W,) int64 the samples
        that found only wrong-side hits (their nearest is kept)
    """

    prim: np.ndarray
    u: np.ndarray
    v: np.ndarray
    distance: np.ndarray
    normals: np.ndarray
    cast: int = 0
    rejected: int = 0
    wrong_side: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    seconds: float = 0.0


def _corner_sum(values: np.ndarray, faces: np.ndarray, b: np.ndarray) -> np.ndarray:
    """sum_k b[:, k] * values[faces[:, k]]: (N, 3) from per-vertex ``values``."""
    out = b[:, 0:1] * values[faces[:, 0]]
    out += b[:, 1:2] * values[faces[:, 1]]
    out += b[:, 2:3] * values[faces[:, 2]]
    return out


def sample_rays(low: Mesh, low_normals: np.ndarray, tri: np.ndarray, bary: np.ndarray, *, max_distance: float, diagonal: float, cage: Mesh | None = None) -> SampleRays:
    """Stage 3a: the search rays of samples (triangle ``tri`` (N,), ``bary`` (N, 3)).

    Computed in float32, the precision Embree works in (positions to ~1e-7 of
    the mesh's size), so nothing is converted again on the way to the rays.
    """
    faces = low.faces[tri]
    b = np.asarray(bary, dtype=np.float32)
    point = _corner_sum(low.vertices.astype(np.float32), faces, b)
    normal = _corner_sum(low_normals.astype(np.float32), faces, b)
    length = np.sqrt(np.einsum("ij,ij->i", normal, normal))
    bad = length < 1e-12
    if bad.any():  # normals cancelling out: fall back to the face normal
        fn = geometry.face_normals(low.vertices, faces[bad]).astype(np.float32)
        normal[bad] = fn
        length[bad] = np.linalg.norm(fn, axis=1)
    normal /= np.maximum(length, 1e-30)[:, None]
    if cage is not None:
        start = _corner_sum(cage.vertices.astype(np.float32), cage.faces[tri], b)
        span = point - start
        reach = np.linalg.norm(span, axis=1)
        direction = np.where((reach > 1e-12 * diagonal)[:, None], span / np.maximum(reach, 1e-30)[:, None], -normal)
        return SampleRays(start, direction, (reach + max_distance).astype(np.float32), two_sided=False, offset=0.0, normal=normal, reach=reach)
    eps = np.float32(_ORIGIN_OFFSET * diagonal)
    n = len(point)
    origins = np.empty((2 * n, 3), dtype=np.float32)
    directions = np.empty((2 * n, 3), dtype=np.float32)
    offset = eps * normal
    np.subtract(point, offset, out=origins[:n])
    np.add(point, offset, out=origins[n:])
    directions[:n] = normal
    np.negative(normal, out=directions[n:])
    return SampleRays(origins, directions, np.full(2 * n, max_distance + eps, dtype=np.float32), two_sided=True, offset=float(eps), normal=directions[:n])


def nearest_hits(rays: SampleRays, hits, scene, corner_normals: np.ndarray, *, step: float, rounds: int = _SIDE_ROUNDS) -> SampleHits:
    """Stage 3b: per sample, the right-side hit nearest the low surface.

    ``hits`` are the rays' first hits (:meth:`toonbake.rays.RayScene.intersect`),
    ``corner_normals`` (F, 3, 3) the high mesh's (:func:`high_corner_normals`).
    A hit is on the right side when the high mesh's interpolated normal
    there faces out of the low surface (dot with the sample's low normal
    > 0), whichever way the ray runs: seen from outside, a surface shows its
    front; a hit facing in is the back of a fold, an overhang or the other
    sheet of a thin shell. The interpolated (shading) normal decides, not
    the triangle's winding: it is the value baked, so a chosen hit never
    bakes a normal facing in, and it does not depend on how a scan or a
    sculpt happens to wind its triangles. The geometric normal is not a
    fallback either: where the two disagree (smoothing across a sharp
    fold) the shading normal is still what the map would show.

    A wrong-side hit is passed over: its ray is cast again from ``step``
    past it (the rest of its ``tfar``, and no farther than a right-side hit
    already found on the sample's other ray), for at most ``rounds`` rounds,
    all rejected rays of the block together. A sample that finds only
    wrong-side hits (within reach, or within ``rounds``) keeps its nearest
    hit, as before: it does not become a miss, and is counted in ``wrong_side``.
    """
    k = 2 if rays.two_sided else 1
    n = len(rays.origins) // k
    t = hits.t.reshape(k, n)
    # Nearest first (ties go outside); most samples stop there.
    ray = (t[1] < t[0]) * n + np.arange(n) if k == 2 else np.arange(n)
    prim, u, v, dist = hits.prim[ray], hits.u[ray], hits.v[ray], hits.t[ray]
    hit = prim >= 0
    normals = hit_normals(corner_normals, prim[hit], u[hit], v[hit])
    facing = np.einsum("ij,ij->i", normals, rays.normal[hit]) > 0
    cast = rejected = 0
    wrong_side = np.zeros(0, np.int64)
    seconds = 0.0
    if not facing.all():
        wrong = np.flatnonzero(hit)[~facing]
        # Candidates (k, m): each ray of the m wrong samples, at its current hit.
        cr = np.arange(k)[:, None] * n + wrong
        cp, cu, cv, ct = hits.prim[cr], hits.u[cr], hits.v[cr], hits.t[cr]
        cn = np.zeros((k, len(wrong), 3), np.float32)
        side = rays.normal[wrong]

        def judge(mask):
            cn[mask] = hit_normals(corner_normals, cp[mask], cu[mask], cv[mask])
            return np.einsum("ij,ij->i", cn[mask], np.broadcast_to(side, cn.shape)[mask]) > 0

        ok = cp >= 0
        ok[ok] = judge(ok)
        for _ in range(rounds):
            best = np.where(ok, ct, np.inf).min(axis=0)
            again = (cp >= 0) & ~ok & (ct < best)
            if not again.any():
                break
            rejected += int(again.sum())
            r = cr[again]
            start = ct[again] + step
            limit = np.minimum(rays.tfar[r], best[np.nonzero(again)[1]]) - start
            go = limit > 0
            cp[again] = -1  # past the rejected hit: nothing yet
            ct[again] = np.inf
            if go.any():
                rg = r[go]
                t0 = time.perf_counter()
                more = scene.intersect(rays.origins[rg] + rays.directions[rg] * start[go, None].astype(np.float32), rays.directions[rg], limit[go])
                seconds += time.perf_counter() - t0
                cast += len(rg)
                a = tuple(x[go] for x in np.nonzero(again))
                cp[a], cu[a], cv[a], ct[a] = more.prim, more.u, more.v, start[go] + more.t
                found = np.zeros_like(ok)
                found[a] = more.prim >= 0
                ok[found] = judge(found)
        best = np.where(ok, ct, np.inf)
        j = np.argmin(best, axis=0)  # ties go outside
        m = np.arange(len(wrong))
        right = np.isfinite(best[j, m])
        wrong_side = wrong[~right]
        take, jr = wrong[right], j[right]
        prim[take], u[take], v[take], dist[take] = cp[jr, m[right]], cu[jr, m[right]], cv[jr, m[right]], ct[jr, m[right]]
        ray[take] = cr[jr, m[right]]
        where = np.searchsorted(np.flatnonzero(hit), take)
        normals[where] = cn[jr, m[right]]
    if k == 2:
        dist = np.where(ray < n, dist - rays.offset, rays.offset - dist)
    return SampleHits(prim, u, v, dist, normals, cast=cast, rejected=rejected, wrong_side=wrong_side, seconds=seconds)


def hit_normals(high_corner_normals: np.ndarray, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Stage 4: (N, 3) float32 unit normals of the high mesh at hits
    (``prim >= 0``; ``u``, ``v`` Embree's barycentrics)."""
    c = high_corner_normals[prim]  # (N, 3, 3)
    u = np.asarray(u, dtype=c.dtype)[:, None]
    v = np.asarray(v, dtype=c.dtype)[:, None]
    n = c[:, 0] + u * (c[:, 1] - c[:, 0]) + v * (c[:, 2] - c[:, 0])
    return n / np.maximum(np.sqrt(np.einsum("ij,ij->i", n, n)), 1e-30)[:, None]


def accumulate(sums: np.ndarray, counts: np.ndarray, texel: np.ndarray, normals: np.ndarray) -> None:
    """Stage 5: add sample normals (N, 3) (or any (N, C) values) into
    per-texel ``sums`` (T, C) and ``counts`` (T,), in place. Only the block's
    texel range is touched (the rasteriser emits chart samples in texel
    order, then the seam samples, also in order), so blocks cost what they
    hold (a block straddling the two spans the map once)."""
    if len(texel) == 0:
        return
    lo, hi = int(texel.min()), int(texel.max()) + 1
    local = texel - lo
    for k in range(normals.shape[1]):
        sums[lo:hi, k] += np.bincount(local, weights=normals[:, k], minlength=hi - lo)
    counts[lo:hi] += np.bincount(local, minlength=hi - lo)


def accumulate_channels(sums: np.ndarray, texel: np.ndarray, values: np.ndarray) -> None:
    """Stage 5 for the maps' channels: add sample values (N, C) into
    channel-major texel sums (C, T), in place, over the block's texel range."""
    if len(texel) == 0:
        return
    lo, hi = int(texel.min()), int(texel.max()) + 1
    local = texel - lo
    for k in range(values.shape[1]):
        sums[k, lo:hi] += np.bincount(local, weights=values[:, k], minlength=hi - lo)


def signed_distance(rays: SampleRays, dist: np.ndarray) -> np.ndarray:
    """(N,) the signed distance from each sample's low-surface point to its
    hit along the ray, from :func:`nearest_hits`' ``dist``: positive outside
    (towards the normal, or the cage)."""
    if rays.two_sided:
        return dist
    return rays.reach - dist


def hit_points(high_corner_points: np.ndarray, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hit points (N, 3) float32 on the high mesh, and the unit geometric
    normals (N, 3) float32 of the triangles hit (their winding's side)."""
    c = high_corner_points[prim]  # (N, 3, 3)
    e1 = c[:, 1] - c[:, 0]
    e2 = c[:, 2] - c[:, 0]
    point = c[:, 0] + np.asarray(u, np.float32)[:, None] * e1 + np.asarray(v, np.float32)[:, None] * e2
    g = geometry.cross(e1, e2)
    g /= np.maximum(np.sqrt(np.einsum("ij,ij->i", g, g)), 1e-30)[:, None]
    return point, g


def hit_scalars(corner_values: np.ndarray, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N,) per-corner values (F, 3) interpolated at hits."""
    c = corner_values[prim]
    u = np.asarray(u, dtype=c.dtype)
    v = np.asarray(v, dtype=c.dtype)
    return c[:, 0] + u * (c[:, 1] - c[:, 0]) + v * (c[:, 2] - c[:, 0])


def fill_sources(hit: np.ndarray, covered: np.ndarray, missed: np.ndarray, padding: int) -> tuple[np.ndarray, np.ndarray]:
    """Stage 6 as an index: for each texel (flat, (T,) int64) the texel whose
    value it takes: texels whose samples all missed the nearest texel that
    hit, then gutter texels within ``padding`` the nearest chart texel, the
    rest themselves. Returns it and the (H, W) mask of padded texels.

    Filling one index image and gathering every channel once costs what one
    fill of one channel costs, however many maps there are."""
    size = hit.shape
    index = np.arange(hit.size, dtype=np.int32).reshape(*size, 1)
    if missed.any():
        index, _ = fill_nearest(index, hit, where=missed)
    index, padded = fill_nearest(index, covered, max_distance=padding)
    return index.reshape(-1).astype(np.int64), padded


def crease_line_map(low: Mesh, size: int, crease_angle: float) -> tuple[np.ndarray, dict]:
    """The ``lines`` map: the low mesh's hard edges (over ``crease_angle``)
    drawn along their UV images, on both sides of each seam, one ``auto``
    edge step wide (:func:`toonbake.conventions.auto_edge_step`), so they
    match the normal map's own lines at every map size. ``(H, W, 1)`` float32
    and its info. For assets whose creases are in the low geometry itself
    (``toonbake shade --line-mask``)."""
    from toonbake.raster import line_mask

    crease = geometry.crease_edges(low.vertices, low.faces, crease_angle)
    face, edge = np.nonzero(crease)
    corners = low.uvs[low.faces]
    segments = np.stack([corners[face, edge], corners[face, (edge + 1) % 3]], axis=1)
    width = auto_edge_step(size, size)
    mask = line_mask(segments, size, size, line_width=width) if len(segments) else np.zeros((size, size), np.float32)
    return mask[..., None], {"crease_angle": float(crease_angle), "width": float(width), "edges": int(len(segments) // 2)}


def high_corner_normals(high: Mesh, crease_angle: float) -> np.ndarray:
    """(F, 3, 3) float32 the high mesh's normals per corner: its file's, else
    computed. float32 halves the memory traffic of the per-hit lookup and is
    as precise as the hits themselves."""
    if high.normals is not None:
        return high.normals.astype(np.float32)[high.faces]
    return geometry.corner_normals(high.vertices, high.faces, crease_angle).astype(np.float32)


def bake(
    high: Mesh, *, low: Mesh | None = None, cage: Mesh | None = None, settings: BakeSettings = BakeSettings(), progress=None, tile: int | None = None, scene=None
) -> BakeResult:
    """Bake the object-space normal map of ``high`` onto ``low`` (or onto
    ``high`` decimated and unwrapped), and the other maps of
    ``settings.maps``. See the module docstring. ``tile``: bake only the
    faces in that UDIM tile (:func:`toonbake.udim.bake_tiles` loops over
    them); ``scene``: a :class:`toonbake.rays.RayScene` of ``high`` already
    built (the tiles share one)."""
    from toonbake.rays import RayScene

    maps = check_settings(settings)
    if "albedo" in maps:
        from toonbake.albedo import require_colour

        require_colour(high, "the high mesh")
    say = progress or (lambda stage: None)
    seconds: dict[str, float] = {}
    size = settings.size
    check_budget(size, settings.samples, high, settings.max_memory, maps)
    diagonal = float(np.linalg.norm(high.vertices.max(axis=0) - high.vertices.min(axis=0)))
    max_distance = settings.max_distance if settings.max_distance is not None else settings.max_distance_fraction * diagonal

    overlap = settings.overlap
    if overlap is None:
        overlap = len(high.faces) >= _OVERLAP_MIN_FACES and sys.platform.startswith("linux")
    t_start = time.perf_counter()
    beside = _Beside(_prepare_and_rasterize, (high, low, settings, tile)) if overlap else None
    try:
        say("uploading the high mesh to Embree")
        if scene is None:
            scene = RayScene(high.vertices, high.faces, threads=settings.threads)
            seconds["scene"] = scene.upload_seconds + scene.commit_seconds
        t0 = time.perf_counter()
        corner_n = high_corner_normals(high, settings.crease_angle)
        seconds["high_normals"] = time.perf_counter() - t0
        high_curvature = None
        if "curvature" in maps:
            # Here, while the low mesh is made beside (it takes longer than
            # the upload on large meshes), not in that process.
            from toonbake.curvature import mean_curvature

            say("computing the high mesh's curvature")
            t0 = time.perf_counter()
            high_curvature = mean_curvature(high.vertices, high.faces).astype(np.float32)[high.faces]
            seconds["curvature"] = time.perf_counter() - t0
        if beside is not None:
            say("simplifying, unwrapping and rasterising the low mesh")
            t0 = time.perf_counter()
            prepared, raster, extras, child_seconds = beside.result()
            beside = None
            seconds["wait_low"] = time.perf_counter() - t0
        else:
            say("preparing and rasterising the low mesh")
            prepared, raster, extras, child_seconds = _prepare_and_rasterize(high, low, settings, tile)
    finally:
        if beside is not None:
            beside.cancel()
    seconds.update(child_seconds)
    if high_curvature is not None:
        extras["curvature"] = high_curvature
    lowmesh = prepared.mesh
    check_overlap(raster, settings, given=not prepared.unwrapped)
    if cage is not None:
        check_cage(lowmesh, cage)
    low_normals = ray_normals(lowmesh)
    sampler = _MapSampler(maps, settings, high, lowmesh, extras, scene, diagonal)
    grouping = None
    if settings.match is not None:
        from toonbake.groups import GroupScenes

        grouping = GroupScenes(high, lowmesh, threads=settings.threads)
        seconds["group_scenes"] = grouping.seconds

    say("casting rays and ambient occlusion rays" if "ao" in maps else "casting rays")
    n_texels = size * size
    sums = np.zeros((n_texels, 3))
    extra_sums = np.zeros((sampler.channels, n_texels))  # channel-major: each channel's adds are contiguous
    hit_count = np.zeros(n_texels, dtype=np.int64)
    low_sums = np.zeros((3, n_texels), np.float32)  # the low normals of the texels' samples
    rays_cast = rejected = wrong_side = missed = seam_missed = 0
    t_setup = t_rays = t_norm = 0.0
    hit_distance = []
    for s in range(0, len(raster.texel), _BLOCK_SAMPLES):
        block = slice(s, s + _BLOCK_SAMPLES)
        t0 = time.perf_counter()
        rays = sample_rays(lowmesh, low_normals, raster.triangle[block], raster.bary[block], max_distance=max_distance, diagonal=diagonal, cage=cage)
        t1 = time.perf_counter()
        if grouping is None:
            hits = scene.intersect(rays.origins, rays.directions, rays.tfar)
        t2 = time.perf_counter()
        if grouping is None:
            chosen = nearest_hits(rays, hits, scene, corner_n, step=_SIDE_STEP * diagonal)
        else:  # each low object's samples against its own high objects
            chosen = grouping.nearest_hits(rays, raster.triangle[block], corner_n, step=_SIDE_STEP * diagonal, chart=raster.chart_samples - s, texel=raster.texel[block])
        prim, u, v, dist, normals = chosen.prim, chosen.u, chosen.v, chosen.distance, chosen.normals
        hit = prim >= 0
        rays_cast += len(rays.origins) + chosen.cast
        rejected += chosen.rejected
        chart = max(0, min(raster.chart_samples - s, len(hit)))  # seam samples may miss: they are not the chart's
        wrong_side += int((chosen.wrong_side < chart).sum())
        missed += int((~hit[:chart]).sum())
        seam_missed += int((~hit[chart:]).sum())
        texel = raster.texel[block][hit]
        accumulate(sums, hit_count, texel, normals)
        accumulate_channels(low_sums, raster.texel[block], rays.normal)
        t3 = time.perf_counter()
        if sampler.channels:
            accumulate_channels(extra_sums, texel, sampler.sample(normals, rays, prim, u, v, dist, hit, raster, block, s))
        t4 = time.perf_counter()
        hit_distance.append(np.abs(dist[hit]))
        t_setup += t1 - t0
        t_rays += t2 - t1 + chosen.seconds
        t_norm += time.perf_counter() - t2 - (t4 - t3) - chosen.seconds
    seconds["ray_setup"] = t_setup
    seconds["rays"] = t_rays
    seconds["normals"] = t_norm
    for name, value in sampler.seconds.items():
        seconds[f"map_{name}"] = value

    samples_total = raster.chart_samples
    if samples_total == 0:
        raise BakeError("the low mesh's UVs cover no texel of the map (UVs outside [0, 1]?)")
    miss_rate = missed / samples_total
    if miss_rate > settings.max_miss and not settings.allow_misses:
        raise BakeError(
            f"{missed} of {samples_total} texel samples ({100 * miss_rate:.2f}%) found no high surface within "
            f"{max_distance:.6g} of the low mesh, more than --max-miss {100 * settings.max_miss:g}%; "
            "raise --max-distance, give a --cage, or pass --allow-misses"
        )

    t0 = time.perf_counter()
    say("padding")
    covered = raster.covered.reshape(-1)
    hit_texel = hit_count > 0
    length = np.linalg.norm(sums, axis=1)
    unit = np.where(hit_texel[:, None], sums / np.maximum(length, 1e-300)[:, None], 0.0)
    texel_missed = covered & ~hit_texel
    # Seam texels that hit hold the surface across the seam; they pad the
    # rest of the gutter as chart texels do.
    seam = np.zeros_like(raster.covered) if raster.seam is None else raster.seam & hit_texel.reshape(size, size)
    known = raster.covered | seam
    # Missed chart texels take the nearest chart texel that hit (a seam
    # texel is another part of the surface), the gutter the nearest known one.
    source, padded = fill_sources(hit_texel.reshape(size, size) & raster.covered, known, texel_missed.reshape(size, size), settings.padding)
    image = unit[source].reshape(size, size, 3)
    reached = known | padded
    # The maps' texel values where charts and padding are, padded by the same fills.
    where = np.flatnonzero(reached.reshape(-1))
    extra_values = sampler.texel_values(extra_sums, hit_count, hit_texel, source[where]) if sampler.channels else {}
    rgba = np.empty((size, size, 4), dtype=np.float32)
    rgba[..., :3] = encode_normals(image)
    rgba[..., 3] = raster.covered
    sample_count = raster.samples_per_texel
    miss_fraction = np.where(
        sample_count > 0, 1.0 - hit_count.reshape(size, size) / np.maximum(sample_count, 1), 0.0
    ).astype(np.float32)
    seconds["padding"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    baked, map_info = sampler.finish(extra_values, where, raster.covered, miss_fraction, extra_sums, hit_count, max_distance)
    if "normals" in maps:
        baked = {"normals": rgba, **baked}
        map_info = {"normals": {}, **map_info}
    if "lines" in maps:
        if tile is not None:  # drawn on the tile's UVs (shifted; other tiles' lines fall off the map)
            from toonbake.udim import tile_offset

            lines_mesh = lowmesh.replace(uvs=lowmesh.uvs - tile_offset(tile))
        baked["lines"], map_info["lines"] = crease_line_map(lowmesh if tile is None else lines_mesh, size, settings.crease_angle)
    baked = {name: baked[name] for name in maps}
    map_info = {name: map_info[name] for name in maps}
    if maps != ("normals",):
        seconds["maps"] = time.perf_counter() - t0
    seconds["bake"] = time.perf_counter() - t_start

    distances = np.concatenate(hit_distance) if hit_distance else np.zeros(0)
    # Covered texels whose final normal (filled ones too) faces into the low
    # surface, against the mean low normal of their samples.
    inside = covered.nonzero()[0]
    backfacing = int((np.einsum("ij,ji->i", image.reshape(-1, 3)[inside], low_sums[:, inside]) < 0).sum())
    stats = {
        "faces": {"high": int(len(high.faces)), "low": int(len(lowmesh.faces))},
        "vertices": {"high": int(len(high.vertices)), "low": int(len(lowmesh.vertices))},
        "texels": {
            "total": int(n_texels),
            "covered": int(covered.sum()),
            "centre_covered": int(raster.centre_covered),
            "missed": int(texel_missed.sum()),
            "padded": int(padded.sum()),
            "seam": int(seam.sum()),
            "backfacing": backfacing,
            "overlap": int(raster.overlap_texels),
        },
        "seam_rings": ring_count(settings),
        "samples": {
            "per_texel": int(settings.samples),
            "total": int(samples_total),
            "missed": int(missed),
            "wrong_side": int(wrong_side),
            "seam": int(len(raster.texel) - samples_total),
            "seam_missed": int(seam_missed),
        },
        "rays": {"cast": int(rays_cast), "missed": int(missed), "per_sample": 1 if cage is not None else 2, "rejected": int(rejected)},
        "distance": {
            "max": float(max_distance),
            "hit_mean": float(distances.mean()) if len(distances) else 0.0,
            "hit_max": float(distances.max()) if len(distances) else 0.0,
        },
        "atlas": {
            "source": "xatlas" if prepared.unwrapped else "input",
            "charts": prepared.charts,
            "texels_per_unit": prepared.texels_per_unit,
            "coverage": float(covered.mean()),
        },
        "normals": {"high": "file" if high.normals is not None else f"computed (crease angle {settings.crease_angle:g} deg)"},
        "maps": list(maps),
        "map_info": map_info,
    }
    if grouping is not None:
        stats["groups"] = grouping.report()
    if "ao" in maps:
        stats["ao"] = {"rays_per_sample": int(settings.ao_rays), "distance": float(sampler.ao_distance), "rays_cast": int(sampler.ao_rays_cast)}
    return BakeResult(
        normals=rgba,
        low=prepared,
        miss_fraction=miss_fraction,
        stats=stats,
        seconds=seconds,
        maps=baked,
        map_info=map_info,
        tangents=extras.get("tangents"),
    )


class _MapSampler:
    """The per-sample values of the maps beyond the normal map, and their
    texel images (stage 5 and 6 for the extra maps). Channels, in order:
    tangent (3), ao (1), curvature (1), height (1), position (3), albedo (4), each only
    when a map needs it (height also serves the distance map)."""

    def __init__(self, maps, settings: BakeSettings, high: Mesh, low: Mesh, extras: dict, scene, diagonal: float):
        self.maps = maps
        self.settings = settings
        self.scene = scene
        self.diagonal = diagonal
        self.seconds: dict[str, float] = {}
        wanted = set(maps) | ({"height"} if "distance" in maps else set())
        self.layout: dict[str, slice] = {}
        k = 0
        for name, width in _CHANNELS.items():
            if name in wanted:
                self.layout[name] = slice(k, k + width)
                k += width
        self.channels = k
        if "tangent" in maps:
            from toonbake.tangent import TangentFrame

            self.frame = TangentFrame(corners=extras["tangent_corners"], normals=low.normals.astype(np.float32), faces=low.faces)
        self.corner_points = high.vertices.astype(np.float32)[high.faces] if ("ao" in maps or "position" in maps) else None
        self.curvature = extras.get("curvature")
        if "albedo" in maps:
            from toonbake.albedo import ColourLookup

            self.albedo = ColourLookup(high)
        self.ao_distance = settings.ao_distance if settings.ao_distance is not None else settings.ao_distance_fraction * diagonal
        self.ao_rays_cast = 0

    def _time(self, name: str, t0: float) -> float:
        t1 = time.perf_counter()
        self.seconds[name] = self.seconds.get(name, 0.0) + t1 - t0
        return t1

    def sample(self, normals, rays, prim, u, v, dist, hit, raster, block, start) -> np.ndarray:
        """(N_hit, channels) float64: the maps' values at the hits (normals
        (N_hit, 3)) of the block of samples ``block`` (a slice starting at
        ``start``), in chunks whose temporaries stay in cache."""
        out = np.empty((len(normals), self.channels))
        hit_index = np.flatnonzero(hit)
        ph, uh, vh = prim[hit], u[hit], v[hit]
        height = signed_distance(rays, dist)[hit] if "height" in self.layout else None
        tri = bary = None
        if "tangent" in self.layout:
            tri, bary = basis_samples(raster, block)
            tri, bary = tri[hit], bary[hit]
        for a in range(0, len(normals), _SAMPLE_CHUNK):
            self._sample_chunk(out, slice(a, a + _SAMPLE_CHUNK), normals, ph, uh, vh, height, tri, bary, start + hit_index)
        return out

    def _sample_chunk(self, out, c, normals, prim, u, v, height, tri, bary, ids) -> None:
        from toonbake import ao as ao_module
        from toonbake.tangent import tangent_space_normals

        lay = self.layout
        t = time.perf_counter()
        points = geometric = None
        if self.corner_points is not None:
            points, geometric = hit_points(self.corner_points, prim[c], u[c], v[c])
        if "tangent" in lay:
            out[c, lay["tangent"]] = tangent_space_normals(self.frame, tri[c], bary[c], normals[c], green=self.settings.green)
            t = self._time("tangent", t)
        if "ao" in lay:
            out[c, lay["ao"].start] = ao_module.occlusion(
                self.scene, points, normals[c], geometric, ids[c], rays=self.settings.ao_rays, distance=self.ao_distance, offset=_AO_OFFSET * self.diagonal
            )
            self.ao_rays_cast += len(ids[c]) * self.settings.ao_rays
            t = self._time("ao", t)
        if "curvature" in lay:
            out[c, lay["curvature"].start] = hit_scalars(self.curvature, prim[c], u[c], v[c])
            t = self._time("curvature", t)
        if "height" in lay:
            out[c, lay["height"].start] = height[c]
            t = self._time("height", t)
        if "position" in lay:
            out[c, lay["position"]] = points
            t = self._time("position", t)
        if "albedo" in lay:
            out[c, lay["albedo"]] = self.albedo.at(prim[c], u[c], v[c])
            t = self._time("albedo", t)

    def texel_values(self, sums: np.ndarray, counts: np.ndarray, hit_texel: np.ndarray, source: np.ndarray) -> dict:
        """Each map's float32 values (n, width) at n texels that take their
        value from the texels ``source`` (n,) (stage 6): means of the
        channel-major sums (channels, T), the tangent-space normal
        renormalised, 0 where nothing hit."""
        hit = hit_texel[source]
        scale = np.where(hit, 1.0 / np.maximum(counts[source], 1), 0.0).astype(np.float32)
        values = {}
        for name, sl in self.layout.items():
            part = np.empty((len(source), sl.stop - sl.start), np.float32)
            for j, k in enumerate(range(sl.start, sl.stop)):
                part[:, j] = sums[k][source]
            if name == "tangent":
                length = np.sqrt(np.einsum("ij,ij->i", part, part))
                part *= np.where(hit, 1.0 / np.maximum(length, 1e-30), 0.0).astype(np.float32)[:, None]
            else:
                part *= scale[:, None]
            values[name] = part
        return values

    def finish(self, values: dict, where: np.ndarray, covered: np.ndarray, miss_fraction, sums, counts, max_distance):
        """The maps' float32 images (what the EXRs hold) and their info, from
        :meth:`texel_values` at the texels ``where`` (flat indices of the
        charts and their padding); ``covered`` (H, W) the charts."""
        from toonbake import curvature as curvature_module

        size = covered.shape[0]
        texels = size * size
        out, info = {}, {}
        alpha = covered.reshape(-1).astype(np.float32)
        flat_covered = covered.reshape(-1)
        if "tangent" in values:
            t = np.empty((texels, 4), np.float32)
            t[:, :3] = (0.5, 0.5, 1.0)  # flat beyond the padding, as tangent-space maps are cleared
            t[where, :3] = values["tangent"] * np.float32(0.5) + np.float32(0.5)
            t[:, 3] = alpha
            out["tangent"] = t.reshape(size, size, 4)
            info["tangent"] = {"basis": "MikkTSpace", "green": self.settings.green}
        if "ao" in values:
            a = np.ones(texels, np.float32)
            a[where] = values["ao"][:, 0]
            out["ao"] = a.reshape(size, size, 1)
            info["ao"] = {"rays": int(self.settings.ao_rays), "distance": float(self.ao_distance)}
        if "curvature" in values:
            h = np.zeros(texels, np.float32)
            h[where] = values["curvature"][:, 0]
            radius = self.settings.curvature_radius
            if radius is None and self.settings.curvature_radius_fraction is not None:
                radius = self.settings.curvature_radius_fraction * self.diagonal
            automatic = radius is None
            if automatic:
                radius = curvature_module.auto_radius(h[flat_covered], fallback=self.diagonal)
            out["curvature"] = curvature_module.encode(h, radius).reshape(size, size, 1)
            info["curvature"] = {"radius": float(radius), "radius_source": "auto (99th percentile of |H|)" if automatic else "option", "method": "cotangent Laplace-Beltrami, mixed Voronoi areas"}
        if "height" in values and "height" in self.maps:
            h = np.zeros(texels, np.float32)
            h[where] = values["height"][:, 0]
            inside = h[flat_covered]
            lo = float(inside.min()) if len(inside) else 0.0
            hi = float(inside.max()) if len(inside) else 0.0
            scale = max(abs(lo), abs(hi)) or float(max_distance)
            out["height"] = h.reshape(size, size, 1)
            info["height"] = {"min": lo, "max": hi, "scale": scale, "units": "mesh"}
        if "position" in values:
            p = np.zeros((texels, 4), np.float32)
            p[where, :3] = values["position"]
            p[:, 3] = alpha
            out["position"] = p.reshape(size, size, 4)
            info["position"] = {}
        if "albedo" in values:
            # Padded like the other maps; beyond the padding, transparent black.
            a = np.zeros((texels, 4), np.float32)
            a[where] = values["albedo"]
            out["albedo"] = a.reshape(size, size, 4)
            info["albedo"] = {"source": self.albedo.source}
        if "misses" in self.maps:
            out["misses"] = np.where(covered, miss_fraction, 0.0).astype(np.float32)[..., None]
            info["misses"] = {"texels_missed": int((covered & (miss_fraction >= 1)).sum())}
        if "distance" in self.maps:
            hit_texel = (counts > 0).reshape(size, size)
            mean = (sums[self.layout["height"].start] / np.maximum(counts, 1)).reshape(size, size)
            d = np.where(hit_texel, mean / max_distance, 0.0)
            out["distance"] = d.astype(np.float32)[..., None]
            info["distance"] = {"search_distance": float(max_distance), "max_abs": float(np.abs(d[hit_texel]).max()) if hit_texel.any() else 0.0}
        return out, info


def settings_dict(settings: BakeSettings) -> dict:
    """The settings as recorded in the report (threads and overlap do not
    change the result, so they are left out)."""
    d = asdict(settings)
    d.pop("threads")
    d.pop("overlap")
    if d["match"] is None:  # reports of bakes without it stay as they were
        d.pop("match")
    if d["decimator"] == BakeSettings.decimator:  # likewise
        d.pop("decimator")
    return d
