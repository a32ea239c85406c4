"""The stepper: advances the parts of a scene (taisph.parts.StepParts) one step at a time.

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
    on p^{n+1} at r^{n+1} (Stepper._sample_walls).
"""
from __future__ import annotations

import math
import time as _time

import numpy as np
import taichi as ti

from .backend import release_free_memory
from .errors import PressureSolveError
from .guards import StepGuards
from .integrator import time_step
from .kernels import SUPPORT
from .kinds import Kind
from .methods import PREDICTOR_FRACTION
from .outflow import SprayRecord
from .parts import StepParts
from .passes import PassRunner
from .probes import warn_probes


class Stepper(StepParts, PassRunner, SprayRecord, StepGuards):
    """One step of a scene's parts (`step`, in stages; the parts are taisph.parts.StepParts'); the run loop,
    snapshots and resume are taisph.simulation.Simulation's."""

    # -- one step -------------------------------------------------------------------------------------------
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
            cg_floor=info.floor, cg_tolerance=info.tolerance, density_cg=density_cg,
            laplacian_solves=info.solves, laplacian_residual=info.consistency_residual,
            laplacian_kept_out=info.kept_out,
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
        self.grid.bin(k, t)   # a particle outside the grid leaked: ParticleEscapeError, before the reach check
        self.grid.reorder()
        self._check_reach(k, t, "r^n")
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
        run(self.ppe, "count_every_wall")   # every wall counts in L^n (the free surface is classified at r*)
        if self.corrected:   # L^n is read by the fluid rows' viscous term only: walls get theirs at r*
            run(ops, "fluid_correction", self.candidates)
        run(ops, "viscous_acceleration", self.candidates)
        fraction = PREDICTOR_FRACTION[self.scene.numerics.predictor]
        dmax = run(self.integ, "predictor", dt, fraction)
        self._check_finite(k, t, "predictor")
        self._check_reach(k, t, "r* (after the predictor)")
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
        if ppe.first_order:   # the deferred correction starts from G p^n (taisph.consistency)
            run(ppe, "lag_gradient", self.pairs, int(self.step_count > 0))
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
        if ppe.first_order:
            info = ppe.solve_first_order(run, self.pairs, info)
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
        margins = [f * self.scene.dx for f in (num.wall_contact, num.plate_contact, num.plate_top_contact)]   # m
        holds = any(m > 0 for m in margins)   # the contact rule: velocity, then the displacements no velocity carries
        if holds:
            held = int(run(self.stab, "wall_contact", self.pairs, dt, *margins))
        pheld = 0
        if self.contact_du is not None:   # reads its neighbours' accelerations: the ghosts' are synced
            pheld = int(run(self.stab, "particle_contact", self.pairs, dt, num.particle_contact * self.scene.dx,
                            self.contact_du))
        run(integ, "corrector", dt)
        if self.dr is not None:
            if holds:   # the density correction's displacement
                held += int(run(self.stab, "wall_contact_displacement", self.pairs, self.dr, *margins))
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
        if num.shifting > 0:   # held at the same margins (all 0: not held)
            held += int(run(self.stab, "shift", self.candidates, num.shifting, dt,
                            num.shifting_speed * math.sqrt(self.scene.material.g * self.h), *margins))
        ti.sync()
        return p_big, held, pheld, density_cg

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
