import math
from pathlib import Path

import numpy as np
import pytest
from tangent_meshes import MESHES, mirrored

from toonbake import procedural
from toonbake.errors import MeshError
from toonbake.geometry import vertex_normals
from toonbake.meshio import Mesh
from toonbake.tangent import (
    TangentFrame,
    corner_tangents,
    read_tangents,
    split_tangent_seams,
    tangent_space_normals,
    vertex_tangents,
    write_tangents,
)

GOLDENS = Path(__file__).parent / "data" / "blender_tangents.npz"


def angle_between(a, b):
    """Degrees between rows, robust near 0 (atan2 of |a x b| and a . b)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1)))


def golden_names():
    with np.load(GOLDENS) as g:
        return sorted({k.split("/")[0] for k in g.files if "/" in k})


@pytest.mark.parametrize("name", golden_names())
def test_agrees_with_blenders_mikktspace(name):
    """Blender 5.0.1's Mesh.calc_tangents (its MikkTSpace port) on meshes that
    exercise each rule: mirrored UVs, zero-UV-area triangles whose group
    depends on face order, degenerate triangles, non-manifold edges, hard
    edges, an xatlas atlas (bench/blender_goldens.py made the file)."""
    with np.load(GOLDENS) as g:
        v, f, n, uv = (g[f"{name}/{k}"] for k in ("vertices", "faces", "normals", "uvs"))
        ours = corner_tangents(v, f, n, uv)
        blender_t, blender_sign = g[f"{name}/tangent"], g[f"{name}/sign"]
    assert np.array_equal(ours[..., 3], blender_sign)
    # Blender's port weights corners with an approximate acos (4.5e-5 rad);
    # we use the exact one: differences of 1e-4 degrees remain.
    assert angle_between(ours[..., :3], blender_t).max() < 1e-3


# --- an independent reference: mikktspace.hh's loops, one at a time -------------


def reference_mikktspace(v, f, n, uv):
    """A literal, sequential port of Blender's mikktspace.hh for triangle
    meshes (welding, degenerate prologue/epilogue, face tangents, neighbour
    pairing, recursive 4-rule groups, angle-weighted sums), float32 face
    quantities as there."""
    f32 = np.float32
    pos, nrm, tex = (np.asarray(a, f32)[f].reshape(-1, a.shape[1]) + f32(0) for a in (v, n, uv))
    ident = {}
    vid = np.empty(len(pos), int)
    for c in range(len(pos)):
        key = (pos[c].tobytes(), nrm[c].tobytes(), tex[c].tobytes())
        vid[c] = ident.setdefault(key, c)
    tris = [
        t
        for t in range(len(f))
        if not (
            np.array_equal(pos[3 * t], pos[3 * t + 1])
            or np.array_equal(pos[3 * t], pos[3 * t + 2])
            or np.array_equal(pos[3 * t + 1], pos[3 * t + 2])
        )
    ]
    degen = [t for t in range(len(f)) if t not in set(tris)]
    T = len(tris)
    verts = [[vid[3 * t + i] for i in range(3)] for t in tris]
    tangent, orient, gwa = [], [], []
    for t in tris:
        p, q = pos[3 * t : 3 * t + 3], tex[3 * t : 3 * t + 3]
        t21x, t21y, t31x, t31y = q[1, 0] - q[0, 0], q[1, 1] - q[0, 1], q[2, 0] - q[0, 0], q[2, 1] - q[0, 1]
        d1, d2 = p[1] - p[0], p[2] - p[0]
        area = t21x * t31y - t21y * t31x
        vos, vot = t31y * d1 - t21y * d2, -t31x * d1 + t21x * d2
        o = bool(area > 0)
        tan, any_ = np.zeros(3), True
        if abs(area) > np.finfo(f32).tiny:
            los = vos[0] * vos[0] + vos[1] * vos[1] + vos[2] * vos[2]
            lot = vot[0] * vot[0] + vot[1] * vot[1] + vot[2] * vot[2]
            if los > np.finfo(f32).tiny:
                tan = vos.astype(float) * ((1.0 if o else -1.0) / math.sqrt(los))
                any_ = not lot > np.finfo(f32).tiny
        tangent.append(tan)
        orient.append(o)
        gwa.append(any_)
    neighbour = [[-1] * 3 for _ in range(T)]
    entries = sorted(
        ((min(verts[t][i], verts[t][(i + 1) % 3]), max(verts[t][i], verts[t][(i + 1) % 3])), t, i)
        for t in range(T)
        for i in range(3)
    )
    for x, (key, ta, ia) in enumerate(entries):
        if neighbour[ta][ia] >= 0:
            continue
        for key_b, tb, ib in entries[x + 1 :]:
            if key_b != key:
                break
            if (
                neighbour[tb][ib] < 0
                and verts[ta][ia] == verts[tb][(ib + 1) % 3]
                and verts[ta][(ia + 1) % 3] == verts[tb][ib]
            ):
                neighbour[ta][ia], neighbour[tb][ib] = tb, ta
                break
    group = [[-1] * 3 for _ in range(T)]
    groups = []  # (representative, orientation)

    def assign(t, g):
        if t < 0:
            return
        i = verts[t].index(groups[g][0])
        if group[t][i] >= 0:
            return
        if gwa[t] and group[t] == [-1, -1, -1]:
            orient[t] = groups[g][1]
        if orient[t] != groups[g][1]:
            return
        group[t][i] = g
        assign(neighbour[t][i], g)
        assign(neighbour[t][(i - 1) % 3], g)

    for t in range(T):
        for i in range(3):
            if gwa[t] or group[t][i] >= 0:
                continue
            groups.append((verts[t][i], orient[t]))
            group[t][i] = len(groups) - 1
            assign(neighbour[t][i], len(groups) - 1)
            assign(neighbour[t][(i - 1) % 3], len(groups) - 1)
    sums = np.zeros((len(groups), 3))

    def project(nn, vv):
        p = vv - nn * (nn @ vv)
        length = np.linalg.norm(p)
        return p / length if length else p

    for t in range(T):
        if gwa[t]:
            continue
        c = [3 * tris[t] + i for i in range(3)]
        for i in range(3):
            if group[t][i] < 0:
                continue
            nn, p0 = nrm[c[i]].astype(float), pos[c[i]].astype(float)
            e1 = project(nn, pos[c[(i + 1) % 3]].astype(float) - p0)
            e2 = project(nn, pos[c[(i + 2) % 3]].astype(float) - p0)
            sums[group[t][i]] += project(nn, tangent[t]) * math.acos(max(-1.0, min(1.0, e1 @ e2)))
    out = np.zeros((len(f), 3, 4))
    out[:, :, 0], out[:, :, 3] = 1.0, -1.0
    for t in range(T):
        for i in range(3):
            g = group[t][i]
            if g >= 0:
                length = np.linalg.norm(sums[g])
                out[tris[t], i, :3] = sums[g] / length if length else sums[g]
                out[tris[t], i, 3] = 1.0 if groups[g][1] else -1.0
    first = {}
    for t in range(T):
        for i in range(3):
            first.setdefault(verts[t][i], (tris[t], i))
    for d in degen:
        for i in range(3):
            src = first.get(vid[3 * d + i])
            if src is not None:
                out[d, i] = out[src]
    return out


def random_mesh(seed):
    """A jittered relief with random UV flips, collapsed UVs, a degenerate
    triangle, and shared UVs along random seams: every path of the code."""
    rng = np.random.default_rng(seed)
    m = procedural.heightfield(
        lambda x, y: 0.1 * np.sin(4 * x + seed) * y,
        lambda x, y: (0.4 * np.cos(4 * x + seed) * y, 0.1 * np.sin(4 * x + seed)),
        6,
    )
    v = m.vertices + rng.normal(scale=0.01, size=m.vertices.shape)
    uv = m.uvs + rng.normal(scale=0.02, size=m.uvs.shape)
    flip = rng.random(len(uv)) < 0.15
    uv[flip] = uv[flip][:, ::-1]
    collapse = rng.choice(len(m.faces), 3, replace=False)
    for t in collapse:  # zero UV area: two corners at one UV
        a, b, c = m.faces[t]
        uv[c] = uv[a]
    f = m.faces.copy()
    v[f[0, 1]] = v[f[0, 0]]  # a degenerate triangle (and its neighbours deformed)
    return Mesh(vertices=v, faces=f, normals=vertex_normals(v, f), uvs=uv)


@pytest.mark.parametrize("seed", range(6))
def test_vectorised_equals_the_literal_reference(seed):
    m = random_mesh(seed)
    ours = corner_tangents(m.vertices, m.faces, m.normals, m.uvs)
    ref = reference_mikktspace(m.vertices, m.faces, m.normals, m.uvs)
    assert np.array_equal(ours[..., 3], ref[..., 3])
    assert np.abs(ours[..., :3] - ref[..., :3]).max() < 1e-9


@pytest.mark.parametrize("name", sorted(MESHES))
def test_literal_reference_on_the_rule_meshes(name):
    m = MESHES[name]()
    assert np.allclose(
        corner_tangents(m.vertices, m.faces, m.normals, m.uvs),
        reference_mikktspace(m.vertices, m.faces, m.normals, m.uvs),
        atol=1e-9,
    )


# --- analytic cases ---------------------------------------------------------------


def test_flat_quad_has_the_uv_axes():
    t = vertex_tangents(procedural.quad())
    assert np.array_equal(t, np.tile([1.0, 0.0, 0.0, 1.0], (4, 1)))
    q = procedural.quad()
    turned = q.replace(uvs=np.stack([q.uvs[:, 1], 1 - q.uvs[:, 0]], axis=1))  # u along +y
    assert np.allclose(vertex_tangents(turned), np.tile([0.0, 1.0, 0.0, 1.0], (4, 1)))
    mirror = q.replace(uvs=np.stack([1 - q.uvs[:, 0], q.uvs[:, 1]], axis=1))  # u along -x: mirrored
    assert np.allclose(vertex_tangents(mirror), np.tile([-1.0, 0.0, 0.0, -1.0], (4, 1)))


def test_tangents_are_unit_and_orthogonal_to_the_normals():
    m = mirrored()
    ct = corner_tangents(m.vertices, m.faces, m.normals, m.uvs)
    assert np.allclose(np.linalg.norm(ct[..., :3], axis=-1), 1.0)
    assert np.abs(np.einsum("fkj,fkj->fk", ct[..., :3], m.normals[m.faces])).max() < 1e-6


def test_cylinder_tangents_follow_the_circumference():
    k, rows = 24, 4
    a = 2 * np.pi * np.arange(k + 1) / k  # a UV seam: the first column repeated at u = 1
    z = np.linspace(0, 1, rows + 1)
    aa, zz = np.meshgrid(a, z)
    v = np.stack([np.cos(aa).ravel(), np.sin(aa).ravel(), zz.ravel()], axis=1)
    uv = np.stack([(aa / (2 * np.pi)).ravel(), zz.ravel()], axis=1)
    faces = procedural.grid_faces(k, rows)
    normals = np.stack([np.cos(aa).ravel(), np.sin(aa).ravel(), 0 * zz.ravel()], axis=1)
    t = vertex_tangents(Mesh(vertices=v, faces=faces, normals=normals, uvs=uv))
    expected = np.stack([-np.sin(aa).ravel(), np.cos(aa).ravel(), 0 * zz.ravel()], axis=1)  # d/du of the position
    # Each vertex averages its faces' (chord) tangents: exact by symmetry.
    assert np.abs(t[:, :3] - expected).max() < 1e-6
    assert np.all(t[:, 3] == 1.0)


def test_rotating_the_mesh_rotates_the_tangents():
    m = MESHES["non_manifold"]()
    c, s = np.cos(0.7), np.sin(0.7)
    r = np.array([[c, -s, 0], [s * 0.6, c * 0.6, -0.8], [s * 0.8, c * 0.8, 0.6]])
    a = corner_tangents(m.vertices, m.faces, m.normals, m.uvs)
    b = corner_tangents(m.vertices @ r.T, m.faces, m.normals @ r.T, m.uvs)
    assert np.allclose(b[..., :3], a[..., :3] @ r.T, atol=1e-6)
    assert np.array_equal(a[..., 3], b[..., 3])


def test_a_uv_fold_is_split_so_tangents_fit_per_vertex():
    m = mirrored()  # the middle column has corners of both orientations
    with pytest.raises(MeshError, match="split"):
        vertex_tangents(m)
    corners = corner_tangents(m.vertices, m.faces, m.normals, m.uvs)
    split, tangents = split_tangent_seams(m, corners)
    assert len(split.vertices) == len(m.vertices) + 9  # the 9 vertices of the mirror column
    assert np.array_equal(split.vertices[: len(m.vertices)], m.vertices)
    # Per vertex now, and what MikkTSpace computes again on the split mesh.
    assert np.array_equal(tangents[split.faces], corners)
    again = corner_tangents(split.vertices, split.faces, split.normals, split.uvs)
    assert np.allclose(again, corners, atol=1e-12)
    assert np.array_equal(vertex_tangents(split), tangents)


def test_tangents_file_round_trips(tmp_path):
    t = vertex_tangents(MESHES["hard_cube"]())
    write_tangents(tmp_path / "x.txt", t, comment="two\nlines")
    assert np.array_equal(read_tangents(tmp_path / "x.txt"), t)
    (tmp_path / "bad.txt").write_text("1 2 3 4\n")
    with pytest.raises(MeshError, match="not a toonbake tangents file"):
        read_tangents(tmp_path / "bad.txt")


def decode_in_shader(frame, tri, bary, x):
    """What an engine does with a tangent-space texel (MikkTSpace's pixel
    shader): n = normalize(x_t T + x_b B + x_n N), B = sign cross(N, T)."""
    c = frame.corners[tri].astype(np.float64)
    t = np.einsum("nk,nkj->nj", bary, c[:, :, :3])
    s = np.sign(np.einsum("nk,nk->n", bary, c[:, :, 3]))
    nn = np.einsum("nk,nkj->nj", bary, frame.normals[frame.faces[tri]].astype(np.float64))
    b = s[:, None] * np.cross(nn, t)
    n = x[:, 0:1] * t + x[:, 1:2] * b + x[:, 2:3] * nn
    return n / np.linalg.norm(n, axis=1)[:, None]


def test_tangent_space_normals_invert_the_shader_decode():
    m = mirrored()
    corners = corner_tangents(m.vertices, m.faces, m.normals, m.uvs)
    frame = TangentFrame(corners=corners.astype(np.float32), normals=m.normals.astype(np.float32), faces=m.faces)
    rng = np.random.default_rng(3)
    tri = rng.integers(0, len(m.faces), 500)
    bary = rng.dirichlet([1, 1, 1], 500)
    local = np.einsum("nk,nkj->nj", bary, m.normals[m.faces[tri]])
    n = local + rng.normal(scale=0.3, size=local.shape)
    n /= np.linalg.norm(n, axis=1)[:, None]
    x = tangent_space_normals(frame, tri, bary, n)
    assert np.allclose(np.linalg.norm(x, axis=1), 1, atol=1e-6)
    assert angle_between(decode_in_shader(frame, tri, bary, x.astype(np.float64)), n).max() < 1e-3
    # Green down (DirectX) flips the second component only.
    y = tangent_space_normals(frame, tri, bary, n, green="down")
    assert np.array_equal(y[:, 1], -x[:, 1]) and np.array_equal(y[:, [0, 2]], x[:, [0, 2]])
    # The interpolated normal itself is (0, 0, 1).
    flat = tangent_space_normals(frame, tri, bary, local / np.linalg.norm(local, axis=1)[:, None])
    assert np.abs(flat - [0, 0, 1]).max() < 1e-5
