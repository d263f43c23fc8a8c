"""Fast, exact readers for the common forms of OBJ and binary PLY files.

:func:`toonbake.meshio.load_mesh` tries these first and falls back to
trimesh for anything else. They give *exactly* what the trimesh path gives
(the same arrays, bit for bit, in the same order): not a second reading of
the formats but trimesh's own, done without its text handling in Python and
without importing it (the import alone costs over a second).

A reader returns None, never guesses, on any form it does not take on:

OBJ (:func:`read_obj`) takes lines ``v x y z`` (or ``v x y z r g b``: then
None, vertex colours go through trimesh), ``vt u v [w]``, ``vn x y z``,
``f`` with one corner form throughout (``a``, ``a/b``, ``a//c`` or
``a/b/c``; 1-based or negative indices, in range), ``o``/``g``/``usemtl``
names, ``s``, ``mtllib``, comments and blank lines. None for: any other
keyword or token (``l``, ``vp``, a number with a trailing comment, ``nan``),
indented lines, tabs after a keyword, a backslash line continuation, a lone
CR, bytes past ASCII outside comments, rows of a kind with differing
lengths, uniform faces of more than four corners or faces of fewer than
three, an index of 0 or out of range, faces of more than one material, and
files without faces.

trimesh's semantics kept (its ``exchange/obj.py`` and
``visual/texture.unmerge_faces``): indices are shifted by one only when
positive, a negative one counts from the end of the *whole file*; a vertex
is split per distinct (v, vt[, vn]) tuple, ordered by the position index
with trimesh's own (unstable) argsort over its own hash order; all-quad
files are split into all first triangles (0, 1, 2) then all second ones
(2, 3, 0); mixed polygons per face in file order, quads as (0, 1, 2),
(2, 3, 0) and larger ones as fans (0, i+1, i+2).

PLY (:func:`read_ply`): binary little-endian files whose only elements
are ``vertex`` (float ``x y z``, optionally ``nx ny nz``, nothing else) and
``face`` (one ``vertex_indices`` list of triangles).

Numbers are parsed exactly as ``numpy.fromstring`` (what trimesh uses)
parses them: a decimal of at most 15 significant digits and a power of ten
within 1e22 is one correctly rounded IEEE multiply or divide of two exact
doubles (Clinger's fast path); every other number is handed to numpy.
"""

from __future__ import annotations

import numpy as np


def _numbers(text: np.ndarray) -> np.ndarray:
    """numpy's own parse of space-separated decimals (as trimesh's)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its DeprecationWarning on a bad token; the count tells
        return np.fromstring(text.tobytes().decode("ascii"), sep=" ", dtype=np.float64)


class _Unusual(Exception):
    """A form the fast reader leaves to trimesh."""


class BadIndex(ValueError):
    """A face index past the list it names: the file is broken. (trimesh
    drops the file's UVs or normals for a bad UV or normal index, silently;
    a ``--low`` mesh would then be unwrapped anew without a word.)"""


def read_obj(data: bytes):
    """The arrays trimesh's OBJ reader would give, or None (module notes).

    Returns ``(vertices (V, 3) float64, faces (F, 3) int64, normals (V, 3)
    float64 or None, uvs (V, 2) float64 or None, marks, in_file_order)``,
    ``marks`` being ``[(kind, name, faces before it)]`` for the ``o`` and
    ``g`` lines in file order (``kind`` "o" or "g"), for
    :func:`object_groups`, and ``in_file_order`` False when the faces are
    not in the file's order (the all-quads split).
    """
    try:
        return _read_obj(data)
    except _Unusual:
        return None


def _read_obj(data: bytes):
    if b"\\\n" in data or b"\\\r\n" in data:
        raise _Unusual("line continuation")
    from toonbake.objscan import (
        KIND_MTL,
        KIND_O,
        KIND_V,
        KIND_VN,
        KIND_VT,
        POW10 as _POW10,
        scan as _scan,
        slow_text as _slow_text,
    )

    buf = np.frombuffer(data, dtype=np.uint8)
    counts = np.zeros(7, np.int64)
    cols = np.zeros(4, np.int64)
    empty_f, empty_i = np.empty(0, np.float64), np.empty(0, np.int64)
    if (
        _scan(
            buf,
            False,
            counts,
            cols,
            empty_f,
            empty_f,
            empty_f,
            empty_i,
            empty_i,
            empty_i,
            empty_i,
            empty_i,
            empty_i,
            empty_i,
            empty_i,
            empty_i,
            _POW10,
        )
        != 0
    ):
        raise _Unusual("syntax")
    nv, nvt, nvn, nf, nc, nm, ns = (int(x) for x in counts)
    if nf == 0 or nv == 0:
        raise _Unusual("no faces")
    cv, ct, cn, form = (int(x) for x in cols)
    if cv != 3 or (nvt and ct not in (2, 3)) or (nvn and cn != 3):
        raise _Unusual("row lengths")  # colours (6), w (4): trimesh's path
    v = np.zeros(nv * cv, np.float64)
    vt = np.zeros(nvt * ct, np.float64)
    vn = np.zeros(nvn * cn, np.float64)
    slow_at, slow_to = np.zeros(ns, np.int64), np.zeros(ns, np.int64)
    corner = [np.zeros(nc, np.int64) for _ in range(3)]
    face_len = np.zeros(nf, np.int64)
    marks_at, marks_faces, marks_kind = np.zeros(nm, np.int64), np.zeros(nm, np.int64), np.zeros(nm, np.int64)
    cols[:] = (cv, ct, cn, form)
    _scan(
        buf,
        True,
        counts,
        cols,
        v,
        vt,
        vn,
        slow_at,
        slow_to,
        *corner,
        face_len,
        marks_at,
        marks_faces,
        marks_kind,
        _POW10,
    )
    ns = int(counts[6])  # the slow numbers, exactly
    slow_at, slow_to = slow_at[:ns], slow_to[:ns]
    if ns:
        values = _numbers(_slow_text(buf, slow_at))
        if len(values) != ns:
            raise _Unusual("numbers")
        kind, at = slow_to >> 40, slow_to & ((1 << 40) - 1)
        for k, target in ((KIND_V, v), (KIND_VT, vt), (KIND_VN, vn)):
            sel = kind == k
            target[at[sel]] = values[sel]
    v = v.reshape(nv, cv)
    vt = vt.reshape(nvt, ct)[:, :2] if nvt else None
    vn = vn.reshape(nvn, cn) if nvn else None

    marks = []
    mtl_faces = []
    for at_, faces_before, k in zip(marks_at.tolist(), marks_faces.tolist(), marks_kind.tolist()):
        end = data.find(b"\n", at_)
        line = data[at_ : len(data) if end < 0 else end].rstrip(b"\r").decode("ascii")
        if k == KIND_MTL:
            mtl_faces.append((faces_before, line[6:].strip()))
        else:
            marks.append(("o" if k == KIND_O else "g", line[2:].strip(), faces_before))
    # Materials: trimesh makes one mesh per material (then merges them in an
    # order of its own); faces of one material only are the fast path's.
    if data.count(b"usemtl ") != len(mtl_faces):
        raise _Unusual("usemtl in a comment or a name")  # trimesh splits at those too
    if len(_face_materials(mtl_faces, nf)) > 1:
        raise _Unusual("several materials")

    has_t, has_n = form in (2, 4), form in (3, 4)
    fv = corner[0]
    ft = corner[1] if has_t else None
    fn = corner[2] if has_n else None
    for idx, count, one, many in (
        (fv, nv, "vertex", "vertices"),
        (ft, nvt, "UV", "UVs"),
        (fn, nvn, "normal", "normals"),
    ):
        if idx is not None and (idx.min() < -count or idx.max() >= count):
            bad = int(idx[(idx < -count) | (idx >= count)][0])
            named = bad + 1 if bad >= 0 else bad  # as the file writes it: 1-based or from the end
            raise BadIndex(f"a face names {one} {named}, but the file has {count} {one if count == 1 else many}")
    lengths = np.unique(face_len)
    if len(lengths) == 1:
        d = int(lengths[0])
        if d not in (3, 4):
            raise _Unusual("uniform polygons")
        fv, ft, fn = (None if a is None else a.reshape(-1, d) for a in (fv, ft, fn))
    else:
        if lengths[0] < 3:
            raise _Unusual("faces of fewer than three corners")
        pick = _fan_corners(face_len)
        fv, ft, fn = (None if a is None else a[pick].reshape(-1, 3) for a in (fv, ft, fn))
    vertices, faces, normals, uvs = _unmerged(v, vt, vn, fv, ft, fn)
    in_file_order = faces.shape[1] == 3
    if not in_file_order:
        faces = np.vstack((faces[:, [0, 1, 2]], faces[:, [2, 3, 0]]))
    return vertices, faces, normals, uvs, marks, in_file_order


def _face_materials(mtl_faces, nf):
    """The set of materials that own at least one face (None before the
    first ``usemtl``), as trimesh's chunking sees them."""
    owners = set()
    starts = [0] + [f for f, _ in mtl_faces]
    names = [None] + [m for _, m in mtl_faces]
    stops = starts[1:] + [nf]
    for start, stop, name in zip(starts, stops, names):
        if stop > start:
            owners.add(name)
    return owners


def _fan_corners(face_len: np.ndarray) -> np.ndarray:
    """Corner indices of trimesh's per-line triangulation of mixed polygons:
    (0, 1, 2) for triangles, (0, 1, 2), (2, 3, 0) for quads and the fan
    (0, i+1, i+2) for larger faces, face after face in file order."""
    face_len = face_len.astype(np.int64)
    first = np.concatenate(([0], np.cumsum(face_len)[:-1]))
    tris = face_len - 2
    owner = np.repeat(np.arange(len(face_len)), tris)
    k = np.arange(len(owner)) - np.repeat(np.cumsum(tris) - tris, tris)  # triangle within its face
    base = first[owner]
    pick = np.stack([np.zeros_like(k), k + 1, k + 2], axis=1)
    quad = face_len[owner] == 4
    pick[quad & (k == 1)] = (2, 3, 0)
    return (base[:, None] + pick).reshape(-1)


def _hashable_rows(stack: np.ndarray) -> np.ndarray:
    """trimesh.grouping.hashable_rows of an int64 (n, m) array, m <= 4: its
    bit-packed keys (or its void rows when they do not fit), whose order
    decides the vertex order below."""
    precision = int(np.floor(64 / stack.shape[1]))
    d_min, d_max = stack.min(), stack.max()
    threshold = (2 ** (precision - 1)) - 1
    if d_max < threshold and d_min > -threshold:
        hashable = np.zeros(len(stack), dtype=np.uint64)
        bitbang = (stack.T + (threshold + 1)).astype(np.uint64)
        for offset, column in enumerate(bitbang):
            np.bitwise_xor(hashable, column << (offset * precision), out=hashable)
        return hashable
    dtype = np.dtype((np.void, stack.dtype.itemsize * stack.shape[1]))
    return np.ascontiguousarray(stack).view(dtype).reshape(-1)


def _unmerge(faces, *args):
    """trimesh.visual.texture.unmerge_faces (maintain_faces=False)."""
    stack = np.column_stack([np.asanyarray(faces).reshape(-1)] + [np.asanyarray(a).reshape(-1) for a in args])
    unique, inverse = np.unique(_hashable_rows(stack), return_index=True, return_inverse=True)[1:]
    pairs = stack[unique]
    order = pairs[:, 0].argsort()
    pairs = pairs[order]
    remap = np.zeros(len(order), dtype=np.int64)
    remap[order] = np.arange(len(order))
    new_faces = remap[inverse].reshape((-1, faces.shape[1]))
    return [new_faces] + list(pairs.T)


def _unmerged(v, vt, vn, faces, faces_tex, faces_norm):
    """trimesh's load_obj after parsing: (vertices, faces, normals, uvs)."""
    normals = uv = None
    if faces_tex is not None:
        if faces_norm is not None and len(faces_norm) == len(faces):
            new_faces, mask_v, mask_vt, mask_vn = _unmerge(faces, faces_tex, faces_norm)
        else:
            mask_vn = None
            new_faces, mask_v, mask_vt = _unmerge(faces, faces_tex)
        uv = vt[mask_vt]
    elif vn is not None and np.shape(faces_norm) == faces.shape:
        new_faces, mask_v, mask_vn = _unmerge(faces, faces_norm)
    else:
        mask_v = np.zeros(len(v), dtype=bool)
        mask_v[faces] = True
        inverse = np.zeros(len(v), dtype=np.int64)
        inverse[mask_v] = np.arange(mask_v.sum())
        new_faces = inverse[faces]
        mask_vn = None
    vertices = v[mask_v].copy()
    if mask_vn is not None:
        normals = vn[mask_vn]
    return vertices, new_faces, normals, uv


def object_groups(data: bytes, marks, faces: int):
    """The OBJ's objects as :func:`toonbake.meshio._obj_groups` finds them,
    when that is read off the lines alone: (names, (F,) int32) or None for
    fewer than two, or the string "ask" when the objects are not plain
    (faces before the first name, a name used twice, ``o`` in some lines
    and ``g`` in others): then the caller asks ``_obj_groups``.

    Only valid while the faces come out in file order (triangles or mixed
    polygons, never the all-quads split) and no face repeats another's
    corners in another object: the caller checks the latter.
    """
    objects = [m for m in marks if m[0] == "o"]
    if not objects:
        if len([m for m in marks if m[0] == "g" and m[1]]) < 2:
            return None
        objects = [m for m in marks if m[0] == "g"]
    elif len(objects) < 2:
        return None
    if not all(m[1] for m in objects) or objects[0][2] != 0:
        return "ask"
    starts = [m[2] for m in objects]
    stops = starts[1:] + [faces]
    kept = [(m[1], a, b) for m, a, b in zip(objects, starts, stops) if b > a]
    names = [k[0] for k in kept]
    if len(set(names)) != len(names) or len(set(m[1] for m in objects)) != len(objects):
        return "ask"
    if len(names) < 2:
        return None
    # _obj_groups orders names by the first "o NAME" in the text (after g
    # lines became o lines when the file has no o).
    text = data
    if objects[0][0] == "g":
        import re

        text = re.sub(rb"^g([ \t]+\S)", rb"o\1", data, flags=re.M)
    first = [text.find(b"o " + n.encode("utf-8", "replace")) for n in names]
    rank = np.argsort(np.argsort(first, kind="stable"), kind="stable").astype(np.int32)
    ordered = [names[i] for i in np.argsort(rank, kind="stable")]
    ids = np.repeat(rank, [b - a for _, a, b in kept])
    return tuple(ordered), ids


_PLY_TYPES = {
    b"float": "<f4",
    b"float32": "<f4",
    b"double": "<f8",
    b"float64": "<f8",
    b"uchar": "u1",
    b"uint8": "u1",
    b"int": "<i4",
    b"int32": "<i4",
    b"uint": "<u4",
    b"uint32": "<u4",
}


def read_ply(path: str):
    """``(vertices (V, 3) float64, faces (F, 3) int64, normals (V, 3)
    float64 or None, None)`` of a binary little-endian PLY of float
    positions (and normals) and triangles only, as trimesh reads it; None
    for any other PLY (module notes)."""
    with open(path, "rb") as fh:
        data = fh.read()
    end = data.find(b"end_header\n", 0, 1 << 16)
    if not data.startswith(b"ply\n") or end < 0:
        return None
    body = end + len(b"end_header\n")
    elements = []
    for line in data[4:end].split(b"\n"):
        words = line.split()
        if not words or words[0] in (b"comment", b"obj_info"):
            continue
        if words == [b"format", b"binary_little_endian", b"1.0"]:
            continue
        if words[0] == b"element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[0] == b"property" and elements:
            elements[-1][2].append(words[1:])
        else:
            return None
    if b"binary_little_endian" not in data[:end] or [e[0] for e in elements] != [b"vertex", b"face"]:
        return None
    (_, nv, vprops), (_, nf, fprops) = elements
    names = [p[-1] for p in vprops]
    if any(len(p) != 2 or p[0] not in (b"float", b"float32", b"double", b"float64") for p in vprops):
        return None
    if sorted(names) not in (sorted([b"x", b"y", b"z"]), sorted([b"x", b"y", b"z", b"nx", b"ny", b"nz"])):
        return None
    if (
        len(fprops) != 1
        or len(fprops[0]) != 4
        or fprops[0][0] != b"list"
        or fprops[0][3] not in (b"vertex_indices", b"vertex_index")
    ):
        return None
    count_type, index_type = _PLY_TYPES.get(fprops[0][1]), _PLY_TYPES.get(fprops[0][2])
    if count_type is None or index_type is None or "f" in count_type or "f" in index_type:
        return None
    vdtype = np.dtype([(p[1].decode(), _PLY_TYPES[p[0]]) for p in vprops])
    fdtype = np.dtype([("n", count_type), ("i", index_type, 3)])
    if nv == 0 or nf == 0 or len(data) != body + nv * vdtype.itemsize + nf * fdtype.itemsize:
        return None
    vertex = np.frombuffer(data, dtype=vdtype, count=nv, offset=body)
    face = np.frombuffer(data, dtype=fdtype, count=nf, offset=body + nv * vdtype.itemsize)
    if not np.all(face["n"] == 3):
        return None  # polygons: trimesh's triangulation
    vertices = np.column_stack([vertex[c] for c in "xyz"]).astype(np.float64)
    normals = (
        np.column_stack([vertex[c] for c in ("nx", "ny", "nz")]).astype(np.float64)
        if "nx" in vertex.dtype.names
        else None
    )
    return vertices, face["i"].astype(np.int64), normals, None
