"""Time integration of the projection method, Secs. 2.2-2.3 of Zheng et al. 2014.

predictor  u* = u^n + dt (g + nu lap u^n),  r* = r^n + dt u*            Eqs. (6)-(9)
corrector  u^{n+1} = u* - dt/rho* grad p^{n+1}                            Eqs. (10), (13), (18)
position   r^{n+1} = r^n + dt (u^{n+1} + u^n) / 2                         Eq. (15)
Wall particles keep their positions and have their velocities reset to zero (Sec. 2.4).
"""

import math

import taichi as ti

from .kinds import Kind

FINITE_LIMIT = 1e30  # a squared speed or position beyond this is treated as non-finite


@ti.data_oriented
class Integrator:
    def __init__(self, particles, gravity, time_step):
        """time_step: the time-step group of the run's Numerics (its position_update)."""
        self.pt = particles
        self.dim = particles.dim
        self.gravity = ti.Vector(list(gravity))
        self.trapezoid = time_step.position_update == "trapezoid"
        self.bad = ti.field(ti.i32, shape=())     # 1 + index of a non-finite particle, 0 if none
        self.bad_in = ti.field(ti.i32, shape=())  # the same for the state a step started from

    @ti.kernel
    def predictor(self, dt: float, fraction: float) -> float:
        """u* from gravity and the viscous acceleration in acc, r* = r^n + fraction dt u* (Numerics.predictor:
        1 for "full", 1/2 for "half"); returns the largest displacement |r* - r^n|. A non-finite u* or r* is
        flagged in `bad`."""
        dmax = 0.0
        self.bad[None] = 0
        self.bad_in[None] = 0
        for i in range(self.pt.rows[None]):
            self.pt.x0[i] = self.pt.x[i]
            self.pt.v0[i] = self.pt.v[i]
            if not (self.pt.v[i].dot(self.pt.v[i]) + self.pt.x[i].dot(self.pt.x[i]) < FINITE_LIMIT):
                ti.atomic_max(self.bad_in[None], i + 1)
            if self.pt.kind[i] == Kind.FLUID:
                u = self.pt.v[i] + dt * (self.gravity + self.pt.acc[i])
                self.pt.v[i] = u
                self.pt.x[i] += fraction * dt * u
                ti.atomic_max(dmax, fraction * dt * u.norm())
                if not (u.dot(u) + self.pt.x[i].dot(self.pt.x[i]) < FINITE_LIMIT):
                    ti.atomic_max(self.bad[None], i + 1)
            elif self.pt.kind[i] != Kind.MOVING_WALL:  # a paddle keeps its prescribed velocity
                self.pt.v[i] = ti.Vector.zero(float, self.dim)
        return dmax

    @ti.kernel
    def corrector(self, dt: float):
        """u^{n+1} = u* + dt acc (acc = pressure acceleration), r^{n+1} by Eq. (15); flags non-finite state."""
        self.bad[None] = 0
        self.bad_in[None] = 0
        for i in range(self.pt.rows[None]):
            if self.pt.kind[i] == Kind.FLUID:
                u = self.pt.v[i] + dt * self.pt.acc[i]
                self.pt.v[i] = u
                x = self.pt.x0[i] + dt * u
                if ti.static(self.trapezoid):
                    x = self.pt.x0[i] + 0.5 * dt * (u + self.pt.v0[i])
                self.pt.x[i] = x
                s = u.dot(u) + x.dot(x)
                if not (s < FINITE_LIMIT) or not (ti.abs(self.pt.p[i]) < FINITE_LIMIT):
                    ti.atomic_max(self.bad[None], i + 1)
            elif self.pt.kind[i] != Kind.MOVING_WALL:
                self.pt.v[i] = ti.Vector.zero(float, self.dim)

    @ti.kernel
    def keep_acc(self, out: ti.template()):
        """out = acc for fluid particles (0 elsewhere)."""
        for i in range(self.pt.rows[None]):
            a = ti.Vector.zero(float, self.dim)
            if self.pt.kind[i] == Kind.FLUID:
                a = self.pt.acc[i]
            out[i] = a

    @ti.kernel
    def displace(self, dr: ti.template()):
        """r^{n+1} += dr for fluid particles (the density correction of source "projection": positions only)."""
        for i in range(self.pt.rows[None]):
            if self.pt.kind[i] == Kind.FLUID:
                self.pt.x[i] += dr[i]

    @ti.kernel
    def place_moving_walls(self, offset: float, speed: float) -> float:
        """Moving-wall (paddle) particles to x_rest + offset e_x with velocity speed e_x; returns the largest
        displacement."""
        dmax = 0.0
        for i in range(self.pt.rows[None]):
            if self.pt.kind[i] == Kind.MOVING_WALL:
                x = self.pt.x_rest[i]
                x[0] += offset
                ti.atomic_max(dmax, (x - self.pt.x[i]).norm())
                self.pt.x[i] = x
                v = ti.Vector.zero(float, self.dim)
                v[0] = speed
                self.pt.v[i] = v
        return dmax

    @ti.kernel
    def damp(self, dt: float, x0: float, x1: float, sigma_max: float) -> ti.i32:
        """Damping zone (absorbing beach): fluid velocity with x0 < x multiplied by exp(-sigma dt),
        sigma = sigma_max ((x - x0)/(x1 - x0))^2 (grows smoothly from 0). Returns the particles damped."""
        count = 0
        for i in range(self.pt.rows[None]):
            if self.pt.kind[i] == Kind.FLUID:
                s = (self.pt.x[i][0] - x0) / (x1 - x0)
                if s > 0.0:
                    s = ti.min(s, 1.0)
                    self.pt.v[i] *= ti.exp(-sigma_max * s * s * dt)
                    count += 1
        return count

    @ti.kernel
    def max_speed(self) -> float:
        s = 0.0
        for i in range(self.pt.rows[None]):
            if self.pt.kind[i] == Kind.FLUID:
                ti.atomic_max(s, self.pt.v[i].norm())
        return s


def time_step(*, h: float, courant: float, u_max: float, g: float, nu: float,
              dt_max: float | None, force_factor: float = 0.075) -> float:
    """dt = min(C h / u_max, F sqrt(h / g), 0.125 h^2 / nu, dt_max) (CFL, gravity-force and viscous limits).

    The force limit uses g, not the largest particle acceleration: a limit that followed the noisy largest
    particle acceleration made dt jitter from step to step, and the density-invariant source (~1/dt^2) with
    it. Measured in the 2D still-water tank at dx = 0.02 m: F = 0.2 blows up within 1.3 s, F = 0.1 at 6.2 s;
    F = 0.075 (the default) stays still for about 5 s before a corner mode grows (see docs/stability.md)."""
    limits = [force_factor * math.sqrt(h / max(g, 1e-12))]
    if u_max > 0:
        limits.append(courant * h / u_max)
    if nu > 0:
        limits.append(0.125 * h * h / nu)
    if dt_max is not None:
        limits.append(dt_max)
    return min(limits)
