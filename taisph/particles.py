"""Particles in Taichi fields: one field per property (structure of arrays), an active count n[None].

`PERSISTENT` properties carry state from one step to the next and are permuted together when particles are
reordered by cell; the others are recomputed every step.

rows[None] of the n[None] particles are the scene's own: every operator, the pressure solve and the integrator
loop over those. The rest, [rows, n), are mirror ghosts (taisph.mirror, a symmetry plane): copies of particles
near the plane, reflected across it and made again every step, which other particles see as neighbours but
which have no equation of their own; `image[g]` is the particle ghost g copies (i for a particle of the scene).
Host reads (`get`, `get_by_pid`) return the scene's own particles only.
"""

import numpy as np
import taichi as ti

from .geometry import ParticleData

PERSISTENT = ("x", "v", "p", "rho_ref", "rho_open", "face", "x_rest", "kind", "pid")


@ti.data_oriented
class Particles:
    def __init__(self, dim: int, capacity: int, previous_pressure: bool = False, mirror: bool = False):
        if capacity < 1:
            raise ValueError(f"particle capacity {capacity} must be positive")
        self.dim, self.capacity = dim, capacity
        vec = lambda: ti.Vector.field(dim, float, shape=capacity)  # noqa: E731
        scal = lambda dt=float: ti.field(dt, shape=capacity)  # noqa: E731
        self.x = vec()          # m, position (r^n at the step start, r* after the predictor, r^{n+1} at its end)
        self.v = vec()          # m/s, velocity
        self.x0 = vec()         # m, r^n kept during a step
        self.v0 = vec()         # m/s, u^n kept during a step
        self.acc = vec()        # m/s^2, scratch acceleration (viscous, then pressure)
        self.p = scal()         # Pa, pressure (warm start of the next solve)
        # Pa, the pressure of the step before: held (and reordered) only for Numerics.pressure_guess="extrapolated"
        self.p_prev = scal() if previous_pressure else None
        self.keeps_previous = previous_pressure
        self.persistent = PERSISTENT + (("p_prev",) if previous_pressure else ())
        self.rho = scal()       # kg/m^3, summation density rho* (Eq. 12) at r*
        self.rho_n = scal()     # kg/m^3, summation density at r^n (start of the step)
        self.rho_ref = scal()   # kg/m^3, reference density rho of Eq. (11)
        self.rho_open = scal()  # kg/m^3, walls: fluid-only reference density (see geometry)
        self.rho_fluid = scal() # kg/m^3, fluid-only summation density at r*
        self.face = vec()       # m, walls: offset to the wall face along the normal (see geometry), zero for fluid
        self.x_rest = vec()     # m, rest position (moving walls follow x_rest + S(t) e_x)
        self.kind = scal(ti.i32)   # Kind
        self.pid = scal(ti.i32)    # original particle index, stable across reorders
        self.unknown = scal(ti.i32)  # 1: pressure unknown of the PPE, 0: Dirichlet (free surface, dry wall)
        self.L = ti.Matrix.field(dim, dim, float, shape=capacity)  # correction matrix of Eq. (17)
        self.n = ti.field(ti.i32, shape=())      # particles in the fields: the scene's own, then mirror ghosts
        self.rows = ti.field(ti.i32, shape=())   # the scene's own particles (n without ghosts)
        self.image = scal(ti.i32) if mirror else None  # mirror scenes: the particle each ghost copies
        # the reorder's scratch: one field per kind of persistent field (fields of a kind take turns in it)
        scratch = {}
        self._tmp = {name: self._like(getattr(self, name), scratch) for name in self.persistent}

    def _like(self, f, scratch: dict):
        vector = isinstance(f, ti.MatrixField)
        key = (f.dtype, f.n if vector else 0)
        if key not in scratch:
            scratch[key] = ti.Vector.field(f.n, f.dtype, shape=self.capacity) if vector else \
                ti.field(f.dtype, shape=self.capacity)
        return scratch[key]

    # -- host transfer -------------------------------------------------------------------------------------
    def load(self, data: ParticleData):
        n = data.n
        if n > self.capacity:
            raise ValueError(f"{n} particles exceed the capacity {self.capacity}")
        self.n[None] = n
        self.rows[None] = n
        self.loaded = n   # the scene's particles as generated (rows shrinks when spray is taken out)
        f64 = lambda a: np.ascontiguousarray(a, np.float64)  # noqa: E731
        # one kernel writes every property (a from_numpy per field would compile a kernel per field)
        self._load(f64(data.x).reshape(n, self.dim), f64(data.rho_ref), f64(data.rho_open),
                   f64(data.face).reshape(n, self.dim), np.ascontiguousarray(data.kind, np.int32), n)

    @ti.kernel
    def _load(self, x: ti.types.ndarray(), rho_ref: ti.types.ndarray(), rho_open: ti.types.ndarray(),
              face: ti.types.ndarray(), kind: ti.types.ndarray(), n: ti.i32):
        """Rows [0, n) from the generated particles (at rest, p = 0, pid = generation index); the rest of the
        capacity zero, with pid = -1."""
        for i in range(self.capacity):
            xi = ti.Vector.zero(float, self.dim)
            fi = ti.Vector.zero(float, self.dim)
            ri, oi, ki, pi = 0.0, 0.0, 0, -1
            if i < n:
                for d in ti.static(range(self.dim)):
                    xi[d] = x[i, d]
                    fi[d] = face[i, d]
                ri, oi, ki, pi = rho_ref[i], rho_open[i], kind[i], i
            self.x[i] = xi
            self.x_rest[i] = xi
            self.face[i] = fi
            self.v[i] = ti.Vector.zero(float, self.dim)
            self.p[i] = 0.0
            if ti.static(self.keeps_previous):
                self.p_prev[i] = 0.0
            self.rho_ref[i] = ri
            self.rho_open[i] = oi
            self.kind[i] = ki
            self.pid[i] = pi

    def _np_float(self):
        return np.float64 if self.x.dtype == ti.f64 else np.float32

    def get(self, name: str) -> np.ndarray:
        """A property of the scene's particles (no mirror ghosts) as a numpy array, in the current (cell-sorted)
        order."""
        return getattr(self, name).to_numpy()[: self.rows[None]]

    def get_by_pid(self, name: str) -> np.ndarray:
        """A property in the original particle order (as generated), one row for every particle loaded; a particle
        taken out of the fields (spray, taisph.outflow) reads 0 (Simulation.state_by_pid fills in its last state)."""
        a = self.get(name)
        out = np.zeros((self.loaded,) + a.shape[1:], a.dtype)
        out[self.get("pid")] = a
        return out

    def set_by_pid(self, name: str, values):
        """Set a property of the active particles from an array in the original (generation) order."""
        f = getattr(self, name)
        a = f.to_numpy()
        a[: self.rows[None]] = np.asarray(values, a.dtype)[self.get("pid")]
        f.from_numpy(a)

    # -- reordering ----------------------------------------------------------------------------------------
    def permute(self, order):
        """Reorder every persistent property so that new particle i is old particle order[i] (no ghosts may be
        present: they are made after the reorder)."""
        assert self.n[None] == self.rows[None], "drop the mirror ghosts before reordering"
        self._permute(order)

    @ti.kernel
    def _permute(self, order: ti.template()):
        """One launch for every persistent property: each is gathered into the scratch of its kind, then copied
        back (the loops run one after another, so the fields of a kind can share one scratch)."""
        for name in ti.static(self.persistent):
            f, tmp = ti.static(getattr(self, name), self._tmp[name])
            for i in range(self.n[None]):
                tmp[i] = f[order[i]]
            for i in range(self.n[None]):
                f[i] = tmp[i]
