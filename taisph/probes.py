"""Probes and gauges, sampled every step while a run goes (not afterwards), on the pressure field of the step's
projection (positions r*).

- `ProbeSampler`: point pressure probes, Shepard-normalised over fluid neighbours,
  p(x_q) = sum_j [p_j + rho_j g.(x_q - x_j)] W_qj / sum_j W_qj. The body-force term (as in Adami et al.
  2012's wall pressure) makes a probe on a solid face read the pressure at the face. Each probe also reports its
  wetness sum_j V_j W_qj (1 inside the water, about 1/2 on a wetted wall face, 0 when dry): a dry probe reads
  0 Pa and says so, instead of reading 0 silently.
- `ForceSampler`: the force of the fluid on sets of wall particles, F = -sum_i V_i sum_j V_j (p_i + p_j)
  grad_i W_ij (i: walls of the set, j: fluid), for the paper's sensor estimate (Eqs. 21-22) and for the force
  on a solid. Over a wall at least 2h thick, sum_i sum_j V_i V_j grad_i W_ij integrates to half the wetted
  area, so the pair sum with p_i + p_j gives p A for a uniform pressure p; Eq. (22) as printed (p_j alone)
  would read p/2 (see docs/method.md: departures).
- `LineSampler`: wave gauges and surge fronts from a histogram of fluid particles along a line (bins of dx):
  the value is the end of the water connected to the line's origin (the bed for a wave gauge, the back wall for
  a surge front), so a droplet or a patch beyond a dry gap longer than max_gap does not count.
"""
import math
import warnings

import numpy as np
import taichi as ti

from .geometry import in_box, solid_spacing
from .kernels import SUPPORT, alpha, grad_w_cubic, w_cubic
from .kinds import Kind
from .scene import NORMALS, SolidBox



@ti.data_oriented
class ProbeSampler:
    def __init__(self, particles, grid, probes, *, h: float, gravity, mass: float):
        self.pt, self.grid = particles, grid
        self.names = [p.name for p in probes]
        self.n = len(probes)
        m = max(self.n, 1)
        self.pos = ti.Vector.field(particles.dim, float, shape=m)
        self.hydro = ti.field(ti.i32, shape=m)
        if self.n:   # one kernel uploads the table (a from_numpy per field compiles a kernel per field)
            self._upload(np.array([p.position for p in probes], np.float64),
                         np.array([int(p.hydrostatic) for p in probes], np.int32))
        self.h_inv = 1.0 / h
        self.a_d = alpha(particles.dim, h)
        self.gravity = ti.Vector(list(gravity))
        self.r2 = (2.0 * h) ** 2
        self.mass = float(mass)

    def sample(self) -> np.ndarray:
        """Pressures (Pa); the wetness of each probe is in `self.last_wet`."""
        if not self.n:
            self.last_wet = np.zeros(0)
            return np.zeros(0)
        out = np.empty((self.n, 2), np.float64)
        self._sample(out)
        self.last_wet = out[:, 1].copy()
        return out[:, 0].copy()

    @ti.kernel
    def _upload(self, pos: ti.types.ndarray(), hydro: ti.types.ndarray()):
        for q in range(self.n):
            for d in ti.static(range(self.pt.dim)):
                self.pos[q][d] = pos[q, d]
            self.hydro[q] = hydro[q]

    @ti.kernel
    def _sample(self, out: ti.types.ndarray()):
        """out[q] = (Shepard pressure, wetness sum_j V_j W) of probe q."""
        for q in range(self.n):
            ctx = ti.Struct(xq=self.pos[q], hydro=self.hydro[q], sw=0.0, sp=0.0, sv=0.0)
            self.grid.walk(ctx.xq, q, self._add, ctx)
            value = 0.0
            if ctx.sw > 0:
                value = ctx.sp / ctx.sw
            out[q, 0] = value
            out[q, 1] = ctx.sv

    @ti.func
    def _add(self, q, j, ctx: ti.template()):
        """Fluid particle j's part of probe q's sums (within 2h): the kernel weight, the pressure (with the
        hydrostatic term where asked) and the volume."""
        if self.pt.kind[j] == Kind.FLUID:
            d = ctx.xq - self.pt.x[j]
            if d.dot(d) < self.r2:
                w = w_cubic(d.norm(), self.h_inv, self.a_d)
                pj = self.pt.p[j]
                if ctx.hydro:
                    pj += self.pt.rho[j] * self.gravity.dot(d)
                ctx.sw += w
                ctx.sp += w * pj
                ctx.sv += w * self.mass / self.pt.rho[j]


def _wall_sets(scene, data):
    """Members (generation indices of wall particles) and the fluid-side filter of every sensor and force gauge.
    Returns (members, sides, areas): members a list of index arrays, sides (axis, sign, level)."""
    dim, dx, h = scene.dim, scene.dx, scene.h
    walls = np.nonzero(data.kind != Kind.FLUID)[0]
    xw = data.x[walls]
    tol = 1e-9 * dx
    members, sides, areas = [], [], []
    for sn in scene.sensors:
        axis, sign = NORMALS[sn.normal]
        axis = min(axis, dim - 1)
        size = 2.0 * h if sn.size is None else sn.size
        c = np.asarray(sn.position)
        depth = (c[axis] - xw[:, axis]) * sign  # > 0 behind the face
        ok = (depth > 0) & (depth < SUPPORT * h + dx)
        owner = scene.face_box(c, axis, sign, 0.5 * dx)
        if isinstance(owner, SolidBox):
            # only the solid's own particles: a patch at a plate's edge against a symmetry wall covers the plate's
            # half and its area counts only that half, so it reads the mean pressure there
            ok &= in_box(xw, owner.lo, owner.hi, tol)
        for a in range(dim):
            if a != axis:
                ok &= np.abs(xw[:, a] - c[a]) <= 0.5 * size + tol
        sel = walls[ok]
        if len(sel) == 0:
            raise ValueError(f"sensor {sn.name!r}: no wall particle lies under its {size:g} m patch at dx = "
                             f"{dx:g} m: enlarge the sensor (size >= dx) or refine dx")
        tangential = np.delete(np.round(data.x[sel] / (0.1 * dx)).astype(np.int64), axis, axis=1)
        columns = len(np.unique(tangential, axis=0))
        members.append(sel)
        sides.append((axis, sign, float(c[axis])))
        areas.append(columns * dx ** (dim - 1))
    for fg in scene.forces:
        ok = in_box(xw, fg.lo, fg.hi, tol)
        sel = walls[ok]
        if len(sel) == 0:
            raise ValueError(f"force {fg.name!r}: its box {fg.lo}-{fg.hi} holds no wall particle")
        members.append(sel)
        sides.append((0, 0, 0.0))
        areas.append(math.nan)
    return members, sides, areas


def cell_volume_ratio(scene, x):
    """Each wall particle's own lattice cell over dx^dim: a SolidBox's lattice (geometry.solid_spacing) has
    spacing size / round(size / dx), not dx, where the side is no whole number of dx; tank walls and the paddle
    sit on the dx lattice (1). A force is a sum over the body's particles of their volume times the pressure's
    pull on them: with the fluid's volume dx^dim for all of them a plate of 9 sites of 0.0833 m across at
    dx = 0.08 m read 0.92 times its load."""
    ratio = np.ones(len(x))
    tol = 1e-9 * scene.dx
    for s in scene.solids:
        spacing = np.asarray(solid_spacing(s.lo, s.hi, scene.dx)[1])
        ratio[in_box(x, s.lo, s.hi, tol)] = float(np.prod(spacing / scene.dx))
    return ratio


@ti.data_oriented
class ForceSampler:
    """Sensors (Pa, the normal force over the patch area) and force gauges (N, or N/m in 2D, one component per
    axis), from the same pair sum over wall particles."""

    def __init__(self, particles, scene, data, *, h: float, mass: float, rho0: float,
                 reference_volume: bool = False):
        self.pt = particles
        self.dry_walls_unloaded = scene.numerics.wall_rows == "extrapolated"   # see _force
        # the water's volumes m / rho_j (summation density) or m / rho0 (reference_volume: the projection,
        # sampled at r^{n+1}, where the summation density of r* no longer applies and rho^n is held at rho0)
        self.reference_volume = bool(reference_volume)
        self.dim = particles.dim
        self.sensors, self.forces = list(scene.sensors), list(scene.forces)
        members, sides, areas = _wall_sets(scene, data)
        self.R = len(members)
        self.member_count = np.array([len(m) for m in members], int)  # wall particles of each sensor and gauge
        self.areas = np.array(areas)
        self.sensor_area = self.areas[: len(self.sensors)]
        self.names = [s.name for s in self.sensors]
        axes = "xyz" if self.dim == 3 else "xz"
        self.force_names = [f"{f.name}_{a}" for f in self.forces for a in axes]
        R, M = max(self.R, 1), max(sum(len(m) for m in members), 1)
        self.member_pid = ti.field(ti.i32, shape=M)
        self.member_region = ti.field(ti.i32, shape=M)
        self.member_volume = ti.field(float, shape=M)   # own cell / dx^dim: 1 except on a solid's own lattice
        self.side_axis = ti.field(ti.i32, shape=R)
        self.side_sign = ti.field(ti.i32, shape=R)
        self.side_level = ti.field(float, shape=R)
        self.F = ti.Vector.field(self.dim, float, shape=R)
        self.inv = ti.field(ti.i32, shape=particles.capacity)
        self.M = sum(len(m) for m in members)
        if self.R:   # one kernel uploads the tables (a from_numpy per field compiles a kernel per field)
            # sensors divide by their columns times dx^(dim-1), which the cell ratio would cancel: forces only
            vol = [np.ones(len(m)) if r < len(self.sensors) else cell_volume_ratio(scene, data.x[m])
                   for r, m in enumerate(members)]
            self._upload(np.concatenate(members).astype(np.int32),
                         np.concatenate([np.full(len(m), r, np.int32) for r, m in enumerate(members)]),
                         np.concatenate(vol).astype(np.float64),
                         np.array([s[0] for s in sides], np.int32), np.array([s[1] for s in sides], np.int32),
                         np.array([s[2] for s in sides], np.float64))
        self.h_inv = 1.0 / h
        self.a_d = alpha(self.dim, h)
        self.mass, self.rho0 = float(mass), float(rho0)
        self.normal_sign = np.array([NORMALS[s.normal][1] for s in self.sensors])
        self.normal_axis = np.array([min(NORMALS[s.normal][0], self.dim - 1) for s in self.sensors], int)

    def sample(self, pairs):
        """(sensor pressures in Pa, force components in N or N/m) on the current pressure field."""
        if not self.R:
            return np.zeros(0), np.zeros(0)
        self._inverse()
        F = np.empty((self.R, self.dim), np.float64)
        self._force(pairs, F)
        ns = len(self.sensors)
        k = np.arange(ns)
        p = -F[k, self.normal_axis] * self.normal_sign / self.sensor_area if ns else np.zeros(0)
        return p, F[ns:].reshape(-1)

    @ti.kernel
    def _inverse(self):
        for i in range(self.pt.rows[None]):
            self.inv[self.pt.pid[i]] = i

    @ti.kernel
    def _upload(self, member_pid: ti.types.ndarray(), member_region: ti.types.ndarray(),
                member_volume: ti.types.ndarray(), side_axis: ti.types.ndarray(), side_sign: ti.types.ndarray(),
                side_level: ti.types.ndarray()):
        for m in range(self.M):
            self.member_pid[m] = member_pid[m]
            self.member_region[m] = member_region[m]
            self.member_volume[m] = member_volume[m]
        for r in range(self.R):
            self.side_axis[r] = side_axis[r]
            self.side_sign[r] = side_sign[r]
            self.side_level[r] = side_level[r]

    @ti.kernel
    def _force(self, pairs: ti.template(), out: ti.types.ndarray()):
        """The force of each region into F, and into `out` (R x dim) for the host."""
        for r in range(self.R):
            self.F[r] = ti.Vector.zero(float, self.dim)
        for m in range(self.M):
            r = self.member_region[m]
            i = self.inv[self.member_pid[m]]
            xi = self.pt.x[i]
            acc = ti.Vector.zero(float, self.dim)
            # an extrapolated wall that is not an unknown is dry (p = 0: no water within its reach, or a plate
            # with none in contact, wall_wet="contact") and carries no load: its pairs reach water only across
            # air (the top row, held at rho0 g dx/2 by pressure.surface_values, and rows below it within 2h)
            if ti.static(not self.dry_walls_unloaded) or self.pt.unknown[i] == 1:
                ctx = ti.Struct(xi=xi, r=r, acc=acc)
                pairs.walk(i, self._force_pair, ctx)
                acc = ctx.acc
            self.F[r] += -(self.mass / self.rho0) * self.member_volume[m] * acc
        for r in range(self.R):
            for d in ti.static(range(self.dim)):
                out[r, d] = self.F[r][d]

    @ti.func
    def _force_pair(self, i, j, k, ctx: ti.template()):
        """Fluid neighbour j's part of wall particle i's pressure force, on the fluid side of region ctx.r."""
        if self.pt.kind[j] == Kind.FLUID:
            xj = self.pt.x[j]
            ok = True
            if self.side_sign[ctx.r] != 0:
                a = self.side_axis[ctx.r]
                ok = (xj[a] - self.side_level[ctx.r]) * self.side_sign[ctx.r] > 0
            if ok:
                gw = grad_w_cubic(ctx.xi - xj, self.h_inv, self.a_d)
                rho_j = self.rho0 if ti.static(self.reference_volume) else self.pt.rho[j]
                ctx.acc += self.mass / rho_j * (self.pt.p[i] + self.pt.p[j]) * gw


@ti.data_oriented
class LineSampler:
    """Wave gauges (m, elevation of the free surface above the horizontal position: NaN where no water reaches
    the bed there) and surge fronts (m, x of the front)."""

    def __init__(self, particles, scene):
        self.pt = particles
        dim, dx, tank = scene.dim, scene.dx, scene.tank
        self.dim, self.dx = dim, dx
        self.gauges, self.fronts = list(scene.gauges), list(scene.fronts)
        self.names = [g.name for g in self.gauges] + [f.name for f in self.fronts]
        self.G = len(self.names)
        vert = dim - 1
        self.B = int(math.ceil(max(1.5 * tank.size[vert], tank.size[0]) / dx)) + 2
        G = max(self.G, 1)
        self.kind = np.array([0] * len(self.gauges) + [1] * len(self.fronts), np.int32)
        pos = np.zeros((G, 2))
        origin = np.zeros(G)
        direction = np.ones(G)
        band = np.zeros(G)
        self.max_gap = np.zeros(G, np.int64)
        for k, g in enumerate(self.gauges):
            pos[k, : dim - 1] = g.position
            origin[k] = tank.lo[vert]
            band[k] = scene.h
            self.max_gap[k] = 2
        for f_, fr in enumerate(self.fronts):
            k = len(self.gauges) + f_
            origin[k] = fr.origin
            direction[k] = fr.direction
            band[k] = 2 * dx if fr.band is None else fr.band
            self.max_gap[k] = int(round((2 * dx if fr.max_gap is None else fr.max_gap) / dx))
        self.origin, self.direction = origin, direction
        self.f_kind = ti.field(ti.i32, shape=G)
        self.f_pos = ti.Vector.field(2, float, shape=G)
        self.f_origin = ti.field(float, shape=G)
        self.f_dir = ti.field(float, shape=G)
        self.f_band = ti.field(float, shape=G)
        self.count = ti.field(ti.i32, shape=(G, self.B))
        self.top = ti.field(float, shape=(G, self.B))
        if self.G:   # one kernel uploads the table (a from_numpy per field compiles a kernel per field)
            self._upload(self.kind, pos, origin, direction, band)
        self.bed = float(tank.lo[vert])

    def sample(self) -> np.ndarray:
        if not self.G:
            return np.zeros(0)
        count = np.empty((self.G, self.B), np.int32)
        top = np.empty((self.G, self.B), np.float64)
        self._histogram(count, top)
        out = np.empty(self.G)
        for k in range(self.G):
            occ = np.nonzero(count[k] > 0)[0]
            if len(occ) == 0 or occ[0] > self.max_gap[k]:
                out[k] = math.nan if self.kind[k] == 0 else self.origin[k]
                continue
            cut = np.nonzero(np.diff(occ) - 1 > self.max_gap[k])[0]
            last = occ[cut[0]] if len(cut) else occ[-1]
            out[k] = self.origin[k] + self.direction[k] * (top[k, last] + 0.5 * self.dx)
        return out

    @ti.kernel
    def _upload(self, kind: ti.types.ndarray(), pos: ti.types.ndarray(), origin: ti.types.ndarray(),
                direction: ti.types.ndarray(), band: ti.types.ndarray()):
        for k in range(self.G):
            self.f_kind[k] = kind[k]
            for a in ti.static(range(2)):
                self.f_pos[k][a] = pos[k, a]
            self.f_origin[k] = origin[k]
            self.f_dir[k] = direction[k]
            self.f_band[k] = band[k]

    @ti.kernel
    def _histogram(self, count: ti.types.ndarray(), top: ti.types.ndarray()):
        """Fluid particles counted in bins of dx along each gauge's line (count) with the farthest in each bin
        (top, -1 where none), into the fields and, for the host, into `count` and `top` (G x B)."""
        for k, b in self.count:
            self.count[k, b] = 0
            self.top[k, b] = -1.0
        vert = self.dim - 1
        for i in range(self.pt.n[None]):
            if self.pt.kind[i] == Kind.FLUID:
                x = self.pt.x[i]
                for k in range(self.G):
                    s = -1.0
                    if self.f_kind[k] == 0:
                        d2 = 0.0
                        for a in ti.static(range(self.dim - 1)):
                            d2 += (x[a] - self.f_pos[k][a]) ** 2
                        if d2 < self.f_band[k] ** 2:
                            s = x[vert] - self.f_origin[k]
                    else:
                        if x[vert] - self.bed < self.f_band[k]:
                            s = (x[0] - self.f_origin[k]) * self.f_dir[k]
                    if s >= 0.0:
                        b = ti.cast(ti.floor(s / self.dx), ti.i32)
                        if b < self.B:
                            ti.atomic_add(self.count[k, b], 1)
                            ti.atomic_max(self.top[k, b], s)
        for k, b in self.count:
            count[k, b] = self.count[k, b]
            top[k, b] = self.top[k, b]


def probe_warnings(scene, wet) -> list[str]:
    """Warnings for probes that cannot read what their user expects: inside a solid, or dry at the start."""
    out = []
    dx = scene.dx
    for p, w in zip(scene.probes, wet):
        inside = [k for k, s in enumerate(scene.solids)
                  if all(l + 0.5 * dx < x < h_ - 0.5 * dx for l, h_, x in zip(s.lo, s.hi, p.position))]
        if inside:
            out.append(f"probe {p.name!r} at {p.position} lies inside solids[{inside[0]}]: it reads the water "
                       f"within 2h of it, not a face; move it onto the face")
        elif w <= 0:
            out.append(f"probe {p.name!r} at {p.position} is dry at the start (no fluid within 2h): it reads 0 Pa "
                       f"until water reaches it (its wetness series /wet/{p.name} says when)")
    return out


def warn_probes(scene, wet, stacklevel: int = 3):
    for text in probe_warnings(scene, wet):
        warnings.warn(text, UserWarning, stacklevel=stacklevel)
