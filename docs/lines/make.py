"""The README's pictures of lines: the samples' part, rock and bricks and a
real scan (the Stanford bunny, from ../shared/meshes), each baked and
previewed on the mesh, before and after the seam-aware, map-size-aware lines.

    python docs/lines/make.py [--before TOONBAKE] [--bunny PATH]

``--before`` names the ``toonbake`` executable of an earlier install (e.g.
one made from commit b06e292 in its own venv) for the "before" column;
without it only the "after" pictures are made. Pictures go beside this file.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

from toonbake.animation import labelled_sheet
from toonbake.imageio import read_image, write_image

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SAMPLES = {"part": "35,40", "rock": "30,20", "bricks": "20,25"}
SIZE = "640x480"


def run(*args) -> None:
    subprocess.run([str(a) for a in args], check=True)


def bake_and_preview(tool: str, mesh: str, out: str, size: int, view: str, faces: int | None = None) -> str:
    """Bake ``mesh`` at ``size`` and render its low mesh, normal map shaded
    live (three-tone), as a white-background RGBA picture; returns its path."""
    name = os.path.splitext(os.path.basename(mesh))[0]
    low = {"bricks": os.path.join(os.path.dirname(mesh), "bricks-quad.obj")}.get(name)
    args = [tool, "bake", mesh, "--size", size, "--samples", 4, "--out-dir", out, "-q"]
    if low:
        args += ["--low", low]
    elif faces:
        args += ["--faces", faces]
    run(*args)
    picture = os.path.join(out, f"{name}.{size}.preview.png")
    run(
        tool,
        "preview",
        os.path.join(out, f"{name}.low.obj"),
        "--normal-map",
        os.path.join(out, f"{name}.normals.png"),
        "--ramp",
        "three-tone",
        "--view",
        view,
        "--size",
        SIZE,
        "--samples",
        4,
        "--background",
        "#ffffff",
        "-o",
        picture,
        "-q",
    )
    return picture


def sheet(paths: list[str], labels: list[str], out: str, columns: int) -> None:
    frames = [read_image(p).pixels for p in paths]
    frames = [
        np.concatenate([f, np.ones(f.shape[:2] + (1,), np.float32)], axis=2) if f.shape[2] == 3 else f for f in frames
    ]
    write_image(out, labelled_sheet(frames, labels, columns, color=(0.1, 0.1, 0.1)), dtype="uint8", colorspace="srgb")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", help="the toonbake executable of an earlier install")
    parser.add_argument("--bunny", default=os.path.join(ROOT, "..", "shared", "meshes", "stanford-bunny.obj"))
    options = parser.parse_args()
    after = shutil.which("toonbake")
    tools = [("before", options.before), ("after", after)] if options.before else [("after", after)]
    with tempfile.TemporaryDirectory() as work:
        run(sys.executable, os.path.join(ROOT, "samples", "generate.py"), work)
        for name, view in SAMPLES.items():
            pictures = [
                bake_and_preview(tool, os.path.join(work, f"{name}.obj"), os.path.join(work, label), 1024, view)
                for label, tool in tools
            ]
            sheet(pictures, [label for label, _ in tools], os.path.join(HERE, f"{name}.png"), len(pictures))
        if os.path.isfile(options.bunny):
            pictures, labels = [], []
            for label, tool in tools:
                for size in (1024, 2048):
                    pictures.append(
                        bake_and_preview(
                            tool, options.bunny, os.path.join(work, f"{label}-{size}"), size, "30,15", faces=3000
                        )
                    )
                    labels.append(f"{label}, {size}^2 map")
            sheet(pictures, labels, os.path.join(HERE, "bunny.png"), 2)


if __name__ == "__main__":
    main()
