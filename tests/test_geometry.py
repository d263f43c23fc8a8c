import numpy as np

from toonbake import procedural
from toonbake.geometry import corner_normals, face_normals, vertex_normals, weld


def box():
    import trimesh

    b = trimesh.creation.box()
    return np.asarray(b.vertices, float), np.asarray(b.faces, np.int64)


def test_weld_and_split_vertices_share_normals():
    s = procedural.icosphere(2)
    v = np.concatenate([s.vertices, s.vertices])  # every position twice
    f = np.concatenate([s.faces[: len(s.faces) // 2], s.faces[len(s.faces) // 2 :] + len(s.vertices)])
    unique, index = weld(v)
    assert len(unique) == len(s.vertices) and np.array_equal(unique[index], v)
    n = vertex_normals(v, f)
    assert np.array_equal(n[: len(s.vertices)], n[len(s.vertices) :])
    assert (
        np.degrees(np.arccos(np.clip(np.sum(n[: len(s.vertices)] * s.normals, 1), -1, 1))).max() < 2.0
    )  # area weighting on a coarse icosphere


def test_corner_normals_keep_creases_sharp_and_smooth_surfaces_smooth():
    v, f = box()
    fn = face_normals(v, f)
    fn /= np.linalg.norm(fn, axis=1)[:, None]
    assert np.allclose(corner_normals(v, f, 60), fn[:, None, :])
    assert np.allclose(corner_normals(v, f, 180), vertex_normals(v, f)[f])  # no crease: smooth
    s = procedural.icosphere(3)
    assert np.allclose(corner_normals(s.vertices, s.faces, 60), vertex_normals(s.vertices, s.faces)[s.faces])
