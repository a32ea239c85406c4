"""The parts of a scene's step, built once: particles, the mirror, the cell grid and pair lists, the operators,
stabilisers, pressure solver and integrator, the samplers, and the run's counters. Mixed into
taisph.stepper.Stepper, which advances them."""
from __future__ import annotations

import math

import numpy as np
import taichi as ti

from .backend import ensure_init, release_free_memory
from .geometry import build_particles, neighbours_per_particle, reach_clearance
from .grid import CellGrid, PairList
from .integrator import Integrator
from .kernels import SUPPORT
from .kinds import Kind
from .mirror import Mirror, ghost_count
from .operators import Operators
from .outflow import Outflow, WallReach
from .particles import Particles
from .pressure import PressureSolver
from .probes import ForceSampler, LineSampler, ProbeSampler
from .scene import Scene
from .stabilisers import Stabilisers

PAIR_MARGIN = 1.3  # pair capacity over the lattice neighbour count (room for compression and disorder)


class _NoMirror:
    """Stands in for taisph.mirror.Mirror in a scene without a symmetry plane: every call does nothing."""

    @staticmethod
    def drop():
        return 0

    @staticmethod
    def sync(*names):
        pass


def water_height(data, dx: float) -> float:
    """The water's initial vertical extent + dx (m; 0 without water): the depth scale of the speed limit and of
    the pressure solve's stop rule."""
    fluid_z = data.x[data.kind == Kind.FLUID, -1]
    return float(np.ptp(fluid_z) + dx) if fluid_z.size else 0.0


class StepParts:
    """A scene's particles, grid, operators, solvers and samplers (built in this order), and the run's counters."""

    def __init__(self, scene: Scene):
        self.backend = ensure_init()
        self.scene = scene
        num = scene.numerics
        self.h = scene.h
        self.skin = num.skin_factor * self.h
        self.r_list = SUPPORT * self.h + self.skin
        data = build_particles(scene)
        self.data = data
        self.n = data.n
        self.water_height = water_height(data, scene.dx)   # the speed limit's and the stop rule's depth scale
        self.gravity = tuple([0.0] * (scene.dim - 1) + [-scene.material.g])
        self._make_particles_and_grid(data)
        pair_cap = self._make_pair_lists()
        self._make_solvers(data, pair_cap)
        self._make_samplers(data)
        self._start_counters(data)
        release_free_memory()  # the set-up's numpy temporaries and the compile garbage of the sizing kernels

    def _make_particles_and_grid(self, data):
        """The particle fields (with room for the mirror's ghosts), the mirror, the cell grid (with the
        headroom above the open top) and the spray's outflow."""
        scene = self.scene
        num, dim, dx = scene.numerics, scene.dim, scene.dx
        capacity = self.n
        if scene.mirror:  # room for the mirror ghosts: those of the first step times Numerics.mirror_room
            first = ghost_count(data.x, scene.tank.lo[1], self.r_list)
            capacity += math.ceil(num.mirror_room * first) + 64
        self.particles = pt = Particles(dim, capacity, previous_pressure=num.pressure_guess == "extrapolated",
                                        mirror=scene.mirror)
        pt.load(data)
        layers = scene.wall_layers
        lo = np.asarray(scene.tank.lo) - (layers + 1) * dx
        self.mirror = None
        if scene.mirror:
            lo[1] = min(lo[1], scene.tank.lo[1] - self.r_list - dx)   # the ghosts' side of the plane
            self.mirror = Mirror(pt, scene.tank.lo[1], self.r_list, serial=self.backend.arch == "cpu",
                                 room=num.mirror_room)
        self.ghosts = self.mirror or _NoMirror   # what the stages drop, make and sync: the mirror or a stand-in
        hi = np.asarray(scene.tank.hi) + (layers + 1) * dx
        # headroom above the open top: spray above it is taken out (taisph.outflow) at a step's start; the grid
        # reaches one cell higher, so spray that crosses that level within a step (its r*, binned again when it
        # moved more than half the skin) is still inside the grid until the next step takes it out
        spray_top = scene.tank.hi[-1] + num.headroom * scene.tank.size[-1]
        hi[-1] = spray_top + self.r_list
        self.grid = CellGrid(pt, lo, hi, self.r_list)
        self.outflow = Outflow(pt, scene, spray_top)
        # Numerics.wall_particles "reachable": the clearance the walls were made for, checked every step
        clearance = reach_clearance(scene)
        self.reach = None if clearance is None else WallReach(pt, scene, clearance)
        self.n_fluid = int(data.n_fluid)
        # spray taken out (taisph.outflow): generation index, step, time, position and velocity as it left
        self.out = {"pid": np.zeros(0, np.int64), "step": np.zeros(0, np.int64), "t": np.zeros(0),
                    "x": np.zeros((0, dim)), "v": np.zeros((0, dim))}
        self._out_new: dict | None = None  # this step's, for the run file

    def _make_pair_lists(self) -> int:
        """The pair list within 2h and the candidates within 2h + skin (with "direct", one list); returns the
        pair list's capacity."""
        pt, num = self.particles, self.scene.numerics
        self.direct = num.neighbour_list == "direct"
        # the list the operators use at r^n is walked from the cells within this: the candidates' 2h + skin, or
        # with "direct" the pairs' own 2h (one list serves both)
        self.r_near = SUPPORT * self.h if self.direct else self.r_list
        cand_cap, pair_cap = self._pair_capacities()
        self.pairs = PairList(pt, pair_cap, self.grid.scan, "pair")
        self.candidates = self.pairs if self.direct else PairList(pt, cand_cap, self.grid.scan, "candidate")
        return pair_cap

    def _make_solvers(self, data, pair_cap: int):
        """The operators, stabilisers, pressure solver and integrator, with their scratch."""
        scene, pt = self.scene, self.particles
        num, dim = scene.numerics, scene.dim
        self.ops = Operators(pt, h=self.h, mass=data.mass, nu=scene.material.nu, nu_artificial=scene.nu_artificial,
                             rho0=scene.material.rho0, kernel=num.kernel, pressure=num.pressure)
        self.stab = Stabilisers(self.ops)
        self.ppe = PressureSolver(pt, pair_cap, h=self.h, mass=data.mass, dx=scene.dx, rho0=scene.material.rho0,
                                  gravity=self.gravity, divergence_threshold=scene.divergence_threshold,
                                  kernel=num.kernel, pressure=num.pressure, surface=num.surface, walls=num.walls,
                                  time_step=num.time_step, grid=self.grid, water_height=self.water_height)
        # scratch of the particle contact rule (its Jacobi pass), allocated only where the rule is on
        self.contact_du = ti.Vector.field(dim, float, shape=pt.capacity) if num.particle_contact > 0 else None
        self.integ = Integrator(pt, self.gravity, num.time_step)
        # source "projection": the density correction's displacement (PressureSolver.density_rhs)
        self.dr = ti.Vector.field(dim, float, shape=pt.capacity) if num.source == "projection" else None

    def _make_samplers(self, data):
        """Probes, sensors and force gauges, wave gauges and fronts."""
        scene, pt = self.scene, self.particles
        # sensors and forces are read where the formulation holds the density at rho0 (_sample_walls): at r*
        # with the summation density (density source), at r^{n+1} with m / rho0 (projection)
        self.walls_after_corrector = self.dr is not None
        self.probes = ProbeSampler(pt, self.grid, scene.probes, h=self.h, gravity=self.gravity, mass=data.mass)
        self.forces = ForceSampler(pt, scene, data, h=self.h, mass=data.mass, rho0=scene.material.rho0,
                                   reference_volume=self.walls_after_corrector)
        self.gauges = LineSampler(pt, scene)

    def _start_counters(self, data):
        """The time, the step count and what the guards and the next step read."""
        scene = self.scene
        num, dx = scene.numerics, scene.dx
        self.corrected = num.kernel_gradient == "corrected"
        self.motion = None
        if scene.wave_maker is not None:
            self.motion = scene.wave_maker.motion(scene.still_water_depth, scene.material.g)
        self.t = 0.0
        self.step_count = 0
        self.resumed_snapshot_every: float | None = None  # the interval of the run file resumed from
        self._u_max = 0.0
        # Numerics.speed_limit in m/s: multiples of sqrt(g D), D the water's initial height (+ dx)
        d = self.water_height
        self.speed_cap = num.speed_limit * math.sqrt(scene.material.g * d) if num.speed_limit > 0 and d else math.inf
        self._dt_last = 0.0  # the last step's dt: 0 until a step has been solved (no p^{n-1} to extrapolate from)
        self.samples = {"probes": np.zeros(0), "wet": np.zeros(0), "gauges": np.zeros(0), "forces": np.zeros(0)}
        self.last_stats: dict = {}
        self._first_step = True

    def _pair_capacities(self) -> tuple[int, int]:
        """Entries to preallocate for the candidate list (within 2h + skin) and the pair list (within 2h):
        Numerics.max_neighbours per particle when given; else pair_room times the pairs of the particles as
        they start (binned once here); a mirrored scene, whose ghosts' pairs do not exist before the first
        step, from the lattice count of a full support times PAIR_MARGIN."""
        num, n = self.scene.numerics, self.n
        if num.max_neighbours is not None:
            return n * num.max_neighbours, n * num.max_neighbours
        radii = (self.r_near, SUPPORT * self.h)
        if self.scene.mirror:
            dim, dx = self.scene.dim, self.scene.dx
            return tuple(n * (math.ceil(PAIR_MARGIN * neighbours_per_particle(dim, dx, r)) + 4) for r in radii)
        self.grid.bin()
        pairs = self.grid.count_pairs(radii[1])
        cand = pairs if self.direct else self.grid.count_pairs(radii[0])   # "direct" allocates no candidate list
        return tuple(math.ceil(num.pair_room * c) + 64 for c in (cand, pairs))
