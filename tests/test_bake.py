import numpy as np
import pytest

from conftest import angle_deg, grid_interpolate
from toonbake import procedural
from toonbake.bake import BakeSettings, bake, target_faces, estimate_bytes, texel_samples
from toonbake.conventions import texel_centers_uv
from toonbake.errors import BakeError, BudgetError, MeshError, OptionError
from toonbake.meshio import Mesh
from toonbake.geometry import boundary_edges
from toonbake.raster import rasterize


def expected_relief_normals(relief: Mesh, uv: np.ndarray) -> np.ndarray:
    """The relief's interpolated vertex normal under each (u, v), computed from
    the grid's own structure (independent of the rasteriser and Embree)."""
    out = grid_interpolate(relief.normals, uv)
    return out / np.linalg.norm(out, axis=1)[:, None]


def decoded(result):
    return result.normals[..., :3].astype(np.float64) * 2 - 1


def test_relief_on_a_quad_matches_the_analytic_normal_at_every_texel(relief):
    n = 64
    result = bake(relief, low=procedural.quad(), settings=BakeSettings(size=n, max_distance=0.2))
    assert result.normals[..., 3].min() == 1.0  # the quad's UVs fill the map
    uv = texel_centers_uv(n, n).reshape(-1, 2)
    err = angle_deg(decoded(result).reshape(-1, 3), expected_relief_normals(relief, uv))
    # Rays are float32 (hit points good to ~1e-7); the map itself is float32.
    assert err.mean() < 0.002
    assert np.percentile(err, 99) < 0.01
    assert result.stats["samples"]["missed"] == 0


def test_relief_with_samples_averages_sub_texel_normals(relief):
    n, k = 32, 4
    result = bake(relief, low=procedural.quad(), settings=BakeSettings(size=n, samples=k, max_distance=0.2))
    centres = texel_centers_uv(n, n).reshape(-1, 2)
    from toonbake.raster import sample_offsets

    off = sample_offsets(k)
    acc = np.zeros((n * n, 3))
    for ox, oy in off:
        uv = centres + np.array([(ox - 0.5) / n, -(oy - 0.5) / n])
        acc += expected_relief_normals(relief, uv)
    err = angle_deg(decoded(result).reshape(-1, 3), acc)
    assert err.mean() < 0.002 and err.max() < 0.02


def test_sphere_through_simplify_unwrap_and_bake_is_radial():
    high = procedural.icosphere(5)
    result = bake(high, settings=BakeSettings(size=256, faces=1500))
    low = result.low.mesh
    assert len(low.faces) == 1500 and result.low.unwrapped
    # The samples the bake cast from: each chart texel's, at its sub-sample
    # points (on the surface continued across a smooth seam where a chart
    # covers a texel only partly).
    r = texel_samples(low, BakeSettings(size=256))
    chart = slice(0, r.chart_samples)
    point = np.einsum("nk,nkj->nj", r.bary[chart].astype(float), low.vertices[low.faces[r.triangle[chart]]])
    err = angle_deg(decoded(result).reshape(-1, 3)[r.texel[chart]], point)
    # The ray runs along the low mesh's (nearly radial) normal, not exactly
    # radially: the hit sits up to ~1e-3 rad away from the low point's radial.
    assert err.mean() < 0.01
    assert err.max() < 0.1
    assert result.stats["atlas"]["coverage"] > 0.5


def test_padding_fills_the_gutter_from_the_nearest_chart_texel(relief):
    low = procedural.quad()
    low = low.replace(uvs=low.uvs * 0.5 + 0.25)  # a chart in the middle of the map
    n, pad = 64, 5
    result = bake(relief, low=low, settings=BakeSettings(size=n, padding=pad, max_distance=0.2))
    alpha = result.normals[..., 3]
    assert set(np.unique(alpha)) == {0.0, 1.0}
    rows, cols = np.nonzero(alpha)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (16, 47, 16, 47)
    rgb = result.normals[..., :3]
    # Inside the padding: the value of the nearest chart texel (straight right of the chart here).
    assert np.array_equal(rgb[30, 47 + pad], rgb[30, 47])
    assert np.array_equal(rgb[16 - pad, 20], rgb[16, 20])
    # Beyond it: the encoded zero vector.
    assert np.allclose(rgb[30, 47 + pad + 2], 0.5)
    assert result.stats["texels"]["padded"] > 0


def test_misses_are_counted_filled_and_refused_past_max_miss(relief):
    low = procedural.quad(extent=1.0)
    # The quad hangs half beyond the relief: half the rays find nothing.
    low = low.replace(vertices=low.vertices * [2, 1, 1])
    with pytest.raises(BakeError, match="max-miss"):
        bake(relief, low=low, settings=BakeSettings(size=32, max_distance=0.2))
    result = bake(relief, low=low, settings=BakeSettings(size=32, max_distance=0.2, allow_misses=True))
    s = result.stats
    assert s["texels"]["missed"] == 32 * 16
    assert s["samples"]["missed"] == s["texels"]["missed"]
    assert (result.miss_fraction[:, 16:] == 1).all() and (result.miss_fraction[:, :16] == 0).all()
    # Missed texels take the nearest hit's normal: a real unit normal, not zero.
    n = decoded(result)[:, 16:]
    assert np.allclose(np.linalg.norm(n, axis=2), 1, atol=1e-3)
    assert np.array_equal(result.normals[:, 20, :3], result.normals[:, 15, :3])


def test_both_sides_are_searched_and_the_nearest_hit_wins(relief):
    # The low quad sits above the relief's peaks: every hit is below it.
    above = procedural.quad(z=0.1)
    r1 = bake(relief, low=above, settings=BakeSettings(size=16, max_distance=0.2))
    below = procedural.quad(z=-0.1)
    r2 = bake(relief, low=below, settings=BakeSettings(size=16, max_distance=0.2))
    assert r1.stats["samples"]["missed"] == 0 and r2.stats["samples"]["missed"] == 0
    assert np.abs(r1.normals - r2.normals).max() < 1e-5  # float32 hits from either side
    # Two surfaces, one 0.02 above and one 0.05 below: the nearer one is baked.
    flat_up = procedural.quad(z=0.02)
    tilted = procedural.quad(z=-0.05)
    tilted = tilted.replace(normals=np.tile([0.0, 0.6, 0.8], (4, 1)))
    both = Mesh(
        vertices=np.concatenate([flat_up.vertices, tilted.vertices]),
        faces=np.concatenate([flat_up.faces, tilted.faces + 4]),
        normals=np.concatenate([flat_up.normals, tilted.normals]),
    )
    r3 = bake(both, low=procedural.quad(), settings=BakeSettings(size=8, max_distance=0.2))
    assert np.allclose(decoded(r3), [0, 0, 1], atol=1e-6)


def test_cage_rays_start_on_the_cage(relief):
    low = procedural.quad()
    cage = low.replace(vertices=low.vertices + [0, 0, 0.1])
    a = bake(relief, low=low, cage=cage, settings=BakeSettings(size=32, max_distance=0.05))
    b = bake(relief, low=low, settings=BakeSettings(size=32, max_distance=0.2))
    assert a.stats["rays"]["per_sample"] == 1
    assert np.abs(a.normals - b.normals).max() < 1e-6
    with pytest.raises(MeshError, match="--cage"):
        bake(relief, low=low, cage=procedural.icosphere(1), settings=BakeSettings(size=8))


def test_bake_is_deterministic(relief):
    s = BakeSettings(size=48, faces=800, samples=4)
    a = bake(relief, settings=s)
    b = bake(relief, settings=s)
    assert np.array_equal(a.normals, b.normals)
    assert np.array_equal(a.low.mesh.uvs, b.low.mesh.uvs)


def test_forked_low_preparation_gives_the_same_result(relief):
    s = BakeSettings(size=32, faces=600, allow_misses=True)  # open borders miss
    a = bake(relief, settings=s)
    b = bake(relief, settings=BakeSettings(**{**s.__dict__, "overlap": True}))
    assert np.array_equal(a.normals, b.normals)


def test_face_targets_and_memory_budget():
    assert target_faces(100_000, BakeSettings()) == 5000
    assert target_faces(1_000_000, BakeSettings()) == 8000
    assert target_faces(2000, BakeSettings()) == 500
    assert target_faces(10_000, BakeSettings(ratio=0.1)) == 1000
    with pytest.raises(OptionError, match="--faces"):
        target_faces(1000, BakeSettings(faces=1000))
    assert estimate_bytes(2048, 1, 10**6, 5 * 10**5) < 2 << 30
    with pytest.raises(BudgetError, match="--max-memory"):
        bake(procedural.icosphere(1), settings=BakeSettings(size=60000, max_memory=1 << 30))
