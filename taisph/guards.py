"""The checks of a step: each stops a run with a named error (taisph.errors) that carries the step, the time and
where (the particle, its position) before a wrong value is used or written. Mixed into `taisph.stepper.Stepper`,
whose state they read."""
from __future__ import annotations

import numpy as np

from .errors import (NonFiniteError, PressureSolveError, ResultError, RunawayError, TimeStepCollapseError,
                     WallReachError)
from .integrator import time_step
from .kinds import Kind

SAMPLE_MARGIN = 4.0  # sensors and force gauges: their kernel-sum weights over the pressure bound


class StepGuards:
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

    def pressure_cap(self, u_max: float) -> float:
        """The largest |p| (Pa) a step may produce: Numerics.pressure_bound times rho0 (g Z + u_max^2), Z the height
        of the domain (the grid, from below the bed to the top of the headroom), u_max the fastest fluid particle
        at t^n or after the predictor. A hydrostatic column is rho0 g Z at most and a stagnation pressure
        rho0 u^2 / 2; a solve's answer far beyond both is no pressure but the null space of a singular system
        (the -2e16 Pa of cut-off water, docs/stability.md) or an instability."""
        mat = self.scene.material
        z = float(self.grid.hi[-1] - self.grid.lo[-1])
        return self.scene.numerics.pressure_bound * mat.rho0 * (mat.g * z + u_max * u_max)

    def _require_converged(self, info, what: str, step: int, time: float):
        """Stop with PressureSolveError naming the worst row when a solve did not converge."""
        if not info.converged:
            raise PressureSolveError(f"{what} did not converge ({info.reason})", step=step, time=time,
                                     iterations=info.iterations, residual=f"{info.residual:.3e}",
                                     tolerance=f"{info.tolerance:.3e}", unknowns=info.unknowns,
                                     **self._where(self.ppe.worst_row()))


    def _where(self, i: int) -> dict:
        """particle (generation index) and position of storage index i, for an error's message ({} if i < 0)."""
        if i < 0:
            return {}
        return dict(particle=int(self.particles.pid[i]),
                    position=tuple(round(float(c), 6) for c in self.particles.x[i].to_numpy()))


    def _check_samples(self, step: int, time: float, p_cap: float):
        """Probes, sensors and force gauges of this step are finite and within the pressure bound (sensors and
        forces with SAMPLE_MARGIN for their kernel-sum weights): a value that is not stops the run by name
        (ResultError) and never lands in the run file."""
        n_probe = self.probes.n
        vals = self.samples["probes"]
        for k, name in enumerate(self.probes.names + self.forces.names):
            cap = p_cap + self.scene.material.rho0 * self.scene.material.g * 2 * self.h if k < n_probe \
                else SAMPLE_MARGIN * p_cap
            if not abs(vals[k]) <= cap:
                raise ResultError(f"{'probe' if k < n_probe else 'sensor'} {name!r} read {vals[k]:.3g} Pa, outside "
                                  f"+-{cap:.3g} Pa (the step's pressure bound)", step=step, time=time, sample=name)
        force = self.samples["forces"]
        if force.size:
            members = self.forces.member_count[len(self.forces.sensors):]
            cap = SAMPLE_MARGIN * p_cap * np.repeat(members, self.scene.dim) * self.scene.dx ** (self.scene.dim - 1)
            bad = np.flatnonzero(~(np.abs(force) <= cap))
            if bad.size:
                b = int(bad[0])
                raise ResultError(f"force {self.forces.force_names[b]!r} read {force[b]:.3g} N, outside "
                                  f"+-{cap[b]:.3g} N (the pressure bound over its wall particles' faces)",
                                  step=step, time=time, sample=self.forces.force_names[b])

    def _check_gauges(self, step: int, time: float):
        """Gauges read NaN where no water reaches them, else a coordinate inside the domain."""
        g = self.samples["gauges"]
        if not g.size:
            return
        lo = float(np.min(self.grid.lo)) - self.scene.dx
        hi = float(np.max(self.grid.hi)) + self.scene.dx
        bad = np.flatnonzero(~np.isnan(g) & ~((g >= lo) & (g <= hi)))
        if bad.size:
            b = int(bad[0])
            raise ResultError(f"gauge {self.gauges.names[b]!r} read {g[b]:.6g} m, outside the domain "
                              f"[{lo:.6g}, {hi:.6g}] m", step=step, time=time, sample=self.gauges.names[b])


    def _check_reach(self, step: int, time: float, where: str):
        """Stop with WallReachError where a fluid particle below the rim came nearer to a walled face than the
        clearance the walls were made for (Numerics.wall_particles "reachable"; nothing to check for "all")."""
        reach = self.reach
        if reach is None:
            return
        n = int(reach.outside())
        if n:
            i = int(reach.worst[None])
            raise WallReachError(f"{n} fluid particle(s) came nearer than {reach.clearance:.3g} m (a quarter of the "
                                 f"wall-contact margin) to a walled face of the tank at {where}: the wall layers made "
                                 f"under Numerics.wall_particles='reachable' assume that clearance (a leak through "
                                 f"the contact rule, or a rule too weak for this flow; wall_particles='all' makes "
                                 f"every layer)", step=step, time=time, **self._where(i))

    def _check_dt(self, dt: float, step: int, time: float):
        """Stop a run with a runaway particle: one faster than Numerics.speed_limit (RunawayError), or one that
        has collapsed the CFL step under Numerics.dt_floor of its other limits (TimeStepCollapseError). A
        particle that runs away shortens dt towards zero over thousands of steps before it turns NaN (the
        a/dx = 80 dam break: dt under 1e-5 s 6,000 steps before a NonFiniteError, docs/stability.md), and the
        floor alone let a 2D plate run go on at 73-94 m/s for 2 s (docs/stability.md, plate impact)."""
        num = self.scene.numerics
        if self._u_max > self.speed_cap:
            self._raise_runaway(RunawayError, f"a fluid particle ran faster than Numerics.speed_limit = "
                                f"{num.speed_limit:g} sqrt(g D) = {self.speed_cap:.3g} m/s (D the fluid's initial "
                                f"vertical extent + dx; raise the limit, or set it to 0, only if such speeds "
                                f"are physical)",
                                step, time)
        if num.dt_floor <= 0 or self._u_max <= 0:
            return
        other = time_step(h=self.h, courant=num.courant, u_max=0.0, g=self.scene.material.g,
                          nu=self.scene.material.nu + self.scene.nu_artificial, dt_max=num.dt_max,
                          force_factor=num.force_factor)
        if dt >= num.dt_floor * other:
            return
        self._raise_runaway(TimeStepCollapseError, f"the time step collapsed to dt = {dt:.3g} s, under dt_floor = "
                            f"{num.dt_floor:g} of its force/viscous limit {other:.3g} s: the CFL limit follows a "
                            f"particle at {self._u_max:.3g} m/s (a runaway; lower Numerics.dt_floor, or set it "
                            f"to 0, only if such speeds are physical)", step, time)

    def _raise_runaway(self, error, message: str, step: int, time: float):
        """Raise `error` naming the fastest fluid particle."""
        pt = self.particles
        speed = np.linalg.norm(pt.get("v"), axis=1)
        speed[pt.get("kind") != Kind.FLUID] = -1.0
        i = int(np.argmax(speed))
        raise error(message, step=step, time=time, **self._where(i), speed=f"{speed[i]:.3g} m/s")

    def _check_finite(self, step, time, phase):
        bad = int(self.integ.bad_in[None]) or int(self.integ.bad[None])
        if bad:
            i = bad - 1
            pt = self.particles
            raise NonFiniteError(f"a particle's state became NaN or infinite in the {phase}", step=step, time=time,
                                 **self._where(i), velocity=tuple(float(c) for c in pt.v[i].to_numpy()))
