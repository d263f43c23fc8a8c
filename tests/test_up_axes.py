"""Any up axis (toonbake.conventions, "Up axes"): the six signed frames,
and billboard, sweep, preview, view and export in them. A mesh turned so
that its up is axis U, seen with ``--up U``, is the unturned mesh seen with
``--up y``; y and z are exactly the frames they always were."""

import json
import math

import numpy as np
import pytest

from toonbake import billboard as bb
from toonbake import procedural
from toonbake import sweep as sweeping
from toonbake.conventions import UP_AXES, decode_normals, from_up_frame, up_axis, up_frame
from toonbake.errors import OptionError
from toonbake.meshio import Mesh

AXIS = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}


def turn(up):
    """(3, 3) rotation Q taking the y-up frame (x, y, z) to ``up``'s
    (R, U, F): its columns."""
    return np.stack(up_frame(up), axis=1)


@pytest.fixture(scope="module")
def lumpy():
    """An icosphere squashed and sheared so that no turn or mirror maps it
    onto itself, plus a nose towards +z (the front) and a hat towards +y."""
    m = procedural.icosphere(4)
    v = m.vertices * (1.0, 1.3, 0.8)
    v[:, 0] += 0.25 * v[:, 1] ** 2
    v[:, 2] += 0.5 * np.clip(v[:, 2], 0.6, None) - 0.3
    v[:, 1] += 0.6 * np.clip(v[:, 1] - 0.9, 0.0, None)
    return Mesh(vertices=v, faces=m.faces)


def turned(mesh, up):
    return Mesh(vertices=mesh.vertices @ turn(up).T, faces=mesh.faces)


# ---------------------------------------------------------------- frames


@pytest.mark.parametrize("up", UP_AXES)
def test_each_up_frame_is_a_right_handed_signed_axis_frame_with_that_up(up):
    right, upv, front = up_frame(up)
    np.testing.assert_array_equal(upv, AXIS[up])
    q = turn(up)
    np.testing.assert_array_equal(q.T @ q, np.eye(3))
    assert np.linalg.det(q) == 1.0
    np.testing.assert_array_equal(np.cross(right, upv), front)
    assert set(q.reshape(-1)) <= {0.0, 1.0, -1.0}
    # The shortest turn from +y to U: the axes perpendicular to both stay.
    kept = np.cross(AXIS["+y"], AXIS[up])
    if np.any(kept):
        np.testing.assert_array_equal(q @ kept, kept)


def test_y_and_z_are_the_frames_they_always_were():
    # (R, U, F) as the billboard and the viewer hard-coded them before.
    for up, frame in {"y": ((1, 0, 0), (0, 1, 0), (0, 0, 1)), "z": ((1, 0, 0), (0, 0, 1), (0, -1, 0))}.items():
        for a, b in zip(up_frame(up), frame):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(up_frame("+" + up), frame):
            np.testing.assert_array_equal(a, b)


def test_spellings():
    assert [up_axis(u) for u in ("y", "+y", "z", "+z", "+x", "-x", "-y", "-z")] == ["y", "y", "z", "z", "+x", "-x", "-y", "-z"]
    for bad in ("x", "w", "", "+w", "Y", "++y", None):
        with pytest.raises(OptionError, match="--up"):
            up_axis(bad)


@pytest.mark.parametrize("up", UP_AXES)
def test_a_vector_in_y_up_terms_is_placed_in_the_up_frame(up):
    v = (0.3, 0.6, 1.0)
    assert from_up_frame(v, up) == tuple(turn(up) @ v)
    assert from_up_frame(v, "y") == v


# ---------------------------------------------------------------- sweep


@pytest.mark.parametrize("up", UP_AXES)
def test_the_sweep_circles_the_up_axis(up):
    right, upv, front = up_frame(up)
    for az in (0, 37, 180, 300):
        np.testing.assert_allclose(sweeping.light_direction(az, 90, up), upv, atol=1e-15)
        np.testing.assert_allclose(sweeping.light_direction(az, -90, up), -upv, atol=1e-15)
    np.testing.assert_array_equal(sweeping.light_direction(0, 0, up), front)
    np.testing.assert_allclose(sweeping.light_direction(90, 0, up), right, atol=1e-15)
    assert sweeping.front_view(up) == tuple(front)
    # Always the y formula turned: L(a, E) = Q L_y(a, E).
    for az, el in ((20, 30), (250, -60)):
        np.testing.assert_allclose(sweeping.light_direction(az, el, up), turn(up) @ sweeping.light_direction(az, el, "y"), atol=0)


def test_the_sweep_keeps_cli_md_formulas_to_the_bit():
    for az, el in ((0, 30), (10, 30), (123.4, -17), (350, 89)):
        a, e = math.radians(az), math.radians(el)
        assert sweeping.light_direction(az, el, "y") == (math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a))
        assert sweeping.light_direction(az, el, "z") == (math.cos(e) * math.sin(a), -math.cos(e) * math.cos(a), math.sin(e))


# ---------------------------------------------------------------- billboard


@pytest.mark.parametrize("up", UP_AXES)
def test_view_frames_turn_with_the_up_axis(up):
    q = turn(up)
    for az, el in ((0, 0), (90, 0), (30, 20), (200, -75), (0, 90), (0, -90)):
        for a, b in zip(bb.view_basis(az, el, up), bb.view_basis(az, el, "y")):
            np.testing.assert_array_equal(a, q @ b)
        direction = bb.view_direction(az, el, up)
        assert bb.view_angles(direction, up) == pytest.approx(bb.view_angles(bb.view_direction(az, el, "y"), "y"), abs=1e-9)


@pytest.mark.parametrize("up", UP_AXES)
def test_a_billboard_of_the_turned_mesh_about_its_up_is_the_y_up_billboard(lumpy, up):
    """Coverage equal but for a few silhouette pixels at most (Embree need
    not be bit-symmetric under axis permutations; measured: none differ);
    normals, turned back, equal to float32 rounding."""
    q = turn(up)
    views = ["front", "left", "top", "30,20", "200,-45"]
    reference = bb.render_sheet(lumpy, views, size=48, up="y", samples=4).pixels
    other = bb.render_sheet(turned(lumpy, up), views, size=48, up=up, samples=4).pixels
    alpha_a, alpha_b = reference[..., 3], other[..., 3]
    assert alpha_a.sum() > 0.2 * alpha_a.size  # the views see the mesh
    assert np.abs(alpha_a - alpha_b).max() <= 0.25 + 1e-6  # at most one sample of four
    assert (alpha_a != alpha_b).mean() < 0.001
    both = (alpha_a > 0) & (alpha_b > 0)
    # Turned back in float64 before decoding (arccos near 1 of float32 would
    # show 0.03 deg of noise): measured agreement 4e-6.
    n_a = 2.0 * reference[..., :3].astype(np.float64)[both] - 1.0
    n_b = (2.0 * other[..., :3].astype(np.float64)[both] - 1.0) @ q  # Q^T n
    assert np.abs(n_a - n_b).max() < 1e-4


@pytest.mark.parametrize("up", ["+y", "+z"])
def test_plus_y_and_plus_z_billboards_are_y_and_z_to_the_bit(lumpy, up):
    a = bb.render(lumpy, "30,20", size=24, up=up)
    b = bb.render(lumpy, "30,20", size=24, up=up[1])
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("up", UP_AXES)
def test_octahedral_atlases_turn_with_the_up_axis(up):
    q = turn(up)
    for a, b in zip(bb.octahedral_views(5, up), bb.octahedral_views(5, "y")):
        np.testing.assert_allclose(a.direction, q @ b.direction, atol=1e-15)
        assert a.view.name == b.view.name
