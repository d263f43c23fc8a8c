"""toonbake.curvature on surfaces of known mean curvature: a sphere of
radius r (H = 1/r), a plane (0), a cylinder of radius r (H = 1/(2r))."""

import numpy as np
import pytest

from toonbake import curvature, procedural


def cylinder(radius: float, around: int, rings: int, length: float) -> tuple[np.ndarray, np.ndarray]:
    """An open cylinder about z, faces wound counter-clockwise seen from outside."""
    angle = np.arange(around) * 2 * np.pi / around
    z = np.linspace(0.0, length, rings + 1)
    vertices = np.stack(
        [np.tile(radius * np.cos(angle), rings + 1), np.tile(radius * np.sin(angle), rings + 1), np.repeat(z, around)],
        axis=1,
    )
    j, i = np.meshgrid(np.arange(rings), np.arange(around), indexing="ij")
    p = (j * around + i).ravel()
    q = (j * around + (i + 1) % around).ravel()
    faces = np.concatenate([np.stack([p, q, q + around], 1), np.stack([p, q + around, p + around], 1)])
    return vertices, faces


@pytest.mark.parametrize("radius", [0.5, 2.0])
def test_sphere_is_one_over_r_outside_and_minus_inside(radius):
    sphere = procedural.icosphere(3, radius)
    h = curvature.mean_curvature(sphere.vertices, sphere.faces)
    # The cotangent operator's error is O(edge^2); at 1280 faces (edges of
    # 0.1 r) it measures 3e-5 relative: 1e-4 bounds it.
    np.testing.assert_allclose(h * radius, 1.0, rtol=0, atol=1e-4)
    inside = curvature.mean_curvature(sphere.vertices, sphere.faces[:, ::-1])
    np.testing.assert_allclose(inside, -h, rtol=1e-12)


def test_plane_is_flat_including_its_boundary():
    plane = procedural.heightfield(lambda x, y: 0 * x, lambda x, y: (0 * x, 0 * y), 6, extent=3.0)
    np.testing.assert_allclose(curvature.mean_curvature(plane.vertices, plane.faces), 0.0, atol=1e-12)


@pytest.mark.parametrize("radius", [0.5, 1.5])
def test_cylinder_is_one_over_two_r(radius):
    """A regular cylinder's ring of every vertex is the same, and its cotangent
    Laplacian is exact: 1/(2r) to round-off. The open ends take their interior
    neighbours' value."""
    vertices, faces = cylinder(radius, 48, 10, 4.0)
    np.testing.assert_allclose(curvature.mean_curvature(vertices, faces), 1.0 / (2.0 * radius), rtol=1e-9)


def test_seam_copies_of_a_vertex_share_its_value():
    """The mesh is welded by position: a vertex duplicated at a UV seam is one point."""
    vertices, faces = cylinder(1.0, 16, 4, 2.0)
    # Split the seam at angle 0: faces on one side use copies of those vertices.
    seam = np.flatnonzero(np.isclose(vertices[:, 1], 0.0) & (vertices[:, 0] > 0))
    copies = np.arange(len(vertices), len(vertices) + len(seam))
    remap = np.arange(len(vertices))
    remap[seam] = copies
    split = faces.copy()
    right = vertices[faces].mean(axis=1)[:, 1] < 0
    split[right] = remap[faces[right]]
    h = curvature.mean_curvature(np.concatenate([vertices, vertices[seam]]), split)
    np.testing.assert_allclose(h, 0.5, rtol=1e-9)


def test_encode_maps_the_radius_to_the_ends():
    h = np.array([-4.0, -0.5, 0.0, 0.5, 4.0])
    np.testing.assert_array_equal(curvature.encode(h, 1.0), np.float32([0.0, 0.25, 0.5, 0.75, 1.0]))
    np.testing.assert_array_equal(
        curvature.encode(h, 2.0), np.float32([0.0, 0.0, 0.5, 1.0, 1.0])
    )  # a radius of 0.5 or less saturates
    assert curvature.encode(h, 2.0).dtype == np.float32


def test_auto_radius_maps_the_percentile_to_the_ends():
    h = np.linspace(-2.0, 2.0, 101)
    assert curvature.auto_radius(h, percentile=100.0) == pytest.approx(0.5)
    assert curvature.auto_radius(np.zeros(5), fallback=3.0) == 3.0
    assert curvature.auto_radius(np.array([np.nan, np.inf]), fallback=2.0) == 2.0
