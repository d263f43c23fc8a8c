import numpy as np
import pytest
from conftest import angle_deg, grid_interpolate

from toonbake import procedural
from toonbake.bake import _RUNTIME_BYTES, BakeSettings, bake, estimate_bytes, target_faces, texel_samples
from toonbake.conventions import texel_centers_uv
from toonbake.errors import BakeError, BudgetError, MeshError, OptionError
from toonbake.meshio import Mesh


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


def test_low_with_uvs_rasterised_on_a_thread_gives_the_same_result(relief):
    """A given low mesh with UVs is rasterised on a thread beside the upload
    (overlap); the maps, the tangent map's too, are those of rasterising it
    inline, and the thread is gone afterwards."""
    import threading

    low = bake(relief, settings=BakeSettings(size=32, faces=600, allow_misses=True)).low.mesh
    s = BakeSettings(size=32, allow_misses=True, maps=("normals", "tangent"))
    before = threading.active_count()
    inline = bake(relief, low=low, settings=BakeSettings(**{**s.__dict__, "overlap": False}))
    beside = bake(relief, low=low, settings=BakeSettings(**{**s.__dict__, "overlap": True}))
    for name in inline.maps:
        assert np.array_equal(inline.maps[name], beside.maps[name]), name
    assert inline.stats["texels"] == beside.stats["texels"]
    assert threading.active_count() == before


def test_face_targets_and_memory_budget():
    assert target_faces(100_000, BakeSettings()) == 5000
    assert target_faces(1_000_000, BakeSettings()) == 8000
    assert target_faces(2000, BakeSettings()) == 500
    assert target_faces(10_000, BakeSettings(ratio=0.1)) == 1000
    with pytest.raises(OptionError, match="faces"):
        target_faces(1000, BakeSettings(faces=1000))
    assert estimate_bytes(2048, 1, 10**6, 5 * 10**5) < 2 << 30
    with pytest.raises(BudgetError, match="--max-memory"):
        bake(procedural.icosphere(1), settings=BakeSettings(size=60000, max_memory=1 << 30))


def slab(height: float) -> Mesh:
    """A closed box [0, 1]^2 x [-height/2, height/2], flat-shaded: each face
    its own four vertices with its outward normal."""
    out = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            a, b = (axis + 1) % 3, (axis + 2) % 3
            corners = np.zeros((4, 3))
            corners[:, axis] = 1.0 if sign > 0 else 0.0
            corners[:, a] = [0, 1, 1, 0]
            corners[:, b] = [0, 0, 1, 1]
            quad = [[0, 1, 2], [0, 2, 3]] if sign > 0 else [[0, 2, 1], [0, 3, 2]]
            out.append((corners, quad, np.eye(3)[axis] * sign))
    v = np.concatenate([c for c, _, _ in out])
    v[:, 2] = (v[:, 2] - 0.5) * height
    return Mesh(
        vertices=v,
        faces=np.concatenate([np.array(q) + 4 * k for k, (_, q, _) in enumerate(out)]),
        normals=np.repeat([n for _, _, n in out], 4, axis=0),
    )


def tilted_quad(z0: float, z1: float, *, down: bool = False) -> Mesh:
    """A unit quad rising from z0 at x = 0 to z1 at x = 1, UVs = (x, y), facing
    +z (or -z, wound the other way)."""
    q = procedural.quad()
    v = q.vertices.copy()
    v[:, 2] = z0 + (z1 - z0) * v[:, 0]
    n = np.array([-(z1 - z0), 0.0, 1.0]) / np.hypot(z1 - z0, 1.0)
    if down:
        return q.replace(vertices=v, faces=q.faces[:, ::-1], normals=np.tile(-n, (4, 1)))
    return q.replace(vertices=v, normals=np.tile(n, (4, 1)))


@pytest.mark.parametrize("down", [False, True])
def test_a_thin_shell_bakes_each_sheet_onto_its_own_side(down):
    # A slab 0.02 thick, well within the search distance; each sheet's low quad
    # runs through it, nearer the other sheet over half the map: the nearest
    # hit there is the other sheet's back, which must be passed over.
    shell = slab(0.02)
    n = 64
    result = bake(shell, low=tilted_quad(-0.008, 0.008, down=down), settings=BakeSettings(size=n, max_distance=0.05))
    own = np.array([0.0, 0.0, -1.0 if down else 1.0])
    assert np.mean(decoded(result).reshape(-1, 3) @ own > 0.9999) > 0.999
    s = result.stats
    assert s["texels"]["backfacing"] == 0 and s["samples"]["missed"] == 0 and s["samples"]["wrong_side"] == 0
    assert s["rays"]["rejected"] >= n * n // 3
    assert s["rays"]["cast"] == 2 * n * n + s["rays"]["rejected"]  # each rejected ray cast once more


def test_a_cage_ray_passes_over_the_back_of_a_sheet():
    # From the cage down, the first sheet faces away (its back); the second faces the cage.
    back = procedural.quad(z=0.03)
    back = back.replace(faces=back.faces[:, ::-1], normals=-back.normals)
    front = procedural.quad(z=0.01)
    high = Mesh(
        vertices=np.concatenate([back.vertices, front.vertices]),
        faces=np.concatenate([back.faces, front.faces + 4]),
        normals=np.concatenate([back.normals, front.normals]),
    )
    low = procedural.quad()
    result = bake(
        high,
        low=low,
        cage=low.replace(vertices=low.vertices + [0, 0, 0.05]),
        settings=BakeSettings(size=8, max_distance=0.05),
    )
    assert np.allclose(decoded(result), [0, 0, 1], atol=1e-6)
    assert result.stats["rays"]["rejected"] == 64 and result.stats["rays"]["cast"] == 128


def test_only_wrong_side_hits_keep_the_nearest_and_are_counted():
    # Normals turned inwards: no hit is on the right side; nothing misses,
    # and every texel is counted as facing into the low surface.
    sphere = procedural.icosphere(4)
    inside = sphere.replace(normals=-sphere.normals)
    result = bake(inside, settings=BakeSettings(size=64, faces=500))
    s = result.stats
    assert s["samples"]["missed"] == 0
    assert s["samples"]["wrong_side"] == s["samples"]["total"]
    assert s["texels"]["backfacing"] == s["texels"]["covered"]


def revolve(profile: np.ndarray, segments: int) -> Mesh:
    """A closed surface of revolution about z of the (r, z) ``profile`` (P, 2),
    from pole to pole (r = 0 at both ends), with smooth outward normals."""
    from toonbake.geometry import vertex_normals

    r, z = profile[1:-1, 0], profile[1:-1, 1]
    a = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.outer(r, np.cos(a)), np.outer(r, np.sin(a)), np.repeat(z[:, None], segments, 1)], -1).reshape(
        -1, 3
    )
    v = np.concatenate([[[0, 0, profile[0, 1]]], ring, [[0, 0, profile[-1, 1]]]])
    j = np.arange(segments)
    jn = (j + 1) % segments
    faces = [np.stack([np.zeros(segments, int), 1 + jn, 1 + j], 1)]
    for i in range(len(r) - 1):
        a0, a1 = 1 + i * segments, 1 + (i + 1) * segments
        faces += [np.stack([a0 + j, a0 + jn, a1 + jn], 1), np.stack([a0 + j, a1 + jn, a1 + j], 1)]
    b = 1 + (len(r) - 1) * segments
    faces.append(np.stack([np.full(segments, len(v) - 1), b + j, b + jn], 1))
    f = np.concatenate(faces)
    return Mesh(vertices=v, faces=f, normals=vertex_normals(v, f))


def resample(points, n: int) -> np.ndarray:
    """(n, 2) points evenly spaced along the polyline ``points``."""
    p = np.asarray(points, float)
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    t = np.linspace(0, s[-1], n)
    return np.stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])], 1)


def folded_brim(thickness: float = 0.015) -> Mesh:
    """A unit sphere with a thin brim at the equator folded down over its
    lower half (an overhang, and a fold whose sheets face each other)."""
    lo = np.linspace(-np.pi / 2, np.arcsin(-thickness), 150)
    hi = np.linspace(0.0, np.pi / 2, 150)
    brim = [(1.25 - thickness, -thickness), (1.25 - thickness, -0.35), (1.25, -0.35), (1.25, 0.0)]
    p = resample([(np.cos(a), np.sin(a)) for a in lo] + brim + [(np.cos(a), np.sin(a)) for a in hi], 1200)
    p[[0, -1], 0] = 0
    return revolve(p, 128)


def mushroom() -> Mesh:
    """A stem under a cap whose thin rim curls down (an overhang)."""
    bottom = [(0.3 * s, 0.0) for s in np.linspace(0, 1, 10)[:-1]]
    side = [(0.3, z) for z in np.linspace(0, 0.8, 40)[:-1]]
    under = [(0.3 + 0.6 * s, 0.8 + 0.1 * np.sin(np.pi / 2 * s)) for s in np.linspace(0, 1, 60)[:-1]]
    rim = [(0.9 + 0.1 * np.sin(b), 1.05 - 0.15 * np.cos(b)) for b in np.linspace(-np.pi / 2, np.pi / 2, 40)[:-1]]
    top = [(np.cos(b), 1.05 + 0.5 * np.sin(b)) for b in np.linspace(0, np.pi / 2, 80)]
    p = np.array(bottom + side + under + rim + top)
    p[[0, -1], 0] = 0
    return revolve(p, 128)


def backfacing_texels(result) -> int:
    """Covered texels whose baked normal faces into the low surface, from the
    map and the low mesh alone (one sample per texel)."""
    from toonbake.bake import ray_normals

    low = result.low.mesh
    n = result.normals.shape[0]
    r = texel_samples(low, BakeSettings(size=n))
    chart = slice(0, r.chart_samples)
    low_n = np.einsum("nk,nkj->nj", r.bary[chart].astype(float), ray_normals(low)[low.faces[r.triangle[chart]]])
    baked = decoded(result).reshape(-1, 3)[r.texel[chart]]
    return int((np.einsum("ij,ij->i", baked, low_n) < 0).sum())


@pytest.mark.parametrize("make", [folded_brim, mushroom])
def test_folds_and_overhangs_bake_their_outer_side(make):
    result = bake(make(), settings=BakeSettings(size=256, faces=3000, allow_misses=True))
    s = result.stats
    assert s["texels"]["backfacing"] == backfacing_texels(result)
    # The nearest hit alone (the old rule) faces in on 1.2% (mushroom) and 1.5% (brim) of these texels.
    assert s["texels"]["backfacing"] < 0.001 * s["texels"]["covered"]
    assert s["rays"]["rejected"] > 0


# --- structure: the docstring examples, the stopwatch, the typed statistics -----------


def test_bake_module_docstring_examples_run():
    import doctest

    import toonbake.bake

    result = doctest.testmod(toonbake.bake, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 5  # bake() and BakeSettings have examples
    assert result.failed == 0


def test_stopwatch_sums_each_stage_in_the_order_stages_finish(monkeypatch):
    from toonbake import bake as bake_module

    clock = iter([0.0, 1.0, 3.0, 6.0, 10.0, 15.0, 28.0, 36.0])
    monkeypatch.setattr(bake_module.time, "perf_counter", lambda: next(clock))
    watch = bake_module.Stopwatch()
    with watch("outer"):  # 0 .. 28
        with watch("a"):  # 1 .. 3
            pass
        with watch("a"):  # 6 .. 10: summed
            pass
        with watch(None):  # from 15: not recorded
            pass
    watch.mark()  # 36
    watch.add("b", 0.5)
    assert watch.seconds == {"a": 6.0, "outer": 28.0, "b": 0.5}
    assert list(watch.seconds) == ["a", "outer", "b"]
    monkeypatch.setattr(bake_module.time, "perf_counter", lambda: 40.0)
    watch.lap("b")
    watch.update({"a": 1.0, "c": 2.0})
    assert watch.seconds == {"a": 7.0, "outer": 28.0, "b": 4.5, "c": 2.0}


def test_typed_statistics_are_the_report(relief):
    """``stats`` is ``statistics.to_dict()``: the report's sections, in the
    report's order, and counts that agree with the images."""
    r = bake(
        relief,
        low=procedural.quad(),
        settings=BakeSettings(size=16, max_distance=0.2, maps=("normals", "ao"), ao_rays=4),
    )
    assert r.stats == r.statistics.to_dict()
    assert list(r.stats) == [
        "faces",
        "vertices",
        "texels",
        "seam_rings",
        "samples",
        "rays",
        "distance",
        "atlas",
        "normals",
        "maps",
        "map_info",
        "ao",
    ]
    s = r.statistics
    assert s.texels.total == 256 and s.texels.covered == int((r.normals[..., 3] > 0).sum()) == 256
    assert s.samples.total == 256 and s.rays.cast == 2 * 256 + s.rays.rejected
    assert s.rays.missed == s.samples.missed == 0
    assert r.stats["ao"]["rays_cast"] == 4 * 256
    assert r.stats["map_info"] == r.map_info and s.maps == ("normals", "ao")


def test_progress_callbacks_old_and_new():
    # progress(stage) callbacks of old hear each stage once; those taking
    # done/total also hear the ray blocks advance, up to every sample.
    high = procedural.icosphere(3)
    low = procedural.icosphere(2)
    from toonbake.unwrap import unwrap

    uw = unwrap(low.vertices, low.faces, resolution=128, padding=2)
    low = Mesh(vertices=low.vertices[uw.source], faces=uw.faces, uvs=uw.uvs)
    old, new = [], []
    settings = BakeSettings(size=128, max_distance=0.2)
    first = bake(high, low=low, settings=settings, progress=lambda stage: old.append(stage))
    second = bake(
        high, low=low, settings=settings, progress=lambda stage, done=None, total=None: new.append((stage, done, total))
    )
    assert np.array_equal(first.normals, second.normals)
    assert "casting rays" in old and "padding" in old and len(set(old)) == len(old)
    assert [s for s, d, _ in new if d is None] == old
    counts = [(d, t) for s, d, t in new if s == "casting rays" and d is not None]
    assert counts and counts[-1][0] == counts[-1][1] > 0
    assert all(a[0] < b[0] for a, b in zip(counts, counts[1:]))


MEMORY_PROBE = """
import resource, sys
import numpy as np
from toonbake import procedural
from toonbake.bake import BakeSettings, bake, estimate_bytes
from toonbake.meshio import Mesh
from toonbake.unwrap import unwrap

s = procedural.icosphere(5)
n = s.vertices
high = Mesh(vertices=n * (1 + 0.02 * np.sin(20 * n[:, 0]) * np.sin(20 * n[:, 1]))[:, None], faces=s.faces)
l = procedural.icosphere(3)
uw = unwrap(l.vertices, l.faces, resolution=2048, padding=4)
low = Mesh(vertices=l.vertices[uw.source], faces=uw.faces, uvs=uw.uvs)
# numba's kernels compiled (on a cold cache: not measured) and loaded, as
# in any bake; big enough to run every stage (gutter fill, seams).
# overlap: the low mesh rasterised beside the upload, as for large high
# meshes (on a thread for this low mesh with UVs; a forked process's peak
# would be RUSAGE_CHILDREN's).
overlap = sys.platform.startswith("linux")
bake(high, low=low, settings=BakeSettings(size=256, overlap=overlap))
for size in (1024, 2048):  # increasing: ru_maxrss is the peak so far
    with open("/proc/self/statm") as f:
        base = int(f.read().split()[1]) * 4096
    bake(high, low=low, settings=BakeSettings(size=size, overlap=overlap))
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - base
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024 - base
    print(size, own, child, estimate_bytes(size, 1, len(high.faces), len(high.vertices)))
"""


def test_the_memory_estimate_bounds_the_measured_peak():
    # --max-memory refuses by estimate_bytes: it must not be below what a
    # default bake takes (the process's peak over its memory before the
    # bake, and the forked low-mesh process's), nor far above it.
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", MEMORY_PROBE], capture_output=True, text=True, check=True, timeout=600
    ).stdout
    rows = [list(map(int, line.split())) for line in out.split("\n") if line.strip()]
    assert [r[0] for r in rows] == [1024, 2048]
    for size, own, child, estimate in rows:
        assert own <= estimate and child <= estimate, (size, own, child, estimate)
        # An upper bound, not a refusal of bakes that fit: within 3x of the
        # peak but for the fixed allowance for runtime working memory (which
        # dominates at small sizes).
        assert estimate - _RUNTIME_BYTES < 3 * own, (size, own, estimate)
