"""Named scenes: functions with keyword overrides, shared by the CLI, demos, tests and benchmarks."""
from __future__ import annotations

import math

from .presets import DEFAULT_PRESET, preset as _preset
from .scene import (LATTICE_TOL, DampingZone, FluidBlock, ForceGauge, Material, Numerics, PressureProbe, Scene,
                    Sensor, Slope, SolidBox, SurgeFront, Tank, WaveGauge, WaveMaker, resolve_aliases, whole_spacings)
from .waves import LinearWave, PistonMotion


def _finite(**values):
    """Refuse a size, time or wave parameter that is not a finite number, naming it (None means "default")."""
    for name, v in values.items():
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{name}={v!r} must be a finite number (SI units: m, s)")


def _numerics(numerics, variant, overrides, preset, kinds=()):
    """The scene's Numerics: `numerics` as given, or else the named `preset` (None: presets.DEFAULT_PRESET) with
    its settings for these scene kinds (taisph.presets); then the caller's keyword overrides, `variant` (the
    paper's ISPH variant, standard or corrected) being the old name of kernel_gradient (NUMERICS_ALIASES)."""
    from dataclasses import replace
    if variant is not None:
        overrides = {**overrides, "variant": variant}
    if numerics is not None:
        if preset is not None:
            raise ValueError(f"give numerics= or preset= (got both, preset={preset!r}): a preset is a whole set of "
                             f"numerics; change single fields by keyword (e.g. courant=0.2)")
        return replace(numerics, **resolve_aliases(overrides))
    name = DEFAULT_PRESET if preset is None else preset
    return Numerics.from_preset(name, **{**_kind_settings(name, kinds), **resolve_aliases(overrides)})


def _kind_settings(preset: str, kinds) -> dict:
    """The settings the preset adds for these scene kinds (Preset.scene_settings), later kinds winning."""
    settings = {}
    for kind in kinds:
        settings.update(_preset(preset).scene_settings.get(kind, {}))
    return settings


def hydrostatic(dim: int = 2, dx: float = 0.04, depth: float = 0.8, length: float = 0.8, width: float = 0.4,
                freeboard: float = 0.2, t_end: float = 10.0, variant: str | None = None,
                preset: str | None = None,
                numerics: Numerics | None = None, material: Material | None = None, **numerics_overrides) -> Scene:
    """Still water of `depth` (m) in a tank `length` (m) long (and `width` (m) wide in 3D).

    Probe `bed` sits at the middle of the bed and probe `side` on the left wall at half depth; the exact answer
    is p(z) = rho0 g (depth - z). Sensor `bed_sensor` is the paper's estimate (Eqs. 21-22) at the middle of the
    bed. Gauge `surface` reads the free-surface elevation above the middle of the tank (exact: `depth`). Force
    `bed_force` is the force on the bed's wall layers (exact: the water's weight, rho0 g depth length [width]).

    `preset` names the formulation (taisph.presets; None: the scene's default, here "projection"); `numerics`
    gives one field by field instead; keywords change single fields of either.

    The artificial viscosity defaults to 0.01 (Scene.nu_artificial, the preset's "hydrostatic" setting), as in
    the wave scenes: without it a surface mode grows and the tank blows up; with it the kinetic energy decays
    (docs/stability.md, the stability suite).
    """
    _finite(dx=dx, depth=depth, length=length, width=width, freeboard=freeboard, t_end=t_end)
    numerics = _numerics(numerics, variant, numerics_overrides, preset, ("hydrostatic",))
    horizontal = (length,) if dim == 2 else (length, width)
    if dim not in (2, 3):
        raise ValueError(f"dim={dim!r} must be 2 or 3")
    lo = (0.0,) * dim
    tank = Tank(lo=lo, hi=horizontal + (depth + freeboard,))
    water = FluidBlock(lo=lo, hi=horizontal + (depth,))
    bed = PressureProbe("bed", tuple(0.5 * s for s in horizontal) + (0.0,))
    side = PressureProbe("side", (0.0,) + tuple(0.5 * s for s in horizontal[1:]) + (0.5 * depth,))
    surface = WaveGauge("surface", tuple(0.5 * s for s in horizontal))
    sensor = Sensor("bed_sensor", tuple(0.5 * s for s in horizontal) + (0.0,), normal="+z")
    deep = 4 * dx * numerics.h_factor  # below every wall layer
    bed_force = ForceGauge("bed_force", lo=tuple(-deep for _ in horizontal) + (-deep,),
                           hi=tuple(s + deep for s in horizontal) + (0.0,))
    return Scene(name="hydrostatic", dim=dim, dx=dx, tank=tank, fluid=(water,), probes=(bed, side),
                 gauges=(surface,), sensors=(sensor,), forces=(bed_force,), material=material or Material(),
                 numerics=numerics, t_end=t_end)


def dam_break(dim: int = 2, a: float = 0.146, dx: float | None = None, width: float | None = None,
              t_end: float | None = None, variant: str | None = None, preset: str | None = None,
              numerics: Numerics | None = None, material: Material | None = None, **numerics_overrides) -> Scene:
    """A water column a x 2a (m) released at t = 0 on a dry bed against the left wall of a tank 4a long and 3a
    high (Koshizuka & Oka 1996, a = 0.146 m; Martin & Moyce 1952 with n^2 = 2). In 3D the column spans the
    tank's `width` (default a). dx defaults to a/20; t_end to T = t sqrt(2g/a) = 3.5, after the front reaches
    the far wall (T ~ 3.2).

    Front `front`: the surge front x on the bed, from the left wall (Z = front / a). Probe `wall` and sensor
    `wall_sensor` sit on the far wall at height a/10; force `far_wall` is the force on the far wall.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim={dim!r} must be 2 or 3")
    _finite(a=a, dx=dx, width=width, t_end=t_end)
    if not a > 0:
        raise ValueError(f"a={a!r} must be a positive column width (m)")
    dx = a / 20 if dx is None else dx
    if not (isinstance(dx, (int, float)) and 0 < dx <= a / 4):
        raise ValueError(f"dx={dx!r} must resolve the column a = {a} m with at least 4 particles: use dx <= {a / 4:g}")
    if whole_spacings(4 * a, dx) is None:   # the tank is 4a long: a gap at the far wall otherwise
        n_a = a / dx
        k = max(4, round(n_a))
        raise ValueError(f"dx={dx!r} is a / {n_a:.4f}: the tank's 4a = {4 * a:g} m is then no whole number of "
                         f"spacings and the far wall would stand off the water; use dx = a / n, e.g. a / {k} = "
                         f"{a / k:.6g} m")
    g = (material or Material()).g
    if t_end is None:
        t_end = 3.5 / (2 * g / a) ** 0.5 if g > 0 else 1.0
    numerics = _numerics(numerics, variant, numerics_overrides, preset)
    width = a if width is None else width
    across = () if dim == 2 else (width,)
    mid = () if dim == 2 else (0.5 * width,)
    lo = (0.0,) * dim
    tank = Tank(lo=lo, hi=(4 * a,) + across + (3 * a,))
    column = FluidBlock(lo=lo, hi=(a,) + across + (2 * a,))
    wall_point = (4 * a,) + mid + (0.1 * a,)
    deep = 4 * dx * numerics.h_factor
    far = ForceGauge("far_wall", lo=(4 * a,) + tuple(-deep for _ in across) + (-deep,),
                     hi=(4 * a + deep,) + tuple(w + deep for w in across) + (3 * a,))
    return Scene(name="dam_break", dim=dim, dx=dx, tank=tank, fluid=(column,),
                 probes=(PressureProbe("wall", wall_point),), fronts=(SurgeFront("front", origin=0.0),),
                 sensors=(Sensor("wall_sensor", wall_point, normal="-x"),), forces=(far,),
                 material=material or Material(), numerics=numerics, t_end=t_end)



# The far-wall pressure sensors of Marrone et al. (2011) / De Courcy et al. (2024): heights (m) above the bed
MARRONE_SENSORS = (("P1", 0.006), ("P2", 0.030), ("P3", 0.060), ("P4", 0.160))


def dam_break_wall(dim: int = 2, H: float = 0.6, dx: float | None = None, t_end: float | None = None,
                   variant: str | None = None, preset: str | None = None, numerics: Numerics | None = None,
                   material: Material | None = None, **numerics_overrides) -> Scene:
    """The dam break of Zhou et al. (1999) / Marrone et al. (2011): a column 2H wide and H high (H = 0.6 m) at
    the left of a tank 5.366H long (rounded to whole spacings) and 3H high, whose surge hits the far wall.

    Probes P1-P4 sit on the far wall at 6, 30, 60 and 160 mm above the bed (the sensors of Marrone et al. 2011,
    scaled with H), reading the pressure at the face; their reference is the incompressible delta-SPH of
    De Courcy et al. 2024 at H/dx = 400 (tests/data/decourcy_2024_P*.csv, p/(rho g H) against t sqrt(g/H)).
    Front `front`: the surge front on the bed. dx defaults to H/40; t_end to t sqrt(g/H) = 7.
    """
    if dim != 2:
        raise ValueError(f"dim={dim!r}: the Zhou/Marrone dam break is a 2D case (dim=2)")
    _finite(H=H, dx=dx, t_end=t_end)
    if not H > 0:
        raise ValueError(f"H={H!r} must be a positive column height (m)")
    dx = H / 40 if dx is None else dx
    if not (isinstance(dx, (int, float)) and 0 < dx <= H / 10):
        raise ValueError(f"dx={dx!r} must resolve the column H = {H} m with at least 10 particles: use dx <= {H / 10:g}")
    for name, side in (("column height H", H), ("column width 2H", 2 * H)):
        if whole_spacings(side, dx) is None:
            raise ValueError(f"dx={dx!r}: the {name} = {side:g} m is no whole number of spacings; use dx = H / n, "
                             f"e.g. H / {max(10, round(H / dx))} = {H / max(10, round(H / dx)):.6g} m")
    length = round(5.366 * H / dx) * dx
    g = (material or Material()).g
    if t_end is None:
        t_end = 7.0 / (g / H) ** 0.5 if g > 0 else 1.0
    numerics = _numerics(numerics, variant, numerics_overrides, preset)
    tank = Tank(lo=(0.0, 0.0), hi=(length, 3 * H))
    column = FluidBlock(lo=(0.0, 0.0), hi=(2 * H, H))
    probes = tuple(PressureProbe(name, (length, z / 0.6 * H)) for name, z in MARRONE_SENSORS)
    return Scene(name="dam_break_wall", dim=2, dx=dx, tank=tank, fluid=(column,), probes=probes,
                 fronts=(SurgeFront("front", origin=0.0),), material=material or Material(), numerics=numerics,
                 t_end=t_end)

# Gauges for separating incident and reflected waves sit at these fractions of a wavelength from the first one
# (Mansard & Funke 1980: x12 ~ L/10, L/6 < x13 < L/3, x13 not L/5 or 3L/10).
REFLECTION_SPACING = (0.0, 0.1, 0.25)




def wave_flume(dim: int = 2, H: float = 0.125, T: float = 1.4, depth: float = 0.8, dx: float = 0.04,
               absorber: str = "damping", working_length: float = 3.8, damping_length: float | None = None,
               sigma_max: float = 10.0, slope: float = 1 / 20, width: float = 0.4, freeboard: float | None = None,
               ramp_periods: float = 2.0, second_order: bool = False, gauges: tuple = (1.0, 2.0, 3.0, 3.75),
               t_end: float = 14.0, variant: str | None = None, preset: str | None = None,
               numerics: Numerics | None = None, material: Material | None = None, _kinds: tuple = (),
               **numerics_overrides) -> Scene:
    """A numerical wave flume (Sec. 3.1 of Zheng et al. 2014): a piston paddle (Biesel's stroke for the regular
    wave H (m), T (s) in `depth` (m), ramped over `ramp_periods`) at the left, `working_length` (m) of flat bed,
    then an absorber: "damping" (a damping zone of `damping_length`, default one wavelength, with `sigma_max`
    1/s) or "slope" (the paper's plane beach of `slope`, default 1:20; the tank then runs on for
    (depth + H)/slope, 18.5 m at the defaults).

    x is measured in the tank from its left end; the paddle face rests at x_p = scene.wave_maker.x. Gauges:
    `g{s in cm}` (g100, g200, ...) at each distance s of `gauges` (m from the paddle), `L1` one wavelength
    from it, and `r0`, `r1`, `r2` for reflection analysis at 3.0 m + (0, L/10, L/4) (the plate's position in
    the paper; fixed, so working_length must exceed 3.0 m + L/4). An explicit `numerics` is used as given
    (with `variant` and the keyword overrides): set its artificial_viscosity yourself (a warning says so when
    it is 0). 3D: `width` (m) wide, gauges on the centre line.

    Numerics: the preset's (None: the default, "projection", closer to the target wave over 40 periods than
    "density_source" in fewer steps, docs/stability.md) with its "wave_flume" settings: the pressure is solved
    half a step ahead (predictor="half"): the paper's full-step predictor damps a wave by (pi/2) omega dt per
    period (docs/stability.md, wave height); and an artificial viscosity of 0.02 (Scene.nu_artificial):
    without one the surface next to the paddle disorders and the run fails within three periods at full height
    (docs/stability.md, wave paddle), and 0.01 no longer holds it once the predictor's damping is gone. With
    absorber="slope" also its "slope" setting, the particle contact rule at 0.5 dx (Numerics.particle_contact):
    without it the waves breaking on the shoreline stack particles into a clump the solve cannot handle
    (docs/stability.md, clumps); the damping zone has no breaking, and the rule would lengthen its waves."""
    if not isinstance(dim, int) or dim not in (2, 3):
        raise ValueError(f"dim={dim!r} must be 2 or 3")
    if absorber not in ("damping", "slope"):
        raise ValueError(f"absorber={absorber!r} is not known: choose 'damping' or 'slope'")
    _finite(H=H, T=T, depth=depth, dx=dx, working_length=working_length, damping_length=damping_length,
            sigma_max=sigma_max, slope=slope, width=width, freeboard=freeboard, ramp_periods=ramp_periods,
            t_end=t_end, **{f"gauges[{k}]": g for k, g in enumerate(gauges)})
    if not (isinstance(dx, (int, float)) and 0 < dx <= depth / 8):
        raise ValueError(f"dx={dx!r} must resolve the depth {depth} m with at least 8 particles: use dx <= "
                         f"{depth / 8:g}")
    n_depth = depth / dx
    if abs(n_depth - round(n_depth)) > 1e-6 * max(1.0, n_depth):
        n = max(8, round(n_depth))
        raise ValueError(f"dx={dx!r} does not divide the depth {depth} m ({n_depth:.3f} spacings): the lattice would "
                         f"stand the water {math.floor(n_depth) * dx:.4f} m deep instead; use dx = depth / n, e.g. "
                         f"{depth / n:.6g} or {depth / (n + 1):.6g} m")
    g = (material or Material()).g
    wave = LinearWave(H=H, T=T, d=depth, g=g)
    wave.check()  # breaking by steepness or depth: ValueError naming the limit
    L = wave.L
    stroke = PistonMotion(wave, ramp_periods=ramp_periods, second_order=second_order).stroke
    if numerics is not None and numerics.artificial_viscosity == 0 \
            and "artificial_viscosity" not in numerics_overrides:
        import warnings
        warnings.warn("wave_flume: the Numerics given has artificial_viscosity = 0; regular waves at full height "
                      "then disorder next to the paddle within about three periods (docs/stability.md, wave paddle). "
                      "Pass artificial_viscosity=0.02 (the scene's default) unless that is what you test.",
                      UserWarning, stacklevel=2)
    # _kinds: the scene kinds a scene built on the flume adds (plate_impact's), their preset settings last
    numerics = _numerics(numerics, variant, numerics_overrides, preset,
                         ("wave_flume",) + (("slope",) if absorber == "slope" else ()) + tuple(_kinds))
    room = math.ceil((0.5 * stroke + 2 * dx) / dx) * dx  # behind the paddle at full retraction, 2 dx spare
    x_p = room + numerics.support_layers * dx  # the paddle is as thick as the tank's walls
    length, damping, beach = _flume_absorber(absorber, x_p + working_length, L if damping_length is None else
                                             damping_length, sigma_max, slope, depth + H)
    length = math.ceil(length / dx - 1e-9) * dx  # a whole number of spacings: no gap at the far wall
    if freeboard is None:
        freeboard = max(0.5 * depth, 3 * H)
    across = () if dim == 2 else (width,)
    mid = () if dim == 2 else (0.5 * width,)
    tank = Tank(lo=(0.0,) * dim, hi=(length,) + across + (depth + freeboard,))
    water = FluidBlock(lo=(x_p,) + (0.0,) * (dim - 1), hi=(length,) + across + (depth,))
    wave_gauges = tuple(WaveGauge(name, (x_p + s,) + mid)
                        for name, s in _flume_gauge_points(gauges, L, 0.5 * stroke + dx, working_length))
    return Scene(name="wave_flume", dim=dim, dx=dx, tank=tank, fluid=(water,), gauges=wave_gauges,
                 wave_maker=WaveMaker(x=x_p, H=H, T=T, ramp_periods=ramp_periods, second_order=second_order),
                 damping=damping, slope=beach, material=material or Material(), numerics=numerics, t_end=t_end)


# The paper's sensor layout (Fig. 3 of Zheng et al. 2014): 5 x 5, 15 cm apart, the outer ones 7.5 cm from the
# edges of the 0.75 m plate. Positions are (along x from the plate's leading edge, across y from its centre line).
PAPER_SENSORS = tuple((0.075 + 0.15 * row, -0.3 + 0.15 * col) for row in range(5) for col in range(5))


def _flume_absorber(absorber: str, x_abs: float, damping_length: float, sigma_max: float, slope: float,
                    crest: float):
    """(the flume's length before rounding to whole dx, its DampingZone or None, its Slope or None) for an
    absorber starting at x_abs: a damping zone damping_length long, or a beach of rise `slope` up to the crest
    height above the bed (so the run-up stays on it)."""
    if absorber == "damping":
        length = x_abs + damping_length
        return length, DampingZone(x_abs, length, sigma_max), None
    if not 0 < slope <= 1:
        raise ValueError(f"slope={slope!r} must be a rise over run in (0, 1], e.g. 1/20")
    return x_abs + crest / slope, None, Slope(x_abs, slope)


def _flume_gauge_points(gauges, L: float, near: float, working_length: float) -> list:
    """(name, distance from the paddle) of the flume's gauges: g<cm> at `gauges`, L1 one wavelength out and the
    reflection gauges r0-r2; each beyond `near` (the stroke's reach) and within the working length."""
    points = [(f"g{round(s * 100)}", s) for s in gauges] + [("L1", L)] + \
             [(f"r{i}", 3.0 + f * L) for i, f in enumerate(REFLECTION_SPACING)]
    names = [name for name, _ in points]
    if len(set(names)) != len(names):
        raise ValueError(f"gauges={tuple(gauges)} gives gauge names {names} that are not unique (g + the distance "
                         f"in cm; L1 and r0-r2 are reserved): space the gauges at least 1 cm apart")
    for name, s in points:
        if s <= near:
            raise ValueError(f"gauge {name!r} at {s:g} m from the paddle lies within its stroke plus dx "
                             f"({near:.3f} m): put it further out")
        if not 0 < s < working_length:
            raise ValueError(f"gauge {name!r} at {s:g} m from the paddle lies outside the flume's working "
                             f"length {working_length:g} m (in the absorber or beyond): lengthen working_length")
    return points


def sensor_number(row: int, col: int) -> int:
    """The number of the sensor in `row` (0 at the leading, seaward edge) and `col` (0 at the lowest y) of the
    paper's 5 x 5 layout: 5 row + col + 1, so 1 is the seaward corner at low y, 13 the plate's centre."""
    return 5 * row + col + 1


def mirror_sensor(number: int) -> int:
    """The sensor that the centre-line symmetry maps `number` onto (col -> 4 - col)."""
    row, col = divmod(number - 1, 5)
    return sensor_number(row, 4 - col)


def plate_impact(dim: int = 3, H: float = 0.125, T: float = 1.4, depth: float = 0.8, dx: float = 0.05,
                 clearance: float | None = None, plate_x: float = 3.0, plate_length: float = 0.75,
                 plate_width: float = 0.75, thickness: float | None = None, width: float | None = None,
                 symmetry: bool = False, plate: bool = True, sensors: tuple | None = None,
                 working_length: float = 3.8, absorber: str = "damping", ramp_periods: float = 2.0,
                 t_end: float = 14.0, variant: str | None = None, preset: str | None = None,
                 numerics: Numerics | None = None, material: Material | None = None, **numerics_overrides) -> Scene:
    """Regular waves slamming the underside of a fixed horizontal plate (Sec. 3.2 of Zheng et al. 2014): the
    `wave_flume` (H, T, depth, absorber, working_length, ramp as there) with a plate `plate_length` x
    `plate_width` (m; 0.75 x 0.75) whose underside is `clearance` (m, >= 0; None: 0.3 H) above still water and whose
    leading edge is `plate_x` (m) from the paddle, centred across a flume `width` (m) wide. The plate is a
    solid `thickness` (m; None: 2 dx, a wall layer on each face, which is all the kernel support of the water
    under it needs) on its own lattice.

    Sensors `s1`..`s25` (the paper's Eqs. 21-22 on a 2h patch) and probes `p1`..`p25` (Shepard-normalised)
    under the plate at `sensors` ((along x from the leading edge, across y from the centre line) in m; None:
    the paper's 5 x 5 layout, numbered by `sensor_number`); force `uplift` on the plate (`uplift_z` is the
    uplift). The probes leave out the hydrostatic term rho g (z_j - z_probe), which across an air gap would
    read suction, and the walls default to wall_wet = "contact" for the same reason (pressure.py). Gauges
    g100, g200, L1 as in the flume, and g<plate_x in cm> at the plate's leading edge (g300).
    `symmetry`: model the half y >= 0 of the flume, the centre line a plane of symmetry (Scene.mirror: mirror
    ghosts of the water, walls and plate near it, so the water there sees the other half as it would be),
    keeping the sensors with y >= 0 (the centre-line ones read their half patch) and the uplift of the plate's
    half; `mirror_sensor` gives the twin of a sensor that is left out. `plate=False` removes the plate (and its
    sensors) to measure the incident wave at its position. 2D: the plate is a strip across the flume, the
    sensors those on its centre line.

    Numerics: the preset's (None: the default, "projection", whose plate loads converge in dt once the free
    surface is held at rho0 g dx/2: docs/stability.md) with its "wave_flume" and "plate" settings (the pressure
    solved half a step ahead, artificial viscosity 0.02, wall_wet="contact", and with the projection
    surface_pressure="half_spacing"), and in 2D its
    "plate_strip" ones (plate_contact=0.2: the contact rule at the strip's underside; every plate has it at its
    top and sides). The paper's full-step predictor (predictor="full", artificial_viscosity=0.01) brings the
    wave to the plate 10.7 % low (2D, dx = 0.05 m, plate removed), against 4.5 % with the half step.

    Default width: the paper gives none, and its 231,424 particles fit no plausible width at dx = 5 cm with
    its 5 m domain. 1.5 m = 2 B leaves B/2 of water beside the plate on each side, so the water that the
    plate pushes sideways escapes as around a deck in open water instead of being channelled. `width=None`
    takes the even number of spacings nearest 1.5 m (1.5 m at dx = 0.05 m, 1.44 m at 0.08 m), so that the
    whole flume and its half (`symmetry`) are whole numbers of dx: a side that is not leaves a gap at the far
    wall that the water collapses into (Scene refuses it)."""
    import warnings
    from dataclasses import replace

    if not isinstance(dim, int) or dim not in (2, 3):
        raise ValueError(f"dim={dim!r} must be 2 or 3")
    _finite(H=H, T=T, depth=depth, dx=dx, clearance=clearance, plate_x=plate_x, plate_length=plate_length,
            plate_width=plate_width, thickness=thickness, width=width, working_length=working_length,
            ramp_periods=ramp_periods, t_end=t_end)
    width = _plate_flume_width(dim, dx, width, symmetry)
    clearance = 0.3 * H if clearance is None else clearance
    _check_plate_placement(H, T, depth, dx, clearance, plate_x, plate_length, plate_width, ramp_periods,
                           (material or Material()).g)
    if symmetry and sensors is not None:
        raise ValueError("symmetry=True reads the sensors at y < 0 from their mirror twins, which needs the paper's "
                         "layout: leave sensors=None, or model the whole width")
    base = wave_flume(dim=dim, H=H, T=T, depth=depth, dx=dx, absorber=absorber, working_length=working_length,
                      width=0.5 * width if symmetry else width, ramp_periods=ramp_periods,
                      gauges=(1.0, 2.0, plate_x),
                      t_end=t_end, variant=variant, preset=preset, numerics=numerics, material=material,
                      _kinds=("plate",) + (("plate_strip",) if dim == 2 else ()), **numerics_overrides)
    x_p = base.wave_maker.x
    box, y_c = _plate_box(base, dim, dx, x_p + plate_x, plate_length, plate_width, depth + clearance, thickness,
                          clearance, width, symmetry, plate_x, working_length)
    found = _plate_sensors(sensors, dim, symmetry, plate_length, plate_width, (x_p + plate_x, y_c, box.lo[-1]))
    gauges = tuple(replace(g, position=(g.position[0],) + (() if dim == 2 else (y_c,))) for g in base.gauges
                   if not g.name.startswith("r"))
    if 0 < clearance < dx and plate:
        warnings.warn(f"plate_impact: the clearance {clearance:g} m between still water and the plate is under "
                      f"dx = {dx:g} m, so the air gap is under-resolved (the paper's own dx = 5 cm run has this): "
                      f"the first contact comes early and the impact is smeared", UserWarning, stacklevel=2)
    mirror = symmetry and dim == 3   # the centre line a plane of mirror ghosts (taisph.mirror), not a wall
    if not plate:
        return replace(base, name="plate_impact", gauges=gauges, mirror=mirror)
    uplift = ForceGauge("uplift", lo=box.lo, hi=box.hi)  # the plate's particles lie inside its box
    return replace(base, name="plate_impact", gauges=gauges, solids=(box,), mirror=mirror,
                   sensors=tuple(Sensor(f"s{n}", pos, normal="-z") for n, pos in found),
                   probes=tuple(PressureProbe(f"p{n}", pos, hydrostatic=False) for n, pos in found),
                   forces=(uplift,))


def _check_plate_placement(H, T, depth, dx, clearance, plate_x, plate_length, plate_width, ramp_periods, g):
    """The plate's underside at or above still water, its sides positive, its leading edge beyond the paddle's
    stroke plus 2 dx."""
    if not (isinstance(clearance, (int, float)) and clearance >= 0):
        raise ValueError(f"clearance={clearance!r} puts the plate's underside below still water, inside the water "
                         f"at rest: give a clearance >= 0 m (0: the underside touches still water; the paper's is "
                         f"0.3 H = {0.3 * H:g} m)")
    if not plate_length > 0 or not plate_width > 0:
        raise ValueError(f"the plate {plate_length!r} x {plate_width!r} m must have positive sides")
    near = 0.5 * PistonMotion(LinearWave(H=H, T=T, d=depth, g=g), ramp_periods=ramp_periods).stroke + 2 * dx
    if not plate_x > near:
        raise ValueError(f"plate_x={plate_x!r} m puts the plate's leading edge within the paddle's stroke plus "
                         f"2 dx ({near:.3f} m from the paddle): move it further out")


def _plate_flume_width(dim: int, dx, width, symmetry: bool):
    """The flume's width (m) for plate_impact: None takes the even number of spacings nearest 1.5 m (3D; 1.5 m in
    2D, where it is unused); a given width must be a whole number of dx, and with symmetry its half too."""
    if width is None:
        return 2 * math.floor(0.75 / dx + 0.5) * dx if dim == 3 and isinstance(dx, (int, float)) and dx > 0 else 1.5
    if dim == 3 and isinstance(dx, (int, float)) and dx > 0 and isinstance(width, (int, float)):
        step = 2 * dx if symmetry else dx   # the modelled half must be whole too
        if whole_spacings(width, step) is None:
            lo_n = max(1, math.floor(width / step + LATTICE_TOL))
            what = "its half (symmetry=True) must be a whole number of dx" if symmetry else \
                "the flume must be a whole number of dx"
            raise ValueError(f"width={width!r} m is {width / dx:.3f} spacings of dx = {dx:g} m: {what}, or the water "
                             f"collapses into a gap at the far wall; use e.g. {lo_n * step:.6g} or "
                             f"{(lo_n + 1) * step:.6g} m, or width=None")
    return width


def _plate_box(base, dim, dx, x_lead, plate_length, plate_width, lo_z, thickness, clearance, width, symmetry,
               plate_x, working_length):
    """The plate's SolidBox (its leading edge at x_lead, underside at lo_z) and the flume's centre line y_c (None
    in 2D), after checking that it fits the flume: thick enough for a wall layer on each face, before the
    absorber, below the tank's top, no wider than the flume."""
    thickness = 2 * dx if thickness is None else thickness
    if not thickness >= 2 * dx * (1 - 1e-9):
        raise ValueError(f"thickness={thickness!r} m is under 2 dx = {2 * dx:g} m: the plate then has no wall layer "
                         f"on each face; use thickness >= {2 * dx:g} m or refine dx")
    if plate_x + plate_length > working_length + 1e-9:
        raise ValueError(f"the plate runs from {plate_x:g} to {plate_x + plate_length:g} m from the paddle, beyond "
                         f"the working length {working_length:g} m (the absorber starts there): lengthen "
                         f"working_length to >= {plate_x + plate_length:g} m or move the plate")
    if lo_z + thickness > base.tank.hi[-1] + 1e-9:
        raise ValueError(f"the plate's top {lo_z + thickness:g} m lies above the tank ({base.tank.hi[-1]:g} m high): "
                         f"lower the clearance {clearance:g} m or the thickness {thickness:g} m")
    if dim == 3:
        y_c = 0.0 if symmetry else 0.5 * width
        if plate_width > width + 1e-9:
            raise ValueError(f"plate_width={plate_width:g} m is wider than the flume width={width:g} m: the plate "
                             f"must fit across the flume")
        y_lo = 0.0 if symmetry else y_c - 0.5 * plate_width
        across_lo, across_hi = (y_lo,), (y_c + 0.5 * plate_width,)
    else:
        y_c, across_lo, across_hi = None, (), ()
    box = SolidBox(lo=(x_lead,) + across_lo + (lo_z,), hi=(x_lead + plate_length,) + across_hi +
                   (lo_z + thickness,))
    return box, y_c


def _plate_sensors(sensors, dim, symmetry, plate_length, plate_width, origin):
    """(number, position) of each sensor modelled: the paper's 5 x 5 layout (scaled to the plate) or `sensors`
    ((along x from the leading edge, across y from the centre line) in m), on the underside whose leading edge
    on the centre line is origin = (x, y_c, z); a 2D strip keeps the centre line's, a half (symmetry) y >= 0."""
    x0, y_c, lo_z = origin
    layout = PAPER_SENSORS if sensors is None else tuple(tuple(float(v) for v in s) for s in sensors)
    if sensors is None and (abs(plate_length - 0.75) > 1e-9 or abs(plate_width - 0.75) > 1e-9):
        # the paper's layout scaled to the plate: same relative positions
        layout = tuple((x / 0.75 * plate_length, y / 0.75 * plate_width) for x, y in PAPER_SENSORS)
    found = []
    for n, pos in enumerate(layout, start=1):
        if len(pos) != 2:
            raise ValueError(f"sensor {n}: {pos} must be (along x from the leading edge, across y) in m")
        sx, sy = pos
        if not (0 <= sx <= plate_length and abs(sy) <= 0.5 * plate_width):
            raise ValueError(f"sensor {n} at ({sx:g}, {sy:g}) m lies off the plate, whose underside spans 0-"
                             f"{plate_length:g} m from the leading edge and +-{0.5 * plate_width:g} m across: put "
                             f"it on the plate")
        if dim == 2 and abs(sy) > 1e-9:
            continue  # a 2D plate is a strip: only the centre-line sensors
        if dim == 3 and symmetry and sy < -1e-9:
            continue  # its twin mirror_sensor(n) is in the model
        found.append((n, (x0 + sx,) + (() if dim == 2 else (y_c + sy,)) + (lo_z,)))
    return found


SCENES = {
    "hydrostatic": (hydrostatic, "still water in a tank; probe 'bed' against p = rho g d"),
    "dam_break": (dam_break, "a x 2a water column collapsing on a dry bed; front 'front' against Martin & Moyce"),
    "dam_break_wall": (dam_break_wall, "Zhou/Marrone dam break, 2H x H column; far-wall probes P1-P4 against "
                                       "De Courcy et al. 2024"),
    "wave_flume": (wave_flume, "regular waves from a piston paddle; gauges along the flume against linear theory"),
    "plate_impact": (plate_impact, "regular waves slamming a horizontal plate 0.3H above still water; 25 sensors"),
}


def get(name: str, **kwargs) -> Scene:
    if name not in SCENES:
        raise ValueError(f"scene {name!r} is not known: choose one of {', '.join(SCENES)}")
    return SCENES[name][0](**kwargs)
