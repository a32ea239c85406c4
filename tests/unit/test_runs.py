"""Run files, the CLI, and runs that go wrong: each stops with a named error and leaves a readable run file."""
import subprocess
import sys

import h5py
import numpy as np
import pytest

import taisph
from taisph import FluidBlock, Numerics, Scene, SolidBox, Tank, cg
from taisph.errors import (NonFiniteError, PairCapacityError, ParticleEscapeError, PressureSolveError,
                           RunawayError, TimeStepCollapseError)
from taisph.kinds import Kind
from taisph.simulation import Simulation
from util import cli, fault_at, small_tank


def test_run_file_round_trip_holds_scene_backend_steps_and_probes(tmp_path, backend):
    sc = small_tank(t_end=0.3)
    sim = Simulation(sc).run(out=tmp_path / "run.h5", flush_every=3)
    run = taisph.read_run(tmp_path / "run.h5")
    assert run.scene == sc
    assert run.attrs["status"] == "complete"
    assert run.attrs["arch"] == backend.arch and run.attrs["precision"] == backend.precision
    assert run.attrs["taisph_version"] == taisph.__version__
    n = sim.step_count
    for col in ("t", "dt", "cg_iters", "cg_residual", "elapsed_neighbour", "elapsed_operators", "elapsed_pressure"):
        assert run.steps[col].shape == (n,)
    assert 0.3 <= run.steps["t"][-1] < 0.3 + run.steps["dt"][-1] + 1e-12
    assert np.all(np.diff(run.steps["t"]) > 0)
    assert np.allclose(np.cumsum(run.steps["dt"]), run.steps["t"])
    assert run.probes["bed"].shape == (n,) and run.t.shape == (n,)
    # the still-water gauge reads the water's depth (the top of the highest particle: centre + dx/2)
    assert run.gauges["surface"].shape == (n,)
    assert np.abs(run.gauges["surface"] - 0.8).max() < 0.1 * sc.dx
    assert np.allclose(run.final["x"], sim.state_by_pid()["x"])


def test_reading_something_that_is_not_a_run_file_is_a_clear_error(tmp_path):
    (tmp_path / "junk.h5").write_bytes(b"not hdf5 at all")
    with pytest.raises(ValueError, match="not a readable HDF5 run file"):
        taisph.read_run(tmp_path / "junk.h5")
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(ValueError, match="not a taisph run file"):
        taisph.read_run(tmp_path / "other.h5")


def test_non_converging_solve_stops_the_run_and_leaves_a_valid_file(tmp_path):
    sim = Simulation(small_tank(cg_max_iter=2, t_end=1.0))
    with pytest.raises(PressureSolveError):
        sim.run(out=tmp_path / "bad.h5")
    run = taisph.read_run(tmp_path / "bad.h5")
    assert run.attrs["status"] == "error"
    assert "PressureSolveError" in run.attrs["error"] and "step 1" in run.attrs["error"]
    assert "x" in run.final


def test_nan_velocity_stops_with_the_particle_named(tmp_path):
    sim = Simulation(small_tank(t_end=1.0))
    v = sim.particles.v.to_numpy()
    v[3] = np.nan
    sim.particles.v.from_numpy(v)
    bad_pid = int(sim.particles.pid[3])
    with pytest.raises(NonFiniteError) as e:
        sim.run(out=tmp_path / "nan.h5")
    assert e.value.step == 1 and e.value.where["particle"] == bad_pid
    assert taisph.read_run(tmp_path / "nan.h5").attrs["status"] == "error"


def _runaway(tmp_path, error, match, **numerics):
    """A 2D dam break (a/dx = 10) with `numerics` that stops with `error`: the raised error, its run file and
    the final fluid speeds (-1 elsewhere), after checking that the file is marked and the error names the
    fastest fluid particle."""
    sim = Simulation(taisph.scenes.dam_break(dim=2, dx=0.146 / 10, t_end=0.3, **numerics))
    with pytest.raises(error, match=match) as e:
        sim.run(out=tmp_path / "fast.h5")
    run = taisph.read_run(tmp_path / "fast.h5")
    assert run.attrs["status"] == "error" and error.__name__ in run.attrs["error"]
    speed = np.linalg.norm(run.final["v"], axis=1)
    speed[run.final["kind"] != Kind.FLUID] = -1.0
    assert e.value.where["particle"] == int(np.argmax(speed))
    return sim, e.value, run, speed


def test_a_collapsing_time_step_stops_the_run_and_names_the_fastest_particle(tmp_path):
    """Numerics.dt_floor: a CFL step under that fraction of the other limits stops the run with
    TimeStepCollapseError naming the fastest fluid particle, and the run file is marked. The floor is raised to
    0.9 here so that the dam break's own front (faster than C sqrt(g h) / (0.9 F), 0.48 m/s at dx = a/10 with
    the default preset) trips it; the default 0.01 would need about 43 m/s, and the same run with it goes on
    past that time."""
    sim, e, run, speed = _runaway(tmp_path, TimeStepCollapseError, "time step collapsed", dt_floor=0.9)
    num = sim.scene.numerics   # C h / u < dt_floor F sqrt(h / g) once u > C sqrt(g h) / (dt_floor F)
    assert speed.max() > num.courant * np.sqrt(9.81 * sim.h) / (num.dt_floor * num.force_factor)
    plain = Simulation(taisph.scenes.dam_break(dim=2, dx=0.146 / 10, t_end=0.3))
    plain.run(t_end=e.time + 0.02)
    assert plain.t > e.time


def test_a_particle_faster_than_the_speed_limit_stops_the_run_and_is_named(tmp_path):
    """Numerics.speed_limit: a fluid particle faster than that many sqrt(g D) (D the fluid's initial vertical
    extent + dx: the column's 2a) stops the run with RunawayError naming it. At 0.8 sqrt(g 2a) = 1.35 m/s the
    dam break's own front trips it (the surge runs at up to sqrt(2) sqrt(g 2a)); the default 10 would need
    17 m/s, and 0 turns the guard off."""
    a = 0.146
    sim, e, run, speed = _runaway(tmp_path, RunawayError, "speed_limit", speed_limit=0.8)
    assert sim.speed_cap == pytest.approx(0.8 * np.sqrt(9.81 * 2 * a), rel=1e-9)
    assert speed.max() > sim.speed_cap
    assert run.steps["max_speed"][:-1].max() <= sim.speed_cap < run.steps["max_speed"][-1]
    default = Simulation(taisph.scenes.dam_break(dim=2, dx=a / 10, t_end=0.3)).speed_cap
    assert default == pytest.approx(10.0 * np.sqrt(9.81 * 2 * a), rel=1e-9)
    assert Simulation(taisph.scenes.dam_break(dim=2, dx=a / 10, t_end=0.3, speed_limit=0.0)).speed_cap == np.inf


def _move(sim, index, to):
    x = sim.particles.x.to_numpy()
    x[index] = to
    sim.particles.x.from_numpy(x)


def _first_fluid(sim, count=1):
    return np.flatnonzero(sim.particles.kind.to_numpy()[: sim.n] == Kind.FLUID)[:count]


@pytest.mark.parametrize("fault,error,where", [
    # a fluid particle thrown 100 m away: the grid has no cell for it
    (lambda sim: _move(sim, _first_fluid(sim), (100.0, 0.4)), ParticleEscapeError, "position"),
    # all the water squeezed onto one point: the neighbour list needs far more pairs than were preallocated
    pytest.param(lambda sim: _move(sim, _first_fluid(sim, 10**6), (0.4, 0.4)), PairCapacityError, "neighbours",
                 marks=pytest.mark.slow(seconds=25)),
])
def test_a_run_that_goes_wrong_mid_run_keeps_its_checkpoints_and_resumes(tmp_path, fault, error, where):
    """A fault at step 30 stops the run with the named error (step and time in the message, where in its
    fields); the run file is marked with the error, holds the state it stopped in and every checkpoint before
    it, and a run resumed from the last checkpoint goes on."""
    path = tmp_path / "fault.h5"
    sim = Simulation(small_tank(t_end=1.0))
    fault_at(sim, 30, fault)
    with pytest.raises(error) as e:
        sim.run(out=path, snapshot_every=0.05)
    assert e.value.step == 30 and "at step 30, t = " in str(e.value)
    assert where in e.value.where
    run = taisph.read_run(path)
    assert run.attrs["status"] == "error" and error.__name__ in run.attrs["error"]
    assert "x" in run.final and len(run.steps["step"]) == 29
    assert len(run.snapshot_t) >= 2 and run.snapshot_step[-1] <= 29
    back = Simulation.resume(path)
    assert back.step_count == run.snapshot_step[-1]
    back.run(t_end=back.t + 0.05, out=path, resume=True)
    assert taisph.read_run(path).attrs["status"] == "complete"


def test_a_solve_that_stops_making_progress_stops_before_the_cap(tmp_path, monkeypatch):
    """The stagnation rule: a solve whose best residual has not fallen by STAGNATION_FACTOR within
    STAGNATION_WINDOW iterations stops as stagnated, before the iteration cap, and the error names the unknown
    with the largest residual. The rule's own parameters make it certain on any CPU (where the f64 round-off
    floor lies against cg_tol = 1e-14 is not): a factor of 0 counts no progress as enough, so the first solve
    stops after exactly the window's 5 iterations."""
    monkeypatch.setattr(cg, "STAGNATION_WINDOW", 5)
    monkeypatch.setattr(cg, "STAGNATION_FACTOR", 0.0)
    sim = Simulation(small_tank(cg_tol=1e-14, t_end=1.0, cg_preconditioner="jacobi"))
    with pytest.raises(PressureSolveError, match=r"did not converge \(stagnation\) at step 1,") as e:
        sim.run(out=tmp_path / "stag.h5")
    assert e.value.where["iterations"] == 5 < sim.scene.numerics.cg_max_iter
    assert "particle" in e.value.where and len(e.value.where["position"]) == 2
    assert taisph.read_run(tmp_path / "stag.h5").attrs["status"] == "error"


def test_water_cut_off_from_the_air_is_anchored_when_asked(tmp_path):
    """isolated_water="anchor": the sealed tank's water is found cut off from its graph before every solve (not
    after a failed one, which depended on how CG's round-off went on a given CPU: issue 24), one particle of it
    is set to p = 0 every step, and the run goes on with confirmed solves and a hydrostatic column below the
    anchor."""
    from test_guards import sealed_tank
    sc = sealed_tank(Numerics(isolated_water="anchor"))
    sim = Simulation(sc)
    sim.run(out=tmp_path / "lid.h5", max_steps=5)
    run = taisph.read_run(tmp_path / "lid.h5")
    assert (run.steps["anchored"] == 1).all() and (run.steps["cg_residual"] <= np.maximum(run.steps["cg_tolerance"], run.steps["cg_floor"])).all()
    p = sim.state_by_pid()["p"]
    assert np.isfinite(p).all() and p.max() > 0.5 * 1000 * 9.81 * 0.6  # a hydrostatic column below the anchor


def test_a_damaged_run_file_is_a_clear_error(tmp_path):
    path = tmp_path / "run.h5"
    Simulation(small_tank(t_end=0.2)).run(out=path, snapshot_every=0.05)
    data = path.read_bytes()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[: len(data) // 2])  # a copy that stopped half way
    with pytest.raises(ValueError, match="cut.h5 is (not a readable HDF5|a damaged taisph) run file"):
        taisph.read_run(cut)
    gone = tmp_path / "gone.h5"
    gone.write_bytes(data)
    with h5py.File(gone, "a") as f:
        del f["steps"]
    with pytest.raises(ValueError, match="gone.h5 is a damaged taisph run file .*steps"):
        taisph.read_run(gone)
    bad = tmp_path / "bad.h5"
    bad.write_bytes(data)
    with h5py.File(bad, "a") as f:
        f.attrs["scene"] = "{not json"
    with pytest.raises(ValueError, match="bad.h5: its scene does not parse"):
        taisph.read_run(bad)
    with pytest.raises(ValueError, match="gone.h5 is a damaged"):
        Simulation.resume(gone)


def test_cli_lists_scenes_and_runs_one(tmp_path):
    out = cli("scenes")
    assert out.returncode == 0 and "hydrostatic" in out.stdout
    out = cli("run", "hydrostatic", "--dx", "0.1", "--t-end", "0.1", "--arch", "cpu", "--out", str(tmp_path / "c.h5"))
    assert out.returncode == 0, out.stderr
    run = taisph.read_run(tmp_path / "c.h5")
    assert run.attrs["status"] == "complete" and run.scene.dx == 0.1


def test_cli_bad_input_is_a_one_line_error_before_any_compute(tmp_path):
    out = cli("run", "hydrostatic", "--dx", "0.5", "--out", str(tmp_path / "x.h5"))
    assert out.returncode == 2
    assert "use dx <=" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "x.h5").exists()


def test_hydrostatic_demo_runs_and_writes_its_run_file(tmp_path):
    import pathlib
    demo = pathlib.Path(__file__).resolve().parents[2] / "demos" / "hydrostatic.py"
    out = subprocess.run([sys.executable, str(demo), "--dx", "0.04", "--t-end", "0.2", "--arch", "cpu",
                          "--out", str(tmp_path / "demo")], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "bed probe" in out.stdout and "particle-steps/s" in out.stdout
    assert taisph.read_run(tmp_path / "demo" / "run.h5").attrs["status"] == "complete"


def test_progress_line_refreshes_on_a_terminal_and_prints_plain_lines_in_a_log():
    import io

    from taisph.simulation import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    p = Progress(1.0, stream=tty)
    p.update(0.25, 10, 42, force=True)
    p.update(0.5, 20, 40, force=True)
    p.close()
    text = tty.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and text.count("\n") == 1
    assert "t = 0.5000/1 s" in text and "CG 40" in text and "steps/s" in text and "ETA" in text
    log = io.StringIO()
    p = Progress(1.0, stream=log, every_s=3600)
    p.update(0.25, 10, 42)   # the first line comes at once
    p.update(0.5, 20, 40)    # then one per every_s of wall time
    p.update(1.0, 40, 40, force=True)
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in log.getvalue() and "ETA 0 s" in lines[-1]
