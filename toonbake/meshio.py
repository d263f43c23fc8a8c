"""Mesh files: the only module that loads or writes meshes (through trimesh
for reading; OBJ writing is a few exact lines of our own).

Meshes cross this module's boundary as :class:`Mesh`: plain float64/int64
arrays. A file's own vertex normals and UVs are kept exactly when present.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass

import numpy as np

from toonbake.errors import MeshError

#: File types read by :func:`load_mesh`, by extension.
MESH_TYPES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh.

    vertices : (V, 3) float64
    faces : (F, 3) int64, indices into ``vertices``
    normals : (V, 3) float64 unit vectors from the file, or None
    uvs : (V, 2) float64 texture coordinates (OBJ convention, v up), or None
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None

    @property
    def corners(self) -> np.ndarray:
        """(F, 3, 3) float64: the positions of each face's corners."""
        return self.vertices[self.faces]

    def replace(self, **changes) -> "Mesh":
        fields = dict(vertices=self.vertices, faces=self.faces, normals=self.normals, uvs=self.uvs)
        fields.update(changes)
        return Mesh(**fields)


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Load and validate a triangle mesh; a scene is merged in world space.

    Raises MeshError naming the file when it cannot be read, is empty, has no
    faces, has non-finite vertices or has zero total area.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if not os.path.isfile(path):
        raise MeshError(f"{path}: no such file")
    if ext not in MESH_TYPES:
        raise MeshError(f"{path}: unknown mesh type {ext or '(none)'!r}; use one of {', '.join(MESH_TYPES)}")
    if os.path.getsize(path) == 0:
        raise MeshError(f"{path}: file is empty")
    import trimesh

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # process=False keeps the file's vertex order and its normals; no
            # maintain_order, which pairs OBJ positions with the wrong UVs
            # when faces index them separately.
            loaded = trimesh.load(path, file_type=ext[1:], process=False)
            if isinstance(loaded, trimesh.Scene):
                if not loaded.geometry:
                    raise MeshError(f"{path}: no mesh found in the file")
                loaded = loaded.to_geometry()
    except MeshError:
        raise
    except Exception as exc:  # trimesh raises anything from ValueError to IndexError
        reason = str(exc).strip().splitlines()
        raise MeshError(f"{path}: cannot read mesh ({reason[0] if reason else type(exc).__name__})") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"{path}: no faces (found {type(loaded).__name__.lower()} data only)")
    return _validated(path, loaded)


def _validated(path: str, tm) -> Mesh:
    vertices = np.asarray(tm.vertices, dtype=np.float64)
    faces = np.asarray(tm.faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        raise MeshError(f"{path}: no faces")
    if len(vertices) == 0 or faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(f"{path}: face indices out of range")
    if not np.all(np.isfinite(vertices)):
        raise MeshError(f"{path}: non-finite vertex coordinates (NaN or inf)")
    corners = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1).sum()
    if not area > 0:
        raise MeshError(f"{path}: zero total area")

    normals = None
    if "vertex_normals" in tm._cache:  # present only when the file stored them
        n = np.asarray(tm.vertex_normals, dtype=np.float64)
        length = np.linalg.norm(n, axis=1)
        if n.shape == vertices.shape and np.all(np.isfinite(n)) and np.all(length > 1e-12):
            normals = n / length[:, None]
    uvs = None
    uv = getattr(tm.visual, "uv", None)
    if uv is not None and len(uv) == len(vertices):
        uv = np.asarray(uv, dtype=np.float64)
        if not np.all(np.isfinite(uv)):
            raise MeshError(f"{path}: non-finite texture coordinates")
        uvs = uv
    return Mesh(vertices=vertices, faces=faces, normals=normals, uvs=uvs)


def _format_rows(prefix: str, values: np.ndarray) -> str:
    # repr() is the shortest text that reads back as the same float64, so
    # coordinates (UVs above all) survive a write/read round trip exactly.
    values = np.asarray(values, dtype=np.float64) + 0.0  # no "-0.0" in files
    return "\n".join(prefix + " " + " ".join(map(repr, row)) for row in values.tolist())


def write_obj(path: str | os.PathLike, mesh: Mesh, *, header: str = "") -> None:
    """Write a Wavefront OBJ with positions, UVs (vt) and normals (vn) sharing
    one index per corner (``f a/a/a``), exactly and deterministically."""
    parts = [f"# {line}" for line in header.splitlines()] if header else []
    parts.append(_format_rows("v", mesh.vertices))
    if mesh.uvs is not None:
        parts.append(_format_rows("vt", mesh.uvs))
    if mesh.normals is not None:
        parts.append(_format_rows("vn", mesh.normals))
    idx = mesh.faces + 1
    if mesh.uvs is not None and mesh.normals is not None:
        face_fmt = "f %d/%d/%d %d/%d/%d %d/%d/%d"
        cols = np.repeat(idx, 3, axis=1)
    elif mesh.uvs is not None:
        face_fmt = "f %d/%d %d/%d %d/%d"
        cols = np.repeat(idx, 2, axis=1)
    elif mesh.normals is not None:
        face_fmt = "f %d//%d %d//%d %d//%d"
        cols = np.repeat(idx, 2, axis=1)
    else:
        face_fmt = "f %d %d %d"
        cols = idx
    parts.append("\n".join(face_fmt % tuple(row) for row in cols.tolist()))
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        fh.write("\n".join(p for p in parts if p))
        fh.write("\n")
