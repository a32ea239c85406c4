"""Spray over an open top (issue 24, taisph.outflow): taken out of the computation and counted, never a reason
to stop a run, unless it is too much of the water (WaterLossError) or it leaked through a wall
(ParticleEscapeError)."""
import warnings

import numpy as np
import pytest

import taisph
from taisph import FluidBlock, Numerics, Scene, Tank
from taisph.errors import ParticleEscapeError, SprayWarning, WaterLossError
from taisph.kinds import Kind
from taisph.simulation import Progress, Simulation
from util import fault_at, small_tank


def _surface_fluid(sim, count=1):
    """Storage indices of the `count` highest fluid particles."""
    kind = sim.particles.get("kind")
    z = sim.particles.get("x")[:, -1]
    z[kind != Kind.FLUID] = -np.inf
    return np.argsort(-z)[:count]


def _put(sim, index, to):
    x = sim.particles.x.to_numpy()
    x[index] = to
    sim.particles.x.from_numpy(x)


def _run_with(tmp_path, fault, at=5, t_end=0.15, spray_limit=0.05, **numerics):
    """The small tank (64 fluid particles: one is 1.6 % of its water, so the limit is raised to 5 %) with
    `fault` before step `at`; returns the simulation, its run file, what `fault` returned and the warnings."""
    sim = Simulation(small_tank(t_end=t_end, spray_limit=spray_limit, **numerics))
    pid = None

    def wrapped(s):
        nonlocal pid
        pid = fault(s)
    fault_at(sim, at, wrapped)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim.run(out=tmp_path / "spray.h5")
    return sim, taisph.read_run(tmp_path / "spray.h5"), pid, caught


def test_a_particle_thrown_over_the_open_top_is_taken_out_and_the_run_goes_on(tmp_path):
    """A fluid particle above the spray level (headroom 0.5 of the tank's 1 m height above its top) is spray: the next step takes
    it out and records it, the run reaches its end, the run file's /out table and step columns say when and
    where, its final state keeps that place with rho = 0, and a SprayWarning is given once."""
    def throw(sim):
        i = int(_surface_fluid(sim)[0])
        _put(sim, i, (0.4, sim.outflow.top + 0.05))
        return int(sim.particles.pid[i])
    sim, run, pid, caught = _run_with(tmp_path, throw)
    assert run.attrs["status"] == "complete"
    assert run.out["pid"].tolist() == [pid]
    assert run.out["step"].tolist() == [5] and run.out["t"][0] == pytest.approx(run.steps["t"][3])
    assert run.out["x"][0, -1] > sim.outflow.top
    assert run.steps["out"].sum() == 1 and run.steps["out"][4] == 1
    assert (run.steps["out_total"][4:] == 1).all() and (run.steps["out_total"][:4] == 0).all()
    assert run.final["rho"][pid] == 0 and run.final["x"][pid, -1] > sim.outflow.top
    fluid = run.final["kind"] == Kind.FLUID
    assert (run.final["rho"][fluid] > 0).sum() == fluid.sum() - 1
    assert sum(issubclass(w.category, SprayWarning) for w in caught) == 1
    assert sim.out_summary() == {"out": 1, "out_fraction": pytest.approx(1 / sim.n_fluid)}


def test_spray_flung_up_by_the_flow_leaves_by_itself(tmp_path):
    """Three surface particles given 6 m/s upward (under the speed limit) in a tank with no headroom: they rise
    through the open top on their own, are counted, and the rest of the water runs on."""
    def fling(sim):
        idx = _surface_fluid(sim, 3)
        v = sim.particles.v.to_numpy()
        v[idx] = (0.0, 6.0)
        sim.particles.v.from_numpy(v)
        return sorted(int(sim.particles.pid[i]) for i in idx)
    sim, run, pids, _ = _run_with(tmp_path, fling, t_end=0.3, headroom=0.0)
    assert run.attrs["status"] == "complete"
    assert sorted(run.out["pid"].tolist()) == pids
    assert (run.out["x"][:, -1] >= sim.outflow.top).all()


def test_spray_that_crosses_the_top_within_a_step_is_still_spray(tmp_path):
    """A particle rising through the spray level while the grid is binned again at r* within the step (forced
    here by a second particle falling at 6 m/s, faster than the CFL speed, so every step re-bins): the grid
    reaches a cell above that level, so the particle is inside it until the next step takes it out."""
    def rise(sim):
        a, b = _surface_fluid(sim, 2)
        x, v = sim.particles.x.to_numpy(), sim.particles.v.to_numpy()
        x[a], v[a] = (0.45, sim.outflow.top - 0.3), (0.0, 4.0)
        x[b], v[b] = (0.15, sim.outflow.top - 0.05), (0.0, -6.0)
        sim.particles.x.from_numpy(x)
        sim.particles.v.from_numpy(v)
        return int(sim.particles.pid[a])
    sim, run, pid, _ = _run_with(tmp_path, rise, t_end=0.3)
    assert run.attrs["status"] == "complete"
    assert pid in run.out["pid"].tolist()
    assert run.steps["rebuilds"][4:].sum() >= 5   # the steps re-bound at r* while it rose


def test_spray_over_a_wall_rim_and_past_its_outer_face_is_spray(tmp_path):
    """A particle above the rim (the walls' top) and beyond a side wall's outer face, still under the grid's top:
    outside the tank, where it can only fall away. Spray, not a leak."""
    def over(sim):
        i = int(_surface_fluid(sim)[0])
        layers = sim.scene.wall_layers
        _put(sim, i, (0.8 + layers * 0.1 + 0.05, 1.1))
        return int(sim.particles.pid[i])
    sim, run, pid, _ = _run_with(tmp_path, over)
    assert run.attrs["status"] == "complete" and run.out["pid"].tolist() == [pid]


def test_a_particle_through_a_wall_below_the_rim_is_still_a_leak(tmp_path):
    """Beyond the grid's side below the rim: the water went through a wall. ParticleEscapeError, nothing counted
    as spray."""
    sim = Simulation(small_tank(t_end=0.3))
    fault_at(sim, 5, lambda s: _put(s, int(_surface_fluid(s)[0]), (s.grid.hi[0] + 0.1, 0.5)))
    with pytest.raises(ParticleEscapeError, match="left the domain"):
        sim.run(out=tmp_path / "leak.h5")
    run = taisph.read_run(tmp_path / "leak.h5")
    assert run.attrs["status"] == "error" and len(run.out["pid"]) == 0


def test_more_spray_than_the_limit_stops_the_run_by_name(tmp_path):
    """Numerics.spray_limit = 0.01: three particles out of the small tank's 64 is 4.7 %: WaterLossError at that
    step, with the run file marked and the three recorded."""
    sim = Simulation(small_tank(t_end=0.3))
    assert sim.n_fluid == 64

    def throw3(s):
        for i in _surface_fluid(s, 3):
            _put(s, int(i), (0.4, s.grid.hi[-1] + 0.05))
    fault_at(sim, 4, throw3)
    with pytest.raises(WaterLossError, match="spray_limit") as e:
        sim.run(out=tmp_path / "loss.h5")
    assert e.value.step == 4 and e.value.where["out"] == 3
    run = taisph.read_run(tmp_path / "loss.h5")
    assert run.attrs["status"] == "error" and "WaterLossError" in run.attrs["error"]
    assert len(run.out["pid"]) == 3


@pytest.mark.slow(seconds=60)   # moved out of the default suite (issue 26); test_restart resumes runs there
def test_a_run_with_spray_taken_out_resumes_with_it_still_out(tmp_path):
    """Spray out at step 5, checkpoints every 0.05 s: resuming from the last checkpoint keeps that particle out
    (and its record), the resumed run goes on, and it matches the uninterrupted run bit for bit."""
    path = tmp_path / "r.h5"

    def throw(sim):
        _put(sim, int(_surface_fluid(sim)[0]), (0.4, sim.grid.hi[-1] + 0.05))

    whole = Simulation(small_tank(t_end=0.3, spray_limit=0.05))
    fault_at(whole, 5, throw)
    whole.run(out=tmp_path / "whole.h5", snapshot_every=0.05)

    first = Simulation(small_tank(t_end=0.3, spray_limit=0.05))
    fault_at(first, 5, throw)
    first.run(t_end=0.2, out=path, snapshot_every=0.05)
    back = Simulation.resume(path)
    assert len(back.out["pid"]) == 1 and int(back.particles.rows[None]) == back.n - 1
    back.run(t_end=0.3, out=path, resume=True)
    run = taisph.read_run(path)
    assert run.attrs["status"] == "complete" and len(run.out["pid"]) == 1
    ref = whole.state_by_pid()
    got = back.state_by_pid()
    assert back.step_count == whole.step_count
    assert np.array_equal(got["x"], ref["x"]) and np.array_equal(got["p"], ref["p"])


def test_the_progress_line_reports_the_spray():
    import io
    meter = Progress(1.0, stream=io.StringIO())
    meter.update(0.5, 10, 20, force=True, out=3, out_fraction=0.012)
    assert "out: 3 particles, 1.2 % of the water" in meter.stream.getvalue()
    meter = Progress(1.0, stream=io.StringIO())
    meter.update(0.5, 10, 20, force=True)
    assert "out:" not in meter.stream.getvalue()


def test_spray_limit_is_checked_as_input():
    with pytest.raises(ValueError, match="spray_limit"):
        Numerics(spray_limit=1.5)
    with pytest.raises(ValueError, match="spray_limit"):
        Numerics(spray_limit=-0.1)


def test_spray_is_taken_out_beside_a_mirror_plane(tmp_path):
    """A 3D half-scene with a plane of symmetry: a particle above the top is taken out (the ghosts are made after
    it) and the run goes on."""
    sc = Scene(name="half", dim=3, dx=0.1, tank=Tank((0, 0, 0), (0.4, 0.3, 0.6)),
               fluid=(FluidBlock((0, 0, 0), (0.4, 0.3, 0.4)),), t_end=0.08, mirror=True,
               numerics=Numerics.from_preset("density_source", spray_limit=0.05))
    sim = Simulation(sc)
    fault_at(sim, 3, lambda s: _put(s, int(_surface_fluid(s)[0]), (0.2, 0.1, s.grid.hi[-1] + 0.05)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SprayWarning)
        sim.run(out=tmp_path / "m.h5")
    run = taisph.read_run(tmp_path / "m.h5")
    assert run.attrs["status"] == "complete" and len(run.out["pid"]) == 1
