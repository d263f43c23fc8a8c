"""The README's screenshot of `toonbake view`, taken by the tests' browser.

    python docs/viewer_shot.py [--mesh PATH]

Bakes the Stanford bunny (from ../shared/meshes, 3000 faces, 1024^2,
4 samples), writes its viewer page and photographs it in headless Chromium
(tests/browser.py) once the page says its first frame is drawn, into
docs/images/viewer.png.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tests"))

import browser  # noqa: E402  (the tests' harness)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh", default=os.path.join(ROOT, "..", "shared", "meshes", "stanford-bunny.obj"))
    options = parser.parse_args()
    why = browser.available()
    if why:
        sys.exit(f"docs/viewer_shot.py: {why}")
    with tempfile.TemporaryDirectory() as work:
        name = os.path.splitext(os.path.basename(options.mesh))[0]
        subprocess.run(
            [
                "toonbake",
                "bake",
                options.mesh,
                "--faces",
                "3000",
                "--size",
                "1024",
                "--samples",
                "4",
                "--out-dir",
                work,
                "-q",
            ],
            check=True,
        )
        page_path = os.path.join(work, f"{name}.html")
        subprocess.run(
            [
                "toonbake",
                "view",
                os.path.join(work, f"{name}.low.obj"),
                "--normal-map",
                os.path.join(work, f"{name}.normals.png"),
                "--ramp",
                "three-tone",
                "--ramp",
                "two-tone",
                "--ramp",
                "cool-warm",
                "--view",
                "30,15",
                "--size",
                "560x480",
                "--background",
                "#ffffff",
                "-o",
                page_path,
                "-q",
            ],
            check=True,
        )
        p, b = browser.launch()
        try:
            page = browser.open_page(b, "file://" + page_path, width=560, height=600)
            page.screenshot(path=os.path.join(HERE, "images", "viewer.png"), full_page=True)
        finally:
            b.close()
            p.stop()


if __name__ == "__main__":
    main()
