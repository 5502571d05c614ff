"""Shared fixtures: seeded synthetic events, and the `lear` command-line binary whose outputs
the bindings must equal (LEAR_BIN; scripts/test.sh sets it to the binary built beside the module)."""

import os
import shutil
import subprocess

import numpy as np
import pytest


def make_events(n, width, height, seed=0, span_us=200_000, hot=None):
    """n events in time order on a width x height sensor: uniform noise plus bursts at a few
    pixels (so that STC and Trail have something to keep), columns t, x, y, p."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(0, span_us, n)).astype(np.int64)
    x = rng.integers(0, width, n).astype(np.uint16)
    y = rng.integers(0, height, n).astype(np.uint16)
    p = rng.integers(0, 2, n).astype(np.uint8)
    # A third of the events on a few hot pixels: same-polarity bursts.
    k = n // 3
    pixels = hot if hot is not None else 8
    idx = rng.choice(n, k, replace=False)
    x[idx] = rng.integers(0, min(width, 16), k) % width
    y[idx] = rng.integers(0, min(height, pixels), k) % height
    p[idx] = (x[idx] + y[idx]) % 2
    return {"t": t, "x": x, "y": y, "p": p}


@pytest.fixture
def events_small():
    return make_events(3000, 64, 48, seed=1)


@pytest.fixture(scope="session")
def lear_bin():
    """The `lear` binary: LEAR_BIN, else `lear` on PATH; tests that compare with it are skipped
    only when neither is set (and fail when LEAR_BIN names a missing file)."""
    path = os.environ.get("LEAR_BIN")
    if path:
        assert os.path.isfile(path), f"LEAR_BIN={path} does not exist"
        return path
    found = shutil.which("lear")
    if not found:
        pytest.skip("no lear binary (set LEAR_BIN)")
    return found


def run(cmd):
    """Runs a command, failing the test with its output on a non-zero exit."""
    done = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    assert done.returncode == 0, f"{cmd} failed:\n{done.stdout}\n{done.stderr}"
    return done.stdout
