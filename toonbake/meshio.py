"""Mesh files: the only module that loads or writes meshes (through trimesh
for reading; OBJ writing is a few exact lines of our own).

Meshes cross this module's boundary as :class:`Mesh`: plain float64/int64
arrays. A file's own vertex normals and UVs are kept exactly when present.

trimesh's quirks with malformed files, handled here before it sees them:

* Text that is not UTF-8 sends trimesh to the optional ``charset_normalizer``
  (absent: "No module named ..."). OBJ, OFF and ASCII STL are text whose
  content toonbake reads is ASCII, so undecodable bytes (in comments, names)
  are taken as Latin-1, which maps every byte and leaves numbers alone.
* A binary STL whose size does not match its triangle count is parsed as
  ASCII text; it is refused here with the sizes instead.
* A GLB container (header, chunk lengths and types, JSON, buffer views and
  accessors in range) is checked by :func:`toonbake.gltf.read_glb` and
  :func:`toonbake.gltf.check_document`, so the error says what is wrong
  rather than trimesh's IndexError or AssertionError.
"""

from __future__ import annotations

import io
import os
import struct
import warnings
from dataclasses import dataclass

import numpy as np

from toonbake.errors import MeshError

#: File types read by :func:`load_mesh`, by extension.
MESH_TYPES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")

#: Largest coordinate magnitude accepted. Embree and the rasteriser work in
#: float32 and multiply coordinates pairwise (edge cross products); float32
#: overflows past 3.4e38, i.e. coordinates past ~1.8e19.
MAX_COORDINATE = 1e18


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

    source = _source(path, ext)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # process=False keeps the file's vertex order and its normals; no
            # maintain_order, which pairs OBJ positions with the wrong UVs
            # when faces index them separately.
            if source is None:
                loaded = trimesh.load(path, file_type=ext[1:], process=False)
            else:
                resolver = trimesh.resolvers.FilePathResolver(os.path.abspath(path))
                loaded = trimesh.load(source, file_type=ext[1:], process=False, resolver=resolver)
            if isinstance(loaded, trimesh.Scene):
                if not loaded.geometry:
                    raise MeshError(f"{path}: no mesh found in the file")
                loaded = loaded.to_geometry()
    except MeshError:
        raise
    except Exception as exc:  # trimesh raises anything from ValueError to IndexError
        reason = str(exc).strip().splitlines()
        detail = reason[0] if reason else ""
        if not isinstance(exc, (ValueError, OSError)) or not detail:
            # "1" (a KeyError) or "" (an AssertionError) alone says nothing.
            detail = f"{type(exc).__name__}: {detail}" if detail else type(exc).__name__
        raise MeshError(f"{path}: cannot read mesh ({detail})") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"{path}: no faces (found {type(loaded).__name__.lower()} data only)")
    return _validated(path, loaded)


def _source(path: str, ext: str) -> io.BytesIO | None:
    """What trimesh should read instead of ``path`` (None: the file itself),
    or MeshError for the malformations of the module notes."""
    if ext not in (".obj", ".off", ".stl", ".glb"):
        return None
    with open(path, "rb") as fh:
        data = fh.read()
    if ext == ".glb":
        from toonbake.gltf import check_document, read_glb

        document, binary = read_glb(data, source=path)
        check_document(document, binary, source=path)
        return None
    if ext == ".stl":
        count = struct.unpack_from("<I", data, 80)[0] if len(data) >= 84 else None
        if count is not None and len(data) == 84 + 50 * count:
            return None  # binary; its 80-byte header is never decoded as text
        if not data.lstrip()[:5].lower() == b"solid":
            declared = f"the {count} triangles its header declares need {84 + 50 * count}" if count is not None else "a binary STL needs at least 84"
            raise MeshError(f"{path}: not an STL file (not ASCII 'solid ...', and {len(data)} bytes where {declared})")
    try:
        data.decode("utf-8")
        return None
    except UnicodeDecodeError:
        return io.BytesIO(data.decode("latin-1").encode("utf-8"))


def _validated(path: str, tm) -> Mesh:
    vertices = np.asarray(tm.vertices, dtype=np.float64)
    faces = np.asarray(tm.faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        raise MeshError(f"{path}: no faces")
    if len(vertices) == 0 or faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(f"{path}: face indices out of range")
    if not np.all(np.isfinite(vertices)):
        raise MeshError(f"{path}: non-finite vertex coordinates (NaN or inf)")
    if np.abs(vertices).max() > MAX_COORDINATE:
        raise MeshError(f"{path}: vertex coordinates up to {np.abs(vertices).max():.3g}, beyond the {MAX_COORDINATE:g} float32 ray casting can take")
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
