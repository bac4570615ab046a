"""Shared fixtures of the Python API tests (run by scripts/test.sh; docs/PYTHON.md "Tests").

Environment: PYTHONPATH=<build>/python (the built module), GIGAPOSE_CLI=<build>/gigapose (default: build/gigapose of
the repository), GIGAPOSE_SHARED_DIR (default: ../shared beside the repository) for the tests that need lmo-mini.
"""

import json
import os
import subprocess
from pathlib import Path

import pytest

import gigapose

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "lmo_obj5"


def shared_dir():
    return Path(os.environ.get("GIGAPOSE_SHARED_DIR", REPO.parent / "shared"))


def require_shared(relative):
    """The path under the shared data folder, or a skip naming the missing path."""
    path = shared_dir() / relative
    if not path.exists():
        pytest.skip(f"needs {path} (the shared data folder ../shared or $GIGAPOSE_SHARED_DIR)")
    return path


@pytest.fixture(scope="session")
def cli():
    """The CLI binary of the same build (GIGAPOSE_CLI, default <repo>/build/gigapose) as a run(args) function."""
    binary = Path(os.environ.get("GIGAPOSE_CLI", REPO / "build" / "gigapose"))
    if not binary.exists():
        pytest.skip(f"needs the gigapose binary {binary} (set GIGAPOSE_CLI)")
    env = dict(os.environ, OMP_WAIT_POLICY="passive")

    def run(*args, cwd=None, check=True):
        result = subprocess.run([str(binary), *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True)
        if check and result.returncode != 0:
            raise AssertionError(f"gigapose {' '.join(map(str, args))} failed ({result.returncode}):\n"
                                 f"{result.stdout}\n{result.stderr}")
        return result

    return run


@pytest.fixture(scope="session")
def model():
    return gigapose.Model()


@pytest.fixture(scope="session")
def example():
    """The shipped example: paths, the image, the mask, K (read by the library's own readers)."""
    meta = json.loads((EXAMPLE / "example.json").read_text())
    return {
        "dir": EXAMPLE,
        "mesh": EXAMPLE / "obj_000005.ply",
        "image": EXAMPLE / "rgb_000003.png",
        "mask_path": EXAMPLE / "mask_visib_000003_000001.png",
        "camera": EXAMPLE / "example.json",
        "rgb": gigapose.read_image(EXAMPLE / "rgb_000003.png"),
        "mask": gigapose.read_mask(EXAMPLE / "mask_visib_000003_000001.png"),
        "K": gigapose.read_camera(str(EXAMPLE / "example.json")),
        "meta": meta,
    }


@pytest.fixture(scope="session")
def cli_bank(cli, tmp_path_factory):
    """A level-0 bank of the example object written by `gigapose onboard` (both sides of the parity tests use it)."""
    path = tmp_path_factory.mktemp("bank") / "obj_000005.bank"
    cli("onboard", "--mesh", EXAMPLE / "obj_000005.ply", "--out", path, "--level", 0, "--no-progress")
    return path


@pytest.fixture(scope="session")
def python_onboarding(model, example):
    """The example object onboarded from Python at level 0 (in memory, float32 features, as `gigapose demo`
    does), with the progress callback's calls."""
    calls = []
    bank = model.onboard(example["mesh"], level=0, progress=lambda done, total: calls.append((done, total)))
    return {"bank": bank, "progress": calls}


def strip_timings(value):
    """A result dict without its wall-clock entries (the keys "ms" and "*_ms": timings_ms, total_ms, stages_ms),
    which differ between any two runs; everything else must be equal."""
    if isinstance(value, dict):
        return {k: strip_timings(v) for k, v in value.items() if k != "ms" and not k.endswith("_ms")}
    if isinstance(value, list):
        return [strip_timings(v) for v in value]
    return value
