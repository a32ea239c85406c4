"""The stepper: builds the particles, grid, operators and solvers of a scene and advances them.

One step (Secs. 2.2-2.4 of Zheng et al. 2014):
 1. bin particles into cells, reorder them by cell, build the candidate pair list within 2h + skin at r^n
    (Numerics.neighbour_list="direct": the pair list within 2h, which then serves as the candidates too);
 2. rho^n and (corrected variant) L_i^n, viscous acceleration, predictor u*, r* (Eqs. 6-9);
    if a particle moved more than skin/2, re-bin and rebuild the candidates at r*;
 3. filter the pairs within 2h at r* ("direct": walk them from the cells again), rho* (Eq. 12), L_i* (Eq. 17),
    free surface (Eq. 20);
 4. PPE assembly and CG solve (Eqs. 11, 19); probes sampled on p^{n+1} at r*, and with the density source the
    sensors and forces too;
 5. pressure acceleration, the wall (and optional particle) contact rules, corrector and second-order position
    update (Eqs. 13, 15, 18); with the projection source its density correction, then the sensors and forces
    on p^{n+1} at r^{n+1} (Simulation._sample_walls).
"""
from __future__ import annotations

import math
import time as _time
import warnings

import numpy as np
import taichi as ti

from .backend import ensure_init, release_free_memory
from .errors import PressureSolveError, SprayWarning, WaterLossError
from .geometry import build_particles, neighbours_per_particle
from .grid import CellGrid, PairList
from .guards import StepGuards
from .integrator import Integrator, time_step
from .kinds import Kind
from .methods import PREDICTOR_FRACTION
from .mirror import CARRIED, Mirror, ghost_count
from .kernels import SUPPORT
from .operators import Operators
from .outflow import Outflow
from .particles import Particles
from .pressure import PressureSolver
from .probes import ForceSampler, LineSampler, ProbeSampler, warn_probes
from .scene import Scene

PAIR_MARGIN = 1.3  # pair capacity over the lattice neighbour count (room for compression and disorder)

# The particle properties (taisph.particles) that each pass of a step writes, by the pass's name; a number is the
# position of an argument that is a property written too (density's `out`). `Stepper._run` runs a pass and then
# hands a mirror plane's ghosts those of its writes that neighbour sums read (mirror.CARRIED), so the passes
# declare their outputs here once and no call site synchronises the ghosts by hand. With `Stepper.audit_writes`
# every pass is checked against its entry (tests/unit/test_mirror.py).
WRITES = {
    "density": ("rho", "rho_fluid", 1),
    "fluid_correction": ("L",),
    "correction": ("L",),
    "viscous_acceleration": ("acc",),
    "predictor": ("x", "v", "x0", "v0"),
    "_move_paddle": ("x", "v"),
    "classify": ("unknown", "p"),
    "zero_guess": ("p",),
    "extrapolate_guess": ("p", "p_prev"),
    "surface_values": ("p",),
    "assemble": (),
    "find_isolated": ("unknown", "p"),
    "solve": ("p",),
    "solve_density": ("p",),
    "restore_pressure": ("p",),
    "pressure_acceleration": ("acc",),
    "keep_acc": (),
    "wall_contact": ("acc",),
    "particle_contact": ("acc",),
    "corrector": ("x", "v"),
    "displace": ("x",),
    "damp": ("v",),
    "shift": ("x", "acc"),
}


class _NoMirror:
    """Stands in for taisph.mirror.Mirror in a scene without a symmetry plane: every call does nothing."""

    @staticmethod
    def drop():
        return 0

    @staticmethod
    def sync(*names):
        pass


class Stepper(StepGuards):
    """A scene's particles, grid, operators and solvers, and one step of them (`step`); the run loop, snapshots and
    resume are taisph.simulation.Simulation's."""

    audit_writes = False   # check every pass's writes against WRITES (tests; it reads every field twice a pass)

    def __init__(self, scene: Scene):
        self.backend = ensure_init()
        self.scene = scene
        num, dim, dx = scene.numerics, scene.dim, scene.dx
        self.h = scene.h
        self.skin = num.skin_factor * self.h
        self.r_list = SUPPORT * self.h + self.skin
        data = build_particles(scene)
        self.data = data
        self.n = data.n
        self.gravity = tuple([0.0] * (dim - 1) + [-scene.material.g])
        capacity = self.n
        if scene.mirror:  # room for the mirror ghosts: those of the first step times Numerics.mirror_room
            first = ghost_count(data.x, scene.tank.lo[1], self.r_list)
            capacity += math.ceil(num.mirror_room * first) + 64
        self.particles = pt = Particles(dim, capacity, previous_pressure=num.pressure_guess == "extrapolated",
                                        mirror=scene.mirror)
        pt.load(data)
        layers = scene.wall_layers
        lo = np.asarray(scene.tank.lo) - (layers + 1) * dx
        self.mirror = None
        if scene.mirror:
            lo[1] = min(lo[1], scene.tank.lo[1] - self.r_list - dx)   # the ghosts' side of the plane
            self.mirror = Mirror(pt, scene.tank.lo[1], self.r_list, serial=self.backend.arch == "cpu",
                                 room=num.mirror_room)
        self.ghosts = self.mirror or _NoMirror   # what the stages drop, make and sync: the mirror or a stand-in
        hi = np.asarray(scene.tank.hi) + (layers + 1) * dx
        # headroom above the open top: spray above it is taken out (taisph.outflow) at a step's start; the grid
        # reaches one cell higher, so spray that crosses that level within a step (its r*, binned again when it
        # moved more than half the skin) is still inside the grid until the next step takes it out
        spray_top = scene.tank.hi[-1] + num.headroom * scene.tank.size[-1]
        hi[-1] = spray_top + self.r_list
        self.grid = CellGrid(pt, lo, hi, self.r_list)
        self.outflow = Outflow(pt, scene, spray_top)
        self.n_fluid = int(data.n_fluid)
        # spray taken out (taisph.outflow): generation index, step, time, position and velocity as it left
        self.out = {"pid": np.zeros(0, np.int64), "step": np.zeros(0, np.int64), "t": np.zeros(0),
                    "x": np.zeros((0, dim)), "v": np.zeros((0, dim))}
        self._out_new: dict | None = None  # this step's, for the run file
        self.direct = num.neighbour_list == "direct"
        # the list the operators use at r^n is walked from the cells within this: the candidates' 2h + skin, or
        # with "direct" the pairs' own 2h (one list serves both)
        self.r_near = SUPPORT * self.h if self.direct else self.r_list
        cand_cap, pair_cap = self._pair_capacities()
        self.pairs = PairList(pt, pair_cap, self.grid.scan, "pair")
        self.candidates = self.pairs if self.direct else PairList(pt, cand_cap, self.grid.scan, "candidate")
        self.ops = Operators(pt, h=self.h, mass=data.mass, nu=scene.material.nu, nu_artificial=scene.nu_artificial,
                             rho0=scene.material.rho0, kernel=num.kernel, pressure=num.pressure)
        self.ppe = PressureSolver(pt, pair_cap, h=self.h, mass=data.mass, dx=scene.dx, rho0=scene.material.rho0,
                                  gravity=self.gravity, divergence_threshold=scene.divergence_threshold,
                                  kernel=num.kernel, pressure=num.pressure, surface=num.surface, walls=num.walls,
                                  time_step=num.time_step, grid=self.grid)
        # scratch of the particle contact rule (its Jacobi pass), allocated only where the rule is on
        self.contact_du = ti.Vector.field(dim, float, shape=pt.capacity) if num.particle_contact > 0 else None
        self.integ = Integrator(pt, self.gravity, num.time_step)
        # source "projection": the density correction's displacement (PressureSolver.density_rhs)
        self.dr = ti.Vector.field(dim, float, shape=pt.capacity) if num.source == "projection" else None
        # sensors and forces are read where the formulation holds the density at rho0 (_sample_walls): at r*
        # with the summation density (density source), at r^{n+1} with m / rho0 (projection)
        self.walls_after_corrector = self.dr is not None
        self.probes = ProbeSampler(pt, self.grid, scene.probes, h=self.h, gravity=self.gravity, mass=data.mass)
        self.forces = ForceSampler(pt, scene, data, h=self.h, mass=data.mass, rho0=scene.material.rho0,
                                   reference_volume=self.walls_after_corrector)
        self.gauges = LineSampler(pt, scene)
        self.corrected = num.kernel_gradient == "corrected"
        self.motion = None
        if scene.wave_maker is not None:
            self.motion = scene.wave_maker.motion(scene.still_water_depth, scene.material.g)
        self.t = 0.0
        self.step_count = 0
        self.resumed_snapshot_every: float | None = None  # the interval of the run file resumed from
        self._u_max = 0.0
        # Numerics.speed_limit in m/s: multiples of sqrt(g D), D the water's initial height (+ dx)
        fluid_z = data.x[data.kind == Kind.FLUID, -1]
        self.speed_cap = (num.speed_limit * math.sqrt(scene.material.g * (np.ptp(fluid_z) + dx))
                          if num.speed_limit > 0 and fluid_z.size else math.inf)
        self._dt_last = 0.0  # the last step's dt: 0 until a step has been solved (no p^{n-1} to extrapolate from)
        self.samples = {"probes": np.zeros(0), "wet": np.zeros(0), "gauges": np.zeros(0), "forces": np.zeros(0)}
        self.last_stats: dict = {}
        self._first_step = True
        release_free_memory()  # the set-up's numpy temporaries and the compile garbage of the sizing kernels

    def _pair_capacities(self) -> tuple[int, int]:
        """Entries to preallocate for the candidate list (within 2h + skin) and the pair list (within 2h):
        Numerics.max_neighbours per particle when given; else pair_room times the pairs of the particles as
        they start (binned once here); a mirrored scene, whose ghosts' pairs do not exist before the first
        step, from the lattice count of a full support times PAIR_MARGIN."""
        num, n = self.scene.numerics, self.n
        if num.max_neighbours is not None:
            return n * num.max_neighbours, n * num.max_neighbours
        radii = (self.r_near, SUPPORT * self.h)
        if self.scene.mirror:
            dim, dx = self.scene.dim, self.scene.dx
            return tuple(n * (math.ceil(PAIR_MARGIN * neighbours_per_particle(dim, dx, r)) + 4) for r in radii)
        self.grid.bin()
        pairs = self.grid.count_pairs(radii[1])
        cand = pairs if self.direct else self.grid.count_pairs(radii[0])   # "direct" allocates no candidate list
        return tuple(math.ceil(num.pair_room * c) + 64 for c in (cand, pairs))

    # -- one step -------------------------------------------------------------------------------------------
    def _run(self, part, name: str, *args):
        """Run the pass `name` of `part` (an operator, solver or integrator, or the stepper), then sync to the
        ghosts the properties it writes (WRITES[name]) that neighbour sums read (mirror.CARRIED). Returns what the
        pass returns."""
        writes = WRITES[name]
        before = self._fields_now() if self.audit_writes else None
        result = getattr(part, name)(*args)
        names = [w if isinstance(w, str) else self._name_of(args[w]) for w in writes]
        if before is not None:
            self._audit(name, before, names)
        self.ghosts.sync(*[n for n in names if n in CARRIED])
        if before is not None and self.mirror is not None:
            stale = self.mirror.stale(CARRIED)
            if stale:
                raise AssertionError(f"after the pass {name!r} the ghosts' {stale} differ from their "
                                     f"sources': a later pass would read stale values")
        return result

    def _name_of(self, field) -> str:
        for name, f in vars(self.particles).items():
            if f is field:
                return name
        raise ValueError(f"a pass wrote a field that is no particle property ({field!r}): WRITES names properties")

    def _fields_now(self) -> dict:
        rows = int(self.particles.rows[None])
        return {name: f.to_numpy()[:rows] for name, f in vars(self.particles).items()
                if isinstance(f, (ti.Field, ti.MatrixField)) and f.shape == (self.particles.capacity,)}

    def _audit(self, name: str, before: dict, declared):
        after = self._fields_now()
        changed = {k for k in before if not np.array_equal(before[k], after[k], equal_nan=True)}
        if changed - set(declared):
            raise AssertionError(f"the pass {name!r} wrote {sorted(changed - set(declared))}, which WRITES does "
                                 f"not declare (it declares {list(declared)})")

    def next_dt(self) -> float:
        num = self.scene.numerics
        return time_step(h=self.h, courant=num.courant, u_max=self._u_max,
                         g=self.scene.material.g, nu=self.scene.material.nu + self.scene.nu_artificial,
                         dt_max=num.dt_max,
                         force_factor=num.force_factor)

    def _sample_walls(self, k: int, t: float, p_probe, p_cap: float):
        """Sensors (Eqs. 21-22) and force gauges on p^{n+1}, where the formulation holds the density at rho0:
        their pair sum over wall particles depends on the wall-water gap, and r* carries the predictor's
        excursion g dt^2 towards the bed (8 % of dx at the velocity CFL in still water, dx = 0.02 m), which the
        density source removes at r* and the projection only at r^{n+1} (docs/stability.md, sensors under the
        projection). Then every sample is checked."""
        p_sensor, force = self.forces.sample(self.pairs)
        self.samples["probes"] = np.concatenate([p_probe, p_sensor])
        self.samples["wet"] = self.probes.last_wet
        self.samples["forces"] = force
        if k == 1:
            warn_probes(self.scene, self.probes.last_wet, stacklevel=5)   # naming the caller of step()
        self._check_samples(k, t, p_cap)

    def step(self, dt: float | None = None) -> dict:
        """One step of the projection (the module docstring's five stages); returns its statistics, which the
        run file's per-step columns record (`last_stats`). The stages' wall-clock seconds: elapsed_neighbour
        (binning and the lists), elapsed_operators (the SPH sums), elapsed_pressure (assembly and solve),
        elapsed_step (all)."""
        k, t = self.step_count + 1, self.t
        self._out_new = None
        if dt is None:
            dt = self.next_dt()
            self._check_dt(dt, k, t)
        c0 = _time.perf_counter()
        folded, n_out = self._bin_at_rn(k, t)
        c1 = _time.perf_counter()
        fraction, dmax = self._predict(dt, k, t)
        c2 = _time.perf_counter()
        rebuilds = self._pairs_at_rstar(dmax, k, t)
        c3 = _time.perf_counter()
        l_fallbacks = self._fields_at_rstar()
        c4 = _time.perf_counter()
        info, iso = self._solve_pressure(dt, k, t)
        c5 = _time.perf_counter()
        p_big, held, pheld, density_cg = self._correct(dt, k, t, info, fraction, dmax)
        c6 = _time.perf_counter()
        self.t = t + dt
        self.step_count = k
        self._dt_last = dt
        if self._first_step:
            self._first_step = False
            release_free_memory()  # the first step compiled the step's kernels
        self.last_stats = dict(
            step=k, t=self.t, dt=dt, cg_iters=info.iterations, cg_residual=info.residual,
            n_unknown=info.unknowns, max_speed=self._u_max, L_fallbacks=l_fallbacks,
            pair_fallbacks=info.symmetric_fallbacks, rebuilds=rebuilds, wall_held=held, particle_held=pheld,
            ghosts=self.mirror.n_ghost if self.mirror is not None else 0, folded=folded,
            out=n_out, out_total=len(self.out["pid"]),
            anchored=iso.anchored, cut_off=iso.unknowns, graph_sweeps=iso.sweeps, cg_restarts=info.restarts,
            cg_floor=info.floor, density_cg=density_cg,
            p_max=p_big,
            elapsed_neighbour=(c1 - c0) + (c3 - c2), elapsed_operators=(c2 - c1) + (c4 - c3) + (c6 - c5),
            elapsed_pressure=c5 - c4, elapsed_step=c6 - c0)
        return self.last_stats

    def _bin_at_rn(self, k: int, t: float) -> tuple[int, int]:
        """Stage 1: spray out, bin and reorder by cell, the mirror's ghosts, the candidates at r^n. Returns the
        ghosts folded back and the spray taken out."""
        mirror = self.ghosts
        folded = mirror.drop()
        n_out = self._take_out_spray(k, t)
        self.grid.bin(k, t)
        self.grid.reorder()
        if self.mirror is not None:
            mirror.make(k, t)
            self.grid.bin(k, t)
        self.candidates.build_from_cells(self.grid, self.r_near, k, t)
        ti.sync()
        return folded, n_out

    def _predict(self, dt: float, k: int, t: float) -> tuple[float, float]:
        """Stage 2: rho^n, L^n, the viscous acceleration, u* and r* (Eqs. 6-9), the paddle at t^{n+1}. Returns the
        predictor's fraction of the step and its largest displacement."""
        ops, run = self.ops, self._run
        run(ops, "density", self.candidates, self.particles.rho_n)
        self.particles.unknown.fill(1)  # every wall counts in L^n (the free surface is classified at r*)
        if self.corrected:   # L^n is read by the fluid rows' viscous term only: walls get theirs at r*
            run(ops, "fluid_correction", self.candidates)
        run(ops, "viscous_acceleration", self.candidates)
        fraction = PREDICTOR_FRACTION[self.scene.numerics.predictor]
        dmax = run(self.integ, "predictor", dt, fraction)
        self._check_finite(k, t, "predictor")
        if self.motion is not None:  # the paddle at t^{n+1} for the projection
            dmax = max(dmax, run(self, "_move_paddle", t + dt))
        ti.sync()
        return fraction, dmax

    def _pairs_at_rstar(self, dmax: float, k: int, t: float) -> int:
        """Stage 3a: the pairs within 2h at r* (binned again when a particle moved more than skin/2; returns 1
        then)."""
        rebuilds = 0
        if 2.0 * dmax > self.skin:
            if self.mirror is not None:  # a particle may have come within reach of the plane
                self.mirror.drop(fold=False)   # mid-step: the corrector still needs r^n of every particle
                self.mirror.make(k, t)
            self.grid.bin(k, t)
            if not self.direct:
                self.candidates.build_from_cells(self.grid, self.r_list, k, t)
            rebuilds = 1
        if self.direct:  # r* is within skin/2 of the binned positions: the cells of size 2h + skin still cover 2h
            self.pairs.build_from_cells(self.grid, SUPPORT * self.h, k, t)
        else:
            self.pairs.build_from(self.candidates, SUPPORT * self.h, k, t)
        ti.sync()
        return rebuilds

    def _fields_at_rstar(self) -> int:
        """Stage 3b: rho* (Eq. 12), the free surface (Eq. 20), L* (Eq. 17). Returns L's fallbacks."""
        ops, run = self.ops, self._run
        run(ops, "density", self.pairs, self.particles.rho)
        run(self.ppe, "classify", self.pairs)
        l_fallbacks = 0
        if self.corrected:
            run(ops, "correction", self.pairs)
            l_fallbacks = int(ops.fallbacks[None])
        ti.sync()
        return l_fallbacks

    def _solve_pressure(self, dt: float, k: int, t: float):
        """Stage 4: the PPE's guess, assembly (Eq. 19 with the source of Numerics.source), the cut-off water
        check and the CG solve. Returns the solve's SolveInfo and the Isolation found."""
        ppe, run, num = self.ppe, self._run, self.scene.numerics
        guess = num.pressure_guess
        if guess == "zero":
            run(ppe, "zero_guess")
        elif guess == "extrapolated":
            run(ppe, "extrapolate_guess", dt / self._dt_last if self._dt_last else 0.0, int(self._dt_last > 0))
        if ppe.half_spacing:
            run(ppe, "surface_values", self.pairs)
        run(ppe, "assemble", self.pairs, dt)
        iso = run(ppe, "find_isolated", self.pairs, num.isolated_water == "anchor")
        if iso.unknowns and not iso.anchored:
            raise PressureSolveError(
                f"water is cut off from every free-surface (p = 0) particle: {iso.unknowns} unknowns in "
                f"{iso.bodies} {'body' if iso.bodies == 1 else 'bodies'} whose pressure the PPE cannot determine "
                f"(its matrix is singular there); "
                f"Numerics.isolated_water = 'anchor' sets each body's least dense particle to p = 0 instead",
                step=k, time=t + dt, unknowns=iso.unknowns, bodies=iso.bodies, **self._where(iso.particle))
        if iso.anchored:  # the plate's wall rows read which neighbours are unknowns: assemble again
            run(ppe, "assemble", self.pairs, dt)
        info = run(ppe, "solve", self.pairs)
        ti.sync()
        return info, iso

    def _correct(self, dt: float, k: int, t: float, info, fraction: float, dmax: float):
        """Stage 5: the solve's answer checked, probes, the density correction (source "projection"), the
        pressure acceleration (Eq. 18), the contact rules, the corrector and position update (Eqs. 13, 15), the
        damping zone, sensors and forces, gauges, shifting. Returns (largest |p|, particles held by the wall
        and the particle contact rules, the density correction's CG iterations)."""
        ops, ppe, integ, run = self.ops, self.ppe, self.integ, self._run
        num = self.scene.numerics
        self._require_converged(info, "the pressure solve", k, t + dt)
        p_big, p_probe, p_cap = self._check_pressure(dt, k, t, info, fraction, dmax)
        if not self.walls_after_corrector:
            self._sample_walls(k, t + dt, p_probe, p_cap)
        density_cg = 0
        if self.dr is not None:   # source "projection": the density error is corrected in positions only
            dinfo = run(ppe, "solve_density", self.pairs, num.density_relaxation)   # the ghosts take psi as p
            self._require_converged(dinfo, "the density correction's solve", k, t + dt)
            density_cg = dinfo.iterations
            run(ops, "pressure_acceleration", self.pairs)   # -grad(psi)/rho0: the displacement itself
            run(integ, "keep_acc", self.dr)
            run(ppe, "restore_pressure")
        run(ops, "pressure_acceleration", self.pairs)
        held = 0
        if num.wall_contact > 0 or num.plate_contact > 0 or num.plate_top_contact > 0:
            held = int(run(ops, "wall_contact", self.pairs, dt, num.wall_contact * self.scene.dx,
                           num.plate_contact * self.scene.dx, num.plate_top_contact * self.scene.dx))
        pheld = 0
        if self.contact_du is not None:   # reads its neighbours' accelerations: the ghosts' are synced
            pheld = int(run(ops, "particle_contact", self.pairs, dt, num.particle_contact * self.scene.dx,
                            self.contact_du))
        run(integ, "corrector", dt)
        if self.dr is not None:
            run(integ, "displace", self.dr)
        self._check_finite(k, t + dt, "corrector")
        if self.scene.damping is not None:
            dz = self.scene.damping
            run(integ, "damp", dt, dz.x0, dz.x1, dz.sigma_max)
        if self.walls_after_corrector:
            self._sample_walls(k, t + dt, p_probe, p_cap)
        self._u_max = integ.max_speed()
        self.samples["gauges"] = self.gauges.sample()
        self._check_gauges(k, t + dt)
        if num.shifting > 0:
            run(ops, "shift", self.candidates, num.shifting, dt,
                num.shifting_speed * math.sqrt(self.scene.material.g * self.h))
        ti.sync()
        return p_big, held, pheld, density_cg

    def _check_pressure(self, dt: float, k: int, t: float, info, fraction: float, dmax: float):
        """The solve's answer within the physical bound (PressureSolveError otherwise), the probes sampled.
        Returns (largest |p|, the probes' values, the bound)."""
        num = self.scene.numerics
        u_star = dmax / (fraction * dt) if fraction > 0 else self._u_max  # the predictor's fastest particle
        p_cap = self.pressure_cap(max(self._u_max, u_star))
        p_big, worst = self.ppe.largest_pressure()
        if not p_big <= p_cap:
            raise PressureSolveError(f"the pressure solve's answer is outside the physical bound: |p| = {p_big:.3g} Pa "
                                     f"> Numerics.pressure_bound = {num.pressure_bound:g} times rho0 (g Z + u_max^2) "
                                     f"= {p_cap:.3g} Pa", step=k, time=t + dt, iterations=info.iterations,
                                     residual=f"{info.residual:.3e}", unknowns=info.unknowns,
                                     pressure=f"{p_big:.3g} Pa", **self._where(worst))
        return p_big, self.probes.sample(), p_cap

    def _take_out_spray(self, step: int, time: float, pids=None) -> int:
        """Take out the spray beyond the open top (taisph.outflow), record it, warn the first time, and stop with
        WaterLossError once more than Numerics.spray_limit of the water has left. Returns how many left now."""
        self._out_new = None
        gone = self.outflow.take_out(self.grid.members, pids)
        if gone is None:
            return 0
        n = len(gone["pid"])
        gone.update(step=np.full(n, step, np.int64), t=np.full(n, time))
        first = len(self.out["pid"]) == 0
        self.out = {key: np.concatenate([self.out[key], gone[key]]) for key in self.out}
        self._out_new = gone
        if pids is not None:   # restored on resume: recorded already
            return n
        total = len(self.out["pid"])
        frac = total / max(self.n_fluid, 1)
        where = dict(particle=int(gone["pid"][0]), position=tuple(round(float(c), 6) for c in gone["x"][0]))
        if first:
            warnings.warn(f"spray left the domain over the open top at step {step}, t = {time:.6g} s "
                          f"(particle {where['particle']} at {where['position']}): it is taken out of the "
                          f"computation and counted (run file /out, steps/out)", SprayWarning, stacklevel=4)
        limit = self.scene.numerics.spray_limit
        if frac > limit:
            raise WaterLossError(f"{total} fluid particles ({100 * frac:.3g} % of the water) have left over the open "
                                 f"top, more than Numerics.spray_limit = {limit:g} of it (raise the tank's walls or "
                                 f"Numerics.headroom, or the limit if that loss is acceptable)",
                                 step=step, time=time, out=total, **where)
        return n

    def pressure_cap(self, u_max: float) -> float:
        """The largest |p| (Pa) a step may produce: Numerics.pressure_bound times rho0 (g Z + u_max^2), Z the height
        of the domain (the grid, from below the bed to the top of the headroom), u_max the fastest fluid particle
        at t^n or after the predictor. A hydrostatic column is rho0 g Z at most and a stagnation pressure
        rho0 u^2 / 2; a solve's answer far beyond both is no pressure but the null space of a singular system
        (the -2e16 Pa of cut-off water, docs/stability.md) or an instability."""
        mat = self.scene.material
        z = float(self.grid.hi[-1] - self.grid.lo[-1])
        return self.scene.numerics.pressure_bound * mat.rho0 * (mat.g * z + u_max * u_max)

    def _move_paddle(self, t: float) -> float:
        """Place the paddle at S(t) with velocity U(t) and hand its acceleration to the wall rows of the PPE;
        returns the largest paddle-particle displacement."""
        m = self.motion
        s, u = float(m.displacement(t)), float(m.velocity(t))
        e = 1e-5
        a = (float(m.velocity(t + e)) - float(m.velocity(max(t - e, 0.0)))) / (t + e - max(t - e, 0.0))
        acc = [0.0] * self.scene.dim
        acc[0] = a
        self.ppe.wall_acc[None] = acc
        return float(self.integ.place_moving_walls(s, u))

    def series_names(self) -> dict:
        """Names of the sampled series, by run-file group."""
        return {"probes": self.probes.names + self.forces.names, "wet": self.probes.names,
                "gauges": self.gauges.names, "forces": self.forces.force_names}

    def out_summary(self) -> dict:
        """Spray taken out so far: {"out": particles, "out_fraction": of the water's mass}."""
        n = len(self.out["pid"])
        return {"out": n, "out_fraction": n / max(self.n_fluid, 1)}

    def state_by_pid(self) -> dict:
        """Particle state in generation order: x, v, p, rho, kind. A particle taken out as spray keeps the position
        and velocity it left with, p = 0 and rho = 0 (no density: it is in no sum); `self.out` says when."""
        pt = self.particles
        state = {name: pt.get_by_pid(name) for name in ("x", "v", "p", "rho", "kind")}
        gone = self.out["pid"]
        if len(gone):
            state["x"][gone] = self.out["x"]
            state["v"][gone] = self.out["v"]
            state["kind"][gone] = Kind.FLUID
        return state
