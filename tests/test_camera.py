"""toonbake.camera and geometry.interpolate: views, framing, the two kinds of
rays, trace() on shapes whose hits are known analytically, budgets, and the
stage modules' imports."""

import ast
import doctest
import math
from pathlib import Path

import numpy as np
import pytest

from toonbake import billboard, camera as cam, geometry, preview, sweep
from toonbake.errors import BudgetError, OptionError
from toonbake.meshio import Mesh
from toonbake.procedural import icosphere, quad
from toonbake.rays import RayScene

ROOT = Path(__file__).resolve().parents[1]
UPS = ("+x", "-x", "+y", "-y", "+z", "-z")


@pytest.mark.parametrize("up", UPS)
def test_view_direction_is_the_sweep_formula_in_the_up_frame(up):
    front, right, upv = cam.axes(up)
    for az, el in [(0, 0), (90, 0), (33.3, 12.0), (200.0, -45.0), (359.0, 89.0), (10.0, -90.0)]:
        a, e = math.radians(az), math.radians(el)
        expected = math.cos(e) * (math.sin(a) * right + math.cos(a) * front) + math.sin(e) * upv
        for snap in (True, False):
            d = cam.view_direction(az, el, up, snap=snap)
            np.testing.assert_allclose(d, expected, atol=1e-15)
            assert abs(np.linalg.norm(d) - 1.0) < 1e-15
    # Snapped named views are exact axes; the sweep's lights are the plain values.
    assert cam.view_direction(90, 0, up).tolist() == (right + 0.0).tolist()
    assert sweep.light_direction(90.0, 0.0, up) == tuple(cam.view_direction(90.0, 0.0, up, snap=False))
    assert np.abs(cam.view_direction(90, 0, up, snap=False) - right).max() > 0  # cos(pi/2) is not 0


@pytest.mark.parametrize("up", ["+y", "+z", "-x"])
def test_view_basis_is_right_handed_orthonormal_and_round_trips_angles(up):
    for az, el in [(0, 0), (30, 20), (135, -60), (270, 90), (45, -90)]:
        d, r, u = cam.view_basis(az, el, up)
        frame = np.stack([r, u, d])
        np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-15)
        back = cam.view_angles(d, up)
        if abs(el) < 90:
            assert back == pytest.approx((az, el), abs=1e-9)
        else:
            assert back[1] == pytest.approx(el, abs=1e-9)


def test_named_views_and_parsing():
    assert cam.parse_view("Top") == cam.View(0.0, 90.0, "top")
    assert cam.parse_view("30,-20") == cam.View(30.0, -20.0)
    assert [v.label for v in cam.parse_views("front,90:10")] == ["front", "90,10"]
    assert cam.as_view((0.0, 0.0, 1.0)).azimuth == 0.0  # +z is the front for up y
    with pytest.raises(OptionError, match="elevation 91 is outside"):
        cam.parse_view("0,91")
    # The old homes answer with the same objects.
    assert billboard.View is cam.View and billboard.parse_view is cam.parse_view
    assert preview.Camera is cam.Camera and preview.Surface is cam.Surface and preview.MeshScene is cam.MeshScene


def test_framing_sphere_contains_every_used_vertex_of_every_mesh():
    rng = np.random.default_rng(3)
    a = Mesh(vertices=rng.normal(size=(50, 3)) * [3.0, 1.0, 0.5] + 7.0, faces=rng.integers(0, 40, size=(30, 3)))
    b = Mesh(vertices=rng.normal(size=(20, 3)) - 4.0, faces=rng.integers(0, 20, size=(10, 3)))
    centre, radius = cam.framing_sphere(a, b)
    for m in (a, b):
        used = m.vertices[np.unique(m.faces)]
        assert np.linalg.norm(used - centre, axis=1).max() <= radius * (1 + 1e-15)
    # The farthest used vertex is on the sphere; unused vertices do not count.
    everything = np.concatenate([a.vertices[np.unique(a.faces)], b.vertices[np.unique(b.faces)]])
    assert np.linalg.norm(everything - centre, axis=1).max() == pytest.approx(radius, rel=1e-15)
    far = a.replace(vertices=np.concatenate([a.vertices, [[1e6, 0, 0]]]))
    assert cam.framing_sphere(far, b)[1] == pytest.approx(radius, rel=1e-15)


def _pixels(width, height):
    x, y = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    return np.stack([x, y], axis=-1)


def test_orthographic_rays_are_parallel_and_perspective_rays_meet_at_the_eye():
    sphere = (np.array([1.0, -2.0, 0.5]), 2.0)
    xy = _pixels(7, 5)
    ortho = cam.make_camera("30,20", sphere, width=7, height=5)
    origins, directions, tfar = ortho.rays(xy)
    frame = ortho.frame
    np.testing.assert_allclose(directions, np.broadcast_to(-frame.direction, (35, 3)), atol=0)
    # Origins on the plane 2 r in front of the centre, outside the sphere; the rays cross it whole.
    np.testing.assert_allclose((origins - sphere[0]) @ frame.direction, 2 * sphere[1], rtol=1e-14)
    assert tfar == 4 * sphere[1]
    np.testing.assert_allclose(ortho.project(origins), xy.reshape(-1, 2), atol=1e-12)

    persp = cam.make_camera("30,20", sphere, width=7, height=5, projection="perspective", fov=40.0)
    origins, directions, tfar = persp.rays(xy)
    np.testing.assert_allclose(origins, np.broadcast_to(persp.eye, (35, 3)), atol=0)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, atol=1e-15)
    # The eye sits where the framed sphere's silhouette fills the fov.
    assert np.linalg.norm(persp.eye - sphere[0]) == pytest.approx(
        frame.half_extent / math.sin(math.radians(20.0)), rel=1e-14
    )
    assert tfar == pytest.approx(persp.distance + sphere[1], rel=1e-15)
    centre_ray = persp.rays(np.array([[3.5, 2.5]]))[1][0]
    np.testing.assert_allclose(centre_ray, -frame.direction, atol=1e-15)
    np.testing.assert_allclose(persp.project(persp.eye + 3.0 * directions), xy.reshape(-1, 2), atol=1e-10)
    # Perspective rays diverge: the corner rays are the half diagonal off the axis.
    corner = persp.rays(np.array([[0.0, 0.0]]))[1][0]
    tan = math.tan(math.radians(20.0))
    assert math.degrees(math.acos(corner @ -frame.direction)) == pytest.approx(
        math.degrees(math.atan(tan * math.hypot(7, 5) / 5)), rel=1e-12
    )


def test_a_cell_is_the_square_orthographic_camera():
    sphere = (np.zeros(3), 1.0)
    square = cam.make_camera("right", sphere, width=6, height=6)
    cell = square.frame.cell(6)
    a, b = square.rays(_pixels(6, 6)), cell.rays(_pixels(6, 6))
    np.testing.assert_allclose(a[0], b[0], atol=1e-15)
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2]


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_trace_hits_a_plane_at_its_depth_and_where_the_ray_crosses_it(projection):
    plane = quad(2.0, z=0.25)  # x, y in [0, 2] at z = 0.25, normal +z
    sphere = (np.array([1.0, 1.0, 0.25]), math.sqrt(2.0))
    camera = cam.make_camera("front", sphere, width=9, height=7, projection=projection, margin=0.0)
    surface = cam.trace(plane, camera, samples=4)
    assert surface.prim.shape == (7, 9, 4) and surface.depth.dtype == np.float32
    hit = surface.hit
    points = surface.points()
    # Every hit lies on the plane, and at its depth along its own ray.
    np.testing.assert_allclose(points[hit][:, 2], 0.25, atol=1e-6)
    if projection == "orthographic":
        expected = 2 * sphere[1] * np.ones(hit.sum())  # origins 2 r in front of the centre, on the plane's side
    else:
        expected = np.linalg.norm(points[hit] - camera.eye, axis=1)
    np.testing.assert_allclose(surface.depth[hit], expected, rtol=2e-7)
    # Barycentrics are convex and interpolate the corner positions to the hit point.
    bary = surface.barycentrics[hit]
    assert np.all(bary >= -1e-6) and np.allclose(bary.sum(axis=1), 1.0, atol=1e-6)
    corners = plane.corners[surface.prim[hit]]
    np.testing.assert_allclose(np.einsum("nk,nkj->nj", bary.astype(np.float64), corners), points[hit], atol=1e-6)
    # The square covers the frame's middle; its coverage is between 0 and 1 only on its border.
    coverage = surface.coverage
    assert coverage[3, 4] == 1.0 and coverage.min() >= 0


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_trace_a_sphere_hits_within_the_polyhedron_with_radial_normals(projection):
    ball = icosphere(4)  # vertices on the unit sphere, exact radial normals
    scene = cam.MeshScene(ball)
    camera = cam.make_camera("40,25", cam.bounding_sphere(ball.vertices), width=24, height=24, projection=projection)
    surface = scene.trace(camera, samples=1)
    hit = surface.hit[..., 0]
    points = scene.points(surface)[..., 0, :]
    # The convex polyhedron lies between its insphere (radius: the nearest
    # face plane) and the unit sphere, so every hit does too.
    fn = geometry.face_normals(ball.vertices, ball.faces)
    inner = np.min(
        np.einsum("ij,ij->i", fn / np.linalg.norm(fn, axis=1, keepdims=True), ball.vertices[ball.faces[:, 0]])
    )
    assert 0.99 < inner < 1
    r = np.linalg.norm(points[hit], axis=1)
    assert r.max() <= 1 + 1e-6 and r.min() >= inner - 1e-6
    # The nearest hit: the ray enters the unit sphere first, and meets the
    # polyhedron no later than it enters the insphere.
    xy = _pixels(24, 24)
    origins, directions, _ = camera.rays(xy)
    origins, directions = origins.reshape(24, 24, 3)[hit], directions.reshape(24, 24, 3)[hit]
    b = np.einsum("ij,ij->i", origins, directions)
    c = np.einsum("ij,ij->i", origins, origins)
    depth = surface.depth[..., 0][hit].astype(np.float64)
    assert np.all(depth >= (-b - np.sqrt(b * b - (c - 1.0))) * (1 - 1e-6))
    disc = b * b - (c - inner**2)
    through = disc >= 0
    assert np.all(depth[through] <= (-b - np.sqrt(disc))[through] * (1 + 1e-6))
    np.testing.assert_allclose(origins + surface.depth[..., 0][hit, None] * directions, points[hit], atol=1e-5)
    # Interpolated normals are radial to within the polyhedron's own error.
    normals, coverage = scene.normals(surface)
    cosine = np.einsum("ij,ij->i", normals[hit], points[hit] / r[:, None])
    assert cosine.min() > math.cos(math.radians(0.5))
    # Rays whose closest approach to the centre passes outside the unit sphere miss.
    closest = np.linalg.norm(
        camera.rays(xy)[0]
        - camera.rays(xy)[1] * np.einsum("ij,ij->i", camera.rays(xy)[0], camera.rays(xy)[1])[:, None],
        axis=1,
    )
    assert not np.any(hit.reshape(-1)[closest > 1.0 + 1e-6])
    assert np.all(hit.reshape(-1)[closest < 0.99])
    np.testing.assert_array_equal(coverage, hit.astype(np.float32))


def test_trace_blocks_are_the_trace_in_row_blocks(monkeypatch):
    ball = icosphere(2)
    camera = cam.make_camera("front", cam.bounding_sphere(ball.vertices), width=10, height=9)
    whole = cam.trace(RayScene(ball.vertices, ball.faces), camera, samples=2)
    monkeypatch.setattr(cam, "BLOCK_RAYS", 45)  # 2 rows of 10 pixels x 2 samples a block, at least one row
    blocks = list(cam.trace_blocks(ball, camera, samples=2))
    assert [(r0, r1) for r0, r1, _ in blocks] == [(0, 2), (2, 4), (4, 6), (6, 8), (8, 9)]
    np.testing.assert_array_equal(np.concatenate([b.prim for _, _, b in blocks]), whole.prim)
    np.testing.assert_array_equal(np.concatenate([b.u for _, _, b in blocks]), whole.u)
    assert whole.mesh is None and blocks[0][2].mesh is ball
    with pytest.raises(OptionError, match="samples"):
        cam.trace(ball, camera, samples=0)


def test_interpolate_is_exact_on_a_linear_field():
    rng = np.random.default_rng(11)
    vertices = rng.normal(size=(30, 3))
    faces = rng.integers(0, 30, size=(40, 3))
    A, c = rng.normal(size=(2, 3)), rng.normal(size=2)

    def field(p):
        return p @ A.T + c

    corner_values = field(vertices)[faces]  # (F, 3, 2)
    tri = rng.integers(0, 40, size=500)
    u, v = rng.random(500), rng.random(500)
    points = geometry.interpolate(vertices[faces], tri, (u, v))
    np.testing.assert_allclose(geometry.interpolate(corner_values, tri, (u, v)), field(points), atol=1e-12)
    np.testing.assert_array_equal(
        geometry.interpolate(corner_values, tri, np.stack([u, v], axis=1)),
        geometry.interpolate(corner_values, tri, (u, v)),
    )
    # The corners themselves (c0 exactly; c0 + (c1 - c0) to rounding), and scalar (F, 3) values.
    for k, (uu, vv) in enumerate([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]):
        at = geometry.interpolate(corner_values, tri, (np.full(500, uu), np.full(500, vv)))
        np.testing.assert_allclose(
            at, corner_values[tri, k], rtol=0, atol=0 if k == 0 else 1e-15 * np.abs(corner_values).max()
        )
    scalars = corner_values[..., 0]
    np.testing.assert_allclose(geometry.interpolate(scalars, tri, (u, v)), field(points)[:, 0], atol=1e-12)
    # The arithmetic's dtype: the values' own, or the one asked for.
    low = corner_values.astype(np.float32)
    assert geometry.interpolate(low, tri, (u, v)).dtype == np.float32
    assert geometry.interpolate(low, tri, (u, v), dtype=np.float64).dtype == np.float64


def test_interpolate_normals_are_unit_and_zero_stays_zero():
    corner = np.array([[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]], [[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 0]]], np.float32)
    n = geometry.interpolate_normals(
        corner, np.array([0, 1]), (np.array([1 / 3, 0.5], np.float32), np.array([1 / 3, 0.0], np.float32))
    )
    assert n.dtype == np.float32
    np.testing.assert_allclose(n[0], np.full(3, 1 / math.sqrt(3)), atol=1e-7)
    np.testing.assert_array_equal(n[1], 0.0)


def test_budgets_share_one_block_rule_and_one_message():
    assert cam.block_bytes(10, 10, 1, 8) == 80  # never more than the image
    assert cam.block_bytes(1 << 30, 10, 1, 8) == cam.BLOCK_RAYS * 8
    assert cam.block_bytes(1 << 30, 1 << 20, 4, 8) == (1 << 22) * 8  # at least one row
    with pytest.raises(
        BudgetError,
        match=r"^--size: a 640 x 480 preview with --samples 4 needs about 2\.0 GiB, more than --max-memory 1\.0 GiB$",
    ):
        cam.check_budget(2 << 30, 1 << 30, what="preview", width=640, height=480, samples=4)
    assert cam.check_budget(5, 5, what="billboard", width=1, height=1, samples=1) == 5


def _all_imports(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            yield node.module
            yield from (f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names)


def test_billboard_preview_and_sweep_do_not_import_each_other():
    stages = {"billboard", "preview", "sweep"}
    for name in stages:
        names = set(_all_imports(ROOT / "toonbake" / f"{name}.py"))
        for other in stages - {name}:
            assert f"toonbake.{other}" not in names, f"{name}.py imports {other}"
        assert "toonbake.bake" not in names, f"{name}.py imports bake"


@pytest.mark.parametrize(
    "function",
    [cam.trace, geometry.interpolate, billboard.render, billboard.render_sheet, preview.render_fragment],
    ids=lambda f: f"{f.__module__}.{f.__name__}",
)
def test_docstring_examples_run(function):
    finder = doctest.DocTestFinder(recurse=False)
    (test,) = finder.find(function, globs={"np": np, **vars(__import__(function.__module__, fromlist=["_"]))})
    assert test.examples, "a runnable Examples section"
    result = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS).run(test)
    assert result.failed == 0
