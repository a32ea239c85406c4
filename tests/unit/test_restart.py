"""Snapshots, checkpoints and restart: a run continued from its last snapshot repeats an uninterrupted run."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import taisph
from taisph.io import read_snapshot
from taisph.simulation import Simulation
from util import cli, small_tank


def test_snapshots_hold_the_state_at_their_times(tmp_path):
    sim = Simulation(small_tank(t_end=0.3))
    first = sim.state_by_pid()
    sim.run(out=tmp_path / "s.h5", snapshot_every=0.1)
    run = taisph.read_run(tmp_path / "s.h5")
    # t = 0, one after each 0.1 s crossed, and the end
    assert run.snapshot_t[0] == 0.0 and run.snapshot_step[0] == 0
    assert len(run.snapshot_t) == 4 and run.snapshot_step[-1] == sim.step_count
    assert np.all(np.diff(run.snapshot_t) > 0)
    assert np.allclose(np.floor(run.snapshot_t[1:3] / 0.1), [1, 2])
    s0 = read_snapshot(tmp_path / "s.h5", 0)
    assert np.array_equal(s0["x"], first["x"]) and np.array_equal(s0["kind"], first["kind"])
    last = run.snapshot(time=0.3)
    for name in ("x", "v", "p", "rho"):
        assert np.array_equal(last[name], run.final[name]), name
    # a snapshot's time is that of its step
    k = int(run.snapshot_step[1])
    assert run.snapshot_t[1] == run.steps["t"][k - 1]


def test_snapshot_selection_errors_are_clear(tmp_path):
    Simulation(small_tank(t_end=0.1)).run(out=tmp_path / "s.h5", snapshot_every=0.05)
    with pytest.raises(ValueError, match="outside the snapshots' span"):
        read_snapshot(tmp_path / "s.h5", time=5.0)
    with pytest.raises(ValueError, match="out of range"):
        read_snapshot(tmp_path / "s.h5", 99)
    Simulation(small_tank(t_end=0.1)).run(out=tmp_path / "none.h5")
    with pytest.raises(ValueError, match="no particle snapshots"):
        read_snapshot(tmp_path / "none.h5")
    with pytest.raises(ValueError, match="no checkpoint to resume from"):
        Simulation.resume(tmp_path / "none.h5")


@pytest.mark.slow  # about 40 s; the killed-run test in the default suite also checks the resumed series against the uninterrupted one
def test_resume_in_process_repeats_the_uninterrupted_run(tmp_path):
    sc = small_tank(t_end=0.3)
    ref = Simulation(sc).run(out=tmp_path / "ref.h5", snapshot_every=0.1, flush_every=3)
    Simulation(sc).run(out=tmp_path / "cut.h5", snapshot_every=0.1, flush_every=3, max_steps=ref.step_count // 2)
    part = taisph.read_run(tmp_path / "cut.h5")
    sim = Simulation.resume(tmp_path / "cut.h5")
    assert sim.step_count == part.snapshot_step[-1] and sim.t == part.snapshot_t[-1]
    sim.run(out=tmp_path / "cut.h5", resume=True)
    assert_same_run(taisph.read_run(tmp_path / "ref.h5"), taisph.read_run(tmp_path / "cut.h5"))


def assert_same_run(a, b):
    """A resumed run b repeats the uninterrupted run a: same steps, times, series and final state."""
    assert b.attrs["status"] == "complete"
    assert np.array_equal(a.steps["step"], b.steps["step"])
    np.testing.assert_allclose(b.t, a.t, rtol=1e-12)
    np.testing.assert_allclose(b.probes["bed"], a.probes["bed"], rtol=1e-9, atol=1e-9 * 1000 * 9.81 * 0.8)
    np.testing.assert_allclose(b.gauges["surface"], a.gauges["surface"], atol=1e-12)
    np.testing.assert_allclose(b.final["x"], a.final["x"], atol=1e-12)


@pytest.mark.slow(seconds=35)  # long: the slow suite
def test_a_run_killed_mid_write_is_readable_and_resumes_to_the_uninterrupted_series(tmp_path):
    """SIGKILL at an arbitrary moment (the writer flushes every 50 steps and snapshots every 0.1 s), then
    `--resume`: the probe series equal an uninterrupted run's within round-off."""
    killed = tmp_path / "killed.h5"
    env = dict(os.environ, TI_SKIP_VERSION_CHECK="ON")
    proc = subprocess.Popen([sys.executable, "-m", "taisph", "run", "hydrostatic", "--dx", "0.05", "--t-end", "50",
                             "--snapshot-every", "0.1", "--arch", "cpu", "--quiet", "--out", str(killed)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 300
        while time.time() < deadline:
            time.sleep(0.2)
            if killed.exists():
                try:
                    if len(taisph.read_run(killed).snapshot_t) >= 3:
                        break
                except ValueError:  # the file is being created
                    pass
            assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.37)  # an arbitrary moment, likely between flushes
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    partial = taisph.read_run(killed)
    assert partial.attrs["status"] == "running"
    assert len(partial.snapshot_t) >= 3 and len(partial.t) >= partial.snapshot_step[-1]
    t_end = float(partial.snapshot_t[-1]) + 0.15
    out = cli("run", "--resume", str(killed), "--t-end", f"{t_end}", "--arch", "cpu", "--quiet")
    assert out.returncode == 0, out.stderr
    ref = tmp_path / "ref.h5"
    out = cli("run", "hydrostatic", "--dx", "0.05", "--t-end", f"{t_end}", "--snapshot-every", "0.1", "--arch", "cpu",
              "--quiet", "--out", str(ref))
    assert out.returncode == 0, out.stderr
    assert_same_run(taisph.read_run(ref), taisph.read_run(killed))


def test_cli_resume_needs_no_scene(tmp_path):
    out = cli("run", "hydrostatic", "--resume", str(tmp_path / "x.h5"), "--arch", "cpu")
    assert out.returncode == 2 and "give no scene name" in out.stderr
    out = cli("run", "--resume", str(tmp_path / "missing.h5"), "--arch", "cpu")
    assert out.returncode == 2 and "not a readable HDF5 run file" in out.stderr


def test_a_run_file_with_the_old_timing_column_names_reads_and_resumes(tmp_path):
    """Run files written before the rename name the step's wall-clock seconds wall_neighbour, wall_operators,
    wall_pressure and wall_step (io.STEP_COLUMN_ALIASES). Such a file reads with the new names (and answers to
    the old ones), and a resumed run goes on writing into its own old-named datasets, every column as long as
    the step column."""
    import h5py
    from taisph.io import STEP_COLUMN_ALIASES

    sc = small_tank(t_end=0.2)
    path = tmp_path / "old.h5"
    sim = Simulation(sc).run(out=path, snapshot_every=0.05, flush_every=3, max_steps=6)
    with h5py.File(path, "a") as f:
        for old, new in STEP_COLUMN_ALIASES.items():
            f["steps"].move(new, old)
    run = taisph.read_run(path)
    assert set(STEP_COLUMN_ALIASES.values()) <= set(run.steps) and not set(STEP_COLUMN_ALIASES) & set(run.steps)
    assert run.steps["wall_step"] is run.steps["elapsed_step"] and "wall_step" in run.steps
    assert np.all(run.steps["elapsed_step"] > 0) and len(run.steps["elapsed_step"]) == sim.step_count
    resumed = Simulation.resume(path)
    resumed.run(out=path, resume=True)
    run = taisph.read_run(path)
    with h5py.File(path, "r") as f:
        assert not set(STEP_COLUMN_ALIASES.values()) & set(f["steps"])   # written into the old datasets
    assert run.attrs["status"] == "complete" and run.steps["t"][-1] >= 0.2
    n = len(run.steps["step"])
    assert n > 6 and all(len(run.steps[name]) == n for name in STEP_COLUMN_ALIASES.values())
    assert np.all(run.steps["elapsed_step"] > 0)
