"""One Taichi runtime per test session, on the arch that TAISPH_ARCH names (CPU by default); the shared helpers
(tests/util.py) importable from every test folder; and the slow suite's time budget.

The suites: `pytest` runs the default suite (tests/unit, tests/validation and tests/demos without the slow
marker); `pytest -m slow` the slow one. `--slow-budget SECONDS` runs the slow tests whose estimate
(`@pytest.mark.slow(seconds=N)`, measured on 2 cores) still fits in what is left of SECONDS on this worker and
skips the rest, each with its reason: `.ci/run` uses it to run as much of the slow suite as its hour allows.
"""
import os
import sys
import time
from pathlib import Path

import pytest

import taisph

sys.path.insert(0, str(Path(__file__).resolve().parent))   # tests/util.py for tests/*/
os.environ.setdefault("TAISPH_ARCH", "cpu")

_START = time.monotonic()


def pytest_addoption(parser):
    parser.addoption("--slow-budget", type=float, default=None, metavar="SECONDS",
                     help="run only the slow tests whose estimate (pytest.mark.slow(seconds=N)) fits in what is "
                          "left of SECONDS since this worker started; skip the others, saying why")


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    budget = item.config.getoption("--slow-budget")
    slow = item.get_closest_marker("slow")
    if budget is None or slow is None:
        return
    estimate = slow.kwargs.get("seconds")
    if estimate is None:
        pytest.skip("--slow-budget: this slow test has no estimate (pytest.mark.slow(seconds=N)); run it with "
                    "`pytest -m slow` and no budget")
    left = budget - (time.monotonic() - _START)
    if estimate > left:
        pytest.skip(f"--slow-budget: its estimate of {estimate:.0f} s exceeds the {max(left, 0):.0f} s left "
                    f"of {budget:.0f} s")


@pytest.fixture(scope="session", autouse=True)
def backend(tmp_path_factory):
    # Taichi's kernel cache in pytest's own temporary directory (taisph leaves it off unless asked): a kernel
    # compiled for one test is reused by every later Simulation with the same constants, and by the
    # subprocesses the demo and sweep tests start. TAISPH_KERNEL_CACHE set by the caller wins.
    os.environ.setdefault("TAISPH_KERNEL_CACHE", str(tmp_path_factory.mktemp("kernel_cache")))
    return taisph.init(arch=os.environ["TAISPH_ARCH"], quiet=True)


@pytest.fixture(scope="session")
def tol(backend):
    """Round-off scale of the chosen precision."""
    return 1e-10 if backend.fp64 else 2e-4
