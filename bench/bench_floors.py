"""The bake against its floors (issue #10's targets), each floor measured in the same run.

    python bench/bench_floors.py [--high H --low L] [--auto-high H8] [--runs 3]

Floors are bare embreex: an ``EmbreeScene`` built from the same float32 /
int32 arrays, committed, and the bake's own rays (every ray the bake casts,
recorded in a separate run, re-casts past wrong-side hits included) cast
through ``EmbreeScene.run(..., output=1)`` in 64k-ray chunks on a pool of
the bake's threads, every array prepared outside the timing.

* ``--low`` case (the 328k-face bumpy sphere onto its 5000-face low mesh,
  2048^2, 1 sample; ``--high``/``--low``, else made here):
  (a) ray phase: raw rays seconds / the bake's ``seconds["rays"]``, target >= 0.9;
  (b) ``bake()`` (everything between loading and writing) / (raw upload +
      commit + raw rays), target <= 1.5.
* automatic path (``--auto-high``, default bench_bake.py's bumpy_sphere(8),
  1.3M faces, written as OBJ): (c) the whole process ``toonbake bake HIGH
  --faces 8000 --size 2048`` (wall time of the command, start-up, loading
  and writing included) / (raw upload + commit + raw rays of that mesh at
  that map's rays), target <= 3. With ``--bounds``, also that command
  with ``--charts xatlas`` and onto its own low mesh (``--low``), in the
  same runs against the same floors: what the path costs with the
  cheapest unwrap, and with no decimation or unwrap.

Runs alternate (bake, floor, bake, floor, ...) so both see the same load on
a shared machine; each ratio is the median of the per-run ratios, beside
the medians of the seconds themselves and of the bake's stages.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_bake import bumpy_sphere, compile_bytecode  # noqa: E402

from toonbake import rays as rays_module  # noqa: E402
from toonbake.bake import BakeSettings, bake  # noqa: E402
from toonbake.meshio import load_mesh, write_obj  # noqa: E402
from toonbake.rays import default_threads  # noqa: E402

_CHUNK = 1 << 16


def record_rays(high, low, settings):
    """Bake once with :meth:`RayScene.intersect` wrapped: every batch of
    rays it is given, as contiguous float32 arrays, and the bake's result."""
    batches = []
    original = rays_module.RayScene.intersect

    def recording(self, origins, directions, tfar):
        o = np.ascontiguousarray(origins, np.float32)
        t = np.full(len(o), tfar, np.float32) if np.ndim(tfar) == 0 else np.asarray(tfar, np.float32)
        batches.append((o.copy(), np.ascontiguousarray(directions, np.float32).copy(), t.copy()))
        return original(self, origins, directions, tfar)

    rays_module.RayScene.intersect = recording
    try:
        result = bake(high, low=low, settings=settings)
    finally:
        rays_module.RayScene.intersect = original
    chunks = []
    for o, d, t in batches:
        for a in range(0, len(o), _CHUNK):
            chunks.append((o[a : a + _CHUNK], d[a : a + _CHUNK], t[a : a + _CHUNK]))
    return chunks, result


def raw_floor(vertices32, faces32, chunks, threads):
    """Bare embreex: upload, commit, the recorded rays. Seconds of each."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    dists = [c[2].copy() for c in chunks]  # run() writes into dists: fresh copies, made untimed
    t0 = time.perf_counter()
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, vertices32, faces32)
    t1 = time.perf_counter()
    scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32), dists=np.zeros(1, np.float32))
    t2 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(lambda i: scene.run(chunks[i][0], chunks[i][1], dists=dists[i], output=1), range(len(chunks))))
    t3 = time.perf_counter()
    return {"upload": t1 - t0, "commit": t2 - t1, "rays": t3 - t2, "floor": t3 - t0}


def _median_dict(dicts):
    keys = sorted({k for d in dicts for k in d})
    return {k: round(statistics.median(d.get(k, 0.0) for d in dicts), 3) for k in keys}


def low_case(high_path, low_path, size, runs, threads):
    high, low = load_mesh(high_path), load_mesh(low_path)
    settings = BakeSettings(size=size, samples=1, threads=threads)
    chunks, result = record_rays(high, low, settings)
    cast = sum(len(c[0]) for c in chunks)
    assert cast == result.stats["rays"]["cast"], (cast, result.stats["rays"])
    v32 = np.ascontiguousarray(high.vertices, np.float32)
    f32 = np.ascontiguousarray(high.faces, np.int32)
    bakes, floors, stages = [], [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        r = bake(high, low=low, settings=settings)
        bakes.append(time.perf_counter() - t0)
        stages.append(r.seconds)
        floors.append(raw_floor(v32, f32, chunks, threads))
    rays_ratio = [f["rays"] / s["rays"] for f, s in zip(floors, stages)]
    bake_ratio = [b / f["floor"] for b, f in zip(bakes, floors)]
    return {
        "case": f"--low {len(high.faces)} -> {len(low.faces)} faces, {size}^2",
        "rays": cast,
        "bake_s": round(statistics.median(bakes), 3),
        "floor_s": _median_dict(floors),
        "stages_s": _median_dict(stages),
        "ray_phase_vs_raw": round(statistics.median(rays_ratio), 3),
        "bake_vs_floor": round(statistics.median(bake_ratio), 3),
        "runs": {"bake_s": [round(b, 3) for b in bakes], "rays_ratio": [round(x, 3) for x in rays_ratio]},
    }


def auto_case(high_path, faces, size, runs, threads, tmp, bounds=False):
    high = load_mesh(high_path)
    settings = BakeSettings(size=size, faces=faces, samples=1, threads=threads)
    chunks, result = record_rays(high, None, settings)
    assert sum(len(c[0]) for c in chunks) == result.stats["rays"]["cast"]
    v32 = np.ascontiguousarray(high.vertices, np.float32)
    f32 = np.ascontiguousarray(high.faces, np.int32)
    parts = automatic_parts(high, settings)
    del high, result
    command = [_toonbake(), "bake", high_path, "--size", str(size), "--out-dir", tmp, "--quiet"]
    if threads:
        command += ["--threads", str(threads)]
    given = os.path.join(tmp, "made-low.obj")
    variants = {"auto": ["--faces", str(faces), "--name", "auto"]}
    if bounds:
        # Lower bounds of the automatic path, in the same runs: xatlas's own
        # charts (one option set, nothing merged: the cheapest unwrap there
        # is), and no decimation or unwrap at all (the automatic path's own
        # low mesh given with --low, as made by the first run).
        variants["xatlas"] = variants["auto"][:2] + ["--charts", "xatlas", "--name", "xatlas"]
        variants["given"] = ["--low", given, "--name", "given"]
    wall, floors, stages = {k: [] for k in variants}, [], {k: [] for k in variants}
    for _ in range(runs):
        for key, extra in variants.items():
            t0 = time.perf_counter()
            subprocess.run(command + extra, check=True)
            wall[key].append(time.perf_counter() - t0)
            with open(os.path.join(tmp, f"{key}.bake.json")) as fh:
                stages[key].append(json.load(fh)["seconds"])
            if key == "auto" and bounds and not os.path.exists(given):
                os.replace(os.path.join(tmp, "auto.low.obj"), given)
        floors.append(raw_floor(v32, f32, chunks, threads))
    ratio = {k: [w / f["floor"] for w, f in zip(wall[k], floors)] for k in variants}

    def summary(key):
        return {
            "process_s": round(statistics.median(wall[key]), 3),
            "process_vs_floor": round(statistics.median(ratio[key]), 3),
            "stages_s": _median_dict(stages[key]),
        }

    out = {
        "case": f"automatic {len(f32)} -> {faces} faces, {size}^2, whole process",
        "rays": sum(len(c[0]) for c in chunks),
        "floor_s": _median_dict(floors),
        **summary("auto"),
        "automatic_s": parts,
        "runs": {"process_s": [round(w, 3) for w in wall["auto"]]},
    }
    if bounds:
        out["bounds"] = {k: summary(k) for k in ("xatlas", "given")}
    return out


def automatic_parts(high, settings):
    """Seconds of the automatic path's own steps, once each, in this
    process: decimation (welding included), the unwrap, and the unwrap with
    one packing variant instead of :data:`toonbake.unwrap.PACK_VARIANTS`'
    three (the difference is what the other two cost)."""
    from toonbake.bake import chart_gutter, target_faces
    from toonbake.simplify import decimate
    from toonbake.unwrap import unwrap

    t0 = time.perf_counter()
    vertices, faces = decimate(high.vertices, high.faces, target_faces(len(high.faces), settings))
    t1 = time.perf_counter()
    options = dict(
        resolution=settings.size,
        padding=chart_gutter(settings),
        crease_angle=settings.crease_angle,
        charts=settings.charts,
    )
    unwrap(vertices, faces, **options)
    t2 = time.perf_counter()
    unwrap(vertices, faces, pack_tries=1, **options)
    t3 = time.perf_counter()
    return {"decimate": round(t1 - t0, 3), "unwrap": round(t2 - t1, 3), "unwrap_one_packing": round(t3 - t2, 3)}


def _toonbake():
    exe = os.path.join(os.path.dirname(sys.executable), "toonbake")
    return exe if os.path.exists(exe) else "toonbake"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--high", help="the --low case's high mesh (default: bumpy_sphere(7), made here)")
    parser.add_argument("--low", help="its low mesh with UVs (default: made by an automatic bake of --high)")
    parser.add_argument("--auto-high", help="the automatic case's high mesh (default: bumpy_sphere(8) as OBJ)")
    parser.add_argument("--size", type=int, default=2048)
    parser.add_argument("--faces", type=int, default=8000, help="the automatic case's --faces")
    parser.add_argument("--runs", type=int, default=3, help="alternating runs per case (medians reported)")
    parser.add_argument("--threads", type=int, default=default_threads())
    parser.add_argument("--skip", choices=("low", "auto"), action="append", default=[])
    parser.add_argument(
        "--bounds",
        action="store_true",
        help="the automatic case also with --charts xatlas and with its own low mesh given (--low), in the same runs",
    )
    parser.add_argument("--json", help="also write the figures to this file")
    args = parser.parse_args()
    compile_bytecode()  # the automatic case times a whole process, as an installed package runs
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        if "low" not in args.skip:
            high, low = args.high, args.low
            if high is None:
                high = os.path.join(tmp, "s7.obj")
                write_obj(high, bumpy_sphere(7))
            if low is None:
                low = os.path.join(tmp, "s7.low.obj")
                made = bake(load_mesh(high), settings=BakeSettings(size=args.size, faces=5000))
                write_obj(low, made.low.mesh)
            results.append(low_case(high, low, args.size, args.runs, args.threads))
            print(json.dumps(results[-1]), flush=True)
        if "auto" not in args.skip:
            high = args.auto_high
            if high is None:
                high = os.path.join(tmp, "s8.obj")
                write_obj(high, bumpy_sphere(8))
            results.append(auto_case(high, args.faces, args.size, args.runs, args.threads, tmp, args.bounds))
            print(json.dumps(results[-1]), flush=True)
    print()
    print(f"{'floor':52} {'ratio':>7} {'target':>8}  seconds (median of {args.runs} alternating runs)")
    for r in results:
        f = r["floor_s"]
        if "bake_s" in r:
            print(
                f"{'(a) ray phase / raw embreex rays':52} {r['ray_phase_vs_raw']:7.3f} {'>= 0.9':>8}  "
                f"rays {r['stages_s']['rays']:.3f} vs raw {f['rays']:.3f} ({r['rays']} rays)"
            )
            print(
                f"{'(b) bake() / (upload + commit + raw rays), --low':52} {r['bake_vs_floor']:7.3f} {'<= 1.5':>8}  "
                f"bake {r['bake_s']:.3f} vs {f['floor']:.3f} (upload {f['upload']:.3f}, commit {f['commit']:.3f}, rays {f['rays']:.3f})"
            )
        else:
            print(
                f"{'(c) whole process / (upload + commit + raw rays), auto':52} {r['process_vs_floor']:7.3f} {'<= 3':>8}  "
                f"process {r['process_s']:.3f} vs {f['floor']:.3f} (upload {f['upload']:.3f}, commit {f['commit']:.3f}, rays {f['rays']:.3f})"
            )
        print(f"    stages: {json.dumps(r['stages_s'])}")
        if "automatic_s" in r:
            print(f"    automatic path's steps alone: {json.dumps(r['automatic_s'])}")
        for key, label in (
            ("xatlas", "the same with --charts xatlas"),
            ("given", "the same onto its own low mesh (--low)"),
        ):
            if key in r.get("bounds", {}):
                b = r["bounds"][key]
                print(f"    {label:48} {b['process_vs_floor']:7.3f} {'':>8}  process {b['process_s']:.3f}")
                print(f"        stages: {json.dumps(b['stages_s'])}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    sys.exit(main())
