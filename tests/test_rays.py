"""toonbake.rays.RayScene on analytic geometry: a unit quad and a sphere."""

import numpy as np
import pytest

from toonbake import procedural
from toonbake.rays import _CHUNK_RAYS, RayScene


@pytest.fixture(scope="module")
def quad():
    mesh = procedural.quad()  # [0, 1]^2 at z = 0, faces (0, 1, 2) and (0, 2, 3)
    return mesh, RayScene(mesh.vertices, mesh.faces, threads=1)


def grid_points(n: int, lo: float, hi: float, z: float) -> np.ndarray:
    g = (np.arange(n) + 0.5) / n * (hi - lo) + lo
    x, y = np.meshgrid(g, g)
    return np.stack([x.ravel(), y.ravel(), np.full(n * n, z)], axis=1)


def test_rays_down_onto_the_quad_hit_where_they_cross_it(quad):
    mesh, scene = quad
    origins = grid_points(8, 0.0, 1.0, 2.0)
    hits = scene.intersect(origins, np.tile([0.0, 0.0, -1.0], (len(origins), 1)), 10.0)
    assert hits.hit.all()
    np.testing.assert_allclose(hits.t, 2.0, atol=1e-6)  # float32 Embree: distance to 1 ulp-ish
    # The barycentrics give back the crossing point: (1-u-v) p0 + u p1 + v p2.
    corners = mesh.vertices[mesh.faces[hits.prim]]
    u, v = hits.u[:, None].astype(np.float64), hits.v[:, None].astype(np.float64)
    points = (1 - u - v) * corners[:, 0] + u * corners[:, 1] + v * corners[:, 2]
    np.testing.assert_allclose(points, origins * [1, 1, 0], atol=1e-6)
    # Face 0 is below the diagonal y = x, face 1 above it (on it, either).
    off = origins[:, 0] != origins[:, 1]
    np.testing.assert_array_equal(hits.prim[off], np.where(origins[off, 1] < origins[off, 0], 0, 1))


def test_both_sides_are_hit(quad):
    _, scene = quad
    hits = scene.intersect(np.array([[0.3, 0.6, -1.5]]), np.array([[0.0, 0.0, 1.0]]), np.inf)
    assert hits.prim[0] >= 0 and hits.t[0] == pytest.approx(1.5, abs=1e-6)


def test_misses_have_prim_minus_one_infinite_t_and_zero_barycentrics(quad):
    _, scene = quad
    origins = np.array([[1.5, 0.5, 1.0], [0.5, 0.5, 1.0], [0.5, -0.2, 1.0]])
    directions = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])  # outside, away, outside
    hits = scene.intersect(origins, directions, 100.0)
    np.testing.assert_array_equal(hits.prim, [-1, -1, -1])
    assert not hits.hit.any() and np.all(np.isinf(hits.t))
    np.testing.assert_array_equal(hits.u, 0.0)
    np.testing.assert_array_equal(hits.v, 0.0)
    assert hits.prim.dtype == np.int64 and hits.t.dtype == np.float64


def test_tfar_bounds_the_search_per_ray(quad):
    """A surface at distance 1 is found with tfar 1.5, not with 0.5; tfar may be per ray."""
    _, scene = quad
    origins = np.tile([0.5, 0.25, 1.0], (3, 1))
    down = np.tile([0.0, 0.0, -1.0], (3, 1))
    tfar = np.array([0.5, 1.5, np.inf])
    np.testing.assert_array_equal(scene.intersect(origins, down, tfar).hit, [False, True, True])
    np.testing.assert_array_equal(scene.occluded(origins, down, tfar), [False, True, True])
    np.testing.assert_array_equal(scene.occluded(origins, -down, np.inf), [False, False, False])
    assert not scene.intersect(origins[:1], down[:1], 0.5).hit[0]  # a scalar tfar too


def test_an_empty_batch_is_empty(quad):
    _, scene = quad
    empty = np.zeros((0, 3))
    hits = scene.intersect(empty, empty, 1.0)
    assert hits.prim.shape == hits.t.shape == (0,)
    assert scene.occluded(empty, empty, 1.0).shape == (0,)


def test_the_nearest_hit_on_a_sphere_lies_on_its_facets():
    """Rays from the centre outward hit the faceted unit sphere between the
    facets' nearest plane and the vertices' radius; rays from outside hit
    its near side first."""
    sphere = procedural.icosphere(3)
    scene = RayScene(sphere.vertices, sphere.faces, threads=1)
    corners = sphere.vertices[sphere.faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    inradius = np.min(np.abs(np.einsum("ij,ij->i", normals / np.linalg.norm(normals, axis=1)[:, None], corners[:, 0])))
    rng = np.random.default_rng(5)
    d = rng.normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    out = scene.intersect(np.zeros_like(d), d, 10.0)
    assert out.hit.all()
    assert inradius - 1e-6 <= out.t.min() and out.t.max() <= 1.0 + 1e-6
    # From z = 5 straight down, the first hit is on the upper side, on a facet.
    xy = rng.uniform(-0.6, 0.6, size=(500, 2))
    origins = np.column_stack([xy, np.full(500, 5.0)])
    down = scene.intersect(origins, np.tile([0.0, 0.0, -1.0], (500, 1)), 10.0)
    assert down.hit.all()
    points = origins - down.t[:, None] * [0.0, 0.0, 1.0]
    radius = np.linalg.norm(points, axis=1)
    assert np.all(points[:, 2] > 0) and np.all((radius >= inradius - 1e-6) & (radius <= 1.0 + 1e-6))


def test_threads_and_chunks_do_not_change_the_result():
    mesh = procedural.quad()
    n = _CHUNK_RAYS + 1000  # two chunks
    rng = np.random.default_rng(3)
    origins = np.column_stack([rng.uniform(-0.2, 1.2, size=(n, 2)), np.ones(n)])
    down = np.tile([0.0, 0.0, -1.0], (n, 1))
    one = RayScene(mesh.vertices, mesh.faces, threads=1).intersect(origins, down, 5.0)
    two = RayScene(mesh.vertices, mesh.faces, threads=2).intersect(origins, down, 5.0)
    for a, b in zip((one.prim, one.u, one.v, one.t), (two.prim, two.u, two.v, two.t), strict=True):
        np.testing.assert_array_equal(a, b)
    inside = (origins[:, 0] >= 0) & (origins[:, 0] <= 1) & (origins[:, 1] >= 0) & (origins[:, 1] <= 1)
    np.testing.assert_array_equal(one.hit[~inside], False)
    assert one.hit[inside].mean() > 0.999  # rays exactly on the border may go either way


@pytest.fixture(params=["native", "embreex"])
def backend(request, monkeypatch):
    """Each RayScene backend: the library called directly, and embreex's
    classes (the fallback where that library cannot be found)."""
    import os

    from toonbake import rays

    if request.param == "embreex":
        monkeypatch.setattr(rays, "native", lambda: None)
    elif os.environ.get("TOONBAKE_EMBREE") == "embreex":
        pytest.skip("TOONBAKE_EMBREE=embreex asks for embreex's classes")
    return request.param


def test_the_wheels_library_is_called_directly():
    """On an installed embreex wheel the native backend is the one in use."""
    import os

    if os.environ.get("TOONBAKE_EMBREE") == "embreex":
        pytest.skip("TOONBAKE_EMBREE=embreex asks for embreex's classes")
    mesh = procedural.quad()
    assert RayScene(mesh.vertices, mesh.faces).backend == "native"


def test_the_scene_keeps_its_own_copy_of_the_mesh(backend):
    """Embree reads the scene's arrays in place: changing or freeing the
    caller's afterwards changes nothing."""
    mesh = procedural.quad()
    vertices, faces = mesh.vertices.copy(), mesh.faces.astype(np.uint32)
    scene = RayScene(vertices, faces)
    origins = grid_points(8, 0.0, 1.0, 1.0)
    down = np.tile([0.0, 0.0, -1.0], (len(origins), 1))
    before = scene.intersect(origins, down, 5.0)
    vertices[:] = 100.0
    faces[:] = 0
    del vertices, faces
    after = scene.intersect(origins, down, 5.0)
    assert before.hit.all()
    for a, b in zip((before.prim, before.u, before.v, before.t), (after.prim, after.u, after.v, after.t), strict=True):
        np.testing.assert_array_equal(a, b)


def test_hits_are_embreexs_own_results_over_several_chunks_and_tfar_is_left_alone(backend):
    """Either backend's hits are, bit for bit, those of a bare embreex scene
    of the same mesh on the whole batch at once (several chunks of either
    backend's work), converted as documented (prim int64, misses at u = v
    = 0, t = inf); occlusion agrees; the caller's tfar is not the array
    Embree writes into."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    sphere = procedural.icosphere(3)
    scene = RayScene(sphere.vertices, sphere.faces, threads=2)
    assert scene.backend == backend
    n = 2 * _CHUNK_RAYS + 77  # three chunks, the last one short
    rng = np.random.default_rng(11)
    origins = rng.uniform(-1.5, 1.5, size=(n, 3))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    tfar = rng.uniform(0.1, 2.0, size=n).astype(np.float32)
    before = tfar.copy()
    got = scene.intersect(origins, d, tfar)
    np.testing.assert_array_equal(tfar, before)
    bare = rtcore_scene.EmbreeScene()
    _keep = TriangleMesh(bare, sphere.vertices.astype(np.float32), sphere.faces.astype(np.int32))  # noqa: F841
    raw = bare.run(origins.astype(np.float32), d.astype(np.float32), dists=tfar.copy(), output=1)
    hit = raw["primID"] >= 0
    for chunk in (hit[:_CHUNK_RAYS], hit[-77:]):  # hits and misses, in the short chunk too
        assert chunk.any() and not chunk.all()
    assert got.prim.dtype == np.int64 and got.t.dtype == np.float64 and got.u.dtype == np.float32
    np.testing.assert_array_equal(got.prim, raw["primID"])
    np.testing.assert_array_equal(got.u, np.where(hit, raw["u"], 0))
    np.testing.assert_array_equal(got.v, np.where(hit, raw["v"], 0))
    np.testing.assert_array_equal(got.t, np.where(hit, raw["tfar"].astype(np.float64), np.inf))
    np.testing.assert_array_equal(scene.occluded(origins, d, tfar), hit)
    one = RayScene(sphere.vertices, sphere.faces, threads=1).intersect(origins, d, tfar)
    np.testing.assert_array_equal(one.prim, got.prim)
    np.testing.assert_array_equal(one.t, got.t)


def test_an_empty_scene_misses_everything(backend):
    scene = RayScene(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    hits = scene.intersect(np.zeros((2, 3)), np.tile([0.0, 0.0, 1.0], (2, 1)), 1.0)
    assert (hits.prim == -1).all() and np.isinf(hits.t).all()
    assert not scene.occluded(np.zeros((2, 3)), np.tile([0.0, 0.0, 1.0], (2, 1)), 1.0).any()
