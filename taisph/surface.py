"""The free surface of the pressure Poisson equation, mixed into taisph.pressure.PressureSolver: which particles
are Dirichlet (Numerics.free_surface: by density, Eq. 20 of Zheng et al. 2014, by the divergence of position,
geometric, or density_open), which walls are wet (Numerics.wall_wet), and the Dirichlet value at the surface
(Numerics.surface_pressure)."""

import math

import taichi as ti

from .kernels import EPS_R, dwdr_cubic, grad_w_cubic
from .kinds import Kind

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


class FreeSurface:
    def _surface_settings(self, surface, walls, dx: float):
        """The detector's, the wet walls' and the surface value's constants (Numerics' surface and walls groups);
        after the wall rows are known (self.extrapolated)."""
        free_surface, free_surface_ratio = surface.free_surface, surface.free_surface_ratio
        free_surface_sure_ratio, surface_pressure = surface.free_surface_sure_ratio, surface.surface_pressure
        wall_rows, wall_wet, wall_wet_ratio = walls.wall_rows, walls.wall_wet, walls.wall_wet_ratio
        self.ratio = float(free_surface_ratio)
        self.sure_ratio = float(free_surface_sure_ratio)
        self.wet_ratio = float(wall_wet_ratio)
        self.contact = wall_wet == "contact"
        if self.contact and not (dx > 0 and self.extrapolated):
            raise ValueError(f"wall_wet='contact' needs extrapolated wall rows and the particle spacing: "
                             f"wall_rows={wall_rows!r}, dx={dx!r}")
        self.contact_r2 = (CONTACT_DISTANCE * dx) ** 2
        self.divergence = free_surface == "divergence"
        self.geometric = free_surface == "geometric"
        self.density_open = free_surface == "density_open"
        self.reach = GEOMETRIC_REACH * dx
        self.void2 = (GEOMETRIC_VOID * dx) ** 2
        self.full_mask = (1 << (len(SURFACE_DIRECTIONS[self.dim]) + 1)) - 1  # every point of open_beside filled
        if (self.geometric or self.density_open) and not dx > 0:
            raise ValueError(f"free_surface={free_surface!r} needs the particle spacing, got dx={dx!r}")
        self.half_spacing = surface_pressure == "half_spacing"
        if self.half_spacing and not dx > 0:
            raise ValueError(f"surface_pressure='half_spacing' needs the particle spacing, got dx={dx!r}")
        self.half_dx = 0.5 * float(dx)

    def count_every_wall(self):
        """unknown = 1 everywhere before the step's first sums: every wall counts in L^n, whose rows are
        classified only at r* (classify)."""
        self.pt.unknown.fill(1)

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
