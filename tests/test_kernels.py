"""The compiled kernels (toonbake/kernels.py) against the numpy forms they
replace, bit for bit: the same arithmetic in the same order and precision,
so the maps stay byte-identical. The references below are the stage
bodies as they were written in numpy."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from toonbake import bake, kernels, procedural
from toonbake.dilate import fill_nearest, nearest_known
from toonbake.meshio import Mesh
from toonbake.raster import rasterize


def reference_fill(values, known, *, max_distance=None, where=None):
    """The nearest-texel fill as scipy's exact EDT gives it (the rule, and
    the tie order, the bake has always used)."""
    target = ~known if where is None else (where & ~known)
    out = values.copy()
    if not known.any() or not target.any():
        return out, np.zeros_like(known)
    distance, (ir, ic) = ndimage.distance_transform_edt(~known, return_indices=True)
    fill = target & (distance <= (np.inf if max_distance is None else max_distance))
    fr, fc = np.nonzero(fill)
    out[fr, fc] = values[ir[fr, fc], ic[fr, fc]]
    return out, fill


def ids(h, w):
    return np.arange(h * w, dtype=np.int32).reshape(h, w, 1)


@pytest.mark.parametrize("seed", range(6))
def test_fill_is_scipys_nearest_texel_with_its_ties_on_random_masks(seed):
    # Integer grids are full of equidistant pairs: the ties must be scipy's.
    rng = np.random.default_rng(seed)
    for trial in range(40):
        h, w = rng.integers(3, 70, size=2)
        if trial % 3:
            known = rng.uniform(size=(h, w)) < rng.uniform(0.005, 0.8)
        else:  # blobs with holes, as charts are
            known = ndimage.binary_dilation(rng.uniform(size=(h, w)) < 0.02, iterations=int(rng.integers(1, 6)))
        where = (rng.uniform(size=(h, w)) < 0.5) if trial % 2 else None
        max_distance = [None, 1, 1.5, 3, 8][trial % 5]
        got = fill_nearest(ids(h, w), known, max_distance=max_distance, where=where)
        want = reference_fill(ids(h, w), known, max_distance=max_distance, where=where)
        assert np.array_equal(got[1], want[1])
        assert np.array_equal(got[0], want[0])


def atlas(size):
    sphere = procedural.icosphere(3)
    from toonbake.unwrap import unwrap

    uw = unwrap(sphere.vertices, sphere.faces, resolution=size, padding=2)
    return rasterize(uw.uvs[uw.faces], size, size).covered


@pytest.mark.parametrize("padding", [1, 4, 8])
def test_padding_of_a_real_atlas_is_scipys(padding):
    covered = atlas(256)
    rng = np.random.default_rng(padding)
    hit = covered & (rng.uniform(size=covered.shape) > 0.01)
    size = covered.shape
    # fill_sources as it was: two scipy fills of one index image.
    index, _ = reference_fill(ids(*size), hit, where=covered & ~hit)
    index, padded = reference_fill(index, covered, max_distance=padding)
    source, got_padded = bake.fill_sources(hit, covered, covered & ~hit, padding)
    assert np.array_equal(got_padded, padded)
    assert np.array_equal(source, index.reshape(-1))
    assert padded.any() and (~covered & ~padded).any()  # a band, not the whole map


def test_nearest_known_fills_only_the_band():
    known = np.zeros((64, 64), bool)
    known[30, 30] = True
    index, mask = nearest_known(known, ~known, 2)
    r, c = np.nonzero(mask)
    assert (
        np.all((r - 30) ** 2 + (c - 30) ** 2 <= 4) and mask.sum() == 12
    )  # 13 texels of a radius-2 disc, less the centre
    assert np.all(index == 30 * 64 + 30)
    assert not nearest_known(np.zeros((4, 4), bool), np.ones((4, 4), bool))[1].any()


def bumpy(sub=3):
    s = procedural.icosphere(sub)
    n = s.vertices
    return Mesh(vertices=n * (1 + 0.03 * np.sin(9 * n[:, 0]) * np.sin(7 * n[:, 1]))[:, None], faces=s.faces)


def _corner_sum(values, faces, b):
    out = b[:, 0:1] * values[faces[:, 0]]
    out += b[:, 1:2] * values[faces[:, 1]]
    out += b[:, 2:3] * values[faces[:, 2]]
    return out


@pytest.fixture(scope="module")
def pair():
    high = bumpy(4)
    low = procedural.icosphere(2)
    from toonbake.unwrap import unwrap

    uw = unwrap(low.vertices, low.faces, resolution=128, padding=2)
    low = Mesh(vertices=low.vertices[uw.source], faces=uw.faces, uvs=uw.uvs)
    raster = rasterize(low.uvs[low.faces], 128, 128, samples=4)
    return high, low, raster


def test_sample_rays_are_the_numpy_forms_bit_for_bit(pair):
    high, low, raster = pair
    normals = bake.ray_normals(low)
    rays = bake.sample_rays(low, normals, raster.triangle, raster.bary, max_distance=0.1, diagonal=3.0)
    faces = low.faces[raster.triangle]
    b = raster.bary.astype(np.float32)
    point = _corner_sum(low.vertices.astype(np.float32), faces, b)
    normal = _corner_sum(normals.astype(np.float32), faces, b)
    normal /= np.maximum(np.sqrt(np.einsum("ij,ij->i", normal, normal)), 1e-30)[:, None]
    eps = np.float32(bake._ORIGIN_OFFSET * 3.0)
    n = len(point)
    assert np.array_equal(rays.origins[:n], point - eps * normal)
    assert np.array_equal(rays.origins[n:], point + eps * normal)
    assert np.array_equal(rays.directions[:n], normal) and np.array_equal(rays.directions[n:], -normal)
    assert np.array_equal(rays.normal, normal)


def test_hit_interpolation_and_accumulation_are_the_numpy_forms(pair):
    high, low, raster = pair
    rng = np.random.default_rng(0)
    m = 5000
    prim = rng.integers(0, len(high.faces), m)
    u = rng.uniform(0, 0.5, m).astype(np.float32)
    v = rng.uniform(0, 0.5, m).astype(np.float32)
    corner_n = bake.high_corner_normals(high, 60.0)
    c = corner_n[prim]
    want = c[:, 0] + u[:, None] * (c[:, 1] - c[:, 0]) + v[:, None] * (c[:, 2] - c[:, 0])
    want = want / np.maximum(np.sqrt(np.einsum("ij,ij->i", want, want)), 1e-30)[:, None]
    assert np.array_equal(bake.hit_normals(corner_n, prim, u, v), want)
    # At an index of the arrays: the values of gathering them first.
    index = np.sort(rng.choice(m, 2000, replace=False))
    assert np.array_equal(bake.hit_normals(corner_n, prim, u, v, index=index), want[index])

    # The signed distances of the nearer of two rays: numpy's np.where, in
    # the hits' float64 (Embree's t as RayScene returns it) and in float32.
    ray = rng.integers(0, 2 * m, m)
    offset = float(np.float32(1e-4 * 1.7320508))  # as sample_rays keeps it
    for dtype in (np.float64, np.float32):
        dist = rng.uniform(0, 0.1, m).astype(dtype)
        expect = np.where(ray < m, dist - offset, offset - dist)
        kernels.side_distances(ray, m, dist.dtype.type(offset), dist)
        assert expect.dtype == dist.dtype and np.array_equal(dist, expect)

    cp = high.vertices.astype(np.float32)[high.faces]
    c = cp[prim]
    e1, e2 = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]
    g = np.cross(e1, e2)
    g /= np.maximum(np.sqrt(np.einsum("ij,ij->i", g, g)), 1e-30)[:, None]
    point, geometric = bake.hit_points(cp, prim, u, v)
    assert np.array_equal(point, c[:, 0] + u[:, None] * e1 + v[:, None] * e2)
    assert np.array_equal(geometric, g)

    scalars = rng.normal(size=(len(high.faces), 3)).astype(np.float32)
    s = scalars[prim]
    assert np.array_equal(
        bake.hit_scalars(scalars, prim, u, v), s[:, 0] + u * (s[:, 1] - s[:, 0]) + v * (s[:, 2] - s[:, 0])
    )

    texel = rng.integers(0, 300, m)
    sums, counts = np.zeros((300, 3)), np.zeros(300, np.int64)
    bake.accumulate(sums, counts, texel, want)
    assert np.array_equal(counts, np.bincount(texel, minlength=300))
    for k in range(3):  # one block: the same additions in the same order as bincount's
        assert np.array_equal(sums[:, k], np.bincount(texel, weights=want[:, k], minlength=300))
    channels = np.zeros((3, 300))
    bake.accumulate_channels(channels, texel, want)
    assert np.array_equal(channels, sums.T)


def test_nearest_hits_picks_the_nearer_ray_ties_outwards():
    class Hits:
        prim = np.array([4, 7, -1, 2, 5, 9, -1, -1])
        u = np.full(8, 0.25, np.float32)
        v = np.full(8, 0.25, np.float32)
        t = np.array([1.0, 2.0, np.inf, 0.5, 1.0, 1.5, np.inf, np.inf])

    corner = np.zeros((10, 3, 3), np.float32)
    corner[..., 2] = 1.0  # every hit faces +z
    side = np.tile(np.float32([0, 0, 1]), (4, 1))
    rays = bake.SampleRays(
        np.zeros((8, 3), np.float32), np.zeros((8, 3), np.float32), np.ones(8, np.float32), True, 0.0, side
    )
    got = bake.nearest_hits(rays, Hits, None, corner, step=1e-5)
    # Sample 0: a tie goes outwards; 1: the inward hit is nearer; 2: no hit; 3: only outwards.
    assert got.prim.tolist() == [4, 9, -1, 2]
    assert got.distance.tolist() == [1.0, -1.5, np.inf, 0.5]  # signed: negative inwards
    assert np.array_equal(got.normals, np.tile(np.float32([0, 0, 1]), (3, 1)))


@pytest.mark.slow
def test_a_second_process_loads_the_kernels_from_the_cache(tmp_path):
    """Compiled once, then loaded: a fresh process's first kernel call does
    not compile (NUMBA_DEBUG_CACHE reports "data loaded" and no save)."""
    code = "import numpy as np; from toonbake import kernels; s = np.zeros((4, 3)); c = np.zeros(4, np.int64); kernels.add_rows(s, c, np.arange(4), np.ones((4, 3), np.float32))"
    env = dict(os.environ, NUMBA_DEBUG_CACHE="1")
    subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True)
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True).stdout
    assert "data loaded" in out and "data saved" not in out


def test_preloading_loads_cached_kernels_and_compiles_nothing(tmp_path):
    """jit.preloading: in a fresh process, a kernel whose machine code is in
    the cache is loaded within the block (its signature is there after it),
    with no compilation (NUMBA_DEBUG_CACHE: no save)."""
    call = "kernels.add_rows(np.zeros((4, 3)), np.zeros(4, np.int64), np.arange(4), np.ones((4, 3), np.float32))"
    code = (
        "import sys, numpy as np; from toonbake import jit, kernels\n"
        "if sys.argv[1] == 'call':\n    " + call + "\n"
        "else:\n"
        "    assert not kernels.add_rows.signatures\n"
        "    with jit.preloading([kernels.add_rows]):\n        pass\n"
        "    assert len(kernels.add_rows.signatures) >= 1, kernels.add_rows.signatures\n"
        "    print('ok')\n"
    )
    env = dict(os.environ, NUMBA_DEBUG_CACHE="1")
    subprocess.run([sys.executable, "-c", code, "call"], env=env, check=True, capture_output=True)
    out = subprocess.run([sys.executable, "-c", code, "load"], env=env, check=True, capture_output=True, text=True)
    assert out.stdout.strip().endswith("ok") and "data saved" not in out.stdout, out.stdout + out.stderr


def raster_fields(r):
    return {
        f: getattr(r, f)
        for f in (
            "texel",
            "triangle",
            "bary",
            "covered",
            "sample_id",
            "centre_covered",
            "overlap_texels",
            "overlap_pair",
            "chart_samples",
        )
    }


def seam_fields(s):
    return {f: getattr(s, f) for f in ("texel", "triangle", "bary", "ring", "sample_id", "crease", "root", "root_bary")}


def assert_same(got, want):
    for name, a in want.items():
        b = got[name]
        if isinstance(a, np.ndarray):
            assert b.dtype == a.dtype and b.shape == a.shape, name
            assert np.array_equal(b, a), name  # bit for bit, order included
        else:
            assert b == a, name


@pytest.fixture(scope="module")
def unwrapped():
    from toonbake.unwrap import unwrap

    sphere = procedural.icosphere(3)
    uw = unwrap(sphere.vertices, sphere.faces, resolution=256, padding=2)
    return sphere.vertices[uw.source], uw.faces, uw.uvs


@pytest.mark.parametrize("size,samples", [(96, 1), (200, 4), (128, 3)])
def test_rasterize_is_the_numpy_form_on_a_real_atlas(unwrapped, size, samples):
    import raster_numpy

    from toonbake import geometry
    from toonbake.raster import rasterize_seams

    vertices, faces, uvs = unwrapped
    border = geometry.boundary_edges(faces)
    got = rasterize(uvs[faces], size, size, samples=samples, border=border)
    want = raster_numpy.rasterize(uvs[faces], size, size, samples=samples, border=border)
    assert_same(raster_fields(got), raster_fields(want))
    assert len(got.texel) > size * size // 3
    # The seam-aware gutter rasterises unfolded triangles with owners.
    seams = rasterize_seams(vertices, faces, uvs, got, rings=2, samples=samples)
    assert_same(
        seam_fields(seams),
        seam_fields(raster_numpy.rasterize_seams(vertices, faces, uvs, want, rings=2, samples=samples)),
    )
    assert len(seams.texel)


@pytest.mark.parametrize("seed", range(4))
def test_rasterize_is_the_numpy_form_on_overlapping_and_degenerate_triangles(seed):
    # Random triangles overlap everywhere (deepest-wins and first_wins ties),
    # some leave the map, some are slivers or have no area.
    import raster_numpy

    rng = np.random.default_rng(seed)
    n = 60
    centre = rng.uniform(-0.1, 1.1, size=(n, 1, 2))
    corners = centre + rng.normal(scale=rng.uniform(0.002, 0.2, size=(n, 1, 1)), size=(n, 3, 2))
    corners[::7, 2] = corners[::7, 1]  # zero area
    corners[3::11] = np.round(corners[3::11] * 32) / 32  # on texel lines: exact ties
    border = rng.uniform(size=(n, 3)) < 0.3
    size = int(rng.integers(20, 90))
    for samples in (1, 2, 4):
        for first_wins in (False, True):
            got = rasterize(corners, size, size + 3, samples=samples, border=border, first_wins=first_wins)
            want = raster_numpy.rasterize(
                corners, size, size + 3, samples=samples, border=border, first_wins=first_wins
            )
            assert_same(raster_fields(got), raster_fields(want))
            assert got.overlap_texels > 0


def test_the_normal_map_from_the_sums_is_the_numpy_form():
    from toonbake import kernels
    from toonbake.conventions import encode_normals

    rng = np.random.default_rng(3)
    t = 5000
    sums = rng.normal(size=(t, 3)) * rng.uniform(0, 40, size=(t, 1))
    counts = rng.integers(0, 5, size=t) * (rng.uniform(size=t) < 0.8)
    sums[counts == 0] = 0
    sums[:3] = [[1e-200, 0, 0], [0, 0, 0], [3, 4, 12]]
    hit = counts > 0
    source = rng.integers(0, t, size=t)
    covered = rng.uniform(size=t) < 0.6
    # As _pad wrote it in numpy.
    length = np.linalg.norm(sums, axis=1)
    unit = np.where(hit[:, None], sums / np.maximum(length, 1e-300)[:, None], 0.0)
    want = np.empty((t, 4), np.float32)
    want[:, :3] = encode_normals(unit[source])
    want[:, 3] = covered
    got = np.empty((t, 4), np.float32)
    kernels.encode_filled_normals(sums, hit, source, covered, got)
    assert np.array_equal(got, want)
    rows = np.empty((100, 3))
    kernels.unit_rows(sums, hit, source[:100], rows)
    assert np.array_equal(rows, unit[source[:100]])
    sample_count = counts + rng.integers(0, 3, size=t)
    texel = rng.permutation(np.repeat(np.arange(t), sample_count))
    want_miss = np.where(sample_count > 0, 1.0 - counts / np.maximum(np.bincount(texel, minlength=t), 1), 0.0).astype(
        np.float32
    )
    got_miss = np.zeros(t, np.float32)
    kernels.miss_fractions(texel, counts, got_miss)
    assert np.array_equal(got_miss, want_miss)
    assert (got_miss[(counts == 0) & (sample_count > 0)] == 1).all() and (got_miss[sample_count == 0] == 0).all()


@pytest.mark.slow
def test_a_read_only_install_caches_its_kernels_in_the_user_cache(tmp_path):
    """A copy of the package where nothing can be written beside the source
    (site-packages installed read-only) still bakes; numba keeps the
    kernels in its user-wide cache ($XDG_CACHE_HOME/numba here), and a
    second process loads them instead of compiling."""
    import shutil

    import toonbake

    site = tmp_path / "site"
    shutil.copytree(
        os.path.dirname(toonbake.__file__), site / "toonbake", ignore=shutil.ignore_patterns("__pycache__", "*.pyc")
    )
    for root, _dirs, _files in os.walk(site / "toonbake"):
        if os.geteuid() == 0:  # root writes through permissions: a file where the cache folder would go
            (Path(root) / "__pycache__").write_text("")
        os.chmod(root, 0o555)
    cache = tmp_path / "cache"
    code = (
        "import toonbake, numpy as np; from toonbake import procedural; from toonbake.bake import BakeSettings, bake\n"
        "high = procedural.heightfield(lambda x, y: 0.02 * np.sin(6 * x), lambda x, y: (0.12 * np.cos(6 * x), 0.0 * y), 16)\n"
        "r = bake(high, low=procedural.quad(), settings=BakeSettings(size=64, max_distance=0.2))\n"
        "print('FILE', toonbake.__file__, float(r.normals[..., 3].mean()))"
    )
    env = dict(
        os.environ, PYTHONPATH=str(site), XDG_CACHE_HOME=str(cache), NUMBA_DEBUG_CACHE="1", PYTHONDONTWRITEBYTECODE="1"
    )
    env.pop("NUMBA_CACHE_DIR", None)
    try:
        first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=tmp_path)
        assert first.returncode == 0, first.stderr[-2000:]
        second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=tmp_path)
        assert second.returncode == 0, second.stderr[-2000:]
    finally:
        for root, _, _ in os.walk(site):
            os.chmod(root, 0o755)
    assert f"FILE {site / 'toonbake' / '__init__.py'}" in first.stdout
    assert "data saved" in first.stdout and str(cache / "numba") in first.stdout
    assert list((cache / "numba").rglob("*.nbi"))
    assert "data loaded" in second.stdout and "data saved" not in second.stdout
    assert first.stdout.splitlines()[-1] == second.stdout.splitlines()[-1]


def reference_corner_normals(vertices, faces, crease_angle):
    """toonbake.geometry.corner_normals as it was written in numpy."""
    from toonbake.geometry import _scatter_add, _unit, _vertex_sums, face_normals, weld

    unique, index = weld(vertices)
    wf = index[faces]
    fn = face_normals(unique, wf)
    fu = _unit(fn)
    result = _unit(_vertex_sums(len(unique), wf, fn))[wf]
    if crease_angle >= 180.0:
        return result
    off = np.einsum("fj,fkj->fk", fu, result) < np.cos(np.radians(crease_angle) / 2.0)
    sharp_vertex = np.zeros(len(unique), dtype=bool)
    sharp_vertex[wf[off]] = True
    corner_v = wf.reshape(-1)
    sel = np.flatnonzero(sharp_vertex[corner_v])
    if len(sel) == 0:
        return result
    result = result.reshape(-1, 3)
    order = sel[np.argsort(corner_v[sel], kind="stable")]
    verts = corner_v[order]
    starts = np.flatnonzero(np.r_[True, verts[1:] != verts[:-1]])
    sizes = np.diff(np.r_[starts, len(order)])
    group = np.repeat(np.arange(len(starts)), sizes)
    pair_count = sizes[group]
    a = np.repeat(np.arange(len(order)), pair_count)
    first = np.repeat(starts[group], pair_count)
    b = first + (np.arange(len(a)) - np.repeat(np.cumsum(pair_count) - pair_count, pair_count))
    fa, fb = order[a] // 3, order[b] // 3
    keep = np.einsum("ij,ij->i", fu[fa], fu[fb]) >= np.cos(np.radians(crease_angle))
    result[order] = _unit(_scatter_add(a[keep], fn[fb[keep]], len(order)))
    return result.reshape(len(faces), 3, 3)


def _split_box():
    """A box with its corners split per face (as files with UVs have them),
    mirror-symmetric, creased at 90 degrees."""
    corners = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    vertices, faces = [], []
    for q in quads:
        base = len(vertices)
        vertices.extend(corners[list(q)])
        faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(vertices), np.array(faces, np.int64)


@pytest.mark.parametrize("crease_angle", [30.0, 60.0, 180.0])
def test_corner_normals_are_the_numpy_form(crease_angle):
    from toonbake.geometry import corner_normals

    rng = np.random.default_rng(3)
    sphere = procedural.icosphere(3)
    bumpy = sphere.vertices * (1 + 0.05 * rng.standard_normal((len(sphere.vertices), 1)))
    for vertices, faces in (_split_box(), (sphere.vertices, sphere.faces), (bumpy, sphere.faces)):
        got = corner_normals(vertices, faces, crease_angle)
        assert np.array_equal(got, reference_corner_normals(vertices, faces, crease_angle))


@pytest.mark.parametrize("crease_angle", [30.0, 60.0, 180.0])
def test_high_normals_in_one_call_are_corner_normals_or_decline(crease_angle):
    """bake's high normals beside the upload (one compiled call, its own
    weld): float32 corner_normals bit for bit where no corner is a crease,
    else it declines (status 2) and the numpy path splits the vertices."""
    from toonbake.bake import high_corner_normals
    from toonbake.geometry import corner_normals
    from toonbake.meshio import Mesh

    rng = np.random.default_rng(3)
    sphere = procedural.icosphere(3)
    bumpy = sphere.vertices * (1 + 0.05 * rng.standard_normal((len(sphere.vertices), 1)))
    mirrored = np.vstack([sphere.vertices, sphere.vertices * [-1, 1, -1]])
    cases = [_split_box(), (sphere.vertices, sphere.faces), (bumpy, sphere.faces)]
    cases.append((mirrored, np.vstack([sphere.faces, sphere.faces + len(sphere.vertices)])))
    for vertices, faces in cases:
        want = corner_normals(vertices, faces, crease_angle).astype(np.float32)
        out = np.empty((len(faces), 3, 3), np.float32)
        half = np.cos(np.radians(crease_angle) / 2.0) if crease_angle < 180.0 else -np.inf
        status = kernels.welded_smooth_normals(np.ascontiguousarray(vertices, float), faces, half, out)
        assert status in (0, 2)
        if vertices is cases[0][0] and crease_angle < 180.0:
            assert status == 2  # the box's corners are creases
        if vertices is sphere.vertices or vertices is mirrored or crease_angle >= 180.0:
            assert status == 0  # smooth (the mirrored copy: weld_groups' colliding pairs)
        if status == 0:
            assert np.array_equal(out, want)
        assert np.array_equal(high_corner_normals(Mesh(vertices=vertices, faces=faces), crease_angle), want)


def test_weld_groups_are_welds_groups_on_mirrored_and_split_vertices():
    from toonbake.geometry import weld, weld_groups

    rng = np.random.default_rng(5)
    half = rng.uniform(-1, 1, (500, 3))
    mirrored = np.vstack([half, half * [-1, 1, -1], half * [-1, -1, 1], [[0.0, 0.0, 0.0], [-0.0, 0.0, -0.0]]])
    for vertices in (mirrored, mirrored[rng.integers(0, len(mirrored), 3000)], _split_box()[0]):
        unique, index = weld_groups(vertices)
        assert np.array_equal(unique[index], vertices + 0.0)
        w_unique, w_index = weld(vertices)
        assert len(unique) == len(w_unique)
        # the same partition: labels map one to one
        pairs = np.unique(np.stack([index, w_index], axis=1), axis=0)
        assert len(pairs) == len(unique)


def test_chart_labels_are_scipys_connected_components():
    """The union-find numbers the charts as scipy's connected_components of
    the face-vertex graph did (first face first), unused vertices included."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from toonbake.raster import chart_labels

    rng = np.random.default_rng(11)
    for _ in range(30):
        n_vertices = int(rng.integers(3, 400))
        faces = rng.integers(0, n_vertices, (int(rng.integers(1, 300)), 3))
        n_faces = len(faces)
        rows = np.repeat(np.arange(n_faces), 3)
        graph = coo_matrix(
            (np.ones(len(rows), np.int8), (rows, faces.reshape(-1) + n_faces)), shape=(n_faces + n_vertices,) * 2
        )
        want = connected_components(graph, directed=False)[1][:n_faces]
        got = chart_labels(faces)
        assert got.dtype == np.int64 and np.array_equal(got, want)


def test_node_components_number_components_by_their_lowest_node():
    """A path 4-2-0 and a pair 3-1 (node 5 alone): labels 0, 1, 0, 1, 0, 2;
    on random graphs the partition is scipy's connected_components', each
    component numbered by its lowest node (isolated nodes and self-loops
    included)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from toonbake.kernels import node_components

    out = np.empty(6, dtype=np.int64)
    node_components(np.array([4, 2, 3]), np.array([2, 0, 1]), out)
    assert out.tolist() == [0, 1, 0, 1, 0, 2]
    rng = np.random.default_rng(12)
    for _ in range(30):
        n = int(rng.integers(1, 300))
        a, b = rng.integers(0, n, (2, int(rng.integers(0, 300))))
        labels = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)[1]
        _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
        out = np.empty(n, dtype=np.int64)
        node_components(a, b, out)
        assert np.array_equal(out, np.argsort(np.argsort(first))[inverse])


def numpy_ring_owners(labels, ring):
    """toonbake.conventions.ring_owners' numpy form (what shade runs)."""
    import sys

    saved = sys.modules.pop("toonbake.kernels")
    try:
        from toonbake.conventions import ring_owners

        return ring_owners(labels, ring)
    finally:
        sys.modules["toonbake.kernels"] = saved


@pytest.mark.parametrize("seed", range(4))
def test_ring_owners_compiled_is_the_numpy_form(seed):
    """Charts with gutters of every width between them (ties in the middle
    of odd ones), rings several texels wide, labels in any order."""
    import toonbake.kernels  # noqa: F401  (loaded: ring_owners takes the compiled loop)
    from toonbake.conventions import ring_owners

    rng = np.random.default_rng(seed)
    for trial in range(12):
        h, w = rng.integers(8, 90, size=2)
        seeds = rng.uniform(size=(h, w)) < rng.uniform(0.01, 0.1)
        charts = ndimage.binary_dilation(seeds, iterations=int(rng.integers(1, 4)))
        labels, _ = ndimage.label(charts)
        labels = rng.permutation(labels.max() + 1)[labels] * charts  # any numbering, 0 outside
        labels = labels.astype([np.int32, np.int64][trial % 2])
        grown = ndimage.binary_dilation(charts, np.ones((3, 3), bool), iterations=int(rng.integers(1, 6)))
        ring = grown & ~charts
        got = ring_owners(labels, ring)
        want = numpy_ring_owners(labels, ring)
        assert got.dtype == want.dtype and np.array_equal(got, want)
        assert (got[charts] == labels[charts]).all()


@pytest.mark.parametrize("seed", [0, 1])
def test_the_compact_texel_store_is_the_dense_float64_sums_map(seed):
    # _trace/_pad keep a one-sample texel's float32 normal in the map's own
    # RGB and float64 sums only for texels of several samples; the map, the
    # miss fractions and the backfacing count must be the dense sums' (the
    # numpy form: float64 sums, float32 low-normal sums, fill_sources'
    # index, encode_filled_normals, the einsum sign test) bit for bit.
    from toonbake import kernels

    rng = np.random.default_rng(seed)
    h = w = 48
    t = h * w
    covered = np.zeros((h, w), bool)
    covered[8:40, 6:30] = True
    covered[12:20, 34:44] = True
    n_samples = np.where(covered.reshape(-1), rng.choice([1, 1, 1, 2, 3], size=t), 0)
    ring = ~covered & (rng.uniform(size=(h, w)) < 0.1)
    n_samples[ring.reshape(-1)] = 1  # seam samples in the gutter
    texel = np.repeat(np.arange(t), n_samples)
    texel = np.concatenate([texel[: len(texel) // 2], rng.permutation(texel[len(texel) // 2 :])])
    hit = rng.uniform(size=len(texel)) < 0.9
    normals = rng.normal(size=(len(texel), 3)).astype(np.float32)
    normals[5] = 0  # a zero sum
    low = rng.normal(size=(len(texel), 3)).astype(np.float32)
    # The dense numpy form.
    sums = np.zeros((t, 3))
    counts = np.zeros(t, np.int64)
    low_sums = np.zeros((t, 3), np.float32)
    np.add.at(sums, texel[hit], normals[hit].astype(np.float64))
    np.add.at(counts, texel[hit], 1)
    np.add.at(low_sums, texel, low)
    hit_texel = counts > 0
    seam = ring & hit_texel.reshape(h, w)
    known = covered | seam
    missed = covered & ~hit_texel.reshape(h, w)
    source, padded = bake.fill_sources(hit_texel.reshape(h, w) & covered, known, missed, 4)
    want = np.empty((t, 4), np.float32)
    kernels.encode_filled_normals(sums, hit_texel, source, covered.reshape(-1), want)
    inside = covered.reshape(-1).nonzero()[0]
    final = np.empty((len(inside), 3))
    kernels.unit_rows(sums, hit_texel, source[inside], final)
    want_back = int((np.einsum("ij,ji->i", final, low_sums[inside].T) < 0).sum())
    want_miss = np.zeros(t, np.float32)
    kernels.miss_fractions(texel, counts, want_miss)
    # The compact form, in two blocks as _trace and _pad run it.
    per_texel = np.zeros(t, np.float32)
    kernels.count_samples(texel, per_texel)
    multi = np.flatnonzero(per_texel > 1)
    rgba = np.empty((t, 4), np.float32)
    got_counts = np.zeros(t, np.uint8)
    multi_sums, multi_low = np.zeros((len(multi), 3)), np.zeros((len(multi), 3), np.float32)
    back = 0
    for block in (slice(0, 700), slice(700, None)):
        back += kernels.accumulate_texels(
            texel[block], hit[block], normals[block][hit[block]], low[block], per_texel, covered.reshape(-1),
            multi, rgba, got_counts, multi_sums, multi_low,
        )  # fmt: skip
    back += kernels.multi_backfacing(multi, multi_sums, multi_low, got_counts, covered.reshape(-1), rgba, per_texel)
    assert np.array_equal(got_counts, counts)
    targets, sources, m, got_padded = bake.fill_pairs(hit_texel.reshape(h, w) & covered, known, missed, 4)
    assert np.array_equal(got_padded, padded)
    dense = np.arange(t)
    dense[targets] = sources
    assert np.array_equal(dense, source) and m == missed.sum() and len(multi) and m
    back += kernels.filled_backfacing(targets[:m], sources[:m], rgba, per_texel, multi, multi_sums, multi_low)
    kernels.encode_texels(rgba, got_counts, per_texel, multi, multi_sums, covered.reshape(-1))
    kernels.copy_rgb(rgba, targets, sources)
    kernels.to_miss_fractions(got_counts, per_texel)
    assert np.array_equal(rgba, want)
    assert np.array_equal(per_texel, want_miss)
    assert back == want_back and 0 < back < len(inside)


def test_numba_starts_without_importing_scipy_linalg_which_stays_importable():
    # toonbake.jit builds numba's CPU target with its BLAS probe hidden
    # (0.3 s of start-up); scipy.linalg must still import afterwards.
    code = (
        "import sys, numpy as np\n"
        "from toonbake import kernels\n"
        "out = np.zeros(4, np.uint16)\n"
        "kernels.quantize_unit(np.full(4, 0.5, np.float32), np.float32(65535), out)\n"
        "assert out.tolist() == [32768] * 4, out\n"
        "assert 'scipy.linalg' not in sys.modules, 'scipy.linalg imported'\n"
        "import scipy.linalg\n"
        "assert abs(scipy.linalg.det(np.eye(2) * 2) - 4) < 1e-12\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
