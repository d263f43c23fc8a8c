"""Whole-process speed of `toonbake bake` beside Blender's bake of the same pair.

    python bench/bench_blender_speed.py --blender-python /work/venv-bpy/bin/python \
        [--sizes 1024,2048,4096] [--repeat 3] [--blender-max-size 4096] [--json OUT]

The pair of bench/bench_bake.py's `--low` case: the ~328k-face bumpy
icosphere (subdivision 7) baked onto its own 5000-face low mesh (made once
by `toonbake bake --faces 5000` and then given as `--low`, one sample per
texel). Each size runs the two bakers as subprocesses, alternating
(toonbake, Blender, toonbake, ...) so that load on a shared machine falls
on both alike; the median of the runs is reported, and each process's
peak memory (its maxrss from wait4). Blender's time is its whole process:
interpreter start, `import bpy`, the OBJ imports, the Cycles bake
(bench/blender_reference.py `bake`, object space) and the EXR save.
toonbake's stage seconds (its bake.json) are kept for the median run.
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

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bench_bake import bumpy_sphere, compile_bytecode  # noqa: E402

from toonbake.meshio import write_obj  # noqa: E402


def timed(cmd) -> tuple[float, float]:
    """Wall seconds and peak resident memory (GiB) of one subprocess."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    err = proc.stderr.read().decode()
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise RuntimeError(f"{cmd[0]} failed ({proc.returncode}): {err[-2000:]}")
    return seconds, usage.ru_maxrss / 2**20  # ru_maxrss is in KiB on Linux


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blender-python", default="/work/venv-bpy/bin/python")
    parser.add_argument("--sizes", default="1024,2048,4096")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--blender-max-size", type=int, default=4096, help="larger maps: toonbake only")
    parser.add_argument("--json")
    args = parser.parse_args()
    compile_bytecode()  # as an installed package has it
    toonbake = [sys.executable, "-m", "toonbake_cli.main"]
    reference = os.path.join(HERE, "blender_reference.py")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        high = os.path.join(tmp, "high.obj")
        write_obj(high, bumpy_sphere(7))
        subprocess.run(
            [
                *toonbake,
                "bake",
                high,
                "--faces",
                "5000",
                "--size",
                "2048",
                "--out-dir",
                os.path.join(tmp, "made"),
                "--name",
                "pair",
                "--quiet",
            ],
            check=True,
        )
        low = os.path.join(tmp, "made", "pair.low.obj")
        for size in [int(s) for s in args.sizes.split(",")]:
            ours, theirs, stages = [], [], []
            out = os.path.join(tmp, f"out{size}")
            for _ in range(args.repeat):
                ours.append(
                    timed(
                        [
                            *toonbake,
                            "bake",
                            high,
                            "--low",
                            low,
                            "--size",
                            str(size),
                            "--out-dir",
                            out,
                            "--name",
                            "b",
                            "--quiet",
                        ]
                    )
                )
                with open(os.path.join(out, "b.bake.json")) as fh:
                    stages.append(json.load(fh)["seconds"])
                if size <= args.blender_max_size:
                    theirs.append(
                        timed(
                            [
                                args.blender_python,
                                reference,
                                "bake",
                                high,
                                low,
                                os.path.join(tmp, "blender.exr"),
                                "--size",
                                str(size),
                                "--space",
                                "OBJECT",
                                "--extrusion",
                                "0.05",
                            ]
                        )
                    )
            t_ours = statistics.median(s for s, _ in ours)
            row = {
                "size": size,
                "toonbake_s": round(t_ours, 2),
                "toonbake_runs_s": [round(s, 2) for s, _ in ours],
                "toonbake_peak_gib": round(max(m for _, m in ours), 2),
                "stages_s": {
                    k: round(v, 2) for k, v in sorted(stages, key=lambda d: d["total"])[len(stages) // 2].items()
                },
            }
            if theirs:
                t_theirs = statistics.median(s for s, _ in theirs)
                row.update(
                    blender_s=round(t_theirs, 2),
                    blender_runs_s=[round(s, 2) for s, _ in theirs],
                    blender_peak_gib=round(max(m for _, m in theirs), 2),
                    ratio=round(t_ours / t_theirs, 3),
                )
            rows.append(row)
            print(json.dumps(row), flush=True)
    print()
    print(f"{'map':>6} {'toonbake s':>10} {'Blender s':>9} {'ratio':>6} {'toonbake GiB':>12} {'Blender GiB':>11}")
    for r in rows:
        print(
            f"{r['size']:>6} {r['toonbake_s']:>10.2f} {r.get('blender_s', float('nan')):>9.2f} {r.get('ratio', float('nan')):>6.2f} {r['toonbake_peak_gib']:>12.2f} {r.get('blender_peak_gib', float('nan')):>11.2f}"
        )
    print("target: ratio <= 0.5 at 2048 and 4096 (whole process, median of alternating runs)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    sys.exit(main())
