"""Fuzz of the run guards (issue 24, item 4): sealed, partly sealed and dripping 2D scenes either run on with
sane numbers or stop with a named error. Never anything in between.

The scenes are the ones where the pressure Poisson equation is at its weakest: water under a lid that touches
its top (no free surface, so no p = 0 particle: a singular system), a lid over part of the surface, blobs of
water in the air of a closed box or under the open top, tall narrow columns that collapse and break up, and
water spilling off a ledge. Hypothesis draws their geometry on the 0.1 m lattice (tests/unit/fuzz_guards_worker.py:
the families and why each scene has the same tank and particle count) and Numerics.isolated_water from
{"error", "anchor"}. Each example is stepped one step at a time and must either

(a) take all its steps with, after every step, every particle's p finite and
    |p| <= 1000 rho0 (g Z + u_max^2), Z the tank's height times (1 + Numerics.headroom) (the grid's height:
    no hydrostatic column can be taller) and u_max the largest fluid speed of the run so far (no dynamic
    pressure can be larger), every x and v finite, and every probe and sensor reading finite and under the
    same bound (a probe with no fluid within 2h is dry and may read 0 or NaN); or
(b) stop with a taisph.errors.SimulationError (any subclass) whose .step is the step it stopped in and whose
    .time is finite.

Any other exception, or a run that goes on past a non-finite or absurd value, is a failure: the point of the
guards (CG's convergence test, the finiteness and runaway checks) is that a user never gets numbers like
these in a run that says it went well. The bound is three orders of magnitude above anything physical, so it
flags only garbage, e.g. the -2e16 Pa that a singular sealed-lid solve reported as converged.

Floating-point reductions differ with the thread count and the precision, so the property is checked at 1 and
2 CPU threads, in f32 and f64. Taichi is initialised once per process: each combination runs the worker in a
subprocess, which exits non-zero and prints every falsifying example (its geometry in cells and the scene as
JSON) on failure. The examples are fixed (derandomized) so CI is reproducible; TAISPH_HYPOTHESIS_RANDOM=1
draws fresh ones. The slow variant runs five times as many examples (30 per combination), stepped twice as
long.
"""
import os
import subprocess
import sys
from pathlib import Path

import pytest

import taisph

WORKER = Path(__file__).with_name("fuzz_guards_worker.py")
COMBINATIONS = [(1, "f64"), (2, "f64"), (1, "f32"), (2, "f32")]


def run_worker(tmp_path, threads, precision, *args, timeout=900):
    env = dict(os.environ, TI_SKIP_VERSION_CHECK="ON")
    for key in ("TAISPH_ARCH", "TAISPH_FP64"):   # the worker picks the CPU and the precision itself
        env.pop(key, None)
    # the worker imports the taisph this test imported (a script's sys.path starts at its own folder)
    env["PYTHONPATH"] = os.pathsep.join([str(Path(taisph.__file__).resolve().parents[1])]
                                        + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    # conftest's kernel cache (TAISPH_KERNEL_CACHE) passes through: the four workers, and every example in
    # each, reuse the kernels the first one compiled
    out = subprocess.run([sys.executable, str(WORKER), "--threads", str(threads), "--precision", precision, *args],
                         capture_output=True, text=True, timeout=timeout, env=env, cwd=tmp_path)
    text = out.stdout + ("\n--- stderr ---\n" + out.stderr[-6000:] if out.returncode else "")
    assert out.returncode == 0, f"the guard fuzz failed at {threads} thread(s), {precision}:\n{text}"
    assert "outcomes:" in out.stdout, text
    print(out.stdout)   # what each example did (pytest -s or -rP shows it)
    return out.stdout


# every combination runs in the slow suite, each with its estimate (issue 26: a default suite of at most 5 minutes;
# .ci/run runs them after it)
DEFAULT_COMBINATIONS = []


@pytest.mark.parametrize("threads,precision", [
    (t, p) if (t, p) in DEFAULT_COMBINATIONS else pytest.param(t, p, marks=pytest.mark.slow(seconds=35))
    for t, p in COMBINATIONS], ids=[f"{t}thread-{p}" for t, p in COMBINATIONS])
def test_sealed_and_dripping_scenes_run_on_sanely_or_stop_with_a_named_error(tmp_path, threads, precision):
    run_worker(tmp_path, threads, precision, "--examples", "6")


@pytest.mark.slow
@pytest.mark.parametrize("threads,precision", COMBINATIONS, ids=[f"{t}thread-{p}" for t, p in COMBINATIONS])
def test_sealed_and_dripping_scenes_more_examples(tmp_path, threads, precision):
    run_worker(tmp_path, threads, precision, "--examples", "30", "--steps", "40", timeout=3600)
