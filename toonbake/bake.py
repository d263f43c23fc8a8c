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

More maps come from the same samples and hits (``BakeSettings.maps``): each
is one object of :mod:`toonbake.maps`'s registry, which says what it needs
(the hits' points, a tangent basis, its own rays, data of the high or the
low mesh), what it adds per sample to the texel sums of stage 5 (all are
padded by the one fill of stage 6), and how its image is made.

For large high meshes the low-mesh preparation and rasterisation (and the
low mesh's tangents, when asked for) run beside the high mesh's Embree
upload and what the bake needs of the high mesh alone (its normals, and its
curvature when asked for): on a thread when a low mesh with UVs is given
(rasterising is compiled code without the GIL), in a forked process when
the low mesh is decimated or unwrapped (fast-simplification and xatlas
hold the GIL). Kernels that run in a forked process are serial ones:
GNU OpenMP, behind numba's parallel loops, is not safe across a fork.
"""

from __future__ import annotations

import inspect
import math
import mmap
import multiprocessing
import os
import pickle
import signal
import sys
import tempfile
import time
import traceback
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from toonbake import geometry, jit, kernels
from toonbake.conventions import auto_edge_step, seam_rings
from toonbake.dilate import nearest_known
from toonbake.errors import BakeError, BudgetError, MeshError, OptionError
from toonbake.maps import AO_OFFSET, MAPS, BakeInputs, Hits, Texels, check_options, parse_maps, sampled
from toonbake.meshio import Mesh
from toonbake.raster import join_seams, rasterize, rasterize_seams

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
_AO_OFFSET = AO_OFFSET  # the AO map's (toonbake.maps), for the benches that cast AO rays themselves
#: Samples per pass of the maps' per-sample work (temporaries stay in cache).
_SAMPLE_CHUNK = 1 << 16


@dataclass(frozen=True)
class BakeSettings:
    """Every option of a bake (frozen; change one with :func:`dataclasses.replace`).

    Distances are in mesh units; a ``*_fraction`` is of the high mesh's
    bounding-box diagonal and applies when its length is None.

    Parameters
    ----------
    size : int
        Map width and height in texels.
    samples : int
        Samples per texel (a square number gives a regular grid; see
        :func:`toonbake.raster.rasterize`).
    padding : int
        Gutter texels filled around each chart from its nearest texel.
    max_distance, max_distance_fraction : float or None, float
        How far from the low surface the high one is searched, both ways.
    max_miss : float
        Largest share of chart samples that may find no high surface.
    allow_misses : bool
        Bake anyway when more miss (they take the nearest hit's value).
    allow_overlap : bool
        Bake overlapping UVs (the face first in the mesh wins) instead of failing.
    faces, ratio : int or None, float or None
        Decimation target when no low mesh is given: a face count or a
        fraction of the high mesh's faces (default: :func:`default_face_count`).
    crease_angle : float
        Degrees: sharper edges of a mesh without normals keep hard normals.
    charts : str or float
        A :data:`toonbake.unwrap.CHART_PRESETS` name (default "auto": xatlas's
        charts merged to about half), or xatlas's max_cost.
    threads : int or None
        Embree threads (None: every core). Does not change the result.
    max_memory : int
        Bytes: a bake estimated to need more (:func:`estimate_bytes`) fails.
    overlap : bool or None
        Prepare the low mesh beside the high mesh's upload, on a thread or
        in a forked process (see the module notes; None: when the high mesh
        is large). Does not change the result.
    maps : tuple of str
        The maps to bake, names of :data:`toonbake.maps.MAPS`.
    green : {"up", "down"}
        Tangent map: OpenGL (Y up) or DirectX (Y down) green channel.
    ao_rays : int
        Ambient occlusion rays per sample.
    ao_distance, ao_distance_fraction : float or None, float
        How far an occluder is looked for.
    curvature_radius, curvature_radius_fraction : float or None
        Radius of curvature that maps to 0 and 1; both None: automatic (the
        99th percentile of ``|H|``).
    seam_rings : int or None
        Rings of seam-aware gutter (None: :func:`toonbake.conventions.seam_rings`
        of the size), never more than ``padding``.
    match : {"names"} or None
        ``"names"``: rays of each low object hit only the high objects of
        the same name (:mod:`toonbake.groups`).

    Examples
    --------
    >>> from toonbake.bake import BakeSettings
    >>> settings = BakeSettings(size=64, maps=("normals", "ao"), ao_rays=16)
    >>> settings.size, settings.samples, settings.maps
    (64, 1, ('normals', 'ao'))
    """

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
    charts: str | float = "auto"  # toonbake.unwrap.CHART_PRESETS name, or xatlas max_cost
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
    split: str | None = (
        None  # "objects" (no low mesh): each object of high decimated, unwrapped and baked on its own (toonbake.groups)
    )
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
    stats : the report's statistics, ``statistics.to_dict()``
    seconds : stage -> seconds (:class:`Stopwatch`)
    tangents : (V, 4) float64 MikkTSpace tangents (xyz, sign) of ``low.mesh``'s
        vertices when the tangent map was baked, else None
    statistics : the same statistics, typed (:class:`BakeStats`)
    """

    normals: np.ndarray
    low: LowMesh
    miss_fraction: np.ndarray
    stats: dict
    seconds: dict = field(default_factory=dict)
    maps: dict = field(default_factory=dict)
    map_info: dict = field(default_factory=dict)
    tangents: np.ndarray | None = None
    statistics: BakeStats | None = None


class Stopwatch:
    """Seconds per stage, summed over each time the stage runs::

        watch = Stopwatch()
        with watch("raster"):
            ...
        watch.seconds  # {"raster": 0.12}

    A stage's entry is made when it first ends (stages nested in another
    come before it), so the report lists stages in the order they finish.
    """

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._mark = 0.0

    @contextmanager
    def __call__(self, name: str | None):
        """Time the block as ``name`` (None: not recorded)."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            if name is not None:
                self.add(name, time.perf_counter() - t0)

    def add(self, name: str, seconds: float) -> None:
        """Add ``seconds`` measured elsewhere (e.g. by Embree's upload) to ``name``."""
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    def update(self, seconds: dict) -> None:
        """Add another watch's (e.g. a forked process's) seconds."""
        for name, value in seconds.items():
            self.add(name, value)

    def mark(self) -> None:
        """Start a run of :meth:`lap`."""
        self._mark = time.perf_counter()

    def lap(self, name: str) -> None:
        """The time since the last :meth:`mark` or lap goes to ``name``
        (consecutive steps timed without a gap between them)."""
        now = time.perf_counter()
        self.add(name, now - self._mark)
        self._mark = now


@dataclass(frozen=True)
class TexelStats:
    total: int
    covered: int
    centre_covered: int
    missed: int  # chart texels whose samples all missed
    padded: int
    seam: int  # seam-aware gutter texels that hit
    backfacing: int  # covered texels whose normal faces into the low surface
    overlap: int  # chart texels under more than one face


@dataclass(frozen=True)
class SampleStats:
    per_texel: int
    total: int  # chart samples
    missed: int
    wrong_side: int  # chart samples that found only the back of the high surface
    seam: int  # seam-aware gutter samples
    seam_missed: int


@dataclass(frozen=True)
class RayStats:
    cast: int
    missed: int
    per_sample: int
    rejected: int  # wrong-side hits passed over


@dataclass(frozen=True)
class DistanceStats:
    max: float  # the search distance
    hit_mean: float
    hit_max: float


@dataclass(frozen=True)
class AtlasStats:
    source: str  # "xatlas" or "input"
    charts: int | None
    texels_per_unit: float | None
    coverage: float


@dataclass(frozen=True)
class BakeStats:
    """What a bake did, as its report (``NAME.bake.json``) records it;
    :meth:`to_dict` gives the report's entries."""

    faces: dict  # {"high", "low"}
    vertices: dict  # {"high", "low"}
    texels: TexelStats
    seam_rings: int
    samples: SampleStats
    rays: RayStats
    distance: DistanceStats
    atlas: AtlasStats
    high_normals: str  # "file", or how they were computed
    maps: tuple
    map_info: dict
    groups: dict | None = None  # bake groups (toonbake.groups), with --match
    sections: dict = field(default_factory=dict)  # the maps' own (toonbake.maps.Map.report)

    def to_dict(self) -> dict:
        d = {
            "faces": dict(self.faces),
            "vertices": dict(self.vertices),
            "texels": asdict(self.texels),
            "seam_rings": self.seam_rings,
            "samples": asdict(self.samples),
            "rays": asdict(self.rays),
            "distance": asdict(self.distance),
            "atlas": asdict(self.atlas),
            "normals": {"high": self.high_normals},
            "maps": list(self.maps),
            "map_info": self.map_info,
        }
        if self.groups is not None:
            d["groups"] = self.groups
        d.update(self.sections)
        return d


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
        n, option = settings.faces, "faces"
    elif settings.ratio is not None:
        n, option = int(round(high_faces * settings.ratio)), "ratio"
    else:
        n, option = default_face_count(high_faces), None
        if n >= high_faces:
            n = high_faces // 4
    if option and n >= high_faces:
        raise OptionError(
            option,
            f"asks for {n} faces, but the high mesh has only {high_faces}; pass --low to bake onto a mesh of your own",
        )
    if n < 4:
        raise OptionError(option or "faces", f"a low mesh of {n} faces is too small (the high mesh has {high_faces})")
    return n


#: A bake's working memory beyond the arrays :func:`estimate_bytes` counts:
#: the compiled kernels loaded, their thread pool, Embree's builder, the
#: per-thread allocator arenas. The memory test's 1024^2 bake peaks at
#: ~150 MB in all (its arrays' estimate: 330 MB) but once reached 470 MB
#: on a busy machine (a fresh CI clone, not reproduced since).
_RUNTIME_BYTES = 256 << 20


def estimate_bytes(size: int, samples: int, high_faces: int, high_vertices: int, maps=("normals",)) -> int:
    """An upper estimate of the bake's peak memory (this process and the
    forked low-mesh process together), before allocating any of it: the
    high mesh's part, which lives through the bake, and the largest of the
    stages' peaks, from the arrays each holds at once (bytes per texel T
    and per sample, at most ``samples`` a texel, chart and seam together)."""
    texels = size * size
    n_samples = texels * samples
    # A sample: texel (int64), triangle (int32), barycentrics (3 float32),
    # sub-sample id (int16); one of the seam-aware gutter also its chart
    # face's basis (int32 + 3 float32): bounded as if every sample were one.
    sample = 8 + 4 + 12 + 2 + 16
    # Rasterising (in the forked process): the chart samples beside their
    # join with the seam samples, the seam pass's int32 label, point and
    # owner maps, and the masks (covered, ring, seam and their temporaries).
    raster = n_samples * (sample + 26) + texels * (3 * 4 + 6)
    # The hand-back: the samples in the shared-memory file and read back.
    handback = 2 * n_samples * sample + 2 * texels
    # Tracing: the samples, the normal map accumulating (RGBA float32),
    # samples (float32) and hits (at most 4 bytes) per texel, the masks, a
    # block of rays in flight; texels of several samples also float64 sums.
    block = _BLOCK_SAMPLES * 2 * 120
    per_texel = 16 + 4 + 4 + 2
    if samples > 1:
        per_texel += 24 + 12 + 8  # sums, low-normal sums, the texel's index
    kinds = [MAPS[m] for m in maps if m in MAPS]
    extra = sum(m.channels for m in kinds)
    if extra:
        # Per channel: texel sums (float64), the padded values, the float32
        # map and its copies; per sample in a block: its values in flight.
        per_texel += extra * (8 + 8 + 8 + 4) + 16
        block += _BLOCK_SAMPLES * extra * 16
    if len(kinds) > 1:
        per_texel += 8  # the chart and padded texels' indices, for the other maps
    trace = n_samples * sample + texels * per_texel + block
    # Padding: the same texel arrays, the fill's masks and its int32 column
    # and row maps (the samples are freed); writing needs less again.
    pad = texels * (per_texel + 4 + 4 + 6)
    high = high_faces * (72 + 24 + 48) + high_vertices * (24 + 16 + 24)
    if any("points" in m.needs for m in kinds):
        high += high_faces * 36  # float32 corner positions
    high += sum(m.high_bytes(high_faces, high_vertices) for m in kinds)
    return int(high + max(raster, handback, trace, pad) + _RUNTIME_BYTES)


def check_settings(settings: BakeSettings) -> tuple[str, ...]:
    """The maps to bake; OptionError for a bad map list or map option
    (every map's options are checked, asked for or not)."""
    maps = parse_maps(settings.maps)
    check_options(settings)
    if settings.split not in (None, "objects"):
        raise OptionError("split", f"must be objects, not {settings.split!r}")
    if settings.split is not None and settings.match is not None:
        raise OptionError(
            "split", "pairs HIGH's objects with their own decimated copies; it does not combine with --match"
        )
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


def chart_gutter(settings: BakeSettings) -> int:
    """Texels between charts in an unwrap for this bake."""
    # A gutter of padding/4 texels between charts (at least 1): the dilation
    # fills gutters from both sides, and wider gutters would cost coverage;
    # but wide enough that the auto edge step's taps on either side of a
    # gutter read their own chart's seam ring (a gutter texel belongs to the
    # nearer chart), not the other chart's.
    step = int(np.ceil(auto_edge_step(settings.size, settings.size))) if ring_count(settings) else 0
    return max(1, settings.padding // 4, 2 * step)


def prepare_low(high: Mesh, low: Mesh | None, settings: BakeSettings) -> LowMesh:
    """Stage 1: the low mesh, with UVs and ray-direction normals."""
    from toonbake.simplify import decimate
    from toonbake.unwrap import unwrap

    if low is not None and low.uvs is not None:
        return LowMesh(mesh=low.replace(normals=ray_normals(low)), unwrapped=False)
    if low is None and settings.split == "objects":
        from toonbake.groups import split_low

        return split_low(high, settings)
    if low is not None:
        # Unwrap the given mesh as it is: copies of a vertex (hard edges in
        # its file) are seams for xatlas, and keep their own normals.
        vertices, faces, normals = low.vertices, low.faces, ray_normals(low)
    else:
        vertices, faces = decimate(
            high.vertices, high.faces, target_faces(len(high.faces), settings), decimator=settings.decimator
        )
        normals = geometry.vertex_normals(vertices, faces)
    uw = unwrap(
        vertices,
        faces,
        resolution=settings.size,
        padding=chart_gutter(settings),
        crease_angle=settings.crease_angle,
        charts=settings.charts,
    )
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
        raise MeshError(
            f"--cage: has {len(cage.faces)} faces, the low mesh {len(low.faces)}; it must be a copy of the low mesh with moved vertices"
        )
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
    raster = rasterize(
        uvs[low.faces],
        settings.size,
        settings.size,
        samples=settings.samples,
        border=geometry.boundary_edges(low.faces),
        first_wins=settings.allow_overlap,
    )
    t1 = time.perf_counter()
    rings = ring_count(settings)
    if rings:
        seams = rasterize_seams(
            low.vertices,
            low.faces,
            uvs,
            raster,
            rings=rings,
            samples=settings.samples,
            crease_angle=settings.crease_angle,
        )
        parts = [raster, seams]
        del raster, seams  # join_seams frees each chart sample array as it joins it
        raster = join_seams(parts)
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
    """Stages 1-2, and the maps' data of the low mesh
    (:meth:`toonbake.maps.Map.prepare_low`: the tangent map's tangents).
    Returns ``(prepared, raster, extras, seconds)``."""
    watch = Stopwatch()
    with watch("low"):
        prepared = prepare_low(high, low, settings)
    mesh = prepared.mesh
    seconds = {}
    raster = texel_samples(mesh, settings, seconds, tile=tile)
    watch.update(seconds)
    extras = {}
    for name in parse_maps(settings.maps):
        mesh, data = MAPS[name].prepare_low(mesh, watch)
        if data is not None:
            extras[name] = data
    if mesh is not prepared.mesh:  # copies of vertices, faces in their order: the raster stays valid
        prepared = LowMesh(
            mesh=mesh, unwrapped=prepared.unwrapped, charts=prepared.charts, texels_per_unit=prepared.texels_per_unit
        )
    return prepared, raster, extras, watch.seconds


def start_low(load, settings: BakeSettings):
    """Stages 1-2 of a bake onto a given low mesh, started now in a forked
    process, so that they run on the second core while the caller loads
    the high mesh (the import and the parse are one-core work): ``load()``
    reads the low mesh there (the same arrays the caller's own load gives).
    Pass the handle to :func:`bake` as ``started`` (an untiled bake with
    these ``settings``), or call its ``cancel()``; None where processes
    are not forked (not Linux)."""
    if not sys.platform.startswith("linux"):
        return None
    return _Beside(_load_and_rasterize, (load, settings))


def _load_and_rasterize(load, settings):
    t0 = time.perf_counter()
    low = load()
    prepared, raster, extras, seconds = _prepare_and_rasterize(None, low, settings)
    seconds["low_beside"] = time.perf_counter() - t0  # the whole of the child's work, load included
    return prepared, raster, extras, seconds


def _child_main(conn, fn, args, spill=None):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent ends us on Ctrl-C
    try:
        conn.send(("ok", _spilled(fn(*args), spill)))
    except BaseException as exc:  # report everything, the parent re-raises
        try:
            conn.send(("error", exc))
        except Exception:
            conn.send(("error", RuntimeError("".join(traceback.format_exception(exc)))))
    finally:
        conn.close()
        os._exit(0)


def _spilled(value, spill):
    """``value`` pickled with its arrays' bytes out of band (pickle protocol
    5) in the shared-memory file ``spill``: a pipe moves the raster's
    hundreds of MB at a few hundred MB/s through 64 KiB writes, a tmpfs
    file at memory speed, and the parent maps it instead of copying. Each
    buffer starts on a page of its own, so each is mapped on its own."""
    if spill is None:
        return value
    buffers = []
    data = pickle.dumps(value, protocol=5, buffer_callback=buffers.append)
    sizes = []
    with os.fdopen(os.dup(spill.fileno()), "wb") as fh:
        offset = 0
        for b in buffers:
            raw = b.raw()
            fh.write(raw)
            sizes.append(raw.nbytes)
            offset += raw.nbytes
            pad = -offset % mmap.ALLOCATIONGRANULARITY
            if pad:
                fh.seek(pad, os.SEEK_CUR)
                offset += pad
        fh.truncate(offset)
    return _Spilled(data, sizes)


@dataclass(frozen=True)
class _Spilled:
    data: bytes
    sizes: list

    def load(self, spill):
        """The value, each array over a private (copy-on-write) map of its
        own pages of the file: no copy (the raster at 2048^2 is ~100 MB,
        0.15 s to read back), written pages are copied as written, and
        each array's pages go when it is freed (the file is unlinked: its
        pages live as long as a map of them)."""
        buffers = []
        offset = 0
        fd = spill.fileno()
        for size in self.sizes:
            if size:
                buffers.append(memoryview(mmap.mmap(fd, size, offset=offset, access=mmap.ACCESS_COPY)))
            else:
                buffers.append(memoryview(bytearray()))
            offset += size + (-(offset + size) % mmap.ALLOCATIONGRANULARITY)
        return pickle.loads(self.data, buffers=buffers)


class _Alongside:
    """Run ``fn(*args)`` on a thread of this process while the caller works on."""

    def __init__(self, fn, args):
        from concurrent.futures import ThreadPoolExecutor

        self._pool = ThreadPoolExecutor(max_workers=1)
        self._future = self._pool.submit(fn, *args)

    def result(self):
        try:
            return self._future.result()
        finally:
            self._pool.shutdown(wait=True)

    def cancel(self):
        self._future.cancel()
        self._pool.shutdown(wait=True)


class _Beside:
    """Run ``fn(*args)`` in a forked child while the caller works on."""

    def __init__(self, fn, args):
        ctx = multiprocessing.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)
        try:  # the result's arrays come back through shared memory, where there is some
            self._spill = tempfile.TemporaryFile(dir="/dev/shm") if os.path.isdir("/dev/shm") else None
        except OSError:
            self._spill = None
        self._proc = ctx.Process(target=_child_main, args=(send, fn, args, self._spill), daemon=True)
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
            self._close()
            raise value
        if isinstance(value, _Spilled):
            value = value.load(self._spill)
        self._close()
        return value

    def _close(self):
        if self._spill is not None:
            self._spill.close()  # the maps stay valid; the file goes with the last
            self._spill = None

    def cancel(self):
        if self._proc.is_alive():
            self._proc.kill()
        self._proc.join()
        self._close()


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


def sample_rays(
    low: Mesh,
    low_normals: np.ndarray,
    tri: np.ndarray,
    bary: np.ndarray,
    *,
    max_distance: float,
    diagonal: float,
    cage: Mesh | None = None,
) -> SampleRays:
    """Stage 3a: the search rays of samples (triangle ``tri`` (N,), ``bary`` (N, 3)).

    Computed in float32, the precision Embree works in (positions to ~1e-7 of
    the mesh's size), so nothing is converted again on the way to the rays.
    """
    b = np.ascontiguousarray(bary, dtype=np.float32)
    tri = np.ascontiguousarray(tri)
    n = len(tri)
    point = np.empty((n, 3), np.float32)
    normal = np.empty((n, 3), np.float32)
    length = np.empty(n, np.float32)
    kernels.corner_points_normals(
        low.vertices.astype(np.float32), low_normals.astype(np.float32), low.faces, tri, b, point, normal, length
    )
    bad = length < 1e-12
    if bad.any():  # normals cancelling out: fall back to the face normal
        fn = geometry.face_normals(low.vertices, low.faces[tri[bad]]).astype(np.float32)
        normal[bad] = fn
        length[bad] = np.linalg.norm(fn, axis=1)
    if cage is not None:
        normal /= np.maximum(length, 1e-30)[:, None]
        start = _corner_sum(cage.vertices.astype(np.float32), cage.faces[tri], b)
        span = point - start
        reach = np.linalg.norm(span, axis=1)
        direction = np.where((reach > 1e-12 * diagonal)[:, None], span / np.maximum(reach, 1e-30)[:, None], -normal)
        return SampleRays(
            start,
            direction,
            (reach + max_distance).astype(np.float32),
            two_sided=False,
            offset=0.0,
            normal=normal,
            reach=reach,
        )
    eps = np.float32(_ORIGIN_OFFSET * diagonal)
    origins = np.empty((2 * n, 3), dtype=np.float32)
    directions = np.empty((2 * n, 3), dtype=np.float32)
    kernels.two_sided_rays(point, normal, length, eps, origins, directions)
    return SampleRays(
        origins,
        directions,
        np.full(2 * n, max_distance + eps, dtype=np.float32),
        two_sided=True,
        offset=float(eps),
        normal=directions[:n],
    )


def nearest_hits(
    rays: SampleRays, hits, scene, corner_normals: np.ndarray, *, step: float, rounds: int = _SIDE_ROUNDS
) -> SampleHits:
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
    # Nearest first (ties go outside); most samples stop there.
    if k == 2:
        ray = np.empty(n, np.int64)
        prim, dist = np.empty(n, hits.prim.dtype), np.empty(n, hits.t.dtype)
        u, v = np.empty(n, hits.u.dtype), np.empty(n, hits.v.dtype)
        kernels.nearest_of_two(hits.t, hits.prim, hits.u, hits.v, ray, prim, u, v, dist)
    else:
        ray = np.arange(n)
        prim, u, v, dist = hits.prim.copy(), hits.u.copy(), hits.v.copy(), hits.t.copy()
    hit = prim >= 0
    hit_index = np.flatnonzero(hit)
    normals = hit_normals(corner_normals, prim, u, v, index=hit_index)
    facing = np.empty(len(hit_index), np.bool_)
    kernels.facing(normals, rays.normal, hit_index, facing)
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
                more = scene.intersect(
                    rays.origins[rg] + rays.directions[rg] * start[go, None].astype(np.float32),
                    rays.directions[rg],
                    limit[go],
                )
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
        prim[take], u[take], v[take], dist[take] = (
            cp[jr, m[right]],
            cu[jr, m[right]],
            cv[jr, m[right]],
            ct[jr, m[right]],
        )
        ray[take] = cr[jr, m[right]]
        where = np.searchsorted(np.flatnonzero(hit), take)
        normals[where] = cn[jr, m[right]]
    if k == 2:
        kernels.side_distances(ray, n, dist.dtype.type(rays.offset), dist)
    return SampleHits(prim, u, v, dist, normals, cast=cast, rejected=rejected, wrong_side=wrong_side, seconds=seconds)


def hit_normals(
    high_corner_normals: np.ndarray, prim: np.ndarray, u: np.ndarray, v: np.ndarray, *, index: np.ndarray | None = None
) -> np.ndarray:
    """Stage 4: (N, 3) float32 unit normals of the high mesh at hits
    (``prim >= 0``; ``u``, ``v`` Embree's barycentrics), or at the hits
    ``index`` of those arrays (the same as gathering them first)."""
    dtype = high_corner_normals.dtype
    if index is not None:
        index = np.asarray(index, dtype=np.int64)
        if np.asarray(u).dtype == dtype and np.asarray(v).dtype == dtype:
            out = np.empty((len(index), 3), dtype)
            kernels.interpolate_unit_at(high_corner_normals, prim, u, v, index, dtype.type(1e-30), out)
            return out
        prim, u, v = prim[index], u[index], v[index]
    out = np.empty((len(prim), 3), dtype)
    kernels.interpolate_unit(
        high_corner_normals, np.asarray(prim), np.asarray(u, dtype), np.asarray(v, dtype), dtype.type(1e-30), out
    )
    return out


def accumulate(sums: np.ndarray, counts: np.ndarray, texel: np.ndarray, normals: np.ndarray) -> None:
    """Stage 5: add sample normals (N, 3) (or any (N, C) values) into
    per-texel ``sums`` (T, C) and ``counts`` (T,), in place. Only the block's
    texel range is touched (the rasteriser emits chart samples in texel
    order, then the seam samples, also in order), so blocks cost what they
    hold (a block straddling the two spans the map once)."""
    if len(texel) == 0:
        return
    kernels.add_rows(sums, counts, np.asarray(texel), np.asarray(normals))


def accumulate_channels(sums: np.ndarray, texel: np.ndarray, values: np.ndarray) -> None:
    """Stage 5 for the maps' channels: add sample values (N, C) into
    channel-major texel sums (C, T), in place, over the block's texel range."""
    if len(texel) == 0:
        return
    kernels.add_channels(sums, np.asarray(texel), np.asarray(values))


def signed_distance(rays: SampleRays, dist: np.ndarray) -> np.ndarray:
    """(N,) the signed distance from each sample's low-surface point to its
    hit along the ray, from :func:`nearest_hits`' ``dist``: positive outside
    (towards the normal, or the cage)."""
    if rays.two_sided:
        return dist
    return rays.reach - dist


def hit_points(
    high_corner_points: np.ndarray, prim: np.ndarray, u: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Hit points (N, 3) float32 on the high mesh, and the unit geometric
    normals (N, 3) float32 of the triangles hit (their winding's side)."""
    point = np.empty((len(prim), 3), np.float32)
    g = np.empty((len(prim), 3), np.float32)
    kernels.interpolate_points(
        np.asarray(high_corner_points, np.float32), np.asarray(prim), np.asarray(u), np.asarray(v), point, g
    )
    return point, g


def hit_scalars(corner_values: np.ndarray, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N,) per-corner values (F, 3) interpolated at hits."""
    dtype = corner_values.dtype
    out = np.empty(len(prim), dtype)
    kernels.interpolate_scalars(corner_values, np.asarray(prim), np.asarray(u, dtype), np.asarray(v, dtype), out)
    return out


def fill_sources(
    hit: np.ndarray, covered: np.ndarray, missed: np.ndarray, padding: int
) -> tuple[np.ndarray, np.ndarray]:
    """Stage 6 as an index: for each texel (flat, (T,) int64) the texel whose
    value it takes: texels whose samples all missed the nearest texel that
    hit, then gutter texels within ``padding`` the nearest chart texel, the
    rest themselves. Returns it and the (H, W) mask of padded texels.

    Filling one index image and gathering every channel once costs what one
    fill of one channel costs, however many maps there are."""
    index = np.arange(hit.size, dtype=np.int64)
    if missed.any():
        nearest, filled = nearest_known(hit, missed & ~hit)
        index[filled.reshape(-1)] = nearest
    nearest, padded = nearest_known(covered, ~covered, padding)
    index[padded.reshape(-1)] = index[nearest]
    return index, padded


def fill_pairs(
    hit: np.ndarray, covered: np.ndarray, missed: np.ndarray, padding: int, own=None
) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    """:func:`fill_sources` as pairs, where the index is not the texel
    itself: ``(targets (n,) int64, sources (n,) int64, m, padded (H, W))``,
    the first ``m`` targets the missed texels (filled from the nearest texel
    that hit), then the gutter texels within ``padding`` (from the nearest
    ``covered`` texel's source). No source is itself a target.
    ``own``: ``(targets, sources)`` flat, seam-ring texels and the nearest
    texel of their own chart (:func:`toonbake.raster.own_chart_fill`): such
    a target takes that one (when it is ``covered``), not the nearest of
    any chart.
    Costs what the fills hold, not a whole-map index (:func:`fill_sources`'s
    is 8 bytes a texel)."""
    empty = np.zeros(0, np.int64)
    t1, s1 = empty, empty
    if missed.any():
        s1, filled = nearest_known(hit, missed & ~hit)
        t1 = np.flatnonzero(filled)  # row-major, the order of nearest_known's indices
        del filled
    s2, padded = nearest_known(covered, ~covered, padding)
    t2 = np.flatnonzero(padded)
    if own is not None and len(own[0]) and len(t2):
        ot, os_ = own
        pos = np.minimum(np.searchsorted(t2, ot), len(t2) - 1)
        ok = (t2[pos] == ot) & covered.reshape(-1)[os_]
        s2[pos[ok]] = os_[ok]
    if len(t1) and len(s2):  # a gutter texel nearest a filled one takes that one's source
        pos = np.minimum(np.searchsorted(t1, s2), len(t1) - 1)
        s2 = np.where(t1[pos] == s2, s1[pos], s2)
    return np.concatenate([t1, t2]), np.concatenate([s1, s2]), len(t1), padded


def high_corner_normals(high: Mesh, crease_angle: float) -> np.ndarray:
    """(F, 3, 3) float32 the high mesh's normals per corner: its file's, else
    computed. float32 halves the memory traffic of the per-hit lookup and is
    as precise as the hits themselves."""
    if high.normals is not None:
        return high.normals.astype(np.float32)[high.faces]
    smooth = _smooth_high_normals(high, crease_angle)
    if smooth is not None:
        return smooth
    return geometry.corner_normals(high.vertices, high.faces, crease_angle).astype(np.float32)


def _smooth_high_normals(high: Mesh, crease_angle: float) -> np.ndarray | None:
    """:func:`high_corner_normals` of a mesh without normals in one compiled
    call that holds no GIL (:func:`toonbake.kernels.welded_smooth_normals`),
    or None where it has a crease corner (or a weld hash collision): then
    the numpy path splits them."""
    faces = np.ascontiguousarray(high.faces, dtype=np.int64)
    out = np.empty((len(faces), 3, 3), np.float32)
    half = np.cos(np.radians(crease_angle) / 2.0) if crease_angle < 180.0 else -np.inf
    vertices = np.ascontiguousarray(high.vertices, dtype=np.float64)
    return out if kernels.welded_smooth_normals(vertices, faces, half, out) == 0 else None


def stage_reporter(progress):
    """``say(stage, done=None, total=None)`` over a ``progress`` callback:
    every call goes to one that takes ``done`` and ``total`` (or
    ``**kwargs``); one of the older form, ``progress(stage)``, hears of
    each stage as it starts only. None: a callback that does nothing."""
    if progress is None:
        return lambda stage, done=None, total=None: None
    try:
        params = inspect.signature(progress).parameters.values()
    except (TypeError, ValueError):  # builtins without a signature
        params = ()
    if any(p.name == "done" or p.kind is p.VAR_KEYWORD for p in params):
        return progress
    return lambda stage, done=None, total=None: progress(stage) if done is None else None


def bake(
    high: Mesh,
    *,
    low: Mesh | None = None,
    cage: Mesh | None = None,
    settings: BakeSettings = BakeSettings(),
    progress=None,
    tile: int | None = None,
    scene=None,
    started=None,
) -> BakeResult:
    """Bake the object-space normal map of ``high`` onto ``low`` (or onto
    ``high`` decimated and unwrapped), and the other maps of ``settings.maps``.

    The stages (see the module notes): prepare the low mesh and rasterise
    its UVs (:func:`_prepare`), trace the search rays and accumulate what
    each texel's samples hit (:func:`_trace`), pad the gutters (:func:`_pad`),
    then make each map's image (:mod:`toonbake.maps`).

    Parameters
    ----------
    high : Mesh
        The high-poly mesh (float64 vertices, mesh units). Its own vertex
        normals are interpolated at the hits, or computed (``crease_angle``).
    low : Mesh, optional
        The low mesh. With UVs they are kept exactly; without, it is
        unwrapped. None: ``high`` decimated (``faces``/``ratio``) and unwrapped.
    cage : Mesh, optional
        A copy of the low mesh with moved vertices: rays run from it towards
        the low surface instead of both ways along the low normal.
    settings : BakeSettings
        Every option of the bake.
    progress : callable, optional
        Called with the name of each stage as it starts (a str). A callable
        that takes ``done`` and ``total`` keywords (or ``**kwargs``) is also
        called as long stages advance, ``progress(stage, done=d, total=n)``
        (:func:`stage_reporter`).
    tile : int, optional
        Bake only the faces in this UDIM tile (:func:`toonbake.udim.bake_tiles`
        loops over them).
    scene : toonbake.rays.RayScene, optional
        A ray scene of ``high`` already built (the tiles share one).
    started : optional
        :func:`start_low`'s handle: stages 1-2 onto ``low`` already running
        beside (``low`` given, no ``tile``).

    Returns
    -------
    BakeResult
        ``normals`` (size, size, 4) float32 RGB = (N + 1) / 2, A = coverage;
        ``maps`` each map asked for, as its EXR holds it; ``low`` the low
        mesh baked onto; ``stats`` the report's statistics
        (``statistics`` typed); ``seconds`` per stage.

    Raises
    ------
    OptionError
        A bad map list or map option.
    BudgetError
        The bake would need more than ``settings.max_memory``.
    BakeError
        The UVs cover no texel, overlap, or too many samples miss.

    Examples
    --------
    A relief of bumps 0.02 high over the unit square, baked onto a flat quad:

    >>> import numpy as np
    >>> from toonbake import procedural
    >>> from toonbake.bake import BakeSettings, bake
    >>> high = procedural.heightfield(lambda x, y: 0.02 * np.sin(2 * np.pi * x) ** 2,
    ...                               lambda x, y: (0.04 * np.pi * np.sin(4 * np.pi * x), 0 * y), 64)
    >>> result = bake(high, low=procedural.quad(), settings=BakeSettings(size=32, max_distance=0.1, maps=("normals", "height")))
    >>> result.normals.shape, result.maps["height"].shape
    ((32, 32, 4), (32, 32, 1))
    >>> result.stats["texels"]["covered"], result.stats["samples"]["missed"]
    (1024, 0)
    >>> bool(np.all(result.normals[..., 2] > 0.5))  # every normal faces up (+z)
    True
    >>> round(float(result.maps["height"].max()), 3)
    0.02
    """
    maps = check_settings(settings)
    if settings.split is not None and low is not None:
        raise OptionError(
            "split", "decimates and unwraps HIGH's objects; it does not apply with --low (use --match names)"
        )
    for name in maps:
        MAPS[name].check_high(high)
    say = stage_reporter(progress)
    check_budget(settings.size, settings.samples, high, settings.max_memory, maps)
    diagonal = float(np.linalg.norm(high.vertices.max(axis=0) - high.vertices.min(axis=0)))
    max_distance = (
        settings.max_distance if settings.max_distance is not None else settings.max_distance_fraction * diagonal
    )
    watch = Stopwatch()
    with watch("bake"):
        prepared, raster, extras, scene, corner_n = _prepare(
            high, low, settings, maps, watch, say, tile=tile, scene=scene, started=started
        )
        lowmesh = prepared.mesh
        check_overlap(raster, settings, given=not prepared.unwrapped)
        if cage is not None:
            check_cage(lowmesh, cage)
        grouping = None
        if settings.match is not None or settings.split is not None:
            from toonbake.groups import GroupScenes

            grouping = GroupScenes(high, lowmesh, threads=settings.threads, by_index=settings.split is not None)
            watch.add("group_scenes", grouping.seconds)
        inputs = BakeInputs(
            settings=settings, high=high, low=lowmesh, extras=extras, scene=scene, diagonal=diagonal, groups=grouping
        )
        needed = set(maps).union(sampled(maps))
        instances = {name: MAPS[name](inputs) for name in MAPS if name in needed}
        casting = " and ".join(["casting rays"] + [MAPS[name].rays for name in maps if MAPS[name].rays])
        say(casting)
        samples = _MapSamples([instances[name] for name in sampled(maps)], high, watch)
        advance = lambda done, total: say(casting, done=done, total=total)  # noqa: E731
        traced = _trace(
            raster,
            lowmesh,
            scene,
            corner_n,
            samples,
            watch,
            cage=cage,
            grouping=grouping,
            max_distance=max_distance,
            diagonal=diagonal,
            advance=advance,
        )
        _check_misses(traced, settings, max_distance)
        # The samples are traced: free them (the rest reads the coverage).
        # New empty arrays, not [:0] views, which would keep them alive.
        raster = replace(
            raster,
            texel=np.zeros(0, raster.texel.dtype),
            triangle=np.zeros(0, raster.triangle.dtype),
            bary=np.zeros((0, 3), raster.bary.dtype),
            sample_id=None,
            basis=None,
        )
        say("padding")
        with watch("padding"):
            padded = _pad(
                traced,
                raster,
                samples,
                settings,
                [name for name in maps if name in samples.layout],
                where=maps != ("normals",),
            )
        with watch("maps" if maps != ("normals",) else None):
            texels = Texels(
                size=settings.size,
                where=padded.where,
                covered=raster.covered,
                miss_fraction=padded.miss_fraction,
                counts=traced.counts,
                sums=samples.sums(traced.channel_sums),
                normals=padded.rgba,
                max_distance=max_distance,
                low=lowmesh,
                tile=tile,
            )
            baked, map_info = {}, {}
            for name in maps:
                baked[name], map_info[name] = instances[name].image(texels, padded.values.get(name))
    statistics = _statistics(
        high,
        prepared,
        raster,
        traced,
        padded,
        settings,
        maps,
        map_info,
        max_distance,
        cage=cage,
        grouping=grouping,
        instances=instances,
    )
    return BakeResult(
        normals=padded.rgba,
        low=prepared,
        miss_fraction=padded.miss_fraction,
        stats=statistics.to_dict(),
        seconds=watch.seconds,
        maps=baked,
        map_info=map_info,
        tangents=extras.get("tangent", {}).get("tangents"),  # the tangent map's, for NAME.low.tangents.txt
        statistics=statistics,
    )


def _trace_kernels() -> list:
    """The compiled kernels stages 3-6 and the PNG writer call, in order of
    first use (for :func:`toonbake.jit.preloading`)."""
    from toonbake import rays

    k = kernels
    # The ray kernel only once Embree's symbols are bound: loaded unbound,
    # it could never link (native() binds them; None: embreex casts).
    cast = [rays._intersect] if rays.native() is not None else []
    return [
        k.corner_points_normals,
        k.interpolate_unit,
        k.interpolate_unit_at,
        k.side_distances,
        k.two_sided_rays,
        *cast,
        k.nearest_of_two,
        k.facing,
        k.count_samples,
        k._accumulate_single,
        k._accumulate_several,
        k.multi_backfacing,
        k.filled_backfacing,
        k.row_nearest,
        k.column_nearest,
        k.copy_rgb,
        k.to_miss_fractions,
        k.encode_texels,
        k.png_up_rows,
        k.exr_zip_chunk,
    ]


def _prepare(high, low, settings, maps, watch, say, *, tile, scene, started=None):
    """Stages 1-2, with the high mesh's part of the bake beside them: the
    low mesh prepared and rasterised (when the high mesh is large, on a
    thread for a given low mesh with UVs, else in a forked process) while
    this process uploads the high mesh to Embree and
    computes its normals and the maps' data of it
    (:meth:`toonbake.maps.Map.prepare_high`). Returns ``(prepared, raster,
    extras, scene, corner_normals)``."""
    from toonbake.rays import RayScene

    overlap = settings.overlap
    if overlap is None:
        overlap = len(high.faces) >= _OVERLAP_MIN_FACES and sys.platform.startswith("linux")
    if started is not None:
        beside = started  # stages 1-2 onto the given low mesh, since before the high mesh was loaded
    elif not overlap:
        beside = None
    elif low is not None and low.uvs is not None:
        # A given low mesh with UVs is only rasterised, by kernels that
        # hold no GIL, and the Embree upload holds none either now
        # (toonbake.rays): a thread does it, without a fork, a hand-back
        # through shared memory or a child loading the kernels again
        # (bake() / floor 1.92-1.96 -> 1.49-1.55, bench/bench_floors.py).
        # Nothing forks while it runs: it neither unwraps nor decimates.
        beside = _Alongside(_prepare_and_rasterize, (high, low, settings, tile))
    else:
        beside = _Beside(_prepare_and_rasterize, (high, low, settings, tile))
    high_extras = {}
    normals = None
    try:
        if scene is None and high.normals is None:
            # Computed on a thread while Embree builds the scene (its commit
            # releases the GIL; the normals are one compiled call that holds
            # none). Started after the fork above: a forked child must not
            # inherit a running thread.
            from concurrent.futures import ThreadPoolExecutor

            normals = ThreadPoolExecutor(max_workers=1)
            corner_future = normals.submit(high_corner_normals, high, settings.crease_angle)
        say("uploading the high mesh to Embree")
        if scene is None:
            scene = RayScene(high.vertices, high.faces, threads=settings.threads)
            watch.add("scene", scene.upload_seconds + scene.commit_seconds)
        with watch("high_normals"):
            corner_n = (
                corner_future.result() if normals is not None else high_corner_normals(high, settings.crease_angle)
            )
        # Here, while the low mesh is made beside (it takes longer than
        # the upload on large meshes), not in that process.
        for name in maps:
            data = MAPS[name].prepare_high(high, settings, watch, say)
            if data is not None:
                high_extras[name] = data
        if beside is not None:
            say("simplifying, unwrapping and rasterising the low mesh")
            # The trace's kernels are loaded meanwhile, on the core this wait leaves idle.
            with watch("wait_low"), jit.preloading(_trace_kernels()):
                prepared, raster, extras, child_seconds = beside.result()
            beside = None
        else:
            say("preparing and rasterising the low mesh")
            prepared, raster, extras, child_seconds = _prepare_and_rasterize(high, low, settings, tile)
    finally:
        if normals is not None:
            normals.shutdown(wait=True)
        if beside is not None:
            beside.cancel()
    watch.update(child_seconds)
    return prepared, raster, {**extras, **high_extras}, scene, corner_n


@dataclass
class _Traced:
    """Stages 3-5: per texel (T = size^2), what its samples hit, and the counts.

    Stored compactly (:mod:`toonbake.kernels`, "Compact per-texel
    accumulation"): a texel of one sample keeps its hit normal (or, if it
    missed, its low normal) as float32 in ``rgba``, the normal map encoded
    there in place by :func:`_pad`; only texels of several samples have
    float64 sums. The float64 sum of one float32 normal is that normal, so
    the map is the dense float64 sums' to the last bit.

    rgba : (T, 4) float32 as above; counts : (T,) unsigned hits
    samples : (T,) float32 samples per texel, turned into the fraction of
        them that found no surface (0 without samples) by :func:`_pad`
    multi : (M,) int64 sorted texels of several samples; multi_sums (M, 3)
        float64 their hit normals, multi_low (M, 3) float32 their samples' low normals
    backfacing : covered texels that hit whose normal faces into the low surface
    channel_sums : (C, T) float64 the maps' per-sample values (channel-major)
    hit_distance_sum, hit_distance_max : of each hit's |distance| to the low surface
    sample_count : chart and seam samples traced
    """

    rgba: np.ndarray
    counts: np.ndarray
    samples: np.ndarray
    multi: np.ndarray
    multi_sums: np.ndarray
    multi_low: np.ndarray
    channel_sums: np.ndarray
    samples_total: int
    backfacing: int = 0
    hits: int = 0
    hit_distance_sum: float = 0.0
    hit_distance_max: float = 0.0
    cast: int = 0
    rejected: int = 0
    wrong_side: int = 0
    missed: int = 0
    seam_missed: int = 0
    sample_count: int = 0


def _count_dtype(samples: int):
    """The smallest unsigned type holding a texel's hit count: at most
    ``samples`` (a texel's chart and seam samples share its sample points)."""
    return np.uint8 if samples < 255 else np.uint16 if samples < 65535 else np.uint32


def _trace(
    raster, lowmesh, scene, corner_n, samples, watch, *, cage, grouping, max_distance, diagonal, advance=None
) -> _Traced:
    """Stages 3-5 over blocks of samples: the search rays
    (:func:`sample_rays`), their hits (:func:`nearest_hits`, or each bake
    group's), and the hits' normals and maps' values summed per texel
    (compactly, see :class:`_Traced`). ``rays`` are the seconds of the ray
    casting alone. ``advance(done, total)`` is called after each block (samples done)."""
    n_texels = raster.covered.size
    low_normals = ray_normals(lowmesh)
    per_texel = np.zeros(n_texels, np.float32)
    kernels.count_samples(raster.texel, per_texel)
    multi = np.flatnonzero(per_texel > 1)
    out = _Traced(
        rgba=np.empty((n_texels, 4), np.float32),
        counts=np.zeros(n_texels, _count_dtype(int(per_texel.max(initial=0)))),
        samples=per_texel,
        multi=multi,
        multi_sums=np.zeros((len(multi), 3)),
        multi_low=np.zeros((len(multi), 3), np.float32),
        channel_sums=np.zeros((samples.channels, n_texels)),  # channel-major: each channel's adds are contiguous
        samples_total=int(raster.chart_samples),
    )
    covered = raster.covered.reshape(-1)
    step = _SIDE_STEP * diagonal
    distance_sums = []
    for s in range(0, len(raster.texel), _BLOCK_SAMPLES):
        block = slice(s, s + _BLOCK_SAMPLES)
        with watch("ray_setup"):
            rays = sample_rays(
                lowmesh,
                low_normals,
                raster.triangle[block],
                raster.bary[block],
                max_distance=max_distance,
                diagonal=diagonal,
                cage=cage,
            )
        with watch("rays"):
            hits = scene.intersect(rays.origins, rays.directions, rays.tfar) if grouping is None else None
        with watch("normals"):
            if grouping is None:
                chosen = nearest_hits(rays, hits, scene, corner_n, step=step)
            else:  # each low object's samples against its own high objects
                chosen = grouping.nearest_hits(
                    rays,
                    raster.triangle[block],
                    corner_n,
                    step=step,
                    chart=raster.chart_samples - s,
                    texel=raster.texel[block],
                )
            hit = chosen.prim >= 0
            out.cast += len(rays.origins) + chosen.cast
            out.rejected += chosen.rejected
            chart = max(0, min(raster.chart_samples - s, len(hit)))  # seam samples may miss: they are not the chart's
            out.wrong_side += int((chosen.wrong_side < chart).sum())
            out.missed += int((~hit[:chart]).sum())
            out.seam_missed += int((~hit[chart:]).sum())
            out.backfacing += kernels.accumulate_texels(
                raster.texel[block],
                hit,
                np.ascontiguousarray(chosen.normals, np.float32),
                np.ascontiguousarray(rays.normal, np.float32),
                per_texel,
                covered,
                multi,
                out.rgba,
                out.counts,
                out.multi_sums,
                out.multi_low,
            )
            d = np.abs(chosen.distance[hit])
            if len(d):
                out.hits += len(d)
                distance_sums.append(d.sum())
                out.hit_distance_max = max(out.hit_distance_max, float(d.max()))
        # Rays cast again past wrong-side hits are ray casting too.
        watch.add("rays", chosen.seconds)
        watch.add("normals", -chosen.seconds)
        if samples.channels:
            accumulate_channels(
                out.channel_sums, raster.texel[block][hit], samples.sample(chosen, rays, raster, block, s)
            )
        if advance is not None:
            advance(min(s + _BLOCK_SAMPLES, len(raster.texel)), len(raster.texel))
    # Per-block sums (no array of every hit's distance), summed exactly.
    out.hit_distance_sum = math.fsum(distance_sums)
    out.backfacing += kernels.multi_backfacing(
        multi, out.multi_sums, out.multi_low, out.counts, covered, out.rgba, per_texel
    )
    out.sample_count = len(raster.texel)
    return out


def _check_misses(traced: _Traced, settings: BakeSettings, max_distance: float) -> None:
    """BakeError when the UVs cover no texel, or more chart samples than
    ``max_miss`` found no high surface (unless ``allow_misses``)."""
    total, missed = traced.samples_total, traced.missed
    if total == 0:
        raise BakeError("the low mesh's UVs cover no texel of the map (UVs outside [0, 1]?)")
    miss_rate = missed / total
    if miss_rate > settings.max_miss and not settings.allow_misses:
        raise BakeError(
            f"{missed} of {total} texel samples ({100 * miss_rate:.2f}%) found no high surface within "
            f"{max_distance:.6g} of the low mesh, more than --max-miss {100 * settings.max_miss:g}%; "
            "raise --max-distance, give a --cage, or pass --allow-misses"
        )


@dataclass(frozen=True)
class _Padded:
    """Stage 6: the normal map and the maps' texel values, missed texels
    and gutters filled.

    targets, sources : (n,) int64 the texels filled and the texel each
    takes its value from (:func:`fill_pairs`); hit : (T,) bool texels with
    a hit; rgba : (H, W, 4) float32 the normal map
    where : (n,) flat indices of the chart and padded texels (for the maps
    other than the normal map; empty without them)
    values : map name -> (n, channels) float32 at ``where``
    backfacing : covered texels whose final normal faces into the low surface
    """

    targets: np.ndarray
    sources: np.ndarray
    hit: np.ndarray
    rgba: np.ndarray
    miss_fraction: np.ndarray
    where: np.ndarray
    values: dict
    missed: np.ndarray
    padded: np.ndarray
    seam: np.ndarray
    backfacing: int = 0


def _pad(traced: _Traced, raster, samples, settings: BakeSettings, names, *, where: bool = True) -> _Padded:
    """Stage 6: each texel's mean normal; texels whose samples all missed
    take the nearest texel that hit, gutters the nearest chart (or seam)
    texel, by one set of fills (:func:`fill_pairs`) that every map's values
    (``names``) are gathered with. The normal map is encoded in place in
    ``traced.rgba`` and ``traced.samples`` becomes the miss fractions.
    ``where``: the maps other than the normal map need :attr:`_Padded.where`."""
    size = settings.size
    hit_texel = traced.counts > 0
    covered = raster.covered.reshape(-1)
    texel_missed = covered & ~hit_texel
    # Seam texels that hit hold the surface across the seam; they pad the
    # rest of the gutter as chart texels do.
    seam = np.zeros_like(raster.covered) if raster.seam is None else raster.seam & hit_texel.reshape(size, size)
    known = raster.covered | seam
    # Missed chart texels take the nearest chart texel that hit (a seam
    # texel is another part of the surface), the gutter the nearest known one.
    targets, sources, n_missed, padded = fill_pairs(
        hit_texel.reshape(size, size) & raster.covered,
        known,
        texel_missed.reshape(size, size),
        settings.padding,
        own=raster.own_fill,
    )
    where_ = np.flatnonzero((known | padded).reshape(-1)) if (where or names) else np.zeros(0, np.int64)
    values = {}
    if names:
        # The maps' texel values where charts and padding are, padded by the same fills.
        source = where_.copy()
        source[np.searchsorted(where_, targets)] = sources
        values = samples.texel_values(traced.channel_sums, traced.counts, hit_texel, source, names)
        del source
    t = traced
    # The missed chart texels' final normals are their sources': whether
    # they face in is read before the map is encoded over their low normals.
    backfacing = t.backfacing + kernels.filled_backfacing(
        targets[:n_missed], sources[:n_missed], t.rgba, t.samples, t.multi, t.multi_sums, t.multi_low
    )
    # The normal map in place, from the compact sums (no whole-map float64 normals).
    kernels.encode_texels(t.rgba, t.counts, t.samples, t.multi, t.multi_sums, covered)
    kernels.copy_rgb(t.rgba, targets, sources)
    kernels.to_miss_fractions(t.counts, t.samples)
    return _Padded(
        targets=targets,
        sources=sources,
        hit=hit_texel,
        rgba=t.rgba.reshape(size, size, 4),
        miss_fraction=t.samples.reshape(size, size),
        where=where_,
        values=values,
        missed=texel_missed,
        padded=padded,
        seam=seam,
        backfacing=backfacing,
    )


def _statistics(
    high, prepared, raster, traced, padded, settings, maps, map_info, max_distance, *, cage, grouping, instances
) -> BakeStats:
    lowmesh = prepared.mesh
    covered = raster.covered.reshape(-1)
    # Covered texels whose final normal (filled ones too) faces into the low
    # surface, against the mean low normal of their samples (counted by
    # _trace and _pad, where the normals are).
    backfacing = int(padded.backfacing)
    sections = {}
    for name in maps:
        sections.update(instances[name].report())
    return BakeStats(
        faces={"high": int(len(high.faces)), "low": int(len(lowmesh.faces))},
        vertices={"high": int(len(high.vertices)), "low": int(len(lowmesh.vertices))},
        texels=TexelStats(
            total=int(covered.size),
            covered=int(covered.sum()),
            centre_covered=int(raster.centre_covered),
            missed=int(padded.missed.sum()),
            padded=int(padded.padded.sum()),
            seam=int(padded.seam.sum()),
            backfacing=backfacing,
            overlap=int(raster.overlap_texels),
        ),
        seam_rings=ring_count(settings),
        samples=SampleStats(
            per_texel=int(settings.samples),
            total=int(traced.samples_total),
            missed=int(traced.missed),
            wrong_side=int(traced.wrong_side),
            seam=int(traced.sample_count - traced.samples_total),
            seam_missed=int(traced.seam_missed),
        ),
        rays=RayStats(
            cast=int(traced.cast),
            missed=int(traced.missed),
            per_sample=1 if cage is not None else 2,
            rejected=int(traced.rejected),
        ),
        distance=DistanceStats(
            max=float(max_distance),
            hit_mean=traced.hit_distance_sum / traced.hits if traced.hits else 0.0,
            hit_max=traced.hit_distance_max,
        ),
        atlas=AtlasStats(
            source="xatlas" if prepared.unwrapped else "input",
            charts=prepared.charts,
            texels_per_unit=prepared.texels_per_unit,
            coverage=float(covered.mean()),
        ),
        high_normals="file" if high.normals is not None else f"computed (crease angle {settings.crease_angle:g} deg)",
        maps=tuple(maps),
        map_info=map_info,
        groups=grouping.report() if grouping is not None else None,
        sections=sections,
    )


class _MapSamples:
    """Stages 4-5 for the maps sampled per hit (:func:`toonbake.maps.sampled`):
    their values at each block's hits, side by side in ``channels`` columns
    (``layout``: map name -> its columns), in chunks whose temporaries stay
    in cache. Each map's time is ``map_<name>``."""

    def __init__(self, maps: list, high: Mesh, watch: Stopwatch):
        self.maps = maps
        self.watch = watch
        self.layout: dict[str, slice] = {}
        k = 0
        for m in maps:
            self.layout[m.name] = slice(k, k + m.channels)
            k += m.channels
        self.channels = k
        self.needs = frozenset().union(*(m.needs for m in maps))
        self.corner_points = high.vertices.astype(np.float32)[high.faces] if "points" in self.needs else None
        self._by_name = {m.name: m for m in maps}

    def sample(self, chosen: SampleHits, rays: SampleRays, raster, block: slice, start: int) -> np.ndarray:
        """(N_hit, channels) float64: the maps' values at the hits of the
        block of samples ``block`` (a slice starting at ``start``)."""
        hit = chosen.prim >= 0
        normals = chosen.normals
        out = np.empty((len(normals), self.channels))
        ids = start + np.flatnonzero(hit)
        prim, u, v = chosen.prim[hit], chosen.u[hit], chosen.v[hit]
        height = signed_distance(rays, chosen.distance)[hit] if "height" in self.needs else None
        tri = bary = None
        if "basis" in self.needs:
            tri, bary = basis_samples(raster, block)
            tri, bary = tri[hit], bary[hit]
        for a in range(0, len(normals), _SAMPLE_CHUNK):
            c = slice(a, a + _SAMPLE_CHUNK)
            # The hit points' time goes to the first map that reads them.
            self.watch.mark()
            points = geometric = None
            if self.corner_points is not None:
                points, geometric = hit_points(self.corner_points, prim[c], u[c], v[c])
            hits = Hits(
                normals=normals[c],
                prim=prim[c],
                u=u[c],
                v=v[c],
                ids=ids[c],
                interpolate=lambda corners, p=prim[c], uu=u[c], vv=v[c]: hit_scalars(corners, p, uu, vv),
                height=None if height is None else height[c],
                triangle=None if tri is None else tri[c],
                bary=None if bary is None else bary[c],
                points=points,
                geometric=geometric,
            )
            for m in self.maps:
                values = m.sample(hits)
                out[c, self.layout[m.name]] = values.reshape(len(values), -1)
                self.watch.lap(f"map_{m.name}")
        return out

    def sums(self, channel_sums: np.ndarray) -> dict:
        """Map name -> its (channels, T) rows of the channel-major texel sums."""
        return {name: channel_sums[sl] for name, sl in self.layout.items()}

    def texel_values(
        self, sums: np.ndarray, counts: np.ndarray, hit_texel: np.ndarray, source: np.ndarray, names
    ) -> dict:
        """Each of the maps ``names``' float32 values (n, channels) at n
        texels that take their value from the texels ``source`` (n,)
        (stage 6): from the channel-major sums (channels, T) by each map's
        :meth:`toonbake.maps.Map.mean` (0 where nothing hit)."""
        hit = hit_texel[source]
        scale = np.where(hit, 1.0 / np.maximum(counts[source], 1), 0.0).astype(np.float32)
        values = {}
        for name in names:
            sl = self.layout[name]
            part = np.empty((len(source), sl.stop - sl.start), np.float32)
            for j, k in enumerate(range(sl.start, sl.stop)):
                part[:, j] = sums[k][source]
            self._by_name[name].mean(part, hit, scale)
            values[name] = part
        return values


def settings_dict(settings: BakeSettings) -> dict:
    """The settings as recorded in the report (threads and overlap do not
    change the result, so they are left out)."""
    d = asdict(settings)
    d.pop("threads")
    d.pop("overlap")
    for key in ("match", "split"):
        if d[key] is None:  # reports of bakes without it stay as they were
            d.pop(key)
    if d["decimator"] == BakeSettings.decimator:  # likewise
        d.pop("decimator")
    return d


# toonbake.bake(...) calls bake() above (see toonbake/__init__.py, "Public API").
__import__("toonbake")._callable_stage(__name__)
