"""Benchmark of `toonbake bake`, with the floor measured in the same run.

    python bench/bench_bake.py [--quick]

Cases (as the bake issue asks): a ~1.3M-face bumpy icosphere (subdivision 8)
baked to 2048^2, and a ~330k-face one (subdivision 7) to 1024^2 and 2048^2.
For each: seconds per stage, the ray phase's rays/s beside raw embreex
throughput on the *same rays* through a bare embreex scene on the same
threads, and the whole bake after loading beside (bare scene upload + raw
rays). Also the cost of loading the mesh from OBJ through trimesh.
Figures are ratios against the floor, so they mean the same on any machine.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from toonbake import procedural
from toonbake.bake import _BLOCK_SAMPLES, BakeSettings, bake, ray_normals, sample_rays
from toonbake.meshio import Mesh, load_mesh, write_obj
from toonbake.raster import rasterize
from toonbake.rays import default_threads


def bumpy_sphere(subdivisions: int) -> Mesh:
    s = procedural.icosphere(subdivisions)
    n = s.vertices
    bump = 0.02 * np.sin(20 * n[:, 0]) * np.sin(20 * n[:, 1]) * np.sin(20 * n[:, 2])
    return Mesh(vertices=n * (1 + bump)[:, None], faces=s.faces)


def compile_bytecode() -> None:
    """Byte-compile toonbake's modules, as ``pip install`` does for an
    installed package, before timing whole processes: an editable install
    run with PYTHONDONTWRITEBYTECODE=1 (this machine's shell) would compile
    every module from source in every process (0.3-0.4 s of a bake's
    start-up, measured), which no installed copy pays."""
    import compileall

    import toonbake
    import toonbake_cli

    for package in (toonbake, toonbake_cli):
        compileall.compile_dir(os.path.dirname(package.__file__), quiet=1)


def raw_floor(high: Mesh, rays_list, threads: int):
    """Bare embreex: upload, commit, and the same rays cast in 64k chunks on
    a thread pool, float32 arrays prepared outside the timing."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    v32 = np.ascontiguousarray(high.vertices, np.float32)
    f32 = np.ascontiguousarray(high.faces, np.int32)
    t0 = time.perf_counter()
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, v32, f32)
    upload = time.perf_counter() - t0
    t0 = time.perf_counter()
    scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32), dists=np.zeros(1, np.float32))
    commit = time.perf_counter() - t0
    chunks = []
    for rays in rays_list:
        o = np.ascontiguousarray(rays.origins, np.float32)
        d = np.ascontiguousarray(rays.directions, np.float32)
        t = np.ascontiguousarray(rays.tfar, np.float32)
        for a in range(0, len(o), 1 << 16):
            chunks.append((o[a : a + (1 << 16)], d[a : a + (1 << 16)], t[a : a + (1 << 16)].copy()))
    n = sum(len(c[0]) for c in chunks)
    t0 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(lambda c: scene.run(c[0], c[1], dists=c[2], output=1), chunks))
    cast = time.perf_counter() - t0
    return {"upload": upload, "commit": commit, "rays": cast, "count": n}


def run_case(name, high, size, faces, threads, tmp, repeat=1, low=None):
    settings = BakeSettings(size=size, faces=None if low is not None else faces, threads=threads)
    obj = os.path.join(tmp, f"{name}.obj")
    write_obj(obj, high)
    t0 = time.perf_counter()
    loaded = load_mesh(obj)
    load_seconds = time.perf_counter() - t0
    # Best of `repeat` runs for the bake and for the floor alike: on a shared
    # machine the minimum is the figure least disturbed by other work.
    bake_seconds, result = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = bake(loaded, low=low, settings=settings)
        seconds = time.perf_counter() - t0
        if seconds < bake_seconds:
            bake_seconds, result = seconds, r
    from toonbake.imageio import write_image

    t0 = time.perf_counter()
    write_image(os.path.join(tmp, f"{name}.exr"), result.normals, dtype="float")
    write_image(os.path.join(tmp, f"{name}.png"), result.normals, dtype="uint16")
    write_seconds = time.perf_counter() - t0

    low = result.low.mesh
    raster = rasterize(low.uvs[low.faces], size, size)
    diagonal = float(np.linalg.norm(loaded.vertices.max(0) - loaded.vertices.min(0)))
    normals = ray_normals(low)
    rays_list = [
        sample_rays(
            low,
            normals,
            raster.triangle[s : s + _BLOCK_SAMPLES],
            raster.bary[s : s + _BLOCK_SAMPLES],
            max_distance=result.stats["distance"]["max"],
            diagonal=diagonal,
        )
        for s in range(0, len(raster.texel), _BLOCK_SAMPLES)
    ]
    floor = min(
        (raw_floor(loaded, rays_list, threads) for _ in range(repeat)),
        key=lambda f: f["upload"] + f["commit"] + f["rays"],
    )
    # The floor casts each sample's first rays; the bake also casts again past wrong-side hits.
    cast = result.stats["rays"]["cast"]
    assert floor["count"] == result.stats["rays"]["per_sample"] * result.stats["samples"]["total"] <= cast
    sec = result.seconds
    floor_total = floor["upload"] + floor["commit"] + floor["rays"]
    return {
        "case": name,
        "high_faces": len(high.faces),
        "low_faces": result.stats["faces"]["low"],
        "size": size,
        "coverage": round(result.stats["atlas"]["coverage"], 4),
        "rays": floor["count"],
        "rays_rejected": result.stats["rays"]["rejected"],
        "load_obj_s": round(load_seconds, 3),
        "stages_s": {k: round(v, 3) for k, v in sec.items()},
        "bake_s": round(bake_seconds, 3),
        "write_s": round(write_seconds, 3),
        "raw_upload_s": round(floor["upload"] + floor["commit"], 3),
        "raw_rays_s": round(floor["rays"], 3),
        "mrays_per_s": round(cast / sec["rays"] / 1e6, 3),
        "raw_mrays_per_s": round(floor["count"] / floor["rays"] / 1e6, 3),
        "ray_phase_vs_raw": round(floor["rays"] / sec["rays"], 3),
        "bake_vs_floor": round(bake_seconds / floor_total, 3),
        "bake_and_write_vs_floor": round((bake_seconds + write_seconds) / floor_total, 3),
    }, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller meshes and maps (a smoke run)")
    parser.add_argument("--threads", type=int, default=min(2, default_threads()))
    parser.add_argument("--json", help="also write the figures to this file")
    parser.add_argument("--repeat", type=int, default=2, help="runs per case; the best is reported")
    args = parser.parse_args()
    if args.quick:
        cases = [("sphere-s5", 5, 512, 2000), ("s5 --low", 5, 512, None)]
    else:
        cases = [
            ("sphere-s8-2048", 8, 2048, 8000),
            ("sphere-s7-1024", 7, 1024, 5000),
            ("sphere-s7-2048", 7, 2048, 5000),
            ("s7-2048 --low", 7, 2048, None),
        ]
    results = []
    meshes = {}
    previous = None
    with tempfile.TemporaryDirectory() as tmp:
        for name, sub, size, faces in cases:
            if sub not in meshes:
                meshes[sub] = bumpy_sphere(sub)
            # The last case bakes onto the previous case's low mesh, as
            # `--low` does: the baker without simplification and unwrapping.
            low = previous.low.mesh if faces is None else None
            r, previous = run_case(name, meshes[sub], size, faces, args.threads, tmp, args.repeat, low)
            results.append(r)
            print(json.dumps(r), flush=True)
    print()
    print(
        f"{'case':18} {'faces':>9} {'size':>5} {'load':>6} {'bake':>6} {'write':>6} {'Mray/s':>7} {'raw':>7} {'rays/raw':>8} {'bake/floor':>10} {'+write':>7}"
    )
    for r in results:
        print(
            f"{r['case']:18} {r['high_faces']:9d} {r['size']:5d} {r['load_obj_s']:6.2f} {r['bake_s']:6.2f} {r['write_s']:6.2f} "
            f"{r['mrays_per_s']:7.2f} {r['raw_mrays_per_s']:7.2f} {r['ray_phase_vs_raw']:8.2f} {r['bake_vs_floor']:10.2f} {r['bake_and_write_vs_floor']:7.2f}"
        )
    print("targets: rays/raw >= 0.85; bake/floor <= 1.5 (floor = bare embreex upload + commit + the same rays)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    sys.exit(main())
