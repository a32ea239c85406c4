"""The stabilisers of a step, on a stored pair list: the no-penetration rules at walls and between fluid
particles (Numerics.wall_contact, plate_contact, plate_top_contact, particle_contact) and Fickian particle
shifting (Numerics.shifting). Their entries, with citations, are in taisph.methods (RULES); each acts
through the acceleration (contact) or the positions (shifting), after the pressure acceleration.
"""

import taichi as ti

from .grid import _absent
from .kernels import EPS_R, grad_w_cubic
from .kinds import Kind


@ti.data_oriented
class Stabilisers:
    def __init__(self, ops):
        """The kernel's constants and the particles come from the step's Operators."""
        self.pt, self.dim, self.h, self.h_inv = ops.pt, ops.dim, ops.h, ops.h_inv
        self.a_d, self.mass, self.rho0 = ops.a_d, ops.mass, ops.rho0

    @ti.kernel
    def wall_contact(self, pairs: ti.template(), dt: float, margin: float, plate_margin: float,
                     plate_top_margin: float) -> ti.i32:
        """No penetration: a fluid particle's centre may not come nearer than `margin` to a wall face; at a plate
        (Kind.PLATE, a SolidBox) `plate_margin` at its underside (a face whose unit normal has a downward
        component, n < -1/4 along the vertical (last) axis: the lower edges and corners too, whose normals on a
        plate two layers thick have n = -0.55 to -0.71; a thicker plate's side faces have 0) and
        `plate_top_margin` at its top and sides (a margin <= 0 leaves those faces out). For each wall neighbour
        j (face offset f_j = depth n_j, see geometry) that particle i is ahead of,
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
                du = self._hold(pairs, i, self.pt.v[i] + dt * self.pt.acc[i], dt, margin, plate_margin,
                                plate_top_margin, self.pt.v)
                if du.norm() > 0.0:
                    self.pt.acc[i] += du / dt
                    held += 1
        return held

    @ti.kernel
    def wall_contact_displacement(self, pairs: ti.template(), dr: ti.template(), margin: float,
                                  plate_margin: float, plate_top_margin: float) -> ti.i32:
        """The same rule for a displacement of positions (the density correction of source "projection",
        added to r^{n+1} after the corrector, x = r^{n+1}): the part of dr_i towards a face that would take i past
        its margin, max(0, -dr.n - (gap - margin)), is removed from dr: no velocity carries that displacement,
        so the velocity's rule cannot hold it (docs/stability.md, the creep into the walls). Returns the number
        of fluid particles so held."""
        held = 0
        for i in range(self.pt.rows[None]):
            if self.pt.kind[i] == Kind.FLUID:
                dd = self._hold(pairs, i, dr[i], 1.0, margin, plate_margin, plate_top_margin, None)
                if dd.norm() > 0.0:
                    dr[i] += dd
                    held += 1
        return held

    @ti.func
    def _hold(self, pairs: ti.template(), i, u, dt, margin, plate_margin, plate_top_margin,
              motion: ti.template()):
        """The change of u (a velocity over dt, or a displacement with dt = 1) that holds fluid particle i at its
        faces' margins: `dim` order-free passes (wall_contact). `motion`: the walls' own velocities, or None
        where they do not move (a displacement of the fluid's positions alone)."""
        du = ti.Vector.zero(float, self.dim)
        xi = self.pt.x[i]
        for _ in range(self.dim):
            ctx = ti.Struct(xi=xi, u=u + du, dt=dt, margin=margin, plate_margin=plate_margin,
                            plate_top_margin=plate_top_margin, best=0.0, best_n=ti.Vector.zero(float, self.dim))
            pairs.walk(i, self._contact_pair, ctx, motion)
            if ctx.best > 0.0:
                du += ctx.best * ctx.best_n
        return du

    @ti.func
    def _contact_pair(self, i, j, k, ctx: ti.template(), motion: ti.template() = None):
        """Wall neighbour j's face: the largest excess approach speed of one pass of wall_contact (the wall's own
        velocity in `motion`; None: at rest)."""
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
                rel = ctx.u
                if ti.static(not _absent(motion)):
                    rel = ctx.u - motion[j]
                excess = -rel.dot(n) - ti.max(gap - m, 0.0) / ctx.dt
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
    def shift(self, pairs: ti.template(), coef: float, dt: float, floor: float, margin: float,
              plate_margin: float, plate_top_margin: float) -> ti.i32:
        """Fickian particle shifting (Lind et al. 2012; D = coef h |u_i| dt after Skillen et al. 2013):
        dr_i = -D grad C_i, grad C_i = sum_j V_j grad W_ij, the tangential part only at and next to the free
        surface (Khayyer et al. 2017). |u_i| counts as no less than `floor` (m/s, Numerics.shifting_speed), so that
        shifting also acts on water at rest, at a rate per second that does not depend on dt: it is what restores
        the odd-even row modes that neither the divergence nor the density sees to first order (source
        "projection", docs/stability.md). The part of dr_i towards a wall face that would take i past its contact
        margin (wall_contact's, the margins in m; all 0: none) is removed, as for the density correction's
        displacement (docs/stability.md, the creep into the walls). Fluid positions move by dr_i; returns the
        number of fluid particles so held, as wall_contact does."""
        held = 0
        hold = margin > 0.0 or plate_margin > 0.0 or plate_top_margin > 0.0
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
                if hold:
                    dd = self._hold(pairs, i, dr, 1.0, margin, plate_margin, plate_top_margin, None)
                    if dd.norm() > 0.0:
                        dr += dd
                        held += 1
                self.pt.acc[i] = dr
        for i in range(self.pt.rows[None]):
            self.pt.x[i] += self.pt.acc[i]
        return held

    @ti.func
    def _shift_pair(self, i, j, k, ctx: ti.template()):
        ctx.gc += (self.mass / self.rho0) * grad_w_cubic(ctx.xi - self.pt.x[j], self.h_inv, self.a_d)
        if self.pt.kind[j] == Kind.FLUID and self.pt.unknown[j] == 0:
            ctx.near_surface = True
