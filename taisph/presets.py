"""Named formulations: complete sets of numerics that a scene picks by name (`scenes.*(preset=...)`).

A preset is the Numerics a run starts from (`settings`, the fields it sets; the rest keep their dataclass
defaults, which are the default preset's) plus the scene-specific additions it needs (`scene_settings`, keyed
by the scene kinds that `taisph.scenes` names). `Numerics.from_preset(name, **overrides)` builds one; a run
file records the preset's name (`Numerics.preset`) beside the fully resolved fields. Measurements behind every
choice: docs/stability.md (impact pressure against dt) and docs/method.md.

This module is data only: it imports nothing from taisph.
"""
from __future__ import annotations

from dataclasses import dataclass, field

DEFAULT_PRESET = "projection"   # every named scene's too (the flume was the last to move: docs/stability.md)
CUSTOM = "custom"   # the label of numerics given field by field (and of run files written before presets existed)


@dataclass(frozen=True)
class Preset:
    name: str
    summary: str
    cites: str
    settings: dict = field(default_factory=dict)
    scene_settings: dict = field(default_factory=dict)   # scene kind -> settings added when the scene is built


# The scene-specific settings that the projection and the density-source formulations both keep, each
# measured (docs/stability.md): still water takes an artificial viscosity (without it a surface mode grows
# from 7-10 s); the wave scenes solve the pressure half a step ahead (the paper's full-step predictor damps a
# wave by (pi/2) omega dt a period and brought the wave to the plate 10.7 % low) with an artificial viscosity
# of 0.02 (next to the paddle); the slope's breaking shoreline takes the particle contact rule; a plate's
# walls are unknowns only where water touches it (a dry plate reads 0, not suction across the air gap); and a
# 2D strip holds water 0.2 dx off the plate's underside (at dx = 0.025 m water crept into the plate's lowest
# layer and broke the solve; at 0.04-0.05 m the margin changed the loads by less than their standard errors,
# while in 3D at dx = 0.1 m it cut the peaks by a third, so 3D keeps the underside free).
_STABILISED_SCENES = {
    "hydrostatic": dict(artificial_viscosity=0.01),
    "wave_flume": dict(predictor="half", artificial_viscosity=0.02),
    "slope": dict(particle_contact=0.5),
    "plate": dict(wall_wet="contact"),
    "plate_strip": dict(plate_contact=0.2),
}

# Eq. 11's source with the free surface by Eq. 20 alone and the step its force limit needs (docs/stability.md),
# CG stopped on the relative residual as every run of these formulations was
_EQ11 = dict(source="density", free_surface="density", free_surface_sure_ratio=0.9, courant=0.2, force_factor=0.075,
             cg_stop="relative")

# The projection's plate holds the free surface at the hydrostatic pressure half a spacing below it: with p = 0
# at the surface particles' centres the field's zero sits dx/2 below the surface and a plate meeting the water
# reads rho0 g dx/2 of suction, of the order of the quasi-static load. Not every scene's yet: with g alone in
# the surface value the accelerating surfaces of the dam break and the flume measured worse (docs/stability.md,
# the free surface half a spacing down).
# The projection's flume, and the plate scenes built on it, stop CG on the relative residual: over 40 periods
# (dx = 0.04 m) the physical rule brought the first harmonic at L1 to -5.4 % of H against -2.9 % (3 % asked),
# and tightening either of its tolerances alone by 10-100 times did not restore it (docs/performance.md, the
# stop rule in a wave flume).
_PROJECTION_SCENES = {**_STABILISED_SCENES, "plate": dict(_STABILISED_SCENES["plate"], surface_pressure="half_spacing"),
                      "wave_flume": dict(_STABILISED_SCENES["wave_flume"], cg_stop="relative")}

PRESETS = {
    "projection": Preset(
        name="projection",
        summary="divergence-free projection with the density error corrected in positions, free surface by "
                "Eq. 20 confirmed by open space (in the plate scene held at the hydrostatic pressure half a "
                "spacing below the surface), dt at the velocity CFL (C = 0.25, force limit 0.25 sqrt(h/g))",
        cites="Cummins & Rudman 1999 (J. Comput. Phys. 152); Hu & Adams 2007 (J. Comput. Phys. 227); "
              "Marrone et al. 2010 (SIAM J. Sci. Comput. 32); Monaghan 1992 (force limit)",
        settings=dict(source="projection", density_relaxation=1.0, cg_stop="physical", free_surface="density_open",
                      free_surface_sure_ratio=0.9, courant=0.25, force_factor=0.25),
        scene_settings=_PROJECTION_SCENES,
    ),
    "density_source": Preset(
        name="density_source",
        summary="taisph's previous default: Eq. 11's density-invariance source with gain 1.5, free "
                "surface by Eq. 20, dt = min(0.2 h/u_max, 0.075 sqrt(h/g))",
        cites="Zheng et al. 2014 Eq. 11 (Shao & Lo 2003) with taisph's gain and stabilisers (docs/method.md)",
        settings=dict(_EQ11, density_relaxation=1.5),
        scene_settings=_STABILISED_SCENES,
    ),
    "zheng2014": Preset(
        name="zheng2014",
        summary="the paper's choices exactly: symmetric pressure force (Eq. 18), walls solved like fluid "
                "(Sec. 2.4), Eq. 11 with gain 1, free surface by Eq. 20, the full-step predictor, no shifting, "
                "no wall contact rule, no artificial viscosity, no hydrostatic consistency term; the paper "
                "gives no time-step rule, so it takes the density_source preset's",
        cites="Zheng et al. 2014 (Trans. Nanjing Univ. Aero. Astro. 31(6)), Secs. 2.2-2.4, Eqs. 11, 18, 20",
        settings=dict(_EQ11, density_relaxation=1.0, pressure_gradient="symmetric", wall_rows="fluid",
                      predictor="full", shifting=0.0, wall_contact=0.0, plate_contact=0.0, plate_top_contact=0.0,
                      particle_contact=0.0, artificial_viscosity=0.0, hydrostatic_consistency=False,
                      position_update="trapezoid", wall_particles="all"),
        scene_settings={},
    ),
}


def preset(name: str) -> Preset:
    """The preset called `name`, or a ValueError that lists the known ones."""
    if name not in PRESETS:
        raise ValueError(f"preset={name!r} is not known: choose one of {', '.join(PRESETS)} "
                         f"(`python -m taisph presets` describes them)")
    return PRESETS[name]


def describe() -> str:
    """Every preset with its summary, citations and settings, for the CLI and the README."""
    lines = []
    for p in PRESETS.values():
        mark = " (default)" if p.name == DEFAULT_PRESET else ""
        lines.append(f"{p.name}{mark}: {p.summary}")
        lines.append(f"    cites: {p.cites}")
        lines.append("    sets: " + ", ".join(f"{k}={v!r}" for k, v in p.settings.items()))
        for kind, extra in p.scene_settings.items():
            lines.append(f"    in {kind}: " + ", ".join(f"{k}={v!r}" for k, v in extra.items()))
    return "\n".join(lines)
