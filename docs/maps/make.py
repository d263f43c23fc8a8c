"""Make the README's pictures of every map: docs/maps/part.png, bricks.png.

    python docs/maps/make.py [--size 256] [--out docs/maps]

Bakes two samples as samples/Makefile does, the part (procedural.holed_plate:
flat faces, sharp creases, three through-holes, decimated and unwrapped)
and the brick wall (procedural.brick_wall onto a quad), with ``--maps
normals,tangent,ao,curvature,height,position,misses,distance`` through the
command line, and lays an 8-bit view of each map (position normalised to
its range, RGBA maps' gutters dimmed) and a toon shading with curvature
crease lines (``toonbake shade --curvature``) out on a labelled sheet per
sample. Deterministic.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np
from PIL import Image, ImageDraw

from toonbake import procedural
from toonbake.imageio import read_image
from toonbake.meshio import write_obj

MAPS = ["normals", "tangent", "ao", "curvature", "height", "position", "misses", "distance"]


def view(sample: str, name: str, folder: str) -> np.ndarray:
    """(H, W, 3) uint8: how a map looks, for the README."""
    if name == "position":
        img = read_image(os.path.join(folder, f"{sample}.position.exr")).pixels
        p, a = img[..., :3], img[..., 3] > 0
        lo, hi = p[a].min(axis=0), p[a].max(axis=0)
        rgb = np.where(a[..., None], (p - lo) / (hi - lo), 0.0)
    else:
        img = read_image(os.path.join(folder, f"{sample}.{name}.png")).pixels
        rgb = img[..., :3] if img.shape[2] >= 3 else np.repeat(img[..., :1], 3, axis=2)
        if img.shape[2] == 4:
            rgb = rgb * (0.25 + 0.75 * img[..., 3:4])  # gutters dimmed
    return (np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)


SAMPLES = {
    # name: (mesh, bake options, shade options)
    "part": (lambda: procedural.holed_plate(), ["--faces", "1500"], []),
    "bricks": (lambda: procedural.brick_wall(256), ["--low", "{quad}"], ["--curvature-threshold", "0.6"]),
}


def sheet(tiles: dict, size: int) -> Image.Image:
    cols, label = 3, 18
    rows = -(-len(tiles) // cols)
    out = Image.new("RGB", (cols * size, rows * (size + label)), (255, 255, 255))
    draw = ImageDraw.Draw(out)
    for k, (name, tile) in enumerate(tiles.items()):
        x, y = (k % cols) * size, (k // cols) * (size + label)
        out.paste(Image.fromarray(tile).resize((size, size), Image.NEAREST), (x, y + label))
        draw.text((x + 4, y + 3), name, fill=(0, 0, 0))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)))
    args = parser.parse_args()
    toonbake = [sys.executable, "-m", "toonbake_cli.main"]
    os.makedirs(args.out, exist_ok=True)
    for name, (make, options, shading) in SAMPLES.items():
        with tempfile.TemporaryDirectory() as tmp:
            mesh = os.path.join(tmp, f"{name}.obj")
            quad = os.path.join(tmp, "quad.obj")
            write_obj(mesh, make())
            write_obj(quad, procedural.quad())
            options = [o.format(quad=quad) for o in options]
            subprocess.run(toonbake + ["bake", mesh, *options, "--size", str(args.size), "--samples", "4", "--out-dir", tmp, "-q",
                                       "--maps", ",".join(MAPS)], check=True)  # fmt: skip
            toon = os.path.join(tmp, f"{name}.toon.png")
            subprocess.run(toonbake + ["shade", os.path.join(tmp, f"{name}.normals.png"), "-o", toon, "--ramp", "three-tone", "-q",
                                       "--curvature", os.path.join(tmp, f"{name}.curvature.png"), *shading], check=True)  # fmt: skip
            tiles = {m: view(name, m, tmp) for m in MAPS}
            shaded = read_image(toon).pixels
            tiles["toon + curvature lines"] = (np.clip(shaded[..., :3] * shaded[..., 3:4], 0, 1) * 255 + 0.5).astype(
                np.uint8
            )
        sheet(tiles, args.size).save(os.path.join(args.out, f"{name}.png"), optimize=True)
    print(f"wrote {', '.join(f'{n}.png' for n in SAMPLES)} into {args.out}")


if __name__ == "__main__":
    main()
