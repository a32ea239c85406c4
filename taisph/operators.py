"""SPH operators on a stored pair list: summation density, the corrected kernel gradient, viscosity, pressure
gradient and the gradient of a scalar field (the contact rules and shifting are taisph.stabilisers'). Every
pass reads pairs the same way (PairList.walk): x_ij = x_i - x_j, r_ij, w_ij, dw_ij = dW/dr x_ij / r_ij (the
gradient with respect to x_i).

The variant is compiled in: ``standard`` uses grad W (Shao & Lo 2003), ``corrected`` uses L_i grad W
(Eqs. 16-17 of Zheng et al. 2014 after Khayyer et al. 2008).
"""

import taichi as ti

from .kernels import alpha, grad_w_cubic, w_cubic
from .kinds import Kind



@ti.data_oriented
class Operators:
    def __init__(self, particles, *, h: float, mass: float, nu: float, kernel, pressure, rho0: float = 1000.0,
                 nu_artificial: float = 0.0):
        """kernel, pressure: those groups of the run's Numerics (Numerics.group); nu, nu_artificial: the water's
        and the scene's artificial kinematic viscosity (m^2/s)."""
        eta_factor, cond_max = kernel.eta_factor, kernel.correction_cond_max
        pressure_gradient, constant_density = pressure.pressure_gradient, pressure.source == "projection"
        self.pt = particles
        self.dim = particles.dim
        self.h = float(h)
        self.h_inv = 1.0 / h
        self.a_d = alpha(self.dim, h)
        self.mass = float(mass)
        self.corrected = kernel.kernel_gradient == "corrected"
        self.difference = pressure_gradient == "difference"
        self.hybrid = pressure_gradient == "hybrid"
        self.symmetric = pressure_gradient == "symmetric"
        # source "projection": the pressure force divides by rho0, not by the summation density
        self.constant_density = bool(constant_density)
        self.eta2 = (eta_factor * h) ** 2
        self.cond_max = float(cond_max)
        self.nu = float(nu)
        self.nu_art = float(nu_artificial)
        self.rho0 = float(rho0)
        self.fallbacks = ti.field(ti.i32, shape=())   # particles whose L_i fell back to the identity

    # -- pair helpers ------------------------------------------------------------------------------------
    @ti.func
    def grad_w(self, x_ij):
        """grad_i W_ij = dW/dr * x_ij / r_ij."""
        return grad_w_cubic(x_ij, self.h_inv, self.a_d)

    @ti.func
    def grad_w_tilde(self, i, x_ij):
        """grad W or L_i grad W, by the compiled variant (Eq. 16)."""
        g = self.grad_w(x_ij)
        if ti.static(self.corrected):
            g = self.pt.L[i] @ g
        return g

    @ti.func
    def rho_of(self, j):
        """Density of neighbour j in volumes and pressure terms: rho* for fluid, rho0 for wall particles (their
        summation density is truncated by the empty space behind the wall)."""
        r = self.pt.rho[j]
        if self.pt.kind[j] != Kind.FLUID:
            r = self.rho0
        return r

    # -- passes ---------------------------------------------------------------------------------------------
    @ti.kernel
    def density(self, pairs: ti.template(), out: ti.template()):
        """rho_i = sum_j m_j W_ij, self term included (Eq. 12), into rho and `out`; the sum over fluid particles
        alone into rho_fluid."""
        for i in range(self.pt.rows[None]):
            w0 = w_cubic(0.0, self.h_inv, self.a_d)
            ctx = ti.Struct(xi=self.pt.x[i], s=w0, sf=0.0)
            if self.pt.kind[i] == Kind.FLUID:
                ctx.sf = w0
            pairs.walk(i, self._density_pair, ctx)
            self.pt.rho[i] = self.mass * ctx.s
            self.pt.rho_fluid[i] = self.mass * ctx.sf
            out[i] = self.mass * ctx.s

    @ti.func
    def _density_pair(self, i, j, k, ctx: ti.template()):
        w = w_cubic((ctx.xi - self.pt.x[j]).norm(), self.h_inv, self.a_d)
        ctx.s += w
        if self.pt.kind[j] == Kind.FLUID:
            ctx.sf += w

    def correction(self, pairs):
        """L_i of Eq. (17) for every row (at r*, where wall rows' L enters the PPE's pair coefficients)."""
        self._correction(pairs, False)

    def fluid_correction(self, pairs):
        """L_i of Eq. (17) for the fluid rows only (at r^n, where only their viscous term reads it)."""
        self._correction(pairs, True)

    @ti.kernel
    def _correction(self, pairs: ti.template(), fluid_only: ti.template()):
        """L_i = (sum_j V_j grad_i W_ij (x) (x_j - x_i))^-1, Eq. (17), with V_j = m / rho_j, over fluid and wet
        wall neighbours (a dry wall, p = 0 above the waterline, is left out like the air beside it). With
        `fluid_only` the rows of fluid particles only: at r^n only the viscous term of fluid rows reads L.

        Fallback: where the matrix is singular or its condition number ||M||_F ||M^-1||_F / dim exceeds
        cond_max (a particle with too few neighbours to span every direction), L_i = I, i.e. the standard
        gradient; the number of such particles is counted in `fallbacks`.
        """
        self.fallbacks[None] = 0
        for i in range(self.pt.rows[None]):
            if ti.static(fluid_only):
                if self.pt.kind[i] != Kind.FLUID:
                    continue
            ctx = ti.Struct(xi=self.pt.x[i], m=ti.Matrix.zero(float, self.dim, self.dim))
            pairs.walk(i, self._correction_pair, ctx)
            m = ctx.m
            det = m.determinant()
            ok = False
            inv = ti.Matrix.identity(float, self.dim)
            if ti.abs(det) > 1e-12 * m.norm() ** self.dim and det > 0:
                inv = m.inverse()
                cond = m.norm() * inv.norm() / self.dim
                ok = cond <= self.cond_max
            if ok:
                self.pt.L[i] = inv
            else:
                self.pt.L[i] = ti.Matrix.identity(float, self.dim)
                ti.atomic_add(self.fallbacks[None], 1)

    @ti.func
    def _correction_pair(self, i, j, k, ctx: ti.template()):
        if self.pt.kind[j] == Kind.FLUID or self.pt.unknown[j]:
            x_ij = ctx.xi - self.pt.x[j]
            ctx.m += (self.mass / self.rho_of(j)) * self.grad_w(x_ij).outer_product(-x_ij)

    @ti.kernel
    def viscous_acceleration(self, pairs: ti.template()):
        """Laminar viscosity of Eq. (18): sum_j m_j 4 nu x_ij.gradW~ / ((rho_i + rho_j)(r^2 + eta^2)) u_ij,
        written into acc for fluid particles (walls: no-slip through u_j = wall velocity). The artificial
        viscosity nu_art (Scene.nu_artificial) adds to nu between fluid particles only: it damps disorder in the
        water without growing a boundary layer of its own on the bed."""
        for i in range(self.pt.rows[None]):
            ctx = ti.Struct(xi=self.pt.x[i], vi=self.pt.v[i], rhoi=self.pt.rho[i], a=ti.Vector.zero(float, self.dim))
            if self.pt.kind[i] == Kind.FLUID:
                pairs.walk(i, self._viscous_pair, ctx)
            self.pt.acc[i] = ctx.a

    @ti.func
    def _viscous_pair(self, i, j, k, ctx: ti.template()):
        x_ij = ctx.xi - self.pt.x[j]
        g = self.grad_w_tilde(i, x_ij)
        nu = self.nu
        if self.pt.kind[j] == Kind.FLUID:
            nu += self.nu_art
        ctx.a += self.mass * 4.0 * nu * x_ij.dot(g) / ((ctx.rhoi + self.rho_of(j))
                                                       * (x_ij.dot(x_ij) + self.eta2)) * (ctx.vi - self.pt.v[j])

    @ti.kernel
    def pressure_acceleration(self, pairs: ti.template()):
        """Pressure acceleration into acc (fluid only).

        "symmetric": -sum_j m_j (p_i / rho_i^2 + p_j / rho_j^2) gradW~_ij, Eq. (18) (conserves momentum with the
        plain gradient). Its p_i term acts like a background pressure that makes a square lattice under
        hydrostatic load linearly unstable (found from the step map's Jacobian: docs/stability.md).
        "difference": -(1/rho_i) sum_j V_j (p_j - p_i) gradW~_ij, exact for a linear pressure with the corrected
        gradient, but at the free surface the truncated rho_i ~ 0.76 rho0 gives 1.3 g and the surface clumps.
        "hybrid": the difference form at PPE unknowns, -sum_j m (p_j - p_i)/rho_j^2 gradW~ at free-surface
        particles (there p_i = 0 and this is Eq. 18 itself).
        With source "projection" every form divides by rho0 (the pressure only makes the velocity divergence-free):
        "difference" and "hybrid" are then both -(1/rho0) sum_j V_j (p_j - p_i) gradW~_ij, "symmetric" is
        -(1/rho0) sum_j V_j (p_i + p_j) gradW~_ij.
        A free-surface particle takes no pressure from a dry (Dirichlet) wall neighbour: both are p = 0 with the
        surface at p = 0, and with surface_pressure="half_spacing" the wall across an air gap (a dry plate above
        the water) would otherwise pull the surface towards it by its own rho0 g dx/2."""
        for i in range(self.pt.rows[None]):
            ctx = ti.Struct(xi=self.pt.x[i], pi=self.pt.p[i], rhoi=self.pt.rho[i], surface=self.pt.unknown[i] == 0,
                            a=ti.Vector.zero(float, self.dim))
            if self.pt.kind[i] == Kind.FLUID:
                pairs.walk(i, self._pressure_pair, ctx)
            self.pt.acc[i] = ctx.a

    @ti.func
    def _pressure_pair(self, i, j, k, ctx: ti.template()):
        # a dry wall across the air passes no pressure to a surface particle (see pressure_acceleration)
        if not (ctx.surface and self.pt.kind[j] != Kind.FLUID and self.pt.unknown[j] == 0):
            g = self.grad_w_tilde(i, ctx.xi - self.pt.x[j])
            pi, rhoi = ctx.pi, ctx.rhoi
            if ti.static(self.constant_density):
                # -(1/rho0) sum_j V_j (p_j - p_i) L_i grad W_ij, V_j = m / rho_j as in L_i (exact for a linear
                # p): the summation density at r* holds the predictor's excursion into a wall, and rho0 g / rho*
                # there would leave part of gravity unsupported (docs/stability.md, impact pressure against dt)
                # "symmetric" keeps Eq. (18)'s sum p_i + p_j with the same rho0 and V_j ("hybrid" is the
                # difference form here: its free-surface rule only replaces the truncated rho_i, which rho0 does)
                if ti.static(self.symmetric):
                    ctx.a -= self.mass / (self.rho_of(j) * self.rho0) * (self.pt.p[j] + pi) * g
                else:
                    ctx.a -= self.mass / (self.rho_of(j) * self.rho0) * (self.pt.p[j] - pi) * g
            elif ti.static(self.difference):
                ctx.a -= self.mass / (self.rho_of(j) * rhoi) * (self.pt.p[j] - pi) * g
            elif ti.static(self.hybrid):
                if self.pt.unknown[i]:
                    ctx.a -= self.mass / (self.rho_of(j) * rhoi) * (self.pt.p[j] - pi) * g
                else:  # free surface, p_i = 0: Eq. (18) without the truncated rho_i
                    ctx.a -= self.mass * (self.pt.p[j] - pi) / self.rho_of(j) ** 2 * g
            else:
                ctx.a -= self.mass * (pi / rhoi ** 2 + self.pt.p[j] / self.rho_of(j) ** 2) * g

    @ti.kernel
    def scalar_gradient(self, pairs: ti.template(), f: ti.template(), out: ti.template()):
        """grad f_i = sum_j V_j (f_j - f_i) gradW~_ij: exact for a linear f with the corrected variant."""
        for i in range(self.pt.rows[None]):
            ctx = ti.Struct(xi=self.pt.x[i], g=ti.Vector.zero(float, self.dim))
            pairs.walk(i, self._gradient_pair, ctx, f)
            out[i] = ctx.g

    @ti.func
    def _gradient_pair(self, i, j, k, ctx: ti.template(), f: ti.template()):
        ctx.g += (self.mass / self.rho_of(j)) * (f[j] - f[i]) * self.grad_w_tilde(i, ctx.xi - self.pt.x[j])
