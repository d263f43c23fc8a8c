"""Generate toonbake's sample inputs with the project's own code.

    python samples/generate.py OUT_DIR [--scale small|full]

Meshes: bricks.obj (a carved brick-wall relief, the paper's canonical
bump-mapped surface) and bricks-quad.obj (the flat quad it is baked onto),
rock.obj (a noisy rock, ~500k faces at full scale), part.obj (a bar with
three through-holes and sharp creases), prop.obj and prop-low.obj (a slab,
a stone and a crystal as objects named *_high and *_low, for bake groups)
and mossy.obj (a rock with vertex colours, for the albedo map). Ramps: ramp-sunset.png (n x 1 shade
ramp) and ramp-packed.png (the paper's packed n x 2 form: row 0 shade, row 1
edge weights). Deterministic: byte-identical files every run, no downloads.
Each file is written atomically, so Make never sees a half-written one.
"""

from __future__ import annotations

import argparse
import os

from toonbake import procedural
from toonbake.imageio import write_image
from toonbake.meshio import write_obj

SCALES = {
    "full": {"bricks": 512, "rock": 204, "part": 64, "prop": 40, "mossy": 48},
    "small": {"bricks": 96, "rock": 40, "part": 16, "prop": 12, "mossy": 24},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir")
    parser.add_argument("--scale", choices=sorted(SCALES), default="full")
    args = parser.parse_args()
    os.makedirs(args.out_dir, exist_ok=True)
    scale = SCALES[args.scale]
    prop_high, prop_low = procedural.prop(scale["prop"])
    meshes = {
        "bricks.obj": procedural.brick_wall(scale["bricks"]),
        "bricks-quad.obj": procedural.quad(),
        "rock.obj": procedural.noisy_rock(scale["rock"]),
        "part.obj": procedural.holed_plate(3, side=scale["part"], rings=scale["part"] // 3, layers=scale["part"] // 5),
        "prop.obj": prop_high,
        "prop-low.obj": prop_low,
        "mossy.obj": procedural.mossy_rock(scale["mossy"]),
    }
    for name, mesh in meshes.items():
        path = os.path.join(args.out_dir, name)
        tmp = os.path.join(args.out_dir, f".{name}.tmp.obj")
        write_obj(tmp, mesh, header=f"toonbake sample: {name}")
        os.replace(tmp, path)
    for name, pixels in procedural.ramp_images().items():
        path = os.path.join(args.out_dir, f"ramp-{name}.png")
        tmp = os.path.join(args.out_dir, f".ramp-{name}.tmp.png")
        write_image(tmp, pixels, dtype="uint8", colorspace="srgb")
        os.replace(tmp, path)


if __name__ == "__main__":
    main()
