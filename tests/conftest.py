"""One Taichi runtime per test session, on the arch that TAISPH_ARCH names (CPU by default)."""
import os

import pytest

import taisph

os.environ.setdefault("TAISPH_ARCH", "cpu")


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
