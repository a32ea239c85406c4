"""The stability suite (issue 6). Fast: the health measures of taisph.stability against states with known
answers. Slow: the suite's findings (docs/stability.md, "The stability suite"), each run at the size the report
quotes; `python demos/stability.py` reruns them all and draws the charts."""
import math

import numpy as np
import pytest

from taisph import presets
from taisph import stability as S
from taisph.kinds import Kind
from util import lattice


def test_nearest_distances_equal_brute_force():
    rng = np.random.default_rng(1)
    for dim in (2, 3):
        x = rng.uniform(0, 1, (1500, dim))
        targets = np.concatenate([x[:200], rng.uniform(0, 1, (50, dim))])  # own points and others
        d = S.nearest_distances(x, targets, 0.1)
        full = np.linalg.norm(targets[:, None] - x[None], axis=-1)
        full[full == 0] = np.inf
        want = full.min(1)
        want[want > 0.1] = np.inf
        assert np.array_equal(np.isinf(d), np.isinf(want))
        assert np.allclose(d[np.isfinite(d)], want[np.isfinite(want)], rtol=0, atol=1e-12)


def state(x, kind=None, **fields):
    kind = np.full(len(x), Kind.FLUID, np.int8) if kind is None else kind
    return dict(x=x, kind=kind, **fields)


def test_a_lattice_has_no_disorder_and_a_squeezed_pair_counts_as_a_clump():
    dx = 0.02
    x = lattice(2, 20, dx)
    d = S.disorder(state(x), dx)
    assert d.mean == pytest.approx(1.0) and d.spread < 1e-12 and d.clumped == 0.0
    x[1] = x[0] + (0.3 * dx, 0)  # one particle moved next to its neighbour
    d = S.disorder(state(x), dx)
    assert d.clumped == pytest.approx(2 / len(x)) and d.smallest == pytest.approx(0.3)
    jit = S.disorder(state(lattice(2, 20, dx, jitter=0.2)), dx)
    assert 0.05 < jit.spread < 0.5


def test_kinetic_energy_and_volume():
    x = lattice(2, 10, 0.1)
    v = np.zeros_like(x)
    v[:, 0] = 2.0
    st = state(x, v=v, rho=np.full(len(x), 1000.0))
    assert S.kinetic_energy(st, mass=10.0) == pytest.approx(0.5 * 10.0 * 4.0 * 100)
    assert S.fluid_volume(st, mass=10.0) == pytest.approx(100 * 10.0 / 1000.0)
    st["rho"][3] = 0.0  # the snapshot before the first step holds no density
    assert math.isnan(S.fluid_volume(st, mass=10.0))


@pytest.mark.parametrize("dim,n", [(2, 24), (3, 10)])
def test_geometric_surface_of_a_block_is_its_outer_layer(dim, n):
    """A block of water alone: its outer layer of particles is the surface (corners included), nothing inside.
    Below a wall (the block's bottom layer sitting on wall particles) the water is not surface."""
    dx = 0.05
    x = lattice(dim, n, dx)
    surf = S.geometric_surface(state(x), dx)
    outer = np.any((x < dx) | (x > (n - 1) * dx), axis=1)
    assert np.array_equal(surf, outer)
    walls = x[x[:, -1] < dx] - np.eye(dim)[-1] * dx * np.arange(1, 4)[:, None, None]  # 3 layers below
    walls = walls.reshape(-1, dim)
    xs = np.concatenate([x, walls])
    kind = np.concatenate([np.full(len(x), Kind.FLUID), np.full(len(walls), Kind.WALL)]).astype(np.int8)
    surf = S.geometric_surface(state(xs, kind), dx)
    bottom_inner = (x[:, -1] < dx) & ~np.any((x[:, :-1] < dx) | (x[:, :-1] > (n - 1) * dx), axis=1)
    assert not surf[bottom_inner].any()


def test_detector_score_counts_false_and_missed_surface():
    flagged = np.array([1, 1, 0, 0, 1, 0], bool)
    ref = np.array([1, 0, 1, 0, 0, 0], bool)
    s = S.score_detector(flagged, ref)
    assert (s.false_surface, s.missed, s.flagged, s.reference) == pytest.approx((2 / 6, 1 / 6, 3 / 6, 2 / 6))
    with pytest.raises(ValueError, match="flags for"):
        S.score_detector(flagged[:3], ref)


# -- the suite's findings (slow; figures in docs/stability.md, "The stability suite") -------------------------
@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("stability")


def steady(history):
    return [r for r in history if r["t"] >= 1.0 and math.isfinite(r["volume"])]  # after the first step's settling


@pytest.mark.slow
def test_still_water_holds_for_30_s_with_the_defaults_and_fails_with_the_standard_variant(out):
    """2D, 0.8 m deep, dx = 0.02 m (40 spacings), 30 s, corrected, artificial viscosity 0.01 (the default)."""
    good = S.still_water(out, variant="corrected")
    assert not good["error"] and good["t_reached"] >= 30.0
    assert good["bed_error"] < 0.02                          # of rho g d, after 0.5 s (measured 1.32 %)
    late = steady(good["history"])
    assert max(r["nn_spread"] for r in late) < 0.01          # the lattice keeps its order (measured 0.0061)
    assert max(r["kinetic_rel"] for r in late) < 1e-9        # spurious kinetic energy / (M g d), measured 2e-11
    assert max(abs(r["volume_drift"]) for r in late) < 1e-4  # measured under 1e-5
    bad = S.still_water(out, variant="standard", t_end=5.0)
    assert bad["error"] and bad["t_reached"] < 2.0         # measured: escape at 0.30 s


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured: without artificial viscosity a surface mode grows at about "
                                       "0.7/s from 8 s and the tank blows up at 16.8 s")
def test_still_water_holds_for_30_s_without_artificial_viscosity(out):
    r = S.still_water(out, variant="corrected", artificial_viscosity=0.0, tag="_av0", snapshot_every=5.0)
    assert not r["error"]


@pytest.mark.slow
def test_time_step_sweep_finds_the_corrected_variant_stable_to_a_larger_courant_number(out):
    """2D dam break a/dx = 20; 'stable' = through the far-wall impact to T = 3.5 without an error."""
    def largest(variant):
        rows = S.courant_sweep(out, n=20, T_end=3.5, variant=variant, scales=(1.0, 2.0, 3.0, 4.0, 5.0))
        ok = [r["max_cfl"] for r in rows if not r["error"]]
        failed = [r["max_cfl"] for r in rows if r["error"]]
        return max(ok), min(failed, default=math.inf)
    corrected, corrected_fails = largest("corrected")
    standard, standard_fails = largest("standard")
    # measured: corrected stable at max(u dt/h) = 1.37, fails at 1.96; standard stable at 0.96, fails at 1.43
    assert corrected > 1.2 and standard < corrected and standard_fails < corrected_fails


@pytest.mark.slow
def test_shifting_delays_the_dam_break_failure_after_the_far_wall_impact(out):
    """2D dam break a/dx = 40 to T = 5: every combination fails in the splash after the far-wall impact
    (T ~ 3); shifting (A = 4, the default) carries both variants further."""
    reached = {(v, a): S.dam_break_case(out, n=40, T_end=5.0, variant=v, shifting=a, tag=f"_A{a:g}",
                                        snapshot_dT=None)["T_reached"]
               for v in ("corrected", "standard") for a in (4.0, 0.0)}
    for v in ("corrected", "standard"):
        assert reached[(v, 4.0)] > reached[(v, 0.0)] + 0.3
        assert reached[(v, 4.0)] > 3.5


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured: with the density-invariant source (Eq. 11) every variant fails "
                                       "in the dam break's splash at a/dx = 40 (T = 3.4-4.2); see "
                                       "docs/stability.md, the stability suite")
def test_the_dam_break_splash_survives_to_T_5(out):
    r = S.dam_break_case(out, n=40, T_end=5.0, snapshot_dT=None, tag="_xf")
    assert not r["error"]


@pytest.mark.slow
def test_the_dam_break_splash_survives_to_T_5_with_the_particle_contact_rule(out):
    """particle_contact = 0.5 (no two fluid centres closer than dx/2, docs/stability.md item 18) with the
    density source: the clumping that Eq. 11's splash dies of falls tenfold (2.6 % of the water at T = 2.5
    against 16.7 % measured), the largest speed stays at 3.5 sqrt(2ga), and with the grid reaching 4 tank
    heights above the top the run ends at T = 5 (about 45 s)."""
    r = S.dam_break_case(out, n=40, T_end=5.0, snapshot_dT=0.5, tag="_pc", particle_contact=0.5, headroom=4.0)
    assert not r["error"] and r["T_reached"] >= 5.0
    assert r["max_speed_rel"] < 10 and r["wall_peak"] < 1e5
    early = [h["clumped"] for h in r["history"] if h["t"] * S.dam_time_scale(9.81) <= 2.6]
    assert max(early) < 0.05


@pytest.mark.slow
def test_geometric_detector_fails_with_the_density_source(out):
    """free_surface="geometric" (open space within 1.5 dx) with Eq. 11's density source: the row below the
    surface is solved with its truncated kernel, which Eq. 11 reads as expansion, and compressed clumps at the
    surface are set to p = 0 and never parted: the a/dx = 40 dam break fails at T = 2.0 (measured), before the
    far-wall impact that Eq. 20 carries it through (docs/stability.md, the free-surface threshold)."""
    r = S.dam_break_case(out, n=40, T_end=3.0, free_surface="geometric", snapshot_dT=None, tag="_geo")
    assert r["error"] and r["T_reached"] < 2.6


@pytest.mark.slow
def test_position_divergence_detector_fails_where_the_density_threshold_survives(out):
    """The alternative free-surface detector (div r < 1.5, Lee et al. 2008) misses surface particles of the
    collapsing column; they become unknowns with a truncated kernel and the run blows up by T = 1.3, while
    Eq. 20 (rho < 0.99 rho0) carries the run through the impact."""
    div = S.dam_break_case(out, n=40, T_end=2.0, free_surface="divergence", snapshot_dT=None, tag="_div")
    dens = S.dam_break_case(out, n=40, T_end=2.0, snapshot_dT=None, tag="_dens")
    assert div["error"] and div["T_reached"] < 1.5
    assert not dens["error"]


@pytest.mark.slow
def test_the_suite_demo_runs_quick_and_draws_every_chart(tmp_path):
    """`python demos/stability.py --quick` (about 3 minutes): every study, stability.json and the four charts."""
    import json
    import pathlib
    import subprocess
    import sys
    demo = pathlib.Path(__file__).resolve().parents[2] / "demos" / "stability.py"
    r = subprocess.run([sys.executable, str(demo), "--quick", "--out", str(tmp_path), "--arch", "cpu"],
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-2000:]
    results = json.loads((tmp_path / "stability.json").read_text())
    assert {"still", "courant", "shifting", "detector", "shifting_cost"} <= set(results)
    for name in ("still_water", "courant_sweep", "shifting", "free_surface"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000


@pytest.mark.slow(seconds=15)  # long: the slow suite
@pytest.mark.parametrize("dim,bulk", [(2, 2.0), pytest.param(3, 3.0, marks=pytest.mark.slow)])  # 3D: 17 s
def test_divergence_of_position_is_the_dimension_in_the_bulk_and_low_at_the_surface(dim, bulk):
    """div r = -sum_j V_j r_ij dW/dr (the "divergence" free-surface detector) on the still-water lattice:
    within 2 % of dim inside, below Lee et al.'s threshold (1.5 / 2.4) in the surface row away from the walls,
    and that row, and only it, is Dirichlet."""
    import taisph
    from taisph import scenes
    sc = scenes.hydrostatic(dim=dim, dx=0.05, depth=0.4, length=0.4, width=0.3, free_surface="divergence")
    sim = taisph.Simulation(sc)
    sim.step()
    n = sim.n
    div = sim.ppe.position_divergences(sim.pairs)
    kind = sim.particles.kind.to_numpy()[:n]
    x = sim.particles.x.to_numpy()[:n]
    unknown = sim.particles.unknown.to_numpy()[:n]
    fluid = kind == Kind.FLUID
    z = x[:, -1]
    inner = np.all((x[:, :-1] > 0.12) & (x[:, :-1] < 0.18 + 0.1 * (dim == 2)), axis=1)  # away from side walls
    assert np.abs(div[fluid & (z < 0.2)] / bulk - 1).max() < 0.02
    top = fluid & (z > 0.37) & inner
    assert top.any() and (div[top] < sc.divergence_threshold).all() and (unknown[top] == 0).all()
    assert (unknown[fluid & (z < 0.33)] == 1).all()


@pytest.mark.slow(seconds=30)   # moved out of the default suite (issue 26: at most 5 minutes)
def test_the_full_step_predictor_damps_a_standing_wave_and_the_half_step_predictor_does_not():
    """A linear standing wave (2D, 2.88 m x 0.8 m, antinode 62.5 mm, dx = 0.08 m, 3 periods, no artificial
    viscosity). Solving the pressure at r* = r^n + dt u* (the paper's predictor, Numerics.predictor = "full")
    makes the restoring force act on a position a step ahead, which damps an oscillation by about
    (pi/2) omega dt per period: 5.4 % here, measured 6.6 %; at r^n + dt u*/2 with the density source carried
    on to the full step ("half") the measured decay is -0.2 % (docs/stability.md item 17)."""
    # the density_source preset's step, whose figures these are (the projection's: full +0.116 a period
    # against the model's 0.128, half +0.021; docs/stability.md)
    ds = dict(presets.PRESETS["density_source"].settings, artificial_viscosity=0.0)
    full = S.standing_wave(dx=0.08, **ds)
    half = S.standing_wave(dx=0.08, **dict(ds, predictor="half"))
    model = math.pi / 2 * (2 * math.pi / full["T"]) * full["dt"]
    assert 0.8 * model < full["decay_per_period"] < 1.5 * model
    assert abs(half["decay_per_period"]) < 0.01


@pytest.mark.slow(seconds=15)  # long: the slow suite
@pytest.mark.parametrize("dim", [2, pytest.param(3, marks=pytest.mark.slow)])
def test_geometric_free_surface_detector_marks_the_reference_surface_of_still_water(dim):
    """free_surface="geometric" (open space within 1.5 dx, in the solver) on the still-water lattice: exactly the
    particles that stability.geometric_surface marks (the top row), and only they, are Dirichlet."""
    import taisph
    from taisph import scenes
    sc = scenes.hydrostatic(dim=dim, dx=0.05, depth=0.4, length=0.4, width=0.3, free_surface="geometric")
    sim = taisph.Simulation(sc)
    sim.step()
    n = sim.n
    pid = sim.particles.pid.to_numpy()[:n]
    order = np.argsort(pid)
    x = sim.particles.x.to_numpy()[:n][order]
    kind = sim.particles.kind.to_numpy()[:n][order]
    unknown = sim.particles.unknown.to_numpy()[:n][order]
    fluid = kind == Kind.FLUID
    ref = S.geometric_surface(dict(x=x, kind=kind), sc.dx)
    assert ref.sum() == (fluid & (x[:, -1] > 0.37)).sum() > 0
    assert np.array_equal(unknown[fluid] == 0, ref)


@pytest.mark.slow(seconds=15)   # moved out of the default suite (issue 26)
def test_density_open_detector_keeps_a_density_dip_inside_the_water_an_unknown():
    """free_surface="density_open" (Eq. 20 confirmed by open space): a patch of still water dilated by up to 3 %
    (density down to 0.97 rho0, spacing under 1.1 dx: no open space) is Dirichlet p = 0 under Eq. 20
    alone, and stays unknown under density_open, while the top row is Dirichlet under both."""
    import taisph
    from taisph import scenes

    def flags(detector):
        sc = scenes.hydrostatic(dim=2, dx=0.05, depth=0.6, length=0.6, free_surface=detector)
        sim = taisph.Simulation(sc)
        pt = sim.particles
        x = pt.x.to_numpy()
        fluid = pt.kind.to_numpy() == Kind.FLUID
        c = np.array([0.3, 0.3])
        d = x[:, :2] - c
        bump = 0.03 * np.exp(-(d ** 2).sum(axis=1) / 0.1 ** 2)   # displacement 0.03 (x - c) near c
        x[fluid, :2] += (bump[:, None] * d)[fluid]
        pt.x.from_numpy(x)
        sim.step()
        n = sim.n
        order = np.argsort(pt.pid.to_numpy()[:n])
        xs, kind = pt.x.to_numpy()[:n][order], pt.kind.to_numpy()[:n][order]
        unknown, rho = pt.unknown.to_numpy()[:n][order], pt.rho.to_numpy()[:n][order]
        f = kind == Kind.FLUID
        dip = f & (np.linalg.norm(xs[:, :2] - c, axis=1) < 0.06)
        top = f & (xs[:, -1] > 0.57)
        return unknown, rho, dip, top

    u_d, rho, dip, top = flags("density")
    assert rho[dip].max() < 0.985 * 1000.0                # the whole dip is under Eq. 20's ratio 0.99
    assert (u_d[dip] == 0).sum() > 0                        # Eq. 20 alone: p = 0 inside the water
    assert top.sum() > 0 and np.all(u_d[top] == 0)
    u_o, _, dip_o, top_o = flags("density_open")
    assert np.array_equal(dip, dip_o) and np.array_equal(top, top_o)
    assert np.all(u_o[dip] == 1)                            # the dip stays an unknown
    assert np.all(u_o[top] == 0)                            # the surface is still the surface


@pytest.mark.slow(seconds=25)   # moved out of the default suite (issue 26)
def test_density_open_keeps_the_surface_under_a_plate_whose_air_gap_the_scan_cannot_see():
    """The plate strip at rest (dx = 0.05 m: 37.5 mm of air, 1.75 dx between the top row's centres and the
    plate's, so every point of the open-space scan lies within 1 dx of a particle): the top row under the plate
    reads 0.79 rho0, under free_surface_sure_ratio, so density_open marks it surface as Eq. 20 does. Without
    the sure ratio it was kept an unknown beside the dry plate, and the water under the plate rose to it within
    1 s (docs/stability.md)."""
    import taisph
    from taisph import scenes

    flags = {}
    for detector, sure in (("density", 0.9), ("density_open", 0.9), ("density_open", 0.0)):
        sc = scenes.plate_impact(dim=2, dx=0.05, t_end=1.0, free_surface=detector, free_surface_sure_ratio=sure)
        sim = taisph.Simulation(sc)
        sim.step()
        n = sim.n
        pt = sim.particles
        order = np.argsort(pt.pid.to_numpy()[:n])
        x, kind = pt.x.to_numpy()[:n][order], pt.kind.to_numpy()[:n][order]
        plate = sc.solids[0]
        under = (kind == Kind.FLUID) & (x[:, 0] > plate.lo[0]) & (x[:, 0] < plate.hi[0]) & (x[:, 1] > 0.76)
        flags[detector, sure] = pt.unknown.to_numpy()[:n][order][under]
    assert len(flags["density", 0.9]) >= 10 and np.all(flags["density", 0.9] == 0)
    assert np.all(flags["density_open", 0.9] == 0)
    assert np.all(flags["density_open", 0.0] == 1)   # the scan alone: no open space found under the plate


@pytest.mark.slow(seconds=20)  # long: the slow suite
def test_the_step_jacobian_predicts_the_step_from_a_small_perturbation():
    """stability.step_jacobian on a 4 x 4 block of still water: J delta matches the change of one step from a
    random perturbation delta (positions 1e-6 m, velocities 1e-6 m / dt), to well under its own size, and the
    state is left as it was found."""
    from taisph import scenes
    from taisph.simulation import Simulation

    sim = Simulation(scenes.hydrostatic(dim=2, dx=0.04, depth=0.16, length=0.16, cg_tol=1e-12, shifting=0))
    dt = 0.075 * math.sqrt(sim.h / 9.81)
    before = sim.state_by_pid()
    jac = S.step_jacobian(sim, dt)
    after = sim.state_by_pid()
    assert np.array_equal(before["x"], after["x"]) and np.array_equal(before["v"], after["v"])
    fl = np.flatnonzero(before["kind"] == Kind.FLUID)
    nf = len(fl)
    scale = np.concatenate([np.ones(2 * nf), np.full(2 * nf, 1 / dt)])
    rng = np.random.default_rng(3)
    delta = 1e-6 * rng.standard_normal(4 * nf)   # scaled units: m, and m per dt

    def step_from(d):
        s = np.concatenate([before["x"][fl].ravel(), before["v"][fl].ravel()]) + d * scale
        x, v = before["x"].copy(), before["v"].copy()
        x[fl], v[fl] = s[:2 * nf].reshape(nf, 2), s[2 * nf:].reshape(nf, 2)
        sim.particles.set_by_pid("x", x)
        sim.particles.set_by_pid("v", v)
        sim.particles.set_by_pid("p", before["p"])
        sim.step(dt)
        st = sim.state_by_pid()
        return np.concatenate([st["x"][fl].ravel(), st["v"][fl].ravel()]) / scale

    t0, k0 = sim.t, sim.step_count
    f0 = step_from(np.zeros_like(delta))
    sim.t, sim.step_count = t0, k0
    f1 = step_from(delta)
    predicted = jac["jacobian"] @ delta
    assert np.linalg.norm((f1 - f0) - predicted) < 0.05 * np.linalg.norm(predicted)
    assert jac["jacobian"].shape == (4 * nf, 4 * nf)
    assert jac["sigma"] == pytest.approx(math.log(jac["lambda_max"]) / dt)



@pytest.fixture(scope="module")
def rest_modes():
    """The Jacobian of one step at rest (stability.gravity_mode_growth), dx = 0.08 m, the default step, without
    the artificial viscosity that the scenes add."""
    r = S.gravity_mode_growth(dx=0.08, predictor="half", artificial_viscosity=0.0)
    print({m: round(v["per_period"], 4) for m, v in r["modes"].items()}, r["dt"])
    return r


@pytest.mark.slow(seconds=150)
def test_the_step_jacobian_at_rest_finds_the_tanks_gravity_modes(rest_modes):
    for m, v in rest_modes["modes"].items():
        assert abs(v["frequency"] / v["omega"] - 1) < 0.05, (m, v)   # within 5 % of linear theory's omega


@pytest.mark.slow(seconds=10)
@pytest.mark.xfail(strict=True, reason="measured (AMD EPYC): at rest the projection's step makes every gravity mode "
                   "of a 2.88 x 0.8 m tank grow, the T = 1.4 s mode by +19 % a period at dx = 0.08 m and dt = 25.7 ms "
                   "(+11 % at half the step, +10 % at a quarter: a part of the semi-discrete operators that stays as dt "
                   "-> 0, with the half-step, full-step and no predictor alike once the predictor's own (pi/2) "
                   "omega dt is counted; laplacian='first_order' removes most of the part that grows with dt): "
                   "the standing wave's and the flume's energy gain; open in issue 25, docs/stability.md")
def test_no_gravity_mode_of_still_water_grows_under_the_default_step(rest_modes):
    """A sound step leaves the surface's gravity modes neutral or damped. Water's viscous decay is some 1e-5 a
    period, so 1 % a period is a generous bound."""
    assert all(v["per_period"] < 0.01 for v in rest_modes["modes"].values())


@pytest.mark.slow(seconds=150)
def test_the_first_order_laplacian_cuts_the_standing_waves_energy_gain():
    """The projection's standing wave gains energy (a mechanism in two parts, docs/stability.md: the first-order
    Laplacian): most of the part that grows with dt is the divergence that Shao's Laplacian leaves under the
    surface, fed back a step late. Measured (AMD EPYC), dx = 0.04 m, C = 0.25, the flume's half-step
    predictor, no artificial viscosity: the kinetic energy at 2T is 1.228 of its initial with "shao" and 1.150
    with "first_order"; the gain falls to 0.66 of Shao's, and to 0.66 at T as well (1.142 and 1.095)."""
    kw = dict(dx=0.04, periods=2.0, predictor="half", artificial_viscosity=0.0)
    shao = S.standing_wave(**kw)["energy"]
    first = S.standing_wave(laplacian="first_order", **kw)["energy"]
    print(shao, first)
    assert len(shao) == len(first) == 4
    for j in (1, 3):   # at T and 2T, the instants that the same phase of the mode returns to
        assert first[j] - 1 < 0.75 * (shao[j] - 1), (shao, first)


@pytest.mark.slow(seconds=40)
def test_the_pressure_force_moves_the_standing_waves_energy_and_its_non_adjoint_part_is_the_gain():
    """With shifting, the density correction and the artificial viscosity off, only the pressure moves the
    water's mechanical energy, so the budget must close: the energy change over two periods equals the
    pressure force's work (measured within 1-5 % in eight runs, docs/stability.md; 10 % asked). At dx = 0.08 m
    and the default step, Shao's Laplacian (AMD EPYC): energy +0.416 a period in amplitude, the non-adjoint part
    (what the pressure does to a divergence-free u) +0.892, the leftover divergence's -0.472: the gain is the
    operators' non-adjointness, and the first-order Laplacian cuts it (+0.337)."""
    kw = dict(predictor="half")
    shao = S.pressure_energy_budget(**kw)
    first = S.pressure_energy_budget(laplacian="first_order", **kw)
    print(shao, first)
    for r in (shao, first):
        assert abs(r["closure"] - 1) < 0.1, r
        assert r["divergence"] < 0 < r["adjoint"], r
    assert shao["energy"] > 0.1 and shao["adjoint"] > shao["energy"]
    assert first["adjoint"] < 0.6 * shao["adjoint"] and first["energy"] < 0.5 * shao["energy"]
