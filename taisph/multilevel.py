"""The PPE's CG preconditioners (`Numerics.cg_preconditioner`, the registry "cg_preconditioner" of taisph.methods):
"jacobi", A's diagonal, which PressureSolver fuses into its CG passes, and the additive multilevel one below.
Each is made by `make_preconditioner` from what it may read of A (`PPEMatrix`) and the neighbour grid; it
offers setup(pairs) once A is assembled and apply(r, z) -> r.z.

Additive multilevel (`"multilevel"`):

    z = D^-1 r + sum_l P_l (diag(P_l^T A P_l))^-1 P_l^T r

D is A's diagonal (the Jacobi part); P_l is piecewise-constant aggregation onto the blocks of level l: level 0
is the neighbour grid's cells (2h + skin wide, about 10 particles in 2D and 30 in 3D), level l the blocks of
2^l x 2^l (x 2^l) cells, up to the level with at most two blocks along every axis. This is the BPX form of
multigrid (Bramble, Pasciak & Xu 1990) with aggregation and one diagonal per block, so it needs no coarse solve:
each application is one pass over the cells, one over each coarser level's blocks and one over the particles,
with no pair loop. Every term is symmetric and D^-1 is positive definite, so M^-1 is symmetric positive definite
and CG stays CG. Jacobi's iteration count grows like the number of particles along an axis; this one's grows
about like its square root (docs/performance.md has the counts).

The coarse diagonals diag(P_l^T A P_l)_B = sum_{i in B} (A_ii + sum_{j in B, j != i} A_ij) are computed once per
step after the PPE is assembled, from the same pair coefficients every CG iteration uses.

With a plane of symmetry (Scene.mirror) a mirror ghost's pressure is its source's unknown, so a pair i-ghost(j)
is a coupling of i to j: the coarse diagonals count it in j's block (i's own ghost included, as it is part of
A_ii), and the restriction sums the scene's rows only. M^-1 stays symmetric positive definite on the half.
"""
from dataclasses import dataclass

import numpy as np
import taichi as ti


@dataclass(frozen=True)
class PPEMatrix:
    """What a preconditioner reads of the PPE's A: A_ii = diag_i, A_ij = -coef_k for the stored pair k = (i, j)
    between unknowns (particles.unknown), a mirror ghost's column being its source's (particles.image)."""
    pt: object      # taisph.particles.Particles
    diag: object    # ti.field, a row's diagonal
    coef: object    # ti.field, a stored pair's c_ij
    mirror: bool


@ti.data_oriented
class MultilevelPreconditioner:
    def __init__(self, matrix: PPEMatrix, grid):
        self.ppe, self.grid, self.pt = matrix, grid, matrix.pt
        self.dim = grid.dim
        self.mirror = matrix.mirror
        nc = np.asarray(grid.ncell, int)
        dims = []
        while not dims or max(dims[-1]) > 2:
            dims.append(tuple(int(v) for v in -(-nc // (1 << len(dims)))))  # ceil(nc / 2^l) blocks at level l
        self.levels, self.dims = len(dims), dims
        self.sizes = [int(np.prod(d)) for d in dims]
        self.offsets = [int(v) for v in np.cumsum([0] + self.sizes[:-1])]
        size = self.size = sum(self.sizes)
        self.dg = ti.field(float, shape=size)  # coarse diagonals, level after level
        self.rs = ti.field(float, shape=size)  # restricted residual
        self.coord = ti.Vector.field(self.dim, ti.i32, shape=self.pt.capacity)  # each particle's cell coordinates
        self._nc = ti.Vector(list(int(c) for c in nc))

    @ti.func
    def decode(self, k):
        """Cell coordinates of the grid's linear cell index k (axis 0 fastest, as CellGrid.linear)."""
        c = ti.Vector.zero(ti.i32, self.dim)
        q = k
        for a in ti.static(range(self.dim)):
            c[a] = q % self._nc[a]
            q //= self._nc[a]
        return c

    @ti.func
    def index(self, c, lvl: ti.template()):
        """Storage index of the level-`lvl` block holding cell coordinates c."""
        dims = ti.static(self.dims[lvl])
        idx = c[self.dim - 1] >> lvl
        for a in ti.static(range(self.dim - 2, -1, -1)):
            idx = idx * dims[a] + (c[a] >> lvl)
        return ti.static(self.offsets[lvl]) + idx

    @ti.kernel
    def setup(self, pairs: ti.template()):
        """Coarse diagonals of every level from the assembled PPE (A_ii = diag_i, A_ij = -c_ij)."""
        for o in range(self.size):
            self.dg[o] = 0.0
        for i in range(self.pt.rows[None]):  # decoded once a step, read by every pair and every CG iteration
            self.coord[i] = self.decode(self.grid.cell_of[i])
        for i in range(self.pt.rows[None]):
            if self.pt.unknown[i]:
                ctx = ti.Struct(c=self.coord[i], v=ti.Vector([self.ppe.diag[i]] * self.levels))
                pairs.walk(i, self._coarse_pair, ctx)
                for lvl in ti.static(range(self.levels)):
                    ti.atomic_add(self.dg[self.index(ctx.c, lvl)], ctx.v[lvl])

    @ti.func
    def _coarse_pair(self, i, j, k, ctx: ti.template()):
        """-c_ij into the coarse diagonal of every level where i and j share a block."""
        if self.pt.unknown[j]:
            if ti.static(self.mirror):
                j = self.pt.image[j]  # a mirror ghost couples i to its source's unknown
            cj = self.coord[j]
            for lvl in ti.static(range(self.levels)):
                if ((ctx.c >> lvl) == (cj >> lvl)).all():
                    ctx.v[lvl] -= self.ppe.coef[k]

    @ti.kernel
    def apply(self, r: ti.template(), z: ti.template()) -> ti.f64:
        """z = M^-1 r over the unknowns (0 elsewhere); returns r.z."""
        for o in range(ti.static(self.sizes[0]), self.size):
            self.rs[o] = 0.0
        for k in range(self.grid.total):  # each cell's sum over its members, added to its blocks above
            s = 0.0
            for m in range(self.grid.start[k], self.grid.start[k + 1]):
                i = self.grid.members[m]
                if i < self.pt.rows[None] and self.pt.unknown[i]:  # the scene's rows; a ghost has no unknown
                    s += r[i]
            self.rs[k] = s
            if s != 0.0:
                c = self.decode(k)
                for lvl in ti.static(range(1, self.levels)):
                    ti.atomic_add(self.rs[self.index(c, lvl)], s)
        rz = ti.f64(0.0)  # summed in f64 at either precision, as PressureSolver's dot products
        for i in range(self.pt.rows[None]):
            zi = 0.0
            if self.pt.unknown[i]:
                zi = r[i] / self.ppe.diag[i]
                c = self.coord[i]
                for lvl in ti.static(range(self.levels)):
                    o = self.index(c, lvl)
                    if self.dg[o] > 0.0:
                        zi += self.rs[o] / self.dg[o]
            z[i] = zi
            rz += ti.f64(r[i] * zi)
        return rz


def _jacobi(matrix: PPEMatrix, grid):
    return None   # PressureSolver's own z = r / diag


PRECONDITIONERS = {"jacobi": _jacobi, "multilevel": MultilevelPreconditioner}


def make_preconditioner(name: str, matrix: PPEMatrix, grid):
    """The preconditioner `name` (a key of PRECONDITIONERS, which taisph.methods' registry lists) for A: None for
    Jacobi, else an object with setup(pairs) and apply(r, z) -> r.z."""
    if name not in PRECONDITIONERS:
        raise ValueError(f"cg_preconditioner={name!r} is not known: choose one of {', '.join(PRECONDITIONERS)}")
    return PRECONDITIONERS[name](matrix, grid)
