"""toonbake.billboard: views and their camera frames, the octahedral map,
and renders checked against the analytic sphere and against bare Embree
visibility on a real scan."""

import math

import numpy as np
import pytest
from conftest import angle_deg, shared_mesh

from toonbake import billboard as bb, procedural
from toonbake.conventions import decode_normals
from toonbake.errors import BudgetError, OptionError
from toonbake.meshio import Mesh, load_mesh

UP = {"y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


def formula(az, el, up):
    """cli.md's sweep light L(AZ, EL), written out independently."""
    a, e = math.radians(az), math.radians(el)
    if up == "y":
        return np.array([math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)])
    return np.array([math.cos(e) * math.sin(a), -math.cos(e) * math.cos(a), math.sin(e)])


@pytest.fixture(scope="module")
def sphere():
    """A unit icosphere (20 480 faces) with exact radial normals."""
    return procedural.icosphere(5)


def normals_of(image):
    """Decoded normals in float64 (arccos of a float32 dot product near 1
    alone is off by 0.02 deg)."""
    return decode_normals(image[..., :3]).astype(np.float64)


def plane_grid(size, half_extent):
    """Image-plane coordinates (x, y) of every pixel centre, row 0 at the top."""
    j, i = np.mgrid[0:size, 0:size]
    return (2 * (i + 0.5) / size - 1) * half_extent, (1 - 2 * (j + 0.5) / size) * half_extent


# ---------------------------------------------------------------- views


@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("az, el", [(0, 0), (90, 0), (30, 20), (-135, -40), (200, 75), (400, 10)])
def test_view_basis_is_the_sweep_formula_and_a_right_handed_frame(az, el, up):
    d, right, image_up = bb.view_basis(az, el, up)
    np.testing.assert_allclose(d, formula(az, el, up), atol=1e-15)
    frame = np.stack([right, image_up, d])
    np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(frame) == pytest.approx(1.0)
    # Image right is horizontal, image up is the up axis projected onto the image plane.
    assert abs(right @ UP[up]) < 1e-15
    projected = UP[up] - (UP[up] @ d) * d
    np.testing.assert_allclose(image_up, projected / np.linalg.norm(projected), atol=1e-14)
    np.testing.assert_allclose(right, np.cross(UP[up], d) / np.linalg.norm(np.cross(UP[up], d)), atol=1e-14)


@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("name", list(bb.NAMED_VIEWS))
def test_named_views_equal_their_angles(name, up):
    az, el = {
        "front": (0, 0),
        "right": (90, 0),
        "back": (180, 0),
        "left": (270, 0),
        "top": (0, 90),
        "bottom": (0, -90),
    }[name]
    view = bb.parse_view(name)
    assert (view.azimuth, view.elevation, view.name) == (az, el, name)
    assert bb.parse_view(name.upper()).name == name
    angles = bb.parse_view(f"{az},{el}")
    assert angles.name is None
    for a, b in zip(
        bb.view_basis(view.azimuth, view.elevation, up), bb.view_basis(angles.azimuth, angles.elevation, up)
    ):
        np.testing.assert_array_equal(a, b)
    # Named views have exact axes (no 6e-17 from cos 90).
    for v in bb.view_basis(az, el, up):
        assert set(np.abs(v)) <= {0.0, 1.0}


@pytest.mark.parametrize(
    "up, view, right, image_up",
    [
        ("y", "top", [1, 0, 0], [0, 0, -1]),
        ("y", "bottom", [1, 0, 0], [0, 0, 1]),
        ("z", "top", [1, 0, 0], [0, 1, 0]),
        ("z", "bottom", [1, 0, 0], [0, -1, 0]),
        ("y", "front", [1, 0, 0], [0, 1, 0]),
        ("z", "front", [1, 0, 0], [0, 0, 1]),
        ("y", "right", [0, 0, -1], [0, 1, 0]),
        ("z", "back", [-1, 0, 0], [0, 0, 1]),
    ],
)
def test_documented_orientation_of_views(up, view, right, image_up):
    v = bb.parse_view(view)
    d, r, u = bb.view_basis(v.azimuth, v.elevation, up)
    np.testing.assert_array_equal(r, right)
    np.testing.assert_array_equal(u, image_up)
    np.testing.assert_array_equal(d, np.cross(r, u))


@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("az", [0, 37, 180])
def test_pole_views_are_the_limit_of_rising_elevation(up, az):
    for pole in (90, -90):
        at = bb.view_basis(az, pole, up)
        near = bb.view_basis(az, pole - math.copysign(1e-6, pole), up)
        for a, b in zip(at, near):
            np.testing.assert_allclose(a, b, atol=1e-7)


@pytest.mark.parametrize(
    "text",
    ["sideways", "", "0", "0,1,2", "abc,0", "0,abc", "nan,0", "0,inf", "0,90.5", "0,-91", "front,"],
)
def test_parse_view_rejects_bad_views(text):
    with pytest.raises(OptionError, match="view") as info:
        bb.parse_view(text)
    assert info.value.param == "view"


def test_parse_views_lists_names_and_colon_angles():
    views = bb.parse_views("front, right,30:-10,back")
    assert [(v.azimuth, v.elevation) for v in views] == [(0, 0), (90, 0), (30, -10), (180, 0)]
    for bad in ["front,,back", "front,30,10", "front,diagonal", "0:95"]:
        with pytest.raises(OptionError, match="views"):
            bb.parse_views(bad)


def test_as_view_takes_directions():
    v = bb.as_view([0.0, 0.0, 5.0], "y")
    assert (v.azimuth, v.elevation) == (0.0, 0.0)
    v = bb.as_view(formula(123, 45, "z"), "z")
    assert v.azimuth == pytest.approx(123) and v.elevation == pytest.approx(45)
    with pytest.raises(OptionError):
        bb.as_view([0, 0, 0])


def test_bounding_sphere_is_the_bbox_centre_sphere_of_used_vertices():
    m = procedural.icosphere(3, radius=2.0)
    shifted = m.vertices * [1.0, 0.5, 0.25] + [3.0, -1.0, 7.0]
    extra = np.concatenate([shifted, [[100.0, 100.0, 100.0]]])  # unused by any face
    centre, radius = bb.bounding_sphere(extra, m.faces)
    np.testing.assert_allclose(centre, [3.0, -1.0, 7.0], atol=1e-12)
    assert radius == pytest.approx(2.0)
    assert np.all(np.linalg.norm(shifted - centre, axis=1) <= radius + 1e-12)


# ---------------------------------------------------------------- octahedral map


def test_octahedral_coordinates_round_trip():
    g = np.linspace(-1, 1, 41)
    p, q = np.meshgrid(g, g)
    d = bb.octahedral_direction(p, q)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-15)
    back = bb.octahedral_coordinates(d)
    # The square's border is the seam: (1, q) and (1, -q) are one direction.
    inside = (np.abs(p) < 1) & (np.abs(q) < 1)
    np.testing.assert_allclose(back[inside], np.stack([p, q], -1)[inside], atol=1e-12)
    np.testing.assert_allclose(bb.octahedral_direction(*back.transpose(2, 0, 1)), d, atol=1e-12)


@pytest.mark.parametrize("up", ["y", "z"])
def test_octahedral_views_are_unit_placed_as_documented_and_cover_the_sphere(up):
    n = 9
    cells = bb.octahedral_views(n, up)
    assert [(c.row, c.column) for c in cells] == [(r, c) for r in range(n) for c in range(n)]
    dirs = np.array([c.direction for c in cells])
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-15)
    # Each cell's camera is its direction.
    for c in cells:
        np.testing.assert_allclose(bb.view_direction(c.view.azimuth, c.view.elevation, up), c.direction, atol=1e-12)
    grid = {(c.column, c.row): c for c in cells}
    mid, last = n // 2, n - 1
    expected = {(mid, mid): "top", (mid, last): "front", (last, mid): "right", (mid, 0): "back", (0, mid): "left"}
    expected.update({corner: "bottom" for corner in [(0, 0), (0, last), (last, 0), (last, last)]})
    for (col, row), name in expected.items():
        assert grid[col, row].view.name == name
        np.testing.assert_allclose(grid[col, row].direction, formula(*bb.NAMED_VIEWS[name], up), atol=1e-12)
    # Inner diamond = upper hemisphere.
    pq = np.array([[c.p, c.q] for c in cells])
    upper = np.abs(pq).sum(axis=1) <= 1
    assert np.all(dirs[upper] @ UP[up] >= -1e-15) and np.all(dirs[~upper] @ UP[up] < 0)
    # (n-1)^2 + 2 distinct views: the border cells pair up across the seam,
    # the four corners are all the bottom.
    assert len(np.unique(np.round(dirs, 9), axis=0)) == (n - 1) ** 2 + 2


@pytest.mark.parametrize("n", [3, 5, 9, 17])
def test_octahedral_views_cover_the_whole_sphere(n):
    dirs = np.array([c.direction for c in bb.octahedral_views(n, "y")])
    probe = procedural.icosphere(5).vertices
    gap = np.degrees(np.arccos(np.clip((probe @ dirs.T).max(axis=1), -1, 1)))
    # Measured: 53.5, 34.2, 18.2, 9.1 deg: about 145/(n-1), falling as the
    # grid spacing does, over both hemispheres.
    assert gap.max() < 150 / (n - 1)
    for hemisphere in (probe[:, 1] > 0, probe[:, 1] < 0):
        assert gap[hemisphere].max() > 0.5 * gap.max()


@pytest.mark.parametrize("n", [0, 1, 2])
def test_octahedral_needs_three_by_three(n):
    with pytest.raises(OptionError, match="octahedral"):
        bb.octahedral_views(n)


# ---------------------------------------------------------------- the analytic sphere


def sagitta_bound_deg(mesh, rho):
    """The largest angle between the normal interpolated on the facet a pixel's
    ray hits and the true sphere normal at that pixel: the facets lie between
    radius 1 - s and 1 (s from the mesh), so the hit's depth z_f is between
    sqrt((1-s)^2 - rho^2) and sqrt(1 - rho^2), and with radial corner normals
    the interpolated normal is the hit point's direction."""
    c = mesh.vertices[mesh.faces]
    n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    inner = np.min(np.abs(np.einsum("ij,ij->i", n / np.linalg.norm(n, axis=1)[:, None], c[:, 0])))
    z_true = np.sqrt(np.clip(1 - rho**2, 0, None))
    z_min = np.sqrt(np.clip(inner**2 - rho**2, 0, None))
    return np.degrees(np.arctan2(z_true, rho) - np.arctan2(z_min, rho))


@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("view", ["front", "right", "left", "top", "bottom", "30,20", "250,-60"])
def test_sphere_normals_match_the_sphere_at_every_pixel(sphere, view, up):
    size, margin = 96, 0.02
    image = bb.render(sphere, view, size=size, up=up, margin=margin)
    assert image.shape == (size, size, 4) and image.dtype == np.float32
    v = bb.parse_view(view)
    d = formula(v.azimuth, v.elevation, up)  # the camera's direction, from cli.md
    _, r, u = bb.view_basis(v.azimuth, v.elevation, up)  # its image axes (checked above)
    x, y = plane_grid(size, 1 + 2 * margin)
    rho = np.hypot(x, y)
    covered = image[..., 3] > 0
    truth = x[..., None] * r + y[..., None] * u + np.sqrt(np.clip(1 - rho**2, 0, None))[..., None] * d
    error = angle_deg(normals_of(image)[covered], truth[covered])
    # Tessellation bounds the error pixel by pixel (it grows towards the rim,
    # where the normal turns fastest); the 1e-4 deg is float32 storage.
    # Measured: max 0.33-0.36 deg (outermost pixels), 0.032 deg inside
    # rho < 0.9, 0.0155 deg on average; the bound is never exceeded.
    assert np.all(error <= sagitta_bound_deg(sphere, rho[covered]) + 1e-4)
    assert error[rho[covered] < 0.9].max() < 0.035
    assert error.mean() < 0.017
    # Background: alpha 0, the encoded zero vector; samples = 1: alpha is 0 or 1.
    assert np.all(image[~covered] == np.float32([0.5, 0.5, 0.5, 0.0]))
    assert set(np.unique(image[..., 3])) == {0.0, 1.0}


@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("view", ["front", "right", "top", "30,20"])
def test_sphere_disc_is_round_and_centred(sphere, view, up):
    size, margin = 96, 0.05
    covered = bb.render(sphere, view, size=size, up=up, margin=margin)[..., 3] > 0
    x, y = plane_grid(size, 1 + 2 * margin)
    rho = np.hypot(x, y)
    pixel = 2 * (1 + 2 * margin) / size  # one pixel in mesh units
    # Round and of the right radius to well within a pixel (the polyhedron is
    # inscribed: nothing beyond the sphere; its outline within 0.02 px of it).
    assert covered[rho < 1 - 0.1 * pixel].all()
    assert not covered[rho > 1].any()
    # Centred: the disc's centroid is the image centre.
    j, i = np.nonzero(covered)
    assert abs(i.mean() + 0.5 - size / 2) < 0.01 and abs(j.mean() + 0.5 - size / 2) < 0.01
    # The margin: the disc's radius is size / 2 / (1 + 2 margin) pixels.
    assert math.sqrt(covered.sum() / math.pi) == pytest.approx(size / 2 / (1 + 2 * margin), abs=0.1)


@pytest.mark.parametrize(
    "up, view, towards, below, right",
    [
        ("y", "top", [0, 1, 0], [0, 0, 1], [1, 0, 0]),
        ("y", "bottom", [0, -1, 0], [0, 0, -1], [1, 0, 0]),
        ("z", "top", [0, 0, 1], [0, -1, 0], [1, 0, 0]),
        ("z", "bottom", [0, 0, -1], [0, 1, 0], [1, 0, 0]),
    ],
)
def test_top_and_bottom_images_are_oriented_as_documented(sphere, up, view, towards, below, right):
    """In world axes, written out: the sphere normal seen below the disc
    centre is 'below' (the front, for top views), to its right 'right'."""
    size, margin = 64, 0.02
    n = normals_of(bb.render(sphere, view, size=size, up=up, margin=margin))
    x, y = plane_grid(size, 1 + 2 * margin)
    right, below, towards = (np.array(v, float) for v in (right, below, towards))
    for row, column in [(48, 32), (15, 31), (32, 48), (12, 50)]:
        a, b = x[row, column], y[row, column]  # b < 0: below the centre
        truth = a * right - b * below + math.sqrt(1 - a * a - b * b) * towards
        assert angle_deg(n[row, column], truth) < 0.1, (row, column)


def test_samples_give_fractional_alpha_only_at_the_silhouette(sphere):
    size, margin, k = 64, 0.02, 16
    image = bb.render(sphere, "30,20", size=size, margin=margin, samples=k)
    alpha = image[..., 3]
    h = 1 + 2 * margin
    x, y = plane_grid(size, h)
    rho = np.hypot(x, y)
    pixel = 2 * h / size
    partial = (alpha > 0) & (alpha < 1)
    # A pixel's square reaches at most sqrt(2)/2 px from its centre.
    assert partial.any()
    assert np.all(np.abs(rho[partial] - 1) <= pixel * math.sqrt(0.5) + 1e-9)
    assert np.all(alpha[rho < 1 - pixel * 0.75] == 1) and np.all(alpha[rho > 1 + pixel * 0.75] == 0)
    np.testing.assert_array_equal(alpha * k, np.round(alpha * k))
    # Coverage integrates to the disc's area (in pixels), within 0.3%.
    assert alpha.sum() == pytest.approx(math.pi / pixel**2, rel=3e-3)
    # Interior pixels average 16 samples: still the sphere normal at the centre.
    d, r, u = bb.view_basis(30, 20, "y")
    inner = rho < 0.9
    truth = x[..., None] * r + y[..., None] * u + np.sqrt(np.clip(1 - rho**2, 0, None))[..., None] * d
    assert angle_deg(normals_of(image)[inner], truth[inner]).max() < 0.1
    # Every covered pixel has a unit normal, the background none.
    lengths = np.linalg.norm(image[..., :3] * 2 - 1, axis=-1)
    np.testing.assert_allclose(lengths[alpha > 0], 1.0, atol=1e-6)
    assert np.all(lengths[alpha == 0] == 0)


def test_back_faces_flip_to_the_side_seen_or_keep_the_mesh_normal():
    quad = procedural.quad()  # z = 0, normal +z, wound counter-clockwise from +z
    for back_faces, expect_back in [("flip", [0, 0, -1]), ("keep", [0, 0, 1])]:
        front = bb.render(quad, "front", size=16, back_faces=back_faces)
        back = bb.render(quad, "back", size=16, back_faces=back_faces)
        covered = front[..., 3] > 0
        assert covered.sum() == 100 and np.array_equal(
            covered, back[..., 3] > 0
        )  # 1 x 1 in a 16 px frame of 1.04 sqrt(2)
        np.testing.assert_allclose(normals_of(front)[covered], [[0, 0, 1]] * covered.sum(), atol=1e-6)
        np.testing.assert_allclose(normals_of(back)[covered], [expect_back] * covered.sum(), atol=1e-6)
    # Smooth normals leaning away at a closed mesh's silhouette are not flipped:
    # a sphere has no back-face hit at all.
    sheet = bb.render_sheet(procedural.icosphere(3), ["front", "30,60"], size=48, samples=4)
    assert sheet.stats["rays"]["back_face_hits"] == 0


@pytest.mark.parametrize("back_faces, sign", [("flip", -1.0), ("keep", 1.0)])
def test_looking_into_a_bowl(sphere, back_faces, sign):
    """The lower half of the sphere seen from the top: every ray meets the
    inside. flip stores the inward normal (the side seen), keep the mesh's
    outward one; both at the analytic point p = (x, -sqrt(1 - x^2 - z^2), z)."""
    c = sphere.vertices[sphere.faces].mean(axis=1)
    bowl = Mesh(vertices=sphere.vertices, faces=sphere.faces[c[:, 1] < 0], normals=sphere.normals)
    size, margin = 64, 0.02
    sheet = bb.render_sheet(bowl, ["top"], size=size, margin=margin, back_faces=back_faces)
    image = sheet.pixels
    covered = image[..., 3] > 0
    assert sheet.stats["rays"]["back_face_hits"] == sheet.stats["rays"]["hits"] == covered.sum() > 1500
    # The bowl's bounding sphere: centre (0, -1/2, 0) (its bounding box's), radius sqrt(5)/2.
    camera = sheet.cameras[0]
    np.testing.assert_allclose(camera.centre, [0, -0.5, 0], atol=1e-12)
    assert camera.radius == pytest.approx(math.sqrt(1.25), abs=1e-6)
    # Top view, up = y: image right = +x, image up = -z (module notes).
    a, b = plane_grid(size, camera.half_extent)
    p = np.stack([a, -np.sqrt(np.clip(1 - a * a - b * b, 0, None)), -b], axis=-1)
    error = angle_deg(normals_of(image)[covered], sign * p[covered])
    assert np.all(error <= sagitta_bound_deg(sphere, np.hypot(a, b)[covered]) + 1e-4)
    assert error.mean() < 0.02


def test_sheet_cells_equal_single_renders(sphere):
    mesh = Mesh(vertices=sphere.vertices * [1.0, 0.6, 0.8] + 0.3, faces=sphere.faces, normals=None)
    views = ["front", "right", "30:-20", "top", "left"]
    sheet = bb.render_sheet(mesh, [bb.parse_view(v, separator=":") for v in views], size=24, columns=3, samples=4)
    assert sheet.pixels.shape == (48, 72, 4) and (sheet.rows, sheet.columns) == (2, 3)
    for k, v in enumerate(views):
        single = bb.render(mesh, bb.parse_view(v, separator=":"), size=24, samples=4)
        np.testing.assert_array_equal(sheet.cell(k), single)
    # The sixth cell is empty background.
    np.testing.assert_array_equal(sheet.cell(5), np.broadcast_to(np.float32(bb.BACKGROUND), (24, 24, 4)))
    assert sheet.stats["pixels"]["covered"] == int((sheet.pixels[..., 3] > 0).sum())


def test_render_is_deterministic_across_threads(sphere):
    a = bb.render(sphere, "30,20", size=80, samples=9, threads=1)
    b = bb.render(sphere, "30,20", size=80, samples=9, threads=2)
    np.testing.assert_array_equal(a, b)


def test_budget_refuses_before_allocating(sphere):
    with pytest.raises(BudgetError, match="--size: a 200000 x 200000 billboard"):
        bb.render_sheet(sphere, ["front"], size=200_000, max_memory=8 << 30)
    with pytest.raises(BudgetError, match="--max-memory"):
        bb.check_budget(4096, 4096, 16, faces=0, vertices=0, max_memory=1 << 20)
    assert bb.check_budget(256, 256, 1, faces=len(sphere.faces), vertices=len(sphere.vertices), max_memory=1 << 30) > 0


@pytest.mark.parametrize(
    "bad", [dict(size=0), dict(samples=0), dict(up="x"), dict(back_faces="both"), dict(margin=-0.1)]
)
def test_bad_arguments_name_the_option(sphere, bad):
    kwargs = dict(size=8)
    kwargs.update(bad)
    with pytest.raises(OptionError):
        bb.render(sphere, "front", **kwargs)


# ---------------------------------------------------------------- a real scan


@pytest.fixture(scope="module")
def bunny():
    return load_mesh(shared_mesh("stanford-bunny.obj"))


@pytest.mark.parametrize("az, el", [(0, 0), (30, 20), (200, -35), (0, 90)])
def test_bunny_coverage_matches_a_direct_embree_visibility_test(bunny, az, el):
    """Coverage against bare occlusion rays of the same camera, built here
    from cli.md's formula (cross products, another ray start, another
    query) rather than with the module's camera code."""
    from toonbake.rays import RayScene

    size, margin = 128, 0.02
    image = bb.render(bunny, f"{az},{el}", size=size, margin=margin)

    used = bunny.vertices[np.unique(bunny.faces)]
    centre = (used.min(axis=0) + used.max(axis=0)) / 2
    radius = np.linalg.norm(used - centre, axis=1).max()
    d = formula(az, el, "y")
    if abs(el) == 90:
        right = np.array([1.0, 0.0, 0.0])  # the documented pole limit at azimuth 0
    else:
        right = np.cross([0.0, 1.0, 0.0], d)
        right /= np.linalg.norm(right)
    image_up = np.cross(d, right)
    x, y = plane_grid(size, radius * (1 + 2 * margin))
    origins = centre + 3 * radius * d + x.reshape(-1, 1) * right + y.reshape(-1, 1) * image_up
    visible = (
        RayScene(bunny.vertices, bunny.faces)
        .occluded(origins, np.tile(-d, (len(origins), 1)), 6 * radius)
        .reshape(size, size)
    )

    covered = image[..., 3] > 0
    assert 0.15 < covered.mean() < 0.6
    # Rays that graze an edge can fall either way between two float32 ray
    # setups; anything more would be a camera error.
    assert (covered != visible).sum() <= 3  # measured: 0 on all four views
