"""Neighbour search by grid hashing: a uniform cell grid, a counting sort, and CSR neighbour lists.

The binning counts particles per cell with atomics, scans the counts (our own two-level scan: Taichi's
PrefixSumExecutor refuses the CPU) and scatters particle indices into cell order. On the CPU the scatter is
serial, so the in-cell order, and with it every sum, is reproducible bit for bit.
A `PairList` stores, per particle, the indices of its neighbours within a radius (row i: j[start[i]] ..
j[start[i] + count[i] - 1]), built once per step and reused by every operator pass and every CG iteration.
A build is one pass where it can be: each row is given room for its particle's count at the last build plus
ROW_SLACK, and written with the walk that also counts it; a row that outgrew its room is moved to the end of
the list and walked again (a repair pass over those rows only). Only at the first build, or where the rooms
and the moved rows would not fit the capacity, are the rows counted first and then written, exactly. The
order within a row is the walk's either way, so every sum over the list is the same bit for bit.
"""

import math

import numpy as np
import taichi as ti

from .backend import ensure_init
from .errors import PairCapacityError, ParticleEscapeError

SCAN_BLOCK = 256
# A padded build's room per row: the particle's count at the last build, plus this fraction of it, plus
# ROW_SLACK_MIN (a row that outgrows it is moved to the end of the list and walked again)
ROW_SLACK = 0.0625
ROW_SLACK_MIN = 1
BIG_ROW = 2 ** 30


def _absent(data) -> bool:
    """For ti.static: no `data` was given to PairList.walk (Taichi's frontend cannot compile `is None`)."""
    return data is None


@ti.data_oriented
class Scan:
    """Exclusive prefix sum of an i32 field: out[0] = 0, out[k + 1] = out[k] + src[k], out[n] = total."""

    def __init__(self, capacity: int):
        self.nb_cap = capacity // SCAN_BLOCK + 2
        self.block = ti.field(ti.i32, shape=self.nb_cap)

    def __call__(self, src, out, n: int) -> int:
        self._scan(src, out, n, (n + SCAN_BLOCK - 1) // SCAN_BLOCK)
        return int(out[n])

    @ti.kernel
    def _scan(self, src: ti.template(), out: ti.template(), n: ti.i32, nb: ti.i32):
        """One launch, three passes in order: each block's sum (parallel), the blocks' exclusive scan (serial),
        the scan within each block from its offset (parallel)."""
        for b in range(nb):
            s = 0
            for k in range(SCAN_BLOCK):
                idx = b * SCAN_BLOCK + k
                if idx < n:
                    s += src[idx]
            self.block[b] = s
        ti.loop_config(serialize=True)
        for _ in range(1):
            acc = 0
            for k in range(nb):
                s = self.block[k]
                self.block[k] = acc
                acc += s
            self.block[nb] = acc
        for b in range(nb):
            acc = self.block[b]
            for k in range(SCAN_BLOCK):
                idx = b * SCAN_BLOCK + k
                if idx < n:
                    out[idx] = acc
                    acc += src[idx]
        out[n] = self.block[nb]


@ti.data_oriented
class CellGrid:
    """Uniform cells of size `cell_size` (m) covering [lo, hi]; a particle outside is an error, never clamped."""

    def __init__(self, particles, lo, hi, cell_size: float):
        backend = ensure_init()
        self.pt = particles
        self.dim = particles.dim
        self.cell_size = float(cell_size)
        self.lo = np.asarray(lo, np.float64)
        self.ncell = np.maximum(1, np.ceil((np.asarray(hi, np.float64) - self.lo) / cell_size).astype(int))
        self.hi = self.lo + self.ncell * cell_size
        self.total = int(np.prod(self.ncell))
        self.serial_scatter = backend.arch == "cpu"
        cap = particles.capacity
        self.cell_of = ti.field(ti.i32, shape=cap)
        self.count = ti.field(ti.i32, shape=self.total + 1)
        self.start = ti.field(ti.i32, shape=self.total + 1)
        self.fill = ti.field(ti.i32, shape=self.total)
        self.members = ti.field(ti.i32, shape=cap)   # particle indices in cell order
        self.escaped = ti.field(ti.i32, shape=())    # 1 + index of a particle outside the grid, 0 if none
        self.pair_total = ti.field(ti.i64, shape=())  # count_pairs' sum
        self.scan = Scan(max(cap, self.total) + 1)
        self._lo = ti.Vector(list(self.lo))
        self._nc = ti.Vector(list(int(c) for c in self.ncell))
        self.inv_cell = 1.0 / self.cell_size

    @ti.func
    def cell_coord(self, x):
        return ti.cast(ti.floor((x - self._lo) * self.inv_cell), ti.i32)

    @ti.func
    def linear(self, c):
        idx = c[self.dim - 1]
        for a in ti.static(range(self.dim - 2, -1, -1)):
            idx = idx * self._nc[a] + c[a]
        return idx

    @ti.func
    def inside(self, c):
        ok = True
        for a in ti.static(range(self.dim)):
            if c[a] < 0 or c[a] >= self._nc[a]:
                ok = False
        return ok

    @ti.func
    def walk(self, x, i, task: ti.template(), ctx: ti.template()):
        """task(i, j, ctx) for every particle j binned in the 3^dim cells around the point x (the cell walk of every
        search: the pair lists, their sizing, the probes); ctx is the caller's local ti.Struct, passed by
        reference. In-cell order is the binning's, so every sum over the walk repeats bit for bit."""
        ci = self.cell_coord(x)
        for off in ti.static(ti.grouped(ti.ndrange(*([(-1, 2)] * self.dim)))):
            c = ci + off
            if self.inside(c):
                cell = self.linear(c)
                for s in range(self.start[cell], self.start[cell + 1]):
                    task(i, self.members[s], ctx)

    def bin(self, step: int = 0, time: float = 0.0):
        """Sort particle indices by cell. Raises ParticleEscapeError if a particle is outside the grid."""
        self.escaped[None] = 0
        self._count()
        bad = int(self.escaped[None])
        if bad:
            i = bad - 1
            x = self.pt.x[i].to_numpy()
            raise ParticleEscapeError("a particle left the domain", step=step, time=time,
                                      particle=int(self.pt.pid[i]), position=tuple(np.round(x, 6)),
                                      domain=(tuple(self.lo.round(6)), tuple(self.hi.round(6))))
        self.scan(self.count, self.start, self.total)
        if self.serial_scatter:
            self._scatter_serial()
        else:
            self._scatter_atomic()

    def reorder(self):
        """Permute the particles into cell order (locality for every later pass), then re-bin."""
        self.pt.permute(self.members)
        self._identity()

    def count_pairs(self, radius: float) -> int:
        """Pairs (i, j != i) of the binned particles closer than `radius` (<= cell_size), counting only: what a
        pair list would hold, to size one before it is allocated."""
        if radius > self.cell_size * (1 + 1e-12):
            raise ValueError(f"radius {radius} exceeds the cell size {self.cell_size}")
        self.pair_total[None] = 0
        self._count_pairs(radius * radius)
        return int(self.pair_total[None])

    @ti.kernel
    def _count_pairs(self, r2: float):
        for i in range(self.pt.n[None]):
            ctx = ti.Struct(xi=self.pt.x[i], r2=r2, k=0)
            self.walk(ctx.xi, i, self._count_near, ctx)
            ti.atomic_add(self.pair_total[None], ti.cast(ctx.k, ti.i64))

    @ti.func
    def _count_near(self, i, j, ctx: ti.template()):
        d = ctx.xi - self.pt.x[j]
        if j != i and d.dot(d) < ctx.r2:
            ctx.k += 1

    @ti.kernel
    def _count(self):
        for c in range(self.total):
            self.count[c] = 0
            self.fill[c] = 0
        for i in range(self.pt.n[None]):
            c = self.cell_coord(self.pt.x[i])
            if self.inside(c):
                k = self.linear(c)
                self.cell_of[i] = k
                ti.atomic_add(self.count[k], 1)
            else:
                ti.atomic_max(self.escaped[None], i + 1)
                self.cell_of[i] = 0

    @ti.kernel
    def _scatter_serial(self):
        ti.loop_config(serialize=True)
        for i in range(self.pt.n[None]):
            k = self.cell_of[i]
            self.members[self.start[k] + self.fill[k]] = i
            self.fill[k] += 1

    @ti.kernel
    def _scatter_atomic(self):
        for i in range(self.pt.n[None]):
            k = self.cell_of[i]
            slot = ti.atomic_add(self.fill[k], 1)
            self.members[self.start[k] + slot] = i

    @ti.kernel
    def _identity(self):
        for i in range(self.pt.n[None]):
            self.members[i] = i
            self.cell_of[i] = self.linear(self.cell_coord(self.pt.x[i]))


@ti.data_oriented
class PairList:
    """Neighbour list: the neighbours j != i of particle i are j[start[i]] .. j[start[i] + count[i] - 1], rows
    in particle order with room between them after a padded build (see the module docstring)."""

    def __init__(self, particles, pair_capacity: int, scan: Scan, name: str = "pairs"):
        self.pt = particles
        self.name = name
        self.pair_capacity = int(pair_capacity)
        cap = particles.capacity
        self.count = ti.field(ti.i32, shape=cap + 1)
        self.start = ti.field(ti.i32, shape=cap + 1)
        self.last = ti.field(ti.i32, shape=cap)          # each particle's count at the last build, by pid
        self.outgrown = ti.field(ti.i32, shape=())       # rows whose count outgrew their room (padded build)
        self.tail = ti.field(ti.i32, shape=())           # the first free slot after the rows (repair pass)
        self.total = ti.field(ti.i64, shape=())          # the pairs a build found
        self.j = ti.field(ti.i32, shape=self.pair_capacity)
        self.scan = scan
        self.n_pairs = 0
        # one pass; one pass and the outgrown rows walked again; counted first (the first build, or no room)
        self.builds = {"padded": 0, "repaired": 0, "exact": 0}
        self._primed = False

    def _finish(self, step: int, time: float):
        n = int(self.pt.rows[None])
        total = self.scan(self.count, self.start, n)
        if total > self.pair_capacity:
            need = math.ceil(total / max(n, 1))
            counts = self.count.to_numpy()[:n]
            i = int(np.argmax(counts))  # the most crowded particle: where the overflow is
            raise PairCapacityError(f"the {self.name} list needs {total:,} pairs but {self.pair_capacity:,} were "
                                    f"preallocated; raise Numerics.pair_room (capacity over the pairs counted "
                                    f"at the start), or set Numerics.max_neighbours, which sizes every list, to "
                                    f"at least {need + 8} for this one",
                                    step=step, time=time, pairs=total, particle=int(self.pt.pid[i]),
                                    neighbours=int(counts[i]),
                                    position=tuple(round(float(c), 6) for c in self.pt.x[i].to_numpy()))
        self.n_pairs = total

    @ti.func
    def walk(self, i, task: ti.template(), ctx: ti.template(), data: ti.template() = None):
        """task(i, j, k, ctx) for every pair (i, j) of the list in its order, k the pair's slot (where per-pair
        coefficients live): the one pair loop of every operator, the assembly, the matvec, the probes and the
        preconditioner. ctx is the caller's local ti.Struct, passed by reference; a field that the task reads
        comes as `data` and is passed on, task(i, j, k, ctx, data)."""
        for k in range(self.start[i], self.start[i] + self.count[i]):
            if ti.static(_absent(data)):
                task(i, self.j[k], k, ctx)
            else:
                task(i, self.j[k], k, ctx, data)

    def build_from_cells(self, grid: CellGrid, radius: float, step: int = 0, time: float = 0.0):
        """All pairs closer than `radius` (<= grid.cell_size), found by walking the 3^dim cells around each."""
        if radius > grid.cell_size * (1 + 1e-12):
            raise ValueError(f"radius {radius} exceeds the cell size {grid.cell_size}")
        r2 = radius * radius
        if not self._padded(lambda mode: self._cells_pass(grid, r2, mode)):
            self._cells_pass(grid, r2, 0)
            self._finish(step, time)
            self._cells_pass(grid, r2, 1)

    def build_from(self, other: "PairList", radius: float, step: int = 0, time: float = 0.0):
        """The pairs of `other` that are closer than `radius` at the current positions."""
        r2 = radius * radius
        if not self._padded(lambda mode: self._filter_pass(other, r2, mode)):
            self._filter_pass(other, r2, 0)
            self._finish(step, time)
            self._filter_pass(other, r2, 1)

    def _padded(self, walk_pass) -> bool:
        """The one-pass build: room per row from the last build's counts, then walk_pass(2), which writes and
        counts each row, and where a row outgrew its room walk_pass(3), which moves those rows to the end and
        writes them again. False (nothing to keep) at the first build, or where the rooms or the moved rows
        exceed the capacity: the caller then counts first and writes exactly."""
        n = int(self.pt.rows[None])
        if self._primed:
            # the rooms go into count, then the scan gives each row its first slot (the exact path's scan)
            slots = self.scan(self.count, self.start, n) if self._reserve(ROW_SLACK, ROW_SLACK_MIN) else -1
            if 0 <= slots <= self.pair_capacity:
                walk_pass(2)
                fits, kind = True, "padded"
                if int(self.outgrown[None]) > 0:
                    self.tail[None] = slots
                    self.outgrown[None] = 0
                    walk_pass(3)
                    fits, kind = int(self.outgrown[None]) == 0, "repaired"
                if fits:
                    self.n_pairs = int(self.total[None])
                    self.builds[kind] += 1
                    return True
        self._primed = True
        self.builds["exact"] += 1
        return False

    @ti.kernel
    def _reserve(self, slack: float, slack_min: ti.i32) -> ti.i32:
        """count[i] = row i's room: the last count of its particle (by pid) with slack; returns 0 where a row has
        no last count (a pid outside the table), so that the build counts exactly."""
        known = 1
        self.outgrown[None] = 0
        self.total[None] = 0
        for i in range(self.pt.rows[None]):
            q = self.pt.pid[i]
            r = 0
            if 0 <= q < self.last.shape[0]:
                c = self.last[q]
                r = c + ti.cast(ti.ceil(slack * c), ti.i32) + slack_min
            else:
                known = 0
            self.count[i] = r
        return known

    @ti.func
    def _row_done(self, i, k, limit, write):
        """After row i's walk (k pairs): its count, and the particle's count for the next build's room; in the
        padded mode (write 2) the total, and -k where the row outgrew its room `limit` (the repair pass, write
        3, moves it and writes k back)."""
        if write != 1:
            self.count[i] = k
        if write == 0 or write == 2:
            q = self.pt.pid[i]
            if 0 <= q < self.last.shape[0]:
                self.last[q] = k
        if write == 2:
            if k > limit:
                self.count[i] = -k
                ti.atomic_add(self.outgrown[None], 1)
            ti.atomic_add(self.total[None], ti.cast(k, ti.i64))

    @ti.func
    def _take(self, jj, ctx: ti.template()):
        """Count pair (i, jj) if closer than sqrt(ctx.r2), storing jj in slot ctx.base + ctx.k on a writing
        pass (write 1: exact; write 2: padded, within the row's room ctx.limit)."""
        d = ctx.xi - self.pt.x[jj]
        if d.dot(d) < ctx.r2:
            if ctx.write != 0 and ctx.k < ctx.limit:
                self.j[ctx.base + ctx.k] = jj
            ctx.k += 1

    @ti.func
    def _row_start(self, i, write):
        """Whether row i is walked in a pass of mode `write` (0: count only; 1: exact; 2: padded; 3: the
        outgrown rows of a padded pass, each moved to the end of the list), its first slot and its room (in
        the padded pass count[i], which holds it until the row's walk)."""
        go = True
        base = 0
        limit = BIG_ROW
        if write == 3:
            go = self.count[i] < 0   # outgrown: -its count
            if go:
                k = -self.count[i]
                base = ti.atomic_add(self.tail[None], k)
                if base + k > self.pair_capacity:
                    ti.atomic_add(self.outgrown[None], 1)   # no room at the end: the build goes exact
                    go = False
                else:
                    self.start[i] = base
        elif write != 0:
            base = self.start[i]
        if write == 2:
            limit = self.count[i]
        return go, base, limit

    @ti.kernel
    def _cells_pass(self, grid: ti.template(), r2: float, write: ti.i32):
        for i in range(self.pt.rows[None]):
            go, base, limit = self._row_start(i, write)
            if go:
                ctx = ti.Struct(xi=self.pt.x[i], r2=r2, write=write, base=base, limit=limit, k=0)
                grid.walk(ctx.xi, i, self._take_near, ctx)
                self._row_done(i, ctx.k, limit, write)

    @ti.func
    def _take_pair(self, i, jj, s, ctx: ti.template()):
        self._take(jj, ctx)

    @ti.func
    def _take_near(self, i, jj, ctx: ti.template()):
        if jj != i:
            self._take(jj, ctx)

    @ti.kernel
    def _filter_pass(self, other: ti.template(), r2: float, write: ti.i32):
        for i in range(self.pt.rows[None]):
            go, base, limit = self._row_start(i, write)
            if go:
                ctx = ti.Struct(xi=self.pt.x[i], r2=r2, write=write, base=base, limit=limit, k=0)
                other.walk(i, self._take_pair, ctx)
                self._row_done(i, ctx.k, limit, write)

    def to_sets(self) -> list[set]:
        """The list as Python sets of original particle ids, keyed by original id (for tests)."""
        n = int(self.pt.rows[None])
        start = self.start.to_numpy()[:n]
        count = self.count.to_numpy()[:n]
        j = self.j.to_numpy()
        pid = self.pt.pid.to_numpy()[:n]
        out = [set() for _ in range(n)]
        for i in range(n):
            out[pid[i]] = set(pid[j[start[i]:start[i] + count[i]]].tolist())
        return out
