"""Numerics.source = "projection" (issue 25, experimental): a divergence-free velocity projection (Cummins &
Rudman 1999) whose density error is corrected in positions only (Hu & Adams 2007), with free-slip walls in the
divergence. What it is built to do, checked on states with known answers; where it fails is measured in
docs/stability.md (still water grows at about 2/s)."""
import numpy as np
import pytest

from taisph import Fluid, scenes
from taisph.kinds import Kind
from taisph.simulation import Simulation


def _squeezed_block(source: str, g: float = 0.0, **numerics):
    """Water at rest without gravity, 8 x 8 particles, its middle 4 x 4 squeezed by 6 % towards the centre."""
    sc = scenes.hydrostatic(dim=2, dx=0.04, depth=0.32, length=0.32, material=Fluid(g=g), source=source,
                            shifting=0, artificial_viscosity=0.0, cg_tol=1e-10, **numerics)
    sim = Simulation(sc)
    x = sim.particles.get_by_pid("x")
    kind = sim.particles.get_by_pid("kind")
    centre = np.array([0.16, 0.16])
    inner = (kind == Kind.FLUID) & np.all(np.abs(x - centre) < 0.08, axis=1)
    x[inner] = centre + 0.94 * (x[inner] - centre)
    sim.particles.set_by_pid("x", x)
    return sim, inner


def _excess(sim, inner):
    rho = sim.particles.get_by_pid("rho_n")
    return float(np.max(rho[inner] / 1000.0 - 1.0))


def test_the_density_correction_moves_positions_and_leaves_velocity_and_pressure_alone():
    sim, inner = _squeezed_block("projection", density_relaxation=1.0)
    dt = 0.01
    sim.step(dt)
    before = _excess(sim, inner)            # rho^n of the first step: the squeezed state
    v = np.linalg.norm(sim.particles.get_by_pid("v"), axis=1)
    assert before > 0.05                     # the squeeze is there to correct
    assert v.max() < 1e-9                    # no velocity: nothing moved the water but the correction
    assert np.abs(sim.particles.get_by_pid("p")).max() < 1e-6   # and no pressure
    after = []
    for _ in range(4):
        sim.step(dt)
        after.append(_excess(sim, inner))
    # each step removes about half (measured 0.112 -> 0.053 -> 0.027 -> 0.014 -> 0.009 at gain 1: the SPH
    # Laplacian answers a displacement about twice as strongly as the kernel sum does, docs/stability.md)
    assert after[0] < 0.6 * before
    assert all(b < a for a, b in zip([before] + after, after))
    assert after[-1] < 0.15 * before


def test_the_density_source_answers_the_same_squeeze_with_velocity_and_pressure():
    """The contrast: Eq. 11 turns the density error into a pressure of order rho0 dx^2 error / dt^2 and a
    velocity, which is what makes its impact pressures scale with 1/dt."""
    # without gravity and at rest the pressure bound rho0 (g Z + u^2) is 0 Pa: a trace of gravity gives it a scale
    sim, inner = _squeezed_block("density", g=1e-6, pressure_bound=1e12)
    dt = 0.01
    sim.step(dt)
    v = np.linalg.norm(sim.particles.get_by_pid("v"), axis=1)
    assert v.max() > 1e-3
    assert np.abs(sim.particles.get_by_pid("p")).max() > 10.0


def test_predictor_none_needs_the_projection_source():
    with pytest.raises(ValueError, match="predictor='none'"):
        scenes.hydrostatic(predictor="none", source="density")
    scenes.hydrostatic(predictor="none", source="projection")


def test_the_half_step_predictor_takes_the_density_or_projection_source_not_the_mixed_one():
    with pytest.raises(ValueError, match="predictor='half'.*got source='mixed'"):
        scenes.hydrostatic(predictor="half", source="mixed")
    for source in ("density", "projection"):
        assert scenes.hydrostatic(predictor="half", source=source).numerics.predictor == "half"


def test_the_projection_source_takes_a_mirror_plane():
    sc = scenes.plate_impact(dim=3, dx=0.1, symmetry=True, preset="projection")
    assert sc.mirror and sc.numerics.source == "projection"


def test_still_water_stays_still_at_the_velocity_cfl_with_the_projection_source():
    """2D, 0.8 m deep at dx = 0.04 m, dt = 0.25 sqrt(h/g) (the force limit the issue asks for; the default
    needs 0.075): for 5 s the fastest particle stays under 0.1 % of sqrt(g d) and the bed probe within 3 % of
    rho g d (it reads rho g dx/2 low: the free surface is p = 0 at particle centres). At dx = 0.02 m it holds
    60 s (docs/stability.md, impact pressure against dt)."""
    import math

    sc = scenes.hydrostatic(dim=2, dx=0.04, t_end=5.0, source="projection", courant=0.25, force_factor=0.25,
                            density_relaxation=1.0)
    sim = Simulation(sc)
    g, d = 9.81, 0.8
    fastest, bed = 0.0, []
    while sim.t < sc.t_end:
        st = sim.step()
        fastest = max(fastest, st["max_speed"])
        bed.append(sim.samples["probes"][0] / (1000 * g * d))
    assert st["dt"] == pytest.approx(0.25 * math.sqrt(sim.h / g))
    assert fastest < 1e-3 * math.sqrt(g * d)
    assert np.all(np.abs(np.array(bed[len(bed) // 10:]) - 1) < 0.03)
