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
import warnings

import numpy as np
import taichi as ti

from .errors import SprayWarning, WaterLossError
from .geometry import reach_box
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


@ti.data_oriented
class WallReach:
    """Numerics.wall_particles "reachable": the tank's wall sites beyond 2h of the reach box were not made
    (taisph.geometry.reachable_walls), which holds only while every fluid particle below the rim keeps the
    clearance from each walled face. `outside` counts those that do not, at the positions the step is at."""

    def __init__(self, particles, scene, clearance: float):
        self.pt = particles
        self.dim = scene.dim
        self.clearance = float(clearance)
        self.rim = float(scene.tank.hi[-1])
        lo, hi = reach_box(scene, clearance)
        big = 1e30   # the open sides (a mirror plane's, above the rim) as finite numbers for the kernel
        self.lo = ti.Vector([max(float(c), -big) for c in lo])
        self.hi = ti.Vector([min(float(c), big) for c in hi])
        self.worst = ti.field(ti.i32, shape=())

    @ti.kernel
    def outside(self) -> ti.i32:
        """The number of the scene's fluid particles below the rim outside the reach box; `worst` holds the
        largest storage index among them (-1: none)."""
        n = 0
        self.worst[None] = -1
        for i in range(self.pt.n[None]):
            if self.pt.kind[i] == Kind.FLUID:
                x = self.pt.x[i]
                if x[self.dim - 1] < self.rim:
                    out = 0
                    for a in ti.static(range(self.dim)):
                        if x[a] < self.lo[a] or x[a] > self.hi[a]:
                            out = 1
                    if out:
                        n += 1
                        ti.atomic_max(self.worst[None], i)
        return n


class SprayRecord:
    """The spray a run has taken out (`self.out`, set up by the stepper) and the rule that stops it: mixed into
    taisph.stepper.Stepper, whose outflow, grid and numerics it reads."""

    def _take_out_spray(self, step: int, time: float, pids=None) -> int:
        """Take out the spray beyond the open top (taisph.outflow), record it, warn the first time, and stop with
        WaterLossError once more than Numerics.spray_limit of the water has left. Returns how many left now."""
        self._out_new = None
        gone = self.outflow.take_out(self.grid.members, pids)
        if gone is None:
            return 0
        n = len(gone["pid"])
        gone.update(step=np.full(n, step, np.int64), t=np.full(n, time))
        first = len(self.out["pid"]) == 0
        self.out = {key: np.concatenate([self.out[key], gone[key]]) for key in self.out}
        self._out_new = gone
        if pids is not None:   # restored on resume: recorded already
            return n
        total = len(self.out["pid"])
        frac = total / max(self.n_fluid, 1)
        where = dict(particle=int(gone["pid"][0]), position=tuple(round(float(c), 6) for c in gone["x"][0]))
        if first:
            warnings.warn(f"spray left the domain over the open top at step {step}, t = {time:.6g} s "
                          f"(particle {where['particle']} at {where['position']}): it is taken out of the "
                          f"computation and counted (run file /out, steps/out)", SprayWarning, stacklevel=4)
        limit = self.scene.numerics.spray_limit
        if frac > limit:
            raise WaterLossError(f"{total} fluid particles ({100 * frac:.3g} % of the water) have left over the open "
                                 f"top, more than Numerics.spray_limit = {limit:g} of it (raise the tank's walls or "
                                 f"Numerics.headroom, or the limit if that loss is acceptable)",
                                 step=step, time=time, out=total, **where)
        return n

    def out_summary(self) -> dict:
        """Spray taken out so far: {"out": particles, "out_fraction": of the water's mass}."""
        n = len(self.out["pid"])
        return {"out": n, "out_fraction": n / max(self.n_fluid, 1)}
