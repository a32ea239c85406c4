"""The pressure solve's guards (issue 24): cut-off water found from the PPE's graph before any CG iteration, CG's
stop confirmed by the true residual, and no pressure, probe, sensor, force or gauge outside its physical bound
reaching a run file.

Every scene here is built so that what it tests is certain from its geometry, not from how round-off goes on a
given CPU: water sealed under a lid has no free-surface particle at all, so its PPE is singular whatever the
arithmetic."""
import numpy as np
import pytest

import taisph
from taisph import FluidBlock, Numerics, Scene, SolidBox, Tank, pressure
from taisph.errors import PressureSolveError, ResultError, SimulationError
from taisph.pressure import Isolation, PressureSolver
from taisph.simulation import Simulation
from util import small_tank


def sealed_tank(numerics=None):
    """0.8 m of water under a solid lid (2D, dx = 0.1 m): no free surface, so no Dirichlet particle."""
    return Scene(name="lid", dim=2, dx=0.1, tank=Tank((0, 0), (0.8, 1.2)), fluid=(FluidBlock((0, 0), (0.8, 0.8)),),
                 solids=(SolidBox((0, 0.8), (0.8, 1.2)),), t_end=0.5, numerics=numerics or Numerics())


def two_sealed_basins(numerics=None):
    """Two basins of water, each under its own lid, parted by a solid 0.4 m (4 dx) thick: wider than the kernel
    support 2h = 0.26 m plus a wall row's reach, so no chain of couplings joins them. Two cut-off bodies."""
    return Scene(name="basins", dim=2, dx=0.1, tank=Tank((0, 0), (1.2, 1.2)),
                 fluid=(FluidBlock((0, 0), (0.4, 0.8)), FluidBlock((0.8, 0), (1.2, 0.8))),
                 solids=(SolidBox((0.4, 0), (0.8, 1.2)), SolidBox((0, 0.8), (0.4, 1.2)),
                         SolidBox((0.8, 0.8), (1.2, 1.2))),
                 t_end=0.5, numerics=numerics or Numerics())


def half_lid(numerics=None):
    """A lid over half of the water: the other half's free surface grounds all of it."""
    return Scene(name="half_lid", dim=2, dx=0.1, tank=Tank((0, 0), (1.2, 1.2)), fluid=(FluidBlock((0, 0), (1.2, 0.8)),),
                 solids=(SolidBox((0, 0.8), (0.6, 1.2)),), t_end=0.5, numerics=numerics or Numerics())


def _no_solve(monkeypatch):
    def refuse(self, pairs):
        raise AssertionError("CG was called on a system already known to be singular")
    monkeypatch.setattr(PressureSolver, "solve", refuse)


def test_sealed_water_is_named_before_any_cg_iteration(monkeypatch):
    """isolated_water="error": the sealed tank's cut-off water is found from the graph and the run stops with
    PressureSolveError at step 1, naming the unknowns, the bodies and a particle, without calling CG."""
    _no_solve(monkeypatch)
    sim = Simulation(sealed_tank())
    with pytest.raises(PressureSolveError, match=r"cut off from every free-surface .* 1 body .* at step 1") as e:
        sim.run()
    n_unknown = int(sim.particles.get("unknown").sum())
    assert e.value.where["unknowns"] == n_unknown > 0   # every unknown is cut off: there is no p = 0 particle
    assert e.value.where["bodies"] == 1
    assert "particle" in e.value.where and len(e.value.where["position"]) == 2


def test_each_cut_off_body_is_anchored_every_step(tmp_path):
    """isolated_water="anchor": each of the two sealed basins gets one particle at p = 0 every step, before the
    solve, and the run goes on with every solve confirmed by its true residual and hydrostatic pressures
    below each anchor."""
    sc = two_sealed_basins(Numerics(isolated_water="anchor"))
    sim = Simulation(sc)
    sim.run(out=tmp_path / "basins.h5", max_steps=5)
    run = taisph.read_run(tmp_path / "basins.h5")
    assert (run.steps["anchored"] == 2).all()
    assert (run.steps["cut_off"] > 0).all()
    assert (run.steps["cg_residual"] <= np.maximum(run.steps["cg_tolerance"], run.steps["cg_floor"])).all()
    state = sim.state_by_pid()
    fluid = state["kind"] == taisph.Kind.FLUID
    p, x = state["p"][fluid], state["x"][fluid]
    assert np.isfinite(p).all()
    for left in (True, False):   # each basin carries a water column under its anchor
        side = (x[:, 0] < 0.6) == left
        assert p[side].max() > 0.5 * 1000 * 9.81 * 0.6


def test_water_with_a_free_surface_is_never_cut_off(tmp_path):
    """Half a lid: the open half's free surface grounds the water under the lid through the couplings."""
    sim = Simulation(half_lid())
    sim.run(out=tmp_path / "half.h5", max_steps=5)
    run = taisph.read_run(tmp_path / "half.h5")
    assert (run.steps["cut_off"] == 0).all() and (run.steps["anchored"] == 0).all()


def test_the_graph_detection_matches_a_numpy_connected_components():
    """find_isolated's label propagation agrees with scipy-free numpy union-find over the same couplings: the
    cut-off set is the union of the components with no coupling to a Dirichlet particle."""
    sim = Simulation(two_sealed_basins(Numerics(isolated_water="anchor")))
    sim.step()
    ppe, pt = sim.ppe, sim.particles
    sim.particles.unknown.fill(1)
    ppe.classify(sim.pairs)
    ppe.assemble(sim.pairs, 1e-3)
    iso = ppe.find_isolated(sim.pairs, anchor=False)
    n = int(pt.rows[None])
    start, count = sim.pairs.start.to_numpy()[:n], sim.pairs.count.to_numpy()[:n]
    slots = np.concatenate([np.arange(a, a + c) for a, c in zip(start, count)])   # row i: start[i] + [0, count[i])
    j = sim.pairs.j.to_numpy()[slots]
    c = ppe.coef.to_numpy()[slots]
    i = np.repeat(np.arange(n), count)
    unk = pt.unknown.to_numpy()[:n].astype(bool)
    parent = np.arange(n)

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a
    for a, b in zip(i[(c > 0) & unk[i] & unk[j]], j[(c > 0) & unk[i] & unk[j]]):
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([root(a) for a in range(n)])
    grounded_roots = set(roots[i[(c > 0) & unk[i] & ~unk[j]]].tolist())
    cut = unk & ~np.isin(roots, list(grounded_roots))
    assert iso.unknowns == int(cut.sum()) > 0
    assert iso.bodies == len(set(roots[cut].tolist())) == 2
    label = ppe.label.to_numpy()[:n]
    assert np.array_equal(label >= 0, cut)
    for r in set(roots[cut].tolist()):   # one label per component: its smallest index
        members = np.flatnonzero(roots == r)
        assert (label[members] == members.min()).all()


def test_a_singular_system_that_slips_past_detection_never_lands_as_data(monkeypatch, tmp_path):
    """With the detection switched off (as before issue 24), CG on the sealed tank's singular system either
    breaks down, stagnates, fails its true-residual check, or returns a pressure of the null space (-2e16 Pa on
    an AMD EPYC): whichever happens on this CPU, the run stops with PressureSolveError and the run file says so.
    No step of the file holds a pressure beyond the bound."""
    monkeypatch.setattr(PressureSolver, "find_isolated", lambda self, pairs, anchor: Isolation())
    sim = Simulation(sealed_tank())
    try:
        sim.run(out=tmp_path / "lid.h5", max_steps=20)
    except PressureSolveError:
        pass
    run = taisph.read_run(tmp_path / "lid.h5")
    cap = sim.pressure_cap(float(np.max(run.steps["max_speed"], initial=0.0)) + 10.0)
    assert (np.abs(run.steps["p_max"]) <= cap).all()
    if run.attrs["status"] != "error":   # it went on: then every step's pressure was bounded and finite
        assert np.isfinite(sim.state_by_pid()["p"]).all()


def _spoil_cg_stops(monkeypatch, times):
    """Spoil the pressure (scale it by 1.01, as a recurrence drifted by round-off would leave it) after each of
    the first `times` CG stops."""
    plain = PressureSolver._iterate
    calls = {"n": 0}

    def spoiled(self, pairs, rz, rnorm, bnorm, it):
        out = plain(self, pairs, rz, rnorm, bnorm, it)
        calls["n"] += 1
        if calls["n"] <= times:
            p = self.pt.p.to_numpy()
            p[: self.pt.rows[None]] *= 1.01
            self.pt.p.from_numpy(p)
        return out
    monkeypatch.setattr(PressureSolver, "_iterate", spoiled)


def test_a_stop_the_true_residual_does_not_confirm_restarts_cg(monkeypatch):
    """Residual replacement: a CG stop whose pressure is then spoiled fails the f64 true-residual check; CG
    restarts from b - A p and converges for real."""
    _spoil_cg_stops(monkeypatch, 1)
    sim = Simulation(small_tank(t_end=1.0))
    st = sim.step()
    assert st["cg_restarts"] == 1
    assert st["cg_residual"] <= max(st["cg_tolerance"], st["cg_floor"])


def test_a_solve_the_true_residual_never_confirms_stops_by_name(monkeypatch):
    _spoil_cg_stops(monkeypatch, 10 ** 6)
    sim = Simulation(small_tank(t_end=1.0))
    with pytest.raises(PressureSolveError, match=r"did not converge \(true residual\) at step 1") as e:
        sim.step()
    assert "particle" in e.value.where


def test_the_true_residual_is_b_minus_a_p():
    """true_residual against the assembled matrix in numpy, for the solved and for a perturbed pressure."""
    from util import assembled_matrix
    sim = Simulation(small_tank(t_end=1.0))
    sim.step()
    ppe = sim.ppe
    A, b, p = assembled_matrix(sim)
    bnorm = np.linalg.norm(b)
    true, floor = ppe.true_residual(sim.pairs, bnorm)
    assert true == pytest.approx(np.linalg.norm(b - A @ p) / bnorm, rel=1e-6, abs=1e-12)
    assert 0 < floor < 1e-9   # f64 on the CPU: the rounding floor is far under cg_tol


def test_still_water_lies_within_the_tightest_pressure_bound(tmp_path):
    """Numerics.pressure_bound at its minimum, 1: the cap is rho0 (g Z + u^2) with Z the grid's height, and still
    water's hydrostatic pressure (rho0 g d, d < Z) lies within it: the bound refuses nothing physical."""
    sc = small_tank(t_end=1.0, pressure_bound=1.0, headroom=0.0)
    sim = Simulation(sc)
    cap = sim.pressure_cap(0.0)
    assert cap == pytest.approx(1000 * 9.81 * (sim.grid.hi[-1] - sim.grid.lo[-1]))
    sim.run(out=tmp_path / "ok.h5", max_steps=3)   # hydrostatic water is inside rho0 g Z
    run = taisph.read_run(tmp_path / "ok.h5")
    assert (run.steps["p_max"] <= cap).all() and (run.steps["p_max"] > 0.5 * 1000 * 9.81 * 0.8).all()


def test_an_absurd_pressure_stops_the_run_naming_the_particle(monkeypatch, tmp_path):
    """A solve whose answer holds one absurd pressure (injected after CG) stops the run with PressureSolveError
    naming that particle; the run file is marked and its steps hold no such pressure."""
    plain = PressureSolver.solve

    def absurd(self, pairs, *args):
        info = plain(self, pairs, *args)
        p = self.pt.p.to_numpy()
        p[7] = -2e16
        self.pt.p.from_numpy(p)
        return info
    monkeypatch.setattr(PressureSolver, "solve", absurd)
    sim = Simulation(small_tank(t_end=1.0))
    with pytest.raises(PressureSolveError, match="outside the physical bound") as e:
        sim.run(out=tmp_path / "absurd.h5")
    assert e.value.step == 1
    run = taisph.read_run(tmp_path / "absurd.h5")
    assert run.attrs["status"] == "error" and "PressureSolveError" in run.attrs["error"]
    assert len(run.steps["step"]) == 0
    assert isinstance(e.value, SimulationError)
    assert e.value.where["pressure"] == "2e+16 Pa" and "particle" in e.value.where


def test_a_non_finite_probe_reading_stops_the_run(monkeypatch):
    """A probe that reads NaN (here injected into the sampler's answer) is a ResultError, never a run-file row."""
    from taisph.probes import ProbeSampler
    plain = ProbeSampler.sample

    def nan_probe(self):
        out = plain(self)
        out[:] = np.nan
        return out
    monkeypatch.setattr(ProbeSampler, "sample", nan_probe)
    sim = Simulation(small_tank(t_end=1.0))
    with pytest.raises(ResultError, match="probe 'bed' read nan"):
        sim.step()


def test_the_pressure_bound_is_checked_as_input():
    with pytest.raises(ValueError, match="pressure_bound"):
        Numerics(pressure_bound=0.5)
    with pytest.raises(ValueError, match="pressure_bound"):
        Numerics(pressure_bound=float("inf"))


@pytest.mark.slow(seconds=25)   # 3D; the 2D cut-off tests stay in the default suite (issue 26)
def test_a_cut_off_body_is_named_in_3d_and_with_a_mirror_plane():
    """The graph pass reads a mirror ghost's unknown as its source's: a sealed 3D box with the y = lo face a
    plane of symmetry is one cut-off body, as the whole box would be."""
    sc = Scene(name="lid3", dim=3, dx=0.1, tank=Tank((0, 0, 0), (0.4, 0.3, 0.7)),
               fluid=(FluidBlock((0, 0, 0), (0.4, 0.3, 0.4)),), solids=(SolidBox((0, 0, 0.4), (0.4, 0.3, 0.7)),),
               t_end=0.5, mirror=True,
               numerics=Numerics.from_preset("density_source", isolated_water="anchor"))
    sim = Simulation(sc)
    st = sim.step()
    assert st["anchored"] == 1 and st["cut_off"] > 0
    assert np.isfinite(sim.state_by_pid()["p"]).all()
