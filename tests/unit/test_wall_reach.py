"""Walls made only where fluid can reach (Numerics.wall_particles "reachable", issue 27): the tank's wall sites
beyond 2h of where fluid held off the faces may be are not made; the sums of a step are then the full
lattice's but for their order, and a run whose fluid comes nearer than that clearance stops by name."""
import dataclasses

import numpy as np
import pytest

import taisph
from taisph import Numerics, scenes
from taisph.errors import WallReachError
from taisph.geometry import REACH_TOL, build_particles, reach_box, reach_clearance
from taisph.kernels import SUPPORT
from taisph.kinds import Kind
from taisph.scene import _as_run
from taisph.simulation import Simulation
from util import fault_at, small_tank


def _distance_to_reach(scene, x):
    """Distance from each point of x to where fluid may be (the reach box below the rim, anywhere above it)."""
    lo, hi = reach_box(scene, reach_clearance(scene))
    to_box = np.linalg.norm(np.maximum(np.maximum(lo - x, x - hi), 0.0), axis=1)
    return np.minimum(to_box, np.maximum(scene.tank.hi[-1] - x[:, -1], 0.0))


@pytest.mark.parametrize("make", [
    lambda **kw: scenes.hydrostatic(dim=2, dx=0.05, **kw),
    lambda **kw: scenes.hydrostatic(dim=3, dx=0.05, **kw),
    lambda **kw: scenes.dam_break_wall(dx=0.6 / 12, **kw),
    lambda **kw: scenes.plate_impact(dim=3, dx=0.1, symmetry=True, **kw),
], ids=["still 2D", "still 3D", "dam break", "mirrored plate"])
def test_the_walls_left_out_are_those_beyond_the_support_of_where_fluid_may_be(make):
    """Against the full lattice ("all"): the walls made are a subset of its walls, at the same sites with the same
    reference densities and faces; every site left out lies 2h or more from the reach box, every tank wall
    kept nearer; the third layer goes (h = 1.3 dx: 2.5 dx + the clearance 0.1 dx = 2h), the first two stay."""
    reach, full = make(), make(wall_particles="all")
    a, b = build_particles(reach), build_particles(full)
    assert a.n_fluid == b.n_fluid and np.array_equal(a.x[:a.n_fluid], b.x[:b.n_fluid])
    assert full.numerics.wall_particles == "all" and b.walls_left_out == 0
    assert a.walls_left_out > 0 and a.n + a.walls_left_out == b.n
    key = {tuple(np.round(x / reach.dx, 6)): i for i, x in enumerate(b.x)}
    at = np.array([key[tuple(np.round(x / reach.dx, 6))] for x in a.x])   # every wall made is a full-lattice site
    for f in ("kind", "rho_ref", "rho_open", "face"):
        assert np.array_equal(getattr(a, f), getattr(b, f)[at]), f
    h2 = SUPPORT * reach.h
    assert np.all(_distance_to_reach(reach, a.left_out) >= h2 * (1 - REACH_TOL))
    tank_walls = a.kind == Kind.WALL
    assert np.all(_distance_to_reach(reach, a.x[tank_walls]) < h2)
    # by layer under the bed, away from the sides and the rim
    lo, hi = np.asarray(reach.tank.lo), np.asarray(reach.tank.hi)
    mid = np.all((b.x[:, :-1] > lo[:-1] + 3 * reach.dx) & (b.x[:, :-1] < hi[:-1] - 3 * reach.dx), axis=1)
    depth = np.round((lo[-1] - b.x[:, -1]) / reach.dx - 0.5).astype(int)   # 0, 1, 2: the layers under the bed
    made = np.zeros(b.n, bool)
    made[at] = True
    for layer, expect in ((0, True), (1, True), (2, False)):
        sel = mid & (depth == layer)
        assert sel.any() and np.all(made[sel] == expect), layer


def _by_pid(sim, name):
    pt = sim.particles
    return pt.get_by_pid(name)[:sim.data.n_fluid]


def test_a_step_without_the_unreachable_walls_is_the_full_lattices_to_round_off():
    """The dam break of Zhou/Marrone at H/dx = 12 through its surge (40 steps), with and without the walls
    left out: the fluid's positions, velocities and pressures agree to round-off (the same sums in another
    order), and the run has left fewer particles to step."""
    runs = {}
    for mode in ("reachable", "all"):
        sim = Simulation(scenes.dam_break_wall(dx=0.6 / 12, t_end=1.0, wall_particles=mode))
        for _ in range(40):
            sim.step()
        runs[mode] = sim
    a, b = runs["reachable"], runs["all"]
    assert a.n < b.n and a.t == pytest.approx(b.t, rel=1e-12)
    dx = a.scene.dx
    dxs = np.abs(_by_pid(a, "x") - _by_pid(b, "x")).max()
    dv = np.abs(_by_pid(a, "v") - _by_pid(b, "v")).max()
    p_a, p_b = _by_pid(a, "p"), _by_pid(b, "p")
    scale = 1000.0 * 9.81 * 0.6
    assert dxs < 1e-9 * dx and dv < 1e-9 and np.abs(p_a - p_b).max() < 1e-8 * scale
    assert np.abs(p_b).max() > 0.1 * scale   # a real pressure field was compared


def test_fluid_nearer_a_face_than_the_clearance_stops_the_run_by_name(tmp_path):
    """A fluid particle put 0.05 dx over the bed (the walls were made for a quarter of the contact margin, 0.1 dx):
    WallReachError with the step, the time and the particle, and a readable run file; with every layer made
    the same fault runs on (the contact rule lifts it)."""
    def fault(s):
        x = s.particles.x.to_numpy()
        kind = s.particles.kind.to_numpy()
        i = int(np.flatnonzero(kind == Kind.FLUID)[0])
        x[i, -1] = s.scene.tank.lo[-1] + 0.05 * s.scene.dx
        s.particles.x.from_numpy(x)
    sim = Simulation(small_tank(t_end=0.3))
    fault_at(sim, 4, fault)
    with pytest.raises(WallReachError, match="walled face") as e:
        sim.run(out=tmp_path / "reach.h5")
    assert e.value.step == 4 and "particle" in e.value.where
    assert taisph.read_run(tmp_path / "reach.h5").attrs["status"] == "error"
    sim = Simulation(small_tank(t_end=0.3, wall_particles="all"))
    fault_at(sim, 4, fault)
    sim.run()


def test_reachable_walls_need_the_contact_rule_and_extrapolated_walls():
    """Without a contact margin, or with walls solved like fluid (their rows sum over every layer), the third
    layer takes part: "reachable" is refused by name, "all" accepted; the paper's preset makes every layer,
    and a run file written before the choice existed reads back as "all"."""
    for bad in (dict(wall_contact=0.0), dict(wall_rows="fluid")):
        with pytest.raises(ValueError, match="wall_particles='all'"):
            Numerics(**bad)
        assert Numerics(wall_particles="all", **bad).wall_particles == "all"
    assert Numerics.from_preset("zheng2014").wall_particles == "all"
    assert Numerics().wall_particles == "reachable"
    old = {f.name: getattr(Numerics(), f.name) for f in dataclasses.fields(Numerics) if f.name != "wall_particles"}
    assert _as_run(old)["wall_particles"] == "all"
