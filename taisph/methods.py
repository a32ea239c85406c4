"""Registries of method choices: every selectable method of a step, as a named entry that cites its paper.

A registry is one `Numerics` field whose value names a method (`Registry.field`); its entries are the names the
field accepts, each with what it does and where it comes from. A rule is a stabiliser or contact rule switched
by a number (0 or False: off). `Numerics` takes its allowed values from here (scene.CHOICES), `python -m taisph
methods` lists everything, and the README's table of departures from the paper is generated from it with the
default and the paper's presets (`departures`), so neither can drift from the code. The kernels compile the
chosen entry in through `ti.static` branches.

This module is data only: it imports nothing from taisph.
"""
from __future__ import annotations

from dataclasses import dataclass

ZHENG = "Zheng et al. 2014 (Trans. Nanjing Univ. Aero. Astro. 31(6))"


@dataclass(frozen=True)
class Method:
    name: str
    summary: str
    cites: str


@dataclass(frozen=True)
class Registry:
    field: str      # the Numerics field that picks an entry
    title: str
    where: str      # the code that runs it
    entries: tuple[Method, ...]

    def names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.entries)

    def entry(self, name: str) -> Method:
        for m in self.entries:
            if m.name == name:
                return m
        raise ValueError(f"Numerics.{self.field}={name!r} is not known: choose one of {', '.join(self.names())}")


@dataclass(frozen=True)
class Rule:
    field: str      # the Numerics field: a coefficient (0: off) or a switch
    title: str
    summary: str
    cites: str
    where: str


REGISTRIES = (
    Registry("kernel_gradient", "kernel gradient", "operators.py, pressure.py", (
        Method("corrected", "Khayyer's corrected gradient L_i grad W, L_i the inverse of the kernel's first "
                            "moment (identity where it is ill-conditioned)",
               f"Khayyer, Gotoh & Shao 2008 (Coast. Eng. 55); {ZHENG} Eqs. 16-19"),
        Method("standard", "the plain kernel gradient grad W", "Shao & Lo 2003 (Adv. Water Resour. 26)"),
    )),
    Registry("source", "PPE source", "pressure.py", (
        Method("projection", "b = -div(u*)/dt: the velocity made divergence-free; the density error removed by "
                             "a second solve on the same matrix that moves positions only",
               "Cummins & Rudman 1999 (J. Comput. Phys. 152); Hu & Adams 2007 (J. Comput. Phys. 227)"),
        Method("density", "Eq. 11's density invariance, b = beta (rho0 - rho*)/(rho0 dt^2)",
               f"Shao & Lo 2003; {ZHENG} Eq. 11"),
        Method("mixed", "-div(u*)/dt plus the density error at r^n relaxed by beta/dt^2",
               "Hu & Adams 2007; Asai et al. 2012 (J. Appl. Math. 2012)"),
    )),
    Registry("laplacian", "PPE Laplacian", "pressure.assemble, consistency.FirstOrderLaplacian", (
        Method("shao", "Shao's Laplacian (Eq. 19) with the corrected gradient: exact for a linear p only where the "
                       "kernel's support is full (hydrostatic_consistency adds the hydrostatic part's first-moment "
                       "error back)", f"Shao & Lo 2003; {ZHENG} Eq. 19"),
        Method("first_order", "Eq. 19 less its first-moment error t_i.grad p_i (t_i = sum_j c_ij x_ij, grad p the "
                              "corrected gradient): exact for a linear p in a truncated support (beside the free "
                              "surface), so that the projection leaves little divergence under it; solved by "
                              "deferred correction on the same symmetric matrix, iterated until the consistent "
                              "system's residual leaves a pressure error within laplacian_tol rho0 g Z",
               "Schwaiger 2008 (Int. J. Numer. Meth. Eng. 75); Fatehi & Manzari 2011 (Comput. Math. Appl. 61)"),
    )),
    Registry("pressure_gradient", "pressure force", "operators.pressure_acceleration", (
        Method("hybrid", "the difference form -(1/rho_i) sum V_j (p_j - p_i) grad W at PPE unknowns (exact for a "
                         "linear p), Eq. 18 at free-surface particles (p_i = 0); with source 'projection' "
                         "(rho0 for rho) the difference form", "taisph (docs/method.md)"),
        Method("symmetric", "Eq. 18, -sum m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W: a background pressure that "
                            "makes the loaded lattice linearly unstable (docs/method.md); with source "
                            "'projection' -(1/rho0) sum V_j (p_i + p_j) grad W",
               f"Monaghan 1992 (Annu. Rev. Astron. Astrophys. 30); {ZHENG} Eq. 18"),
        Method("difference", "the difference form everywhere", "Lind et al. 2012 (J. Comput. Phys. 231)"),
    )),
    Registry("wall_rows", "wall pressure", "pressure.py", (
        Method("extrapolated", "a wall particle's pressure is the PPE-weighted mean of its fluid neighbours' p + "
                               "rho0 g.(x_w - x_f): the fluid next to a wall keeps the hydrostatic gradient",
               "Adami, Hu & Adams 2012 (J. Comput. Phys. 231)"),
        Method("fluid", "walls are PPE unknowns solved like fluid (the pressure flat inside the wall)",
               f"{ZHENG} Sec. 2.4"),
    )),
    Registry("wall_particles", "which tank wall sites are made", "geometry.reachable_walls, outflow.WallReach", (
        Method("reachable", "only those within 2h of where fluid may be: the tank less a quarter of the "
                            "wall-contact margin from each walled face below the rim, anywhere above it; a site "
                            "beyond has no part in any sum (the third layer and the far edges at h = 1.3 dx), and "
                            "every step checks at r^n and r* that the fluid keeps that clearance (WallReachError)",
               "taisph (docs/method.md, passive walls)"),
        Method("all", "every lattice layer that covers the support 2h", f"{ZHENG} Sec. 2.4"),
    )),
    Registry("wall_wet", "which extrapolated walls are unknowns", "pressure.classify", (
        Method("fluid", "every wall particle with a fluid neighbour", "taisph"),
        Method("contact", "plate particles only where water touches the plate: a dry plate reads 0, not suction "
                          "across an air gap", "taisph (docs/stability.md, plate impact)"),
    )),
    Registry("free_surface", "free-surface detector", "pressure.classify", (
        Method("density_open", "Eq. 20 (rho* < 0.99 rho0), confirmed by open space beside the particle unless "
                               "rho* is under the sure ratio", "Marrone et al. 2010 (SIAM J. Sci. Comput. 32)"),
        Method("density", "Eq. 20 alone: rho* < 0.99 rho0", f"{ZHENG} Eq. 20"),
        Method("divergence", "div r below 1.5 (2D) or 2.4 (3D)", "Lee et al. 2008 (J. Comput. Phys. 227)"),
        Method("geometric", "open space: no particle within dx of the point 1.5 dx out along the "
                            "kernel-gradient normal", "after Marrone et al. 2010's scan"),
    )),
    Registry("surface_pressure", "free-surface value", "pressure.surface_values", (
        Method("zero", "p = 0 at the surface particles' centres (the field's zero dx/2 below the surface)",
               f"{ZHENG} Sec. 2.3"),
        Method("half_spacing", "rho0 max(0, -g.n) dx/2, the hydrostatic pressure half a spacing below the surface",
               "taisph (docs/stability.md)"),
    )),
    Registry("predictor", "where the pressure is solved", "integrator.predictor", (
        Method("full", "r* = r^n + dt u*: damps an oscillation by (pi/2) omega dt a period",
               f"{ZHENG} Eqs. 6-9"),
        Method("half", "r* = r^n + dt u*/2 (the density source carried on to the full step by div u*)",
               "taisph (docs/method.md)"),
        Method("none", "r* = r^n (only with the projection source)", "Cummins & Rudman 1999"),
    )),
    Registry("position_update", "position update", "integrator.corrector", (
        Method("trapezoid", "r^{n+1} = r^n + dt (u^n + u^{n+1})/2", f"{ZHENG} Eq. 15"),
        Method("euler", "r^{n+1} = r^n + dt u^{n+1} (symplectic Euler)",
               "Hairer, Lubich & Wanner 2006 (Geometric Numerical Integration)"),
    )),
    Registry("isolated_water", "water cut off from every p = 0 particle", "pressure.find_isolated", (
        Method("error", "stop with PressureSolveError (the PPE is singular there)", "taisph"),
        Method("anchor", "each cut-off body's least dense particle is set to p = 0", "taisph"),
    )),
    Registry("pressure_guess", "CG starting guess", "pressure.py", (
        Method("previous", "p^n", "taisph"),
        Method("extrapolated", "p^n + (dt_n/dt_{n-1})(p^n - p^{n-1})", "taisph"),
        Method("zero", "a cold start", "taisph"),
    )),
    Registry("cg_stop", "CG stop rule", "cg.ConjugateGradient.solve", (
        Method("physical", "stop once the RMS residual over the unknowns, in the units of what it leaves, is "
                           "within tolerance: the pressure solve's as a pressure error, rho0 (Z/pi)^2 r <= "
                           "cg_pressure_tol rho0 g Z (Z the water's height), the density correction's as the "
                           "density error, r <= cg_density_tol rho0; or the relative residual within cg_tol, "
                           "whichever comes first",
               "taisph (docs/performance.md); Bender & Koschier 2017 (IEEE TVCG 23), whose DFSPH stops on the "
               "mean density error"),
        Method("relative", "stop once ||b - A p|| / ||b|| <= cg_tol", "Saad 2003"),
    )),
    Registry("cg_preconditioner", "CG preconditioner", "multilevel.PRECONDITIONERS", (
        Method("jacobi", "z = r / diag(A)", "Saad 2003 (Iterative Methods for Sparse Linear Systems)"),
        Method("multilevel", "additive aggregation multilevel (BPX) on the neighbour grid's cells",
               "Bramble, Pasciak & Xu 1990 (Math. Comp. 55)"),
    )),
    Registry("neighbour_list", "neighbour list", "grid.py", (
        Method("verlet", "candidates within 2h + skin walked from the cells once a step, the pairs at r* "
                         "filtered from them", "Verlet 1967 (Phys. Rev. 159)"),
        Method("direct", "the pairs within 2h walked from the cells at r^n and at r* (less memory)", "taisph"),
    )),
)

RULES = (
    Rule("shifting", "particle shifting", "Fickian shifting D = A h ‖u‖ dt, tangential at the free surface",
         "Lind et al. 2012 (J. Comput. Phys. 231); Skillen et al. 2013 (Comput. Methods Appl. Mech. Eng. 265); "
         "Khayyer, Gotoh & Shimizu 2017 (J. Comput. Phys. 332)", "operators.shift"),
    Rule("artificial_viscosity", "artificial viscosity", "nu = alpha h sqrt(g d) added to water's",
         "Monaghan 1992", "operators.viscous_acceleration"),
    Rule("hydrostatic_consistency", "hydrostatic consistency", "sum_j c_ij rho0 g.x_ij added to fluid rows: "
         "exact hydrostatics beside the free surface", "taisph (docs/method.md)", "pressure.assemble"),
    Rule("wall_contact", "wall contact", "no fluid centre nearer than this * dx to a wall face: the part of "
         "the approach that would pass it is removed, of the velocity and of the displacements no velocity "
         "carries (the density correction's, shifting's)", "taisph (docs/method.md)",
         "stabilisers.wall_contact"),
    Rule("plate_contact", "plate underside contact", "the same at a plate's underside", "taisph",
         "operators.wall_contact"),
    Rule("plate_top_contact", "plate top contact", "the same at a plate's top and side faces", "taisph",
         "operators.wall_contact"),
    Rule("particle_contact", "particle contact", "two fluid centres nearer than this * dx stop approaching, "
         "momentum kept", "the collision rule of MPS codes (Koshizuka & Oka 1996, Nucl. Sci. Eng. 123)",
         "operators.particle_contact"),
)

REGISTRY = {r.field: r for r in REGISTRIES}

# Numerics.predictor: r* = r^n + fraction dt u* (integrator.predictor; the density source carried over the rest)
PREDICTOR_FRACTION = {"full": 1.0, "half": 0.5, "none": 0.0}
RULE = {r.field: r for r in RULES}


def choices() -> dict[str, tuple[str, ...]]:
    """Every registry's field and the names it accepts."""
    return {r.field: r.names() for r in REGISTRIES}


def describe() -> str:
    """Every registry with its entries and citations, then the rules, for `python -m taisph methods`."""
    lines = []
    for r in REGISTRIES:
        lines.append(f"{r.title} (Numerics.{r.field}; {r.where}):")
        for m in r.entries:
            lines.append(f"  {m.name}: {m.summary}")
            lines.append(f"      cites: {m.cites}")
    lines.append("rules (a coefficient, 0 or False: off):")
    for r in RULES:
        lines.append(f"  {r.field} ({r.title}; {r.where}): {r.summary}")
        lines.append(f"      cites: {r.cites}")
    return "\n".join(lines)


def _shown(value) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, (int, float)):
        return "off" if value == 0 else f"{value:g}"
    return f"`{value}`"


def departures(default: dict, paper: dict) -> list[tuple[str, str, str, str, str]]:
    """(choice, the paper's value, the default's value, what the default's entry is, its citations) for every
    registry field and rule where the two Numerics (as dicts of fields) differ, in the registries' order."""
    rows = []
    for r in REGISTRIES:
        d, p = default[r.field], paper[r.field]
        if d != p:
            m = r.entry(d)
            rows.append((r.title, _shown(p), _shown(d), m.summary, m.cites))
    for r in RULES:
        d, p = default[r.field], paper[r.field]
        if d != p:
            rows.append((r.title, _shown(p), _shown(d), r.summary, r.cites))
    return rows


def departures_table(default: dict, paper: dict) -> str:
    """`departures` as a markdown table (the README's, between its generated-table markers)."""
    out = ["| choice | the paper (`zheng2014`) | taisph's default | what the default is | cites |",
           "|---|---|---|---|---|"]
    out += ["| " + " | ".join(row) + " |" for row in departures(default, paper)]
    return "\n".join(out)
