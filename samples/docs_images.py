"""Copy pictures of a sample build into docs/images for the README.

    python samples/docs_images.py BUILD_DIR DOCS_DIR IMAGE...

Each IMAGE (a path relative to BUILD_DIR) is box-filtered down to at most
512 pixels on its longer side and written as an 8-bit PNG of the same name
into DOCS_DIR, so the README shows what the build made without carrying
full-size maps in the repository.
"""

from __future__ import annotations

import math
import os
import sys

from toonbake.animation import downsample
from toonbake.imageio import read_image, write_image

LONGEST = 512


def main() -> None:
    build, docs, *images = sys.argv[1:]
    os.makedirs(docs, exist_ok=True)
    for rel in images:
        image = read_image(os.path.join(build, rel))
        px = image.pixels
        if px.shape[2] == 3:
            import numpy as np

            px = np.concatenate([px, np.ones(px.shape[:2] + (1,), np.float32)], axis=2)
        factor = max(1, math.ceil(max(px.shape[:2]) / LONGEST))
        out = os.path.join(docs, os.path.basename(rel))
        tmp = os.path.join(docs, f".{os.path.basename(rel)}.tmp.png")
        write_image(tmp, downsample(px, factor), dtype="uint8", colorspace="srgb")
        os.replace(tmp, out)


if __name__ == "__main__":
    main()
