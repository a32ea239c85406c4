"""A plane of symmetry by mirror ghosts (Scene.mirror): model half of a symmetric scene at half the cost.

The plane is the tank's y = lo face. Every step, each particle of the scene nearer to the plane than the candidate
radius (2h + skin) gets a ghost: a copy reflected across the plane (position, velocity, acceleration, wall face and
rest position with their y component negated, the correction matrix as R L R with R = diag(1, -1, 1), every scalar
as it is). Other particles see ghosts as neighbours in every sum, so a particle near the plane has the full kernel
support that the whole scene would give it, and the sensors, probes and force gauges near the plane read what the
whole scene would. Ghosts have no equation of their own: the operators, the integrator and the pressure solve loop
over the scene's rows only (Particles.rows), and `sync` copies a row's fresh values to its ghosts after each pass
that writes them (PassRunner._run, from the passes' declared writes: every property of CARRIED is fresh in every ghost
at every pass boundary). In the pressure Poisson equation a ghost's pressure is its source's unknown
(PressureSolver reads x[image[j]]), and since |x_i - R x_j| = |R x_i - x_j| the coupling of i to j's ghost equals
that of j to i's ghost: the matrix stays symmetric and CG applies.

A fluid particle that a step carries across the plane is folded back at the next step's start (position and
velocity reflected), as its twin would cross the other way; the run file counts them (`folded`).

Against a wall at the plane (the scene cut there and closed by a tank wall), which extrapolates a hydrostatic
pressure across the air gap under a plate and reads suction there (docs/stability.md), a ghost reads
exactly what the water on the other side would.
"""

import numpy as np
import taichi as ti

from .errors import ParticleCapacityError

AXIS = 1  # the plane is normal to y

# The properties that a pass reads at a neighbour j, which may be a ghost: a ghost must hold its source's fresh
# value of each of them before the next pass reads it (PassRunner._run syncs them after every pass that writes one).
# The others (x0, v0, p_prev, rho_ref, ...) are read at a particle's own row only, or fixed and copied by `make`.
CARRIED = ("x", "v", "p", "rho", "rho_n", "rho_fluid", "unknown", "L", "acc")


def ghost_count(x, level: float, reach: float) -> int:
    """How many of the positions x (numpy, n x dim) would have a ghost: the rule of Mirror.make."""
    return int((x[:, AXIS] - level < reach).sum())


@ti.data_oriented
class Mirror:
    def __init__(self, particles, level: float, reach: float, serial: bool, room: float):
        if particles.image is None:
            raise ValueError("Mirror needs particles allocated with mirror=True")
        self.pt = particles
        self.dim = particles.dim
        self.level = float(level)
        self.reach = float(reach)
        self.serial = serial            # CPU: one thread makes the ghosts in a fixed order (runs repeat exactly)
        self.count = ti.field(ti.i32, shape=())
        self.has_prev = particles.p_prev is not None
        self.n_ghost = 0
        self.room = room                # the capacity was sized for this times the first step's ghosts

    # -- making and dropping ghosts -----------------------------------------------------------------------
    def drop(self, fold: bool = True) -> int:
        """Remove the ghosts (before the particles are reordered). With `fold` (at a step's start, when position
        and velocity are the whole state) fold back across the plane any particle that the last step carried
        over it: beyond the plane it is its own ghost's image, so its position and velocity are reflected (as
        its twin in the whole scene crosses the other way). Returns how many were folded."""
        self.pt.n[None] = self.pt.rows[None]
        self.n_ghost = 0
        return int(self._fold()) if fold else 0

    @ti.kernel
    def _fold(self) -> ti.i32:
        folded = 0
        for i in range(self.pt.rows[None]):
            if self.pt.x[i][AXIS] < self.level:
                self.pt.x[i] = self.mirrored(self.pt.x[i])
                self.pt.v[i] = self.reflect(self.pt.v[i])
                folded += 1
        return folded

    def make(self, step: int = 0, time: float = 0.0) -> int:
        """Ghosts of every particle within `reach` of the plane, after the scene's particles; returns their
        number. Raises ParticleCapacityError if the fields cannot hold them."""
        rows = int(self.pt.rows[None])
        self.count[None] = 0
        self._make()
        k = int(self.count[None])
        room = self.pt.capacity - rows
        if k > room:
            self.pt.n[None] = rows
            raise ParticleCapacityError(f"the mirror plane needs {k:,} ghosts but the particle fields hold room for "
                                        f"{room:,}, sized for Numerics.mirror_room = {self.room:g} times the first "
                                        f"step's: raise mirror_room",
                                        step=step, time=time, ghosts=k, room=room)
        self.pt.n[None] = rows + k
        self.n_ghost = k
        return k

    @ti.func
    def _copy(self, i, g):
        pt = self.pt
        pt.p[g] = pt.p[i]
        pt.rho_ref[g] = pt.rho_ref[i]
        pt.rho_open[g] = pt.rho_open[i]
        pt.kind[g] = pt.kind[i]
        pt.pid[g] = pt.pid[i]   # a ghost answers to its source's id (errors name that particle)
        pt.unknown[g] = pt.unknown[i]
        pt.rho[g] = pt.rho[i]           # the rest of CARRIED: a ghost holds every property a neighbour reads
        pt.rho_n[g] = pt.rho_n[i]
        pt.rho_fluid[g] = pt.rho_fluid[i]
        pt.acc[g] = self.reflect(pt.acc[i])
        if ti.static(self.has_prev):
            pt.p_prev[g] = pt.p_prev[i]
        pt.v[g] = self.reflect(pt.v[i])
        pt.face[g] = self.reflect(pt.face[i])
        pt.x[g] = self.mirrored(pt.x[i])
        pt.x_rest[g] = self.mirrored(pt.x_rest[i])
        pt.L[g] = self.reflect_matrix(pt.L[i])
        pt.image[g] = i

    @ti.kernel
    def _make(self):
        rows = self.pt.rows[None]
        room = self.pt.capacity - rows
        ti.loop_config(serialize=self.serial)
        for i in range(rows):
            self.pt.image[i] = i
            if self.pt.x[i][AXIS] - self.level < self.reach:
                k = ti.atomic_add(self.count[None], 1)
                if k < room:
                    self._copy(i, rows + k)

    # -- reflections --------------------------------------------------------------------------------------
    @ti.func
    def mirrored(self, x):
        out = x
        out[AXIS] = 2.0 * self.level - x[AXIS]
        return out

    @ti.func
    def reflect(self, v):
        out = v
        out[AXIS] = -v[AXIS]
        return out

    @ti.func
    def reflect_matrix(self, m):
        out = m
        for a in ti.static(range(self.dim)):
            if ti.static(a != AXIS):
                out[a, AXIS] = -m[a, AXIS]
                out[AXIS, a] = -m[AXIS, a]
        return out

    # -- keeping ghosts in step with their sources ------------------------------------------------------------
    def sync(self, *names: str):
        """Copy the named properties of the scene's particles to their ghosts (reflected where they are
        vectors or matrices); positions are reflected about the plane."""
        if not self.n_ghost:
            return
        for name in names:
            f = getattr(self.pt, name)
            if name in ("x", "x_rest"):
                self._sync_position(f)
            elif isinstance(f, ti.MatrixField) and f.m > 1:
                self._sync_matrix(f)
            elif isinstance(f, ti.MatrixField):
                self._sync_vector(f)
            else:
                self._sync_scalar(f)

    def stale(self, names) -> list[str]:
        """The named properties whose ghosts do not hold their source's value, reflected as `sync` reflects it
        (numpy; for checks, Stepper.audit_writes)."""
        rows, n = int(self.pt.rows[None]), int(self.pt.n[None])
        src = self.pt.image.to_numpy()[rows:n]
        out = []
        for name in names:
            a = getattr(self.pt, name).to_numpy()[:n]
            want = a[src].copy()
            if name in ("x", "x_rest"):
                want[:, AXIS] = 2.0 * self.level - want[:, AXIS]
            elif want.ndim == 3:
                for b in range(self.dim):
                    if b != AXIS:
                        want[:, b, AXIS] *= -1
                        want[:, AXIS, b] *= -1
            elif want.ndim == 2:
                want[:, AXIS] *= -1
            if not np.array_equal(a[rows:n], want):
                out.append(name)
        return out

    @ti.kernel
    def _sync_scalar(self, f: ti.template()):
        for g in range(self.pt.rows[None], self.pt.n[None]):
            f[g] = f[self.pt.image[g]]

    @ti.kernel
    def _sync_vector(self, f: ti.template()):
        for g in range(self.pt.rows[None], self.pt.n[None]):
            f[g] = self.reflect(f[self.pt.image[g]])

    @ti.kernel
    def _sync_position(self, f: ti.template()):
        for g in range(self.pt.rows[None], self.pt.n[None]):
            f[g] = self.mirrored(f[self.pt.image[g]])

    @ti.kernel
    def _sync_matrix(self, f: ti.template()):
        for g in range(self.pt.rows[None], self.pt.n[None]):
            f[g] = self.reflect_matrix(f[self.pt.image[g]])
