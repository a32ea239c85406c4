"""Pressure Poisson equation (PPE) and its matrix-free Jacobi-preconditioned conjugate-gradient solve.

PPE, Eq. (11) with Shao's Laplacian, Eqs. (14)/(19) of Zheng et al. 2014, written as A p = b with
    c_ij = -m 8/(rho_i + rho_j)^2 x_ij.gradW~_ij / (r_ij^2 + eta^2) >= 0,   (A p)_i = sum_j c_ij (p_i - p_j),
    fluid rows:  b_i = beta (rho*_i - rho0)/(rho0 dt^2)  [+ sum_j c_ij rho0 g.x_ij, hydrostatic consistency]
(beta = Numerics.density_relaxation: 1 is Eq. 11; the default 1.5 is explained in `assemble`)
over the unknowns; free-surface particles (Eq. 20) are Dirichlet, p = 0 or (surface_pressure="half_spacing") the
hydrostatic pressure half a spacing below the surface (surface_values), and enter the diagonal and, through
their values, the right-hand side of their unknown neighbours.
Wall rows ("extrapolated", default) couple to fluid neighbours only and make p_w the c-weighted mean of
p_f + rho0 g.(x_w - x_f); with wall_rows="fluid" walls are solved like fluid against their own reference
density (Sec. 2.4). source="mixed" replaces the fluid source by -div(u*)/dt + relaxation (rho^n - rho0)/(rho0 dt^2).

CG needs A symmetric positive definite. With the plain gradient c_ij = c_ji (equal masses). With the corrected
gradient x_ij.L_i gradW_ij differs from x_ji.L_j gradW_ji, so taisph symmetrises the coefficient,
x_ij.((L_i + L_j)/2) gradW_ij, which keeps the Khayyer correction to first order in L_i - L_j. Where that
product would not be negative (an L with a non-positive symmetric part along x_ij) the pair falls back to the
plain gradient and is counted; c_ij >= 0 with a Dirichlet particle in every connected set then keeps A positive
definite. The pair coefficients are computed once per step and reused by every CG iteration.

Where a connected set of unknowns has no Dirichlet particle (water cut off from the air, a sealed basin) A is
singular there: `find_isolated` finds such sets from the graph of the couplings before every solve, so that
whether a run stops or anchors does not depend on how CG's round-off goes. CG's stop is confirmed by the true
residual b - A p in f64, with residual replacement (van der Vorst & Ye 2000, SIAM J. Sci. Comput. 22) where the
recurrence drifted from it.
"""

import math
from dataclasses import dataclass

import taichi as ti

from .kernels import EPS_R, alpha, dwdr_cubic, grad_w_cubic
from .kinds import Kind
from .methods import PREDICTOR_FRACTION
from .multilevel import PPEMatrix, make_preconditioner

# free_surface="geometric": P = x_i + REACH dx n is tested for a particle within VOID dx (the reference of
# stability.geometric_surface: void 1 dx, reach 1.5 dx; within 2h = 2.6 dx of i, so the pair list holds them)
GEOMETRIC_REACH = 1.5
GEOMETRIC_VOID = 1.0


def _directions(dim: int) -> list:
    """Unit vectors every 30 degrees (2D) or towards the 26 neighbours of a cube cell (3D)."""
    if dim == 2:
        return [(math.cos(k * math.pi / 6), math.sin(k * math.pi / 6)) for k in range(12)]
    out = []
    for a in (-1, 0, 1):
        for b in (-1, 0, 1):
            for c in (-1, 0, 1):
                if (a, b, c) != (0, 0, 0):
                    r = math.sqrt(a * a + b * b + c * c)
                    out.append((a / r, b / r, c / r))
    return out


SURFACE_DIRECTIONS = {2: _directions(2), 3: _directions(3)}
CONTACT_DISTANCE = 1.25  # dx: wall_wet = "contact": water touches a plate with a fluid centre nearer than this


@dataclass
class SolveInfo:
    converged: bool
    iterations: int
    residual: float       # final relative residual ||b - A p|| / ||b||
    unknowns: int
    symmetric_fallbacks: int
    reason: str = "converged"  # or "iteration cap", "stagnation" (no progress), "breakdown" (d.Ad <= 0 or NaN)
    true_residual: float = 0.0  # ||b - A p|| / ||b|| recomputed from p in f64 after the iteration (not the recurrence's)
    floor: float = 0.0          # the residual the stored precision allows (see PressureSolver.true_residual)
    restarts: int = 0           # residual replacements: CG restarted from the true residual after a false stop


@dataclass
class Isolation:
    """Water cut off from every Dirichlet (p = 0) particle, found from the PPE's graph before the solve."""
    unknowns: int = 0           # unknowns in cut-off components
    bodies: int = 0             # cut-off components
    particle: int = -1          # storage index of one cut-off particle (the first body's anchor), -1 if none
    anchored: int = 0           # particles set to p = 0 (isolated_water = "anchor")
    sweeps: int = 0             # label-propagation passes the detection took


# CG stops as stagnated when its best residual has not fallen by STAGNATION_FACTOR within STAGNATION_WINDOW
# iterations: such a solve would run to the iteration cap without converging (a singular or inconsistent system).
STAGNATION_WINDOW = 500
STAGNATION_FACTOR = 0.9
# A stop on the recurrence's residual is checked against the true residual b - A p, recomputed in f64; where they
# disagree CG restarts from the true residual (residual replacement, van der Vorst & Ye 2000) at most this often.
MAX_RESTARTS = 3
# The true residual cannot fall below the rounding of the stored pressure and matrix: (|A| |p|)_i eps per row,
# eps the unit round-off of the working precision. FLOOR_FACTOR eps || |A| |p| || / ||b|| is accepted where it
# exceeds cg_tol (f32 at large pressures); in f64 it is some 1e-13 and cg_tol decides.
FLOOR_FACTOR = 8.0
UNIT_ROUNDOFF = {"f32": 2.0 ** -24, "f64": 2.0 ** -53}


@ti.data_oriented
class PressureSolver:
    def __init__(self, particles, pair_capacity: int, *, h: float, mass: float, dx: float, rho0: float, gravity,
                 divergence_threshold: float, kernel, pressure, surface, walls, time_step, grid):
        """kernel, pressure, surface, walls, time_step: those groups of the run's Numerics (Numerics.group);
        divergence_threshold: the scene's (Scene.divergence_threshold, resolved for its dimension); grid: the
        neighbour grid (taisph.grid.CellGrid), which the multilevel preconditioner aggregates on."""
        eta_factor = kernel.eta_factor
        tol, max_iter = pressure.cg_tol, pressure.cg_max_iter
        source, relaxation = pressure.source, pressure.density_relaxation
        hydrostatic_consistency = pressure.hydrostatic_consistency
        free_surface, free_surface_ratio = surface.free_surface, surface.free_surface_ratio
        free_surface_sure_ratio, surface_pressure = surface.free_surface_sure_ratio, surface.surface_pressure
        wall_rows, wall_wet, wall_wet_ratio = walls.wall_rows, walls.wall_wet, walls.wall_wet_ratio
        predictor_fraction = PREDICTOR_FRACTION[time_step.predictor]
        self.pt = particles
        self.dim = particles.dim
        self.h_inv = 1.0 / h
        self.a_d = alpha(self.dim, h)
        self.mass = float(mass)
        self.corrected = kernel.kernel_gradient == "corrected"
        self.eta2 = (eta_factor * h) ** 2
        self.ratio = float(free_surface_ratio)
        self.sure_ratio = float(free_surface_sure_ratio)
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.projection = source == "projection"
        self.mixed = source == "mixed" or self.projection   # both take the divergence of u*
        # "projection": the density error is corrected by a second solve on the same matrix that moves positions
        # only (solve_density); keep holds the pressure meanwhile
        self.keep = ti.field(float, shape=particles.capacity) if self.projection else None
        self.carry = 1.0 - float(predictor_fraction)  # the part of the step the density source is carried over
        self.split = self.carry > 0.0
        self.relax = float(relaxation)
        self.extrapolated = wall_rows == "extrapolated"
        self.rho0 = float(rho0)
        self.wet_ratio = float(wall_wet_ratio)
        self.contact = wall_wet == "contact"
        self.mirror = particles.image is not None  # mirror ghosts (taisph.mirror) couple through their source
        if self.contact and not (dx > 0 and self.extrapolated):
            raise ValueError(f"wall_wet='contact' needs extrapolated wall rows and the particle spacing: "
                             f"wall_rows={wall_rows!r}, dx={dx!r}")
        self.contact_r2 = (CONTACT_DISTANCE * dx) ** 2
        self.divergence = free_surface == "divergence"
        self.geometric = free_surface == "geometric"
        self.density_open = free_surface == "density_open"
        self.h = float(h)
        self.reach = GEOMETRIC_REACH * dx
        self.void2 = (GEOMETRIC_VOID * dx) ** 2
        self.full_mask = (1 << (len(SURFACE_DIRECTIONS[self.dim]) + 1)) - 1  # every point of open_beside filled
        if (self.geometric or self.density_open) and not dx > 0:
            raise ValueError(f"free_surface={free_surface!r} needs the particle spacing, got dx={dx!r}")
        self.div_threshold = float(divergence_threshold)
        self.half_spacing = surface_pressure == "half_spacing"
        if self.half_spacing and not dx > 0:
            raise ValueError(f"surface_pressure='half_spacing' needs the particle spacing, got dx={dx!r}")
        self.half_dx = 0.5 * float(dx)
        self.volume = self.mass / float(rho0)
        self.hydro_consistent = bool(hydrostatic_consistency)
        self.rho_g = ti.Vector([rho0 * g for g in gravity])
        self.rho0_ = float(rho0)
        self.wall_acc = ti.Vector.field(len(gravity), float, shape=())  # m/s^2, acceleration of moving walls
        self.gravity = ti.Vector(list(gravity))
        cap = particles.capacity
        self.coef = ti.field(float, shape=pair_capacity)   # c_ij of the stored pairs
        self.diag = ti.field(float, shape=cap)
        # what a preconditioner may read of A (its rows' diagonal and the stored pairs' c_ij), and the one chosen
        # through its registry (Numerics.cg_preconditioner; None: Jacobi, z = r / diag, fused into the CG passes)
        self.matrix = PPEMatrix(particles, self.diag, self.coef, particles.image is not None)
        self.preconditioner = make_preconditioner(pressure.cg_preconditioner, self.matrix, grid)
        self.b = ti.field(float, shape=cap)
        self.r = ti.field(float, shape=cap)
        self.z = ti.field(float, shape=cap)
        self.d = ti.field(float, shape=cap)
        self.ad = ti.field(float, shape=cap)
        # CG's dot products are summed in f64 at either precision: an f32 sum over 10^5 terms carries a
        # relative error near the 1e-6 tolerance and stalls the solve (docs/performance.md)
        self.dot2 = ti.field(ti.f64, shape=())
        self.rr0 = ti.field(ti.f64, shape=())
        self.count = ti.field(ti.i32, shape=())
        self.fallbacks = ti.field(ti.i32, shape=())
        # cut-off water (find_isolated): grounded = 1 where a chain of couplings reaches a Dirichlet particle;
        # label = the smallest storage index of a cut-off unknown's component; key/pick choose its anchor
        self.grounded = ti.field(ti.i32, shape=cap)
        self.label = ti.field(ti.i32, shape=cap)
        self.key = ti.field(float, shape=cap)
        self.pick = ti.field(ti.i32, shape=cap)
        self.spread_count = ti.field(ti.i32, shape=())
        self.eps = UNIT_ROUNDOFF["f64" if self.diag.dtype == ti.f64 else "f32"]

    # -- assembly -------------------------------------------------------------------------------------------
    def classify(self, pairs) -> int:
        """Choose the unknowns; returns their number.

        Fluid: free surface by density, Eq. (20): rho* < ratio * rho0 is Dirichlet p = 0; or, with
        free_surface="divergence", by the divergence of position (Lee et al. 2008), div r_i =
        -sum_j V_j r_ij dW/dr (fluid and wall neighbours; about dim in the bulk) below the threshold; or, with
        free_surface="geometric", by open space within 1.5 dx (open_beside); or, with free_surface="density_open",
        by Eq. (20) confirmed by open space: a particle under the density ratio but at or over the sure ratio is
        p = 0 only where open_beside finds open space beside it, so a density dip inside the water stays an
        unknown (the two steps of Marrone et al. 2010: a cheap criterion picks candidates, a geometric scan
        confirms them). Under the sure ratio the kernel is truncated by a surface (0.79 rho0 on a flat surface's
        top row) and Eq. 20 decides alone: an air gap under a plate narrower than 2 dx has no point the scan
        could find empty, and the top row there is surface all the same.
        Walls, "extrapolated": an unknown where it is wet, i.e. its fluid-only density is at least
        ratio * rho_open (rho_open: that density if all open space around it were water); a dry or half-wet
        wall, such as one at or above the waterline, is p = 0 like the free surface it meets.
        With wall_wet = "contact" a plate particle (Kind.PLATE) is an unknown only where water touches the plate:
        among its neighbours a fluid unknown that lies within CONTACT_DISTANCE dx of some plate particle (water
        at rest against a wall lies 1 dx from the first wall layer). A plate above an air gap narrower than 2h
        is then p = 0 instead of taking p_f - rho0 g (z_w - z_f) < 0 from water across the air (about -1.3 kPa
        at dx = 0.1 m). Other walls are as with "fluid": a bed's deeper layers, 2-3 dx from the water, must
        stay unknowns. A wet plate particle takes the hydrostatic term rho0 g.(x_w - x_f) only from fluid
        unknowns: from a free-surface neighbour (p = 0, air beyond it) it would read suction through air.
        Walls, "fluid" (Sec. 2.4): like fluid, against their own reference density rho_ref.
        """
        n = int(self._classify(pairs))
        self.count[None] = n
        return n

    @ti.kernel
    def _classify(self, pairs: ti.template()) -> ti.i32:
        n_unknown = 0
        for i in range(self.pt.rows[None]):
            u = 0
            if self.pt.kind[i] == Kind.FLUID or ti.static(not self.extrapolated):
                if ti.static(self.divergence or self.geometric):
                    if self.pt.kind[i] == Kind.FLUID:
                        if ti.static(self.divergence):
                            if self.position_divergence(pairs, i) >= self.div_threshold:
                                u = 1
                        elif self.open_beside(pairs, i) == 0:
                            u = 1
                    elif self.pt.rho[i] >= self.ratio * self.pt.rho_ref[i]:
                        u = 1
                elif self.pt.rho[i] >= self.ratio * self.pt.rho_ref[i]:
                    u = 1
                elif ti.static(self.density_open):
                    if self.pt.kind[i] == Kind.FLUID and self.pt.rho[i] >= self.sure_ratio * self.pt.rho_ref[i]:
                        if self.open_beside(pairs, i) == 0:
                            u = 1   # a density dip inside the water, not surface (Marrone et al. 2010's two steps)
            elif self.pt.rho_fluid[i] > 0.0 and self.pt.rho_fluid[i] >= self.wet_ratio * self.pt.rho_open[i]:
                u = 1
            self.pt.unknown[i] = u
            n_unknown += u
            if u == 0:
                self.pt.p[i] = 0.0
            if ti.static(self.contact):
                # scratch: 1 for a fluid unknown within contact of a plate particle (a fluid flag depends on the
                # particle's own density only, so it is known here)
                self.z[i] = 0.0
                if self.pt.kind[i] == Kind.FLUID and u == 1:
                    ctx = ti.Struct(near=0)
                    pairs.walk(i, self._plate_near, ctx)
                    if ctx.near:
                        self.z[i] = 1.0
        if ti.static(self.contact):
            for i in range(self.pt.rows[None]):  # reads the fluid's scratch, writes only plate particles
                if self.pt.kind[i] == Kind.PLATE and self.pt.unknown[i] == 1:
                    ctx = ti.Struct(touched=0)
                    pairs.walk(i, self._touched_by, ctx)
                    if ctx.touched == 0:
                        self.pt.unknown[i] = 0
                        self.pt.p[i] = 0.0
                        n_unknown -= 1
        return n_unknown

    @ti.func
    def _plate_near(self, i, j, k, ctx: ti.template()):
        """ctx.near = 1 if plate particle j is within contact of fluid particle i."""
        if self.pt.kind[j] == Kind.PLATE:
            d = self.pt.x[i] - self.pt.x[j]
            if d.dot(d) < self.contact_r2:
                ctx.near = 1

    @ti.func
    def _touched_by(self, i, j, k, ctx: ti.template()):
        """ctx.touched = 1 if neighbour j (a ghost: its source) is a fluid unknown in contact with a plate."""
        if ti.static(self.mirror):
            j = self.pt.image[j]
        if self.z[j] > 0.5:
            ctx.touched = 1

    @ti.func
    def position_divergence(self, pairs: ti.template(), i):
        """div r_i = sum_j V_j (x_j - x_i).grad_i W_ij = -sum_j V_j r_ij dW/dr, V_j = m / rho0."""
        ctx = ti.Struct(div=0.0)
        pairs.walk(i, self._divergence_pair, ctx)
        return ctx.div

    @ti.func
    def _divergence_pair(self, i, j, k, ctx: ti.template()):
        r = (self.pt.x[i] - self.pt.x[j]).norm()
        if r > EPS_R:
            ctx.div -= self.volume * r * dwdr_cubic(r, self.h_inv, self.a_d)

    @ti.func
    def open_beside(self, pairs: ti.template(), i) -> ti.i32:
        """Free surface from geometry (the reference of stability.geometric_surface, inside the solver): i is at
        the free surface when one of the points P_k = x_i + REACH dx e_k around it is empty, no particle (fluid
        or wall) within VOID dx of it. The directions e_k are the outward normal n = -sum_j V_j grad W_ij
        (normalised; skipped where it vanishes) and SURFACE_DIRECTIONS[dim] fixed ones (12 in 2D, 26 in 3D:
        about 0.8-1.2 dx apart at REACH dx), so a normal that a wall or a clump tilts (the surge tip on a bed)
        cannot hide the space ahead. No point inside water is farther than dx/sqrt(2) (2D) or dx sqrt(3)/2 (3D)
        from a particle, so only real space is empty. It reads positions only: a clump that the density of
        Eq. 20 takes for interior water is surface, a density dip inside the water is not. One pass over the
        pairs, the points' hits kept as bits. Measured (docs/stability.md): with the density source of Eq. 11 it
        fails sooner than Eq. 20, which also sets the row below the surface (its kernel truncated, read as
        expansion) to p = 0; with source="mixed" it carries the dam break's splash."""
        xi = self.pt.x[i]
        gsum = self.kernel_gradient_sum(pairs, i)
        nn = gsum.norm()
        n = ti.Vector.zero(float, self.dim)
        filled = 0
        if nn * self.h > 1e-9:
            n = -gsum / nn
        else:
            filled = 1  # no normal: only the fixed directions count
        ctx = ti.Struct(xi=xi, n=n, filled=filled)
        pairs.walk(i, self._fill_points, ctx)
        empty = 0
        if ctx.filled != ti.static(self.full_mask):
            empty = 1
        return empty

    @ti.func
    def _fill_points(self, i, j, k, ctx: ti.template()):
        """The points of open_beside that neighbour j fills, as bits of ctx.filled."""
        x_ji = self.pt.x[j] - ctx.xi
        d = x_ji - self.reach * ctx.n
        if d.dot(d) < self.void2:
            ctx.filled |= 1
        for q in ti.static(range(len(SURFACE_DIRECTIONS[self.dim]))):
            e = ti.Vector(SURFACE_DIRECTIONS[self.dim][q])
            d = x_ji - self.reach * e
            if d.dot(d) < self.void2:
                ctx.filled |= 1 << (q + 1)

    @ti.func
    def volume_gradient(self, x_ij):
        """V_j grad_i W_ij (V_j = m / rho0), zero for coincident particles: one pair's part of the kernel-gradient
        sum whose negative is the water's outward normal where a surface cuts the kernel."""
        g = ti.Vector.zero(float, self.dim)
        if x_ij.dot(x_ij) > EPS_R * EPS_R:
            g = self.volume * grad_w_cubic(x_ij, self.h_inv, self.a_d)
        return g

    @ti.func
    def kernel_gradient_sum(self, pairs: ti.template(), i):
        """sum_j V_j grad_i W_ij over all of i's pairs: minus the outward normal, not normalised."""
        ctx = ti.Struct(xi=self.pt.x[i], gsum=ti.Vector.zero(float, self.dim))
        pairs.walk(i, self._gradient_pair, ctx)
        return ctx.gsum

    @ti.func
    def _gradient_pair(self, i, j, k, ctx: ti.template()):
        ctx.gsum += self.volume_gradient(ctx.xi - self.pt.x[j])

    @ti.kernel
    def surface_values(self, pairs: ti.template()):
        """surface_pressure="half_spacing": the Dirichlet value of a free-surface fluid particle is the
        hydrostatic pressure half a spacing below the surface, p_s = rho0 max(0, -g.n) dx/2. A lattice's top
        row lies dx/2 below the surface it represents, so p = 0 at its centres shifts the whole field by
        rho0 g dx/2 (the bed reads 0.985 rho g d at 40 spacings; a lid resting on the water reads -rho0 g dx/2:
        docs/stability.md). n is the outward unit normal of the water, -sum_j V_j grad W_ij over the fluid
        neighbours, made tangent to the face of the nearest wall particle it touches (within CONTACT_DISTANCE dx:
        a contact line meets a wall at a right angle): the water's own gradient tilts towards a wall beside it,
        and with the wall particles counted it tilts away from those above the waterline, either way reading
        the corner of still water 5 % off its neighbours and driving it sideways. A wall across an air gap (a
        plate above the water, 1.75 dx from the top row at rest) does not count. Where no normal can be formed
        (an isolated particle) p_s = 0. Other Dirichlet particles (dry walls) keep p = 0."""
        for i in range(self.pt.rows[None]):
            if self.pt.kind[i] == Kind.FLUID and self.pt.unknown[i] == 0:
                # gsum over the fluid neighbours only; wall_n the face normal of the nearest wall in contact
                ctx = ti.Struct(xi=self.pt.x[i], gsum=ti.Vector.zero(float, self.dim),
                                wall_n=ti.Vector.zero(float, self.dim), nearest=1e30)
                pairs.walk(i, self._surface_pair, ctx)
                gsum, wall_n = ctx.gsum, ctx.wall_n
                gsum -= gsum.dot(wall_n) * wall_n
                nn = gsum.norm()
                ps = 0.0
                if nn * self.h > 1e-9:
                    ps = ti.max(0.0, self.rho_g.dot(gsum) / nn) * self.half_dx   # -rho0 g.n, n = -gsum/|gsum|
                self.pt.p[i] = ps

    @ti.func
    def _surface_pair(self, i, j, k, ctx: ti.template()):
        x_ij = ctx.xi - self.pt.x[j]
        r2 = x_ij.dot(x_ij)
        if self.pt.kind[j] == Kind.FLUID:
            ctx.gsum += self.volume_gradient(x_ij)
        elif r2 < ctx.nearest and r2 < self.contact_r2:
            f = self.pt.face[j]
            depth = f.norm()
            if depth > 0.0:
                ctx.nearest = r2
                ctx.wall_n = f / depth

    @ti.kernel
    def _divergence_of(self, pairs: ti.template(), out: ti.template()):
        for i in range(self.pt.rows[None]):
            out[i] = self.position_divergence(pairs, i)

    def position_divergences(self, pairs):
        """div r of every particle (numpy, storage order): a diagnostic of the "divergence" detector."""
        self._divergence_of(pairs, self.ad)
        return self.ad.to_numpy()[: self.pt.rows[None]]

    @ti.func
    def rho_eff(self, j):
        """Density in the Laplacian: rho* for fluid; rho0 for extrapolated walls, whose summation density is
        truncated by the missing space behind them."""
        r = self.pt.rho[j]
        if ti.static(self.extrapolated):
            if self.pt.kind[j] != Kind.FLUID:
                r = self.rho0
        return r

    @ti.func
    def pair_coefficient(self, i, j, x_ij):
        """c_ij >= 0 of Eq. (19), symmetric in i and j (see the module docstring); also returns 1 on fallback,
        and the plain kernel gradient grad_i W_ij (zero for coincident particles), which the divergence reuses."""
        r2 = x_ij.dot(x_ij)
        c = 0.0
        fallback = 0
        g = ti.Vector.zero(float, self.dim)
        if r2 > EPS_R * EPS_R:
            r = ti.sqrt(r2)
            g = dwdr_cubic(r, self.h_inv, self.a_d) / r * x_ij
            s = x_ij.dot(g)
            if ti.static(self.corrected):
                sc = x_ij.dot(0.5 * (self.pt.L[i] + self.pt.L[j]) @ g)
                if sc < 0.0:
                    s = sc
                else:
                    fallback = 1
            c = -self.mass * 8.0 / (self.rho_eff(i) + self.rho_eff(j)) ** 2 * s / (r2 + self.eta2)
        return c, fallback, g

    @ti.kernel
    def assemble(self, pairs: ti.template(), dt: float):
        """Pair coefficients, diagonal and right-hand side for the current r*, rho*, L and u*.

        Fluid rows: "density" source b = beta (rho* - rho_ref)/(rho_ref dt^2) (Eq. 11 at beta = 1); "mixed" source
        b = -div(u*)/dt + relaxation (rho^n - rho0)/(rho0 dt^2), where walls enter the divergence with their
        velocity plus dt g (the body-force part of u* that the wall pressure, not the flow, takes up).
        Extrapolated wall rows couple to fluid neighbours only: sum_f c_wf (p_w - p_f - rho0 g.(x_w - x_f)) = 0,
        i.e. p_w is the c-weighted mean of p_f + rho0 g.(x_w - x_f) (Adami et al. 2012's wall pressure with
        the PPE's weights), which keeps A symmetric. Wall-wall pairs then have c = 0.
        """
        self.fallbacks[None] = 0
        for i in range(self.pt.rows[None]):
            wall_i = self.pt.kind[i] != Kind.FLUID
            ctx = ti.Struct(xi=self.pt.x[i], wall_i=wall_i, dt=dt, dsum=0.0, div=0.0, ext=0.0, ext_acc=0.0,
                            known=0.0)
            pairs.walk(i, self._assemble_pair, ctx)
            dsum, div, ext, ext_acc, known = ctx.dsum, ctx.div, ctx.ext, ctx.ext_acc, ctx.known
            self.diag[i] = dsum
            rhs = 0.0
            if self.pt.unknown[i]:
                if ti.static(self.extrapolated) and wall_i:
                    rhs = ext
                    if self.pt.kind[i] == Kind.MOVING_WALL:  # Adami et al. 2012: p_w from rho0 (g - a_w)
                        rhs -= self.rho0_ * ext_acc
                else:
                    if ti.static(self.projection):
                        # Cummins & Rudman 1999's divergence-free projection: the pressure makes u^{n+1}
                        # divergence-free and no more; the density error is corrected in positions only
                        # (density_rhs), so it never enters p or u (Eq. 11 puts it in both, scaled by 1/dt^2)
                        rhs = -div / dt
                    elif ti.static(self.mixed):
                        excess = self.pt.rho_n[i] - self.pt.rho_ref[i]
                        rhs = self.relax * excess / (self.pt.rho_ref[i] * dt * dt) - div / dt
                    else:
                        # Gain beta: the PPE asks for the displacement dt^2 a_p that removes the density error
                        # at r*, but the trapezoid update (Eq. 15) moves r^{n+1} - r* by only dt^2 a_p / 2. For a
                        # compression coordinate the step is then [[1 - b/2, 1 - b/2], [-b, 1 - b]]: |lambda| = 0.71
                        # at b = 1 (Eq. 11), 0.5 at b = 1.5, -1 (unstable) at b = 2. At b = 1 near-wall modes
                        # outgrow that weak damping after ~5 s in still water; b = 1.5 holds 10 s (measured).
                        rhs = self.relax * (self.pt.rho[i] - self.pt.rho_ref[i]) / (self.pt.rho_ref[i] * dt * dt)
                        if ti.static(self.split):
                            # predictor "half": r* is r^n + dt u*/2; the density the step would reach at
                            # r^n + dt u* is rho* (1 - (1/2) dt div u*), so the source carries rho* on by div u*
                            # (walls at their own velocity) to the full step.
                            rhs -= (self.relax * self.carry * self.pt.rho[i] / self.pt.rho_ref[i]) * div / dt
                    if ti.static(self.hydro_consistent):
                        rhs += ext
                rhs += known
            self.b[i] = rhs

    @ti.func
    def _assemble_pair(self, i, j, k, ctx: ti.template()):
        """Pair (i, j)'s coefficient c_ij into coef[k] and its parts of row i's sums (assemble)."""
        wall_j = self.pt.kind[j] != Kind.FLUID
        skip = False
        if ti.static(self.extrapolated):
            if ctx.wall_i and wall_j:   # an extrapolated wall row couples to fluid only: c = 0
                self.coef[k] = 0.0
                skip = True
        if not skip:
            x_ij = ctx.xi - self.pt.x[j]
            c, fb, g_w = self.pair_coefficient(i, j, x_ij)
            self.coef[k] = c
            ctx.dsum += c
            if ti.static(self.contact):
                # a plate takes the hydrostatic step only through water: beyond a free-surface neighbour
                # (p = 0 at its centre, air above) there is no water column to the plate
                if self.pt.kind[i] != Kind.PLATE or self.pt.unknown[j] == 1:
                    ctx.ext += c * self.rho_g.dot(x_ij)
            else:
                ctx.ext += c * self.rho_g.dot(x_ij)
            ctx.ext_acc += c * self.wall_acc[None].dot(x_ij)
            if ti.static(self.half_spacing):
                if self.pt.unknown[j] == 0:
                    ctx.known += c * self.pt.p[j]   # a Dirichlet neighbour's value moves to the right-hand side
            if fb:
                ti.atomic_add(self.fallbacks[None], 1)
            if ti.static(self.mixed or self.split):
                vj = self.pt.v[j]
                if ti.static(self.mixed):
                    if wall_j:
                        vj += ctx.dt * self.gravity
                ctx.div += self.divergence_term(i, j, g_w, vj - self.pt.v[i])

    @ti.kernel
    def density_rhs(self, gain: float):
        """b of the density correction (source "projection"): gain (rho^n - rho_ref) / rho_ref on fluid unknowns, 0
        on wall rows (an extrapolated wall takes the mean of its fluid neighbours, no hydrostatic step). With the
        same matrix A, the solution psi gives the displacement dr = -grad(psi)/rho (the pressure-acceleration
        operator applied to psi) whose divergence removes that fraction of the density error: Hu & Adams
        2007's density correction of positions, which leaves velocity and pressure alone."""
        for i in range(self.pt.rows[None]):
            rhs = 0.0
            if self.pt.unknown[i] and self.pt.kind[i] == Kind.FLUID:
                # rho^n, at the positions the step started from: rho* at r* also holds the predictor's excursion
                # (u* carries dt g into the bed), which the projection has already undone in u^{n+1}
                rhs = gain * (self.pt.rho_n[i] - self.pt.rho_ref[i]) / self.pt.rho_ref[i]
            self.b[i] = rhs

    @ti.kernel
    def _swap_keep(self):
        for i in range(self.pt.n[None]):
            a = self.pt.p[i]
            self.pt.p[i] = self.keep[i]
            self.keep[i] = a

    def solve_density(self, pairs, gain: float) -> SolveInfo:
        """Solve A psi = density_rhs(gain) into particles.p, the pressure kept aside (restore_pressure brings it
        back); psi starts from zero."""
        self._swap_keep()
        self.pt.p.fill(0.0)
        self.density_rhs(gain)
        return self.solve(pairs)

    def restore_pressure(self):
        self._swap_keep()

    @ti.func
    def divergence_term(self, i, j, g_w, dv):
        """The pair's part of div u_i = sum_j V_j (u_j - u_i).L_i grad W_ij, g_w = grad_i W_ij, dv = u_j - u_i.
        With source "projection" a wall neighbour counts with its normal approach only, (dv.n) n: a free-slip
        wall. On a flat wall the tangential part cancels by symmetry in the plain gradient, but not in
        L_i grad W next to a surge tip, where it made a spurious divergence of order u/h (docs/stability.md)."""
        g = g_w
        if ti.static(self.corrected):
            g = self.pt.L[i] @ g
        if ti.static(self.projection):
            if self.pt.kind[j] != Kind.FLUID:
                f = self.pt.face[j]
                depth = f.norm()
                if depth > 0.0:
                    n = f / depth
                    dv = dv.dot(n) * n
        return self.mass / self.rho_eff(j) * dv.dot(g)

    # -- matrix-free operator -----------------------------------------------------------------------------
    @ti.func
    def apply_row(self, pairs: ti.template(), x: ti.template(), i):
        out = 0.0
        if self.pt.unknown[i]:
            ctx = ti.Struct(s=self.diag[i] * x[i])
            pairs.walk(i, self._apply_pair, ctx, x)
            out = ctx.s
        return out

    @ti.func
    def _apply_pair(self, i, j, k, ctx: ti.template(), x: ti.template()):
        if self.pt.unknown[j]:
            if ti.static(self.mirror):
                j = self.pt.image[j]  # a mirror ghost's pressure is its source's unknown
            ctx.s -= self.coef[k] * x[j]

    @ti.kernel
    def apply(self, pairs: ti.template(), x: ti.template(), out: ti.template()):
        """out = A x over the unknowns (rows and columns of Dirichlet particles are zero)."""
        for i in range(self.pt.rows[None]):
            out[i] = self.apply_row(pairs, x, i)

    # -- Jacobi-preconditioned CG -------------------------------------------------------------------------
    def zero_guess(self):
        """The initial guess p = 0 (Numerics.pressure_guess = "zero")."""
        self.pt.p.fill(0.0)

    @ti.kernel
    def extrapolate_guess(self, ratio: float, ready: ti.i32):
        """The initial guess p^n + ratio (p^n - p^{n-1}) for the unknowns (ratio = dt_n / dt_{n-1}; p^n where not
        `ready`, i.e. no p^{n-1} yet); p_prev keeps p^n for the next step."""
        for i in range(self.pt.rows[None]):
            pn = self.pt.p[i]
            if ready and self.pt.unknown[i]:
                self.pt.p[i] = pn + ratio * (pn - self.pt.p_prev[i])
            self.pt.p_prev[i] = pn

    @ti.kernel
    def _start(self, pairs: ti.template()) -> ti.f64:
        """r = b - A p (warm start from the last pressure), z = M^-1 r, d = z; returns r.z; dot2 = b.b,
        rr0 = r.r."""
        rz = ti.f64(0.0)
        bb = ti.f64(0.0)
        rr = ti.f64(0.0)
        for i in range(self.pt.rows[None]):
            ri = 0.0
            zi = 0.0
            if self.pt.unknown[i]:
                ri = self.b[i] - self.apply_row(pairs, self.pt.p, i)
                zi = ri / self.diag[i]
            self.r[i] = ri
            self.z[i] = zi
            self.d[i] = zi
            rz += ti.f64(ri * zi)
            bb += ti.f64(self.b[i] * self.b[i])
            rr += ti.f64(ri * ri)
        self.dot2[None] = bb
        self.rr0[None] = rr
        return rz

    @ti.kernel
    def _matvec_dot(self, pairs: ti.template()) -> ti.f64:
        s = ti.f64(0.0)
        for i in range(self.pt.rows[None]):
            a = self.apply_row(pairs, self.d, i)
            self.ad[i] = a
            s += ti.f64(self.d[i] * a)
        return s

    @ti.kernel
    def _update(self, alpha_: float) -> ti.f64:
        """p += alpha d, r -= alpha Ad, z = M^-1 r; returns r.z; dot2 = r.r."""
        rz = ti.f64(0.0)
        rr = ti.f64(0.0)
        for i in range(self.pt.rows[None]):
            if self.pt.unknown[i]:
                self.pt.p[i] += alpha_ * self.d[i]
                ri = self.r[i] - alpha_ * self.ad[i]
                self.r[i] = ri
                zi = ri / self.diag[i]
                self.z[i] = zi
                rz += ti.f64(ri * zi)
                rr += ti.f64(ri * ri)
        self.dot2[None] = rr
        return rz

    @ti.kernel
    def _direction(self, beta: float):
        for i in range(self.pt.rows[None]):
            self.d[i] = self.z[i] + beta * self.d[i]

    def solve(self, pairs) -> SolveInfo:
        """Solve A p = b in place in particles.p, starting from the current p (warm start).

        CG stops on the recurrence's residual; that stop is then checked against the true residual b - A p,
        recomputed in f64 (`true_residual`). A stop the true residual does not confirm restarts CG from it
        (at most MAX_RESTARTS times); a solve that still fails is reported as not converged ("true residual")."""
        n_unknown = int(self.count[None])
        ml = self.preconditioner
        if ml is not None:
            ml.setup(pairs)
        rz = self._start(pairs)
        if ml is not None:
            rz = ml.apply(self.r, self.z)
            self.d.copy_from(self.z)
        bnorm = math.sqrt(self.dot2[None])
        fb = int(self.fallbacks[None])
        if bnorm == 0.0:
            self.pt.p.fill(0.0)
            return SolveInfo(True, 0, 0.0, n_unknown, fb)
        rnorm = math.sqrt(max(self.rr0[None], 0.0))
        it, restarts = 0, 0
        while True:
            rnorm, rz, it, reason = self._iterate(pairs, rz, rnorm, bnorm, it)
            true, floor = self.true_residual(pairs, bnorm)
            accept = max(self.tol, floor)
            if reason != "converged" or true <= accept:
                break
            if restarts >= MAX_RESTARTS or it >= self.max_iter:
                reason = "true residual"  # the recurrence says converged, b - A p does not
                break
            restarts += 1
            rz = self._restart()
            if ml is not None:
                rz = ml.apply(self.r, self.z)
                self.d.copy_from(self.z)
            rnorm = true * bnorm
        converged = reason == "converged" and true <= max(self.tol, floor)
        return SolveInfo(converged, it, float(true), n_unknown, fb, "converged" if converged else reason,
                         float(true), float(floor), restarts)

    def _iterate(self, pairs, rz: float, rnorm: float, bnorm: float, it: int):
        """CG iterations from the current r, z, d until the recurrence's residual reaches tol ||b|| or a stop
        rule fires; returns (residual norm, r.z, iterations so far, reason)."""
        ml = self.preconditioner
        reason = "converged"
        window_best, window_start, best = rnorm, it, rnorm
        while rnorm > self.tol * bnorm:
            if it >= self.max_iter:
                reason = "iteration cap"
                break
            dad = self._matvec_dot(pairs)
            if not dad > 0.0:  # breakdown: A not positive definite along d (or NaN)
                reason = "breakdown"
                break
            rz_new = self._update(rz / dad)
            if ml is not None:
                rz_new = ml.apply(self.r, self.z)
            rnorm = math.sqrt(max(self.dot2[None], 0.0))
            self._direction(rz_new / rz if rz != 0 else 0.0)
            rz = rz_new
            it += 1
            if not math.isfinite(rnorm):
                reason = "breakdown"
                break
            best = min(best, rnorm)
            if best < STAGNATION_FACTOR * window_best:
                window_best, window_start = best, it
            elif it - window_start >= STAGNATION_WINDOW:
                reason = "stagnation"
                break
        return rnorm, rz, it, reason

    def true_residual(self, pairs, bnorm: float) -> tuple[float, float]:
        """(||b - A p|| / ||b||, its rounding floor), both from the stored b, pair coefficients and p, summed in
        f64; r is left holding b - A p (where a failed solve went wrong, and where a restart begins). The floor
        FLOOR_FACTOR eps || |b| + |A| |p| || / ||b|| is the residual that rounding the stored values to the
        working precision alone leaves (Higham 2002, Sec. 7.1: the componentwise backward error)."""
        rr = float(self._true_residual(pairs))
        scale = math.sqrt(max(float(self.dot2[None]), 0.0))
        true = math.sqrt(rr) / bnorm if math.isfinite(rr) else math.inf
        return true, FLOOR_FACTOR * self.eps * scale / bnorm

    @ti.kernel
    def _true_residual(self, pairs: ti.template()) -> ti.f64:
        rr = ti.f64(0.0)
        aa = ti.f64(0.0)
        for i in range(self.pt.rows[None]):
            ri = ti.f64(0.0)
            if self.pt.unknown[i]:
                s = ti.f64(self.diag[i]) * ti.f64(self.pt.p[i])
                ctx = ti.Struct(s=s, a=ti.abs(s) + ti.abs(ti.f64(self.b[i])))
                pairs.walk(i, self._residual_pair, ctx)
                s, a = ctx.s, ctx.a
                ri = ti.f64(self.b[i]) - s
                rr += ri * ri
                aa += a * a
            self.r[i] = ti.cast(ri, float)
        self.dot2[None] = aa
        return rr

    @ti.kernel
    def _restart(self) -> ti.f64:
        """z = M^-1 r (Jacobi), d = z from the true residual in r; returns r.z."""
        rz = ti.f64(0.0)
        for i in range(self.pt.rows[None]):
            zi = 0.0
            if self.pt.unknown[i]:
                zi = self.r[i] / self.diag[i]
            self.z[i] = zi
            self.d[i] = zi
            rz += ti.f64(self.r[i] * zi)
        return rz

    # -- cut-off water: connected components of the PPE's graph --------------------------------------------
    def find_isolated(self, pairs, anchor: bool) -> Isolation:
        """Unknowns whose component of the PPE's graph (the unknowns, joined where c_ij > 0) has no coupling to a
        Dirichlet (p = 0) particle: water (or a wet wall) cut off from the air, where A is singular and CG's
        answer undetermined. Found from the structure alone, before any CG iteration, so the answer does not
        depend on how round-off goes: `grounded` spreads from the rows coupled to a Dirichlet particle along the
        couplings (label propagation, in place, until a pass grounds nothing), then the cut-off unknowns take
        the smallest index of their component (min-label propagation with pointer jumping). With `anchor`, the
        least dense fluid particle of each cut-off component (the lowest index among equals; a wall where the
        component has no fluid) is set to p = 0: an isolated body of water is at the pressure of the air
        around it. Call after `assemble` (it reads the pair coefficients)."""
        left = int(self._ground_seed(pairs))
        sweeps, batch = 0, 1
        while left > 0:   # batches of 1, 2, 4, ... passes between host reads (a GPU's pass moves about one hop)
            self.spread_count[None] = 0
            for _ in range(batch):
                self._ground_spread(pairs)
            sweeps += batch
            grounded = int(self.spread_count[None])
            left -= grounded
            if grounded == 0:
                break
            batch = min(2 * batch, 64)
        if left == 0:
            return Isolation(sweeps=sweeps)
        self._label_init()
        while int(self._label_spread(pairs)):
            sweeps += 1
        bodies = int(self._roots())
        self._anchor_keys()
        self._anchor_pick()
        label = self.label.to_numpy()[: int(self.pt.rows[None])]
        first = int(self.pick[int(label[label >= 0].min())])
        anchored = int(self._anchor()) if anchor else 0
        if anchored:
            self.count[None] = int(self.count[None]) - anchored
        return Isolation(unknowns=left, bodies=bodies, particle=first, anchored=anchored, sweeps=sweeps)

    @ti.func
    def _residual_pair(self, i, j, k, ctx: ti.template()):
        """Pair (i, j)'s term of (A p)_i in f64, and its magnitude (_true_residual)."""
        if self.pt.unknown[j]:
            if ti.static(self.mirror):
                j = self.pt.image[j]
            t = ti.f64(self.coef[k]) * ti.f64(self.pt.p[j])
            ctx.s -= t
            ctx.a += ti.abs(t)

    @ti.kernel
    def _ground_seed(self, pairs: ti.template()) -> ti.i32:
        """grounded = 1 for a Dirichlet particle and for an unknown coupled (c_ij > 0) to one; returns how many
        unknowns are not yet grounded."""
        left = 0
        for i in range(self.pt.rows[None]):
            g = 1
            if self.pt.unknown[i]:
                ctx = ti.Struct(g=0)
                pairs.walk(i, self._dirichlet_coupled, ctx)
                g = ctx.g
            self.grounded[i] = g
            left += 1 - g
        return left

    @ti.kernel
    def _ground_spread(self, pairs: ti.template()):
        """One pass: an unknown coupled to a grounded unknown is grounded; adds how many to spread_count.
        In place, from the top of the storage order down (cells are sorted by height and the surface grounds the
        water), so one pass carries the flag far; the flags only rise, so the fixed point is order-free."""
        grounded = 0
        n = self.pt.rows[None]
        for t in range(n):
            i = n - 1 - t
            if self.grounded[i] == 0:
                ctx = ti.Struct(unused=0)
                pairs.walk(i, self._ground_from, ctx)
                if self.grounded[i]:
                    grounded += 1
        self.spread_count[None] += grounded

    @ti.func
    def _dirichlet_coupled(self, i, j, k, ctx: ti.template()):
        if self.coef[k] > 0.0 and self.pt.unknown[j] == 0:
            ctx.g = 1

    @ti.func
    def _ground_from(self, i, j, k, ctx: ti.template()):
        """i is grounded if its coupled unknown j is (in place: a later pair sees i's flag at once)."""
        if self.coef[k] > 0.0 and self.pt.unknown[j]:
            if ti.static(self.mirror):
                j = self.pt.image[j]  # a ghost's unknown is its source's
            if self.grounded[j]:
                self.grounded[i] = 1

    @ti.kernel
    def _label_init(self):
        for i in range(self.pt.rows[None]):
            lab = -1
            if self.pt.unknown[i] and self.grounded[i] == 0:
                lab = i
            self.label[i] = lab

    @ti.kernel
    def _label_spread(self, pairs: ti.template()) -> ti.i32:
        """One pass of min-label propagation over the cut-off unknowns, with a pointer jump; returns the
        changes."""
        changed = 0
        for i in range(self.pt.rows[None]):
            if self.label[i] >= 0:
                ctx = ti.Struct(m=self.label[i])
                pairs.walk(i, self._least_label, ctx)
                m = ctx.m
                lm = self.label[m]  # m is a member of the same component: jump to its label
                if lm >= 0 and lm < m:
                    m = lm
                if m < self.label[i]:
                    self.label[i] = m
                    changed += 1
        return changed

    @ti.func
    def _least_label(self, i, j, k, ctx: ti.template()):
        if self.coef[k] > 0.0 and self.pt.unknown[j]:
            if ti.static(self.mirror):
                j = self.pt.image[j]
            lj = self.label[j]
            if lj >= 0 and lj < ctx.m:
                ctx.m = lj

    @ti.kernel
    def _roots(self) -> ti.i32:
        bodies = 0
        for i in range(self.pt.rows[None]):
            if self.label[i] == i:
                self.key[i] = 1e30
                self.pick[i] = 2 ** 30
                bodies += 1
        return bodies

    @ti.func
    def anchor_key(self, i):
        """Fluid by its density (the least dense anchors: nearest to the air); walls after any fluid."""
        k = ti.cast(1e29, float)
        if self.pt.kind[i] == Kind.FLUID:
            k = self.pt.rho[i]
        return k

    @ti.kernel
    def _anchor_keys(self):
        for i in range(self.pt.rows[None]):
            if self.label[i] >= 0:
                ti.atomic_min(self.key[self.label[i]], self.anchor_key(i))

    @ti.kernel
    def _anchor_pick(self):
        for i in range(self.pt.rows[None]):
            if self.label[i] >= 0:
                if self.anchor_key(i) == self.key[self.label[i]]:
                    ti.atomic_min(self.pick[self.label[i]], i)

    @ti.kernel
    def _anchor(self) -> ti.i32:
        anchored = 0
        for i in range(self.pt.rows[None]):
            if self.label[i] == i:
                a = self.pick[i]
                if a < self.pt.rows[None]:   # a member always matches its component's least key
                    self.pt.unknown[a] = 0
                    self.pt.p[a] = 0.0
                    anchored += 1
        return anchored

    # -- checks of the answer -------------------------------------------------------------------------------
    @ti.func
    def magnitude(self, f: ti.template(), i, unknowns: ti.template()):
        """|f_i| with NaN and infinity read as the largest float; -1 where `unknowns` and i is no unknown."""
        v = ti.abs(f[i])
        if v != v or v > 3e38:
            v = 3e38
        if ti.static(unknowns):
            if self.pt.unknown[i] == 0:
                v = -1.0
        return v

    @ti.kernel
    def _abs_max(self, f: ti.template(), unknowns: ti.template()) -> float:
        big = -1.0
        for i in range(self.pt.rows[None]):
            ti.atomic_max(big, self.magnitude(f, i, unknowns))
        return big

    @ti.kernel
    def _abs_argmax(self, f: ti.template(), big: float, unknowns: ti.template()) -> ti.i32:
        at = -1
        for i in range(self.pt.rows[None]):
            v = self.magnitude(f, i, unknowns)
            if v >= 0.0 and v >= big:
                ti.atomic_max(at, i)
        return at

    def largest(self, f, unknowns: bool = False) -> tuple[float, int]:
        """(max |f_i| over the scene's particles, or over the unknowns only, and the storage index where it is;
        NaN and infinity read as inf; (-1, -1) where there are none)."""
        big = float(self._abs_max(f, unknowns))
        return (math.inf if big >= 2.9e38 else big), int(self._abs_argmax(f, big, unknowns))

    def largest_pressure(self) -> tuple[float, int]:
        """(max |p| over the scene's particles, its storage index); NaN or infinity reads as inf."""
        return self.largest(self.pt.p)

    def worst_row(self) -> int:
        """Storage index of the unknown with the largest residual |r_i| after a solve (-1 if none): where a
        failed solve went wrong."""
        return self.largest(self.r, unknowns=True)[1]
