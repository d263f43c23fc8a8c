import numpy as np
import pytest

from toonbake import procedural
from toonbake.raster import rasterize
from toonbake.simplify import decimate
from toonbake.unwrap import unwrap


def test_decimated_sphere_unwraps_into_the_map_without_overlap():
    s = procedural.icosphere(4)
    v, f = decimate(s.vertices, s.faces, 600)
    assert len(f) == 600
    size = 256
    uw = unwrap(v, f, resolution=size, padding=2)
    assert uw.faces.shape == f.shape
    assert np.array_equal(v[uw.source][uw.faces], v[f])  # same triangles, same order
    assert uw.uvs.min() >= 0 and uw.uvs.max() <= 1
    r = rasterize(uw.uvs[uw.faces], size, size)
    # Texel centres strictly inside two triangles: where charts overlap.
    # xatlas's charts can fold or touch by a hair (4 of 256^2 centres seen at
    # padding 2 here), so allow a trace, not a real overlap.
    count = np.zeros((size, size), int)
    for tri in uw.uvs[uw.faces] * size:
        x0, y0 = np.floor(tri.min(axis=0)).astype(int)
        x1, y1 = np.ceil(tri.max(axis=0)).astype(int)
        gx, gy = np.meshgrid(np.arange(x0, x1) + 0.5, np.arange(y0, y1) + 0.5)
        a, b, c = tri
        det = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        w1 = ((gx - a[0]) * (c[1] - a[1]) - (gy - a[1]) * (c[0] - a[0])) / det
        w2 = ((b[0] - a[0]) * (gy - a[1]) - (b[1] - a[1]) * (gx - a[0])) / det
        inside = (w1 > 1e-9) & (w2 > 1e-9) & (1 - w1 - w2 > 1e-9)
        count[gy[inside].astype(int), gx[inside].astype(int)] += 1
    assert (count > 1).sum() <= 1e-3 * (count > 0).sum()
    assert r.covered.mean() > 0.5
    # Texels are square: chart area in texels ~ 3D area * texels_per_unit^2.
    area3d = 0.5 * np.linalg.norm(np.cross(v[f][:, 1] - v[f][:, 0], v[f][:, 2] - v[f][:, 0]), axis=1)
    uvp = uw.uvs[uw.faces] * size
    e1, e2 = uvp[:, 1] - uvp[:, 0], uvp[:, 2] - uvp[:, 0]
    area_uv = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert abs(area_uv.sum() / (area3d.sum() * uw.texels_per_unit**2) - 1) < 0.05


def test_creases_become_seams():
    import trimesh

    b = trimesh.creation.box()
    uw = unwrap(np.asarray(b.vertices, float), np.asarray(b.faces, np.int64), resolution=128, padding=2)
    # A UV vertex never joins faces of two different cube sides.
    fn = np.round(np.cross(*(b.vertices[b.faces][:, 1:] - b.vertices[b.faces][:, :1]).transpose(1, 0, 2)), 6)
    side = {}
    for face, corners in enumerate(uw.faces):
        for c in corners:
            side.setdefault(c, set()).add(tuple(fn[face] / np.abs(fn[face]).max()))
    assert max(len(s) for s in side.values()) == 1


def test_chart_settings_parse_presets_and_costs():
    import pytest

    from toonbake.unwrap import CHART_PRESETS, chart_options

    assert chart_options("xatlas") == ({},)
    assert chart_options("grown") == CHART_PRESETS["grown"]
    # "fewer" tries the options of "grown" among others (so never more charts).
    assert set(map(str, chart_options("grown"))) < set(map(str, chart_options("fewer")))
    assert chart_options("5") == ({"max_cost": 5.0},) == chart_options(5)
    assert chart_options({"max_iterations": 2}) == ({"max_iterations": 2},)
    for bad in ("many", "0", "-1", "nan", "inf", 0):
        with pytest.raises(ValueError):
            chart_options(bad)


def test_every_chart_preset_keeps_creases_on_seams():
    """A larger chart cost must not let a chart run over a hard edge: the
    plate's rims and holes (90 deg) stay chart borders."""
    from toonbake.geometry import boundary_edges, crease_edges

    plate = procedural.holed_plate()
    v, f = plate.vertices, plate.faces
    crease = crease_edges(v, f, 60.0)
    assert crease.sum() > 100
    counts = {}
    for charts in ("xatlas", "grown", "fewer", "auto", 100.0):
        uw = unwrap(v, f, resolution=256, padding=2, charts=charts)
        seam = boundary_edges(uw.faces) & ~boundary_edges(uw.source[uw.faces])
        assert seam[crease].all(), charts
        counts[charts] = uw.charts
    assert counts[100.0] <= counts["xatlas"]
    assert counts["fewer"] <= counts["grown"]


def test_cli_charts_option(run, mesh_dir, tmp_path):
    """--charts reaches the unwrap (the report's chart count follows it), and
    a bad value is a usage error naming the option, with nothing written."""
    import json

    bad = tmp_path / "bad"
    r = run("bake", mesh_dir / "sphere.obj", "--faces", 600, "--size", 64, "--charts", "lots", "--out-dir", bad, "-q")
    assert r.code == 2
    assert r.err.count("\n") == 1 and r.err.startswith("toonbake: error:") and "--charts" in r.err
    assert not bad.exists() or not any(bad.iterdir())
    charts = {}
    for setting in ("xatlas", "1000"):
        out = tmp_path / setting
        r = run(
            "bake", mesh_dir / "sphere.obj", "--faces", 600, "--size", 64, "--charts", setting, "--out-dir", out, "-q"
        )
        assert r.code == 0, r.err
        charts[setting] = json.loads((out / "sphere.bake.json").read_text())["atlas"]["charts"]
    assert charts["1000"] < charts["xatlas"]


def _bumpy_sculpt(faces):
    """An organic sculpt: an icosphere with product-of-sines bumps (as
    bench/bench_charts.py), decimated as bake does."""
    s = procedural.icosphere(5)
    n = s.vertices
    bump = 0.02 * np.sin(20 * n[:, 0]) * np.sin(20 * n[:, 1]) * np.sin(20 * n[:, 2])
    return decimate(n * (1 + bump)[:, None], s.faces, faces)


def test_auto_merges_charts_into_half_without_overlap_or_stretch():
    """charts="auto" merges xatlas's charts: at most half as many on an
    organic sculpt, each merged chart flattened within the stretch bound,
    UVs in the map, no overlapping texels (bake's overlap check), and the
    same UVs twice."""
    from toonbake.bake import OVERLAP_SHARE
    from toonbake.unwrap import MERGE_STRETCH, stretch

    v, f = _bumpy_sculpt(1500)
    size = 256
    base = unwrap(v, f, resolution=size, padding=2, charts="xatlas")
    uw = unwrap(v, f, resolution=size, padding=2, charts="auto")
    assert uw.charts <= base.charts / 2
    assert np.array_equal(v[uw.source][uw.faces], v[f])
    assert uw.uvs.min() >= 0 and uw.uvs.max() <= 1
    r = rasterize(uw.uvs[uw.faces], size, size)
    assert r.overlap_texels <= OVERLAP_SHARE * r.covered.sum()
    # Coverage: fewer gutters, but large charts pack less tightly on a small
    # map (0.51 against xatlas's 0.54 measured here): within 0.05.
    assert r.covered.mean() >= rasterize(base.uvs[base.faces], size, size).covered.mean() - 0.05
    # Sander L2 stretch of the whole atlas stays near an isometry: every
    # merged chart is within MERGE_STRETCH, xatlas's own are ~1.0.
    l2, _ = stretch(v[uw.source], uw.uvs, uw.faces)
    assert l2 <= MERGE_STRETCH["auto"]
    again = unwrap(v, f, resolution=size, padding=2, charts="auto")
    assert np.array_equal(again.uvs, uw.uvs) and np.array_equal(again.faces, uw.faces)


def test_lscm_and_stretch_are_exact_on_a_plane_and_conformal_on_a_cap():
    from toonbake.unwrap import lscm, stretch

    # A flat grid unfolds isometrically: L2 = Linf = 1.
    x, y = np.meshgrid(np.arange(5.0), np.arange(4.0))
    p = np.stack([x.ravel(), y.ravel(), 0.3 * x.ravel()], axis=1)
    a = (np.arange(4)[None, :] + 5 * np.arange(3)[:, None]).ravel()
    f = np.concatenate([np.stack([a, a + 1, a + 6], 1), np.stack([a, a + 6, a + 5], 1)])
    uv = lscm(p, f)
    l2, linf = stretch(p, uv, f)
    assert abs(l2 - 1) < 1e-9 and abs(linf - 1) < 1e-9
    # A spherical cap is not developable: conformal (angles kept), so stretch
    # is area distortion only, > 1 but small for a 60 degree cap.
    s = procedural.icosphere(3)
    keep = s.vertices[s.faces].mean(axis=1)[:, 2] > 0.5
    used, local = np.unique(s.faces[keep], return_inverse=True)
    l2, _ = stretch(s.vertices[used], lscm(s.vertices[used], local.reshape(-1, 3)), local.reshape(-1, 3))
    assert 1.0 < l2 < 1.05


def _plane_in_squares(n: int):
    """A flat n x n grid of unit squares (two faces each) in z = 0, and a
    chart label per face: the 2 x 2 blocks of squares."""
    x, y = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0), indexing="ij")
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    f = np.concatenate([np.stack([a, a + n + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + 1], 1)])
    block = np.tile(((i // 2) * (n // 2) + j // 2).ravel(), 2)
    return v, f, block


def test_merge_charts_stops_at_max_charts_and_unfolds_a_plane_isometrically():
    """On a flat 8x8 grid cut into 16 square charts, merging stops at
    max_charts (every union of a plane unfolds), or runs to one chart; each
    merged chart is the plane itself (LSCM is exact on it: Sander L2 1)."""
    from toonbake.unwrap import merge_charts, stretch

    v, f, block = _plane_in_squares(8)
    # Each face its own UV triangle (the charts left unmerged keep these).
    uv_faces = np.arange(3 * len(f)).reshape(-1, 3)
    for compact in (False, True):
        for limit, expected in ((4, 4), (0, 1)):
            source, out, uv, count = merge_charts(
                v,
                f,
                block,
                f.reshape(-1),
                uv_faces,
                v[f.reshape(-1), :2],
                crease_angle=60.0,
                max_stretch=1.1,
                max_charts=limit,
                compact=compact,
            )
            assert count == expected
            assert np.array_equal(v[source][out], v[f])
            l2, _ = stretch(v[source], uv, out)
            assert abs(l2 - 1.0) < 1e-9


def test_merge_charts_leaves_faces_in_no_chart_as_they_are():
    """A face labelled -1 (in no chart: xatlas leaves out the faces it
    ignores) is never merged and keeps its UVs; the charts around it merge
    as they would without it."""
    from toonbake.unwrap import merge_charts

    v, f, block = _plane_in_squares(4)
    block[5] = -1
    uv_faces = np.arange(3 * len(f)).reshape(-1, 3)
    uv = v[f.reshape(-1), :2]
    source, out, merged_uv, count = merge_charts(
        v, f, block, f.reshape(-1), uv_faces, uv, crease_angle=60.0, max_stretch=1.1, max_charts=1
    )
    assert count == 1
    assert np.array_equal(v[source][out], v[f])
    assert np.array_equal(merged_uv[out[5]], uv[uv_faces[5]])


@pytest.mark.parametrize("charts", ["auto", "xatlas"])
def test_a_face_xatlas_ignores_is_unwrapped_with_the_rest(charts):
    """A sliver face (zero area in xatlas's float32 test, not in float64):
    xatlas puts it in no chart. The unwrap keeps every face, the UVs in the
    map; before, its chart label was uninitialised memory and merging asked
    for gigabytes (the bake's worker killed, out of memory)."""
    s = procedural.icosphere(3)
    v = np.vstack([s.vertices, s.vertices[[0]] * (1 + 1e-7)])
    f = np.vstack([s.faces, [[0, 1, len(v) - 1]]])
    uw = unwrap(v, f, resolution=256, padding=2, charts=charts)
    assert np.array_equal(v[uw.source][uw.faces], v[f])
    assert np.isfinite(uw.uvs).all() and uw.uvs.min() >= 0 and uw.uvs.max() <= 1
    assert uw.charts < 40


def test_touched_texels_are_the_squares_a_triangle_meets():
    """Conservative rasterisation over half-open texels [i, i+1) x [j,
    j+1): a texel-aligned square [1, 3] x [2, 4] meets texels 1-3 by 2-4
    (its far edges count); a thin sliver covers no texel centre but every
    texel it passes through."""
    from toonbake.packing import touched

    square = np.array([[[1.0, 2.0], [3.0, 2.0], [3.0, 4.0]], [[1.0, 2.0], [3.0, 4.0], [1.0, 4.0]]])
    mask = touched(square, (6, 6))
    expected = np.zeros((6, 6), dtype=bool)
    expected[1:4, 2:5] = True
    assert np.array_equal(mask, expected)
    # Clockwise winding is the same triangle.
    assert np.array_equal(touched(square[:, ::-1], (6, 6)), expected)
    sliver = np.array([[[0.2, 0.5], [5.8, 0.55], [5.8, 0.56]]])
    m = touched(sliver, (6, 2))
    assert m[:, 0].all() and not m[:, 1].any()


def test_touched_is_conservative_and_tight_on_random_triangles():
    """Every point of a triangle lies in a touched texel, and every touched
    texel's square (grown by a hair, for the samples' spacing) holds one."""
    from toonbake.packing import touched

    rng = np.random.default_rng(3)
    a, b = np.meshgrid(np.linspace(0, 1, 401), np.linspace(0, 1, 401))
    keep = a + b <= 1
    a, b = a[keep], b[keep]
    for _ in range(20):
        t = rng.uniform(0.5, 9.5, size=(1, 3, 2))
        mask = touched(t, (10, 10))
        p = t[0, 0] * (1 - a - b)[:, None] + t[0, 1] * a[:, None] + t[0, 2] * b[:, None]
        assert mask[np.floor(p[:, 0]).astype(int), np.floor(p[:, 1]).astype(int)].all()
        near = np.zeros_like(mask)
        for dx in (-0.03, 0.03):
            for dy in (-0.03, 0.03):
                q = np.clip(np.floor(p + [dx, dy]).astype(int), 0, 9)
                near[q[:, 0], q[:, 1]] = True
        assert not (mask & ~near).any()


def test_mask_spans_are_its_texels_column_by_column():
    """A mask's spans (column, first row, length) cover exactly its texels,
    column by column and upwards: an L of a 3-texel column and a 1-texel
    foot, with a hole splitting a column into two spans."""
    from toonbake.packing import _spans

    mask = np.zeros((3, 5), dtype=bool)
    mask[0, 0:3] = True
    mask[1, 0] = True
    mask[2, [0, 1, 3, 4]] = True
    assert _spans(mask).tolist() == [[0, 0, 3], [1, 0, 1], [2, 0, 2], [2, 3, 2]]
    rebuilt = np.zeros_like(mask)
    rng = np.random.default_rng(5)
    for _ in range(20):
        mask = rng.random(tuple(rng.integers(1, 30, 2))) < 0.5
        rebuilt = np.zeros_like(mask)
        for i, lo, n in _spans(mask):
            assert not rebuilt[i, lo : lo + n].any()
            rebuilt[i, lo : lo + n] = True
        assert np.array_equal(rebuilt, mask)


def test_min_area_angle_aligns_a_turned_rectangle():
    """The minimum-area rectangle of a turned 3 x 1 rectangle (and points
    inside it) is the rectangle itself: area 3 after turning back."""
    from toonbake.packing import min_area_angle, rotate

    rng = np.random.default_rng(0)
    box = np.concatenate([[[0, 0], [3, 0], [3, 1], [0, 1]], rng.uniform([0, 0], [3, 1], size=(30, 2))])
    for theta in (0.0, 0.3, 1.2, -2.0):
        p = rotate(box, theta) + [5.0, -2.0]
        q = rotate(p, min_area_angle(p))
        assert abs(np.ptp(q, axis=0).prod() - 3.0) < 1e-9


def _charts_for_packing():
    """Twelve charts of assorted sizes and shapes (L-shapes, strips,
    triangles), each its own vertices, at the surface's scale."""
    rng = np.random.default_rng(7)
    uv, faces = [], []
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 3], [0, 3], [1, 0], [0, 1]], dtype=np.float64)
    ell_faces = np.array([[0, 6, 7], [6, 3, 7], [6, 1, 2], [6, 2, 3], [7, 3, 4], [7, 4, 5]])
    strip = np.array([[0, 0], [4, 0], [4, 0.5], [0, 0.5]], dtype=np.float64)
    tri = np.array([[0, 0], [1, 0], [0.3, 0.8]])
    for k in range(12):
        shape, f = [(ell, ell_faces), (strip, np.array([[0, 1, 2], [0, 2, 3]])), (tri, np.array([[0, 1, 2]]))][k % 3]
        p = shape * rng.uniform(0.3, 1.5) + rng.uniform(-5, 5, size=2)
        faces.append(f + sum(len(u) for u in uv))
        uv.append(p)
    return np.concatenate(uv), np.concatenate(faces)


def test_pack_charts_keeps_charts_apart_inside_the_map_unmirrored_and_deterministic():
    """At the map's resolution the conservative texels of every chart,
    dilated by the padding, meet no other chart's; all UVs lie in [0, 1];
    each chart keeps its shape up to a turn (no mirror: signed areas keep
    their sign), one uniform scale and the slack axis's stretch; the
    coverage reported is the charts' area at that scale; reruns give the
    same bytes."""
    from scipy.ndimage import maximum_filter

    from toonbake.packing import chart_labels, pack_charts, touched

    uv, faces = _charts_for_packing()
    for resolution, padding in ((256, 2), (1024, 4)):
        packed = pack_charts(uv, faces, resolution=resolution, padding=padding)
        assert packed.uvs.min() >= 0 and packed.uvs.max() <= 1
        label = chart_labels(faces, len(uv))
        face_chart = label[faces[:, 0]]
        assert label.max() + 1 == 12
        claimed = np.zeros((resolution, resolution), dtype=bool)
        for c in range(12):
            mine = touched(packed.uvs[faces[face_chart == c]] * resolution, (resolution, resolution))
            assert not (mine & claimed).any()
            claimed |= maximum_filter(mine, size=2 * padding + 1, mode="constant")
        before, after = uv[faces], packed.uvs[faces]

        def signed(t):
            e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
            return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])

        assert np.array_equal(np.sign(signed(before)), np.sign(signed(after)))
        # Area ratios: one scale for all, times at most 1.2 (the slack axis).
        ratio = signed(after) / signed(before) * (resolution / packed.texels_per_unit) ** 2
        assert ratio.min() > 0.999 / 1.2 and ratio.max() < 1.2 * 1.001
        assert abs(packed.coverage - np.abs(signed(before)).sum() * (packed.texels_per_unit / resolution) ** 2) < 1e-12
        again = pack_charts(uv, faces, resolution=resolution, padding=padding)
        assert again.uvs.tobytes() == packed.uvs.tobytes()


def test_pack_charts_scales_u_and_v_apart_when_one_chart_spans_the_map(monkeypatch):
    """A strip as long as the map limits the scale along its own axis
    only: on the map's grid (1024, padding 4) the other axis is scaled
    further, at most max_stretch more, so allowing a stretch covers more
    of the map; either way the charts keep the gutter apart, stay in [0,
    1], and the forked rules give the serial UVs byte for byte."""
    from scipy.ndimage import maximum_filter

    import toonbake.packing as packing_module
    from toonbake.packing import chart_labels, pack_charts, touched

    strip = np.array([[0, 0], [12, 0], [12, 1], [0, 1]], dtype=np.float64)
    square = np.array([[0, 0], [1.5, 0], [1.5, 1.5], [0, 1.5]], dtype=np.float64)
    uv = [strip] + [square + [3 * k, 5] for k in range(16)]
    faces = np.concatenate([np.array([[0, 1, 2], [0, 2, 3]]) + 4 * k for k in range(len(uv))])
    uv = np.concatenate(uv)
    resolution, padding = 1024, 4
    packed = pack_charts(uv, faces, resolution=resolution, padding=padding, max_stretch=1.2)
    uniform = pack_charts(uv, faces, resolution=resolution, padding=padding, max_stretch=1.0)
    label = chart_labels(faces, len(uv))
    face_chart = label[faces[:, 0]]
    for p in (packed, uniform):
        assert p.uvs.min() >= 0 and p.uvs.max() <= 1
        claimed = np.zeros((resolution, resolution), dtype=bool)
        for c in range(len(np.unique(label))):
            mine = touched(p.uvs[faces[face_chart == c]] * resolution, (resolution, resolution))
            assert not (mine & claimed).any()
            claimed |= maximum_filter(mine, size=2 * padding + 1, mode="constant")
    # Texels per unit along each map axis, from the strip's turned box
    # (its sides are the chart's u or v, a quarter turn apart).
    box = np.ptp(packed.uvs[:4], axis=0) * resolution
    long_axis = int(np.argmax(box))
    along, across = box[long_axis] / 12, box[1 - long_axis] / 1
    assert 1.0 < across / along <= 1.2 + 1e-9
    assert abs(np.sqrt(along * across) - packed.texels_per_unit) < 1e-6 * packed.texels_per_unit
    # The strip reaches (nearly) across the map: its axis is the limit.
    assert box[long_axis] > resolution - 4 * padding
    assert packed.coverage > uniform.coverage
    box_u = np.ptp(uniform.uvs[:4], axis=0) * resolution
    assert abs(box_u.max() / 12 - box_u.min()) < 1e-6 * box_u.min()
    monkeypatch.setattr(packing_module, "PARALLEL", False)
    serial = pack_charts(uv, faces, resolution=resolution, padding=padding, max_stretch=1.2)
    assert serial.uvs.tobytes() == packed.uvs.tobytes()


def test_packing_variants_searched_in_forked_processes_give_the_same_uvs(monkeypatch):
    """Large meshes search the PACK_VARIANTS side by side in forked
    processes; the layout is the serial one, byte for byte."""
    import toonbake.unwrap as unwrap_module

    s = procedural.icosphere(3)
    v, f = s.vertices, s.faces
    monkeypatch.setattr(unwrap_module, "PARALLEL_PACK_FACES", 10**12)
    serial = unwrap(v, f, resolution=256, padding=2)
    monkeypatch.setattr(unwrap_module, "PARALLEL_PACK_FACES", 0)
    forked = unwrap(v, f, resolution=256, padding=2)
    for name in ("source", "faces", "uvs"):
        assert getattr(forked, name).tobytes() == getattr(serial, name).tobytes()
    assert (forked.texels_per_unit, forked.utilization, forked.charts) == (
        serial.texels_per_unit,
        serial.utilization,
        serial.charts,
    )


def test_auto_charts_segmented_merged_and_packed_in_forked_processes_give_the_same_uvs(monkeypatch):
    """charts="auto" segments and merges its option sets side by side and
    the packer runs its rules side by side (forked); the UVs are the serial
    ones, byte for byte, on a map small enough for the map-grid pass (512:
    EXACT_GRID) and on one above it."""
    import toonbake.packing as packing_module
    import toonbake.unwrap as unwrap_module

    v, f = _bumpy_sculpt(600)
    for size in (512, 1100):
        monkeypatch.setattr(unwrap_module, "PARALLEL_MERGE", False)
        monkeypatch.setattr(packing_module, "PARALLEL", False)
        serial = unwrap(v, f, resolution=size, padding=2, charts="auto")
        monkeypatch.setattr(unwrap_module, "PARALLEL_MERGE", True)
        monkeypatch.setattr(packing_module, "PARALLEL", True)
        forked = unwrap(v, f, resolution=size, padding=2, charts="auto")
        for name in ("source", "faces", "uvs"):
            assert getattr(forked, name).tobytes() == getattr(serial, name).tobytes()
        assert (forked.texels_per_unit, forked.utilization, forked.charts) == (
            serial.texels_per_unit,
            serial.utilization,
            serial.charts,
        )


def test_forked_chunks_keep_the_order_and_stop_when_closed():
    """forked_chunks yields forked_map's results in order; closed after
    the first (this process's own), it kills the children working on the
    rest (a minute's sleep each) instead of waiting for them."""
    import time

    from toonbake.forks import forked_chunks

    assert list(forked_chunks(lambda x: x + 1, list(range(5)))) == [1, 2, 3, 4, 5]
    results = forked_chunks(lambda x: time.sleep(60) if x else "first", [0, 1, 2, 3])
    t0 = time.perf_counter()
    assert next(results) == "first"
    results.close()
    assert time.perf_counter() - t0 < 20


def test_forked_map_keeps_the_order_raises_the_childs_error_and_redoes_a_dead_child():
    import os

    from toonbake.forks import forked_map

    parent = os.getpid()
    assert forked_map(lambda x: (x * x, os.getpid() == parent), [3, 4, 5]) == [(9, True), (16, False), (25, False)]

    from toonbake.errors import MeshError

    def raising_at_2(exc):
        def fn(x):
            if x == 2:
                raise exc
            return x

        return fn

    class Odd(Exception):
        def __init__(self, a, b):
            super().__init__(a)

    # The child's own exception comes back (a MeshError keeps its one-line
    # message for the CLI); one that cannot be pickled as a RuntimeError.
    with pytest.raises(ValueError, match="^no fit$"):
        forked_map(raising_at_2(ValueError("no fit")), [1, 2])
    with pytest.raises(MeshError, match="^low.obj: no faces$"):
        forked_map(raising_at_2(MeshError("low.obj: no faces")), [1, 2])
    with pytest.raises(RuntimeError, match="Odd: strange"):
        forked_map(raising_at_2(Odd("strange", 0)), [1, 2])

    def die(x):
        if os.getpid() != parent:
            os._exit(3)  # as an out-of-memory kill would end it
        return x + 1

    assert forked_map(die, [1, 2, 3]) == [2, 3, 4]


def test_auto_packs_unmerged_charts_as_xatlas_does():
    """A box's charts cannot merge (creases are seams): "auto" then packs
    them with xatlas's packer, so its layout is --charts xatlas's (six
    faces 3 x 2 rather than a staircase of squares that covers less)."""
    import trimesh

    box = trimesh.creation.box(extents=(2, 2, 2))
    v, f = np.asarray(box.vertices, float), np.asarray(box.faces, np.int64)
    auto = unwrap(v, f, resolution=64, padding=2, charts="auto")
    plain = unwrap(v, f, resolution=64, padding=2, charts="xatlas")
    assert auto.charts == plain.charts == 6
    assert np.array_equal(auto.uvs, plain.uvs) and np.array_equal(auto.faces, plain.faces)
