"""The Khronos glTF-Validator (npm ``gltf-validator`` in tests/node, run
through node) for the tests: :func:`validate` skips the test, saying why,
when node or the package is missing (``npm install --prefix tests/node``)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

NODE_DIR = Path(__file__).resolve().parent / "node"
SCRIPT = NODE_DIR / "validate.js"


def validate(*paths) -> list[dict]:
    """One report per file: ``numErrors``, ``numWarnings``, ``numInfos``,
    ``numHints``, ``messages`` (the validator's own)."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed (the glTF-Validator runs in node)")
    if not (NODE_DIR / "node_modules" / "gltf-validator").is_dir():
        pytest.skip(f"gltf-validator is not installed in {NODE_DIR} (npm install --prefix tests/node)")
    done = subprocess.run(
        [node, str(SCRIPT), *map(str, paths)], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    reports = [json.loads(line) for line in done.stdout.splitlines()]
    assert len(reports) == len(paths)
    return reports


def assert_clean(*paths) -> None:
    """0 errors and 0 warnings in every file (infos and hints are listed in
    the failure message only)."""
    for report in validate(*paths):
        assert report["numErrors"] == 0 and report["numWarnings"] == 0, report
