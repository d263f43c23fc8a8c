"""Benchmark of `toonbake preview`, stage by stage, with the ray floor.

    python bench/bench_preview.py [--quick] [--json FILE]

The sample rock (about 500k faces; ``--quick``: 20k) is baked once at
1024^2 onto its default low mesh; then, for a 512 x 512 view with 1 and 4
samples per pixel: the primary rays of the low mesh (the floor: what any
ray-cast preview pays), the UV interpolation and bilinear lookup of a live
atlas, the atlas shading itself (``shade``'s prepare + one frame), and the
high mesh's render for ``--compare`` (upload to Embree, rays, normals,
shading). Figures are seconds and ratios to the ray floor.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from toonbake import preview as pv, procedural, ramps
from toonbake.bake import BakeSettings, bake


def best(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 20k-face rock and a 256^2 map")
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()

    high = procedural.noisy_rock(40 if args.quick else 204)
    result = bake(high, settings=BakeSettings(size=256 if args.quick else 1024))
    low, normal_map = result.low.mesh, result.normals
    choice = ramps.choose("three-tone")
    style = pv.Style(choice.shade, choice.edge)
    light = (0.3, 0.6, 1.0)
    low_scene = pv.MeshScene(low)
    sphere = pv.framing_sphere(low, high)
    figures = {"high_faces": len(high.faces), "low_faces": len(low.faces), "map": normal_map.shape[0]}

    figures["shade_atlas"] = best(lambda: pv.shade_atlas(normal_map, style, light))
    atlas = pv.shade_atlas(normal_map, style, light)
    t0 = time.perf_counter()
    high_scene = pv.MeshScene(high)
    figures["high_upload"] = time.perf_counter() - t0
    for samples in (1, 4):
        camera = pv.make_camera("30,20", sphere, width=512, height=512)
        rays = best(lambda: low_scene.trace(camera, samples=samples))
        surface = low_scene.trace(camera, samples=samples)
        lookup = best(lambda: pv.render_texture(low_scene, camera, atlas, normal_map=normal_map, surface=surface))
        high_render = best(lambda: pv.render_normals(high_scene, camera, style, light, samples=samples))
        figures[f"samples_{samples}"] = {
            "low_rays": rays,
            "lookup": lookup,
            "lookup_over_rays": lookup / rays,
            "high_render": high_render,
        }
    for key, value in figures.items():
        print(f"{key}: {json.dumps(value)}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(figures, fh, indent=2, sort_keys=True)
            fh.write("\n")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
