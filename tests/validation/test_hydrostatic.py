"""Still water in a tank (issue 2's acceptance): bed probe within 2 % of rho g d, RMS error of p(z) along the
centre line within 3 % of rho g d, largest speed under 1 % of sqrt(g d), no particle leaving the tank.

Measured facts these tests hold (docs/stability.md has the figures):
- held at p = 0 (surface_pressure="zero", the paper and density_source) the free surface sits at the surface
  particles' centres, dx/2 below the water's surface, so the whole field reads rho g dx/2 low: 2.5 % of
  rho g d at 20 spacings, more than the 2 % bound; the tests use 40 spacings (1.25 %). Held at rho0 g dx/2
  instead (surface_pressure="half_spacing", the projection's plate setting) the bed reads within 0.5 % (the
  last test).
- the corrected variant holds every bound with the default preset (the projection) for 10 s in the default
  suite, for 60 s and with dt fixed at a tenth of its step in the slow tests (issue 25, item 3); so does the
  density_source preset for 10 s with Eq. 11's gain of 1 in place of its 1.5 (a slow test).
- the standard variant (plain kernel gradient) fails within 0.1 s (strict xfail): at the free surface the
  plain gradient's truncated kernel holds the top row up with half of gravity (0.509 g after one step from
  rest, the corrected gradient 1.000 g; docs/stability.md), and the projection's pressure, which carries no
  density error, has nothing that makes up the rest: the top row falls into the next, is taken for interior
  water, and the PPE is left without a free surface (PressureSolveError at t = 0.07 s).
"""
import math

import numpy as np
import pytest

from taisph import scenes
from taisph.errors import SimulationError
from taisph.simulation import Simulation

RHO, G = 1000.0, 9.81


class Record:
    """Run a still-water tank and record, per step, what the bounds are checked against."""

    def __init__(self, dim, variant, t_end, dx=0.02, depth=0.8, **kw):
        self.scene = scenes.hydrostatic(dim=dim, dx=dx, depth=depth, variant=variant, t_end=t_end, **kw)
        self.depth = depth
        self.sim = Simulation(self.scene)
        self.t, self.speed, self.bed, self.rms, self.rms_t = [], [], [], [], []
        self.error = None
        tank = self.scene.tank
        self.lo, self.hi = np.array(tank.lo), np.array(tank.hi)
        self.escaped = False
        try:
            while self.sim.t < t_end * (1 - 1e-12):
                s = self.sim.step()
                self.t.append(s["t"])
                self.speed.append(s["max_speed"])
                self.bed.append(self.sim.samples["probes"][0])
                if s["step"] % 25 == 0:
                    self._check_state()
        except SimulationError as e:
            self.error = e
        self.t, self.speed, self.bed = map(np.array, (self.t, self.speed, self.bed))

    def _check_state(self):
        st = self.sim.state_by_pid()
        fl = st["kind"] == 0
        x, p = st["x"][fl], st["p"][fl]
        self.escaped |= bool(np.any(x < self.lo - 1e-9) or np.any(x[:, :-1] > self.hi[:-1] + 1e-9))
        centre = 0.5 * (self.lo + self.hi)
        line = np.all(np.abs(x[:, :-1] - centre[:-1]) < 0.75 * self.scene.dx, axis=1)
        exact = RHO * G * (self.depth - x[line, -1])
        self.rms.append(math.sqrt(np.mean((p[line] - exact) ** 2)) / (RHO * G * self.depth))
        self.rms_t.append(self.sim.t)

    def bounds(self, t_from, t_to):
        """Which bound holds over [t_from, t_to]: a dict of name -> (holds, measured)."""
        if self.error is not None and self.t[-1] < t_to:
            return {"ran": (False, f"{type(self.error).__name__} at t = {self.error.time:.3f} s")}
        w = (self.t >= t_from) & (self.t <= t_to)
        bed = np.abs(self.bed[w] / (RHO * G * self.depth) - 1).max()
        speed = self.speed[w].max() / math.sqrt(G * self.depth)
        rms = max(r for r, t in zip(self.rms, self.rms_t) if t_from <= t <= t_to)
        return {"bed within 2 %": (bed <= 0.02, f"{bed:.4f}"), "RMS p within 3 %": (rms <= 0.03, f"{rms:.4f}"),
                "speed under 1 % sqrt(gd)": (speed <= 0.01, f"{speed:.5f}"),
                "no particle left the tank": (not self.escaped, str(self.escaped))}


def report(rec, t_from, t_to):
    b = rec.bounds(t_from, t_to)
    print(f"\n{rec.scene.dim}D {rec.scene.numerics.variant}, t in [{t_from}, {t_to}] s: "
          + "; ".join(f"{k}: {'met' if ok else 'MISSED'} ({v})" for k, (ok, v) in b.items()))
    return b


@pytest.fixture(scope="module")
def corrected_2d():
    return Record(2, "corrected", 10.0)


@pytest.mark.slow(seconds=70)  # long: the slow suite
def test_2d_corrected_variant_meets_every_bound_for_ten_seconds(corrected_2d):
    b = report(corrected_2d, 0.5, 10.0)
    assert all(ok for ok, _ in b.values()), b


@pytest.mark.slow(seconds=55)  # a stability finding (docs/stability.md), kept out of the default run
def test_2d_density_source_with_eq11_gain_of_one_meets_every_bound_for_ten_seconds():
    """Eq. 11 at the paper's gain of 1 with the density_source preset's other choices: the corner mode that
    once grew from about 5 s (and was why the preset's gain is 1.5) no longer does; which later change cured
    it is not identified (docs/stability.md, still water)."""
    b = report(Record(2, "corrected", 10.0, preset="density_source", density_relaxation=1.0), 0.5, 10.0)
    assert all(ok for ok, _ in b.values()), b


@pytest.mark.slow  # about a minute: the wave scenes' predictor (docs/stability.md item 17) in still water
def test_2d_half_step_predictor_meets_every_bound_for_ten_seconds():
    b = report(Record(2, "corrected", 10.0, predictor="half"), 0.5, 10.0)
    assert all(ok for ok, _ in b.values()), b


@pytest.mark.slow(seconds=15)  # long: the slow suite
@pytest.mark.xfail(strict=True, reason="standard ISPH (plain kernel gradient) holds the top row up with half of "
                                        "gravity: it falls into the next and the PPE is left without a free surface "
                                        "(PressureSolveError at 0.07 s)")
def test_2d_standard_variant_meets_every_bound_for_ten_seconds():
    b = report(Record(2, "standard", 10.0), 0.5, 10.0)
    assert all(ok for ok, _ in b.values()), b


@pytest.mark.slow  # about 50 s; the 3D tank's 10 s test is slow too, and the plate demo runs 3D in the default suite
def test_3d_corrected_variant_meets_every_bound_at_coarse_resolution_for_two_seconds():
    """3D, 40 spacings deep, 8 x 8 across (10 s of it is the slow test below)."""
    rec = Record(3, "corrected", 2.0, length=0.16, width=0.16)
    b = report(rec, 0.5, 2.0)
    assert all(ok for ok, _ in b.values()), b


@pytest.mark.slow
def test_3d_corrected_variant_meets_every_bound_for_ten_seconds():
    rec = Record(3, "corrected", 10.0, length=0.16, width=0.16)
    b = report(rec, 0.5, 10.0)
    assert all(ok for ok, _ in b.values()), b


@pytest.mark.slow(seconds=240)  # issue 25's item 3 (docs/stability.md, still water over 60 s and at a tenth of the step)
def test_2d_still_water_meets_every_bound_for_sixty_seconds():
    b = report(Record(2, "corrected", 60.0), 0.5, 60.0)
    assert all(ok for ok, _ in b.values()), b


@pytest.mark.slow(seconds=640)  # 15,500 steps
def test_2d_still_water_meets_every_bound_with_dt_fixed_at_a_tenth_of_its_step():
    """Issue 25: no lower bound on dt. Eq. 11's source scales the density error by 1/dt^2, and a fixed 1 ms
    step blew a density-source tank up at 8.4 s; the projection's pressure carries no density error."""
    sc = scenes.hydrostatic(dim=2, dx=0.02)
    step = sc.numerics.force_factor * math.sqrt(sc.h / G)   # the force limit sets the step in still water
    rec = Record(2, "corrected", 20.0, dt_max=step / 10, dt_floor=0.0)
    assert np.median(np.diff(rec.t)) == pytest.approx(step / 10, rel=1e-9)
    b = report(rec, 0.5, 20.0)
    assert all(ok for ok, _ in b.values()), b


@pytest.mark.slow(seconds=20)  # long: the slow suite
@pytest.mark.parametrize("surface", ["zero", "half_spacing"])
def test_the_surface_value_decides_whether_the_field_is_offset_by_half_a_spacing(surface):
    """At 20 spacings (dx = 0.04 m, d = 0.8 m) the surface particles sit dx/2 below the surface they represent:
    held at p = 0 ("zero", the paper) the whole field reads rho g dx/2 low (2.5 % of rho g d at the bed); held
    at rho0 g dx/2 ("half_spacing") it reads the hydrostatic pressure at the particles, the bed within 0.5 %."""
    rec = Record(2, "corrected", 2.0, dx=0.04, surface_pressure=surface)
    assert rec.error is None, rec.error
    w = rec.t >= 0.5
    bed = rec.bed[w].mean() / (RHO * G * rec.depth)
    rms = max(r for r, t in zip(rec.rms, rec.rms_t) if t >= 0.5)
    offset = 0.5 * rec.scene.dx / rec.depth
    if surface == "zero":
        assert abs(bed - (1 - offset)) < 0.005, bed
        assert rms > 0.8 * offset, rms
    else:
        assert abs(bed - 1) < 0.005, bed
        assert rms < 0.2 * offset, rms
