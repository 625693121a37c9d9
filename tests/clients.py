"""The real clients the motion-out tests hand our files to, where ``.ci/run`` installs them:
Blender as a Python module (``bpy``, in a venv of its own under ``.clients/blender``: it
pins numpy 1.x, which our numpy 2 stack cannot share) and the Khronos glTF validator (the
npm package ``gltf-validator``, pinned, under ``.clients/node``). ``OCP_HAND_BLENDER_PYTHON``
and ``OCP_HAND_GLTF_VALIDATOR`` point elsewhere. A test skips, saying why, where a client
is not installed."""

from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLIENTS = ROOT / ".clients"
GLTF_VALIDATOR_VERSION = "2.0.0-dev.3.10"
"""The validator's npm version (``.ci/run`` installs this one)."""
HERE = Path(__file__).resolve().parent


@functools.cache
def _imports_bpy(exe: Path) -> bool:
    if not exe.exists():
        return False
    proc = subprocess.run([str(exe), "-c", "import bpy"], capture_output=True, timeout=120)
    return proc.returncode == 0


def blender_python() -> Path:
    """The Python that imports ``bpy`` (skips the test when there is none)."""
    env = os.environ.get("OCP_HAND_BLENDER_PYTHON")
    exe = Path(env) if env else CLIENTS / "blender" / "bin" / "python"
    if not _imports_bpy(exe):
        pytest.skip(f"Blender as a Python module is not installed ({exe} does not import bpy: "
                    ".ci/run installs it there; or set OCP_HAND_BLENDER_PYTHON)")  # fmt: skip
    return exe


def blender_readback(kind: str, path: Path, fps: float, out: Path) -> dict:
    """What Blender's own importer reads from ``path`` (tests/blender_readback.py)."""
    proc = subprocess.run(
        [str(blender_python()), str(HERE / "blender_readback.py"), kind, str(path), repr(fps),
         str(out)],
        capture_output=True, text=True, timeout=300, cwd=path.parent,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(out.read_text())


def gltf_validator() -> Path:
    """The validator's package folder (skips the test when it or node is missing)."""
    env = os.environ.get("OCP_HAND_GLTF_VALIDATOR")
    pkg = Path(env) if env else CLIENTS / "node" / "node_modules" / "gltf-validator"
    if shutil.which("node") is None or not (pkg / "package.json").exists():
        pytest.skip(f"the glTF validator is not installed ({pkg}: .ci/run installs "
                    f"gltf-validator@{GLTF_VALIDATOR_VERSION} there, with node)")  # fmt: skip
    return pkg


VALIDATE_JS = """
const fs = require('fs');
const validator = require(process.argv[1]);
validator.validateBytes(new Uint8Array(fs.readFileSync(process.argv[2])), {maxIssues: 200})
  .then(r => console.log(JSON.stringify(r)))
  .catch(e => { console.error(String(e)); process.exit(3); });
"""


def validate_gltf(path: Path) -> dict:
    """The validator's report on ``path`` (its JSON: ``issues.numErrors`` and so on)."""
    pkg = gltf_validator()
    proc = subprocess.run(
        ["node", "-e", VALIDATE_JS, str(pkg), str(path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


__all__ = ["blender_readback", "gltf_validator", "validate_gltf"]
