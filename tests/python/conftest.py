"""Shared fixtures of the Python suite: the flexid executable the numbers are compared with,
the shipped datasets, and a runner for its commands. ctest sets FLEXID_BINARY, FLEXID_SOURCE_DIR
and PYTHONPATH (tests/CMakeLists.txt)."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

SOURCE_DIR = Path(os.environ.get("FLEXID_SOURCE_DIR", Path(__file__).resolve().parents[2]))
DATA = SOURCE_DIR / "datasets"
BINARY = os.environ.get("FLEXID_BINARY", str(SOURCE_DIR / "build" / "flexid"))


def run_cli(*args, cwd=None):
    """Runs `flexid ARGS...` and returns its stdout; fails the test with stderr on a non-zero
    exit."""
    proc = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        pytest.fail(f"flexid {' '.join(map(str, args))} exited {proc.returncode}:\n"
                    f"{proc.stdout}\n{proc.stderr}")
    return proc.stdout


def assert_close(actual, expected, tol=1e-9, what=""):
    """|actual - expected| <= tol * max(1, |expected|), element-wise (inf equal to inf)."""
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f"{what}: shape {a.shape} != {e.shape}"
    both_inf = np.isinf(a) & np.isinf(e) & (np.sign(a) == np.sign(e))
    err = np.where(both_inf, 0.0, np.abs(a - e) / np.maximum(1.0, np.abs(e)))
    assert np.all(err <= tol), f"{what}: worst relative difference {np.nanmax(err):.3g} > {tol}"
    return float(np.nanmax(err)) if err.size else 0.0


@pytest.fixture(scope="session")
def data():
    return DATA


@pytest.fixture(scope="session")
def cli():
    return run_cli
