"""Seam-aware gutters (../docs/method.md, "On an atlas and at any map size"):
welded neighbours, unfolding, the seam raster and what the bake puts there."""

import json

import numpy as np
import pytest
from conftest import angle_deg, cli

from toonbake import geometry, procedural
from toonbake.bake import BakeSettings, bake
from toonbake.conventions import SEAM_RINGS_ATTRIBUTE, pixel_to_uv, seam_rings
from toonbake.raster import chart_labels, line_mask, rasterize, rasterize_seams


def split_square(gap: float = 0.25):
    """A flat unit square in z = 0 as two triangles with UV islands apart:
    triangle 0 keeps (x, y) / 2, triangle 1 is moved right by ``gap``."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    uv = v[:, :2] / 2 + 0.1
    uv[3:, 0] += gap
    return v, f, uv


def test_edge_neighbours_find_the_face_across_a_seam_on_the_welded_surface():
    v, f, _ = split_square()
    assert geometry.boundary_edges(f).all()  # UV-split: every edge is a border
    assert np.array_equal(geometry.edge_neighbours(v, f), [[-1, -1, 1], [0, -1, -1]])
    s = procedural.icosphere(2)
    across = geometry.edge_neighbours(s.vertices, s.faces)
    assert (across >= 0).all()
    # Each face is its neighbour's neighbour across the same edge.
    rows = np.repeat(np.arange(len(s.faces)), 3)
    back = across[across.reshape(-1)]
    assert (back == rows[:, None]).any(axis=1).all()


@pytest.mark.parametrize("fold_deg", [0.0, 90.0, 150.0])
def test_unfolding_rotates_the_neighbour_into_the_chart_about_the_shared_edge(fold_deg):
    v, f, uv = split_square()
    # Fold triangle 1 about the diagonal: its far corner (0, 1, 0) keeps its
    # distance sqrt(1/2) from the diagonal, so unfolded it lands where the
    # flat square's corner maps in triangle 0's chart: (0, 1) / 2 + 0.1.
    a = np.radians(fold_deg)
    mid, d = np.array([0.5, 0.5, 0.0]), np.array([-0.5, 0.5, 0.0])
    v[5] = mid + np.cos(a) * d + np.sin(a) * np.array([0, 0, np.linalg.norm(d)])
    out, corners, ok = geometry.unfold_across(v, f, uv[f[[0]]], np.array([0]), np.array([2]), np.array([1]))
    assert ok.all()
    assert np.allclose(out[0], [[0.6, 0.6], [0.1, 0.1], [0.1, 0.6]], atol=1e-12)
    assert np.array_equal(corners[0], [1, 0, 2])  # (1,1,0), (0,0,0), the far corner


def test_unfolding_uses_the_charts_own_stretch():
    v, f, uv = split_square()
    uv[:3, 1] = 0.1 + (uv[:3, 1] - 0.1) * 3  # triangle 0's chart stretched 3x in v
    out, _, _ = geometry.unfold_across(v, f, uv[f[[0]]], np.array([0]), np.array([2]), np.array([1]))
    assert np.allclose(out[0, 2], [0.1, 0.1 + 1.5], atol=1e-12)


def test_seam_samples_lie_on_the_surface_continued_across_the_border():
    v, f, uv = split_square()
    n = 64
    r = rasterize(uv[f], n, n, border=geometry.boundary_edges(f))
    rings = 3
    seams = rasterize_seams(v, f, uv, r, rings=rings)
    covered = r.covered.reshape(-1)[seams.texel]
    assert (~covered).sum() > 0
    # Every gutter sample is within the ring of a chart texel; chart texels
    # get samples only where the chart leaves their centre out (one sample).
    assert seams.ring.reshape(-1)[seams.texel[~covered]].all()
    assert not (r.sample_id[np.isin(r.texel, seams.texel[covered])] >= 0).any()
    point = np.einsum("nk,nkj->nj", seams.bary.astype(float), v[f[seams.triangle]])
    # The texel centre in the UV of the chart the texel belongs to, mapped to
    # 3D by that chart's (flat, isometric) parameterisation: x, y = (uv - offset) * 2.
    centre = pixel_to_uv(np.stack([seams.texel % n + 0.5, seams.texel // n + 0.5], axis=1), n, n)
    chart_of_texel = np.where(seams.triangle == 1, 0, 1)  # the neighbour is the other chart's triangle
    offset = np.where(chart_of_texel[:, None] == 0, [0.1, 0.1], [0.1 + 0.25, 0.1])
    expected = (centre - offset) * 2
    err = np.linalg.norm(point[:, :2] - expected, axis=1)
    texel = 2.0 / n  # one texel in mesh units
    assert np.median(err) < 1e-6  # float32 barycentrics
    assert err.max() <= 0.75 * texel  # conservative samples sit at most a half-diagonal away
    assert np.allclose(point[:, 2], 0)


def test_seam_texels_of_neighbouring_charts_never_mix():
    v, f, uv = split_square(gap=0.03)  # about two texels apart on a 64 map
    r = rasterize(uv[f], 64, 64, border=geometry.boundary_edges(f))
    seams = rasterize_seams(v, f, uv, r, rings=3)
    labels = chart_labels(f)
    assert np.array_equal(labels, [0, 1])
    # A texel holds one sample (samples=1) and only one chart's continuation.
    assert len(np.unique(seams.texel)) == len(seams.texel)


@pytest.fixture(scope="module")
def box_bake():
    high = procedural.relief_box(32)
    return high, bake(high, settings=BakeSettings(size=256, faces=900))


def test_a_crease_continues_with_the_other_faces_normal(box_bake):
    _, result = box_bake
    seam = np.zeros(256 * 256, bool)
    n = result.normals[..., :3].reshape(-1, 3) * 2 - 1
    covered = result.normals[..., 3].reshape(-1) > 0
    stats = result.stats
    assert stats["texels"]["seam"] > 0 and stats["seam_rings"] == seam_rings(256) == 2
    from scipy import ndimage

    # Seam texels next to a chart, and the chart texel nearest each.
    ring = ndimage.maximum_filter(covered.reshape(256, 256), size=3, mode="constant").reshape(-1) & ~covered
    _, (ri, ci) = ndimage.distance_transform_edt(~covered.reshape(256, 256), return_indices=True)
    nearest = (ri * 256 + ci).reshape(-1)
    axis_seam = np.argmax(np.abs(n), axis=1)
    # Each chart's face: the axis most of its texels face along.
    labels, count = ndimage.label(covered.reshape(256, 256), np.ones((3, 3)))
    labels = labels.reshape(-1)
    dominant = np.array([np.bincount(axis_seam[labels == k], minlength=3).argmax() for k in range(count + 1)])
    axis_chart = dominant[labels[nearest]]
    # Every chart border of a box is one of its edges (the charts are its
    # faces, split at the creases): across it lies another face, whose axis
    # differs, not a copy of the chart's own texel (what plain padding held).
    texels = np.flatnonzero(ring)
    other = axis_seam[texels] != axis_chart[texels]
    assert other.mean() > 0.95
    seam[texels] = True
    # And with plain padding it would be a copy:
    plain = bake(box_bake[0], settings=BakeSettings(size=256, faces=900, seam_rings=0))
    assert plain.stats["texels"]["seam"] == 0
    pn = plain.normals[..., :3].reshape(-1, 3) * 2 - 1
    pc = plain.normals[..., 3].reshape(-1) > 0
    _, (pi, pj) = ndimage.distance_transform_edt(~pc.reshape(256, 256), return_indices=True)
    pring = np.flatnonzero(ndimage.maximum_filter(pc.reshape(256, 256), size=3, mode="constant").reshape(-1) & ~pc)
    assert angle_deg(pn[pring], pn[(pi * 256 + pj).reshape(-1)[pring]]).max() < 1e-3


def second_differences(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|T - (2 X - Y)| for three texels in a row or column: Y and X in a
    chart, T the gutter texel next to X (a seam), and the same over four
    chart texels (inside). Linear extrapolation: small on a smooth surface."""
    e = normals[..., :3].astype(np.float64)
    cov = normals[..., 3] > 0
    seam, inside = [], []
    for axis in (0, 1):
        for sign in (1, -1):
            shift = lambda a, k: np.roll(a, -sign * k, axis=axis)
            res = np.linalg.norm(shift(e, 2) - (2 * shift(e, 1) - e), axis=-1)
            seam.append(res[cov & shift(cov, 1) & ~shift(cov, 2)])
            inside.append(res[cov & shift(cov, 1) & shift(cov, 2) & shift(cov, 3) & np.roll(cov, sign, axis=axis)])
    return np.concatenate(seam), np.concatenate(inside)


def test_a_smooth_seam_continues_as_smoothly_as_the_chart_inside():
    high = procedural.icosphere(5)
    seam, inside = second_differences(bake(high, settings=BakeSettings(size=256, faces=1500)).normals)
    plain, _ = second_differences(bake(high, settings=BakeSettings(size=256, faces=1500, seam_rings=0)).normals)
    # Across a seam the gutter extrapolates the chart linearly as well as the
    # chart's own texels do (measured: 1.8e-4 vs 2.0e-4); plain padding
    # repeats the border texel, a first-order kink (7e-3).
    assert np.median(seam) < 1.5 * np.median(inside)
    assert np.median(plain) > 10 * np.median(seam)


def test_the_lines_map_draws_the_low_meshs_hard_edges_only(box_bake):
    _, result = box_bake
    low = result.low.mesh
    r = bake(procedural.relief_box(32), low=low, settings=BakeSettings(size=256, maps=("normals", "lines")))
    lines = r.maps["lines"][..., 0]
    assert r.map_info["lines"]["edges"] >= 12  # a box has 12 hard edges, decimated into pieces
    # Texels whose centre lies on a crease edge's UV image are fully drawn.
    crease = geometry.crease_edges(low.vertices, low.faces, 60.0)
    face, edge = np.nonzero(crease)
    corners = low.uvs[low.faces]
    t = np.linspace(0.05, 0.95, 25)
    a, b = corners[face, edge], corners[face, (edge + 1) % 3]
    pts = a[:, None] + t[None, :, None] * (b - a)[:, None]
    ij = np.floor(np.stack([pts[..., 0] * 256, (1 - pts[..., 1]) * 256], axis=-1)).astype(int).reshape(-1, 2)
    assert (lines[ij[:, 1], ij[:, 0]] > 0.5).mean() > 0.99
    # Far from every edge nothing is drawn.
    assert (lines > 0).mean() < 0.2
    sphere = procedural.icosphere(4)
    s = bake(sphere, settings=BakeSettings(size=128, faces=800, maps=("normals", "lines")))
    assert s.maps["lines"].max() == 0.0


def test_line_mask_is_an_anti_aliased_band_of_the_given_width():
    v = 0.4
    seg = np.array([[[0.0, v], [1.0, v]]])  # a horizontal line at pixel y = 64 (1 - v) = 38.4
    m = line_mask(seg, 64, 64, line_width=2.0)
    d = np.abs(np.arange(64) + 0.5 - 64 * (1 - v))
    assert np.allclose(m[:, 20], np.clip(1.5 - d, 0, 1), atol=1e-6)
    assert np.array_equal(m, np.repeat(m[:, 20:21], 64, axis=1))


def test_the_cli_records_the_rings_in_the_header_and_the_report(tmp_path):
    from toonbake.imageio import read_image
    from toonbake.meshio import write_obj

    write_obj(tmp_path / "box.obj", procedural.relief_box(16))
    cli("bake", tmp_path / "box.obj", "--size", "128", "--faces", "600", "--out-dir", tmp_path, "--quiet")
    report = json.loads((tmp_path / "box.bake.json").read_text())
    assert report["seam_rings"] == 2 and report["texels"]["seam"] > 0
    for ext in ("exr", "png"):
        assert read_image(tmp_path / f"box.normals.{ext}").attributes[SEAM_RINGS_ATTRIBUTE] in ("2", 2)
    cli(
        "bake",
        tmp_path / "box.obj",
        "--size",
        "128",
        "--faces",
        "600",
        "--seam-rings",
        "0",
        "--name",
        "plain",
        "--out-dir",
        tmp_path,
        "--quiet",
    )
    report = json.loads((tmp_path / "plain.bake.json").read_text())
    assert report["seam_rings"] == 0 and report["texels"]["seam"] == 0


def test_unreached_ring_texels_take_their_own_charts_nearest_texel():
    """A ring texel no seam sample reaches (the tip of a texel-thin chart)
    is padded from its own chart, never from a neighbour's ring across a
    narrow gutter, which the stencil would read as that chart's surface and
    draw a speck of line at. Here on the ring of a 128^2 sphere atlas
    (where `--charts auto` packs thin charts' tips close to their
    neighbours): every target's source is its chart's, and no texel of that
    chart (covered, or a reached ring texel) is nearer."""
    from toonbake.conventions import ring_owners
    from toonbake.raster import own_chart_fill
    from toonbake.unwrap import unwrap

    s = procedural.icosphere(4)
    uw = unwrap(s.vertices, s.faces, resolution=128, padding=2, charts="auto")
    v, f, uv = s.vertices[uw.source], uw.faces, uw.uvs
    r = rasterize(uv[f], 128, 128, border=geometry.boundary_edges(f))
    seams = rasterize_seams(v, f, uv, r, rings=2)
    targets, sources = seams.own_fill
    assert len(targets) > 0 and np.array_equal(np.unique(targets), targets)
    # Chart of every chart texel (+1) and owner of every ring texel, recomputed.
    label = np.zeros(128 * 128, np.int64)
    label[r.texel] = chart_labels(f)[r.triangle] + 1
    owner = ring_owners(label.reshape(128, 128), seams.ring).reshape(-1) - 1
    reached = np.zeros(128 * 128, bool)
    reached[seams.texel] = True
    assert not reached[targets].any() and seams.ring.reshape(-1)[targets].all()
    own = owner[targets]
    assert np.all(own >= 0)
    of = np.where(label > 0, label - 1, np.where(seams.ring.reshape(-1) & reached, owner, -1))
    assert np.array_equal(of[sources], own)
    for t, s_, o in zip(targets, sources, own):
        candidates = np.flatnonzero(of == o)
        d2 = (candidates // 128 - t // 128) ** 2 + (candidates % 128 - t % 128) ** 2
        assert (s_ // 128 - t // 128) ** 2 + (s_ % 128 - t % 128) ** 2 == d2.min()
    # Direct: the one texel between two charts' rings, as near to both.
    ring = np.array([[False, True, True, True, False]])
    got = own_chart_fill(
        ring, np.array([[-1, 0, 0, 1, -1]], np.int32), np.array([[1, 0, 0, 0, 2]], np.int32), np.array([1, 3]), 2
    )
    assert [a.tolist() for a in got] == [[2], [1]]  # texel 2 (chart 0, unreached) from texel 1, not 3


def test_fill_pairs_pads_own_fill_targets_from_their_own_chart():
    """bake.fill_pairs with ``own``: the listed gutter texels take the given
    source (when it is known) instead of their nearest known texel; others
    are unchanged."""
    from toonbake.bake import fill_pairs

    known = np.zeros((1, 7), bool)
    known[0, [0, 3]] = True  # texel 0 one chart's, texel 3 a neighbour's ring
    hit = known.copy()
    missed = np.zeros_like(known)
    base = dict(zip(*(a.tolist() for a in fill_pairs(hit, known, missed, 3)[:2])))
    assert base[2] == 3
    got = fill_pairs(hit, known, missed, 3, own=(np.array([2, 4]), np.array([0, 6])))
    pairs = dict(zip(got[0].tolist(), got[1].tolist()))
    assert pairs[2] == 0  # its own chart's, though texel 3 is nearer
    assert pairs[4] == 3  # texel 6 is no known texel: the nearest stays
    assert pairs[1] == base[1] and pairs[5] == base[5]
