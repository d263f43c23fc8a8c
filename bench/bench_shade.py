"""Benchmark of `toonbake shade` and `toonbake sweep`, with the floor measured
in the same run.

    python bench/bench_shade.py [--quick] [--json FILE]

Cases (as the shade issue asks):

* a 2048^2 atlas (carved brick relief, charts with alpha-0 gutters): seconds
  per shaded frame excluding encode: the light-independent ``prepare``
  (decode, stencil, edge weight), one frame given it (a dot product and a
  ramp lookup: what every sweep frame costs), and the whole ``shade``
  (both), for both ramp filters. The floor is a plain read of the same map
  plus a plain 8-bit PNG write of the same shaded image.
* a 36-frame 1024^2 sweep end to end (``toonbake sweep`` in-process: read,
  prepare, 36 frames shaded and PNG-encoded on the thread pool, sidecar),
  and the same from a fresh process. The floor is a plain read of the map
  plus writing the same 36 frames (already in memory) on the same number of
  threads.

Figures are printed as seconds and as ratios to the floor, so they mean the
same on any machine. Targets on a 2-core machine: < 0.15 s per 2048^2
frame; < 4 s for the sweep.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from toonbake import procedural, ramps, shade
from toonbake.imageio import read_image, write_image, write_shaded


def brick_atlas(size: int) -> np.ndarray:
    """An encoded RGBA normal map of the brick relief (analytic height,
    finite-difference normals) with alpha-0 gutters cutting it into charts."""
    g = (np.arange(size) + 0.5) / size
    x, y = np.meshgrid(g, 1.0 - g)
    h = procedural.brick_height(x, y)
    dhdy, dhdx = np.gradient(h, -1.0 / size, 1.0 / size)
    n = np.stack([-dhdx, -dhdy, np.ones_like(h)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    out = np.ones((size, size, 4), np.float32)
    out[..., :3] = (n + 1) / 2
    gutter = max(2, size // 128)
    for k in range(1, 4):
        c = k * size // 4
        out[:, c - gutter : c + gutter, 3] = 0
        out[c - gutter : c + gutter, :, 3] = 0
    out[out[..., 3] == 0, :3] = 0.5
    return out


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def shade_case(tmp: str, size: int, repeat: int) -> dict:
    path = os.path.join(tmp, f"atlas{size}.normals.exr")
    write_image(path, brick_atlas(size), dtype="half", attributes={"toonbake:kind": "atlas"})
    pixels = read_image(path).pixels
    two_tone, edge = ramps.builtin("two-tone"), ramps.step_edge()
    light = (0.3, 0.6, 1.0)
    out = {"size": size}
    for filter in ramps.FILTERS:
        prepared = shade.prepare(pixels, edge_ramp=edge, filter=filter)
        out[filter] = {
            "prepare": best(lambda: shade.prepare(pixels, edge_ramp=edge, filter=filter), repeat),
            "frame": best(lambda: shade.shade_prepared(prepared, light, ramp=two_tone, filter=filter), repeat * 3),
            "shade": best(lambda: shade.shade(pixels, light, ramp=two_tone, edge_ramp=edge, filter=filter), repeat),
        }
    rgba = shade.shade(pixels, light, ramp=two_tone, edge_ramp=edge)
    png = os.path.join(tmp, "floor.png")
    out["floor"] = {
        "read": best(lambda: read_image(path), repeat),
        "write_png": best(lambda: write_image(png, rgba, dtype="uint8", colorspace="srgb"), repeat),
        "encode": best(lambda: write_shaded(png, rgba, bits=8), repeat),
    }
    out["floor"]["total"] = out["floor"]["read"] + out["floor"]["write_png"]
    return out


def sweep_case(tmp: str, size: int, frames: int, repeat: int) -> dict:
    from toonbake_cli.main import main

    path = os.path.join(tmp, f"atlas{size}.normals.png")
    write_image(path, brick_atlas(size), dtype="uint16", attributes={"toonbake:kind": "atlas"})
    folder = os.path.join(tmp, "frames")
    args = ["sweep", path, "-o", os.path.join(folder, "f.%04d.png"), "--frames", str(frames), "-q"]

    def in_process():
        try:
            main(args)
        except SystemExit as exc:
            if exc.code:
                raise RuntimeError(f"toonbake sweep failed with {exc.code}") from None

    sweep_seconds = best(in_process, repeat)
    exe = [sys.executable, "-c", "from toonbake_cli.main import main; main()"]
    process_seconds = best(lambda: subprocess.run(exe + args, check=True), repeat)
    with_previews = best(
        lambda: subprocess.run(
            exe
            + args
            + [
                "--sheet",
                os.path.join(tmp, "s.png"),
                "--gif",
                os.path.join(tmp, "a.gif"),
                "--apng",
                os.path.join(tmp, "a.png"),
            ],
            check=True,
        ),
        repeat,
    )
    images = [read_image(os.path.join(folder, f"f.{k:04d}.png")).pixels for k in range(frames)]
    threads = os.cpu_count() or 1

    def floor():
        read_image(path)
        with ThreadPoolExecutor(threads) as pool:
            list(
                pool.map(
                    lambda k: write_image(
                        os.path.join(tmp, f"floor{k}.png"), images[k], dtype="uint8", colorspace="srgb"
                    ),
                    range(frames),
                )
            )

    floor_seconds = best(floor, repeat)
    return {
        "size": size,
        "frames": frames,
        "threads": threads,
        "sweep_in_process": sweep_seconds,
        "sweep_process": process_seconds,
        "sweep_process_with_previews": with_previews,
        "floor": floor_seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smaller images, fewer repeats (a smoke test)")
    parser.add_argument("--json", help="also write the figures to this file")
    opts = parser.parse_args()
    big, small, frames, repeat = (512, 256, 8, 1) if opts.quick else (2048, 1024, 36, 3)
    with tempfile.TemporaryDirectory() as tmp:
        # The sweep first: after the 2048^2 case the allocator's state makes
        # an in-process run slower than a fresh process.
        w = sweep_case(tmp, small, frames, repeat)
        s = shade_case(tmp, big, 3 * repeat)
    f = s["floor"]
    print(
        f"shade, {big}^2 atlas (brick relief, gutters); floor = read {f['read']:.3f} s + 8-bit PNG write {f['write_png']:.3f} s = {f['total']:.3f} s"
    )
    print(f"  {'filter':8} {'prepare':>9} {'frame':>9} {'shade':>9}   shade/floor  frame/floor")
    for filter in ramps.FILTERS:
        r = s[filter]
        print(
            f"  {filter:8} {r['prepare']:8.3f}s {r['frame']:8.3f}s {r['shade']:8.3f}s"
            f"   {r['shade'] / f['total']:10.2f}x {r['frame'] / f['total']:11.2f}x"
        )
    print(f"  (imageio.write_shaded of that frame, the encode excluded above: {f['encode']:.3f} s)")
    print(
        f"sweep, {w['frames']} frames of {small}^2, {w['threads']} threads; floor = read + {w['frames']} PNG writes = {w['floor']:.3f} s"
    )
    for key, label in (
        ("sweep_in_process", "in-process"),
        ("sweep_process", "fresh process"),
        ("sweep_process_with_previews", "fresh process + sheet, gif, apng"),
    ):
        print(f"  {label:34} {w[key]:7.3f} s  {w[key] / w['floor']:5.2f}x floor")
    if opts.json:
        with open(opts.json, "w", encoding="utf-8") as fh:
            json.dump({"shade": s, "sweep": w}, fh, indent=2, sort_keys=True)
            fh.write("\n")


if __name__ == "__main__":
    main()
