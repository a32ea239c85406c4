"""taisph.init: the one place Taichi starts; TAISPH_ARCH / TAISPH_FP64 override its arguments."""
import os
import subprocess
import sys

import pytest

import taisph


def init_in_subprocess(env_extra, code="import taisph; b = taisph.init(); print(b.arch, b.precision)"):
    env = dict(os.environ, **env_extra)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)


def test_init_again_with_the_same_choice_returns_it_and_another_raises(backend):
    assert taisph.init(arch=backend.arch, fp64=backend.fp64, quiet=True) == backend
    other = "f32" if backend.fp64 else "f64"
    env = dict(os.environ)
    os.environ.pop("TAISPH_FP64", None)
    try:
        with pytest.raises(RuntimeError, match="already initialised"):
            taisph.init(arch=backend.arch, fp64=(other == "f64"), quiet=True)
    finally:
        os.environ.clear()
        os.environ.update(env)


def test_environment_chooses_arch_and_precision_and_says_so():
    out = init_in_subprocess({"TAISPH_ARCH": "cpu", "TAISPH_FP64": "0"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1].split() == ["cpu", "f32"]
    assert "[taisph] backend cpu, precision f32" in out.stderr


@pytest.mark.parametrize("env,match", [({"TAISPH_ARCH": "tpu"}, "arch='tpu' is not known"),
                                       ({"TAISPH_ARCH": "cpu", "TAISPH_FP64": "maybe"}, "TAISPH_FP64='maybe'"),
                                       ({"TAISPH_ARCH": "cpu", "TAISPH_MALLOC_ARENAS": "many"},
                                        "TAISPH_MALLOC_ARENAS='many' must be a whole number"),
                                       ({"TAISPH_ARCH": "cpu", "TAISPH_MALLOC_ARENAS": "-1"},
                                        "TAISPH_MALLOC_ARENAS=-1 must be 0")])
def test_bad_backend_choice_is_a_clear_error(env, match):
    out = init_in_subprocess(env)
    assert out.returncode != 0 and match in out.stderr
