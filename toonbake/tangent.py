"""Tangent space: MikkTSpace tangents of a mesh, and tangent-space normals.

MikkTSpace (Morten Mikkelsen, 2008-2011) is the tangent basis Blender,
Unity, Unreal and glTF use: a normal map baked in it shades correctly in
any of them with the mesh as exported. :func:`corner_tangents` follows the
reference implementation (``mikktspace.c``, and Blender's C++ port
``mikktspace.hh``, which Blender 5 runs), vectorised in numpy, rule for rule:

1. **Welding.** Corners are identified by the exact float32 bits of
   (position, normal, UV), as an engine importing the mesh sees them
   (-0.0 counts as 0.0, as float comparison has it). The identity of a
   corner is the first corner (in face order) with the same bits.
2. **Degenerate triangles** (two corners at one position) are set aside and
   take, per corner, the tangent of the first good corner with the same
   identity (defaults ``(1, 0, 0)``, sign -1 if there is none).
3. **Face tangents.** Per good triangle, ``vOs = t31y d1 - t21y d2`` (the
   direction of dP/du), scaled to unit length; the triangle is *orientation
   preserving* where its signed UV area is positive. A triangle whose UV
   area, ``|vOs|`` or ``|vOt|`` is zero (below FLT_MIN) "groups with
   anything": it adopts the orientation of the first group that reaches it
   and contributes nothing.
4. **Neighbours.** Two triangles are neighbours across an edge when they use
   it in opposite directions with the same two identities (manifold,
   consistently wound, no UV or normal seam between them). Where more than
   two triangles use one edge, pairs are made greedily in face order, as the
   reference does.
5. **Groups.** The corners around one identity that are connected through
   neighbours and have the same orientation form a group (so mirrored UVs
   never merge). Groups are connected components; where a group-with-any
   triangle is involved the reference's depth-first walk, in its exact
   order, decides (the one order dependency of MikkTSpace).
6. **Averaging.** A group's tangent is the normalised sum over its good
   corners of the face tangent projected into the plane of the corner's
   normal and normalised (Gram-Schmidt), weighted by the corner's angle
   (between its two edges projected into that plane). The sign is +1 for
   orientation preserving groups, -1 otherwise: B = sign * cross(N, T).

Simplifications, none of which change a result on triangle meshes:
MikkTSpace's quad handling is not needed (toonbake's meshes are
triangles); the reference's sub-group split at ``fAngularThreshold`` is a
no-op at its default of 180 degrees (Blender's port removed it); the corner
angle is the exact ``acos`` of ``mikktspace.c`` (Blender's port uses an
approximation within 4.5e-5 rad). The per-face quantities that decide
groups (UV area, the derivatives' lengths) are float32, as in the reference;
the averaging is float64. Against Blender 5.0.1's tangents of the same
meshes (tests/data/blender_tangents.npz) the largest difference is about
2e-4 degrees, and every sign is the same.

:func:`tangent_space_normals` encodes normals in the *per-pixel* basis that
MikkTSpace prescribes for the shader, with T and N interpolated and not
renormalised, B = sign * cross(N, T), and the value x solving
``x_t T + x_b B + x_n N ~ n`` (Blender's baker does exactly this), then
normalised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toonbake import geometry
from toonbake.errors import MeshError
from toonbake.meshio import Mesh

_FLT_MIN = float(np.finfo(np.float32).tiny)
_CHUNK = 1 << 16  # samples per pass of tangent_space_normals


def _bits(values: np.ndarray) -> np.ndarray:
    """(N, k) float32 rows as uint32 bit patterns, -0.0 folded into 0.0."""
    v = np.ascontiguousarray(np.asarray(values, dtype=np.float32) + np.float32(0.0))
    return v.view(np.uint32).reshape(len(v), -1)


def _identities(pos32, nrm32, uv32) -> np.ndarray:
    """(C,) for each corner the index of the first corner with the same
    float32 (position, normal, UV)."""
    key = np.concatenate([_bits(pos32), _bits(nrm32), _bits(uv32)], axis=1)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return first[inverse.reshape(-1)]


def _project_unit(n: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``normalize(v - n (n . v))`` row-wise; zero rows stay zero."""
    p = v - n * np.einsum("ij,ij->i", n, v)[:, None]
    length = np.sqrt(np.einsum("ij,ij->i", p, p))
    return np.divide(p, length[:, None], out=np.zeros_like(p), where=(length > 0)[:, None])


def _neighbours(vid: np.ndarray) -> np.ndarray:
    """(T, 3) neighbour triangle across edge k (corner k to k+1), -1 if none.

    ``vid`` (T, 3) identities of the good triangles' corners.
    """
    t_count = len(vid)
    a = vid.reshape(-1)
    b = np.roll(vid, -1, axis=1).reshape(-1)
    entry = np.arange(3 * t_count)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((entry, hi, lo))
    slo, shi = lo[order], hi[order]
    start = np.r_[True, (slo[1:] != slo[:-1]) | (shi[1:] != shi[:-1])]
    group = np.cumsum(start) - 1
    sizes = np.bincount(group)
    neighbour = np.full(3 * t_count, -1, dtype=np.int64)
    # The common case: an edge used twice, in opposite directions.
    pair_first = np.flatnonzero(start & (sizes[group] == 2))
    e1, e2 = order[pair_first], order[pair_first + 1]
    opposite = (a[e1] == b[e2]) & (b[e1] == a[e2])
    e1, e2 = e1[opposite], e2[opposite]
    neighbour[e1] = e2 // 3
    neighbour[e2] = e1 // 3
    # Edges used more than twice: the reference's greedy pairing, in face order.
    for g in np.flatnonzero(sizes > 2):
        members = order[np.flatnonzero(group == g)]  # in (triangle, corner) order
        for x, ea in enumerate(members):
            if neighbour[ea] >= 0:
                continue
            for eb in members[x + 1 :]:
                if neighbour[eb] < 0 and a[ea] == b[eb] and b[ea] == a[eb]:
                    neighbour[ea] = eb // 3
                    neighbour[eb] = ea // 3
                    break
    return neighbour.reshape(t_count, 3)


def _components(vid, neighbour, orient, active) -> np.ndarray:
    """(T, 3) group label of each corner (-1 for corners not ``active``):
    connected components of corners around one identity linked through
    neighbours of the same orientation."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t_count = len(vid)
    rows, cols = [], []
    corner = np.arange(3 * t_count).reshape(t_count, 3)
    for k in range(3):
        # Corner k touches edges k (to k+1) and k-1 (from k-1).
        for edge in (k, (k - 1) % 3):
            t = np.flatnonzero(active[:, k] & (neighbour[:, edge] >= 0))
            g = neighbour[t, edge]
            same = orient[t] == orient[g]
            t, g = t[same], g[same]
            j = np.argmax(vid[g] == vid[t, k][:, None], axis=1)
            ok = active[g, j]
            rows.append(corner[t[ok], k])
            cols.append(corner[g[ok], j[ok]])
    r = np.concatenate(rows) if rows else np.zeros(0, np.int64)
    c = np.concatenate(cols) if cols else np.zeros(0, np.int64)
    n = 3 * t_count
    graph = coo_matrix((np.ones(len(r), np.int8), (r, c)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    labels = labels.reshape(t_count, 3)
    return np.where(active, labels, -1)


def _walk_groups(vid, neighbour, orient, gwa, seeds, group, next_label) -> int:
    """The reference's Build4RuleGroups over the corners ``seeds`` (in order),
    exactly (depth-first, left neighbour first); updates ``group`` (T, 3)
    and ``orient`` (T,) in place, returns the next free label."""
    for t, i in seeds:
        if gwa[t] or group[t, i] >= 0:
            continue
        label = next_label
        next_label += 1
        group[t, i] = label
        rep, sense = vid[t, i], orient[t]
        stack = [neighbour[t, (i - 1) % 3], neighbour[t, i]]  # left is popped first
        while stack:
            u = stack.pop()
            if u < 0:
                continue
            j = int(np.flatnonzero(vid[u] == rep)[0])
            if group[u, j] >= 0:
                continue
            if gwa[u] and (group[u] < 0).all():
                orient[u] = sense
            if orient[u] != sense:
                continue
            group[u, j] = label
            stack.append(neighbour[u, (j - 1) % 3])
            stack.append(neighbour[u, j])
    return next_label


def corner_tangents(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, uvs: np.ndarray) -> np.ndarray:
    """MikkTSpace tangents per face corner: (F, 3, 4) float64, xyz the unit
    tangent, w the bitangent sign (+1 or -1). See the module notes.

    vertices (V, 3), faces (F, 3) int, normals (V, 3) unit, uvs (V, 2).
    """
    faces = np.asarray(faces, dtype=np.int64)
    if normals is None or uvs is None:
        raise MeshError("tangents need a mesh with normals and UVs")
    n_faces = len(faces)
    pos = np.asarray(vertices, dtype=np.float32)[faces].reshape(-1, 3)
    nrm = np.asarray(normals, dtype=np.float32)[faces].reshape(-1, 3)
    uv = np.asarray(uvs, dtype=np.float32)[faces].reshape(-1, 2)
    vid_all = _identities(pos, nrm, uv).reshape(n_faces, 3)
    p = pos.reshape(n_faces, 3, 3)
    degenerate = (
        np.all(p[:, 0] == p[:, 1], axis=1) | np.all(p[:, 0] == p[:, 2], axis=1) | np.all(p[:, 1] == p[:, 2], axis=1)
    )
    good = np.flatnonzero(~degenerate)
    vid = vid_all[good]

    # Face tangents (eq. 18 of the reference) and flags, in float32 and in
    # the reference's order of operations: whether a UV area is exactly zero
    # (a "group with anything" triangle) is decided by float32 rounding.
    gp = p[good]
    gt = uv.reshape(n_faces, 3, 2)[good]
    t21, t31 = gt[:, 1] - gt[:, 0], gt[:, 2] - gt[:, 0]
    d1, d2 = gp[:, 1] - gp[:, 0], gp[:, 2] - gp[:, 0]
    area2 = t21[:, 0] * t31[:, 1] - t21[:, 1] * t31[:, 0]
    v_os = t31[:, 1:2] * d1 - t21[:, 1:2] * d2
    v_ot = -t31[:, 0:1] * d1 + t21[:, 0:1] * d2
    orient = area2 > 0
    len_os2 = v_os[:, 0] * v_os[:, 0] + v_os[:, 1] * v_os[:, 1] + v_os[:, 2] * v_os[:, 2]
    len_ot2 = v_ot[:, 0] * v_ot[:, 0] + v_ot[:, 1] * v_ot[:, 1] + v_ot[:, 2] * v_ot[:, 2]
    has_area = np.abs(area2) > _FLT_MIN
    has_os = has_area & (len_os2 > _FLT_MIN)
    face_t = np.zeros(v_os.shape)
    sense = np.where(orient, 1.0, -1.0)
    face_t[has_os] = v_os[has_os] * (sense[has_os] / np.sqrt(len_os2[has_os].astype(np.float64)))[:, None]
    gwa = ~(has_os & (len_ot2 > _FLT_MIN))
    gp = gp.astype(np.float64)

    neighbour = _neighbours(vid)
    t_count = len(good)
    group = np.full((t_count, 3), -1, dtype=np.int64)
    if not gwa.any():
        group = _components(vid, neighbour, orient, np.ones((t_count, 3), dtype=bool))
    else:
        # Identities touched by a group-with-any triangle are grouped by the
        # reference's own walk (order matters there); the rest by components.
        touched = np.zeros(3 * n_faces, dtype=bool)
        touched[vid[gwa].reshape(-1)] = True
        walk = touched[vid]
        free = ~walk & ~gwa[:, None]
        labels = _components(vid, neighbour, orient, free)
        group[free] = labels[free]
        next_label = int(labels.max()) + 1 if free.any() else 0
        seeds = [(int(t), int(i)) for t, i in zip(*np.nonzero(walk))]  # row-major: face order
        _walk_groups(vid, neighbour, orient, gwa, seeds, group, next_label)

    # Angle-weighted sums of the projected face tangents per group.
    n = nrm.reshape(n_faces, 3, 3)[good].astype(np.float64)
    tspace = np.zeros((t_count, 3, 3))
    tspace[:, :, 0] = 1.0
    sign = np.full((t_count, 3), -1.0)
    assigned = group >= 0
    if assigned.any():
        labels, label_index = np.unique(group[assigned], return_inverse=True)
        sums = np.zeros((len(labels), 3))
        contributes = assigned & ~gwa[:, None]
        weights = []
        for k in range(3):
            nk = n[:, k]
            e1 = _project_unit(nk, gp[:, (k + 1) % 3] - gp[:, k])
            e2 = _project_unit(nk, gp[:, (k + 2) % 3] - gp[:, k])
            angle = np.arccos(np.clip(np.einsum("ij,ij->i", e1, e2), -1.0, 1.0))
            weights.append(_project_unit(nk, face_t) * angle[:, None])
        contribution = np.stack(weights, axis=1)  # (T, 3, 3)
        index = np.full((t_count, 3), -1, dtype=np.int64)
        index[assigned] = label_index
        sel = contributes.reshape(-1)
        flat_index = index.reshape(-1)[sel]
        flat_c = contribution.reshape(-1, 3)[sel]
        for c in range(3):
            sums[:, c] = np.bincount(flat_index, weights=flat_c[:, c], minlength=len(labels))
        length = np.sqrt(np.einsum("ij,ij->i", sums, sums))
        sums = np.divide(sums, length[:, None], out=sums.copy(), where=(length > 0)[:, None])
        tspace[assigned] = sums[label_index]
        # Every member of a group has the group's orientation.
        sign[assigned] = np.where(np.broadcast_to(orient[:, None], (t_count, 3))[assigned], 1.0, -1.0)

    out = np.zeros((n_faces, 3, 4))
    out[:, :, 0] = 1.0
    out[:, :, 3] = -1.0
    out[good, :, :3] = tspace
    out[good, :, 3] = sign
    bad = np.flatnonzero(degenerate)
    if len(bad):
        # First good corner (face order) of each identity.
        known, position = np.unique(vid.reshape(-1), return_index=True)
        first = np.full(3 * n_faces, -1, dtype=np.int64)
        first[known] = position
        src = first[vid_all[bad]]  # (B, 3) index into the good corners, -1 if none
        good_flat = out[good].reshape(-1, 4)
        found = src >= 0
        block = out[bad]
        block[found] = good_flat[src[found]]
        out[bad] = block
    return out


def split_tangent_seams(mesh: Mesh, corners: np.ndarray) -> tuple[Mesh, np.ndarray]:
    """Copies of the vertices whose corners got different tangents (a UV fold
    or a non-manifold fan), so tangents can be stored per vertex.

    ``corners`` (F, 3, 4) from :func:`corner_tangents`. Returns ``(mesh,
    vertex tangents (V', 4))``: the mesh itself when nothing needs a copy.
    Each vertex keeps the tangent of its first corner (face order); copies
    are appended. A copy has its vertex's position, normal and UV, so
    MikkTSpace run again on the split mesh (by an engine) finds the same
    tangents. Vertices no face uses get (1, 0, 0, 1).
    """
    flat_v = mesh.faces.reshape(-1)
    flat_t = np.asarray(corners, dtype=np.float64).reshape(-1, 4)
    key = np.concatenate([flat_v[:, None].astype(np.float64), flat_t], axis=1)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    owner = flat_v[first]  # the vertex of each distinct (vertex, tangent)
    order = np.lexsort((first, owner))  # by vertex, then first use
    primary = np.r_[True, owner[order][1:] != owner[order][:-1]]
    index = np.empty(len(first), dtype=np.int64)
    index[order[primary]] = owner[order[primary]]
    extra = order[~primary]
    index[extra] = len(mesh.vertices) + np.arange(len(extra))
    source = np.concatenate([np.arange(len(mesh.vertices)), owner[extra]])
    tangents = np.tile([1.0, 0.0, 0.0, 1.0], (len(source), 1))
    tangents[index] = flat_t[first]
    if len(extra) == 0:
        return mesh, tangents
    split = mesh.replace(
        vertices=mesh.vertices[source],
        faces=index[inverse.reshape(-1)].reshape(-1, 3),
        normals=None if mesh.normals is None else mesh.normals[source],
        uvs=None if mesh.uvs is None else mesh.uvs[source],
    )
    return split, tangents


def vertex_tangents(mesh: Mesh) -> np.ndarray:
    """(V, 4) float64 MikkTSpace tangents of a mesh with normals and UVs,
    per vertex (xyz unit tangent, w = bitangent sign), e.g. for glTF's
    TANGENT attribute.

    Raises MeshError where two corners of one vertex get different tangents
    (a UV fold, a non-manifold fan): :func:`split_tangent_seams` first.
    """
    corners = corner_tangents(mesh.vertices, mesh.faces, mesh.normals, mesh.uvs)
    split, tangents = split_tangent_seams(mesh, corners)
    if len(split.vertices) != len(mesh.vertices):
        raise MeshError(
            f"{len(split.vertices) - len(mesh.vertices)} vertices have corners with different tangents; "
            "split them with toonbake.tangent.split_tangent_seams"
        )
    return tangents


@dataclass(frozen=True)
class TangentFrame:
    """What the bake needs to encode tangent-space normals on a low mesh.

    corners : (F, 3, 4) float32 MikkTSpace tangent and sign per face corner
    normals : (V, 3) float32 the low mesh's (ray-direction) normals
    faces : (F, 3) int64
    """

    corners: np.ndarray
    normals: np.ndarray
    faces: np.ndarray

    @property
    def packed(self) -> np.ndarray:
        """(F, 3, 8) float32 per corner: tangent, sign, normal, 0 (one
        gather per sample instead of three)."""
        cached = self.__dict__.get("_packed")
        if cached is None:
            cached = np.zeros((len(self.faces), 3, 8), np.float32)
            cached[:, :, :4] = self.corners
            cached[:, :, 4:7] = self.normals[self.faces]
            object.__setattr__(self, "_packed", cached)
        return cached


def tangent_frame(mesh: Mesh, corners: np.ndarray) -> TangentFrame:
    return TangentFrame(
        corners=np.asarray(corners, dtype=np.float32),
        normals=np.asarray(mesh.normals, dtype=np.float32),
        faces=np.asarray(mesh.faces, dtype=np.int64),
    )


def tangent_space_normals(
    frame: TangentFrame, tri: np.ndarray, bary: np.ndarray, normals: np.ndarray, *, green: str = "up"
) -> np.ndarray:
    """(N, 3) float32 unit tangent-space normals of object-space ``normals``
    (N, 3) at low-mesh samples (triangle ``tri`` (N,), ``bary`` (N, 3)).

    Per sample: T and N interpolated (not renormalised), sign interpolated
    and snapped to +-1, B = sign * cross(N, T); x solves
    ``x_t T + x_b B + x_n N = n`` and is normalised. ``green="down"``
    flips x_b (DirectX convention). Where the basis is singular (a zero
    tangent) the result is (0, 0, 1).
    """
    if green not in ("up", "down"):
        raise ValueError(f"green must be 'up' or 'down', not {green!r}")
    n = len(tri)
    if n > _CHUNK:  # chunks whose temporaries stay in cache: twice as fast
        out = np.empty((n, 3), np.float32)
        for a in range(0, n, _CHUNK):
            out[a : a + _CHUNK] = tangent_space_normals(
                frame, tri[a : a + _CHUNK], bary[a : a + _CHUNK], normals[a : a + _CHUNK], green=green
            )
        return out
    b = np.asarray(bary, dtype=np.float32)
    corner = frame.packed[tri]  # (N, 3, 8)
    mixed = b[:, 0:1] * corner[:, 0]
    mixed += b[:, 1:2] * corner[:, 1]
    mixed += b[:, 2:3] * corner[:, 2]
    t, s, nn = mixed[:, 0:3], mixed[:, 3], mixed[:, 4:7]
    n = np.asarray(normals, dtype=np.float32)
    # With B = s (N x T) the inverse of [T B N] has a closed form: its rows
    # times det are B x N = s (|N|^2 T - (N.T) N), N x T, and
    # T x B = s (|T|^2 N - (N.T) T), and det = s (|T|^2 |N|^2 - (N.T)^2), whose
    # sign is s. So x ~ (|N|^2 (T.n) - (N.T)(N.n), s (N x T).n, |T|^2 (N.n) - (N.T)(T.n)).
    tt = np.einsum("ij,ij->i", t, t)
    nn2 = np.einsum("ij,ij->i", nn, nn)
    nt = np.einsum("ij,ij->i", nn, t)
    a = np.einsum("ij,ij->i", t, n)
    c = np.einsum("ij,ij->i", nn, n)
    x = np.empty_like(n)
    x[:, 0] = nn2 * a - nt * c
    x[:, 1] = np.einsum("ij,ij->i", geometry.cross(nn, t), n) * np.where(s < 0, np.float32(-1.0), np.float32(1.0))
    x[:, 2] = tt * c - nt * a
    det = tt * nn2 - nt * nt
    length = np.sqrt(np.einsum("ij,ij->i", x, x))
    singular = ~(det > 1e-12 * np.maximum(tt * nn2, 1e-30)) | ~(length > 0)
    x /= np.where(singular, 1.0, length)[:, None]
    x[singular] = (0.0, 0.0, 1.0)
    if green == "down":
        x[:, 1] = -x[:, 1]
    return x


#: First line of a tangents file (:func:`write_tangents`).
TANGENTS_HEADER = "# toonbake tangents 1"


def write_tangents(path: str, tangents: np.ndarray, *, comment: str = "") -> None:
    """Write per-vertex tangents (V, 4) as text: a header line, optional
    ``#`` comment lines, then one line ``tx ty tz w`` per vertex, in the
    order of the OBJ's ``v`` lines (toonbake's OBJ writer gives every corner
    one index, so that is also the ``vt``/``vn`` order). Shortest exact
    float text, so files are deterministic and read back exactly."""
    t = np.asarray(tangents, dtype=np.float64) + 0.0
    lines = [TANGENTS_HEADER] + [f"# {line}" for line in comment.splitlines()]
    lines += [" ".join(map(repr, row)) for row in t.tolist()]
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        fh.write("\n".join(lines))
        fh.write("\n")


def read_tangents(path: str) -> np.ndarray:
    """(V, 4) float64 tangents from a file :func:`write_tangents` wrote."""
    with open(path, encoding="ascii") as fh:
        first = fh.readline().rstrip("\n")
        if first != TANGENTS_HEADER:
            raise MeshError(f"{path}: not a toonbake tangents file")
        rows = [line.split() for line in fh if line.strip() and not line.startswith("#")]
    t = np.array(rows, dtype=np.float64).reshape(-1, 4)
    return t
