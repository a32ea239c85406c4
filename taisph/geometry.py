"""Particle generation (numpy): turn a `Scene` into particle positions, kinds and reference densities.

Fluid, tank walls and the paddle sit on one cubic lattice of spacing dx anchored at the tank interior's lower
corner (site centres at lo + (i + 1/2) dx). Wall layers on the far faces are anchored to those faces, so a tank
whose size is no multiple of dx still has walls flush with its faces. A `SolidBox` sits on its own lattice,
anchored at its own corner with round(size / dx) sites per axis, so its faces are where the scene puts them
(a plate 0.3H = 0.0375 m above still water keeps that clearance at dx = 5 cm); tank-lattice sites nearer than
dx/2 to a solid are left empty, and a solid's open-space density and faces come from its own lattice extended
into the open space around it. Every particle has the same mass
m = rho0 / sum_j W_j (a full lattice then has density rho0 exactly).

Wall particles get two reference densities: rho_open, the density that the open space around them would give
if it were full of water at rest on the lattice, and rho_ref = rho_open + the density of the walls themselves.
A wall whose fluid-only density falls below free_surface_ratio * rho_open (a dry or half-wet wall) is Dirichlet
p = 0 like the free surface it meets; with wall_rows="fluid" (Sec. 2.4 of Zheng et al. 2014) walls are
instead compared with rho_ref like fluid particles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import CapacityError
from .kernels import SUPPORT, lattice_kernel_sum, lattice_offsets, w_np
from .kinds import Kind
from .scene import LATTICE_TOL, Scene


@dataclass
class ParticleData:
    x: np.ndarray        # (n, dim) m
    kind: np.ndarray     # (n,) int8 Kind
    rho_ref: np.ndarray  # (n,) kg/m^3, reference density of Eq. (11)
    rho_open: np.ndarray  # (n,) kg/m^3, walls: density from the open space around them, were it full of water
    mass: float          # kg (per m in 2D), the same for every particle
    volume: float        # m^dim, mass / rho0
    face: np.ndarray | None = None  # (n, dim) m, walls: offset to the wall face along its normal (zero for fluid)
    left_out: np.ndarray | None = None  # (k, dim) m, tank wall sites not made: beyond 2h of where fluid may be

    def __post_init__(self):
        if self.face is None:
            self.face = np.zeros_like(self.x, dtype=np.float64)
        if self.left_out is None:
            self.left_out = np.zeros((0, self.x.shape[1]))

    @property
    def walls_left_out(self) -> int:
        """The tank wall sites not made (Numerics.wall_particles "reachable")."""
        return len(self.left_out)

    @property
    def n(self) -> int:
        return len(self.kind)

    @property
    def n_fluid(self) -> int:
        return int(np.count_nonzero(self.kind == Kind.FLUID))


def _axis_sites(lo: float, hi: float, dx: float, layers_lo: int, layers_hi: int):
    """Site centres along one axis and a mask of those inside [lo, hi]."""
    n_in = int(math.floor((hi - lo) / dx + LATTICE_TOL))
    inner = lo + (np.arange(n_in) + 0.5) * dx
    below = lo - (np.arange(layers_lo)[::-1] + 0.5) * dx
    above = hi + (np.arange(layers_hi) + 0.5) * dx
    coords = np.concatenate([below, inner, above])
    inside = np.concatenate([np.zeros(layers_lo, bool), np.ones(n_in, bool), np.zeros(layers_hi, bool)])
    return coords, inside


def in_box(x: np.ndarray, lo, hi, tol: float) -> np.ndarray:
    return np.all((x >= np.asarray(lo) - tol) & (x <= np.asarray(hi) + tol), axis=1)


def estimate_particle_count(scene: Scene) -> int:
    """Particle count from sizes alone (before generating anything), for the capacity guard."""
    dx, layers = scene.dx, scene.wall_layers
    outer = [s / dx + 2 * layers for s in scene.tank.size[:-1]] + [scene.tank.size[-1] / dx + layers]
    return int(np.prod(outer))


def kernel_sums(targets: np.ndarray, sources: np.ndarray, h: float, dim: int, mode: str = "sum") -> np.ndarray:
    """sum_j W(|x_i - x_j|) over sources within 2h of each target (numpy cell hashing, exact); mode "moment":
    the first moment sum_j W(|x_i - x_j|) (x_j - x_i), shape (n, dim); "nearest": the distance to the nearest
    source (inf beyond 2h)."""
    moment, nearest = mode == "moment", mode == "nearest"
    empty = np.zeros((len(targets), dim)) if moment else np.full(len(targets), np.inf if nearest else 0.0)
    if len(targets) == 0 or len(sources) == 0:
        return empty
    cell = SUPPORT * h
    lo = np.minimum(targets.min(0), sources.min(0)) - cell
    ns = np.floor((sources - lo) / cell).astype(np.int64)
    nt = np.floor((targets - lo) / cell).astype(np.int64)
    dims = np.maximum(ns.max(0), nt.max(0)) + 2
    strides = np.cumprod(np.concatenate([[1], dims[:-1]]))
    skey = ns @ strides
    order = np.argsort(skey, kind="stable")
    skey, src = skey[order], sources[order]
    out = empty
    offsets = np.stack(np.meshgrid(*[[-1, 0, 1]] * dim, indexing="ij"), -1).reshape(-1, dim)
    for off in offsets:
        key = (nt + off) @ strides
        start = np.searchsorted(skey, key, "left")
        stop = np.searchsorted(skey, key, "right")
        k = 0
        while True:
            idx = start + k
            live = idx < stop
            if not live.any():
                break
            t = np.nonzero(live)[0]
            d = src[idx[t]] - targets[t]
            r = np.linalg.norm(d, axis=1)
            if nearest:
                out[t] = np.minimum(out[t], np.where(r <= cell, r, np.inf))
            elif moment:
                out[t] += w_np(r, h, dim)[:, None] * d
            else:
                out[t] += w_np(r, h, dim)
            k += 1
    return out


def build_particles(scene: Scene) -> ParticleData:
    """Generate the particles of a scene. Raises CapacityError before allocating too much."""
    if scene.mirror:
        return _mirrored_half(scene)
    dim, dx, h = scene.dim, scene.dx, scene.h
    est = estimate_particle_count(scene)
    if est > scene.numerics.max_particles:
        raise CapacityError(f"the scene needs about {est:,} particles, above max_particles = "
                            f"{scene.numerics.max_particles:,}: use a coarser dx or raise Numerics.max_particles")
    grid, interior, in_fluid, is_wall, open_space = _lattice_sites(scene)
    x_fluid, x_wall = grid[in_fluid], grid[is_wall]
    if len(x_fluid) == 0:
        raise ValueError(f"no fluid particle fits on the lattice at dx = {dx:g} m: refine dx")
    rho0 = scene.material.rho0
    mass = rho0 / lattice_kernel_sum(dim, dx, h)
    near = _open_near_walls(scene, grid, open_space) if len(x_wall) else open_space.copy()
    rho_open_wall = mass * kernel_sums(x_wall, grid[near], h, dim)
    rho_wall = mass * kernel_sums(x_wall, x_wall, h, dim) + rho_open_wall
    # Wall faces for the no-penetration constraint. A paddle sweeps the space it starts in, so static walls see
    # the paddle's sites as open (the bed under its stroke must hold water off once the paddle has moved back);
    # the paddle's own particles see it as solid.
    face_wall = _wall_faces(x_wall, grid[near], h, dim, dx)
    kind_wall = np.full(len(x_wall), Kind.WALL, np.int8)
    if scene.wave_maker is not None:
        pad = scene.paddle_box()
        in_pad = in_box(grid, pad.lo, pad.hi, 1e-9 * dx) & interior
        paddle = in_pad[is_wall]
        kind_wall[paddle] = Kind.MOVING_WALL
        face_wall[~paddle] = _wall_faces(x_wall[~paddle], grid[near | in_pad], h, dim, dx)
    x_wall, rho_wall, rho_open_wall, face_wall, kind_wall = _with_solids(scene, mass, x_wall, rho_wall,
                                                                         rho_open_wall, face_wall, kind_wall)
    # Numerics.wall_particles "reachable": the tank's wall sites no fluid can come within 2h of are not made;
    # the densities above were summed over every site, so the walls kept have the values of a full lattice
    made = reachable_walls(scene, x_wall, kind_wall)
    left_out = x_wall[~made]
    x_wall, rho_wall, rho_open_wall = x_wall[made], rho_wall[made], rho_open_wall[made]
    face_wall, kind_wall = face_wall[made], kind_wall[made]
    x = np.concatenate([x_fluid, x_wall])
    kind = np.concatenate([np.full(len(x_fluid), Kind.FLUID, np.int8), kind_wall])
    rho_ref = np.concatenate([np.full(len(x_fluid), rho0), rho_wall])
    rho_open = np.concatenate([np.full(len(x_fluid), rho0), rho_open_wall])
    if len(x) > scene.numerics.max_particles:
        raise CapacityError(f"the scene has {len(x):,} particles, above max_particles = "
                            f"{scene.numerics.max_particles:,}: use a coarser dx or raise Numerics.max_particles")
    face = np.concatenate([np.zeros_like(x_fluid, dtype=np.float64), face_wall])
    return ParticleData(x=x, kind=kind, rho_ref=rho_ref, rho_open=rho_open, mass=mass, volume=mass / rho0,
                        face=face, left_out=left_out)


# the clearance from the walled faces that "reachable" walls are made for, as a fraction of the contact margin
REACH_FRACTION = 0.25
# a site at 2h (1 - REACH_TOL) or more from the reach box counts as beyond the support: W there is below 1e-27
# of its peak, under any round-off, and the lattice's 2.5 dx + 0.1 dx = 2h computes a hair either side of it
REACH_TOL = 1e-9


def reach_clearance(scene: Scene) -> float | None:
    """Numerics.wall_particles "reachable": the clearance (m) that fluid keeps from every walled face of the
    tank below its rim, a quarter of the contact rule's margin (the rule holds centres at wall_contact dx, r*
    comes nearer; docs/stability.md, the creep into the walls; the run checks this clearance at r^n and r*:
    taisph.outflow.WallReach). With the default margin 0.4 dx and h = 1.3 dx it is 0.1 dx, where the
    third layer (2.5 dx under the face) is 2h from the nearest fluid. None for "all": every layer is made."""
    num = scene.numerics
    if num.wall_particles != "reachable":
        return None
    return REACH_FRACTION * num.wall_contact * scene.dx


def reach_box(scene: Scene, clearance: float):
    """(lo, hi) of the region fluid may be in below the rim: the tank's interior less `clearance` from each
    walled face (the bed and the lateral sides; a mirror plane, Scene.mirror, is no wall: fluid meets it at no
    clearance, and -inf there); hi[-1] is inf (above the rim fluid may be anywhere, spray)."""
    tank, dim = scene.tank, scene.dim
    lo = np.array([tank.lo[a] + clearance for a in range(dim)], float)
    hi = np.array([tank.hi[a] - clearance for a in range(dim - 1)] + [np.inf], float)
    if scene.mirror:
        lo[1] = -np.inf
    return lo, hi


def reachable_walls(scene: Scene, x_wall: np.ndarray, kind_wall: np.ndarray) -> np.ndarray:
    """True for the wall particles to make: every solid's, the paddle's and a slope's (Kind.PLATE, MOVING_WALL,
    and WALL sites inside the tank), and the tank's wall sites within 2h of where fluid may be, which is the
    reach box (reach_box) below the rim and anywhere above it. A site farther than 2h from both has W = 0 and
    grad W = 0 with every fluid particle that keeps that clearance: it enters no fluid row's sum, and no
    wall row's either, for a wall row sums over fluid and wet walls only, and such a site is never wet (its
    fluid-only density is zero). So leaving it out changes no sum but their order (REACH_TOL). All True for "all"."""
    clearance = reach_clearance(scene)
    if clearance is None or len(x_wall) == 0:
        return np.ones(len(x_wall), bool)
    lo, hi = reach_box(scene, clearance)
    excess = np.maximum(np.maximum(lo - x_wall, x_wall - hi), 0.0)   # per axis, 0 inside the box
    to_box = np.linalg.norm(excess, axis=1)
    to_spray = np.maximum(scene.tank.hi[-1] - x_wall[:, -1], 0.0)    # above the rim
    far = np.minimum(to_box, to_spray) >= SUPPORT * scene.h * (1.0 - REACH_TOL)
    return ~(far & (kind_wall == Kind.WALL))


def _lattice_sites(scene: Scene):
    """The tank's lattice (walls included) and its masks: interior, fluid, wall and open space (neither a solid
    nor shadowed by a solid's own lattice)."""
    dim, dx = scene.dim, scene.dx
    layers = scene.wall_layers
    tank = scene.tank
    axes, inside = [], []
    for a in range(dim):
        top = a == dim - 1
        c, m = _axis_sites(tank.lo[a], tank.hi[a], dx, layers, 0 if top else layers)
        axes.append(c)
        inside.append(m)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
    interior = np.stack(np.meshgrid(*inside, indexing="ij"), -1).reshape(-1, dim).all(axis=1)
    tol = 1e-9 * dx
    in_solid = np.zeros(len(grid), bool)
    if scene.wave_maker is not None:
        pad = scene.paddle_box()
        in_solid |= in_box(grid, pad.lo, pad.hi, tol)
    in_solid &= interior
    # tank-lattice sites a solid's own lattice takes, or nearer than dx/2 to it: neither fluid, wall nor open
    shadowed = np.zeros(len(grid), bool)
    for s in scene.solids:
        shadowed |= in_box(grid, s.lo, s.hi, 0.5 * dx - tol)
    buried = np.zeros(len(grid), bool)  # sites deep inside a slope: neither wall nor fluid
    if scene.slope is not None:
        above_bed = grid[:, -1] - tank.lo[-1]
        surface = scene.slope.height(grid[:, 0])
        in_solid |= interior & (above_bed < surface)
        # wall layers `layers` dx thick normal to the plane; the tank's own bed under the slope included
        buried = above_bed < surface - layers * dx * math.sqrt(1.0 + scene.slope.gradient ** 2)
    buried |= shadowed
    in_fluid = np.zeros(len(grid), bool)
    for b in scene.fluid:
        in_fluid |= in_box(grid, b.lo, b.hi, tol)
    in_fluid &= interior & ~in_solid & ~shadowed
    is_wall = (~interior | in_solid) & ~buried
    open_space = interior & ~in_solid & ~shadowed
    return grid, interior, in_fluid, is_wall, open_space


def _open_near_walls(scene: Scene, grid, open_space):
    """The open sites within 2h of a wall face, a solid, the paddle or the slope: all the wall density needs."""
    dim, h, tank = scene.dim, scene.h, scene.tank
    near = open_space.copy()
    far_from_faces = np.ones(len(grid), bool)
    for a in range(dim):
        far_from_faces &= (grid[:, a] > tank.lo[a] + SUPPORT * h) & \
                          ((a == dim - 1) | (grid[:, a] < tank.hi[a] - SUPPORT * h))
    boxes = list(scene.solids) + ([scene.paddle_box()] if scene.wave_maker is not None else [])
    for s in boxes:
        far_from_faces &= ~in_box(grid, np.asarray(s.lo) - SUPPORT * h, np.asarray(s.hi) + SUPPORT * h, 0)
    if scene.slope is not None:
        far_from_faces &= grid[:, -1] - tank.lo[-1] > scene.slope.height(grid[:, 0] + SUPPORT * h) + SUPPORT * h
    near &= ~far_from_faces
    return near


def _with_solids(scene: Scene, mass: float, x_wall, rho_wall, rho_open_wall, face_wall, kind_wall):
    """The tank's walls with every solid's own particles appended (Kind.PLATE), each side's densities counting
    the other: the tank walls see the solids as walls, not as open space."""
    h, dim = scene.h, scene.dim
    solid_parts = [_solid_particles(scene, k, mass) for k in range(len(scene.solids))]
    if solid_parts:
        # the tank walls' own densities and faces see the solids as walls, not as open space
        x_solid = np.concatenate([p[0] for p in solid_parts])
        rho_wall += mass * kernel_sums(x_wall, x_solid, h, dim)
        for x_s, rho_s, _, _ in solid_parts:
            rho_s += mass * (kernel_sums(x_s, x_wall, h, dim) + kernel_sums(x_s, x_solid, h, dim))
        x_wall = np.concatenate([x_wall, x_solid])
        rho_wall = np.concatenate([rho_wall] + [p[1] for p in solid_parts])
        rho_open_wall = np.concatenate([rho_open_wall] + [p[2] for p in solid_parts])
        face_wall = np.concatenate([face_wall] + [p[3] for p in solid_parts])
        kind_wall = np.concatenate([kind_wall, np.full(len(x_solid), Kind.PLATE, np.int8)])
    return x_wall, rho_wall, rho_open_wall, face_wall, kind_wall


def _mirrored_half(scene: Scene) -> ParticleData:
    """Scene.mirror: generate the whole scene, the half and its reflection across y = tank.lo[1] (each box and its
    mirror image on their own lattices, so the two halves match site for site), and keep the particles on the
    scene's side. Wall densities, faces and kinds near the plane are then those of the whole scene; the other
    side is made of mirror ghosts during the run (taisph.mirror)."""
    from dataclasses import replace

    level = scene.tank.lo[1]

    def mirrored(b):
        lo, hi = list(b.lo), list(b.hi)
        lo[1], hi[1] = 2 * level - b.hi[1], 2 * level - b.lo[1]
        return replace(b, lo=tuple(lo), hi=tuple(hi))

    t = scene.tank
    tank = replace(t, lo=(t.lo[0], 2 * level - t.hi[1]) + tuple(t.lo[2:]))
    whole = replace(scene, tank=tank, fluid=tuple(scene.fluid) + tuple(mirrored(b) for b in scene.fluid),
                    solids=tuple(scene.solids) + tuple(mirrored(b) for b in scene.solids), probes=(), gauges=(),
                    fronts=(), sensors=(), forces=(), mirror=False,
                    numerics=replace(scene.numerics, max_particles=2 * scene.numerics.max_particles))
    data = build_particles(whole)
    keep = data.x[:, 1] > level
    if keep.sum() > scene.numerics.max_particles:
        raise CapacityError(f"the scene has {int(keep.sum()):,} particles, above max_particles = "
                            f"{scene.numerics.max_particles:,}: use a coarser dx or raise Numerics.max_particles")
    return ParticleData(x=data.x[keep], kind=data.kind[keep], rho_ref=data.rho_ref[keep],
                        rho_open=data.rho_open[keep], mass=data.mass, volume=data.volume, face=data.face[keep],
                        left_out=data.left_out[data.left_out[:, 1] > level])


def solid_spacing(lo, hi, dx):
    """A solid's own lattice: (sites, spacing) per axis, round(size/dx) sites of size / sites each."""
    n = [max(1, int(round((hi[a] - lo[a]) / dx))) for a in range(len(lo))]
    return n, [(hi[a] - lo[a]) / n[a] for a in range(len(lo))]


def _solid_sites(lo, hi, dx, extra: int = 0):
    """Sites of a solid's own lattice (solid_spacing, anchored at lo), and of that lattice extended by `extra`
    sites beyond each face; returns (sites, inside-the-box mask)."""
    axes, inside = [], []
    sites, spacing = solid_spacing(lo, hi, dx)
    for a in range(len(lo)):
        n, s = sites[a], spacing[a]
        k = np.arange(-extra, n + extra)
        axes.append(lo[a] + (k + 0.5) * s)
        inside.append((k >= 0) & (k < n))
    sites = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(lo))
    mask = np.stack(np.meshgrid(*inside, indexing="ij"), -1).reshape(-1, len(lo)).all(axis=1)
    return sites, mask


def _solid_particles(scene: Scene, k: int, mass: float):
    """Particles of solids[k] on its own lattice: (x, rho from the open space only, rho_open, face). Its open
    space is its lattice extended 2h + dx beyond its faces, inside the tank interior and outside other solids
    (a plate against a symmetry wall has no open space beyond that wall)."""
    dim, dx, h = scene.dim, scene.dx, scene.h
    box = scene.solids[k]
    sites, inside = _solid_sites(box.lo, box.hi, dx, extra=int(math.ceil(SUPPORT * h / dx)) + 1)
    tol = 1e-9 * dx
    t = scene.tank
    ok = ~inside & in_box(sites, t.lo, t.hi, -tol)
    for m, other in enumerate(scene.solids):
        if m != k:
            ok &= ~in_box(sites, other.lo, other.hi, 0.5 * dx - tol)
    if scene.wave_maker is not None:
        pad = scene.paddle_box()
        ok &= ~in_box(sites, pad.lo, pad.hi, 0.5 * dx - tol)
    x_s, x_open = sites[inside], sites[ok]
    rho_open = mass * kernel_sums(x_s, x_open, h, dim)
    return x_s, rho_open.copy(), rho_open, _wall_faces(x_s, x_open, h, dim, dx)


def _wall_faces(x_wall, x_open, h, dim, dx):
    """The face offset of each wall particle for the no-penetration constraint: the unit normal towards the open
    space around it (diagonal at a corner) times its depth behind the face (nearest open site - dx/2). Zero for a
    particle with no open site within 2h, or with open space on opposite sides (the middle layer of a paddle or
    plate 3 layers thick), whose moment cancels to round-off and would give a normal pointing anywhere."""
    if len(x_wall) == 0:
        return np.zeros((0, dim))
    m1 = kernel_sums(x_wall, x_open, h, dim, mode="moment")
    nrm = np.linalg.norm(m1, axis=1, keepdims=True)
    has_face = nrm > 1e-6 * nrm.max()
    n_wall = np.where(has_face, m1 / np.where(has_face, nrm, 1.0), 0.0)
    depth = np.maximum(kernel_sums(x_wall, x_open, h, dim, mode="nearest") - 0.5 * dx, 0.5 * dx)
    ok = np.isfinite(depth)[:, None] & has_face
    return np.where(ok, n_wall * np.where(np.isfinite(depth), depth, 0.0)[:, None], 0.0)


def neighbours_per_particle(dim: int, dx: float, radius: float) -> int:
    """Lattice sites within `radius` (excluding the centre): the neighbour count of an interior particle."""
    return len(lattice_offsets(dim, dx, radius)) - 1
