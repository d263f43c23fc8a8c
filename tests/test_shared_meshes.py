"""Integration on the public meshes in ../shared/meshes (skipped without it).

Each bake is checked texel by texel on a subset against an independent
recomputation: a brute-force numpy ray/triangle test (Moller-Trumbore, float64)
against every high triangle, both sides of the low surface, the nearest hit
whose interpolated high normal faces out of the low surface (the nearest of
all where none does), the high normals interpolated there.
"""

import json

import numpy as np
import pytest
from conftest import angle_deg, shared_mesh

from toonbake.bake import BakeSettings, high_corner_normals, ray_normals, texel_samples
from toonbake.geometry import boundary_edges
from toonbake.imageio import read_image
from toonbake.meshio import load_mesh
from toonbake.raster import rasterize


def brute_force_normals(high, corner_n, origins, dirs, max_distance):
    tri = high.vertices[high.faces]
    p0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    out = np.full((len(origins), 3), np.nan)
    for i, (o, d) in enumerate(zip(origins, dirs)):
        ts, ns = [], []
        for sign in (1.0, -1.0):
            dd = sign * d
            h = np.cross(dd, e2)
            a = np.einsum("ij,ij->i", e1, h)
            ok = np.abs(a) > 1e-18
            f = np.where(ok, 1.0 / np.where(ok, a, 1.0), 0.0)
            s = o - p0
            u = f * np.einsum("ij,ij->i", s, h)
            q = np.cross(s, e1)
            v = f * (q @ dd)
            t = f * np.einsum("ij,ij->i", e2, q)
            k = np.flatnonzero(ok & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9) & (t >= 0) & (t <= max_distance))
            n = (
                (1 - u[k] - v[k])[:, None] * corner_n[k, 0]
                + u[k][:, None] * corner_n[k, 1]
                + v[k][:, None] * corner_n[k, 2]
            )
            ts.append(t[k])
            ns.append(n / np.linalg.norm(n, axis=1)[:, None])
        t, n = np.concatenate(ts), np.concatenate(ns)
        if len(t):
            # The nearest hit whose normal faces out of the low surface; the
            # nearest of all where none does.
            right = n @ d > 0
            pool = np.flatnonzero(right) if right.any() else np.arange(len(t))
            out[i] = n[pool[np.argmin(t[pool])]]
    return out


def check_against_brute_force(out, name, high, count=150):
    report = json.loads((out / f"{name}.bake.json").read_text())
    low = load_mesh(out / f"{name}.low.obj")
    size = report["options"]["size"]
    r = rasterize(low.uvs[low.faces], size, size, border=boundary_edges(low.faces))
    rng = np.random.default_rng(0)
    pick = rng.choice(len(r.texel), size=count, replace=False)
    b = r.bary[pick].astype(np.float64)
    f = low.faces[r.triangle[pick]]
    point = np.einsum("nk,nkj->nj", b, low.vertices[f])
    normal = np.einsum("nk,nkj->nj", b, ray_normals(low)[f])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    truth = brute_force_normals(high, high_corner_normals(high, 60.0), point, normal, report["distance"]["max"])
    baked = read_image(out / f"{name}.normals.exr").pixels.reshape(-1, 4)[r.texel[pick], :3] * 2 - 1
    found = ~np.isnan(truth[:, 0])
    assert found.mean() > 0.97
    err = angle_deg(baked[found], truth[found])
    # float32 rays against float64 truth; a sample on a triangle edge may pick
    # the neighbour, whose interpolated normal is the same there.
    assert np.median(err) < 0.05
    assert np.percentile(err, 95) < 0.5
    return report


@pytest.mark.slow
def test_bunny_open_scan(run, tmp_path):
    path = shared_mesh("stanford-bunny.obj")
    r = run("bake", path, "--faces", 3000, "--size", 512, "--out-dir", tmp_path, "-q")
    assert r.code == 0, r.err
    report = check_against_brute_force(tmp_path, "stanford-bunny", load_mesh(path))
    assert report["samples"]["missed"] / report["samples"]["total"] < 0.01
    assert report["faces"]["low"] == 3000
    # Texels filled across the holes' rims may face in (54 of 156k).
    assert report["texels"]["backfacing"] < 0.001 * report["texels"]["covered"]


@pytest.mark.slow
def test_homer_closed_character(run, tmp_path):
    path = shared_mesh("homer.obj")
    r = run("bake", path, "--faces", 3000, "--size", 512, "--out-dir", tmp_path)
    assert r.code == 0, r.err
    assert "warning" not in r.err
    report = check_against_brute_force(tmp_path, "homer", load_mesh(path))
    assert report["samples"]["missed"] == 0
    assert report["texels"]["backfacing"] < 0.001 * report["texels"]["covered"]


@pytest.mark.slow
def test_rocker_arm_genus_above_zero(run, tmp_path):
    path = shared_mesh("rocker-arm.obj")
    r = run("bake", path, "--faces", 2500, "--size", 384, "--out-dir", tmp_path, "-q")
    assert r.code == 0, r.err
    report = check_against_brute_force(tmp_path, "rocker-arm", load_mesh(path))
    assert report["samples"]["missed"] == 0


def test_fandisk_creases_stay_sharp(run, tmp_path):
    path = shared_mesh("fandisk.obj")
    r = run("bake", path, "--faces", 1500, "--size", 256, "--out-dir", tmp_path, "-q")
    assert r.code == 0, r.err
    check_against_brute_force(tmp_path, "fandisk", load_mesh(path), count=100)
    # A CAD part of flat and gently curved faces: most texels equal a face
    # normal of the high mesh (crease-split normals are not smeared).
    high = load_mesh(path)
    fn = np.cross(*(high.vertices[high.faces][:, 1:] - high.vertices[high.faces][:, :1]).transpose(1, 0, 2))
    fn /= np.linalg.norm(fn, axis=1)[:, None]
    img = read_image(tmp_path / "fandisk.normals.exr").pixels
    n = img[img[..., 3] > 0][:, :3] * 2 - 1
    n /= np.linalg.norm(n, axis=1)[:, None]
    best = np.max(n[::7] @ fn.T, axis=1)
    assert np.mean(best > np.cos(np.radians(2))) > 0.6


def test_spot_keeps_its_uvs_and_bakes_its_own_normals(run, tmp_path):
    path = shared_mesh("spot.obj")
    r = run("bake", path, "--low", path, "--size", 256, "--out-dir", tmp_path, "-q")
    assert r.code == 0, r.err
    spot = load_mesh(path)
    low = load_mesh(tmp_path / "spot.low.obj")
    assert np.array_equal(low.uvs, spot.uvs) and np.array_equal(low.vertices, spot.vertices)
    assert np.array_equal(low.faces, spot.faces)
    # High == low: every ray hits at distance ~0, so the map holds spot's own
    # interpolated normals at each texel's surface point.
    rs = texel_samples(spot, BakeSettings(size=256))
    chart = slice(0, rs.chart_samples)
    truth = np.einsum("nk,nkj->nj", rs.bary[chart].astype(float), high_corner_normals(spot, 60.0)[rs.triangle[chart]])
    baked = read_image(tmp_path / "spot.normals.exr").pixels.reshape(-1, 4)[rs.texel[chart], :3] * 2 - 1
    # Where UV charts touch, a texel's samples may come from either side.
    err = angle_deg(baked, truth)
    assert np.median(err) < 0.01 and np.percentile(err, 99) < 1.0
