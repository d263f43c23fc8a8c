"""The maps beyond the normal map (toonbake.bake with ``maps``), each against
an analytic truth."""

import numpy as np
import pytest
from conftest import angle_deg, grid_interpolate, relief_gradient

from toonbake import procedural
from toonbake.bake import BakeSettings, bake
from toonbake.conventions import texel_centers_uv
from toonbake.errors import InputError, OptionError
from toonbake.maps import png_pixels
from toonbake.meshio import Mesh
from toonbake.shade import curvature_lines, prepare

ALL = ("normals", "tangent", "ao", "curvature", "height", "position", "misses", "distance")


def decoded(rgba):
    return rgba[..., :3].astype(np.float64) * 2 - 1


def join(*meshes: Mesh) -> Mesh:
    v, f, n = [], [], []
    offset = 0
    for m in meshes:
        v.append(m.vertices)
        f.append(m.faces + offset)
        n.append(m.normals)
        offset += len(m.vertices)
    return Mesh(vertices=np.concatenate(v), faces=np.concatenate(f), normals=np.concatenate(n))


def plane(x0, x1, y0, y1, z, up=True) -> Mesh:
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]]) if up else np.array([[0, 2, 1], [0, 3, 2]])
    return Mesh(vertices=v, faces=f, normals=np.tile([0.0, 0.0, 1.0 if up else -1.0], (4, 1)))


@pytest.fixture(scope="module")
def relief_maps(relief):
    return bake(
        relief,
        low=procedural.quad(),
        settings=BakeSettings(size=48, max_distance=0.2, maps=ALL, ao_rays=16, curvature_radius=0.1),
    )


# --- tangent ------------------------------------------------------------------------


def test_tangent_map_of_a_flat_quad_is_the_object_map(relief_maps):
    """On the unit quad MikkTSpace's basis is (x, y, z) itself."""
    r = relief_maps
    assert np.abs(decoded(r.maps["tangent"]) - decoded(r.maps["normals"])).max() < 1e-6
    assert np.array_equal(r.maps["tangent"][..., 3], r.maps["normals"][..., 3])
    assert r.tangents is not None and np.array_equal(r.tangents, np.tile([1.0, 0, 0, 1], (4, 1)))


def test_tangent_map_in_a_turned_basis(relief):
    """UVs turned a quarter: T = +y, B = cross(N, T) = -x."""
    q = procedural.quad()
    turned = q.replace(uvs=np.stack([q.uvs[:, 1], 1 - q.uvs[:, 0]], axis=1))
    r = bake(relief, low=turned, settings=BakeSettings(size=32, max_distance=0.2, maps=("normals", "tangent")))
    n, t = decoded(r.maps["normals"]), decoded(r.maps["tangent"])
    assert np.abs(t - np.stack([n[..., 1], -n[..., 0], n[..., 2]], axis=-1)).max() < 1e-6
    down = bake(relief, low=turned, settings=BakeSettings(size=32, max_distance=0.2, maps=("tangent",), green="down"))
    assert np.abs(decoded(down.maps["tangent"]) - t * [1, -1, 1]).max() < 1e-6


def rotation():
    a, b = 0.9, -0.4
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    return rx @ rz


def test_a_rotated_copy_gives_the_same_tangent_map(relief):
    r = rotation()
    turn = lambda m: m.replace(vertices=m.vertices @ r.T, normals=m.normals @ r.T)  # noqa: E731
    s = BakeSettings(size=32, max_distance=0.2, maps=("normals", "tangent"))
    a = bake(relief, low=procedural.quad(), settings=s)
    b = bake(turn(relief), low=turn(procedural.quad()), settings=s)
    # float32 rays and hits in other coordinates: agreement to ~1e-6.
    assert np.abs(a.maps["tangent"] - b.maps["tangent"]).max() < 2e-5
    assert np.abs(a.maps["normals"] - b.maps["normals"]).max() > 0.1  # object space turns
    assert np.allclose(b.tangents[:, :3], a.tangents[:, :3] @ r.T) and np.array_equal(
        a.tangents[:, 3], b.tangents[:, 3]
    )


def test_tangent_map_on_an_unwrapped_sphere_decodes_to_the_object_map():
    """Decoding the tangent map with the low mesh's tangents, as a shader
    does, gives back the object-space map (xatlas charts, seams, padding)."""
    high = procedural.icosphere(4)
    r = bake(high, settings=BakeSettings(size=128, faces=800, maps=("normals", "tangent")))
    low = r.low.mesh
    from toonbake.bake import basis_samples, texel_samples

    ras = texel_samples(low, BakeSettings(size=128))
    chart = slice(0, ras.chart_samples)
    # The frame a shader builds at each sample: its chart face's vertex
    # tangents, interpolated (continued, for a sample across a smooth seam).
    tri, b = basis_samples(ras, chart)
    b = b.astype(np.float64)
    corners = r.tangents[low.faces[tri]]  # (S, 3, 4) per-vertex tangents at the corners
    t = np.einsum("nk,nkj->nj", b, corners[:, :, :3])
    sign = np.sign(np.einsum("nk,nk->n", b, corners[:, :, 3]))
    nn = np.einsum("nk,nkj->nj", b, low.normals[low.faces[tri]])
    ras_texel = ras.texel[chart]
    x = decoded(r.maps["tangent"]).reshape(-1, 3)[ras_texel]
    shaded = x[:, 0:1] * t + x[:, 1:2] * sign[:, None] * np.cross(nn, t) + x[:, 2:3] * nn
    err = angle_deg(shaded, decoded(r.maps["normals"]).reshape(-1, 3)[ras_texel])
    assert np.median(err) < 0.01 and np.percentile(err, 99) < 0.1


# --- ambient occlusion ----------------------------------------------------------------


def test_ao_of_an_open_plane_is_one():
    high = plane(-2, 3, -2, 3, 0.0)
    r = bake(
        high,
        low=procedural.quad(),
        settings=BakeSettings(size=16, max_distance=0.1, maps=("ao",), ao_rays=64, ao_distance=5.0),
    )
    assert r.maps["ao"].shape == (16, 16, 1)
    assert np.all(r.maps["ao"] == 1.0)
    assert r.stats["ao"]["rays_cast"] == 16 * 16 * 64


def test_ao_between_parallel_plates_is_the_analytic_value():
    """A ceiling h above the floor, occluders counted within D: rays with
    cos(theta) > h/D are blocked, a cosine-weighted fraction 1 - (h/D)^2."""
    h, d, k = 0.3, 0.6, 64
    high = join(plane(-3, 4, -3, 4, 0.0), plane(-3, 4, -3, 4, h, up=False))
    r = bake(
        high,
        low=procedural.quad(),
        settings=BakeSettings(size=32, max_distance=0.1, maps=("ao",), ao_rays=k, ao_distance=d),
    )
    ao = r.maps["ao"][..., 0].astype(np.float64)
    truth = (h / d) ** 2
    # The k directions have k distinct elevations: each texel's estimate is
    # within 1/k (measured: exactly 1/64); the per-texel shifts make the
    # mean unbiased (measured: 2e-4).
    assert np.abs(ao - truth).max() <= 1 / k + 1e-6
    assert abs(ao.mean() - truth) < 0.002


def polygon_view_factor(p: np.ndarray, n: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Lambert's exact view factor from surface points ``p`` (N, 3) with normal
    ``n`` to a polygon ``poly`` (K, 3) above their plane: the cosine-weighted
    fraction of the hemisphere it covers."""
    total = np.zeros(len(p))
    for i in range(len(poly)):
        a, b = poly[i] - p, poly[(i + 1) % len(poly)] - p
        cross = np.cross(a, b)
        gamma = np.arctan2(np.linalg.norm(cross, axis=1), np.einsum("ij,ij->i", a, b))
        total += gamma * (cross @ n) / np.linalg.norm(cross, axis=1)
    return np.abs(total) / (2 * np.pi)


def test_ao_inside_an_open_box_matches_the_view_factors():
    """Floor [0,1]^2 with four walls 0.6 high: at each floor point AO is 1
    minus the walls' view factors (they never overlap from inside a convex
    box), down to about 0.2 in the corners."""
    wall = 0.6
    walls = [
        np.array([[0, 0, 0], [1, 0, 0], [1, 0, wall], [0, 0, wall]], float),
        np.array([[1, 0, 0], [1, 1, 0], [1, 1, wall], [1, 0, wall]], float),
        np.array([[1, 1, 0], [0, 1, 0], [0, 1, wall], [1, 1, wall]], float),
        np.array([[0, 1, 0], [0, 0, 0], [0, 0, wall], [0, 1, wall]], float),
    ]
    parts = [plane(0, 1, 0, 1, 0.0)]
    for w in walls:
        from toonbake.geometry import vertex_normals

        f = np.array([[0, 1, 2], [0, 2, 3]])
        parts.append(Mesh(vertices=w, faces=f, normals=vertex_normals(w, f)))
    high = join(*parts)
    size, k = 24, 256
    r = bake(
        high,
        low=procedural.quad(),
        settings=BakeSettings(size=size, max_distance=0.05, maps=("ao",), ao_rays=k, ao_distance=10.0),
    )
    uv = texel_centers_uv(size, size).reshape(-1, 2)
    p = np.column_stack([uv, np.zeros(len(uv))])
    truth = 1 - sum(polygon_view_factor(p, np.array([0, 0, 1.0]), w) for w in walls)
    ao = r.maps["ao"].reshape(-1).astype(np.float64)
    err = ao - truth
    assert truth.min() < 0.21  # the corners
    # Measured with 256 rays: mean 2e-4, rms 0.007, max 0.025.
    assert abs(err.mean()) < 0.003
    assert np.sqrt((err**2).mean()) < 0.012
    assert np.abs(err).max() < 0.04
    corner = 0  # texel (0, 0): nearest the corner (0, 1), AO 0.208
    assert abs(ao[corner] - truth[corner]) < 0.02


def test_ao_is_deterministic_and_independent_of_threads():
    high = join(plane(-1, 2, -1, 2, 0.0), plane(0.3, 0.7, 0.3, 0.7, 0.2, up=False))
    s = BakeSettings(size=24, max_distance=0.1, maps=("ao",), ao_rays=32, ao_distance=1.0)
    a = bake(high, low=procedural.quad(), settings=s)
    b = bake(high, low=procedural.quad(), settings=BakeSettings(**{**s.__dict__, "threads": 1}))
    assert np.array_equal(a.maps["ao"], b.maps["ao"])
    assert a.maps["ao"].min() < 0.9  # the little roof occludes


# --- curvature --------------------------------------------------------------------------


@pytest.mark.parametrize("inside", [False, True])
def test_curvature_of_a_sphere(inside):
    """H = 1/r, convex positive: outside faces map 1/r * R to 0.5 + 0.5 R/r;
    seen from inside (faces and normals turned) the sphere is concave."""
    high = procedural.icosphere(5, radius=2.0)
    if inside:
        high = high.replace(faces=high.faces[:, ::-1], normals=-high.normals)
    r = bake(high, settings=BakeSettings(size=64, faces=1200, maps=("curvature",), curvature_radius=1.0))
    c = r.maps["curvature"][..., 0][r.normals[..., 3] > 0]
    expected = 0.25 if inside else 0.75
    assert np.abs(c - expected).max() < 1e-4  # measured 5e-7
    assert r.map_info["curvature"]["radius"] == 1.0


def relief_mean_curvature(u, v):
    """Exact mean curvature of the conftest relief z = h(x, y), normal up:
    H = -((1 + hy^2) hxx - 2 hx hy hxy + (1 + hx^2) hyy) / (2 (1 + hx^2 + hy^2)^1.5)."""
    a, kx, ky = 0.04, 2 * np.pi * 2, 2 * np.pi * 1.5
    hx, hy = relief_gradient(u, v)
    hxx = -a * kx * kx * np.sin(kx * u) * np.cos(ky * v)
    hyy = -a * ky * ky * np.sin(kx * u) * np.cos(ky * v)
    hxy = -a * kx * ky * np.cos(kx * u) * np.sin(ky * v)
    return -((1 + hy**2) * hxx - 2 * hx * hy * hxy + (1 + hx**2) * hyy) / (2 * (1 + hx**2 + hy**2) ** 1.5)


def test_curvature_of_the_relief_matches_the_analytic_mean_curvature(relief_maps):
    size = 48
    uv = texel_centers_uv(size, size).reshape(-1, 2)
    truth = 0.5 + 0.5 * np.clip(relief_mean_curvature(uv[:, 0], uv[:, 1]) * 0.1, -1, 1)
    c = relief_maps.maps["curvature"].reshape(-1)
    interior = np.all((uv > 0.05) & (uv < 0.95), axis=1)  # the grid's boundary ring is extrapolated
    # The discrete operator on a 96-cell grid (measured: 6e-4 of the map's
    # range everywhere, the boundary ring included).
    assert np.abs(c - truth)[interior].max() < 0.002
    assert np.abs(c - truth).max() < 0.005
    # Bumps (h > 0, hxx < 0) are convex: above 0.5.
    assert c[np.argmax(truth)] > 0.7 and c[np.argmin(truth)] < 0.3


def test_curvature_radius_automatic_spans_the_map(relief):
    r = bake(relief, low=procedural.quad(), settings=BakeSettings(size=32, max_distance=0.2, maps=("curvature",)))
    info = r.map_info["curvature"]
    assert info["radius_source"].startswith("auto")
    c = r.maps["curvature"]
    assert c.min() == 0.0 and c.max() == 1.0  # the 99th percentile of |H| saturates
    assert np.isclose(
        np.median(np.abs(c - 0.5)),
        0.5 * np.median(np.abs(relief_mean_curvature(*texel_centers_uv(32, 32).reshape(-1, 2).T))) * info["radius"],
        rtol=0.05,
    )


# --- height, position, diagnostics --------------------------------------------------------


def test_height_and_position_are_the_relief(relief, relief_maps):
    size = 48
    uv = texel_centers_uv(size, size).reshape(-1, 2)
    z = grid_interpolate(relief.vertices[:, 2:3], uv)[:, 0]
    h = relief_maps.maps["height"].reshape(-1)
    assert np.abs(h - z).max() < 1e-6  # float32 hits
    info = relief_maps.map_info["height"]
    assert np.isclose(info["min"], h.min()) and np.isclose(info["max"], h.max())
    assert info["scale"] == max(-info["min"], info["max"])
    pos = relief_maps.maps["position"]
    assert pos.shape == (48, 48, 4) and np.all(pos[..., 3] == 1)
    assert np.abs(pos[..., :3].reshape(-1, 3) - np.column_stack([uv, z])).max() < 1e-6


def test_height_is_signed_from_the_low_surface_and_alike_with_a_cage(relief):
    above = procedural.quad(z=0.1)
    r = bake(relief, low=above, settings=BakeSettings(size=16, max_distance=0.2, maps=("height", "distance")))
    uv = texel_centers_uv(16, 16).reshape(-1, 2)
    z = grid_interpolate(relief.vertices[:, 2:3], uv)[:, 0]
    assert np.abs(r.maps["height"].reshape(-1) - (z - 0.1)).max() < 1e-6  # below the low surface: negative
    assert np.abs(r.maps["distance"].reshape(-1) - (z - 0.1) / 0.2).max() < 1e-5
    low = procedural.quad()
    cage = low.replace(vertices=low.vertices + [0, 0, 0.1])
    c = bake(relief, low=low, cage=cage, settings=BakeSettings(size=16, max_distance=0.1, maps=("height",)))
    assert np.abs(c.maps["height"].reshape(-1) - z).max() < 1e-6


def test_misses_and_distance_show_what_the_search_found(relief):
    low = procedural.quad().replace(vertices=procedural.quad().vertices * [2, 1, 1])  # half beyond the relief
    r = bake(
        relief,
        low=low,
        settings=BakeSettings(
            size=32, max_distance=0.2, allow_misses=True, maps=("normals", "misses", "distance", "height")
        ),
    )
    m = r.maps["misses"][..., 0]
    assert np.all(m[:, 16:] == 1) and np.all(m[:, :16] == 0)
    d = r.maps["distance"][..., 0]
    assert np.all(d[:, 16:] == 0)  # nothing found: the misses map tells
    assert np.abs(d[:, :16]).max() <= 0.04 / 0.2 + 1e-6
    # The filled maps take the nearest hit's value where everything missed.
    assert np.array_equal(r.maps["height"][:, 20], r.maps["height"][:, 15])
    assert r.map_info["misses"]["texels_missed"] == 32 * 16


# --- all together -----------------------------------------------------------------------


def test_maps_are_deterministic_and_alike_when_forked(relief):
    s = BakeSettings(size=32, faces=600, allow_misses=True, maps=ALL, ao_rays=9)
    a = bake(relief, settings=s)
    b = bake(relief, settings=s)
    c = bake(relief, settings=BakeSettings(**{**s.__dict__, "overlap": True}))
    for name in ALL:
        assert np.array_equal(a.maps[name], b.maps[name]), name
        assert np.array_equal(a.maps[name], c.maps[name]), name
    assert np.array_equal(a.tangents, c.tangents)
    assert list(a.maps) == list(ALL) and a.stats["maps"] == list(ALL)


def test_normals_only_bake_is_unchanged_by_the_other_maps(relief):
    a = bake(relief, low=procedural.quad(), settings=BakeSettings(size=32, max_distance=0.2))
    b = bake(relief, low=procedural.quad(), settings=BakeSettings(size=32, max_distance=0.2, maps=ALL, ao_rays=4))
    assert np.array_equal(a.normals, b.normals) and np.array_equal(b.maps["normals"], b.normals)
    assert list(a.maps) == ["normals"]
    c = bake(relief, low=procedural.quad(), settings=BakeSettings(size=32, max_distance=0.2, maps=("ao",), ao_rays=4))
    assert list(c.maps) == ["ao"]


@pytest.mark.parametrize(
    "changes,option",
    [
        ({"maps": ("normals", "bump")}, "maps"),
        ({"maps": ()}, "maps"),
        ({"ao_rays": 0}, "ao_rays"),
        ({"ao_rays": -3}, "ao_rays"),
        ({"green": "sideways"}, "green"),
        ({"ao_distance": -1.0}, "ao_distance"),
        ({"curvature_radius": 0.0}, "curvature_radius"),
    ],
)
def test_bad_map_settings_name_the_option(relief, changes, option):
    with pytest.raises(OptionError, match=option):
        bake(relief, low=procedural.quad(), settings=BakeSettings(size=8, max_distance=0.2, **changes))


# --- shading with curvature lines ---------------------------------------------------------


def test_curvature_lines_join_the_edges():
    normals = np.zeros((8, 8, 4), np.float32)
    normals[..., 2] = 1.0
    normals[..., 3] = 1.0
    normals[..., :3] = (normals[..., :3] + 1) / 2  # a flat map: no Laplacian edge
    curvature = np.full((8, 8), 0.5, np.float32)
    curvature[2, :] = 0.9  # a ridge
    curvature[5, :] = 0.1  # a valley
    curvature[6, :] = 0.7  # below the threshold
    lines = curvature_lines(curvature, np.ones((8, 8), bool))
    assert lines.sum(axis=1).tolist() == [0, 0, 8, 0, 0, 8, 0, 0]
    from toonbake.ramps import choose

    ramp = choose("two-tone")
    plain = prepare(normals, edge_ramp=ramp.edge)
    assert np.all(plain.factor[..., :3] == 1)
    with_lines = prepare(normals, edge_ramp=ramp.edge, curvature=curvature)
    assert np.array_equal(with_lines.factor[..., 0] == 0, lines)
    only = prepare(normals, edge_ramp=None, curvature=curvature[..., None], curvature_threshold=0.3)
    assert (only.factor[..., 0] == 0).sum(axis=1).tolist() == [0, 0, 8, 0, 0, 8, 8, 0]
    wide = prepare(normals, edge_ramp=None, curvature=curvature, edge_width=1.0)
    assert (wide.factor[..., 0] < 0.5).sum() > lines.sum()
    with pytest.raises(InputError, match="curvature map is 4 x 4"):
        prepare(normals, edge_ramp=None, curvature=np.zeros((4, 4), np.float32))
    with pytest.raises(OptionError, match="curvature_threshold"):
        curvature_lines(curvature, np.ones((8, 8), bool), 1.5)


# --- thickness ----------------------------------------------------------------------


def wedge(top: float = 0.0) -> Mesh:
    """A closed prism over [0, 1]^2: top z = ``top``, bottom z = top - (0.1 + 0.2 x);
    outward winding (normals computed, flat: every edge is sharper than 60 deg)."""
    v = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, -0.1], [1, 0, -0.3], [1, 1, -0.3], [0, 1, -0.1]], float
    )
    v[:, 2] += top
    quads = [(0, 1, 2, 3), (4, 7, 6, 5), (0, 4, 5, 1), (1, 5, 6, 2), (2, 6, 7, 3), (3, 7, 4, 0)]
    f = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    return Mesh(vertices=v, faces=f)


def test_thickness_of_a_wedge_is_its_depth_at_each_texel():
    n = 32
    r = bake(
        wedge(),
        low=procedural.quad(z=0.02),
        settings=BakeSettings(size=n, max_distance=0.1, maps=("normals", "thickness")),
    )
    t = r.maps["thickness"][..., 0]
    x = texel_centers_uv(n, n)[..., 0]
    # float32 rays over a mesh of size ~1: hits good to ~1e-7; the ray's
    # start offset (1e-5 of the diagonal) is added back exactly (flat top).
    assert np.abs(t - (0.1 + 0.2 * x)).max() < 1e-6
    info = r.map_info["thickness"]
    assert info["units"] == "mesh" and info["max"] == info["scale"] == pytest.approx(0.3 - 0.1 / n, abs=1e-6)
    png = png_pixels("thickness", r.maps["thickness"], info, r.normals[..., 3] > 0)
    np.testing.assert_allclose(png[..., 0], t / info["scale"], rtol=0, atol=1e-7)
    assert png.max() == 1.0


def test_thickness_behind_an_open_sheet_is_zero(relief):
    r = bake(relief, low=procedural.quad(), settings=BakeSettings(size=16, max_distance=0.2, maps=("thickness",)))
    assert not r.maps["thickness"].any()
    assert r.map_info["thickness"]["max"] == 0.0 and r.map_info["thickness"]["scale"] > 0


def test_thickness_from_the_cli_is_written_like_any_map(run, tmp_path):
    from toonbake.imageio import read_image
    from toonbake.meshio import write_obj

    write_obj(tmp_path / "wedge.obj", wedge())
    write_obj(tmp_path / "quad.obj", procedural.quad(z=0.02))
    r = run(
        "bake",
        tmp_path / "wedge.obj",
        "--low",
        tmp_path / "quad.obj",
        "--size",
        8,
        "--max-distance",
        0.1,
        "--maps",
        "thickness",
        "--out-dir",
        tmp_path,
        "-q",
    )
    assert r.code == 0, r.err
    exr = read_image(tmp_path / "wedge.thickness.exr").pixels[..., 0]
    assert np.abs(exr - (0.1 + 0.2 * texel_centers_uv(8, 8)[..., 0])).max() < 1e-6
    assert (tmp_path / "wedge.thickness.png").exists()
    assert "thickness" in run("bake", "--help").out


def test_the_registry_samples_what_each_map_reads():
    from toonbake.maps import MAPS, sampled

    assert sampled(("normals", "lines", "misses")) == ()
    assert sampled(("distance",)) == ("height",)  # the distance map reads the height sums
    assert sampled(("thickness", "tangent", "distance")) == ("tangent", "height", "thickness")
    assert all(m.channels or not m.needs for m in MAPS.values())  # per-sample inputs only for sampled maps


# --- toonbake.maps on its own (no bake): names, files, PNG forms, headers ----------


def test_parse_maps_orders_dedupes_and_names_the_option():
    from toonbake.maps import MAP_NAMES, parse_maps

    assert parse_maps("ao, Normals,ao") == ("normals", "ao")
    assert parse_maps(["curvature", "tangent"]) == ("tangent", "curvature")
    assert parse_maps(",".join(reversed(MAP_NAMES))) == MAP_NAMES
    for bad, message in (("", "names no map"), (" , ", "names no map"), ("normals,glow", "unknown map 'glow'")):
        with pytest.raises(OptionError, match=message):
            parse_maps(bad)


def test_file_suffixes_skip_the_png_of_exr_only_maps():
    from toonbake.maps import file_suffixes

    assert file_suffixes(("normals", "position", "ao")) == [
        "normals.exr",
        "normals.png",
        "position.exr",
        "ao.exr",
        "ao.png",
    ]
    assert file_suffixes(()) == []


def test_png_type_is_16_bit_linear_except_the_albedo():
    from toonbake.maps import MAP_NAMES, png_type

    for name in MAP_NAMES:
        assert png_type(name) == (("uint8", "srgb") if name == "albedo" else ("uint16", "linear"))


def test_png_pixels_of_value_maps_are_the_exr_clipped():
    from toonbake.maps import png_pixels

    pixels = np.float32([[[-0.5, 0.25, 1.5, 1.0]]])
    for name in ("normals", "tangent", "ao", "curvature", "lines"):
        np.testing.assert_array_equal(
            png_pixels(name, pixels, {}, np.ones((1, 1), bool)), np.float32([[[0.0, 0.25, 1.0, 1.0]]])
        )
    with pytest.raises(ValueError, match="EXR only"):
        png_pixels("position", pixels, {}, np.ones((1, 1), bool))


def test_png_pixels_of_the_height_map_centre_zero_at_the_scale():
    """0.5 + h / (2 scale), clipped: +-scale reach the PNG's ends."""
    from toonbake.maps import png_pixels

    h = np.float32([-4.0, -2.0, 0.0, 1.0, 2.0, 3.0]).reshape(1, 6, 1)
    np.testing.assert_array_equal(
        png_pixels("height", h, {"scale": 2.0}, np.ones((1, 6), bool))[0, :, 0], [0.0, 0.0, 0.5, 0.75, 1.0, 1.0]
    )


def test_png_pixels_of_the_albedo_are_srgb_with_straight_alpha():
    from toonbake.imageio import linear_to_srgb
    from toonbake.maps import png_pixels

    linear = np.float32([[[0.0, 0.214, 1.0, 0.5], [2.0, -1.0, 0.5, 1.0]]])
    out = png_pixels("albedo", linear, {}, np.ones((1, 2), bool))
    np.testing.assert_array_equal(out[..., :3], linear_to_srgb(np.clip(linear[..., :3], 0, 1)))
    np.testing.assert_array_equal(out[..., 3], [[0.5, 1.0]])
    assert out[0, 0, 1] == pytest.approx(0.5, abs=1e-3)  # linear 0.214 is sRGB mid-grey


def test_png_pixels_of_the_diagnostics_are_colour_coded():
    from toonbake.maps import DISTANCE_COLOURS, MISS_COLOURS, MISSED_COLOUR, png_pixels

    coverage = np.array([[True, True, True, False]])
    misses = np.float32([0.0, 0.5, 1.0, 0.0]).reshape(1, 4, 1)
    rgb = png_pixels("misses", misses, {}, coverage)
    np.testing.assert_allclose(rgb[0, :3], MISS_COLOURS, atol=1e-7)
    np.testing.assert_array_equal(rgb[0, 3], 0.0)  # not covered: black
    distance = np.float32([-1.0, 0.0, 1.0, 0.3]).reshape(1, 4, 1)
    missed = np.array([[False, False, False, False]])
    rgb = png_pixels("distance", distance, {}, coverage, missed)
    np.testing.assert_allclose(rgb[0, :3], DISTANCE_COLOURS, atol=1e-7)
    missed[0, 1] = True
    np.testing.assert_array_equal(png_pixels("distance", distance, {}, coverage, missed)[0, 1], MISSED_COLOUR)


def test_attributes_carry_the_encoding_and_the_scalar_info():
    from toonbake.maps import DESCRIPTIONS, attributes

    attrs = attributes("height", {"scale": 0.125, "rays": 7, "unit": "mesh", "flag": True, "range": [0, 1]})
    assert attrs == {
        "toonbake:map": "height",
        "toonbake:encoding": DESCRIPTIONS["height"],
        "toonbake:height_rays": "7",
        "toonbake:height_scale": "0.125",  # repr: the float read back is the same float
        "toonbake:height_unit": "mesh",
    }
    for name in DESCRIPTIONS:
        assert attributes(name, {})["toonbake:map"] == name
