"""toonbake.ao.occlusion on scenes with an analytic answer: an open plane
(1), a closed box (0), and a plane under a parallel occluder, where the
occluded directions within ``distance`` form a cap of the hemisphere."""

import numpy as np
import pytest

from toonbake import ao
from toonbake.meshio import Mesh
from toonbake.rays import RayScene

UP = np.array([0.0, 0.0, 1.0])


def square(half: float, z: float, up: bool = True) -> Mesh:
    v = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    return Mesh(vertices=v, faces=f if up else f[:, ::-1])


def scene_of(*meshes: Mesh) -> RayScene:
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    vertices = np.concatenate([m.vertices for m in meshes])
    faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)])
    return RayScene(vertices, faces, threads=1)


def points_on_ground(n: int, half: float) -> np.ndarray:
    g = np.linspace(-half, half, n)
    x, y = np.meshgrid(g, g)
    return np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)


def occlusion(scene, points, *, rays: int, distance: float) -> np.ndarray:
    n = np.tile(UP, (len(points), 1))
    return ao.occlusion(scene, points, n, n, np.arange(len(points)), rays=rays, distance=distance, offset=1e-5)


def test_an_open_plane_is_one():
    """The plane's own rays start above it (offset along the geometric normal) and go up."""
    scene = scene_of(square(10.0, 0.0))
    np.testing.assert_array_equal(occlusion(scene, points_on_ground(5, 1.0), rays=64, distance=5.0), 1.0)


def test_inside_a_closed_box_is_zero():
    """Every direction hits a wall within the box's diagonal."""
    walls = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            face = square(1.0, sign)
            v = np.roll(face.vertices, axis - 2, axis=1)  # the square z = +-1 moved to axis = +-1
            walls.append(Mesh(vertices=v, faces=face.faces))
    points = points_on_ground(4, 0.8) - [0.0, 0.0, 0.999]  # on the floor, inside
    np.testing.assert_array_equal(occlusion(scene_of(*walls), points, rays=64, distance=4.0), 0.0)


@pytest.mark.parametrize("height, distance", [(0.5, 1.0), (0.3, 0.6), (0.8, 1.0)])
def test_a_parallel_occluder_leaves_the_analytic_fraction(height, distance):
    """An occluder at height h is within ``distance`` D along the directions
    with cos(theta) >= h / D: a cap of the hemisphere whose cosine-weighted
    share is 1 - (h/D)^2, so AO = (h/D)^2. (The occluder is wide enough that
    every such ray meets it: half-side D.)

    Tolerance: each sample's estimate is a mean of ``rays`` stratified
    cosine-weighted indicators, whose variance is at most that of
    independent ones, p (1 - p) / rays (proportional stratified sampling
    never does worse than simple random sampling). The mean over the 400
    samples, decorrelated by their rotations, then has sigma <=
    sqrt(p (1 - p) / (rays * 400)) = 0.0014 at p = 1/4, rays = 256; 0.008
    is over 5 sigma. A single sample gets 6 sigma of its own bound."""
    expected = (height / distance) ** 2
    rays = 256
    scene = scene_of(square(10.0, 0.0), square(distance, height, up=False))
    values = occlusion(scene, points_on_ground(20, 0.05), rays=rays, distance=distance)
    sigma_one = np.sqrt(expected * (1 - expected) / rays)
    assert abs(values.mean() - expected) < 0.008
    assert np.all(np.abs(values - expected) < 6 * sigma_one)


def test_same_inputs_same_bits_and_threads_do_not_matter():
    occluder = square(1.0, 0.5, up=False)
    points = points_on_ground(30, 0.4)
    n = np.tile(UP, (len(points), 1))
    args = (points, n, n, np.arange(len(points)))
    kwargs = dict(rays=16, distance=1.0, offset=1e-5)
    one = ao.occlusion(scene_of(square(5.0, 0.0), occluder), *args, **kwargs)
    again = ao.occlusion(scene_of(square(5.0, 0.0), occluder), *args, **kwargs)
    threaded = ao.occlusion(RayScene(*_joined(square(5.0, 0.0), occluder), threads=2), *args, **kwargs)
    np.testing.assert_array_equal(one, again)
    np.testing.assert_array_equal(one, threaded)
    assert one.dtype == np.float32 and np.all((one >= 0) & (one <= 1))


def _joined(a: Mesh, b: Mesh):
    return np.concatenate([a.vertices, b.vertices]), np.concatenate([a.faces, b.faces + len(a.vertices)])


def test_cosine_directions_are_unit_and_in_the_upper_hemisphere():
    d = ao.cosine_directions(ao.base_points(64))
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
    assert np.all(d[:, 2] > 0)
    # Malley's method: z = sqrt(1 - u1), so the mean of z^2 over a uniform u1 is 1/2.
    assert np.mean(d[:, 2] ** 2) == pytest.approx(0.5, abs=1.0 / 64)


def test_an_empty_batch_is_empty():
    empty = np.zeros((0, 3))
    out = ao.occlusion(
        scene_of(square(1.0, 0.0)), empty, empty, empty, np.zeros(0, np.int64), rays=8, distance=1.0, offset=1e-5
    )
    assert out.shape == (0,)
