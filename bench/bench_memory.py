"""Peak memory of the bake beside `--max-memory`'s estimate.

    python bench/bench_memory.py [--sizes 1024,2048,4096,8192] [--faces 5000] [--pair HIGH LOW]

The bumpy pair of bench/bench_bake.py (a ~330k-face bumpy icosphere, its
own decimated and unwrapped low mesh, as `--low` bakes it), or the meshes
of `--pair`, one fresh process per map size: the process's peak RSS
(ru_maxrss) over its RSS before the bake, the forked low-mesh process's,
and the whole job's: the largest sum, sampled every 20 ms, of both
processes' proportional set sizes (shared pages counted once) and the
shared memory the low-mesh process hands its result back in, over the
same baseline; the estimate (toonbake.bake.estimate_bytes) and the bake's
seconds. The estimate must be at least every one of these peaks.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

PROBE = """
import json, resource, sys, time
from toonbake.bake import BakeSettings, bake, estimate_bytes
from toonbake.meshio import load_mesh
high, low, size, budget = load_mesh(sys.argv[1]), load_mesh(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
with open("/proc/self/statm") as f:
    base = int(f.read().split()[1]) * 4096
t0 = time.perf_counter()
r = bake(high, low=low, settings=BakeSettings(size=size, **({"max_memory": int(budget * 2**30)} if budget else {})))
seconds = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
print(json.dumps(dict(size=size, base=base, peak=peak, own=peak - base, child=child - base, seconds=seconds,
                      estimate=estimate_bytes(size, 1, len(high.faces), len(high.vertices)), stages=r.seconds)))
"""


def _kb(path: str, key: str) -> int:
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _tree(pid: int) -> list:
    todo, seen = [pid], []
    while todo:
        p = todo.pop()
        seen.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    todo += [int(x) for x in f.read().split()]
        except OSError:
            pass
    return seen


def job_peak(proc: subprocess.Popen, every: float = 0.02) -> list:
    """Sample the process tree of ``proc`` until it ends: [peak of PSS sum + Shmem growth]."""
    shm0 = _kb("/proc/meminfo", "Shmem:")
    peak = [0]

    def run():
        while proc.poll() is None:
            pss = sum(_kb(f"/proc/{p}/smaps_rollup", "Pss:") for p in _tree(proc.pid))
            peak[0] = max(peak[0], pss + max(0, _kb("/proc/meminfo", "Shmem:") - shm0))
            time.sleep(every)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return peak, thread


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1024,2048,4096,8192")
    parser.add_argument("--faces", type=int, default=5000, help="faces of the low mesh")
    parser.add_argument("--subdivisions", type=int, default=7, help="of the bumpy icosphere (7: 328k faces)")
    parser.add_argument("--pair", nargs=2, metavar=("HIGH", "LOW"), help="bake these meshes (LOW with UVs) instead")
    parser.add_argument(
        "--max-memory-gib", type=float, default=0, help="--max-memory for the bakes [default: the bake's]"
    )
    args = parser.parse_args()
    sys.path.insert(0, os.path.dirname(__file__))
    from bench_bake import bumpy_sphere

    from toonbake.bake import BakeSettings, bake
    from toonbake.meshio import write_obj

    mib = 1 << 20
    with tempfile.TemporaryDirectory() as tmp:
        if args.pair:
            high_path, low_path = args.pair
        else:
            high_path, low_path = os.path.join(tmp, "high.obj"), os.path.join(tmp, "low.obj")
            high = bumpy_sphere(args.subdivisions)
            write_obj(high_path, high)
            low = bake(high, settings=BakeSettings(size=512, faces=args.faces)).low.mesh
            write_obj(low_path, low)
        print(
            f"{'size':>5} {'base MiB':>9} {'bake MiB':>9} {'child MiB':>9} {'job MiB':>9} {'peak MiB':>9} {'estimate':>9} {'est/job':>8} {'bake s':>7}"
        )
        for size in map(int, args.sizes.split(",")):
            proc = subprocess.Popen(
                [sys.executable, "-c", PROBE, high_path, low_path, str(size), str(args.max_memory_gib)],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            peak, sampler = job_peak(proc)
            stdout, stderr = proc.communicate()
            sampler.join()
            if proc.returncode:
                print(f"{size:5d} failed: {stderr.strip().splitlines()[-1]}")
                continue
            r = json.loads(stdout.strip().splitlines()[-1])
            job = peak[0] - r["base"]
            print(
                f"{size:5d} {r['base'] / mib:9.0f} {r['own'] / mib:9.0f} {r['child'] / mib:9.0f} {job / mib:9.0f} {r['peak'] / mib:9.0f} "
                f"{r['estimate'] / mib:9.0f} {r['estimate'] / max(r['own'], r['child'], job):8.2f} {r['seconds']:7.1f}",
                flush=True,
            )
            print("      stages: " + ", ".join(f"{k} {v:.2f}" for k, v in r["stages"].items()), flush=True)


if __name__ == "__main__":
    sys.exit(main())
