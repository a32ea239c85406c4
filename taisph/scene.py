"""Scene description: frozen dataclasses in SI units, validated on construction, serialisable to JSON.

Pure Python, no Taichi: a scene is data that a run file carries, so every result says what made it.
The vertical axis is the last one (y in 2D, z in 3D); gravity acts along its negative direction.
"""
from __future__ import annotations

import contextvars
import json
import math
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from .methods import REGISTRY, choices as method_choices, departures_table as _departures_table
from .presets import CUSTOM as CUSTOM_PRESET, DEFAULT_PRESET, preset as _preset
from .version import __version__
from .waves import LinearWave, PistonMotion, SeriesMotion

# Scene.from_dict(check_lattice=False) reads run files written before the whole-dx rule existed
_CHECK_LATTICE = contextvars.ContextVar("taisph_check_lattice", default=True)

# The lattice along a side holds floor(side / dx + LATTICE_TOL) sites (geometry._axis_sites): a side within this
# many spacings of a whole number is whole.
LATTICE_TOL = 1e-9


def whole_spacings(length: float, step: float) -> int | None:
    """length / step when that is a whole number to the lattice's tolerance, else None."""
    n = length / step
    k = round(n)
    return k if abs(n - k) <= LATTICE_TOL else None

# the kernel gradients with what each is (Numerics.kernel_gradient; taisph.methods): the paper's "standard" and
# "corrected" ISPH variants
VARIANTS = {m.name: f"{m.summary} ({m.cites})" for m in REGISTRY["kernel_gradient"].entries}

# Old names of Numerics fields, still accepted by Numerics(...), Numerics.from_preset, the scenes' keywords and in
# run files (the one alias table): old name -> field
NUMERICS_ALIASES = {"variant": "kernel_gradient"}


def resolve_aliases(kw: dict) -> dict:
    """`kw` with every old field name (NUMERICS_ALIASES) replaced by its field; both given and different is an
    error that names them."""
    kw = dict(kw)
    for old, new in NUMERICS_ALIASES.items():
        if old in kw:
            value = kw.pop(old)
            if new in kw and kw[new] != value:
                raise ValueError(f"Numerics got {old}={value!r} and {new}={kw[new]!r}: {old} is the old name of "
                                 f"{new}; give one")
            kw[new] = value
    return kw


def _version() -> str:
    return __version__


def _vec(name: str, value, dim: int | None = None) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except TypeError:
        raise ValueError(f"{name}={value!r} must be a sequence of numbers (metres)") from None
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name}={value!r} has a non-finite entry")
    if dim is not None and len(out) != dim:
        raise ValueError(f"{name}={value!r} has {len(out)} components, the scene is {dim}D")
    return out


CHOICES = method_choices()   # every method choice of Numerics and the names it accepts (taisph.methods)

# free_surface="divergence": div r below this marks the free surface (Lee et al. 2008: 1.5 in 2D, 2.4 in 3D;
# div r = dim in the bulk)
DIVERGENCE_THRESHOLD = {2: 1.5, 3: 2.4}


@dataclass(frozen=True)
class Box:
    """An axis-aligned box [lo, hi] (m)."""

    lo: tuple[float, ...]  # m
    hi: tuple[float, ...]  # m

    def __post_init__(self):
        lo, hi = _vec(f"{type(self).__name__}.lo", self.lo), _vec(f"{type(self).__name__}.hi", self.hi)
        if len(lo) != len(hi) or len(lo) not in (2, 3):
            raise ValueError(f"{type(self).__name__}: lo={lo} and hi={hi} must both have 2 or 3 components")
        for a, (l, h) in enumerate(zip(lo, hi)):
            if not h > l:
                raise ValueError(f"{type(self).__name__}: size along axis {a} is {h - l:g} m; "
                                 f"hi must be greater than lo (got lo={lo}, hi={hi})")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def dim(self) -> int:
        return len(self.lo)

    @property
    def size(self) -> tuple[float, ...]:
        return tuple(h - l for l, h in zip(self.lo, self.hi))

    def contains_box(self, other: "Box", tol: float = 0.0) -> bool:
        return all(ol >= sl - tol and oh <= sh + tol
                   for sl, sh, ol, oh in zip(self.lo, self.hi, other.lo, other.hi))

    def overlaps(self, other: "Box", tol: float = 0.0) -> bool:
        return all(ol < sh - tol and oh > sl + tol
                   for sl, sh, ol, oh in zip(self.lo, self.hi, other.lo, other.hi))

    def contains_point(self, p, tol: float = 0.0) -> bool:
        return all(l - tol <= x <= h + tol for l, h, x in zip(self.lo, self.hi, p))


@dataclass(frozen=True)
class Tank(Box):
    """A tank whose interior is [lo, hi] (m), walled by layers of fixed wall particles on every side but the top.

    ``wall_layers`` None gives as many layers as the kernel support needs (ceil(2h/dx)).
    """

    wall_layers: int | None = None

    def __post_init__(self):
        super().__post_init__()
        if self.wall_layers is not None and (int(self.wall_layers) != self.wall_layers or self.wall_layers < 1):
            raise ValueError(f"Tank.wall_layers={self.wall_layers!r} must be a positive integer or None")


@dataclass(frozen=True)
class FluidBlock(Box):
    """A block of water at rest (m), filled on the particle lattice."""


@dataclass(frozen=True)
class SolidBox(Box):
    """A solid obstacle (m), filled with fixed wall particles."""


@dataclass(frozen=True)
class PressureProbe:
    """A point pressure probe (m), Shepard-normalised over fluid neighbours.

    ``hydrostatic`` adds the body-force term rho_j g.(x_j - x_probe) to each neighbour's pressure, so a probe on
    a solid face reads the pressure at the face rather than about one spacing inside the water.
    """

    name: str
    position: tuple[float, ...]  # m
    hydrostatic: bool = True

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"PressureProbe.name={self.name!r} must be a plain identifier such as 'bed'")
        object.__setattr__(self, "position", _vec(f"probe {self.name!r} position", self.position))


@dataclass(frozen=True)
class WaveGauge:
    """A wave gauge (m): the free-surface elevation above the horizontal position ``position`` (x in 2D, (x, y)
    in 3D), read as the top of the highest fluid particle within h horizontally (its centre + dx/2)."""

    name: str
    position: tuple[float, ...]  # m, horizontal coordinates only

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"WaveGauge.name={self.name!r} must be a plain identifier such as 'g1'")
        object.__setattr__(self, "position", _vec(f"gauge {self.name!r} position", self.position))


NORMALS = {"+x": (0, 1), "-x": (0, -1), "+y": (1, 1), "-y": (1, -1), "+z": (2, 1), "-z": (2, -1)}


@dataclass(frozen=True)
class SurgeFront:
    """A surge-front gauge: the furthest wetted point on the bed, measured along x from ``origin`` (m; the wall
    behind the column) in ``direction`` (+1 or -1). Fluid within ``band`` (m; None: 2 dx) of the bed counts;
    the front is the end of the water connected to the origin, so a lone droplet or a patch separated by a
    dry gap longer than ``max_gap`` (m; None: 2 dx) does not move it."""

    name: str
    origin: float                 # m
    direction: int = 1
    band: float | None = None     # m
    max_gap: float | None = None  # m

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"SurgeFront.name={self.name!r} must be a plain identifier such as 'front'")
        if self.direction not in (1, -1):
            raise ValueError(f"front {self.name!r}: direction={self.direction!r} must be +1 or -1 (along x)")
        for label in ("band", "max_gap"):
            v = getattr(self, label)
            if v is not None and not v > 0:
                raise ValueError(f"front {self.name!r}: {label}={v!r} must be a positive length (m) or None")
        object.__setattr__(self, "origin", float(self.origin))


@dataclass(frozen=True)
class Sensor:
    """The paper's pressure sensor (Eqs. 21-22 of Zheng et al. 2014): the normal force of the fluid on the
    wall particles under a square patch of a solid face, divided by the patch area. ``position`` (m) is the
    patch centre on the face, ``normal`` the face's outward normal (pointing into the water: "-z" for the
    underside of a deck, "+z" for a bed), ``size`` (m) the patch side (None: 2h, the paper's d_sensor)."""

    name: str
    position: tuple[float, ...]  # m
    normal: str = "+z"
    size: float | None = None    # m

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"Sensor.name={self.name!r} must be a plain identifier such as 's13'")
        if self.normal not in NORMALS:
            raise ValueError(f"sensor {self.name!r}: normal={self.normal!r} must be one of {', '.join(NORMALS)}")
        if self.size is not None and not self.size > 0:
            raise ValueError(f"sensor {self.name!r}: size={self.size!r} must be a positive length (m) or None")
        object.__setattr__(self, "position", _vec(f"sensor {self.name!r} position", self.position))


@dataclass(frozen=True)
class ForceGauge:
    """The pressure force of the fluid (N; N/m in 2D) on the wall particles inside the box [lo, hi] (m): a
    solid's box gives the force on that solid, a box around the tank's bed layers the force on the bed."""

    name: str
    lo: tuple[float, ...]  # m
    hi: tuple[float, ...]  # m

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"ForceGauge.name={self.name!r} must be a plain identifier such as 'uplift'")
        Box(self.lo, self.hi)  # validates the box
        object.__setattr__(self, "lo", _vec(f"force {self.name!r} lo", self.lo))
        object.__setattr__(self, "hi", _vec(f"force {self.name!r} hi", self.hi))


@dataclass(frozen=True)
class WaveMaker:
    """A piston paddle: a block of moving wall particles [x - thickness, x] (x: the rest position of its face,
    m) over the tank's full height and width, moving along +x by S(t). Linear theory (Eqs. 23-27, Biesel's H/S,
    a ramp over `ramp_periods`, optionally Madsen's second-order term) for a wave of height H (m) and period
    T (s) in the scene's still-water depth; or, with `series_t`/`series_x` (s, m), the given displacement
    series. ``thickness`` None: the tank's wall layers."""

    x: float                       # m, rest position of the paddle face
    H: float = 0.125               # m
    T: float = 1.4                 # s
    ramp_periods: float = 2.0
    second_order: bool = False
    series_t: tuple = ()           # s
    series_x: tuple = ()           # m
    thickness: float | None = None  # m

    def __post_init__(self):
        object.__setattr__(self, "series_t", tuple(float(v) for v in self.series_t))
        object.__setattr__(self, "series_x", tuple(float(v) for v in self.series_x))
        if self.thickness is not None and not self.thickness > 0:
            raise ValueError(f"WaveMaker.thickness={self.thickness!r} must be a positive length (m) or None")

    def motion(self, depth: float, g: float):
        """The paddle motion (displacement(t), velocity(t) in m, m/s); raises ValueError for a breaking wave."""

        if self.series_t or self.series_x:
            return SeriesMotion(self.series_t, self.series_x)
        return PistonMotion(LinearWave(H=self.H, T=self.T, d=depth, g=g), ramp_periods=self.ramp_periods,
                            second_order=self.second_order)


@dataclass(frozen=True)
class DampingZone:
    """An absorbing zone: fluid velocity with x0 < x is damped by exp(-sigma dt), sigma = sigma_max
    ((x - x0)/(x1 - x0))^2, growing smoothly from 0 at x0 to sigma_max (1/s) at x1 and beyond (m)."""

    x0: float
    x1: float
    sigma_max: float = 10.0  # 1/s

    def __post_init__(self):
        if not self.x1 > self.x0:
            raise ValueError(f"DampingZone: x1={self.x1} must be beyond x0={self.x0} (m)")
        if not self.sigma_max > 0:
            raise ValueError(f"DampingZone.sigma_max={self.sigma_max} must be positive (1/s)")


@dataclass(frozen=True)
class Slope:
    """A plane beach: a solid bed rising from the tank's bed at x0 (m) with `gradient` (rise over run, e.g.
    1/20), to the tank's far end. Its wall layers lie on the lattice under the plane (a staircase of steps dx
    high); the water above it is kept, the water below removed."""

    x0: float
    gradient: float = 0.05

    def __post_init__(self):
        if not (isinstance(self.gradient, (int, float)) and 0 < self.gradient <= 1):
            raise ValueError(f"Slope.gradient={self.gradient!r} must be a rise over run in (0, 1], e.g. 0.05 "
                             f"for the paper's 1:20")

    def height(self, x):
        """Height of the slope's surface above the tank bed at x (m); 0 before x0."""
        return np.maximum(np.asarray(x, dtype=float) - self.x0, 0.0) * self.gradient


@dataclass(frozen=True)
class Material:
    rho0: float = 1000.0   # kg/m^3, reference density of water
    nu: float = 1.0e-6     # m^2/s, laminar kinematic viscosity
    g: float = 9.81        # m/s^2, gravity, acting along the negative vertical (last) axis

    def __post_init__(self):
        if not self.rho0 > 0:
            raise ValueError(f"Material.rho0={self.rho0} must be positive (kg/m^3; water is 1000)")
        if not self.nu >= 0:
            raise ValueError(f"Material.nu={self.nu} must be zero or positive (m^2/s; water is 1e-6)")
        if not self.g >= 0:
            raise ValueError(f"Material.g={self.g} must be zero or positive (m/s^2, acting downwards)")


Fluid = Material   # the old name of the material class (beside Scene.fluid, the water blocks)


def _whole(v) -> bool:
    """v is an integer value (an int, or a float without a fractional part), not NaN or infinite."""
    return isinstance(v, (int, float)) and math.isfinite(v) and int(v) == v


def _as_run(numerics: dict) -> dict:
    """A file's numerics with the fields added after it was written set to what its run did without them, so
    that reading it back, or resuming it, keeps its physics: files without `plate_contact` took the tank walls'
    contact margin at a plate, files without `plate_top_contact` held every plate face with that one margin,
    files without `speed_limit` had no speed limit (the history: docs/stability.md, plate impact), and files
    without `surface_pressure` held the free surface at p = 0, files without `cg_stop` stopped CG on the
    relative residual alone, files without `laplacian` solved Shao's, and files without `wall_particles` made
    every wall layer."""
    numerics = resolve_aliases(numerics)   # files written before a field was renamed
    if "plate_contact" not in numerics:
        numerics["plate_contact"] = numerics.get("wall_contact", Numerics.wall_contact)
    numerics.setdefault("plate_top_contact", numerics["plate_contact"])
    numerics.setdefault("speed_limit", 0.0)
    numerics.setdefault("surface_pressure", "zero")
    numerics.setdefault("cg_stop", "relative")
    numerics.setdefault("laplacian", "shao")
    numerics.setdefault("wall_particles", "all")
    numerics.setdefault("preset", CUSTOM_PRESET)   # files written before presets existed
    return numerics


def _field_default(name: str):
    return next(f.default for f in fields(Numerics) if f.name == name)


# Numerics' fields by the part of the step that reads them; every field but `preset` is in exactly one group
# (tests/unit/test_scene.py holds that). The storage stays flat, so the flat keywords of scenes, the CLI and run files
# are the fields themselves.
NUMERICS_GROUPS = {
    "kernel": ("kernel_gradient", "h_factor", "eta_factor", "correction_cond_max"),
    "time_step": ("courant", "force_factor", "dt_max", "predictor", "position_update"),
    "pressure": ("source", "density_relaxation", "pressure_gradient", "hydrostatic_consistency", "laplacian",
                 "laplacian_tol", "laplacian_max_iter", "cg_tol",
                 "cg_stop", "cg_pressure_tol", "cg_density_tol",
                 "cg_max_iter", "cg_preconditioner", "pressure_guess", "isolated_water"),
    "surface": ("free_surface", "free_surface_ratio", "free_surface_sure_ratio", "surface_pressure",
                "divergence_threshold"),
    "walls": ("wall_rows", "wall_wet", "wall_wet_ratio", "wall_contact", "plate_contact", "plate_top_contact",
              "wall_particles"),
    "stabilisers": ("shifting", "shifting_speed", "artificial_viscosity", "particle_contact"),
    "memory": ("skin_factor", "neighbour_list", "max_particles", "max_neighbours", "pair_room", "mirror_room",
               "headroom"),
    "guards": ("dt_floor", "speed_limit", "pressure_bound", "spray_limit"),
}


class NumericsGroup:
    """A read-only view of one group of a Numerics (Numerics.group): its fields as attributes."""

    __slots__ = ("name", "_values")

    def __init__(self, name: str, values: dict):
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "_values", dict(values))

    def __getattr__(self, field_name: str):
        try:
            return self._values[field_name]
        except KeyError:
            raise AttributeError(f"Numerics group {self.name!r} has no field {field_name!r}: it holds "
                                 f"{', '.join(self._values)}") from None

    def __setattr__(self, key, value):
        raise AttributeError(f"Numerics group {self.name!r} is read-only: change a field with "
                             f"dataclasses.replace(numerics, {key}=...)")

    def __eq__(self, other):
        return isinstance(other, NumericsGroup) and (self.name, self._values) == (other.name, other._values)

    def __hash__(self):
        return hash((self.name, tuple(self._values.items())))

    def asdict(self) -> dict:
        return dict(self._values)

    def __repr__(self):
        return f"Numerics.{self.name}(" + ", ".join(f"{k}={v!r}" for k, v in self._values.items()) + ")"


@dataclass(frozen=True)
class Numerics:
    """Every numerical choice of a run. The field defaults are the default preset's (taisph.presets,
    "projection"); `Numerics.from_preset(name, **overrides)` starts from another named formulation, and
    `preset` records which one a run started from ("custom": given field by field)."""

    preset: str = DEFAULT_PRESET        # the named formulation these numerics started from (taisph.presets)
    kernel_gradient: str = "corrected"  # one of VARIANTS: "corrected" (Khayyer's L_i grad W) or "standard" (grad W)
    h_factor: float = 1.3               # smoothing length h = h_factor * dx
    courant: float = 0.25               # dt <= courant * h / u_max
    force_factor: float = 0.25          # dt <= force_factor * sqrt(h / g) (Monaghan 1992's 0.25)
    dt_max: float | None = None         # s, optional hard cap on the time step
    dt_floor: float = 0.01              # a CFL step under this fraction of the other limits (force, viscous,
    #                                     dt_max) stops the run with TimeStepCollapseError (0: off)
    speed_limit: float = 10.0           # a fluid particle faster than this many sqrt(g D), D the fluid's initial
    #                                     vertical extent + dx, stops the run with RunawayError (0: off; checked
    #                                     before each step whose dt the CFL rule chooses, as in run())
    cg_tol: float = 1e-6                # relative residual ||b - A p|| / ||b|| of the pressure solve
    cg_stop: str = "physical"           # CG's stop rule: "physical" (the pressure solve's residual as a pressure
    #                                     error within cg_pressure_tol rho0 g Z, the density correction's as a
    #                                     density error within cg_density_tol rho0, or cg_tol, whichever first)
    #                                     or "relative" (cg_tol alone)
    cg_pressure_tol: float = 1e-4       # "physical": the pressure error rho0 (Z/pi)^2 r_rms, over rho0 g Z
    cg_density_tol: float = 1e-6        # "physical": the density correction's RMS residual, over rho0
    cg_max_iter: int = 2000             # iteration cap; a solve that reaches it raises PressureSolveError
    cg_preconditioner: str = "jacobi"   # "jacobi" (A's diagonal) or "multilevel" (taisph.multilevel: additive
    #                                     aggregation over the neighbour grid's cells and their blocks)
    pressure_guess: str = "previous"    # CG's initial guess: "previous" (p^n, warm start), "extrapolated"
    #                                     (p^n + dt_n/dt_{n-1} (p^n - p^{n-1})) or "zero" (cold start)
    free_surface: str = "density_open"  # free-surface detector: "density" (Eq. 20), "divergence" (div r, Lee 2008)
    #                                     "geometric" (open space within 1.5 dx; pressure.open_beside) or
    #                                     "density_open" (Eq. 20 where open space confirms it)
    free_surface_ratio: float = 0.99    # Eq. (20): rho* < ratio * rho_ref marks a free-surface (p = 0) particle
    free_surface_sure_ratio: float = 0.9  # "density_open": under this ratio Eq. 20 alone decides (a truncated
    #                                     kernel: 0.79 on a flat surface's top row; dips inside water: 0.97-0.99)
    surface_pressure: str = "zero"      # the free surface's Dirichlet value: "zero" (p = 0 at its particles'
    #                                     centres, the paper) or "half_spacing" (rho0 max(0, -g.n) dx/2, the
    #                                     hydrostatic pressure half a spacing below the surface; pressure.py;
    #                                     the projection preset's plate setting)
    divergence_threshold: float | None = None  # "divergence": div r below this is free surface (None: 1.5 2D, 2.4 3D)
    isolated_water: str = "error"       # water cut off from every p = 0 particle (singular PPE), found from the
    #                                     PPE's graph before every solve: "error" stops the run with
    #                                     PressureSolveError; "anchor" sets each cut-off body's least dense
    #                                     particle to p = 0 (pressure.PressureSolver.find_isolated)
    pressure_bound: float = 1000.0      # a solve's |p| above this times rho0 (g Z + u_max^2) (Z the domain's
    #                                     height) stops the run with PressureSolveError (Simulation.pressure_cap)
    eta_factor: float = 0.1             # eta = eta_factor * h in Eqs. (14), (18), (19)
    correction_cond_max: float = 50.0   # L_i falls back to the identity above this condition number of Eq. (17)
    pressure_gradient: str = "hybrid"   # "symmetric" (Eq. 18), "difference" or "hybrid" (see operators.py)
    wall_rows: str = "extrapolated"     # "extrapolated" (p_w from fluid p and rho g) or "fluid" (Sec. 2.4)
    wall_wet_ratio: float = 0.0         # extrapolated walls: unknown when rho_fluid >= ratio * rho_open (> 0)
    wall_wet: str = "fluid"             # extrapolated walls: unknown beside any fluid ("fluid"); "contact": plate
    #                                     particles only where water touches the plate (dry above an air gap)
    wall_contact: float = 0.4           # no fluid centre nearer than this * dx to a wall face (0: off; operators)
    plate_contact: float = 0.0          # the same at a plate's underside (Kind.PLATE, face normal down; 0: off, so
    #                                     the loads the waves slam into it all come from pressure; a 2D strip
    #                                     takes 0.2, the presets' "plate_strip" setting; docs/stability.md,
    #                                     plate impact)
    plate_top_contact: float = 0.4      # the same at a plate's top and side faces (every SolidBox's): holds green
    #                                     water on the plate, which pressure alone let through a plate two layers
    #                                     thick (docs/stability.md, plate impact); a 2-layer plate's lower
    #                                     edges count as underside
    wall_particles: str = "reachable"   # tank wall sites made: "reachable" (within 2h of where fluid held off
    #                                     the faces by wall_contact may be; geometry.reachable_walls) or "all"
    particle_contact: float = 0.0       # two fluid centres nearer than this * dx stop approaching (0: off;
    #                                     operators.particle_contact, the collision rule of MPS codes)
    position_update: str = "trapezoid"  # "trapezoid" (Eq. 15) or "euler" (r^{n+1} = r^n + dt u^{n+1})
    predictor: str = "full"             # where the pressure is solved: "full" (r* = r^n + dt u*, the paper) or
    #                                     "half" (r* = r^n + dt u*/2, the density source carried on to the full
    #                                     step by div u*): "full" damps a wave by (pi/2) omega dt per period
    shifting: float = 4.0               # particle-shifting coefficient A (0: off; Skillen et al. 2013 use 1-6)
    shifting_speed: float = 0.0         # shifting's |u| counts as at least this many sqrt(g h) (0: Skillen's
    #                                     D = A h |u| dt, nothing at rest; operators.shift)
    artificial_viscosity: float = 0.0   # alpha of Scene.nu_artificial = alpha h sqrt(g d) (0: off)
    hydrostatic_consistency: bool = True  # add sum_j c_ij rho0 g.x_ij to fluid rows (exact hydrostatics)
    laplacian: str = "shao"             # the PPE's Laplacian: "shao" (Eq. 19) or "first_order" (Eq. 19 less its
    #                                     first-moment error t_i.grad p_i: exact for a linear p beside the free
    #                                     surface; deferred correction, taisph.consistency)
    laplacian_tol: float = 1e-3         # "first_order" under cg_stop "physical": the deferred correction stops
    #                                     once its consistent residual leaves a pressure error of at most this
    #                                     times rho0 g Z (as cg_pressure_tol does for CG's); under "relative" at
    #                                     cg_tol
    laplacian_max_iter: int = 20        # "first_order": the deferred correction's solves at most; a step whose
    #                                     consistent residual is still above its tolerance stops the run with
    #                                     PressureSolveError
    source: str = "projection"          # PPE source: "density" (Eq. 11), "mixed" (div u*/dt + relaxed Eq. 11) or
    #                                     "projection" (div u*/dt; the density error corrected in positions only)
    density_relaxation: float = 1.0     # gain beta of the density source (1 = Eq. 11; see pressure.assemble); with
    #                                     "projection" the fraction of the density error its position correction
    #                                     removes each step (pressure.density_rhs)
    skin_factor: float = 0.4            # neighbour-list skin, in units of h
    headroom: float = 0.5               # the grid reaches this * the tank's height above its open top: spray
    #                                     above it, or over a wall's rim and past its outer face, is taken out
    #                                     and counted (taisph.outflow)
    spray_limit: float = 0.01           # the fraction of the water's mass that may leave as spray before the run
    #                                     stops with WaterLossError (0: the first particle out stops it)
    max_particles: int = 20_000_000     # capacity guard, checked before any allocation
    max_neighbours: int | None = None   # mean pair-list entries per particle to preallocate (None: pair_room
    #                                     times the pairs counted at the start; mirrored scenes: from dx, h)
    pair_room: float = 1.2              # max_neighbours=None: pair capacity over the pairs counted at t = 0
    #                                     (a run grows them by 1-6 %: docs/performance.md)
    neighbour_list: str = "verlet"      # "verlet": a candidate list within 2h + skin walked from the cells once a
    #                                     step, the pairs within 2h at r* filtered from it; "direct": no
    #                                     candidate list, the pairs within 2h walked from the cells at r^n and at
    #                                     r* (less memory, a second cell walk)
    mirror_room: float = 2.0            # Scene.mirror: room for this times the first step's mirror ghosts

    # -- the groups (NUMERICS_GROUPS), each handed whole to the part that uses it: numerics.pressure, ... are
    # properties set after the class, one per group
    def group(self, name: str) -> "NumericsGroup":
        """The fields of group `name` (NUMERICS_GROUPS) as a read-only view, `group.cg_tol` etc."""
        if name not in NUMERICS_GROUPS:
            raise ValueError(f"Numerics has no group {name!r}: the groups are {', '.join(NUMERICS_GROUPS)}")
        return NumericsGroup(name, {f: getattr(self, f) for f in NUMERICS_GROUPS[name]})

    @property
    def support_layers(self) -> int:
        """Lattice layers that cover the kernel support 2h: the default wall thickness in spacings."""
        return int(math.ceil(2.0 * self.h_factor - 1e-9))

    @property
    def variant(self) -> str:
        """The old name of kernel_gradient (NUMERICS_ALIASES): the paper's ISPH variant, standard or corrected."""
        return self.kernel_gradient

    @classmethod
    def from_preset(cls, name: str = DEFAULT_PRESET, **overrides) -> "Numerics":
        """The named formulation `name` (taisph.presets.PRESETS), then `overrides` field by field."""
        overrides = resolve_aliases(overrides)
        unknown = set(overrides) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"Numerics has no fields {sorted(unknown)}")
        return cls(**{**_preset(name).settings, **overrides, "preset": name})

    def __post_init__(self):
        """Every field checked before any compute, in this order (the rules between fields in one place)."""
        self._check_preset()
        self._check_rules()
        self._check_choices()
        self._check_stabilisers_and_guards()
        self._check_ranges()

    def _check_preset(self):
        """A preset's label must come with its settings (Numerics.from_preset sets them)."""
        if self.preset != CUSTOM_PRESET:
            # the field defaults are the default preset's (tests/unit/test_presets.py holds them so): a label whose
            # preset differs from them while every such field still holds its default was not applied
            named = _preset(self.preset)   # refuses an unknown name
            differ = [k for k, v in named.settings.items() if _field_default(k) != v]
            if differ and all(getattr(self, k) == _field_default(k) for k in differ):
                raise ValueError(f"Numerics(preset={self.preset!r}) labels the numerics but does not set them: "
                                 f"use Numerics.from_preset({self.preset!r}, ...) (or a scene's preset=...), which "
                                 f"sets {', '.join(differ)}")

    def _check_rules(self):
        """The rules between fields: which predictors go with which source, contact walls."""
        if self.predictor == "half" and self.source == "mixed":
            raise ValueError("predictor='half' carries the density source on by div u*: it needs source='density' "
                             f"or 'projection' (got source={self.source!r})")
        if self.predictor == "none" and self.source != "projection":
            raise ValueError("predictor='none' solves the pressure at r^n: only source='projection' (a divergence-free "
                             f"velocity) is consistent with it (got source={self.source!r})")
        if self.laplacian == "first_order" and self.kernel_gradient != "corrected":
            raise ValueError("laplacian='first_order' takes out the first-moment error with the corrected gradient "
                             "L_i grad W, which is exact for a linear p: it needs kernel_gradient='corrected' (got "
                             f"{self.kernel_gradient!r}; with 'standard' use laplacian='shao')")
        if self.wall_wet == "contact" and self.wall_rows != "extrapolated":
            raise ValueError("wall_wet='contact' classifies extrapolated wall rows: it needs wall_rows='extrapolated'")

    def _check_choices(self):
        """Every method field holds a name of its registry (CHOICES)."""
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"Numerics.{name}={getattr(self, name)!r} is not known: choose one of "
                                 f"{', '.join(allowed)}")

    def _check_stabilisers_and_guards(self):
        """The contact margins, the surface's divergence threshold and the run's guards."""
        if not (isinstance(self.wall_contact, (int, float)) and 0 <= self.wall_contact < 0.5):
            raise ValueError(f"Numerics.wall_contact={self.wall_contact!r} must be in [0, 0.5) (a fraction of dx; "
                             f"0 turns the no-penetration constraint off, 0.5 would hold water resting on a wall)")
        if self.wall_particles == "reachable" and (self.wall_rows != "extrapolated" or not self.wall_contact > 0):
            raise ValueError("wall_particles='reachable' leaves out the wall layers that fluid held off the faces by "
                             "the contact rule cannot reach: it needs wall_contact > 0 and wall_rows='extrapolated' "
                             f"(got wall_contact={self.wall_contact!r}, wall_rows={self.wall_rows!r}); with the "
                             "walls solved like fluid or no contact rule, every layer takes part: choose "
                             "wall_particles='all'")
        for name in ("plate_contact", "plate_top_contact"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 <= value < 0.5):
                raise ValueError(f"Numerics.{name}={value!r} must be in [0, 0.5) (a fraction of dx; 0 turns the "
                                 f"no-penetration constraint off at those plate faces, 0.5 would hold water "
                                 f"resting on one)")
        if not (isinstance(self.particle_contact, (int, float)) and 0 <= self.particle_contact < 1):
            raise ValueError(f"Numerics.particle_contact={self.particle_contact!r} must be in [0, 1) (a fraction of "
                             f"dx; 0 turns the rule off, 1 would act on water at rest)")
        if self.divergence_threshold is not None and not (
                isinstance(self.divergence_threshold, (int, float)) and 0 < self.divergence_threshold < 3):
            raise ValueError(f"Numerics.divergence_threshold={self.divergence_threshold!r} must be in (0, 3) (div r "
                             f"is 2 in the bulk in 2D, 3 in 3D; Lee et al. 2008 use 1.5 and 2.4), or None for those")
        if not (isinstance(self.dt_floor, (int, float)) and 0 <= self.dt_floor < 1):
            raise ValueError(f"Numerics.dt_floor={self.dt_floor!r} must be in [0, 1) (a fraction of the time step's "
                             f"force, viscous and dt_max limits; 0 turns the guard off)")
        if not (isinstance(self.speed_limit, (int, float)) and math.isfinite(self.speed_limit)
                and self.speed_limit >= 0):
            raise ValueError(f"Numerics.speed_limit={self.speed_limit!r} must be a finite number >= 0 (multiples of "
                             f"sqrt(g D), D the water's initial height, where a wave's or a dam-break surge's "
                             f"speed is 0.5-1.5; 0 turns the guard off)")
        if not (isinstance(self.spray_limit, (int, float)) and 0 <= self.spray_limit <= 1):
            raise ValueError(f"Numerics.spray_limit={self.spray_limit!r} must be a fraction of the water in [0, 1] "
                             f"(0.01: a run stops once 1 % of the water has left over the open top)")
        if not (isinstance(self.pressure_bound, (int, float)) and 1 <= self.pressure_bound < math.inf):
            raise ValueError(f"Numerics.pressure_bound={self.pressure_bound!r} must be a finite number >= 1 (a "
                             f"multiple of rho0 (g Z + u_max^2), the hydrostatic and stagnation pressure scale; "
                             f"1000 leaves room for impact spikes)")
        if not (isinstance(self.pair_room, (int, float)) and 1 <= self.pair_room <= 10):
            raise ValueError(f"Numerics.pair_room={self.pair_room!r} must be in [1, 10] (pair capacity over the "
                             f"pairs counted at the start; 1.2 leaves room for the few per cent that disorder adds)")
        if not (isinstance(self.mirror_room, (int, float)) and 1 <= self.mirror_room < math.inf):
            raise ValueError(f"Numerics.mirror_room={self.mirror_room!r} must be a finite number >= 1 (room for that "
                             f"times the first step's mirror ghosts)")

    def _check_ranges(self):
        """The remaining numbers within their sensible ranges."""
        for name in ("density_relaxation", "wall_wet_ratio", "shifting", "shifting_speed", "artificial_viscosity", "headroom"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 <= v < math.inf):
                raise ValueError(f"Numerics.{name}={v!r} must be a finite number >= 0")
        checks = [("h_factor", 1.0, 2.5), ("courant", 1e-4, 1.0), ("force_factor", 1e-4, 1.0), ("cg_tol", 1e-14, 0.5),
                  ("cg_pressure_tol", 1e-14, 0.1), ("cg_density_tol", 1e-14, 0.1), ("laplacian_tol", 1e-14, 0.1),
                  ("free_surface_ratio", 0.5, 1.0), ("free_surface_sure_ratio", 0.0, 1.0), ("eta_factor", 1e-4, 1.0),
                  ("skin_factor", 0.0, 2.0)]
        for name, lo, hi in checks:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and lo <= v <= hi):
                raise ValueError(f"Numerics.{name}={v!r} is outside its sensible range [{lo:g}, {hi:g}]")
        if self.free_surface_sure_ratio > self.free_surface_ratio:
            raise ValueError(f"Numerics.free_surface_sure_ratio={self.free_surface_sure_ratio!r} must not exceed "
                             f"free_surface_ratio={self.free_surface_ratio!r}: under it Eq. 20 alone marks the "
                             f"surface, between the two the open-space scan confirms it")
        if self.dt_max is not None and not (isinstance(self.dt_max, (int, float)) and 0 < self.dt_max < math.inf):
            raise ValueError(f"Numerics.dt_max={self.dt_max} must be a finite positive time step (s) or None")
        if not _whole(self.cg_max_iter) or self.cg_max_iter < 1:
            raise ValueError(f"Numerics.cg_max_iter={self.cg_max_iter} must be a positive integer")
        if not _whole(self.laplacian_max_iter) or not 2 <= self.laplacian_max_iter <= 100:
            raise ValueError(f"Numerics.laplacian_max_iter={self.laplacian_max_iter!r} must be a whole number in "
                             f"[2, 100] (laplacian 'first_order' solves at least twice: once, then once with the "
                             f"correction of that answer; docs/stability.md gives the solves a step measured)")
        if not self.correction_cond_max > 1:
            raise ValueError(f"Numerics.correction_cond_max={self.correction_cond_max} must be above 1")
        if not _whole(self.max_particles) or self.max_particles < 1:
            raise ValueError(f"Numerics.max_particles={self.max_particles} must be a positive integer")
        if self.max_neighbours is not None and not (8 <= self.max_neighbours <= 1000):
            raise ValueError(f"Numerics.max_neighbours={self.max_neighbours} must be in [8, 1000] or None")


_numerics_init = Numerics.__init__


def _numerics_init_with_aliases(self, *args, **kw):
    _numerics_init(self, *args, **resolve_aliases(kw))   # Numerics(variant=...) still builds (NUMERICS_ALIASES)


Numerics.__init__ = _numerics_init_with_aliases

for _group in NUMERICS_GROUPS:
    setattr(Numerics, _group, property(lambda self, _g=_group: self.group(_g),
                                       doc=f"The {_group} group of fields (NUMERICS_GROUPS[{_group!r}])."))
del _group


class _SceneFile:
    """A Scene's dictionary and JSON form (run files hold it), and the way back; mixed into Scene."""

    def to_dict(self) -> dict:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict, *, check_lattice: bool = True) -> "Scene":
        """The scene of `d` (to_dict's form). check_lattice=False accepts a tank whose sides are no whole number
        of dx (lattice_problem), as run files written before that rule hold."""
        token = _CHECK_LATTICE.set(check_lattice)
        try:
            return cls._from_parts(d)
        finally:
            _CHECK_LATTICE.reset(token)

    @classmethod
    def _from_parts(cls, d: dict) -> "Scene":
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"scene dictionary has unknown keys {sorted(unknown)}")
        d = dict(d)
        d["tank"] = Tank(**d["tank"])
        d["fluid"] = tuple(FluidBlock(**b) for b in d["fluid"])
        d["solids"] = tuple(SolidBox(**b) for b in d.get("solids", ()))
        d["probes"] = tuple(PressureProbe(**p) for p in d.get("probes", ()))
        d["gauges"] = tuple(WaveGauge(**g) for g in d.get("gauges", ()))
        d["fronts"] = tuple(SurgeFront(**g) for g in d.get("fronts", ()))
        d["sensors"] = tuple(Sensor(**g) for g in d.get("sensors", ()))
        d["forces"] = tuple(ForceGauge(**g) for g in d.get("forces", ()))
        if d.get("wave_maker") is not None:
            d["wave_maker"] = WaveMaker(**d["wave_maker"])
        if d.get("damping") is not None:
            d["damping"] = DampingZone(**d["damping"])
        if d.get("slope") is not None:
            d["slope"] = Slope(**d["slope"])
        for key, part in (("material", Material), ("numerics", Numerics)):
            given = dict(d.get(key, {}))
            if key == "numerics" and given:
                given = _as_run(given)
            extra = set(given) - {f.name for f in fields(part)}
            if extra:
                raise ValueError(f"scene {key} has unknown fields {sorted(extra)}: written by another taisph "
                                 f"version (this is {_version()}), or edited by hand")
            d[key] = part(**given)
        return cls(**d)

    @classmethod
    def from_json(cls, text: str, *, check_lattice: bool = True) -> "Scene":
        return cls.from_dict(json.loads(text), check_lattice=check_lattice)


@dataclass(frozen=True)
class Scene(_SceneFile):
    """Everything a run needs. Lengths in m, times in s."""

    name: str
    dim: int
    dx: float                               # m, initial particle spacing
    tank: Tank
    fluid: tuple[FluidBlock, ...]
    solids: tuple[SolidBox, ...] = ()
    probes: tuple[PressureProbe, ...] = ()
    gauges: tuple[WaveGauge, ...] = ()
    fronts: tuple[SurgeFront, ...] = ()
    sensors: tuple[Sensor, ...] = ()
    forces: tuple[ForceGauge, ...] = ()
    wave_maker: WaveMaker | None = None
    damping: DampingZone | None = None
    slope: Slope | None = None
    material: Material = field(default_factory=Material)
    numerics: Numerics = field(default_factory=Numerics)
    t_end: float = 1.0                      # s, simulated time of a run
    mirror: bool = False                    # 3D: the tank's y = lo face is a plane of symmetry (taisph.mirror):
    #                                         no wall there, mirror ghosts instead; the scene is one half

    def __post_init__(self):
        """Every field checked before any compute, in this order."""
        self._check_basics()
        tol = 1e-9 * max(self.tank.size)
        self._check_boxes(tol)
        self._check_instruments(tol)
        self._check_waves_and_slope(tol)

    def _check_basics(self):
        """Dimension, spacing, duration, the water and the plane of symmetry; the sequences made tuples."""
        if self.dim not in (2, 3):
            raise ValueError(f"dim={self.dim!r} must be 2 or 3")
        if not (isinstance(self.dx, (int, float)) and math.isfinite(self.dx) and self.dx > 0):
            raise ValueError(f"dx={self.dx!r} must be a positive spacing in metres (e.g. 0.02)")
        if not (isinstance(self.t_end, (int, float)) and self.t_end > 0):
            raise ValueError(f"t_end={self.t_end!r} must be a positive time in seconds")
        object.__setattr__(self, "fluid", tuple(self.fluid))
        object.__setattr__(self, "solids", tuple(self.solids))
        object.__setattr__(self, "probes", tuple(self.probes))
        object.__setattr__(self, "gauges", tuple(self.gauges))
        for name in ("fronts", "sensors", "forces"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if not self.fluid:
            raise ValueError("a scene needs at least one FluidBlock")
        if self.mirror is not False and self.mirror is not True:
            raise ValueError(f"mirror={self.mirror!r} must be True (the tank's y = lo face a plane of symmetry) "
                             f"or False")
        if self.mirror and self.dim != 3:
            raise ValueError("mirror=True makes the tank's y = lo face a plane of symmetry: a 3D scene needs it; "
                             "a 2D scene is already a slice")

    def _check_boxes(self, tol: float):
        """The tank (whole numbers of dx), the water blocks and the solids inside it."""
        dx = self.dx
        parts = [("tank", self.tank)] + [(f"fluid[{i}]", b) for i, b in enumerate(self.fluid)] \
            + [(f"solids[{i}]", b) for i, b in enumerate(self.solids)]
        for label, box in parts:
            if box.dim != self.dim:
                raise ValueError(f"{label} is {box.dim}D but the scene is {self.dim}D")
        size = list(self.tank.size)
        if self.mirror:
            size[1] *= 2   # the whole tank, both sides of the plane
        if min(size) < 4 * dx:
            raise ValueError(f"the tank interior {tuple(size)} m is under 4 dx = {4 * dx:g} m along an axis: "
                             f"use dx <= {min(size) / 4:g} m")
        if _CHECK_LATTICE.get():
            problem = self.lattice_problem()
            if problem:
                raise ValueError(problem)
        for i, b in enumerate(self.fluid):
            if not self.tank.contains_box(b, tol):
                raise ValueError(f"fluid[{i}] {b.lo}-{b.hi} lies outside the tank interior "
                                 f"{self.tank.lo}-{self.tank.hi}")
            if min(b.size) < 2 * dx * (1 - 1e-9):   # 0.6 - 0.4 = 0.19999999999999996 is 2 dx at dx = 0.1
                raise ValueError(f"fluid[{i}] is {min(b.size):g} m thin, under 2 dx = {2 * dx:g} m: dx is too "
                                 f"coarse to resolve it; use dx <= {min(b.size) / 2:g} m")
            for k, s in enumerate(self.solids):
                if b.overlaps(s, tol):
                    raise ValueError(f"fluid[{i}] {b.lo}-{b.hi} overlaps solids[{k}] {s.lo}-{s.hi}")
        for k, s in enumerate(self.solids):
            if not self.tank.contains_box(s, tol):
                raise ValueError(f"solids[{k}] {s.lo}-{s.hi} lies outside the tank interior")
            if min(s.size) < dx * (1 - 1e-9):
                raise ValueError(f"solids[{k}] is {min(s.size):g} m thin, under dx = {dx:g} m: dx is too coarse "
                                 f"to resolve it; use dx <= {min(s.size):g} m")

    def _check_instruments(self, tol: float):
        """Probes, gauges, fronts, sensors and force gauges: unique names, inside the tank, sensors on a face."""
        dx = self.dx
        names = [p.name for part in (self.probes, self.gauges, self.fronts, self.sensors, self.forces)
                 for p in part]
        if len(set(names)) != len(names):
            raise ValueError(f"probe, gauge, front, sensor and force names must be unique, got {names}")
        for g in self.gauges:
            if len(g.position) != self.dim - 1:
                raise ValueError(f"gauge {g.name!r} position {g.position} must have the {self.dim - 1} horizontal "
                                 f"coordinate(s) of a {self.dim}D scene")
            if not all(l - tol <= x <= h + tol for l, h, x in zip(self.tank.lo, self.tank.hi, g.position)):
                raise ValueError(f"gauge {g.name!r} at {g.position} lies outside the tank's horizontal extent")
        for p in self.probes:
            if len(p.position) != self.dim:
                raise ValueError(f"probe {p.name!r} position {p.position} is not {self.dim}D")
            if not self.tank.contains_point(p.position, tol):
                raise ValueError(f"probe {p.name!r} at {p.position} lies outside the tank interior "
                                 f"{self.tank.lo}-{self.tank.hi}")

        for fr in self.fronts:
            if not self.tank.lo[0] - tol <= fr.origin <= self.tank.hi[0] + tol:
                raise ValueError(f"front {fr.name!r} origin x = {fr.origin} lies outside the tank "
                                 f"{self.tank.lo[0]}-{self.tank.hi[0]} m")
        for sn in self.sensors:
            if len(sn.position) != self.dim:
                raise ValueError(f"sensor {sn.name!r} position {sn.position} is not {self.dim}D")
            axis, sign = NORMALS[sn.normal]
            if self.dim == 2 and sn.normal[1] == "y":
                raise ValueError(f"sensor {sn.name!r}: normal {sn.normal!r} does not exist in 2D (use x or z; "
                                 f"z is the vertical)")
            if self.dim == 2 and axis == 2:
                axis = 1
            if not self._on_face(sn.position, axis, sign, 0.5 * dx):
                raise ValueError(f"sensor {sn.name!r} at {sn.position} with normal {sn.normal} is not on a solid "
                                 f"face (a tank wall or a solid's face facing {sn.normal}, within dx/2): put it "
                                 f"on the face, e.g. the underside of a plate with normal '-z'")
        for fg in self.forces:
            if len(fg.lo) != self.dim or len(fg.hi) != self.dim:
                raise ValueError(f"force {fg.name!r} box {fg.lo}-{fg.hi} is not {self.dim}D")

    def _check_waves_and_slope(self, tol: float):
        """The wave maker, the damping zone and the slope within the tank."""
        dx = self.dx
        if self.wave_maker is not None:
            self._check_wave_maker(tol)
        if self.damping is not None and not (self.tank.lo[0] - tol <= self.damping.x0 < self.tank.hi[0]):
            raise ValueError(f"damping zone x0 = {self.damping.x0} m lies outside the tank "
                             f"{self.tank.lo[0]}-{self.tank.hi[0]} m")

        if self.slope is not None:
            sl = self.slope
            if not self.tank.lo[0] - tol <= sl.x0 < self.tank.hi[0] - 2 * dx:
                raise ValueError(f"slope x0 = {sl.x0} m must lie inside the tank {self.tank.lo[0]}-"
                                 f"{self.tank.hi[0]} m, at least 2 dx before its end")
            if self.wave_maker is not None and sl.x0 < self.wave_maker.x + 2 * dx:
                raise ValueError(f"slope x0 = {sl.x0} m starts within 2 dx of the paddle face x = "
                                 f"{self.wave_maker.x} m (or behind it): start it at x >= "
                                 f"{self.wave_maker.x + 2 * dx:g} m")

    @property
    def still_water_depth(self) -> float:
        """Depth of the still water (m): the top of the highest fluid block above the bed."""
        return max(b.hi[-1] for b in self.fluid) - self.tank.lo[-1]

    @property
    def divergence_threshold(self) -> float:
        """The div r below which free_surface="divergence" marks the free surface: Numerics' value, or Lee et
        al. 2008's for the scene's dimension."""
        t = self.numerics.divergence_threshold
        return DIVERGENCE_THRESHOLD[self.dim] if t is None else float(t)

    @property
    def nu_artificial(self) -> float:
        """Artificial kinematic viscosity (m^2/s) alpha h sqrt(g d): Monaghan's alpha h c with c the long-wave
        speed sqrt(g d) of the still water (d its depth), acting between fluid particles only. It vanishes
        linearly with h, so it is a numerical stabiliser, not a physical model; the wave scenes use it
        (docs/stability.md, wave paddle)."""
        alpha = self.numerics.artificial_viscosity
        if alpha == 0:
            return 0.0
        return alpha * self.h * math.sqrt(self.material.g * self.still_water_depth)

    def paddle_box(self) -> Box:
        wm = self.wave_maker
        th = self.wall_layers * self.dx if wm.thickness is None else wm.thickness
        lo = (wm.x - th,) + tuple(self.tank.lo[1:])
        hi = (wm.x,) + tuple(self.tank.hi[1:])
        return Box(lo, hi)

    def _check_wave_maker(self, tol):
        wm = self.wave_maker
        box = self.paddle_box()
        if box.lo[0] < self.tank.lo[0] - tol:
            raise ValueError(f"the paddle [{box.lo[0]:g}, {wm.x:g}] m starts before the tank's left end "
                             f"{self.tank.lo[0]} m: move the paddle face to x >= {self.tank.lo[0] + box.size[0]:g}")
        motion = wm.motion(self.still_water_depth, self.material.g)   # raises for a breaking wave
        t = np.linspace(0.0, self.t_end, 20001)
        s = np.asarray(motion.displacement(t))
        back, fwd = -float(s.min()), float(s.max())
        room = box.lo[0] - self.tank.lo[0]
        if back > room + tol:
            raise ValueError(f"the paddle moves {back:.4f} m back but the tank leaves {room:.4f} m behind it: "
                             f"put the paddle face at x >= {self.tank.lo[0] + box.size[0] + back:.4f} m")
        water_end = min((b.hi[0] for b in self.fluid), default=self.tank.hi[0])
        if fwd > 0.5 * (water_end - wm.x):
            raise ValueError(f"the paddle stroke reaches {fwd:.4f} m forward, over half the water's length "
                             f"{water_end - wm.x:.4f} m in front of it: the flume is too short for this stroke")
        if wm.series_t == () and not wm.T > 0:
            raise ValueError(f"WaveMaker.T={wm.T} must be a positive period (s)")
        for i, b in enumerate(self.fluid):
            if b.overlaps(box, tol):
                raise ValueError(f"fluid[{i}] {b.lo}-{b.hi} overlaps the paddle {box.lo}-{box.hi}: start the water "
                                 f"at the paddle face x = {wm.x:g} m")
        crest = self.still_water_depth + (wm.H if not wm.series_t else 0.0)
        if crest > self.tank.size[-1] - tol:
            raise ValueError(f"the tank ({self.tank.size[-1]:g} m high) cannot hold depth "
                             f"{self.still_water_depth:g} m plus the wave height {wm.H:g} m: raise the tank")

    def _on_face(self, p, axis: int, sign: int, tol: float) -> bool:
        return self.face_box(p, axis, sign, tol) is not None

    def face_box(self, p, axis: int, sign: int, tol: float):
        """The box (a SolidBox, or the Tank for its inner faces) with a face through point p whose outward normal
        is sign * e_axis, within tol along the normal and inside the face's extent; None if there is none.
        Solids are looked at first: a plate against a tank wall owns its own underside."""
        faces = [(s.hi[axis] if sign > 0 else s.lo[axis], s) for s in self.solids]
        t = self.tank
        if axis < self.dim - 1 or sign > 0:  # no tank face at the open top
            faces.append((t.lo[axis] if sign > 0 else t.hi[axis], t))
        for level, box in faces:
            if abs(p[axis] - level) <= tol and all(box.lo[a] - tol <= p[a] <= box.hi[a] + tol
                                                   for a in range(self.dim) if a != axis):
                return box
        return None

    @property
    def h(self) -> float:
        """Smoothing length (m)."""
        return self.numerics.h_factor * self.dx

    @property
    def wall_layers(self) -> int:
        if self.tank.wall_layers is not None:
            return int(self.tank.wall_layers)
        return self.numerics.support_layers

    def with_numerics(self, **changes) -> "Scene":
        return replace(self, numerics=replace(self.numerics, **changes))

    def lattice_problem(self) -> str | None:
        """Why the tank's lattice would leave a gap, or None: each horizontal side must be a whole number of dx
        (whole_spacings; the far wall starts at the side, so a remainder lies between the water's last row and
        that wall, and the water collapses into it; the open top needs no wall)."""
        dx = self.dx
        for a, side in enumerate(self.tank.size[:-1]):
            if whole_spacings(side, dx) is None:
                n = side / dx
                lo_n = math.floor(n + LATTICE_TOL)
                return (f"the tank interior is {side:.10g} m along {'xy'[a]}, {n:.6f} spacings of dx = {dx:g} m: the "
                        f"far wall's lattice would stand {(n - lo_n) * dx:.4g} m further from the water's last row "
                        f"than dx, a gap the water collapses into; use a whole number of spacings, e.g. "
                        f"{lo_n * dx:.6g} or {(lo_n + 1) * dx:.6g} m")
        return None


def departures_table() -> str:
    """The default formulation's departures from the paper's (the `zheng2014` preset) as a markdown table, from
    the method registries (taisph.methods): the README's table, `python -m taisph methods --departures`."""
    return _departures_table(asdict(Numerics()), asdict(Numerics.from_preset("zheng2014")))
