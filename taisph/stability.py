"""Measures of a particle state's health, from a snapshot (numpy, no Taichi): lattice disorder, clumps, spurious
kinetic energy, the water's volume, and a geometric free-surface reference to score free-surface detectors.

They work on any snapshot of a run file (`read_snapshot`) or on `Simulation.state_by_pid()`, so a stability
study can be re-analysed without re-running it. Used by `demos/stability.py` and `tests/validation/test_stability.py`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kinds import Kind
from .waves import angular_frequency


def _cell_table(x: np.ndarray, cell: float) -> dict:
    """Points binned into cubic cells of side `cell`: {integer cell: indices of its points}."""
    c = np.floor(x / cell).astype(np.int64)
    order = np.lexsort(c.T[::-1])
    cs = c[order]
    change = np.ones(len(cs), bool)
    change[1:] = np.any(cs[1:] != cs[:-1], axis=1)
    starts = np.flatnonzero(change)
    ends = np.append(starts[1:], len(cs))
    return {tuple(cs[s]): order[s:e] for s, e in zip(starts, ends)}


def nearest_distances(x: np.ndarray, targets: np.ndarray, radius: float, *, exclude_self: bool = True) -> np.ndarray:
    """Distance from each point `targets` to its nearest point among `x` (inf beyond `radius`). With
    `exclude_self`, a point of `x` at the target's own coordinates does not count (targets drawn from `x`)."""
    x, targets = np.asarray(x, float), np.asarray(targets, float)
    dim = x.shape[1]
    table = _cell_table(x, radius)
    best = np.full(len(targets), np.inf)
    offsets = np.stack(np.meshgrid(*[[-1, 0, 1]] * dim, indexing="ij"), -1).reshape(-1, dim)
    # group targets by cell so each neighbour cell's points are compared with a block of targets at once
    ttable = _cell_table(targets, radius)
    for key, tidx in ttable.items():
        near = [table.get(tuple(np.add(key, o))) for o in offsets]
        near = [n for n in near if n is not None]
        if not near:
            continue
        pts = x[np.concatenate(near)]
        d2 = ((targets[tidx, None, :] - pts[None, :, :]) ** 2).sum(-1)
        if exclude_self:
            d2[d2 <= 1e-24] = np.inf  # the point itself
        best[tidx] = np.sqrt(d2.min(1))
    best[best > radius] = np.inf
    return best


@dataclass(frozen=True)
class Disorder:
    """Nearest-neighbour distances of the fluid, in units of dx: their mean and spread (standard deviation over
    the mean; 0 on the initial lattice), the smallest, and the share of fluid particles closer than dx/2 to
    another particle (clumps, docs/stability.md, dam break)."""

    mean: float
    spread: float
    smallest: float
    clumped: float

    def as_dict(self) -> dict:
        return dict(nn_mean=self.mean, nn_spread=self.spread, nn_min=self.smallest, clumped=self.clumped)


def disorder(state: dict, dx: float) -> Disorder:
    """Lattice disorder of the fluid in `state` (x, kind): nearest distances to any particle, fluid or wall."""
    x, kind = np.asarray(state["x"], float), np.asarray(state["kind"])
    fluid = x[kind == Kind.FLUID]
    d = nearest_distances(x, fluid, 1.5 * dx) / dx
    finite = d[np.isfinite(d)]  # a lone spray particle has no neighbour within 1.5 dx
    if finite.size == 0:
        return Disorder(np.nan, np.nan, np.nan, 0.0)
    return Disorder(float(finite.mean()), float(finite.std() / finite.mean()), float(finite.min()),
                    float(np.mean(d < 0.5)))


def kinetic_energy(state: dict, mass: float) -> float:
    """Kinetic energy of the fluid, J (per metre of width in 2D)."""
    v = np.asarray(state["v"], float)[np.asarray(state["kind"]) == Kind.FLUID]
    return float(0.5 * mass * (v * v).sum())


def fluid_volume(state: dict, mass: float) -> float:
    """The water's volume sum(m / rho_i) over the fluid, m^3 (m^2 in 2D). The summation density is truncated at
    the free surface, so the value sits above the true volume by a fixed surface term; its drift over a run is
    what measures compression or expansion."""
    kind = np.asarray(state["kind"])
    rho = np.asarray(state["rho"], float)[kind == Kind.FLUID]
    if not (rho > 0).all():  # the snapshot written before the first step holds no density yet
        return math.nan
    return float((mass / rho).sum())


def geometric_surface(state: dict, dx: float, *, void: float = 1.0, reach: float = 1.5,
                      resolution: float = 0.25) -> np.ndarray:
    """A reference free surface from geometry alone: a fluid particle is at the surface when empty space (a
    point farther than `void` dx from every particle, fluid or wall) lies within `reach` dx of it.

    On a lattice of spacing dx no interior point is farther than dx/sqrt(2) (2D) or dx sqrt(3)/2 (3D) from a
    particle, so `void` = 1 dx marks only real gaps; `reach` = 1.5 dx takes the surface row and the row below it
    that still has a truncated kernel is not counted. The space is sampled on a grid of `resolution` dx within
    the particles' bounding box plus `void + reach`. Returns a boolean per fluid particle (the order of the fluid
    in `state`)."""
    x, kind = np.asarray(state["x"], float), np.asarray(state["kind"])
    dim = x.shape[1]
    fluid = x[kind == Kind.FLUID]
    step = resolution * dx
    pad = (void + reach + 1.0) * dx
    lo, hi = fluid.min(0) - pad, fluid.max(0) + pad
    axes = [np.arange(lo[a], hi[a] + step, step) for a in range(dim)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
    near = nearest_distances(x, grid, void * dx, exclude_self=False)  # inf where no particle is within `void`
    empty = grid[~np.isfinite(near)]
    if len(empty) == 0:
        return np.zeros(len(fluid), bool)
    d = nearest_distances(empty, fluid, reach * dx)
    return np.isfinite(d)


@dataclass(frozen=True)
class DetectorScore:
    """A free-surface detector against the geometric reference: interior particles it set to p = 0 ("false
    surface", holes in the pressure field) and surface particles it solved as interior ("missed"), as shares
    of the fluid."""

    false_surface: float
    missed: float
    flagged: float
    reference: float

    def as_dict(self) -> dict:
        return dict(false_surface=self.false_surface, missed=self.missed, flagged=self.flagged,
                    reference=self.reference)


def score_detector(flagged: np.ndarray, reference: np.ndarray) -> DetectorScore:
    """Compare per-fluid-particle free-surface flags with the geometric reference (both boolean)."""
    flagged, reference = np.asarray(flagged, bool), np.asarray(reference, bool)
    if flagged.shape != reference.shape:
        raise ValueError(f"flags for {flagged.shape} particles against a reference for {reference.shape}")
    n = max(len(flagged), 1)
    return DetectorScore(float(np.sum(flagged & ~reference) / n), float(np.sum(~flagged & reference) / n),
                         float(flagged.mean()) if len(flagged) else 0.0,
                         float(reference.mean()) if len(reference) else 0.0)


# -- studies: runs that find where a method fails (demos/stability.py, tests/validation/test_stability.py) ------------------
def _run_recorded(scene, path, *, snapshot_every: float | None = None, snapshot_times=()):
    """Run `scene` to its end with a run file at `path`; a SimulationError ends the run early and is recorded,
    not raised. Returns (Run, the error's one-line description or '', wall seconds, steps)."""
    import time as _time

    from .errors import SimulationError
    from .io import read_run
    from .simulation import Simulation

    sim = Simulation(scene)
    t0 = _time.perf_counter()
    error = ""
    try:
        sim.run(out=path, snapshot_every=snapshot_every, snapshot_times=snapshot_times)
    except SimulationError as e:
        error = f"{type(e).__name__} at t = {e.time:.4g} s"
    wall = _time.perf_counter() - t0
    return read_run(path), error, wall, sim


def state_history(run, mass: float, dx: float) -> list[dict]:
    """Disorder, kinetic energy and volume of every snapshot of `run`."""
    rows = []
    for k in range(len(run.snapshot_t)):
        s = run.snapshot(k)
        row = dict(t=float(s["t"]), kinetic=kinetic_energy(s, mass), volume=fluid_volume(s, mass))
        row.update(disorder(s, dx).as_dict())
        rows.append(row)
    return rows


def still_water(out, *, dim: int = 2, dx: float = 0.02, t_end: float = 30.0, variant: str = "corrected",
                snapshot_every: float = 1.0, tag: str = "", **numerics) -> dict:
    """Still water (scenes.hydrostatic, 0.8 m deep) for `t_end` s: the largest speed over the run, the disorder,
    spurious kinetic energy (relative to the water's potential energy scale m g d) and the volume drift per
    snapshot, and the bed probe's error. Writes `out`/still_{dim}d_{variant}.h5."""
    from pathlib import Path

    from . import scenes

    kw = dict(length=0.16, width=0.16) if dim == 3 else {}
    sc = scenes.hydrostatic(dim=dim, dx=dx, t_end=t_end, variant=variant, **kw, **numerics)
    path = Path(out) / f"still_{dim}d_{variant}{tag}.h5"
    run, error, wall, sim = _run_recorded(sc, path, snapshot_every=snapshot_every)
    d, g, rho = sc.still_water_depth, sc.material.g, sc.material.rho0
    hist = state_history(run, sim.data.mass, dx)
    scale = sim.data.n_fluid * sim.data.mass * g * d  # J: potential-energy scale of the water column
    v0 = next((r["volume"] for r in hist if math.isfinite(r["volume"])), math.nan)
    for row in hist:
        row["kinetic_rel"] = row["kinetic"] / scale
        row["volume_drift"] = row["volume"] / v0 - 1
    speed = run.steps["max_speed"]
    bed = run.probes["bed"]
    late = run.t >= 0.5
    return dict(case="still water", dim=dim, dx=dx, variant=variant, t_end=t_end, error=error,
                t_reached=float(run.t[-1]) if len(run.t) else 0.0, steps=int(len(run.t)), wall_s=wall,
                max_speed_rel=float(speed.max() / math.sqrt(g * d)) if len(speed) else math.nan,
                bed_error=float(np.abs(bed[late] / (rho * g * d) - 1).max()) if late.any() else math.nan,
                history=hist, path=str(path))


DAM_A = 0.146  # m, the dam-break column of the studies (Koshizuka & Oka)


def dam_time_scale(g: float) -> float:
    """sqrt(2 g / a) of the studies' dam break: T = t times this."""
    return math.sqrt(2 * g / DAM_A)


def _dam_break(n: int, T_end: float, **kw):
    """The studies' 2D dam break, a/dx = n, to T_end in T = t sqrt(2g/a) (water's g)."""
    from . import scenes
    from .scene import Material

    return scenes.dam_break(dim=2, a=DAM_A, dx=DAM_A / n, t_end=T_end / dam_time_scale(Material().g), **kw)


def dam_break_case(out, *, n: int = 40, T_end: float = 5.0, variant: str = "corrected", tag: str = "",
                   snapshot_dT: float | None = 0.25, **numerics) -> dict:
    """The 2D dam break (a = 0.146 m, a/dx = n) through the far-wall impact (T ~ 3) and its splash to T_end
    (T = t sqrt(2g/a)): outcome, wall time per step, the largest speed (relative to sqrt(2 g a)), the largest
    effective Courant number max(u dt / h), the far-wall probe's peak, and the disorder and clumps of every
    snapshot (every `snapshot_dT` in T)."""
    from pathlib import Path

    sc = _dam_break(n, T_end, variant=variant, **numerics)
    a, g = DAM_A, sc.material.g
    ts = dam_time_scale(g)
    path = Path(out) / f"dam_{n}_{variant}{tag}.h5"
    every = None if snapshot_dT is None else snapshot_dT / ts
    run, error, wall, sim = _run_recorded(sc, path, snapshot_every=every)
    st = run.steps
    speed = st["max_speed"]
    cfl = speed * st["dt"] / sc.h
    hist = state_history(run, sim.data.mass, sc.dx) if every is not None else []
    steps = int(len(st["dt"]))
    return dict(case="dam break", n=n, variant=variant, tag=tag, T_end=T_end, error=error,
                T_reached=float(run.t[-1] * ts) if steps else 0.0, steps=steps, wall_s=wall,
                ms_per_step=1e3 * float(np.median(st["elapsed_step"])) if steps else math.nan,
                max_speed_rel=float(speed.max() / math.sqrt(2 * g * a)) if steps else math.nan,
                max_cfl=float(cfl.max()) if steps else math.nan,
                wall_peak=float(run.probes["wall"].max()) if steps else math.nan,
                clumped_max=max((r["clumped"] for r in hist), default=math.nan),
                nn_spread_end=hist[-1]["nn_spread"] if hist else math.nan,
                history=hist, path=str(path), scene=sc)


def courant_sweep(out, *, n: int = 20, T_end: float = 5.0, variant: str = "corrected",
                  scales=(0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0)) -> list[dict]:
    """The dam break with the time step scaled by each of `scales`: Numerics.courant and force_factor both
    times the scale (0.2 and 0.075 by default), so the CFL and force limits move together. Each record holds
    the effective Courant number max(u dt / h) the run reached and whether it survived to T_end."""
    from .scene import Numerics

    base = Numerics()
    rows = []
    for s in scales:
        c, f = base.courant * s, base.force_factor * s
        if c > 1.0:
            break
        r = dam_break_case(out, n=n, T_end=T_end, variant=variant, tag=f"_dt{s:g}", courant=c, force_factor=f,
                           snapshot_dT=0.5)
        r.update(scale=s, courant=c, force_factor=f)
        rows.append(r)
    return rows


def detector_scores(run, dx: float) -> list[dict]:
    """Per snapshot after the first step (before it every p is 0): the run's free-surface flags (fluid with
    p = 0 exactly: Dirichlet) scored against the geometric reference surface."""
    rows = []
    for k in range(len(run.snapshot_t)):
        if run.snapshot_step[k] == 0:
            continue
        s = run.snapshot(k)
        fluid = np.asarray(s["kind"]) == Kind.FLUID
        flagged = np.asarray(s["p"])[fluid] == 0.0
        ref = geometric_surface(s, dx)
        row = dict(t=float(s["t"]))
        row.update(score_detector(flagged, ref).as_dict())
        rows.append(row)
    return rows


def shifting_cost(*, n: int = 40, T: float = 1.0, steps: int = 40) -> dict:
    """The cost of particle shifting in the 2D dam break (a/dx = n) at T: the median wall time of a step and of
    the shifting pass within it, over `steps` steps. The shift is timed a second time with a zero coefficient
    (the same work, no displacement), so the measurement does not change the run."""
    import time as _time

    import taichi as ti

    from .simulation import Simulation

    sim = Simulation(_dam_break(n, T))
    sim.run()
    step_ms, shift_ms = [], []
    for _ in range(steps):
        stats = sim.step()
        ti.sync()
        c0 = _time.perf_counter()
        sim.stab.shift(sim.candidates, 0.0, stats["dt"], 0.0, 0.0, 0.0, 0.0)
        ti.sync()
        shift_ms.append(1e3 * (_time.perf_counter() - c0))
        step_ms.append(1e3 * stats["elapsed_step"])
    step, shift = float(np.median(step_ms)), float(np.median(shift_ms))
    return dict(n=n, T=T, particles=sim.n, step_ms=step, shift_ms=shift, share=shift / step)


def _standing_wave_sim(dx: float, amplitude: float, length: float, depth: float, numerics: dict):
    """The closed tank of `standing_wave`, started flat with its mode's velocity field: (the Simulation, the
    theory's period T, the velocities set and the kinds, by pid)."""
    from . import scenes
    from .simulation import Simulation

    scene = scenes.hydrostatic(dim=2, dx=dx, length=length, depth=depth, freeboard=0.3, t_end=1.0, **numerics)
    g = scene.material.g
    k = 2 * math.pi / length
    omega = angular_frequency(k, depth, g)
    T = 2 * math.pi / omega
    sim = Simulation(scene)
    st = sim.state_by_pid()
    x, water = st["x"], st["kind"] == Kind.FLUID
    z = x[:, 1] - scene.tank.lo[1]
    v = np.zeros_like(x)
    speed = amplitude * g * k / omega / math.cosh(k * depth)
    v[water, 0] = -speed * np.cosh(k * z[water]) * np.sin(k * (x[water, 0] - scene.tank.lo[0]))
    v[water, 1] = speed * np.sinh(k * z[water]) * np.cos(k * (x[water, 0] - scene.tank.lo[0]))
    sim.particles.set_by_pid("v", v)
    return sim, T, v, st["kind"]


def standing_wave(*, dx: float = 0.04, amplitude: float = 0.0625, periods: float = 3.0, length: float = 2.88,
                  depth: float = 0.8, **numerics) -> dict:
    """The numerical damping of a linear standing wave (2D): a closed tank `length` (m) long, `depth` (m)
    deep, started flat with the velocity field of the mode of wavelength `length` (antinode elevation
    `amplitude`, m, a quarter period later), run for `periods` periods with `numerics` (Numerics fields). The
    surface gauge at the middle of the tank sits on an antinode. Returns the theory's period and the
    amplitude's decay per period, fitted (log-linear) to the largest |elevation| of every half period, the
    crests and the troughs separately (they differ by the wave's second harmonic) and averaged, with the
    median time step and the particle count. `energy`: the water's kinetic energy over its initial at each
    flat-surface instant T/2, T, 3T/2, ... (the largest within T/8 of it), where the mode's energy is all
    kinetic: a gain or loss of the step that the gauge, which reads the highest particle, does not separate
    from a growing second harmonic (docs/stability.md)."""
    # the kinds do not change (spray taken out would count as at rest)
    sim, T, _, kind = _standing_wave_sim(dx, amplitude, length, depth, numerics)

    def ke():   # a ratio of kinetic energies: the particle mass cancels
        return kinetic_energy({"v": sim.particles.get_by_pid("v"), "kind": kind}, 1.0)

    ke0 = ke()
    t, eta, energy_t = [], [], []
    while sim.t < periods * T + T / 8:   # the last flat-surface instant's window (`energy`)
        sim.step()
        t.append(sim.t)
        eta.append(sim.samples["gauges"][0] - depth)
        energy_t.append(ke() / ke0)
    t, eta, energy_t = np.array(t), np.array(eta), np.array(energy_t)
    energy = [float(energy_t[np.abs(t - j * T / 2) < T / 8].max()) for j in range(1, int(2 * periods) + 1)
              if (np.abs(t - j * T / 2) < T / 8).any() and j * T / 2 + T / 8 <= t[-1] + 1e-9]
    peaks = []
    for j in range(int(2 * periods)):
        window = np.abs(t - (T / 4 + j * T / 2)) < T / 4
        if window.any() and T / 4 + (j + 1) * T / 2 <= t[-1] + T / 4:
            peaks.append((T / 4 + j * T / 2, float(np.abs(eta[window]).max())))
    tp, ap = np.array(peaks).T
    slopes = [np.polyfit(tp[s::2], np.log(ap[s::2]), 1)[0] for s in (0, 1) if len(tp[s::2]) >= 2]
    decay = 1 - math.exp(float(np.mean(slopes)) * T)
    return dict(T=T, decay_per_period=decay, peaks=peaks, energy=energy, dt=float(np.median(np.diff(t))),
                particles=sim.n)


def pressure_energy_budget(*, dx: float = 0.08, amplitude: float = 0.02, periods: float = 2.0, length: float = 2.88,
                           depth: float = 0.8, **numerics) -> dict:
    """The energy budget of the pressure force in the standing wave of `standing_wave`, with shifting, the
    density correction and the artificial viscosity off unless `numerics` sets them (they move energy too).
    After each step, with the step's p, the new u and the package's corrected gradient G (Operators.
    scalar_gradient) and divergence D u = sum_d G(u_d)_d over the fluid, the pressure force's power
    P = -(m/rho0) sum u.G p splits exactly into P_adj = -(m/rho0) [sum u.G p + sum p D u], what it does to a
    divergence-free u (zero if G = -D^T: the operators' non-adjointness), and P_div = (m/rho0) sum p D u, the
    work on the divergence the projection leaves. Returns each, summed over the steps (dt P), and the water's
    mechanical energy change, as amplitude changes a period (half the energy's over the mode's initial
    kinetic energy; + a gain), with `closure` = energy / pressure (1 where the pressure is all that moves
    energy) and the median step (docs/stability.md, the energy budget of the pressure force). G and D take the
    step's pair list and L (at r*) at the new positions, as the next step's start would before it rebins. D
    here takes a wall neighbour's whole velocity difference, where the PPE's source takes its normal part only
    (pressure.divergence_term); the walls are at rest, so the two differ only in the rows beside a wall."""
    import taichi as ti

    kw = dict(dict(shifting=0.0, density_relaxation=0.0, artificial_viscosity=0.0), **numerics)
    sim, T, v0, kind = _standing_wave_sim(dx, amplitude, length, depth, kw)
    pt, ops, g = sim.particles, sim.ops, sim.scene.material.g
    m, rho0, dim = ops.mass, ops.rho0, sim.scene.dim
    scalar, grad = ti.field(float, pt.capacity), ti.Vector.field(dim, float, pt.capacity)
    column = np.zeros(pt.capacity, scalar.to_numpy().dtype)   # one component of u, handed to `scalar`

    def fluid_rows():
        n = pt.rows[None]   # the rows are reordered each step
        return n, pt.kind.to_numpy()[:n] == Kind.FLUID

    def mechanical():
        n, fl = fluid_rows()
        x, u = pt.x.to_numpy()[:n][fl], pt.v.to_numpy()[:n][fl]
        return m * (0.5 * float((u ** 2).sum()) + g * float(x[:, -1].sum()))

    def powers():
        n, fl = fluid_rows()
        u, p = pt.v.to_numpy()[:n], pt.p.to_numpy()[:n]
        ops.scalar_gradient(sim.pairs, pt.p, grad)
        u_gp = float((u[fl] * grad.to_numpy()[:n][fl]).sum())
        div = np.zeros(n)
        for d in range(dim):
            column[:n] = u[:, d]
            scalar.from_numpy(column)
            ops.scalar_gradient(sim.pairs, scalar, grad)
            div += grad.to_numpy()[:n, d]
        p_div = float((p[fl] * div[fl]).sum())
        return -(m / rho0) * (u_gp + p_div), (m / rho0) * p_div

    e_mode = 0.5 * m * float((v0[kind == Kind.FLUID] ** 2).sum())
    e_before = mechanical()
    sums, steps = np.zeros(3), []
    while sim.t < periods * T:
        dt = sim.step()["dt"]
        e_after = mechanical()   # the next step's starting energy too: the state does not change between steps
        p_adj, p_div = powers()
        sums += (e_after - e_before, dt * p_adj, dt * p_div)
        e_before = e_after
        steps.append(dt)
    energy, adj, div = sums / (2 * e_mode * periods)
    return dict(T=T, dt=float(np.median(steps)), energy=float(energy), adjoint=float(adj), divergence=float(div),
                pressure=float(adj + div), closure=float(energy / (adj + div)) if adj + div else math.nan,
                particles=sim.n)


def step_jacobian(sim, dt: float, *, eps: float = 1e-7) -> dict:
    """The finite-difference Jacobian of one step of `sim` (a Simulation) at its current state, over every fluid
    particle's position and velocity, with the time step fixed at `dt` (s).

    Each column is a central difference of two steps from the state perturbed by +-eps (m; velocities by eps/dt,
    so that both halves are scaled alike); the state is restored before each step and after the last. CG should
    be tight (Numerics.cg_tol ~ 1e-12) so that the map is smooth, and shifting off or at rest (its D ~ |u| has no
    derivative at u = 0). Returns the eigenvalues of the scaled Jacobian, the largest modulus, the growth rate
    sigma = ln|lambda|_max / dt (1/s, a mode's growth per simulated second), the number of growing modes
    (|lambda| > 1 + 1e-9), the Jacobian itself and the fluid particles' positions (generation order). A growth
    per step that stays when dt halves is a per-step mechanism (its rate per second doubles); a rate per second
    that stays is one in physical time."""
    pt = sim.particles
    base = {name: pt.get_by_pid(name) for name in ("x", "v", "p")}
    t0, k0, u0, dt_last = sim.t, sim.step_count, sim._u_max, sim._dt_last
    kind = pt.get_by_pid("kind")
    fl = np.flatnonzero(kind == Kind.FLUID)
    nf, dim = len(fl), sim.scene.dim

    def put(s):
        x, v = base["x"].copy(), base["v"].copy()
        x[fl] = s[: dim * nf].reshape(nf, dim)
        v[fl] = s[dim * nf:].reshape(nf, dim)
        pt.set_by_pid("x", x)
        pt.set_by_pid("v", v)
        pt.set_by_pid("p", base["p"])
        sim.t, sim.step_count, sim._u_max, sim._dt_last = t0, k0, u0, dt_last

    def take():
        return np.concatenate([pt.get_by_pid("x")[fl].ravel(), pt.get_by_pid("v")[fl].ravel()])

    s0 = np.concatenate([base["x"][fl].ravel(), base["v"][fl].ravel()])
    scale = np.ones(len(s0))
    scale[dim * nf:] = 1.0 / dt
    J = np.zeros((len(s0), len(s0)))
    for c in range(len(s0)):
        e = eps * scale[c]
        cols = []
        for sign in (1.0, -1.0):
            s = s0.copy()
            s[c] += sign * e
            put(s)
            sim.step(dt)
            cols.append(take())
        J[:, c] = (cols[0] - cols[1]) / (2 * e)
    put(s0)
    Jn = J * scale[None, :] / scale[:, None]
    lam = np.linalg.eigvals(Jn)
    big = float(np.abs(lam).max())
    return dict(dt=dt, eigenvalues=lam, lambda_max=big, sigma=math.log(big) / dt,
                growing=int(np.sum(np.abs(lam) > 1 + 1e-9)), jacobian=Jn, x=base["x"][fl])


def gravity_mode_growth(*, dx: float = 0.08, length: float = 2.88, depth: float = 0.8, modes=(1, 2, 3, 4),
                        dt: float | None = None, **numerics) -> dict:
    """The linear growth of the free surface's gravity modes at rest, from the step's Jacobian (step_jacobian):
    a closed 2D tank `length` x `depth` (m) of still water at `dx`, shifting off (its D ~ |u| has no derivative at
    rest) and CG to 1e-12, `numerics` (Numerics fields) on top. For each mode m (wavenumber k = pi m / length,
    omega = sqrt(g k tanh(k depth))) the eigenvalue whose rotation a step is nearest omega dt; returns its
    frequency, growth rate sigma (1/s) and amplitude change a period exp(sigma T) - 1 (+: growth; water's
    viscous decay is some 1e-5 a period), with the step and the number of growing eigenvalues. At rest the
    free-surface classification does not change under the perturbation, so the map is smooth there."""
    from . import scenes
    from .simulation import Simulation

    kw = dict(dict(shifting=0.0, cg_tol=1e-12, cg_stop="relative"), **numerics)
    scene = scenes.hydrostatic(dim=2, dx=dx, length=length, depth=depth, freeboard=0.3, t_end=1.0, **kw)
    sim = Simulation(scene)
    dt = sim.next_dt() if dt is None else float(dt)
    r = step_jacobian(sim, dt)
    lam = r["eigenvalues"]
    sigma, theta = np.log(np.abs(lam)) / dt, np.angle(lam) / dt
    out = {}
    for m in modes:
        omega = angular_frequency(math.pi * m / length, depth, scene.material.g)
        i = int(np.argmin(np.where(theta > 0, np.abs(theta - omega), np.inf)))   # the forward-rotating one
        out[m] = dict(omega=omega, frequency=float(theta[i]), sigma=float(sigma[i]),
                      per_period=float(math.expm1(sigma[i] * 2 * math.pi / omega)))
    return dict(dt=dt, modes=out, growing=r["growing"], lambda_max=r["lambda_max"])
