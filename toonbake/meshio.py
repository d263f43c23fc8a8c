"""Mesh files: the only module that loads or writes meshes. trimesh reads
OBJ, PLY, STL, OFF and glTF; assimp (the ``assimp-py`` wheel, which bundles
the library) reads FBX, COLLADA and 3DS; ``plyfile`` reads the triangle
strips of PLY files that trimesh sees as point clouds. OBJ writing is a few
exact lines of our own. The common forms of OBJ and binary PLY are read by
:mod:`toonbake.fastload` first (3-6x faster, the same arrays bit for bit,
without importing trimesh); every other form goes to trimesh as before.

Meshes cross this module's boundary as :class:`Mesh`: plain float64/int64
arrays. A file's own vertex normals and UVs are kept exactly when present.
Its colour (vertex colours, or the one base-colour texture its OBJ material
or glTF material names) comes as :class:`Colour`, for the albedo map; a
texture that cannot be used does not stop the mesh loading, it is recorded
as the colour's ``problem`` and reported when an albedo map is asked for.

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

Axes and units of assimp's formats are assimp's: COLLADA's ``<up_axis>``
(Z_UP, X_UP) and FBX's axis settings are turned to Y up and COLLADA's
``<unit>`` scaled to metres (so a COLLADA scene is what Blender's OBJ and
glTF exports of it hold: Y up, metres), while FBX's UnitScaleFactor is not
applied (coordinates as stored: Blender's default FBX is in centimetres).

assimp's, handled likewise:

* A COLLADA index list (``<p>``, ``<v>``, ``<vcount>``) holding anything
  but digits (``nan``, ``1.5``, ``-1``) makes assimp's parser stop without
  advancing and append indices until memory runs out (a minute, then
  ``std::bad_alloc``); such lists are refused here first.
* assimp's error text is global and not cleared: a file that parses but
  holds no scene may be reported with an earlier file's reason, so the
  path in our message is the only part to trust (see :func:`_load_assimp`).
"""

from __future__ import annotations

import io
import os
import re
import struct
import warnings
from dataclasses import dataclass

import numpy as np

from toonbake.errors import MeshError

#: File types read through assimp, by extension.
ASSIMP_TYPES = (".fbx", ".dae", ".3ds")

#: File types read by :func:`load_mesh`, by extension.
MESH_TYPES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf") + ASSIMP_TYPES

#: Largest coordinate magnitude accepted. Embree and the rasteriser work in
#: float32 and multiply coordinates pairwise (edge cross products); float32
#: overflows past 3.4e38, i.e. coordinates past ~1.8e19.
MAX_COORDINATE = 1e18


@dataclass(frozen=True)
class Colour:
    """A mesh's colour: per-vertex, or a base-colour texture the file names.

    vertex : (V, 4) float32 linear RGBA per vertex (the transfer function
        of its source undone), or None
    texture : the texture's file path (or a name for ``texture_data``), or
        None; looked up at the mesh's ``uvs``. Only named here: it is read
        when an albedo map is baked (:func:`toonbake.albedo.texture_image`),
        so loading a mesh costs what it did.
    texture_data : the texture file's bytes when the mesh file embeds it, or None
    factor : (4,) linear RGBA the texture is multiplied by (glTF
        ``baseColorFactor``), or None
    srgb : the texture is sRGB whatever its file says (glTF's base colour)
    source : what it came from, for the report ("vertex colours", a file name)
    origin : the mesh file, for errors
    problem : why the colour the file names cannot be used (then ``vertex``
        and ``texture`` are None), naming the file; else None
    """

    vertex: np.ndarray | None = None
    texture: str | None = None
    texture_data: bytes | None = None
    factor: tuple | None = None
    srgb: bool = False
    source: str = ""
    origin: str = ""
    problem: str | None = None


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh.

    vertices : (V, 3) float64
    faces : (F, 3) int64, indices into ``vertices``
    normals : (V, 3) float64 unit vectors from the file, or None
    uvs : (V, 2) float64 texture coordinates (OBJ convention, v up), or None
    colour : the file's vertex colours or base-colour texture, or None
    groups : the names of the file's objects (OBJ ``o``, else ``g``; glTF,
        FBX, COLLADA and 3DS nodes), in order, when it has more than one;
        else None
    face_group : (F,) int32 each face's index into ``groups``, or None
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    colour: Colour | None = None
    groups: tuple[str, ...] | None = None
    face_group: np.ndarray | None = None

    @property
    def corners(self) -> np.ndarray:
        """(F, 3, 3) float64: the positions of each face's corners."""
        return self.vertices[self.faces]

    def replace(self, **changes) -> Mesh:
        """A copy with ``changes``. New vertices drop per-vertex colours not
        given with them (they belonged to the old vertices)."""
        fields = dict(
            vertices=self.vertices,
            faces=self.faces,
            normals=self.normals,
            uvs=self.uvs,
            colour=self.colour,
            groups=self.groups,
            face_group=self.face_group,
        )
        if (
            "vertices" in changes
            and "colour" not in changes
            and self.colour is not None
            and self.colour.vertex is not None
        ):
            fields["colour"] = None
        if (
            "faces" in changes
            and "face_group" not in changes
            and self.face_group is not None
            and len(changes["faces"]) != len(self.face_group)
        ):
            fields["groups"] = fields["face_group"] = None  # other faces: the objects are unknown
        fields.update(changes)
        return Mesh(**fields)


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Load and validate a triangle mesh; a scene is merged in world space.

    Parameters
    ----------
    path : str or os.PathLike
        OBJ, PLY, STL, OFF, glTF/GLB, FBX, COLLADA or 3DS
        (:data:`MESH_TYPES`).

    Returns
    -------
    Mesh
        Its vertices, faces and, where the file has them, normals, UVs,
        colours and object groups, kept exactly.

    Raises MeshError naming the file when it cannot be read, is empty, has no
    faces, has non-finite vertices or has zero total area.

    Examples
    --------
    >>> import os, tempfile, toonbake
    >>> path = os.path.join(tempfile.mkdtemp(), "quad.obj")
    >>> with open(path, "w") as fh:
    ...     _ = fh.write("v 0 0 0\\nv 1 0 0\\nv 1 1 0\\nv 0 1 0\\nf 1 2 3\\nf 1 3 4\\n")
    >>> mesh = toonbake.load_mesh(path)
    >>> mesh.vertices.shape, mesh.faces.tolist(), mesh.uvs is None
    ((4, 3), [[0, 1, 2], [0, 2, 3]], True)
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if not os.path.isfile(path):
        raise MeshError(f"{path}: no such file")
    if ext not in MESH_TYPES:
        raise MeshError(f"{path}: unknown mesh type {ext or '(none)'!r}; use one of {', '.join(MESH_TYPES)}")
    if os.path.getsize(path) == 0:
        raise MeshError(f"{path}: file is empty")
    if ext == ".dae":
        _check_collada_indices(path)
    if ext in ASSIMP_TYPES:
        *arrays, groups = _load_assimp(path)
        mesh = _validated_arrays(path, *arrays)
        return mesh if groups is None else mesh.replace(groups=groups[0], face_group=groups[1])
    if ext == ".ply" and _ply_has_strips(path):
        return _validated_arrays(path, *_load_ply_strips(path))
    fast = _load_fast(path, ext)
    if fast is not None:
        return fast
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
            groups = None
            if isinstance(loaded, trimesh.Scene):
                if not loaded.geometry:
                    raise MeshError(f"{path}: no mesh found in the file")
                if ext in (".glb", ".gltf"):
                    groups = _scene_groups(loaded)
                loaded = loaded.to_geometry()
    except MeshError:
        raise
    except Exception as exc:  # trimesh raises anything from ValueError to IndexError
        reason = str(exc).strip().splitlines()
        detail = reason[0] if reason else ""
        bounds = re.fullmatch(r"index (-?\d+) is out of bounds for axis 0 with size (\d+)", detail)
        if isinstance(exc, IndexError) and bounds:
            # numpy's words for a face index past the end of the vertex (or
            # UV/normal) list: say it in the file's terms.
            detail = f"a face index is out of range; the list it indexes holds {bounds.group(2)}"
        elif not isinstance(exc, (ValueError, OSError)) or not detail:
            # "1" (a KeyError) or "" (an AssertionError) alone says nothing.
            detail = f"{type(exc).__name__}: {detail}" if detail else type(exc).__name__
        raise MeshError(f"{path}: cannot read mesh ({detail})") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"{path}: no faces (found {type(loaded).__name__.lower()} data only)")
    mesh = _validated(path, loaded)
    if ext == ".obj":
        groups = _obj_groups(path, source, mesh)
    if groups is not None and len(groups[1]) == len(mesh.faces):
        mesh = mesh.replace(groups=groups[0], face_group=groups[1])
    return mesh


def _load_fast(path: str, ext: str) -> Mesh | None:
    """The mesh through :mod:`toonbake.fastload` (the very arrays the trimesh
    path gives, without importing trimesh), or None when the file is not
    of a form it reads: then trimesh reads it."""
    from toonbake import fastload

    if ext == ".ply":
        arrays = fastload.read_ply(path)
        return None if arrays is None else _validated_arrays(path, *arrays)
    if ext != ".obj":
        return None
    with open(path, "rb") as fh:
        data = fh.read()
    arrays = fastload.read_obj(data)
    if arrays is None:
        return None
    vertices, faces, normals, uvs, marks, in_file_order = arrays
    mesh = _validated_arrays(path, vertices, faces, normals, uvs)
    colour = _colour(path, None, mesh)  # no vertex colours: those files go through trimesh
    if colour is not None:
        mesh = mesh.replace(colour=colour)
    groups = fastload.object_groups(data, marks, len(faces)) if in_file_order else "ask"
    if groups == "ask" or (groups is not None and _repeated_across(mesh, groups[1])):
        groups = _obj_groups(path, _source(path, ext), mesh) if marks else None
    if groups is not None and len(groups[1]) == len(mesh.faces):
        mesh = mesh.replace(groups=groups[0], face_group=groups[1])
    return mesh


def _repeated_across(mesh: Mesh, face_group: np.ndarray) -> bool:
    """True when two faces of different objects have the same corners:
    :func:`_obj_groups` then picks one of them by its own order, so only it
    can say which."""
    keys = _face_keys(mesh.corners)
    order = np.argsort(keys, kind="stable")
    keys, ids = keys[order], face_group[order]
    return bool(np.any((keys[1:] == keys[:-1]) & (ids[1:] != ids[:-1])))


def _scene_groups(scene) -> tuple[tuple[str, ...], np.ndarray] | None:
    """(names, (F,) int32 face object) of a trimesh Scene's triangle meshes
    in the order ``to_geometry`` concatenates them (its graph's geometry
    nodes), named by node; None with fewer than two."""
    import trimesh

    names, counts = [], []
    for node in scene.graph.nodes_geometry:
        geometry = scene.geometry[scene.graph[node][1]]
        if isinstance(geometry, trimesh.Trimesh):
            names.append(str(node))
            counts.append(len(geometry.faces))
    if len(names) < 2:
        return None
    return tuple(names), np.repeat(np.arange(len(names), dtype=np.int32), counts)


def _face_keys(corners: np.ndarray) -> np.ndarray:
    """(F,) opaque keys of triangles (F, 3, 3) by their corner positions,
    whatever corner comes first."""
    f = len(corners)
    flat = corners.reshape(-1, 3)
    order = np.lexsort((flat[:, 2], flat[:, 1], flat[:, 0], np.repeat(np.arange(f), 3)))
    rows = np.ascontiguousarray(flat[order].reshape(f, 9), dtype=np.float64)
    return rows.view(np.dtype((np.void, 72))).reshape(-1)


def _obj_groups(path: str, source, mesh: Mesh) -> tuple[tuple[str, ...], np.ndarray] | None:
    """The objects of an OBJ file (``o`` names; ``g`` names when it has no
    ``o``), as :func:`_scene_groups`; None with fewer than two. trimesh
    splits objects in an order of its own (and only by ``o``): each of the
    mesh's faces is found in them by its corner positions."""
    import re

    import trimesh

    with open(path, "rb") as fh:
        data = fh.read()
    objects = re.findall(rb"^o[ \t]+\S", data, flags=re.M)
    if not objects:
        if len(re.findall(rb"^g[ \t]+\S", data, flags=re.M)) < 2:
            return None
        data = re.sub(rb"^g([ \t]+\S)", rb"o\1", data, flags=re.M)
    elif len(objects) < 2:
        return None
    text = data.decode("latin-1").encode("utf-8") if source is not None else data
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = trimesh.load(
                io.BytesIO(text),
                file_type="obj",
                process=False,
                split_objects=True,
                group_material=False,
                skip_materials=True,
            )
    except Exception:
        return None
    if not isinstance(scene, trimesh.Scene):
        return None
    names, keys, ids = [], [], []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        g = scene.geometry[name]
        if not isinstance(g, trimesh.Trimesh) or len(g.faces) == 0:
            continue
        keys.append(_face_keys(np.asarray(g.vertices, np.float64)[g.faces]))
        ids.append(np.full(len(g.faces), len(names), np.int32))
        names.append(str(name))
    if len(names) < 2:
        return None
    # Names in file order (trimesh's is its own), for a deterministic report.
    first = {n: data.find(b"o " + n.encode("utf-8", "replace")) for n in names}
    rank = np.argsort(np.argsort([first[n] for n in names], kind="stable"), kind="stable").astype(np.int32)
    names = [names[i] for i in np.argsort(rank, kind="stable")]
    keys = np.concatenate(keys)
    ids = rank[np.concatenate(ids)]
    order = np.argsort(keys, kind="stable")
    want = _face_keys(mesh.corners)
    at = np.searchsorted(keys[order], want)
    at = np.minimum(at, len(keys) - 1)
    if not np.array_equal(keys[order][at], want):
        return None
    return tuple(names), ids[order][at]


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
            declared = (
                f"the {count} triangles its header declares need {84 + 50 * count}"
                if count is not None
                else "a binary STL needs at least 84"
            )
            raise MeshError(f"{path}: not an STL file (not ASCII 'solid ...', and {len(data)} bytes where {declared})")
    try:
        data.decode("utf-8")
        return None
    except UnicodeDecodeError:
        return io.BytesIO(data.decode("latin-1").encode("utf-8"))


def _validated(path: str, tm) -> Mesh:
    normals = None
    if "vertex_normals" in tm._cache:  # present only when the file stored them
        normals = tm.vertex_normals
    mesh = _validated_arrays(path, tm.vertices, tm.faces, normals, getattr(tm.visual, "uv", None))
    colour = _colour(path, tm, mesh)
    return mesh if colour is None else mesh.replace(colour=colour)


def _colour(path: str, tm, mesh: Mesh) -> Colour | None:
    """The colour of a mesh trimesh loaded: the base-colour texture its
    material names (read, through :mod:`toonbake.imageio` so that EXR
    textures and colour spaces are handled as everywhere else, only when
    an albedo map is baked), else its
    vertex colours. trimesh's vertex colours are uint8 as the file stored
    them: sRGB in PLY and OBJ (8-bit display values by custom), linear in
    glTF (``COLOR_0`` is linear by the specification)."""
    from toonbake import albedo

    ext = os.path.splitext(path)[1].lower()
    texture = None
    try:
        if ext == ".obj":
            texture = albedo.obj_texture(path)
        elif ext in (".gltf", ".glb") and getattr(tm.visual, "uv", None) is not None:
            # Only then can a texture apply; spares reading a large file twice.
            texture = albedo.gltf_texture(path)
    except Exception as exc:  # a malformed MTL or glTF material must not stop the mesh loading
        return Colour(problem=f"{path}: cannot find its base-colour texture ({exc})")
    if texture is not None:
        if isinstance(texture, Colour):  # a problem found on the way
            return texture
        if mesh.uvs is None:
            return Colour(problem=f"{path}: has a base-colour texture but no texture coordinates")
        return texture
    visual = getattr(tm, "visual", None)
    if getattr(visual, "kind", None) == "vertex":
        rgba = np.asarray(visual.vertex_colors, dtype=np.float32)[:, :4] / np.float32(255.0)
        if len(rgba) == len(mesh.vertices):
            return albedo.vertex_colour(rgba, linear=ext in (".gltf", ".glb"))
    return None


def _validated_arrays(path: str, vertices, faces, normals, uv) -> Mesh:
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        raise MeshError(f"{path}: no faces")
    if len(vertices) == 0 or faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(f"{path}: face indices out of range")
    if not np.all(np.isfinite(vertices)):
        raise MeshError(f"{path}: non-finite vertex coordinates (NaN or inf)")
    if np.abs(vertices).max() > MAX_COORDINATE:
        raise MeshError(
            f"{path}: vertex coordinates up to {np.abs(vertices).max():.3g}, beyond the {MAX_COORDINATE:g} float32 ray casting can take"
        )
    corners = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1).sum()
    if not area > 0:
        raise MeshError(f"{path}: zero total area")

    if normals is not None:
        n = np.asarray(normals, dtype=np.float64)
        length = np.linalg.norm(n, axis=1)
        normals = None
        if n.shape == vertices.shape and np.all(np.isfinite(n)) and np.all(length > 1e-12):
            normals = n / length[:, None]
    uvs = None
    if uv is not None and len(uv) == len(vertices):
        uv = np.asarray(uv, dtype=np.float64)
        if not np.all(np.isfinite(uv)):
            raise MeshError(f"{path}: non-finite texture coordinates")
        uvs = uv
    return Mesh(vertices=vertices, faces=faces, normals=normals, uvs=uvs)


_COLLADA_INDEX_LIST = re.compile(rb"<(p|v|vcount)(?:\s[^>]*)?>([^<]*)<")
_NOT_DIGIT = re.compile(rb"\S*[^\s0-9]\S*")  # the whole token, for the message


def _check_collada_indices(path: str) -> None:
    """MeshError when an index list of a COLLADA file holds a token that is
    not a non-negative integer (the module notes: assimp would spin on it)."""
    with open(path, "rb") as fh:
        data = fh.read()
    for m in _COLLADA_INDEX_LIST.finditer(data):
        bad = _NOT_DIGIT.search(m.group(2))
        if bad:
            token = bad.group(0).decode("latin-1")[:20]
            raise MeshError(
                f"{path}: cannot read mesh (<{m.group(1).decode()}> holds {token!r} where an index belongs)"
            )


def _load_assimp(path: str):
    """(vertices (V, 3), faces (F, 3), normals (V, 3) or None, uvs (V, 2) or
    None, groups) of every triangle mesh of an assimp scene, in world space;
    ``groups`` is (node names, (F,) int32 each face's) with two or more
    named nodes holding meshes, else None."""
    import assimp_py

    # No step that joins, generates, flips or smooths anything, so normals
    # and UVs stay as the file has them. The node transforms are applied
    # here (assimp's PreTransformVertices would too, but it merges the
    # nodes' meshes, and with them the objects bake groups pair).
    flags = assimp_py.Process_Triangulate | assimp_py.Process_SortByPType | assimp_py.Process_ValidateDataStructure
    try:
        scene = assimp_py.import_file(path, flags)
    except Exception as exc:  # RuntimeError("Assimp error loading '<path>': <reason>")
        reason = str(exc).split("': ", 1)[-1].strip().splitlines()
        # assimp says nothing when a file parsed but held no scene; its error
        # text is global and not cleared, so a later failure of that kind may
        # repeat an earlier file's reason. The path, ours, is always right.
        if not reason:
            raise MeshError(f"{path}: no mesh found in the file") from None
        raise MeshError(f"{path}: cannot read mesh ({reason[0]})") from None
    # The arrays are memoryviews into the scene's C memory, freed with the
    # scene: copy each before `scene` can go.
    # A file's non-finite or huge transform makes NaN or inf quietly; the
    # validation then names the file, once, without numpy's warnings.
    with np.errstate(all="ignore"):
        parts, names = _scene_parts(path, scene)
    del scene
    if not parts:
        raise MeshError(f"{path}: no mesh found in the file")
    offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    vertices = np.concatenate([p[0] for p in parts])
    faces = np.concatenate([p[1] + o for p, o in zip(parts, offsets)])
    # A channel counts only when every mesh has it, as trimesh merges scenes.
    normals = np.concatenate([p[2] for p in parts]) if all(p[2] is not None for p in parts) else None
    uvs = np.concatenate([p[3] for p in parts]) if all(p[3] is not None for p in parts) else None
    groups = None
    unique = list(dict.fromkeys(names))  # node names in file order; a node's meshes are one object
    if len(unique) >= 2:
        groups = (
            tuple(unique),
            np.repeat(np.array([unique.index(n) for n in names], np.int32), [len(p[1]) for p in parts]),
        )
    return (*_welded(vertices, faces, normals, uvs), groups)


def _scene_parts(path: str, scene):
    """``(parts, names)``: (vertices, faces, normals or None, uvs or None)
    of each triangle mesh of each node of an assimp scene, its node's world
    transform applied, and the node's name."""
    parts, names = [], []
    meshes = scene.meshes
    stack = [(scene.root_node, np.eye(4))]
    while stack:  # depth first, children in file order
        node, parent = stack.pop()
        world = parent @ np.asarray(node.transformation, dtype=np.float64).reshape(4, 4)  # column vectors
        for index in node.mesh_indices:
            m = meshes[index]
            if m.num_faces == 0 or m.num_indices != 3 * m.num_faces:
                continue  # points and lines (SortByPType puts them in meshes of their own)
            linear = world[:3, :3]
            v = np.frombuffer(m.vertices, dtype=np.float32).reshape(-1, 3).astype(np.float64) @ linear.T + world[:3, 3]
            f = np.frombuffer(m.indices, dtype=np.uint32).reshape(-1, 3).astype(np.int64)
            n = None
            if m.normals is not None and len(m.normals):
                # Normals by the inverse transpose (renormalised with the rest
                # in _validated_arrays).
                try:
                    inverse = np.linalg.inv(linear)
                except np.linalg.LinAlgError:
                    raise MeshError(
                        f"{path}: cannot read mesh (node {str(node.name)!r} has a singular transform)"
                    ) from None
                n = np.frombuffer(m.normals, dtype=np.float32).reshape(-1, 3).astype(np.float64) @ inverse
            t = None
            if m.texcoords and m.num_uv_components and m.num_uv_components[0] >= 2:
                t = np.frombuffer(m.texcoords[0], dtype=np.float32).reshape(-1, m.num_uv_components[0])[:, :2].copy()
            parts.append((v, f, n, t))
            names.append(str(node.name))
        stack.extend((child, world) for child in reversed(node.children))
    return parts, names


def _welded(vertices, faces, normals, uvs):
    """Join vertices whose position, normal and UV are bit-identical.

    assimp hands out one vertex per face corner; the bake, the unwrap and the
    seam rules need the file's shared corners back, or every edge is a seam.
    Exact equality only, so no two distinct values are ever merged; the
    first occurrence's order is kept (deterministic, file order).
    """
    columns = [c for c in (vertices, normals, uvs) if c is not None]
    # In the arrays' own precision (float64 once a node transform is
    # applied), so that no two distinct values are joined.
    keys = np.ascontiguousarray(np.concatenate(columns, axis=1), dtype=np.result_type(*columns))
    # One opaque byte string per row: a 1-D unique, much faster than axis=0.
    keys = keys.view(np.dtype((np.void, keys.shape[1] * keys.itemsize))).reshape(-1)
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    keep = first[order]
    faces = rank[inverse.reshape(-1)][faces]
    return (vertices[keep], faces, None if normals is None else normals[keep], None if uvs is None else uvs[keep])


def _ply_has_strips(path: str) -> bool:
    """True when the PLY header declares a ``tristrips`` element."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    header = head.split(b"end_header", 1)[0]
    return any(line.split()[:2] == [b"element", b"tristrips"] for line in header.splitlines())


def _load_ply_strips(path: str):
    """(vertices, faces, normals or None, uvs or None) of a PLY whose faces
    are triangle strips (plus any ``face`` element it also has)."""
    import plyfile

    try:
        ply = plyfile.PlyData.read(path)
        vertex = ply["vertex"].data
        names = vertex.dtype.names
        vertices = np.stack([vertex[c] for c in ("x", "y", "z")], axis=1)
        normals = (
            np.stack([vertex[c] for c in ("nx", "ny", "nz")], axis=1) if {"nx", "ny", "nz"} <= set(names) else None
        )
        uvs = None
        for u, v in (("s", "t"), ("u", "v"), ("texture_u", "texture_v")):
            if u in names and v in names:
                uvs = np.stack([vertex[u], vertex[v]], axis=1)
                break
        strips = ply["tristrips"].data
        prop = strips.dtype.names[0]  # "vertex_indices" by convention
        faces = [strip_triangles(list(strips[prop]))]
        if "face" in [e.name for e in ply.elements]:
            tri = [np.asarray(f, dtype=np.int64) for f in ply["face"].data[ply["face"].data.dtype.names[0]]]
            faces.insert(0, np.asarray([f for f in tri if len(f) == 3], dtype=np.int64).reshape(-1, 3))
    except MeshError:
        raise
    except Exception as exc:  # plyfile raises PlyParseError, ValueError, KeyError, ...
        reason = str(exc).strip().splitlines()
        raise MeshError(f"{path}: cannot read mesh ({reason[0] if reason else type(exc).__name__})") from None
    return vertices, np.concatenate(faces), normals, uvs


def strip_triangles(strips) -> np.ndarray:
    """Triangles of triangle strips.

    strips : sequence of 1-D integer arrays; -1 inside one restarts the strip.
    Returns (F, 3) int64. Triangle k of a strip is (s[k], s[k+1], s[k+2])
    for even k and (s[k+1], s[k], s[k+2]) for odd k, so all keep the first
    one's winding; degenerate triangles (a repeated index, the usual way to
    join strips) are dropped but still count for the alternation.
    """
    runs = [np.append(np.asarray(s, dtype=np.int64).reshape(-1), -1) for s in strips]
    if not runs:
        return np.empty((0, 3), dtype=np.int64)
    a = np.concatenate(runs)
    if len(a) < 3:
        return np.empty((0, 3), dtype=np.int64)
    k = np.arange(len(a) - 2)
    tri = np.stack([a[k], a[k + 1], a[k + 2]], axis=1)
    # Position within its run: distance from the last -1 before it.
    stops = np.where(a == -1, np.arange(len(a)), -1)
    start = np.maximum.accumulate(stops)[:-2] + 1
    odd = (k - start) % 2 == 1
    tri[odd, :2] = tri[odd, 1::-1]
    ok = (tri >= 0).all(axis=1) & (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    return tri[ok]


def _format_rows(prefix: str, values: np.ndarray) -> str:
    # repr() is the shortest text that reads back as the same float64, so
    # coordinates (UVs above all) survive a write/read round trip exactly.
    values = np.asarray(values, dtype=np.float64) + 0.0  # no "-0.0" in files
    return "\n".join(prefix + " " + " ".join(map(repr, row)) for row in values.tolist())


def write_obj(path: str | os.PathLike, mesh: Mesh, *, header: str = "") -> None:
    """Write a Wavefront OBJ with positions, UVs (vt) and normals (vn) sharing
    one index per corner (``f a/a/a``), exactly and deterministically; a
    mesh's objects (``groups``) as ``o`` lines before their faces, its
    vertex colours (8-bit sRGB) after the positions."""
    parts = [f"# {line}" for line in header.splitlines()] if header else []
    colour = mesh.colour.vertex if mesh.colour is not None and mesh.colour.vertex is not None else None
    if colour is not None and len(colour) == len(mesh.vertices):
        # Vertex colours as OBJ's custom has them: ``v x y z r g b``, 8-bit
        # sRGB values over 255 (read back as the same bytes).
        from toonbake.imageio import linear_to_srgb

        srgb = np.round(linear_to_srgb(colour[:, :3]).astype(np.float64) * 255) / 255
        parts.append(_format_rows("v", np.concatenate([mesh.vertices, srgb], axis=1)))
    else:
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
    lines = [face_fmt % tuple(row) for row in cols.tolist()]
    if mesh.groups is not None and mesh.face_group is not None and len(mesh.face_group) == len(lines):
        # The objects as ``o`` lines, one where the object changes (bake
        # groups' low meshes keep their objects' faces together).
        starts = np.flatnonzero(np.diff(mesh.face_group, prepend=-1))
        for at, group in zip(starts[::-1].tolist(), mesh.face_group[starts[::-1]].tolist()):
            lines.insert(at, "o " + " ".join(str(mesh.groups[group]).split()))
    parts.append("\n".join(lines))
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(p for p in parts if p))
        fh.write("\n")
