"""UV unwrapping with xatlas (imported here only).

Charts are cut along creases: xatlas is given per-corner normals split at
``crease_angle`` (colocated copies of a vertex with different normals form a
*normal seam*, which xatlas respects), so a hard edge of the low mesh never
runs through the middle of a chart. Packing is set from the map: the target
resolution, the padding in texels, and the largest texels-per-unit scale at
which every chart still fits on one square map (a bisection), so the charts
use the map well instead of xatlas's own estimate, which leaves a non-square
atlas that a square map then wastes.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass

import numpy as np

from toonbake.errors import MeshError
from toonbake.forks import forked_chunks, forked_map
from toonbake.geometry import corner_normals, crease_edges, edge_neighbours, face_normals

#: Largest resolution the packer works at (see :func:`unwrap`).
PACK_RESOLUTION = 1024
#: Chart presets (``--charts``): sets of xatlas ChartOptions fields; the
#: unwrap segments with each and keeps the fewest charts. A chart grows
#: while the cost of adding a face (normal deviation, roundness, straightness
#: and seam terms, each weighted) stays under ``max_cost``; xatlas's own
#: defaults (max_cost 2) stop charts early on curved organic meshes. Its
#: normal-seam term keeps charts off vertices whose copies differ in normal,
#: here the crease cuts, which are topological cuts already: 0 lets organic
#: charts grow up to them (a third fewer charts on the bunny), but doubles
#: the charts of CAD meshes (fandisk), so "grown" tries both; it costs UV
#: stretch on some scans (the bunny's doubles) and a few points of coverage
#: (bench/bench_charts.py). The default is "auto" (half xatlas's charts,
#: merged, at about its coverage: see MERGE_STRETCH). The count
#: is chaotic in the options (a larger cost can give more charts on one mesh
#: and fewer on the next); "fewer" tries more sets. bench/bench_charts.py
#: measures them.
CHART_PRESETS = {
    "grown": (
        {"max_cost": 8.0, "normal_seam_weight": 0.0, "max_iterations": 4},
        {"max_cost": 8.0},
    ),
    "fewer": (
        {"max_cost": 8.0, "normal_seam_weight": 0.0, "max_iterations": 4},
        {"max_cost": 8.0},
        {"max_cost": 16.0, "normal_seam_weight": 0.0, "roundness_weight": 0.0, "max_iterations": 4},
        {"max_cost": 16.0, "max_iterations": 2},
        {"normal_seam_weight": 0.0},
    ),
    "xatlas": ({},),
    "auto": (
        {},
        {"max_cost": 8.0, "normal_seam_weight": 0.0, "max_iterations": 4},
        {"max_cost": 8.0},
        {"normal_seam_weight": 0.0},
    ),
}
#: Presets whose xatlas charts are then merged (:func:`merge_charts`), with
#: the bound on each merged chart's L2 stretch.
MERGE_STRETCH = {"auto": 1.1}
#: Merging stops at this share of xatlas's own chart count (the first option
#: set's): every merge past it makes larger, more ragged charts that pack
#: worse (measured: merging to the end gives spot 17 charts at 0.554
#: coverage, stopping at half 23 at 0.592). 0 merges while unions unfold.
MERGE_TARGET = 0.5
#: Merge order: the most compact union first (the smallest perimeter^2 /
#: area), rather than the longest shared border; +1-6 points of coverage
#: on the scans at the same count.
MERGE_COMPACT = True
#: Merged charts are packed by toonbake's own packer (toonbake.packing),
#: the others by xatlas's.
OWN_PACKER = True
#: ... once merging has removed more than this share of xatlas's charts
#: (measured, own / xatlas packer: rock 33 -> 30 charts 0.580 / 0.606,
#: bumpy 28 -> 17 0.570 / 0.516, 15 -> 9 0.600 / 0.603).
OWN_PACKER_MERGED = 0.25
#: xatlas pack options tried in turn (the best layout is kept).
PACK_VARIANTS = (
    {"rotate_charts_to_axis": True, "bilinear": True},
    {"rotate_charts_to_axis": False, "bilinear": True},
    {"rotate_charts_to_axis": True, "bilinear": False, "blockAlign": True},
)


#: Whether merged option sets (``--charts auto``) are segmented and merged
#: side by side (see :func:`unwrap_objects`); the charts are the same.
PARALLEL_MERGE = True
#: Meshes of at least this many faces search the PACK_VARIANTS side by side
#: (:func:`toonbake.forks.forked_map`); smaller ones pack in milliseconds, less than a fork.
PARALLEL_PACK_FACES = 4000


@dataclass(frozen=True)
class _Packed:
    """What the unwrap reads of a packed ``xatlas.Atlas`` (its ``get_mesh``
    arrays, size, count and utilization), as plain arrays: an Atlas cannot
    be pickled back from the process that packed it."""

    meshes: tuple
    width: int
    height: int
    atlas_count: int
    utilization: float

    @classmethod
    def of(cls, atlas, count: int) -> _Packed:
        return cls(
            tuple(tuple(np.asarray(a) for a in atlas.get_mesh(m)) for m in range(count)),
            int(atlas.width),
            int(atlas.height),
            int(atlas.atlas_count),
            float(atlas.utilization),
        )

    def get_mesh(self, m: int):
        return self.meshes[m]


@dataclass(frozen=True)
class Unwrapped:
    """The unwrapped mesh.

    source : (V',) int64 index of each output vertex's input vertex
    faces : (F, 3) int64 output faces (same order as the input faces)
    uvs : (V', 2) float64 in [0, 1], OBJ convention (v up)
    charts : number of charts
    texels_per_unit : the packing scale (texels per mesh unit; the geometric
        mean of u and v where one axis was stretched)
    utilization : xatlas's fraction of the map covered by charts
    """

    source: np.ndarray
    faces: np.ndarray
    uvs: np.ndarray
    charts: int
    texels_per_unit: float
    utilization: float


def _split_at_creases(vertices, faces, crease_angle):
    """Copies of vertices wherever corner normals differ; returns positions,
    normals, faces and the input vertex of each copy."""
    cn = corner_normals(vertices, faces, crease_angle).reshape(-1, 3)
    key = np.concatenate([faces.reshape(-1, 1).astype(np.float64), np.round(cn, 6)], axis=1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    source = uniq[:, 0].astype(np.int64)
    return vertices[source], uniq[:, 1:], inverse.reshape(-1, 3), source


def chart_options(charts: str | float | dict) -> tuple[dict, ...]:
    """The xatlas ChartOptions field sets for a ``charts`` setting (see
    :func:`unwrap`; the one with the fewest charts is kept); raises
    ValueError for an unknown name or a cost <= 0."""
    if isinstance(charts, dict):
        return (dict(charts),)
    if isinstance(charts, str):
        if charts in CHART_PRESETS:
            return tuple(dict(c) for c in CHART_PRESETS[charts])
        try:
            charts = float(charts)
        except ValueError:
            raise ValueError(
                f"unknown chart preset {charts!r} (expected {', '.join(CHART_PRESETS)} or a cost > 0)"
            ) from None
    cost = float(charts)
    if not cost > 0 or not np.isfinite(cost):
        raise ValueError(f"chart cost must be a finite number > 0, not {charts!r}")
    return ({"max_cost": cost},)


def unwrap(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    resolution: int,
    padding: int,
    crease_angle: float = 60.0,
    max_stretch: float = 1.2,
    pack_tries: int = 3,
    search_steps: int = 8,
    charts: str | float | dict = "xatlas",
    merge_stretch: float | None = None,
) -> Unwrapped:
    """UV-unwrap a (low) mesh for a ``resolution``-square map with ``padding``
    texels between charts.

    ``charts`` is a :data:`CHART_PRESETS` name ("auto": the fewest charts
    after :func:`merge_charts`, bound :data:`MERGE_STRETCH`, overridden by
    ``merge_stretch``), or a number: xatlas's
    ``max_cost`` (larger: fewer, larger, more distorted charts; xatlas's own
    default is 2), or a dict of xatlas ChartOptions fields (for experiments).
    The default here is xatlas's own; the bake's is "auto"
    (:class:`toonbake.bake.BakeSettings`)."""
    return unwrap_objects(
        [(vertices, faces)],
        resolution=resolution,
        padding=padding,
        crease_angle=crease_angle,
        max_stretch=max_stretch,
        pack_tries=pack_tries,
        search_steps=search_steps,
        charts=charts,
        merge_stretch=merge_stretch,
    )[0]


def unwrap_objects(
    objects,
    *,
    resolution: int,
    padding: int,
    crease_angle: float = 60.0,
    max_stretch: float = 1.2,
    pack_tries: int = 3,
    search_steps: int = 8,
    charts: str | float | dict = "xatlas",
    merge_stretch: float | None = None,
) -> list[Unwrapped]:
    """UV-unwrap several meshes into one atlas (``bake --split objects``):
    ``objects`` is a sequence of ``(vertices (V, 3), faces (F, 3))``. Each
    is its own xatlas mesh (``Atlas.add_mesh``), so no chart spans two
    objects even where they touch; the charts of all are packed together,
    at one texel density, as :func:`unwrap` packs one mesh's. Returns one
    :class:`Unwrapped` per object (its ``source`` indexes its own
    vertices); ``charts``, ``texels_per_unit`` and ``utilization`` are the
    whole atlas's."""
    import xatlas

    merge = (
        merge_stretch if merge_stretch is not None else MERGE_STRETCH.get(charts) if isinstance(charts, str) else None
    )
    split, inputs, area = [], [], 0.0
    for vertices, faces in objects:
        vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        inputs.append((vertices, faces))
        area += float((0.5 * np.linalg.norm(face_normals(vertices, faces), axis=1)).sum())
        positions, normals, split_faces, source = _split_at_creases(vertices, faces, crease_angle)
        split.append(
            (
                np.ascontiguousarray(positions, dtype=np.float32),
                np.ascontiguousarray(split_faces, dtype=np.uint32),
                np.ascontiguousarray(normals, dtype=np.float32),
                source,
            )
        )
    if not area > 0:
        raise MeshError("cannot unwrap a mesh of zero area")

    # 1. Charts, once: segmentation and parameterisation are the expensive
    # part (seconds at 20k faces) and do not depend on the packing scale.
    free = xatlas.PackOptions()
    free.resolution = 0
    free.padding = 0
    free.texels_per_unit = 0.0

    def generate(fields):
        atlas = xatlas.Atlas()
        for positions32, indices, normals32, _ in split:
            atlas.add_mesh(positions32, indices, normals32)
        copts = xatlas.ChartOptions()
        for key, value in fields.items():
            setattr(copts, key, value)
        atlas.generate(copts, free)
        return atlas

    def segment(atlas, first_count, bound=None):
        """One option set's charts: (xatlas's chart count, the fewest
        charts merging could end with, (count, meshes) or None when that is
        no fewer than ``bound``)."""
        raw = [atlas.get_mesh_chart_count(m) for m in range(len(inputs))]
        # Each object's share of the merge target, by its share of xatlas's charts.
        targets = [int(MERGE_TARGET * first_count * r / max(1, atlas.chart_count)) for r in raw]
        floor = sum(min(r, t) for r, t in zip(raw, targets))
        if merge is not None and bound is not None and floor >= bound:
            return int(atlas.chart_count), floor, None
        count, meshes = 0, []
        for m, (vertices, faces) in enumerate(inputs):
            vmap1, faces1, uv1 = atlas.get_mesh(m)
            faces1 = np.asarray(faces1, dtype=np.int64).reshape(-1, 3)
            # Chart UVs in mesh units (xatlas normalised them by its atlas size).
            chart_uv = np.asarray(uv1, dtype=np.float64) * [atlas.width, atlas.height] / atlas.texels_per_unit
            uv_source = split[m][3][np.asarray(vmap1, dtype=np.int64)]
            if merge is not None:
                # -1: a face in no chart. xatlas leaves out the faces it
                # ignores (zero area by its float32 test, which a face of
                # nonzero float64 area can fail), so not every face is set below.
                chart_of = np.full(len(faces), -1, dtype=np.int64)
                for c in range(atlas.get_mesh_chart_count(m)):
                    chart_of[np.asarray(atlas.get_mesh_chart(m, c).faces, dtype=np.int64)] = c
                uv_source, faces1, chart_uv, n = merge_charts(
                    vertices,
                    faces,
                    chart_of,
                    uv_source,
                    faces1,
                    chart_uv,
                    crease_angle=crease_angle,
                    max_stretch=merge,
                    max_charts=targets[m],
                    compact=MERGE_COMPACT,
                )
            else:
                n = atlas.get_mesh_chart_count(m)
            count += int(n)
            meshes.append(
                (
                    uv_source,
                    np.ascontiguousarray(chart_uv, dtype=np.float32),
                    np.ascontiguousarray(faces1, dtype=np.uint32),
                )
            )
        if merge is None:
            count = int(atlas.chart_count)
        return int(atlas.chart_count), floor, (count, meshes)

    sets = chart_options(charts)
    ahead = None
    first_count = None
    if merge is not None and len(sets) > 1 and PARALLEL_MERGE:
        # Merging costs seconds per option set (LSCM per candidate union):
        # the sets are segmented and merged side by side, a core's worth at
        # a time (forked_chunks), each in full, as the loop below would
        # (a set's charts do not depend on the others'); the loop then
        # decides from them as it would have in turn, so the charts are the
        # same, only sooner, and a set it never reaches is dropped. The
        # first chunk's children segment their sets while this process
        # segments the first one (xatlas's charts grow faster than the
        # faces: seconds at 8000); their merge targets need its chart
        # count, which they read from a pipe once it is known.
        known = {}
        r_fd, w_fd = os.pipe()
        waiting = min(max(1, os.cpu_count() or 1), len(sets)) - 1  # the first chunk's children

        def task(i):
            if i == 0:
                atlas = generate(sets[0])
                known["count"] = int(atlas.chart_count)
                os.write(w_fd, struct.pack("<q", known["count"]) * waiting)
                return segment(atlas, known["count"])
            atlas = generate(sets[i])
            count = known.get("count")
            if count is None:  # a child of the first chunk, forked before the first set was segmented
                os.close(w_fd)  # so that a parent that dies gives end-of-file, not a wait for ever
                data = os.read(r_fd, 8)
                if len(data) != 8:
                    raise RuntimeError("the unwrap's first option set ended without its chart count")
                count = struct.unpack("<q", data)[0]
            return segment(atlas, count)

        ahead = forked_chunks(task, list(range(len(sets))))
    else:
        first = generate(sets[0])
        first_count = int(first.chart_count)
    best = None
    try:
        for i, fields in enumerate(sets):
            if first_count is None and i > 0:
                first_count = known["count"]  # set by the first set's task, run in this process
            if merge is not None and best is not None and best[0] <= int(MERGE_TARGET * first_count):
                # Merged down to the target: the later (growing) option sets
                # are not segmented (seconds each); they would win only with
                # fewer than half xatlas's charts of their own.
                break
            bound = best[0] if best is not None else None
            if ahead is not None:
                raw, floor, found = next(ahead)
            else:
                raw, floor, found = segment(first if i == 0 else generate(fields), first_count, bound)
            if merge is not None and bound is not None and floor >= bound:
                continue  # merging stops at the target: this set cannot end with fewer charts (merging costs seconds)
            count, meshes = found
            if best is None or count < best[0]:
                best = (count, meshes, raw)
    finally:
        if ahead is not None:
            try:
                ahead.close()  # the sets not reached: their children killed
            finally:
                os.close(r_fd)
                os.close(w_fd)
    charts, chart_meshes, raw = best
    # Charts that merging left (nearly) as xatlas made them (a box: creases
    # are seams, so nothing merges; a noisy rock: 33 -> 30) are packed as
    # --charts xatlas packs them: xatlas's packer lays out xatlas's own
    # charts better (a cube's six faces 3 x 2, not a staircase; the rock
    # 0.606 against 0.580 of the map), toonbake's the few large ragged
    # ones merging makes (homer 0.642 against 0.548).
    if merge is not None and OWN_PACKER and charts < (1.0 - OWN_PACKER_MERGED) * raw:
        return _pack_own(chart_meshes, charts, resolution=resolution, padding=padding, max_stretch=max_stretch)

    # Packing cost grows with the resolution (0.2 s a try at 2048^2); the
    # layout does not need texel precision beyond 1024, so larger maps are
    # packed at 1024 with the gutter scaled down to match.
    pack_res = min(int(resolution), PACK_RESOLUTION)
    pack_pad = max(1, int(round(padding * pack_res / resolution)))

    def pack(tpu: float, variant: dict):
        packed = xatlas.Atlas()
        for _, chart_uv32, chart_idx in chart_meshes:
            packed.add_uv_mesh(chart_uv32, chart_idx)
        options = xatlas.PackOptions()
        options.resolution = pack_res
        options.padding = pack_pad
        options.texels_per_unit = float(tpu)
        options.rotate_charts = True
        for key, value in variant.items():
            setattr(options, key, value)
        packed.generate(xatlas.ChartOptions(), options)
        return packed

    def layout(packed):
        """The packed UVs of every object scaled to reach the map's edges
        (uniformly, then the slack axis stretched by at most max_stretch),
        and that scale."""
        uvs = [
            np.asarray(packed.get_mesh(m)[2], dtype=np.float64) * [packed.width / pack_res, packed.height / pack_res]
            for m in range(len(chart_meshes))
        ]
        extent = np.max([u.max(axis=0) for u in uvs], axis=0)
        fill = max((1.0 - margin) / extent.max(), 1.0)
        stretch = np.clip((1.0 - margin) / (extent * fill), 1.0, max_stretch)
        return [u * (fill * stretch) for u in uvs], fill * float(np.sqrt(stretch.prod()))

    # 2. Packing, repeatedly (cheap next to the charts): at scale s the charts
    # cover about area * s^2 texels, so s_max would fill the map and never
    # fits. Whether a scale fits is not monotonic (the packer is heuristic):
    # bisect, keep the largest fit seen, and do so for a few packer variants,
    # keeping the layout that covers most of the map (+2-4% measured).
    s_max = float(np.sqrt(pack_res * pack_res / area))
    margin = 0.5 * pack_pad / pack_res

    def search(variant):
        found = None
        # Gutters are a large part of a small map: below half of s_max, look
        # again lower down.
        for lo, hi in ((0.5 * s_max, s_max), (0.05 * s_max, 0.5 * s_max)):
            for _ in range(search_steps):
                mid = 0.5 * (lo + hi)
                packed = pack(mid, variant)
                if packed.atlas_count == 1:
                    lo = mid
                    if found is None or mid > found[0]:
                        found = (mid, packed)
                else:
                    hi = mid
            if found is not None:
                break
        return None if found is None else (found[0], _Packed.of(found[1], len(chart_meshes)))

    variants = PACK_VARIANTS[: max(1, pack_tries)]
    if sum(len(m[2]) for m in chart_meshes) >= PARALLEL_PACK_FACES:
        founds = forked_map(search, variants)
    else:
        founds = [search(variant) for variant in variants]
    best = None
    for found in founds:
        if found is None:
            continue
        uvs, scale = layout(found[1])
        # Chart area in map units: the covered fraction of the map.
        covered = 0.0
        for m, u in enumerate(uvs):
            c = u[np.asarray(found[1].get_mesh(m)[1], dtype=np.int64).reshape(-1, 3)]
            covered += (
                0.5
                * np.abs(
                    (c[:, 1, 0] - c[:, 0, 0]) * (c[:, 2, 1] - c[:, 0, 1])
                    - (c[:, 1, 1] - c[:, 0, 1]) * (c[:, 2, 0] - c[:, 0, 0])
                ).sum()
            )
        if best is None or covered > best[0]:
            best = (covered, found[0] * scale, found[1], uvs)
    if best is None:
        raise MeshError(
            f"--size {resolution}: xatlas could not pack the low mesh's {charts} charts into a {pack_res}x{pack_res} map; use a larger --size or fewer --faces"
        )
    _, tpu, packed, uvs = best
    tpu *= resolution / pack_res
    out = []
    for m, (uv_source, _, _) in enumerate(chart_meshes):
        vmap2, out_faces, _ = packed.get_mesh(m)
        out.append(
            Unwrapped(
                source=uv_source[np.asarray(vmap2, dtype=np.int64)],
                faces=np.asarray(out_faces, dtype=np.int64).reshape(-1, 3),
                uvs=uvs[m],
                charts=charts,
                texels_per_unit=float(tpu),
                utilization=float(packed.utilization),
            )
        )
    return out


def _pack_own(chart_meshes, charts: int, *, resolution: int, padding: int, max_stretch: float) -> list[Unwrapped]:
    """The objects' charts packed together by :func:`toonbake.packing.pack_charts`."""
    from toonbake.packing import pack_charts

    sizes = [len(uv) for _, uv, _ in chart_meshes]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    uv = np.concatenate([np.asarray(uv, dtype=np.float64) for _, uv, _ in chart_meshes])
    faces = np.concatenate([np.asarray(f, dtype=np.int64) + o for (_, _, f), o in zip(chart_meshes, offsets)])
    # Two texels more than the bake asks: xatlas's packer (PACK_VARIANTS,
    # bilinear) leaves one more around every chart, and the bake's gutter
    # (bake._gutter) counts on it: two charts' seam rings (two each on small
    # maps) must not meet, or the Laplacian draws specks along the gutter.
    packed = pack_charts(uv, faces, resolution=resolution, padding=padding + 2, max_stretch=max_stretch)
    if packed is None:
        raise MeshError(
            f"--size {resolution}: the low mesh's {charts} charts fit no {resolution}x{resolution} map; use a larger --size or fewer --faces"
        )
    return [
        Unwrapped(
            source=uv_source,
            faces=np.asarray(f, dtype=np.int64),
            uvs=packed.uvs[offsets[m] : offsets[m + 1]],
            charts=charts,
            texels_per_unit=packed.texels_per_unit,
            utilization=packed.coverage,
        )
        for m, (uv_source, _, f) in enumerate(chart_meshes)
    ]


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) int64 connected-component label of each of n nodes joined by the
    edges (a, b), numbered in order of each component's lowest node."""
    from toonbake.kernels import node_components

    labels = np.empty(n, dtype=np.int64)
    node_components(np.ascontiguousarray(a, dtype=np.int64), np.ascontiguousarray(b, dtype=np.int64), labels)
    return labels


def _local_frames(p: np.ndarray, f: np.ndarray):
    """Each face's corners in its own plane, (F, 3, 2) (corner 0 at the
    origin, corner 1 on +x), and its area (F,)."""
    a = p[f[:, 0]]
    e1, e2 = p[f[:, 1]] - a, p[f[:, 2]] - a
    n = np.cross(e1, e2)
    area2 = np.linalg.norm(n, axis=1)
    l1 = np.linalg.norm(e1, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        x = e1 / l1[:, None]
        y = np.cross(n / area2[:, None], x)
    q = np.zeros((len(f), 3, 2))
    q[:, 1, 0] = l1
    q[:, 2, 0] = np.einsum("ij,ij->i", e2, x)
    q[:, 2, 1] = np.einsum("ij,ij->i", e2, y)
    return q, 0.5 * area2


def lscm(p: np.ndarray, f: np.ndarray) -> np.ndarray | None:
    """Least-squares conformal map (Levy et al. 2002) of a connected patch.

    p : (n, 3) float64 positions, f : (m, 3) int64 faces using all of them.
    Returns (n, 2) float64 UVs (similar to the surface up to conformal
    distortion, orientation not fixed) or None where the system is singular
    (a patch joined by a vertex only, degenerate faces). One sparse solve:
    Cauchy-Riemann per face, two vertices pinned (the extremes along the
    bounding box's longest axis), normal equations solved by SuperLU."""
    import warnings

    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve

    n, m = len(p), len(f)
    q, area = _local_frames(p, f)
    if not (area > 0).all() or n < 3:
        return None
    # dU/dx + i dU/dy = 0 on a linear face: sum_j W_j U_j = 0 with W_j the
    # complex edge opposite corner j, weighted by 1/sqrt(2 area).
    w = (np.roll(q, -2, axis=1) - np.roll(q, -1, axis=1)) / np.sqrt(2 * area)[:, None, None]
    a, b = w[:, :, 0].reshape(-1), w[:, :, 1].reshape(-1)
    t = np.repeat(np.arange(m), 3)
    j = f.reshape(-1)
    rows = np.concatenate([t, t, t + m, t + m])
    cols = np.concatenate([j, j + n, j, j + n])
    matrix = sp.csr_matrix((np.concatenate([a, -b, b, a]), (rows, cols)), shape=(2 * m, 2 * n))
    axis = int(np.argmax(np.ptp(p, axis=0)))
    i0, i1 = int(np.argmin(p[:, axis])), int(np.argmax(p[:, axis]))
    pin = np.array([i0, i1, i0 + n, i1 + n])
    value = np.array([0.0, float(np.linalg.norm(p[i1] - p[i0])), 0.0, 0.0])
    free = np.ones(2 * n, dtype=bool)
    free[pin] = False
    mf = matrix[:, free]
    x = np.empty(2 * n)
    x[pin] = value
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a singular system: NaNs, refused below
        x[free] = spsolve((mf.T @ mf).tocsc(), -(mf.T @ (matrix[:, pin] @ value)))
    uv = np.stack([x[:n], x[n:]], axis=1)
    return uv if np.isfinite(uv).all() else None


def _signed_areas(uv: np.ndarray, f: np.ndarray) -> np.ndarray:
    e1, e2 = uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def stretch(p: np.ndarray, uv: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    """Sander et al.'s (2001) texture stretch of the map from ``uv`` (F
    faces ``f``) to the surface ``p``: the area-weighted L2 norm and the
    largest singular value over faces, with the UVs scaled to the surface's
    area first, so 1.0 is an isometry (L2 is >= 1; a conformal map's L2
    grows with its area distortion)."""
    q, area = _local_frames(p, f)
    duv = np.stack([uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]], axis=2)
    dq = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)
    auv = np.abs(_signed_areas(uv, f))
    ok = (area > 0) & (auv > 0)
    scale = np.sqrt(area[ok].sum() / auv[ok].sum())
    # The surface-to-UV Jacobian; the UV-to-surface one has the inverse
    # singular values.
    sv = np.linalg.svd(duv[ok] * scale @ np.linalg.inv(dq[ok]), compute_uv=False)
    big, small = 1.0 / sv[:, 1], 1.0 / sv[:, 0]
    l2 = np.sqrt(np.sum(area[ok] * (big**2 + small**2) / 2) / area[ok].sum())
    return float(l2), float(big.max())


def _boundary_crosses(uv: np.ndarray, f: np.ndarray) -> bool:
    """Whether two border edges of a UV patch cross (properly: touching at a
    point, as the two sides of a slit do, is not crossing)."""
    e = np.stack([f, np.roll(f, -1, axis=1)], axis=2).reshape(-1, 2)
    key = np.sort(e, axis=1)
    key = key[:, 0] * (int(f.max()) + 1) + key[:, 1]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    e = e[counts[inverse] == 1]
    a, b = uv[e[:, 0]], uv[e[:, 1]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    # Candidate pairs by bounding boxes, sweeping along u (sorted by lo).
    order = np.argsort(lo[:, 0], kind="stable")
    e, a, b, lo, hi = e[order], a[order], b[order], lo[order], hi[order]
    reach = np.searchsorted(lo[:, 0], hi[:, 0], side="right")
    count = reach - np.arange(len(e)) - 1
    i = np.repeat(np.arange(len(e)), count)
    j = i + 1 + (np.arange(len(i)) - np.repeat(np.cumsum(count) - count, count))
    keep = (lo[i, 1] <= hi[j, 1]) & (lo[j, 1] <= hi[i, 1])
    keep &= (e[i, 0] != e[j, 0]) & (e[i, 0] != e[j, 1]) & (e[i, 1] != e[j, 0]) & (e[i, 1] != e[j, 1])
    i, j = i[keep], j[keep]

    def orient(p, q, r):
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    d1, d2 = orient(a[i], b[i], a[j]), orient(a[i], b[i], b[j])
    d3, d4 = orient(a[j], b[j], a[i]), orient(a[j], b[j], b[i])
    return bool(np.any((d1 * d2 < 0) & (d3 * d4 < 0)))


class _Patches:
    """Charts as face sets over a mesh whose faces join across non-crease
    edges: flattening a union of them (:meth:`flatten`)."""

    def __init__(self, vertices, faces, crease_angle):
        self.vertices, self.faces = vertices, faces
        # Adjacency by vertex index (copies of a vertex in the file stay
        # seams), cut at creases: a merged chart never spans a hard edge.
        across = edge_neighbours(vertices, faces, welded=np.arange(len(vertices)))
        crease = (across >= 0) & crease_edges(vertices, faces, crease_angle)
        join = (across >= 0) & ~crease
        self.crease = crease
        f, k = np.nonzero(join)
        g = across[f, k]
        va, vb = faces[f, k], faces[f, (k + 1) % 3]
        ka = np.argmax(faces[g] == va[:, None], axis=1)
        kb = np.argmax(faces[g] == vb[:, None], axis=1)
        # A face pair across a joinable edge, and the corners it welds.
        self.pair_f, self.pair_g = f, g
        self.corner_a = np.concatenate([3 * f + k, 3 * f + (k + 1) % 3])
        self.corner_b = np.concatenate([3 * g + ka, 3 * g + kb])
        p = vertices[faces]
        self.edge_length = np.linalg.norm(p[f, (k + 1) % 3] - p[f, k], axis=1)
        self.area = 0.5 * np.linalg.norm(face_normals(vertices, faces), axis=1)

    def flatten(self, members: np.ndarray, max_stretch: float):
        """LSCM of the faces ``members`` (sorted), or None unless it is one
        piece, unfolded without flips or border crossings, with L2 stretch
        <= ``max_stretch``. Returns (corner vertex (M, 3), source (n,),
        uv (n, 2) at the surface's scale)."""
        inside = np.zeros(len(self.faces), dtype=bool)
        inside[members] = True
        local = np.full(3 * len(self.faces), -1, dtype=np.int64)
        local[(3 * members[:, None] + np.arange(3)).reshape(-1)] = np.arange(3 * len(members))
        link = np.concatenate([inside[self.pair_f] & inside[self.pair_g]] * 2)
        corner = _components(3 * len(members), local[self.corner_a[link]], local[self.corner_b[link]])
        corner = corner.reshape(-1, 3)
        # Every crease edge on the chart's border, every edge on two faces at
        # most: a crease that ends inside the chart, or a non-manifold edge
        # the charts were joined around, refuses the union.
        e = np.sort(np.stack([corner, np.roll(corner, -1, axis=1)], axis=2), axis=2).reshape(-1, 2)
        _, inverse, counts = np.unique(e[:, 0] * (3 * len(members)) + e[:, 1], return_inverse=True, return_counts=True)
        uses = counts[inverse.reshape(-1)].reshape(-1, 3)
        if (uses > 2).any() or (self.crease[members] & (uses > 1)).any():
            return None
        n = int(corner.max()) + 1
        source = np.empty(n, dtype=np.int64)
        source[corner.reshape(-1)] = self.faces[members].reshape(-1)
        uv = lscm(self.vertices[source], corner)
        if uv is None:
            return None
        signed = _signed_areas(uv, corner)
        if (signed < 0).sum() * 2 > len(signed):
            uv[:, 0] = -uv[:, 0]  # LSCM's mirror image: flip it back
            signed = -signed
        if not (signed > 0).all() or _boundary_crosses(uv, corner):
            return None
        l2, _ = stretch(self.vertices[source], uv, corner)
        if not l2 <= max_stretch:
            return None
        uv *= np.sqrt(self.area[members].sum() / signed.sum())
        return corner, source, uv


def merge_charts(
    vertices,
    faces,
    chart_of,
    uv_source,
    uv_faces,
    uv,
    *,
    crease_angle: float,
    max_stretch: float,
    max_charts: int = 0,
    compact: bool = False,
):
    """Fewer charts: merge adjacent charts while the union still unfolds.

    Greedy, in the order of the longest shared border relative to the
    smaller chart's size (sqrt of its area), or with ``compact`` of the
    union's 3D perimeter^2 / area (the most compact union first), each
    union is re-flattened by :func:`lscm` and kept if it is one piece with no
    flipped face, no crossing border and Sander L2 stretch <=
    ``max_stretch``; merging stops once ``max_charts`` charts are left.
    Crease edges (over ``crease_angle``) never join charts, so they stay
    seams.

    chart_of : (F,) int64 chart of each face (-1: in no chart, as xatlas
    leaves degenerate faces: never merged, its UVs kept); uv_source (n,), uv_faces
    (F, 3), uv (n, 2): the charts' UV mesh (input vertex of each UV vertex,
    faces in the input order, UVs at the surface's scale). Returns the same
    three for the merged charts, and the chart count.
    """
    import heapq

    patches = _Patches(vertices, faces, crease_angle)
    members = {c: np.flatnonzero(chart_of == c) for c in range(int(chart_of.max()) + 1)}
    area = {c: float(patches.area[m].sum()) for c, m in members.items()}
    ca, cb = chart_of[patches.pair_f], chart_of[patches.pair_g]
    cross = (ca < cb) & (ca >= 0)  # each chart pair once (the other side of the edge has ca > cb)
    key, inverse = np.unique(np.stack([ca[cross], cb[cross]], axis=1), axis=0, return_inverse=True)
    shared_length = np.bincount(inverse.reshape(-1), weights=patches.edge_length[cross], minlength=len(key))
    border = {c: {} for c in members}
    for (x, y), length in zip(key.tolist(), shared_length.tolist()):
        border[x][y] = border[y][x] = length
    # Each chart's 3D perimeter: its faces' edges less the edges joining
    # two of its faces (seen once from each side).
    edges = np.linalg.norm(np.roll(vertices[faces], -1, axis=1) - vertices[faces], axis=2).sum(axis=1)
    inner = (ca == cb) & (ca >= 0)
    charted = chart_of >= 0
    perimeter = np.bincount(chart_of[charted], weights=edges[charted], minlength=len(members)) - np.bincount(
        ca[inner], weights=patches.edge_length[inner], minlength=len(members)
    )
    perimeter = dict(enumerate(perimeter.tolist()))
    version = dict.fromkeys(members, 0)
    heap = []

    def push(x, y):
        x, y = min(x, y), max(x, y)
        if compact:
            priority = (perimeter[x] + perimeter[y] - 2 * border[x][y]) ** 2 / (area[x] + area[y])
        else:
            priority = -border[x][y] / np.sqrt(min(area[x], area[y]))
        heapq.heappush(heap, (priority, x, y, version[x], version[y]))

    for x, y in key.tolist():
        push(x, y)
    flat = {}
    while heap and len(members) > max_charts:
        _, x, y, vx, vy = heapq.heappop(heap)
        if x not in members or y not in members or version[x] != vx or version[y] != vy:
            continue  # stale: one of the two changed since
        union = np.sort(np.concatenate([members[x], members[y]]))
        result = patches.flatten(union, max_stretch)
        if result is None:
            continue
        perimeter[x] += perimeter.pop(y) - 2 * border[x][y]
        members[x], area[x], flat[x] = union, area[x] + area[y], result
        del members[y], area[y]
        flat.pop(y, None)
        for z, length in border.pop(y).items():
            del border[z][y]
            if z != x:
                border[x][z] = border[z][x] = border[x].get(z, 0.0) + length
        version[x] += 1
        for z in sorted(border[x]):
            push(x, z)
    # The UV mesh: xatlas's vertices for the charts left as they were, new
    # ones for the merged charts.
    out_faces = uv_faces.copy()
    kept = np.ones(len(uv_source), dtype=bool)
    kept[uv_faces[np.concatenate([members[c] for c in flat] or [np.zeros(0, np.int64)])]] = False
    renumber = np.cumsum(kept) - 1
    pieces_source, pieces_uv = [uv_source[kept]], [uv[kept]]
    out_faces = renumber[uv_faces]
    offset = int(kept.sum())
    # Side by side, right of xatlas's layout: the UV-mesh packer takes UV
    # vertices at one position for one chart, so charts must not touch.
    corner_u = (uv[kept, 0].max() if kept.any() else 0.0) + 1.0
    for c in sorted(flat):
        corner, source, chart_uv = flat[c]
        out_faces[members[c]] = corner + offset
        pieces_source.append(source)
        pieces_uv.append(chart_uv - chart_uv.min(axis=0) + [corner_u, 0.0])
        corner_u += np.ptp(chart_uv[:, 0]) + 1.0
        offset += len(source)
    return np.concatenate(pieces_source), out_faces, np.concatenate(pieces_uv), len(members)
