"""Make the README's pictures of every map: docs/maps/*.png and sheet.png.

    python docs/maps/make.py [--size 256] [--out docs/maps]

Bakes the sample rock (toonbake.procedural.noisy_rock, smaller than the
samples' 500k faces) with ``--maps normals,tangent,ao,curvature,height,
position,misses,distance`` through the command line, writes one 8-bit view
of each map (position and height normalised to their range for viewing,
gutters dark) and a labelled contact sheet, plus a toon shading with
curvature crease lines (``toonbake shade --curvature``). Deterministic.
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


def view(name: str, folder: str) -> np.ndarray:
    """(H, W, 3) uint8: how a map looks, for the README."""
    if name == "position":
        img = read_image(os.path.join(folder, "rock.position.exr")).pixels
        p, a = img[..., :3], img[..., 3] > 0
        lo, hi = p[a].min(axis=0), p[a].max(axis=0)
        rgb = np.where(a[..., None], (p - lo) / (hi - lo), 0.0)
    else:
        img = read_image(os.path.join(folder, f"rock.{name}.png")).pixels
        rgb = img[..., :3] if img.shape[2] >= 3 else np.repeat(img[..., :1], 3, axis=2)
        if img.shape[2] == 4:
            rgb = rgb * (0.25 + 0.75 * img[..., 3:4])  # gutters dimmed
    return (np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rock = os.path.join(tmp, "rock.obj")
        write_obj(rock, procedural.noisy_rock(90))
        toonbake = [sys.executable, "-m", "toonbake_cli.main"]
        subprocess.run(toonbake + ["bake", rock, "--faces", "3000", "--size", str(args.size), "--samples", "4", "--out-dir", tmp, "-q",
                                   "--maps", ",".join(MAPS)], check=True)  # fmt: skip
        toon = os.path.join(tmp, "rock.toon.png")
        subprocess.run(toonbake + ["shade", os.path.join(tmp, "rock.normals.png"), "-o", toon, "--ramp", "three-tone", "-q",
                                   "--curvature", os.path.join(tmp, "rock.curvature.png")], check=True)  # fmt: skip
        tiles = {name: view(name, tmp) for name in MAPS}
        shaded = read_image(toon).pixels
        tiles["toon + curvature lines"] = (np.clip(shaded[..., :3] * shaded[..., 3:4], 0, 1) * 255 + 0.5).astype(np.uint8)
    os.makedirs(args.out, exist_ok=True)
    for name, tile in tiles.items():
        Image.fromarray(tile).save(os.path.join(args.out, f"{name.split()[0]}.png"), optimize=True)
    cols, label = 3, 18
    rows = -(-len(tiles) // cols)
    s = args.size
    sheet = Image.new("RGB", (cols * s, rows * (s + label)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for k, (name, tile) in enumerate(tiles.items()):
        x, y = (k % cols) * s, (k // cols) * (s + label)
        sheet.paste(Image.fromarray(tile), (x, y + label))
        draw.text((x + 4, y + 3), name, fill=(0, 0, 0))
    sheet.save(os.path.join(args.out, "sheet.png"), optimize=True)
    print(f"wrote {len(tiles)} pictures and sheet.png into {args.out}")


if __name__ == "__main__":
    main()
