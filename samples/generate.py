"""Generate toonbake's sample meshes with the project's own code.

    python samples/generate.py OUT_DIR [--scale small|full]

Writes bricks.obj (a carved brick-wall relief), bricks-quad.obj (the flat
quad it is baked onto) and rock.obj (a noisy rock). Deterministic: the same
files every run, no downloads.
"""

from __future__ import annotations

import argparse
import os

from toonbake import procedural
from toonbake.meshio import write_obj

SCALES = {"full": {"bricks": 512, "rock": 204}, "small": {"bricks": 96, "rock": 40}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir")
    parser.add_argument("--scale", choices=sorted(SCALES), default="full")
    args = parser.parse_args()
    os.makedirs(args.out_dir, exist_ok=True)
    scale = SCALES[args.scale]
    meshes = {
        "bricks.obj": procedural.brick_wall(scale["bricks"]),
        "bricks-quad.obj": procedural.quad(),
        "rock.obj": procedural.noisy_rock(scale["rock"]),
    }
    for name, mesh in meshes.items():
        path = os.path.join(args.out_dir, name)
        tmp = path + ".tmp"
        write_obj(tmp, mesh, header=f"toonbake sample: {name}")
        os.replace(tmp, path)


if __name__ == "__main__":
    main()
