"""SPH operators on a stored pair list: summation density, the corrected kernel gradient, viscosity, pressure
gradient and the gradient of a scalar field. Every pass reads pairs the same way: x_ij = x_i - x_j, r_ij, w_ij,
dw_ij = dW/dr x_ij / r_ij (the gradient with respect to x_i).

The variant is compiled in: ``standard`` uses grad W (Shao & Lo 2003), ``corrected`` uses L_i grad W
(Eqs. 16-17 of Zheng et al. 2014 after Khayyer et al. 2008).
"""

import taichi as ti

from .kernels import EPS_R, alpha, grad_w_cubic, w_cubic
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
        hydrostatic load linearly unstable (growth ~11/s in still water, found from the step map's Jacobian).
        "difference": -(1/rho_i) sum_j V_j (p_j - p_i) gradW~_ij, exact for a linear pressure with the corrected
        gradient, but at the free surface the truncated rho_i ~ 0.76 rho0 gives 1.3 g and the surface clumps.
        "hybrid": the difference form at PPE unknowns, -sum_j m (p_j - p_i)/rho_j^2 gradW~ at free-surface
        particles (there p_i = 0 and this is Eq. 18 itself).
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
    def wall_contact(self, pairs: ti.template(), dt: float, margin: float, plate_margin: float,
                     plate_top_margin: float) -> ti.i32:
        """No penetration: a fluid particle's centre may not come nearer than `margin` to a wall face; at a plate
        (Kind.PLATE, a SolidBox) `plate_margin` at its underside (a face whose unit normal has a downward
        component, n < -1/4 along the vertical (last) axis: the lower edges and corners too, whose normals on a
        plate two layers thick have n = -0.55 to -0.71; a thicker plate's side faces have 0) and
        `plate_top_margin` at its top and sides (a margin <= 0 leaves those faces out). For each wall neighbour j (face offset f_j = depth n_j, see geometry) that particle i is ahead of,
        (x_i - x_j).n_j > 0, the part of the approach speed -(u^{n+1} - u_j).n_j that would take i from its
        distance `gap` to the face past the margin within the step, max(0, -u.n - (gap - margin)/dt), is removed
        through acc (acc = pressure acceleration, u* in v, x = r*). "Ahead" keeps a face to its own side: a plate
        is thinner than the support, and without it the top face held the water under the plate from falling
        away, and the underside the green water on it from rising (docs/stability.md, plate impact).
        Order-free: each of up to `dim` passes removes the largest such excess over all faces, seen with the
        speed the passes before it left, so the result does not depend on the order of the neighbour list (a
        flat wall's particles share one normal and one gap: the first pass clears them all; where faces of two
        orientations meet, a block's foot or a plate's edge, the next pass takes the other). Returns the number
        of fluid particles so held."""
        held = 0
        for i in range(self.pt.rows[None]):
            if self.pt.kind[i] == Kind.FLUID:
                u = self.pt.v[i] + dt * self.pt.acc[i]
                du = ti.Vector.zero(float, self.dim)
                xi = self.pt.x[i]
                for _ in range(self.dim):
                    ctx = ti.Struct(xi=xi, u=u + du, dt=dt, margin=margin, plate_margin=plate_margin,
                                    plate_top_margin=plate_top_margin, best=0.0,
                                    best_n=ti.Vector.zero(float, self.dim))
                    pairs.walk(i, self._contact_pair, ctx)
                    if ctx.best > 0.0:
                        du += ctx.best * ctx.best_n
                if du.norm() > 0.0:
                    self.pt.acc[i] += du / dt
                    held += 1
        return held

    @ti.func
    def _contact_pair(self, i, j, k, ctx: ti.template()):
        """Wall neighbour j's face: the largest excess approach speed of one pass of wall_contact."""
        kj = self.pt.kind[j]
        f = ti.Vector.zero(float, self.dim)
        if kj != Kind.FLUID:  # a fluid neighbour has no face: skip its read and norm
            f = self.pt.face[j]
        depth = f.norm()
        if depth > 0.0:
            n = f / depth
            m = ctx.margin
            if kj == Kind.PLATE:
                m = ctx.plate_top_margin
                if n[self.dim - 1] < -0.25:
                    m = ctx.plate_margin
            ahead = (ctx.xi - self.pt.x[j]).dot(n)
            if m > 0.0 and ahead > 0.0:  # not behind the particle: below a thin plate's top layer
                gap = ahead - depth
                excess = -(ctx.u - self.pt.v[j]).dot(n) - ti.max(gap - m, 0.0) / ctx.dt
                if excess > ctx.best:
                    ctx.best = excess
                    ctx.best_n = n

    @ti.kernel
    def particle_contact(self, pairs: ti.template(), dt: float, margin: float, du: ti.template()) -> ti.i32:
        """Two fluid centres may not come nearer than `margin`: the part of a pair's approach speed
        -(u_i - u_j).n_ij (u = u* + dt acc, n_ij = x_ij / r_ij) that would take it from r_ij past the margin
        within the step, max(0, approach - (r_ij - margin)/dt), is removed, half from each (momentum is kept).
        The collision rule of MPS codes (Koshizuka et al. 1998; Lee et al. 2011), as the wall rule is for walls:
        near-coincident particles feel neither pressure nor shifting (grad W vanishes at r = 0), so clumps
        that once form at a free surface are not parted again. Jacobi-style through `du` (every pair read with
        the velocities before the rule); returns the number of fluid particles so held."""
        held = 0
        for i in range(self.pt.rows[None]):
            d = ti.Vector.zero(float, self.dim)
            if self.pt.kind[i] == Kind.FLUID:
                ctx = ti.Struct(xi=self.pt.x[i], ui=self.pt.v[i] + dt * self.pt.acc[i], dt=dt, margin=margin, d=d)
                pairs.walk(i, self._particle_pair, ctx)
                d = ctx.d
                if d.norm() > 0.0:
                    held += 1
            du[i] = d
        for i in range(self.pt.rows[None]):
            self.pt.acc[i] += du[i] / dt
        return held

    @ti.func
    def _particle_pair(self, i, j, k, ctx: ti.template()):
        if self.pt.kind[j] == Kind.FLUID and j != i:
            x_ij = ctx.xi - self.pt.x[j]
            r = x_ij.norm()
            if r > EPS_R:
                n = x_ij / r
                uj = self.pt.v[j] + ctx.dt * self.pt.acc[j]
                excess = -(ctx.ui - uj).dot(n) - ti.max(r - ctx.margin, 0.0) / ctx.dt
                if excess > 0.0:
                    ctx.d += 0.5 * excess * n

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

    @ti.kernel
    def shift(self, pairs: ti.template(), coef: float, dt: float, floor: float) -> float:
        """Fickian particle shifting (Lind et al. 2012; D = coef h |u_i| dt after Skillen et al. 2013):
        dr_i = -D grad C_i, grad C_i = sum_j V_j grad W_ij, the tangential part only at and next to the free
        surface (Khayyer et al. 2017). |u_i| counts as no less than `floor` (m/s, Numerics.shifting_speed), so that
        shifting also acts on water at rest, at a rate per second that does not depend on dt: it is what restores
        the odd-even row modes that neither the divergence nor the density sees to first order (source
        "projection", docs/stability.md). Fluid positions move by dr_i; returns the largest |dr_i|."""
        dmax = 0.0
        for i in range(self.pt.rows[None]):
            self.pt.acc[i] = ti.Vector.zero(float, self.dim)
            if self.pt.kind[i] == Kind.FLUID:
                ctx = ti.Struct(xi=self.pt.x[i], gc=ti.Vector.zero(float, self.dim),
                                near_surface=self.pt.unknown[i] == 0)
                pairs.walk(i, self._shift_pair, ctx)
                gc, near_surface = ctx.gc, ctx.near_surface
                dr = -coef * self.h * ti.max(self.pt.v[i].norm(), floor) * dt * gc
                if near_surface:
                    nrm = gc.norm()
                    if nrm > 0:
                        n = gc / nrm
                        dr -= dr.dot(n) * n
                self.pt.acc[i] = dr
                ti.atomic_max(dmax, dr.norm())
        for i in range(self.pt.rows[None]):
            self.pt.x[i] += self.pt.acc[i]
        return dmax

    @ti.func
    def _shift_pair(self, i, j, k, ctx: ti.template()):
        ctx.gc += (self.mass / self.rho0) * self.grad_w(ctx.xi - self.pt.x[j])
        if self.pt.kind[j] == Kind.FLUID and self.pt.unknown[j] == 0:
            ctx.near_surface = True
