"""Quadric edge-collapse decimation: fast-simplification and meshoptimizer,
each imported here only. bench/bench_decimate.py compares them on speed,
Hausdorff distance and the bake's normal error."""

from __future__ import annotations

import numpy as np

from toonbake.errors import MeshError, OptionError
from toonbake.geometry import weld

#: The decimators :func:`decimate` offers, the default first.
DECIMATORS = ("fast-simplification", "meshoptimizer")


def decimate(
    vertices: np.ndarray, faces: np.ndarray, face_count: int, *, decimator: str = DECIMATORS[0]
) -> tuple[np.ndarray, np.ndarray]:
    """Simplify to about ``face_count`` faces by quadric edge collapse.

    The surface is welded first: files split vertices at UV and normal seams,
    and the decimator would treat every such seam as a border and tear it
    open. Returns ``(vertices (V, 3) float64, faces (F, 3) int64)`` with
    degenerate and unreferenced elements removed.

    ``decimator``: one of :data:`DECIMATORS`. fast-simplification places
    each collapsed vertex at its quadric's optimum; meshoptimizer keeps a
    subset of the input vertices (its positions are float32 inside).
    """
    if decimator not in DECIMATORS:
        raise ValueError(f"decimator must be one of {', '.join(DECIMATORS)}, not {decimator!r}")
    unique, index = weld(vertices)
    welded = index[np.asarray(faces)]
    good = (welded[:, 0] != welded[:, 1]) & (welded[:, 1] != welded[:, 2]) & (welded[:, 0] != welded[:, 2])
    welded = welded[good]
    if face_count >= len(welded):
        raise MeshError(f"cannot decimate {len(welded)} faces to {face_count}")
    if decimator == "meshoptimizer":
        points, tris = _meshoptimizer(unique, welded, int(face_count))
    else:
        points, tris = _fast_simplification(unique, welded, int(face_count))
    points = np.asarray(points, dtype=np.float64)
    tris = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    c = points[tris]
    area2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    tris = tris[area2 > 0]
    used, remap = np.unique(tris, return_inverse=True)
    if len(tris) == 0:
        raise MeshError("decimation left no faces")
    return points[used], remap.reshape(-1, 3)


#: Welded meshes of at least this many faces, decimated to at most 1/32 of
#: them, are decimated by fast-simplification in two stages
#: (:func:`_fast_simplification`).
TWO_STAGE_FACES = 200_000
#: The first stage's face count, as a multiple of the target.
FIRST_STAGE = 4


def _fast_simplification(points: np.ndarray, tris: np.ndarray, face_count: int):
    """fast-simplification's quadric collapse, for large meshes in two
    stages: the two halves of the mesh (either side of the median face
    centroid along its longest axis) each to ``FIRST_STAGE * face_count / 2``
    faces side by side (:func:`toonbake.forks.forked_map`), the cut between
    them kept (``preserve_border``), then the joined halves to
    ``face_count``. Measured on the bumpy spheres (bench/bench_decimate.py):
    1.3M -> 8000 faces in 2.3-3.8 s instead of 3.6-6.0 s, 328k -> 5000 in
    0.85 s instead of 1.02 s, and closer to the high mesh both times
    (Hausdorff 0.0019 against 0.0036 of the diagonal, the baked normals'
    p99 error 0.084 against 0.149 degrees): one pass from a million faces collapses on an error
    threshold that grows per sweep, and reaches the target with the later,
    coarser thresholds."""
    import fast_simplification

    if len(tris) < TWO_STAGE_FACES or len(tris) < 32 * face_count:
        return fast_simplification.simplify(points, tris, target_count=face_count)
    from toonbake.forks import forked_map

    axis = int(np.argmax(np.ptp(points, axis=0)))
    centre = points[:, axis][tris].sum(axis=1)  # 3x the centroid's coordinate
    left = centre < np.median(centre)
    share = FIRST_STAGE * face_count // 2
    if abs(2 * int(np.count_nonzero(left)) - len(tris)) > len(tris) // 8:
        # Many centroids on the median (a flat ground plane): halves by rank
        # instead, ties in face order, so neither half is too small.
        left = np.zeros(len(tris), dtype=bool)
        left[np.argsort(centre, kind="stable")[: len(tris) // 2]] = True

    def half(side: bool):
        faces = tris[left == side]
        used = np.zeros(len(points), dtype=bool)
        used[faces] = True
        local = np.cumsum(used) - 1
        return fast_simplification.simplify(points[used], local[faces], target_count=share, preserve_border=True)

    (pa, fa), (pb, fb) = forked_map(half, [True, False])
    # The cut's vertices are the input's, unmoved on both sides: they weld.
    joined, index = weld(np.concatenate([pa, pb]))
    faces = index[np.concatenate([fa, np.asarray(fb) + len(pa)])]
    return fast_simplification.simplify(joined, faces, target_count=face_count)


def _meshoptimizer(points: np.ndarray, tris: np.ndarray, face_count: int):
    """meshoptimizer's simplifier: it keeps input vertices, so the output
    positions are the float64 input ones. ``target_error`` 1 (the whole
    extent) lets the face count alone stop it."""
    try:
        import meshoptimizer
    except ImportError:
        raise OptionError(
            "decimator",
            "meshoptimizer needs the meshoptimizer package (pip install 'toonbake[meshoptimizer]'; it builds from source)",
        ) from None

    indices = np.ascontiguousarray(tris, dtype=np.uint32).reshape(-1)
    positions = np.ascontiguousarray(points, dtype=np.float32)
    out = np.zeros(len(indices), dtype=np.uint32)
    count = meshoptimizer.simplify(out, indices, positions, target_index_count=3 * face_count, target_error=1.0)
    return points, out[:count].astype(np.int64).reshape(-1, 3)
