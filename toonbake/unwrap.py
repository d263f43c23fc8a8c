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

from dataclasses import dataclass

import numpy as np

from toonbake.errors import MeshError
from toonbake.geometry import corner_normals, face_normals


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
#: the charts of CAD meshes (fandisk), so "grown" tries both. The default
#: stays xatlas's own: "grown" costs UV stretch on some scans (the bunny's
#: doubles) and a few points of coverage (bench/bench_charts.py). The count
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
}
#: xatlas pack options tried in turn (the best layout is kept).
PACK_VARIANTS = (
    {"rotate_charts_to_axis": True, "bilinear": True},
    {"rotate_charts_to_axis": False, "bilinear": True},
    {"rotate_charts_to_axis": True, "bilinear": False, "blockAlign": True},
)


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
            raise ValueError(f"unknown chart preset {charts!r} (expected {', '.join(CHART_PRESETS)} or a cost > 0)") from None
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
) -> Unwrapped:
    """UV-unwrap a (low) mesh for a ``resolution``-square map with ``padding``
    texels between charts.

    ``charts`` is a :data:`CHART_PRESETS` name, or a number: xatlas's
    ``max_cost`` (larger: fewer, larger, more distorted charts; xatlas's own
    default is 2), or a dict of xatlas ChartOptions fields (for experiments)."""
    return unwrap_objects(
        [(vertices, faces)],
        resolution=resolution,
        padding=padding,
        crease_angle=crease_angle,
        max_stretch=max_stretch,
        pack_tries=pack_tries,
        search_steps=search_steps,
        charts=charts,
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

    split, area = [], 0.0
    for vertices, faces in objects:
        vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        area += float((0.5 * np.linalg.norm(face_normals(vertices, faces), axis=1)).sum())
        positions, normals, split_faces, source = _split_at_creases(vertices, faces, crease_angle)
        split.append(
            (np.ascontiguousarray(positions, dtype=np.float32), np.ascontiguousarray(split_faces, dtype=np.uint32), np.ascontiguousarray(normals, dtype=np.float32), source)
        )
    if not area > 0:
        raise MeshError("cannot unwrap a mesh of zero area")

    # 1. Charts, once: segmentation and parameterisation are the expensive
    # part (seconds at 20k faces) and do not depend on the packing scale.
    free = xatlas.PackOptions()
    free.resolution = 0
    free.padding = 0
    free.texels_per_unit = 0.0
    atlas = None
    for fields in chart_options(charts):
        candidate = xatlas.Atlas()
        for positions32, indices, normals32, _ in split:
            candidate.add_mesh(positions32, indices, normals32)
        copts = xatlas.ChartOptions()
        for key, value in fields.items():
            setattr(copts, key, value)
        candidate.generate(copts, free)
        if atlas is None or candidate.chart_count < atlas.chart_count:
            atlas = candidate
    charts = int(atlas.chart_count)
    chart_meshes = []
    for m in range(len(split)):
        vmap1, faces1, uv1 = atlas.get_mesh(m)
        faces1 = np.asarray(faces1, dtype=np.int64).reshape(-1, 3)
        # Chart UVs in mesh units (xatlas normalised them by its atlas size).
        chart_uv = np.asarray(uv1, dtype=np.float64) * [atlas.width, atlas.height] / atlas.texels_per_unit
        chart_meshes.append((np.asarray(vmap1, dtype=np.int64), np.ascontiguousarray(chart_uv, dtype=np.float32), np.ascontiguousarray(faces1, dtype=np.uint32)))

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
        uvs = [np.asarray(packed.get_mesh(m)[2], dtype=np.float64) * [packed.width / pack_res, packed.height / pack_res] for m in range(len(chart_meshes))]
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
    best = None
    for variant in PACK_VARIANTS[: max(1, pack_tries)]:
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
        if found is None:
            continue
        uvs, scale = layout(found[1])
        # Chart area in map units: the covered fraction of the map.
        covered = 0.0
        for m, u in enumerate(uvs):
            c = u[np.asarray(found[1].get_mesh(m)[1], dtype=np.int64).reshape(-1, 3)]
            covered += 0.5 * np.abs((c[:, 1, 0] - c[:, 0, 0]) * (c[:, 2, 1] - c[:, 0, 1]) - (c[:, 1, 1] - c[:, 0, 1]) * (c[:, 2, 0] - c[:, 0, 0])).sum()
        if best is None or covered > best[0]:
            best = (covered, found[0] * scale, found[1], uvs)
    if best is None:
        raise MeshError(f"--size {resolution}: xatlas could not pack the low mesh's {charts} charts into a {pack_res}x{pack_res} map; use a larger --size or fewer --faces")
    _, tpu, packed, uvs = best
    tpu *= resolution / pack_res
    out = []
    for m, (vmap1, _, _) in enumerate(chart_meshes):
        vmap2, out_faces, _ = packed.get_mesh(m)
        out.append(
            Unwrapped(
                source=split[m][3][vmap1[np.asarray(vmap2, dtype=np.int64)]],
                faces=np.asarray(out_faces, dtype=np.int64).reshape(-1, 3),
                uvs=uvs[m],
                charts=charts,
                texels_per_unit=float(tpu),
                utilization=float(packed.utilization),
            )
        )
    return out
