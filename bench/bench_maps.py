"""Benchmark of the extra maps: each map's cost over a normals-only bake, and
the AO pass's throughput beside raw embreex occlusion in the same run.

    python bench/bench_maps.py [--quick] [--ao-rays K] [--repeat N]

For each case (bumpy icospheres as in bench/bench_bake.py) rounds of a
normals-only bake and a bake per extra map (``normals,M``), interleaved,
the best of ``--repeat`` rounds each: the extra time of the whole bake,
and of the map's own stages (its ``map_*`` seconds, the low mesh's
tangents or the high mesh's curvature, the maps' finishing, and the
growth of the padding stage), which is steadier when the machine is
shared. The target is < 20% for every map but ao. For ao, a fixed subset of the bake's own samples is
occluded twice on the same scene, threads and rays: through
:func:`toonbake.ao.occlusion` (direction generation included), and as bare
embreex ``run(query='OCCLUDED')`` calls on rays generated beforehand, on a
pool of the same size. Ratios are against the floor measured in the same
run, so they mean the same on any machine.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_bake import bumpy_sphere  # noqa: E402

from toonbake import ao as ao_module  # noqa: E402
from toonbake.bake import (  # noqa: E402
    _AO_OFFSET,
    _SIDE_STEP,
    BakeSettings,
    bake,
    high_corner_normals,
    hit_points,
    nearest_hits,
    ray_normals,
    sample_rays,
)
from toonbake.geometry import boundary_edges  # noqa: E402
from toonbake.raster import rasterize  # noqa: E402
from toonbake.rays import RayScene, default_threads  # noqa: E402

EXTRA = ("tangent", "curvature", "height", "position", "misses", "distance", "ao")


def timed(high, settings):
    t0 = time.perf_counter()
    result = bake(high, settings=settings)
    return time.perf_counter() - t0, result


#: Stages that only a map's own work fills (the rest is shared with the
#: normal map: the difference of whole bakes measures that part).
OWN_STAGES = ("tangents", "curvature", "maps")


def ao_floor(high, result, settings, samples, threads):
    """(pipeline s, raw s, rays) occluding the first ``samples`` hit samples."""
    low = result.low.mesh
    size = settings.size
    raster = rasterize(low.uvs[low.faces], size, size, samples=settings.samples, border=boundary_edges(low.faces))
    diagonal = float(np.linalg.norm(high.vertices.max(0) - high.vertices.min(0)))
    take = slice(0, min(samples, len(raster.texel)))
    scene = RayScene(high.vertices, high.faces, threads=threads)
    rays = sample_rays(
        low,
        ray_normals(low),
        raster.triangle[take],
        raster.bary[take],
        max_distance=result.stats["distance"]["max"],
        diagonal=diagonal,
    )
    hits = scene.intersect(rays.origins, rays.directions, rays.tfar)
    chosen = nearest_hits(
        rays, hits, scene, high_corner_normals(high, settings.crease_angle), step=_SIDE_STEP * diagonal
    )
    prim, u, v, normals = chosen.prim, chosen.u, chosen.v, chosen.normals
    hit = prim >= 0
    points, geometric = hit_points(high.vertices.astype(np.float32)[high.faces], prim[hit], u[hit], v[hit])
    ids = np.flatnonzero(hit)
    k = settings.ao_rays
    distance = settings.ao_distance_fraction * diagonal
    offset = _AO_OFFSET * diagonal
    t0 = time.perf_counter()
    ours = ao_module.occlusion(scene, points, normals, geometric, ids, rays=k, distance=distance, offset=offset)
    pipeline = time.perf_counter() - t0

    # The same rays, generated beforehand, through a bare embreex scene.
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    g = geometric * np.where(np.einsum("ij,ij->i", geometric, normals) < 0, -1.0, 1.0).astype(np.float32)[:, None]
    origins = np.repeat((points + np.float32(offset) * g).astype(np.float32), k, axis=0)
    dirs = ao_module.directions(normals, ids, ao_module.base_points(k)).reshape(
        -1, 3
    )  # the same function, outside the timing
    bare = rtcore_scene.EmbreeScene()
    TriangleMesh(bare, np.ascontiguousarray(high.vertices, np.float32), np.ascontiguousarray(high.faces, np.int32))
    bare.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32), dists=np.zeros(1, np.float32))
    chunk = 1 << 16
    chunks = [
        (origins[a : a + chunk], dirs[a : a + chunk], np.full(len(origins[a : a + chunk]), distance, np.float32))
        for a in range(0, len(origins), chunk)
    ]
    t0 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        raw_hits = list(pool.map(lambda c: bare.run(c[0], c[1], dists=c[2], query="OCCLUDED"), chunks))
    raw = time.perf_counter() - t0
    raw_ao = 1.0 - (np.concatenate(raw_hits) >= 0).reshape(-1, k).mean(axis=1)
    assert np.array_equal(raw_ao.astype(np.float32), ours), "the floor must cast the very same rays"
    return pipeline, raw, len(origins)


def run_case(name, high, size, faces, threads, repeat, ao_rays, ao_samples):
    """Rounds of: a normals-only bake and one bake per extra map, interleaved
    (so a change in the machine's load hits all alike); the best of each."""
    base = BakeSettings(size=size, faces=faces, threads=threads, ao_rays=ao_rays)
    configs = {"normals": base}
    configs.update({m: BakeSettings(**{**base.__dict__, "maps": ("normals", m)}) for m in EXTRA})
    best: dict[str, tuple] = {}
    for round_ in range(repeat):
        for key, settings in configs.items():
            if key == "ao" and round_ > 0:
                continue  # seconds of rays; once is enough
            t, r = timed(high, settings)
            if key not in best or t < best[key][0]:
                best[key] = (t, r)
    t_normals, r0 = best["normals"]
    row = {"case": name, "high_faces": len(high.faces), "size": size, "normals_s": round(t_normals, 3), "maps": {}}
    for m in EXTRA:
        t, r = best[m]
        own = sum(v for k, v in r.seconds.items() if k.startswith("map_") or k in OWN_STAGES)
        shared = r.seconds.get("padding", 0.0) - r0.seconds.get("padding", 0.0)
        entry = {
            "bake_s": round(t, 3),
            "extra_s": round(t - t_normals, 3),
            "extra_pct": round(100 * (t - t_normals) / t_normals, 1),
            "own_s": round(own + shared, 3),
            "own_pct": round(100 * (own + shared) / t_normals, 1),
            "stages_s": {
                k: round(v, 3) for k, v in r.seconds.items() if k.startswith("map_") or k in OWN_STAGES + ("padding",)
            },
        }
        if m == "ao":
            entry["ao_rays"] = r.stats["ao"]["rays_cast"]
            entry["ao_mrays_per_s"] = round(r.stats["ao"]["rays_cast"] / r.seconds["map_ao"] / 1e6, 3)
        row["maps"][m] = entry
    t_all, _ = timed(high, BakeSettings(**{**base.__dict__, "maps": ("normals",) + EXTRA}))
    row["all_maps_s"] = round(t_all, 3)
    pipeline, raw, n = ao_floor(high, r0, base, ao_samples, threads)
    row["ao_floor"] = {
        "rays": n,
        "pipeline_mrays_per_s": round(n / pipeline / 1e6, 3),
        "raw_mrays_per_s": round(n / raw / 1e6, 3),
        "pipeline_vs_raw": round(raw / pipeline, 3),
    }
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one small case (a smoke run)")
    parser.add_argument("--threads", type=int, default=min(2, default_threads()))
    parser.add_argument("--repeat", type=int, default=3, help="rounds; the best run of each bake counts")
    parser.add_argument("--ao-rays", type=int, default=64)
    parser.add_argument("--ao-samples", type=int, default=60_000, help="samples occluded for the AO floor")
    parser.add_argument("--json", help="also write the figures to this file")
    args = parser.parse_args()
    cases = (
        [("sphere-s5-512", 5, 512, 2000)]
        if args.quick
        else [("sphere-s7-1024", 7, 1024, 5000), ("sphere-s8-2048", 8, 2048, 8000)]
    )
    results = []
    meshes = {}
    for name, sub, size, faces in cases:
        meshes.setdefault(sub, bumpy_sphere(sub))
        r = run_case(name, meshes[sub], size, faces, args.threads, args.repeat, args.ao_rays, args.ao_samples)
        results.append(r)
        print(json.dumps(r), flush=True)
    print()
    for r in results:
        print(
            f"{r['case']}: {r['high_faces']} faces, {r['size']}^2, normals only {r['normals_s']:.2f} s, all maps {r['all_maps_s']:.2f} s"
        )
        print(f"  {'map':11} {'whole bake':>18} {'its own stages':>20}")
        for m, e in r["maps"].items():
            note = f"  AO {e['ao_mrays_per_s']:.2f} Mrays/s over {e['ao_rays']} rays" if m == "ao" else ""
            print(
                f"  +{m:10} {e['extra_s']:+8.3f} s {e['extra_pct']:+6.1f}%  {e['own_s']:+8.3f} s {e['own_pct']:+6.1f}%{note}"
            )
        f = r["ao_floor"]
        print(
            f"  AO pass vs raw embreex occlusion ({f['rays']} rays): {f['pipeline_mrays_per_s']:.2f} vs {f['raw_mrays_per_s']:.2f} Mrays/s = {f['pipeline_vs_raw']:.2f}"
        )
    print("targets: every map but ao < +20%; AO pass >= 0.85 of raw occlusion")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    sys.exit(main())
