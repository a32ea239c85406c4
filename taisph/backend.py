"""The one place Taichi is initialised.

`init(arch="auto"|"cpu"|"cuda", fp64=None)` picks the backend and the floating-point precision once per
process. ``"auto"`` is CUDA where a CUDA device is present, else the CPU; ``ti.gpu`` is never used, because on
machines with Mesa's EGL but no GPU its OpenGL probe segfaults. The environment variable ``TAISPH_ARCH``
overrides the argument, so ``TAISPH_ARCH=cuda pytest`` moves the whole test suite to a GPU.
Precision defaults to f64 on the CPU and f32 on CUDA; ``fp64=True/False`` (or ``TAISPH_FP64=1/0``) forces it.
Taichi's on-disk kernel cache is off (taisph writes no file outside the run directory you name); point
``TAISPH_KERNEL_CACHE`` at a directory to keep compiled kernels there (a faster start: docs/performance.md).
"""
from __future__ import annotations

import functools
import os
import sys
from dataclasses import dataclass

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")  # no network version check on import

import taichi as ti  # noqa: E402

ARCHS = ("auto", "cpu", "cuda")


@dataclass(frozen=True)
class Backend:
    """What `init` chose: ``arch`` is "cpu" or "cuda", ``precision`` is "f32" or "f64"."""

    arch: str
    precision: str
    threads: int | None

    @property
    def fp64(self) -> bool:
        return self.precision == "f64"

    def as_dict(self) -> dict:
        return {"arch": self.arch, "precision": self.precision, "threads": self.threads}


_current: Backend | None = None


def cuda_available() -> bool:
    """True where Taichi can run on CUDA here (answers without initialising Taichi)."""
    from taichi.lang.misc import is_arch_supported

    try:
        return bool(is_arch_supported(ti.cuda))
    except Exception:  # a broken driver is "not available", never a crash
        return False


def _parse_bool(text: str, name: str) -> bool:
    low = text.strip().lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"{name}={text!r} is not a boolean: use 1/0, true/false, yes/no or on/off")


def init(arch: str = "auto", fp64: bool | None = None, *, threads: int | None = None,
         quiet: bool = False, profile: bool = False) -> Backend:
    """Initialise Taichi once and return the `Backend` chosen. `profile=True` switches on Taichi's kernel
    profiler (time per kernel launch, `taichi.profiler.print_kernel_profiler_info`); it costs a timer call a launch.

    Calling it again with the same resolved choice returns the current backend; asking for a different one
    after fields exist would invalidate them, so it raises instead of re-initialising silently.
    """
    global _current
    env_arch = os.environ.get("TAISPH_ARCH")
    if env_arch:
        arch = env_arch
    arch = arch.strip().lower()
    if arch not in ARCHS:
        raise ValueError(f"arch={arch!r} is not known: choose one of {', '.join(ARCHS)}")
    env_fp = os.environ.get("TAISPH_FP64")
    if env_fp:
        fp64 = _parse_bool(env_fp, "TAISPH_FP64")
    if arch == "auto":
        arch = "cuda" if cuda_available() else "cpu"
    if arch == "cuda" and not cuda_available():
        raise RuntimeError("arch='cuda' was asked for but no CUDA device is usable here "
                           "(check the NVIDIA driver and libcuda.so), or use arch='cpu'/'auto'")
    if fp64 is None:
        fp64 = arch == "cpu"
    if threads is not None and threads < 1:
        raise ValueError(f"threads={threads} must be a positive number of CPU threads")
    chosen = Backend(arch=arch, precision="f64" if fp64 else "f32",
                     threads=threads if arch == "cpu" else None)
    if _current is not None:
        if (chosen.arch, chosen.precision) == (_current.arch, _current.precision):
            return _current
        raise RuntimeError(f"taisph is already initialised as {_current.arch}/{_current.precision}; "
                           f"{chosen.arch}/{chosen.precision} needs a new process")
    kwargs = dict(arch=ti.cuda if arch == "cuda" else ti.cpu,
                  default_fp=ti.f64 if fp64 else ti.f32, default_ip=ti.i32,
                  enable_fallback=False, log_level=ti.WARN)
    if threads is not None and arch == "cpu":
        kwargs["cpu_max_num_threads"] = threads
    if profile:
        kwargs["kernel_profiler"] = True
    # Taichi's control-flow-graph optimisation pass holds a large block of memory while it compiles the cell
    # walks (their 3^dim unrolled cells) and the probes, memory glibc then keeps: with it off the first step's
    # peak is lower, compiling is faster and the kernels run as fast, with results that differ at round-off only
    # (docs/performance.md, "compile garbage, not particles").
    kwargs["cfg_optimization"] = False
    cache = os.environ.get("TAISPH_KERNEL_CACHE")
    kwargs["offline_cache"] = bool(cache)
    if cache:
        kwargs["offline_cache_file_path"] = cache
    _limit_malloc_arenas()
    ti.init(**kwargs)
    _current = chosen
    if not quiet:
        print(f"[taisph] backend {chosen.arch}, precision {chosen.precision}", file=sys.stderr)
    return chosen


def reset():
    """End the Taichi runtime (ti.reset) so that `init` may start a fresh one in the same process. Every field,
    and so every Simulation, made before is invalid afterwards. For workers that run many small independent
    scenes in one process (tests/unit/fuzz_guards_worker.py): a fresh runtime makes its fields in the same order as
    the first, so Taichi's kernel cache serves their kernels."""
    global _current
    if _current is not None:
        ti.reset()
        _current = None


@functools.lru_cache(maxsize=1)
def _libc():
    """glibc through ctypes on Linux (None elsewhere, or where it cannot be loaded), loaded once."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes
        return ctypes.CDLL("libc.so.6")
    except OSError:
        return None


def _limit_malloc_arenas():
    """glibc gives each thread that allocates an arena of its own; Taichi's compile threads leave theirs full of
    freed LLVM memory that no other thread reuses. One arena keeps it in one place (a lower peak:
    docs/performance.md). TAISPH_MALLOC_ARENAS sets the number; 0 leaves glibc's default."""
    text = os.environ.get("TAISPH_MALLOC_ARENAS", "1")
    try:
        n = int(text)
    except ValueError:
        raise ValueError(f"TAISPH_MALLOC_ARENAS={text!r} must be a whole number of malloc arenas (0: glibc's "
                         f"default)") from None
    if n < 0:
        raise ValueError(f"TAISPH_MALLOC_ARENAS={n} must be 0 (glibc's default) or a positive number of arenas")
    lib = _libc()
    if n > 0 and lib is not None:
        lib.mallopt(-8, n)   # M_ARENA_MAX


def release_free_memory():
    """Give the heap pages glibc keeps after frees (kernel compilation's, the set-up's temporaries) back to the
    operating system. Resident memory only: nothing allocated is touched."""
    lib = _libc()
    if lib is not None:
        lib.malloc_trim(0)


def current() -> Backend:
    """The backend chosen by `init`; raises if Taichi has not been initialised through taisph."""
    if _current is None:
        raise RuntimeError("taisph.init() has not been called: call taisph.init(arch='auto') first")
    return _current


def ensure_init() -> Backend:
    """The current backend, initialising with the defaults (and TAISPH_ARCH) if none was chosen yet."""
    return _current if _current is not None else init()
