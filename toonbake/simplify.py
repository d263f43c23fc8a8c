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
        import fast_simplification

        points, tris = fast_simplification.simplify(unique, welded, target_count=int(face_count))
    points = np.asarray(points, dtype=np.float64)
    tris = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    c = points[tris]
    area2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    tris = tris[area2 > 0]
    used, remap = np.unique(tris, return_inverse=True)
    if len(tris) == 0:
        raise MeshError("decimation left no faces")
    return points[used], remap.reshape(-1, 3)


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
