"""Water cut off from the air, mixed into taisph.pressure.PressureSolver: the connected components of the PPE's
graph (the unknowns, joined where c_ij > 0) that reach no Dirichlet particle, where A is singular; found from
the structure alone before any CG iteration, and anchored (Numerics.isolated_water = "anchor") or reported."""

from dataclasses import dataclass

import taichi as ti

from .kinds import Kind

@dataclass
class Isolation:
    """Water cut off from every Dirichlet (p = 0) particle, found from the PPE's graph before the solve."""
    unknowns: int = 0           # unknowns in cut-off components
    bodies: int = 0             # cut-off components
    particle: int = -1          # storage index of one cut-off particle (the first body's anchor), -1 if none
    anchored: int = 0           # particles set to p = 0 (isolated_water = "anchor")
    sweeps: int = 0             # label-propagation passes the detection took


class CutOffWater:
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
