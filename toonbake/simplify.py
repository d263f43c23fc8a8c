"""Quadric edge-collapse decimation (fast-simplification, imported here only)."""

from __future__ import annotations

import numpy as np

from toonbake.errors import MeshError
from toonbake.geometry import weld


def decimate(vertices: np.ndarray, faces: np.ndarray, face_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Simplify to about ``face_count`` faces by quadric edge collapse.

    The surface is welded first: files split vertices at UV and normal seams,
    and the decimator would treat every such seam as a border and tear it
    open. Returns ``(vertices (V, 3) float64, faces (F, 3) int64)`` with
    degenerate and unreferenced elements removed.
    """
    import fast_simplification

    unique, index = weld(vertices)
    welded = index[np.asarray(faces)]
    good = (welded[:, 0] != welded[:, 1]) & (welded[:, 1] != welded[:, 2]) & (welded[:, 0] != welded[:, 2])
    welded = welded[good]
    if face_count >= len(welded):
        raise MeshError(f"cannot decimate {len(welded)} faces to {face_count}")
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
