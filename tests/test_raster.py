import numpy as np
import pytest

from toonbake.conventions import texel_centers_uv
from toonbake.raster import rasterize, sample_offsets


def quad_uv():
    return np.array([[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]], dtype=np.float64)


def uv_of(r, tri_uv):
    b = r.bary.astype(np.float64)
    return np.einsum("nk,nkj->nj", b, tri_uv[r.triangle])


def test_full_quad_one_sample_per_texel_at_the_texel_centre():
    n = 16
    r = rasterize(quad_uv(), n, n)
    assert r.covered.all()
    assert np.array_equal(np.sort(r.texel), np.arange(n * n))
    # cli.md: texel (i, j) has its centre at u = (i+0.5)/N, v = 1-(j+0.5)/N.
    centres = texel_centers_uv(n, n).reshape(-1, 2)[r.texel]
    assert np.abs(uv_of(r, quad_uv()) - centres).max() < 1e-6
    assert r.centre_covered == n * n


def test_a_small_triangle_lands_in_the_texel_its_uv_names():
    n = 8
    # A triangle around the centre of texel (column 5, row 2): u=(5.5)/8, v=1-2.5/8.
    u, v = 5.5 / n, 1 - 2.5 / n
    d = 0.2 / n
    tri = np.array([[[u - d, v - d], [u + d, v - d], [u, v + d]]])
    r = rasterize(tri, n, n)
    assert list(np.flatnonzero(r.covered)) == [2 * n + 5]


def test_partly_covered_border_texels_get_a_real_sample():
    n = 32
    # A sliver that misses every texel centre but crosses several texels.
    tri = np.array([[[0.1, 0.5 + 0.1 / n], [0.9, 0.5 + 0.1 / n], [0.9, 0.5 + 0.3 / n]]])
    r = rasterize(tri, n, n)
    assert r.centre_covered == 0
    assert r.covered.sum() >= 20  # the texels it crosses, conservatively
    # Each sample is the point of the triangle nearest its texel centre: inside it.
    assert (r.bary >= -1e-6).all() and np.allclose(r.bary.sum(axis=1), 1, atol=1e-6)
    pts = uv_of(r, tri)
    col = np.floor(pts[:, 0] * n)
    assert np.array_equal(col, r.texel % n)  # the sample lies in its own texel's column


def test_conservative_coverage_is_exactly_the_texels_the_triangle_touches():
    n = 40
    rng = np.random.default_rng(1)
    tri = rng.uniform(0.05, 0.95, size=(1, 3, 2))
    r = rasterize(tri, n, n)
    # Independent check: dense point sampling of the triangle marks touched texels.
    w = rng.dirichlet([1, 1, 1], size=400_000)
    pts = w @ tri[0]
    touched = np.zeros((n, n), bool)
    touched[np.clip(((1 - pts[:, 1]) * n).astype(int), 0, n - 1), np.clip((pts[:, 0] * n).astype(int), 0, n - 1)] = True
    assert (touched <= r.covered).all()
    extra = r.covered & ~touched
    assert extra.sum() <= 3  # only texels the dense sampling grazed past


@pytest.mark.parametrize("k", [1, 4, 5, 9])
def test_stratified_samples_lie_in_their_texel_and_are_distinct(k):
    off = sample_offsets(k)
    assert off.shape == (k, 2)
    assert (off > 0).all() and (off < 1).all()
    assert len(np.unique(np.round(off, 9), axis=0)) == k
    assert np.allclose(off.mean(axis=0), 0.5, atol=0.5 / k + 1e-9)


def test_samples_cross_triangle_edges_and_are_not_duplicated():
    n, k = 8, 4
    r = rasterize(quad_uv(), n, n, samples=k)
    assert np.bincount(r.texel, minlength=n * n).tolist() == [k] * (n * n)
    # Texels on the diagonal take samples from both triangles.
    diag = [j * n + (n - 1 - j) for j in range(n)]
    mixed = [t for t in diag if len(set(r.triangle[r.texel == t])) == 2]
    assert len(mixed) >= n - 2
    # Every sample's UV is inside its texel.
    pts = uv_of(r, quad_uv())
    assert np.array_equal(np.floor(pts[:, 0] * n), r.texel % n)
    assert np.array_equal(np.floor((1 - pts[:, 1]) * n), r.texel // n)


def test_result_does_not_depend_on_chunking(monkeypatch):
    import toonbake.raster as raster

    rng = np.random.default_rng(3)
    tris = rng.uniform(0, 1, size=(300, 3, 2))
    a = rasterize(tris, 64, 64, samples=4)
    monkeypatch.setattr(raster, "_CHUNK", 997)
    b = rasterize(tris, 64, 64, samples=4)
    ka = np.lexsort((a.triangle, a.texel))
    kb = np.lexsort((b.triangle, b.texel))
    assert np.array_equal(a.texel[ka], b.texel[kb])
    assert np.array_equal(a.triangle[ka], b.triangle[kb])
    assert np.array_equal(a.bary[ka], b.bary[kb])


def test_degenerate_and_outside_triangles_are_skipped():
    tris = np.array([[[0.2, 0.2], [0.4, 0.4], [0.6, 0.6]], [[1.5, 1.5], [1.7, 1.5], [1.6, 1.8]]])
    r = rasterize(tris, 16, 16)
    assert len(r.texel) == 0 and not r.covered.any()


def test_samples_on_a_chart_border_move_just_inside_it():
    from toonbake.geometry import boundary_edges
    from toonbake.raster import BORDER_INSET

    n = 8
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    # Chart edges on texel-centre lines: every border texel centre lies on the border.
    lo, hi = 0.5 / n, 1 - 0.5 / n
    uv = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]])
    border = boundary_edges(faces)
    assert border.tolist() == [[True, True, False], [False, True, True]]
    plain = rasterize(uv[faces], n, n)
    moved = rasterize(uv[faces], n, n, border=border)
    assert np.array_equal(plain.texel, moved.texel) and np.array_equal(plain.triangle, moved.triangle)
    p0, p1 = uv_of(plain, uv[faces]) * n, uv_of(moved, uv[faces]) * n
    shift = np.linalg.norm(p1 - p0, axis=1)
    on_border = (np.abs(p0 - 0.5) < 1e-6) | (np.abs(p0 - (n - 0.5)) < 1e-6)
    assert np.allclose(shift[on_border.any(axis=1)], BORDER_INSET, atol=1e-4) or shift.max() <= BORDER_INSET * 1.5
    assert shift[~on_border.any(axis=1)].max() < 1e-6  # the shared diagonal is not a border
    inside = (p1 > 0.5 + BORDER_INSET - 1e-4) & (p1 < n - 0.5 - BORDER_INSET + 1e-4)
    assert inside.all()


@pytest.mark.parametrize(
    "dtype,shape",
    [(np.float32, (3,)), (np.int64, ()), (np.int32, ()), (np.int16, ()), (np.int8, ()), (np.float64, (2, 3))],
)
@pytest.mark.parametrize("halves", [False, True])
def test_compress_rows_is_numpys_compress(dtype, shape, halves, monkeypatch):
    """The join's compiled row copy equals np.compress along the first axis,
    for every dtype and row shape it sees, with runs at both ends, all rows
    kept, none kept and no rows; in one pass and in two halves on two
    threads (large joins)."""
    from toonbake import raster
    from toonbake.raster import compress_rows

    monkeypatch.setattr(raster, "_HALVES_FROM", 2 if halves else 1 << 62)
    rng = np.random.default_rng(len(shape))
    for n, p in ((1000, 0.3), (1000, 0.0), (1000, 1.0), (0, 0.5), (7, 0.5), (2, 0.5)):
        a = (rng.random((n, *shape)) * 1000).astype(dtype)
        keep = rng.random(n) >= p
        if n == 1000 and 0 < p < 1:
            keep[0] = keep[-1] = False
        out = np.empty((int(keep.sum()), *shape), dtype)
        compress_rows(keep, a, out)
        assert np.array_equal(out, np.compress(keep, a, axis=0))
    with pytest.raises(ValueError, match="compress_rows"):
        compress_rows(np.ones(3, bool), np.zeros((3, 3), np.float32), np.zeros((2, 3), np.float32))


def test_square_dilate_in_two_bands_is_one_pass(monkeypatch):
    """The gutter ring's dilation in two bands of rows on two threads marks
    the texels the one-pass kernel marks, for rings 1-3, odd heights and a
    band barely taller than the rings."""
    from toonbake import kernels, raster

    monkeypatch.setattr(raster, "_HALVES_FROM", 1)
    rng = np.random.default_rng(8)
    for shape in ((64, 64), (37, 50), (15, 9), (1, 300)):
        mask = rng.random(shape) > 0.97
        mask[0, 0] = mask[-1, -1] = True
        for radius in (1, 2, 3):
            want = np.empty_like(mask)
            kernels.square_dilate(mask, radius, want)
            assert np.array_equal(raster.square_dilate(mask, radius), want), (shape, radius)


@pytest.mark.parametrize("samples", [1, 4])
def test_two_threads_rasterise_the_one_pass_arrays(monkeypatch, samples):
    """The claim pass in two bands of rows and the emit pass in two ranges
    of chunks, on two threads, give the one-pass arrays exactly and in the
    same order (overlapping triangles, shared keys, edge samples, small
    chunks), with and without texel owners."""
    import toonbake.raster as raster

    rng = np.random.default_rng(11)
    tris = rng.uniform(0, 1, size=(300, 3, 2))
    labels = rng.integers(-1, 3, size=(48, 48))
    runs = []
    for parallel in (False, True):
        monkeypatch.setattr(raster, "_CHUNK", 997)
        monkeypatch.setattr(raster, "_HALVES_FROM", 16 if parallel else 1 << 62)
        monkeypatch.setattr(raster, "_PARALLEL_EMIT_SAMPLES", 1 << 24 if parallel else -1)
        runs.append(
            (
                rasterize(tris, 48, 48, samples=samples),
                rasterize(tris, 48, 48, samples=samples, owners=(np.arange(300) % 3, labels)),
            )
        )
    for a, b in zip(*runs):
        for name in ("texel", "triangle", "bary", "sample_id", "covered"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert (a.overlap_texels, a.centre_covered) == (b.overlap_texels, b.centre_covered)
