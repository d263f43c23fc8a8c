"""Decimators compared: speed, Hausdorff distance to the high mesh, and the
normal error of a bake onto the decimated mesh.

    python bench/bench_decimate.py [--quick] [--size N]

For each mesh (the shared meshes, the 328k- and 1.3M-face bumpy spheres of
bench_bake.py) and each of :data:`toonbake.simplify.DECIMATORS` (where
installed), and for the large meshes fast-simplification in one pass
("fast-simplification 1", against toonbake's two stages):

* seconds to decimate (best of --repeat);
* Hausdorff distance both ways, as a fraction of the bounding-box
  diagonal: max (and mean) over area-uniform samples of each surface of
  the distance to the other surface (exact point-to-triangle distance over
  the triangles of the 32 nearest centroids);
* the bake: the decimated mesh unwrapped and baked (``bake(high,
  low=decimated)``, the automatic path's steps), and at each covered
  texel the angle between the baked normal and the high mesh's smooth
  normal at the point of the high surface closest to the texel's point on
  the low surface: mean and 99th percentile in degrees, and misses.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_bake import bumpy_sphere  # noqa: E402

from toonbake import geometry  # noqa: E402
from toonbake.bake import BakeSettings, bake  # noqa: E402
from toonbake.meshio import Mesh, load_mesh  # noqa: E402
from toonbake.raster import rasterize  # noqa: E402
from toonbake.simplify import decimate  # noqa: E402

SHARED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "meshes")


def surface_samples(mesh: Mesh, count: int, rng) -> np.ndarray:
    c = mesh.corners
    area = 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    face = rng.choice(len(c), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    b = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    return np.einsum("ij,ijk->ik", b, c[face])


def closest_points(points: np.ndarray, target: Mesh, k: int = 32, chunk: int = 20000):
    """(closest points (N, 3), triangle (N,), barycentrics (N, 3)) on
    ``target`` among the triangles of the k nearest centroids."""
    c = target.corners
    tree = cKDTree(c.mean(axis=1))
    best_p, best_t, best_b = [], [], []
    for a in range(0, len(points), chunk):
        p = points[a : a + chunk]
        _, cand = tree.query(p, k=min(k, len(c)))
        q, bary = _point_triangle(np.repeat(p, cand.shape[1], axis=0), c[cand.reshape(-1)])
        d = np.linalg.norm(q - np.repeat(p, cand.shape[1], axis=0), axis=1).reshape(len(p), -1)
        pick = d.argmin(axis=1)
        rows = np.arange(len(p)) * cand.shape[1] + pick
        best_p.append(q[rows])
        best_t.append(cand.reshape(-1)[rows])
        best_b.append(bary[rows])
    return np.concatenate(best_p), np.concatenate(best_t), np.concatenate(best_b)


def _point_triangle(p, tri):
    """Closest points on triangles (Ericson, Real-Time Collision Detection
    5.1.5), vectorised; with their barycentrics."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        bary = np.stack([1 - v - w, v, w], axis=1)
        # regions, later ones overriding (each is exclusive in exact arithmetic)
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    cases = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), lambda: np.stack([0 * t_bc, 1 - t_bc, t_bc], 1)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), lambda: np.stack([1 - t_ac, 0 * t_ac, t_ac], 1)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), lambda: np.stack([1 - t_ab, t_ab, 0 * t_ab], 1)),
        ((d6 >= 0) & (d5 <= d6), lambda: np.tile([0.0, 0, 1], (len(p), 1))),
        ((d3 >= 0) & (d4 <= d3), lambda: np.tile([0.0, 1, 0], (len(p), 1))),
        ((d1 <= 0) & (d2 <= 0), lambda: np.tile([1.0, 0, 0], (len(p), 1))),
    ]
    for mask, value in cases:
        if mask.any():
            bary[mask] = value()[mask]
    q = np.einsum("ij,ijk->ik", bary, tri)
    return q, bary


def hausdorff(high: Mesh, low: Mesh, count: int, rng):
    diag = np.linalg.norm(high.vertices.max(0) - high.vertices.min(0))
    hp = surface_samples(high, count, rng)
    lp = surface_samples(low, count, rng)
    d_hl = np.linalg.norm(closest_points(hp, low, k=64)[0] - hp, axis=1)
    d_lh = np.linalg.norm(closest_points(lp, high)[0] - lp, axis=1)
    return d_hl.max() / diag, d_lh.max() / diag, d_hl.mean() / diag, d_lh.mean() / diag


def bake_error(high: Mesh, low: Mesh, size: int):
    r = bake(high, low=low, settings=BakeSettings(size=size, padding=0))
    lm = r.low.mesh
    raster = rasterize(lm.uvs[lm.faces], size, size)
    first = np.unique(raster.texel, return_index=True)[1]  # one sample per texel
    texel, tri, bary = raster.texel[first], raster.triangle[first], raster.bary[first].astype(np.float64)
    p = np.einsum("ij,ijk->ik", bary, lm.corners[tri])
    baked = r.normals.reshape(-1, 4)[texel, :3].astype(np.float64) * 2 - 1
    baked /= np.linalg.norm(baked, axis=1, keepdims=True)
    normals = high.normals if high.normals is not None else geometry.vertex_normals(high.vertices, high.faces)
    _, t, b = closest_points(p, high)
    truth = np.einsum("ij,ijk->ik", b, normals[high.faces[t]])
    truth /= np.linalg.norm(truth, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", baked, truth), -1, 1)))
    return float(angle.mean()), float(np.percentile(angle, 99)), int(r.stats["samples"]["missed"])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two small meshes (a smoke run)")
    parser.add_argument("--size", type=int, default=1024, help="bake size")
    parser.add_argument("--samples", type=int, default=100000, help="surface samples per Hausdorff direction")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    cases = []
    names = (
        ["suzanne.obj", "spot.obj"]
        if args.quick
        else ["fandisk.obj", "homer.obj", "rocker-arm.obj", "spot.obj", "stanford-bunny.obj"]
    )
    for name in names:
        path = os.path.join(SHARED, name)
        if os.path.isfile(path):
            m = load_mesh(path)
            cases.append((name, m, max(200, len(m.faces) // 10)))
    cases.append(
        (
            "bumpy s5 (20k)" if args.quick else "bumpy s7 (328k)",
            bumpy_sphere(5 if args.quick else 7),
            2000 if args.quick else 5000,
        )
    )
    if not args.quick:
        cases.append(("bumpy s8 (1.3M)", bumpy_sphere(8), 8000))
    rows = []
    import toonbake.simplify as simplify

    two_stage = simplify.TWO_STAGE_FACES
    # fast-simplification as toonbake runs it (two stages on large meshes)
    # and in one pass, and meshoptimizer where it is installed.
    variants = [("fast-simplification", two_stage), ("fast-simplification", None)]
    try:
        import meshoptimizer  # noqa: F401

        variants.append(("meshoptimizer", two_stage))
    except ImportError:
        print("meshoptimizer is not installed: left out")
    for name, high, target in cases:
        for decimator, stages in variants:
            if stages is None and len(high.faces) < two_stage:
                continue  # one stage anyway
            simplify.TWO_STAGE_FACES = two_stage if stages is not None else 1 << 62
            rng = np.random.default_rng(0)
            seconds = float("inf")
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                v, f = decimate(high.vertices, high.faces, target, decimator=decimator)
                seconds = min(seconds, time.perf_counter() - t0)
            simplify.TWO_STAGE_FACES = two_stage
            decimator = decimator if stages is not None else decimator + " 1"
            low = Mesh(vertices=v, faces=f)
            h = hausdorff(high, low, args.samples, rng)
            e = bake_error(high, low, args.size)
            rows.append((name, len(high.faces), decimator, len(f), seconds, *h, *e))
            print(rows[-1], flush=True)
    print()
    print(
        f"{'mesh':18} {'faces':>8} {'decimator':20} {'low':>6} {'s':>6} {'H hi->lo':>9} {'H lo->hi':>9} {'mean hl':>8} {'mean lh':>8} {'deg mean':>8} {'deg p99':>8} {'missed':>6}"
    )
    for r in rows:
        print(
            f"{r[0]:18} {r[1]:8d} {r[2]:20} {r[3]:6d} {r[4]:6.3f} {r[5]:9.5f} {r[6]:9.5f} {r[7]:8.5f} {r[8]:8.5f} {r[9]:8.3f} {r[10]:8.3f} {r[11]:6d}"
        )
    print(
        f"H: Hausdorff distance / bounding-box diagonal ({args.samples} samples a side); deg: baked normal vs the high mesh's at the closest point, {args.size}^2"
    )


if __name__ == "__main__":
    main()
