"""Spray that leaves the domain over the open top is taken out of the computation and accounted for.

A tank is walled on every side but the top (Scene.tank). A fluid particle thrown higher than Numerics.headroom
times the tank's height above that top (the spray level), or over a wall's rim and beyond the wall's outer face
(outside the tank, where it can only fall further away), is spray: physics, not a fault. The neighbour grid
reaches one cell above the spray level and one spacing past the walls' outer faces, so spray stays inside it
within the step it crosses them (a step moves a particle a fraction of a spacing). It is removed at the start of the next step, before the binning,
and recorded (its generation index, the step and time, its position and velocity as it left). A particle that
leaves the grid any other way went through a wall or the bed (a leak) and still stops the run with
ParticleEscapeError; the run stops with WaterLossError once the water taken out passes Numerics.spray_limit of
its mass (all fluid particles carry the same mass, so that is their count). A mirror plane (Scene.mirror) is no
side: a particle that crosses it is folded back (taisph.mirror) before this check.
"""
import numpy as np
import taichi as ti

from .kinds import Kind


@ti.data_oriented
class Outflow:
    def __init__(self, particles, scene, spray_top: float):
        self.pt = particles
        self.dim = scene.dim
        layers = scene.wall_layers
        tank = scene.tank
        self.top = float(spray_top)               # m, the spray level: above it a particle is spray
        self.rim = float(tank.hi[-1])             # m, the walls' top
        outer_lo = [float(tank.lo[a]) - layers * scene.dx for a in range(scene.dim - 1)]
        outer_hi = [float(tank.hi[a]) + layers * scene.dx for a in range(scene.dim - 1)]
        self.outer_lo = ti.Vector(outer_lo + [0.0])
        self.outer_hi = ti.Vector(outer_hi + [0.0])
        self.plane = 1 if scene.mirror else -1    # the lateral axis whose lo side is a plane of symmetry
        self.flag = ti.field(ti.i32, shape=particles.capacity)

    @ti.kernel
    def _mark(self) -> ti.i32:
        """flag = 1 for spray among the scene's fluid particles; returns their number."""
        n = 0
        for i in range(self.pt.rows[None]):
            f = 0
            if self.pt.kind[i] == Kind.FLUID:
                x = self.pt.x[i]
                if x[self.dim - 1] >= self.top:
                    f = 1
                elif x[self.dim - 1] > self.rim:
                    for a in ti.static(range(self.dim - 1)):
                        if x[a] > self.outer_hi[a]:
                            f = 1
                        if ti.static(a != self.plane):
                            if x[a] < self.outer_lo[a]:
                                f = 1
            self.flag[i] = f
            n += f
        return n

    def take_out(self, order_field, pids=None):
        """Remove this step's spray (or, with `pids`, the particles of those generation indices, as a resumed run
        restores what its run had taken out) from the particle fields: they are moved past the scene's rows,
        which shrink. Needs no mirror ghosts present. Returns the removed particles' pid, x and v (numpy), or None
        if there were none. `order_field` is an i32 field of the particles' capacity used as scratch."""
        pt = self.pt
        rows = int(pt.rows[None])
        if pids is None:
            if int(self._mark()) == 0:
                return None
            gone = self.flag.to_numpy()[:rows].astype(bool)
        else:
            gone = np.isin(pt.pid.to_numpy()[:rows], np.asarray(pids))
            if not gone.any():
                return None
        assert int(pt.n[None]) == rows, "drop the mirror ghosts before taking particles out"
        out = {"pid": pt.pid.to_numpy()[:rows][gone].astype(np.int64),
               "x": pt.x.to_numpy()[:rows][gone].astype(np.float64),
               "v": pt.v.to_numpy()[:rows][gone].astype(np.float64)}
        order = np.arange(pt.capacity, dtype=np.int32)
        order[:rows] = np.concatenate([np.flatnonzero(~gone), np.flatnonzero(gone)])
        order_field.from_numpy(order)
        pt.permute(order_field)
        keep = rows - int(gone.sum())
        pt.rows[None] = keep
        pt.n[None] = keep
        return out
