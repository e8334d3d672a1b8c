"""Fixtures of the Python tests (run by ctest as python.pytest, see tests/CMakeLists.txt).

Environment: PYTHONPATH holds the build's python/ folder (the voom package), VOOM_BINARY the
built `voom` binary, VOOM_DATA_DIR the shared data (tests that need it skip without it).
"""
import json
import os
import subprocess
from pathlib import Path

import pytest


def pytest_configure(config):
    # ctest passes --basetemp=BUILD/test_tmp/python; pytest makes only its last folder.
    if config.option.basetemp:
        Path(config.option.basetemp).parent.mkdir(parents=True, exist_ok=True)


def voom_binary():
    binary = os.environ.get("VOOM_BINARY")
    if not binary or not Path(binary).is_file():
        pytest.fail("VOOM_BINARY must name the built voom binary (ctest sets it)")
    return binary


def run_voom(*args, check=True):
    """Runs the voom binary; returns its stdout."""
    result = subprocess.run([voom_binary(), *map(str, args)], capture_output=True, text=True)
    if check and result.returncode != 0:
        pytest.fail(f"voom {' '.join(map(str, args))} failed ({result.returncode}):\n{result.stdout}\n{result.stderr}")
    return result.stdout


def voom_eval_json(*args):
    return json.loads(run_voom("eval", *args, "--json"))


@pytest.fixture(scope="session")
def data_dir():
    path = Path(os.environ.get("VOOM_DATA_DIR", Path(__file__).resolve().parents[2] / ".." / "shared" / "data"))
    return path if path.is_dir() else None


@pytest.fixture(scope="session")
def synthetic(tmp_path_factory):
    """A 60-frame synthetic sequence (voom synth) and `voom run --sequential`'s outputs on it."""
    root = tmp_path_factory.mktemp("synthetic")
    seq, cli = root / "seq", root / "cli"
    run_voom("synth", "--out", seq, "--preset", "easy", "--frames", 60, "--seed", 4)
    run_voom("run", "--sequence", seq, "--out", cli, "--sequential")
    return {"seq": seq, "cli": cli, "stats": json.loads((cli / "stats.json").read_text())}
