"""Named scenes: functions with keyword overrides, shared by the CLI, demos, tests and benchmarks."""
from __future__ import annotations

from .scene import (FluidBlock, Fluid, ForceGauge, Numerics, PressureProbe, Scene, Sensor, SurgeFront, Tank,
                    WaveGauge)


def hydrostatic(dim: int = 2, dx: float = 0.04, depth: float = 0.8, length: float = 0.8, width: float = 0.4,
                freeboard: float = 0.2, t_end: float = 10.0, variant: str = "corrected",
                numerics: Numerics | None = None, material: Fluid | None = None, **numerics_overrides) -> Scene:
    """Still water of `depth` (m) in a tank `length` (m) long (and `width` (m) wide in 3D).

    Probe `bed` sits at the middle of the bed and probe `side` on the left wall at half depth; the exact answer
    is p(z) = rho0 g (depth - z). Sensor `bed_sensor` is the paper's estimate (Eqs. 21-22) at the middle of the
    bed. Gauge `surface` reads the free-surface elevation above the middle of the tank (exact: `depth`). Force
    `bed_force` is the force on the bed's wall layers (exact: the water's weight, rho0 g depth length [width]).
    """
    if numerics is None:
        numerics = Numerics(variant=variant, **numerics_overrides)
    elif numerics_overrides or variant != numerics.variant:
        from dataclasses import replace
        numerics = replace(numerics, variant=variant, **numerics_overrides)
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
                 gauges=(surface,), sensors=(sensor,), forces=(bed_force,), material=material or Fluid(),
                 numerics=numerics, t_end=t_end)


def dam_break(dim: int = 2, a: float = 0.146, dx: float | None = None, width: float | None = None,
              t_end: float | None = None, variant: str = "corrected", numerics: Numerics | None = None,
              material: Fluid | None = None, **numerics_overrides) -> Scene:
    """A water column a x 2a (m) released at t = 0 on a dry bed against the left wall of a tank 4a long and 3a
    high (Koshizuka & Oka 1996, a = 0.146 m; Martin & Moyce 1952 with n^2 = 2). In 3D the column spans the
    tank's `width` (default a). dx defaults to a/20; t_end to T = t sqrt(2g/a) = 3.5, after the front reaches
    the far wall (T ~ 3.2).

    Front `front`: the surge front x on the bed, from the left wall (Z = front / a). Probe `wall` and sensor
    `wall_sensor` sit on the far wall at height a/10; force `far_wall` is the force on the far wall.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim={dim!r} must be 2 or 3")
    if not a > 0:
        raise ValueError(f"a={a!r} must be a positive column width (m)")
    dx = a / 20 if dx is None else dx
    if not (isinstance(dx, (int, float)) and 0 < dx <= a / 4):
        raise ValueError(f"dx={dx!r} must resolve the column a = {a} m with at least 4 particles: use dx <= {a / 4:g}")
    g = (material or Fluid()).g
    if t_end is None:
        t_end = 3.5 / (2 * g / a) ** 0.5 if g > 0 else 1.0
    if numerics is None:
        numerics = Numerics(variant=variant, **numerics_overrides)
    else:
        from dataclasses import replace
        numerics = replace(numerics, variant=variant, **numerics_overrides)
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
                 material=material or Fluid(), numerics=numerics, t_end=t_end)


SCENES = {
    "hydrostatic": (hydrostatic, "still water in a tank; probe 'bed' against p = rho g d"),
    "dam_break": (dam_break, "a x 2a water column collapsing on a dry bed; front 'front' against Martin & Moyce"),
}


def get(name: str, **kwargs) -> Scene:
    if name not in SCENES:
        raise ValueError(f"scene {name!r} is not known: choose one of {', '.join(SCENES)}")
    return SCENES[name][0](**kwargs)
