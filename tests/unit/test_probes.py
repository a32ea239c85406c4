"""Every probe kind against a case with a known answer: still water (p = rho g (d - z), the surface at d, the
bed carrying the water's weight) and a dam-break column with a droplet ahead of it."""
import warnings

import numpy as np
import pytest

import taisph
from taisph import scenes
from taisph.scene import FluidBlock, PressureProbe, Scene, Sensor, SolidBox, SurgeFront, Tank, WaveGauge
from taisph.simulation import Simulation

RHO_G = 1000.0 * 9.81


@pytest.fixture(scope="module")
def still(tmp_path_factory):
    """2D still water, 40 spacings deep, after 0.5 s."""
    path = tmp_path_factory.mktemp("probes") / "still.h5"
    sc = scenes.hydrostatic(dim=2, dx=0.02, depth=0.8, length=0.8, t_end=0.5)
    sim = Simulation(sc).run(out=path)
    return sim, taisph.read_run(path)


def test_shepard_probes_read_hydrostatic_pressure_on_the_bed_and_a_side_wall(still):
    _, run = still
    late = run.t > 0.25
    d = 0.8
    # bound: 2 % of rho g d (about 1.3 % of it is the half-spacing offset of the p = 0 surface, see docs/validation.md)
    assert np.abs(run.probes["bed"][late] / (RHO_G * d) - 1).max() < 0.02
    assert np.abs(run.probes["side"][late] - RHO_G * 0.5 * d).max() < 0.02 * RHO_G * d
    # both probes sit on a face: about half their kernel lies in water
    for name in ("bed", "side"):
        assert 0.4 < run.wet[name][late].min() and run.wet[name][late].max() < 0.6


def test_paper_sensor_estimate_reads_the_bed_pressure(still):
    sim, run = still
    late = run.t > 0.25
    assert np.abs(run.probes["bed_sensor"][late] / (RHO_G * 0.8) - 1).max() < 0.02
    # the patch is the wall columns under a 2h square: 2 columns of dx here
    assert sim.forces.sensor_area[0] == pytest.approx(2 * 0.02)


def test_bed_force_equals_the_water_weight(still):
    """The bed carries the water's weight, and no sideways force: the tank is symmetric, so what it reads
    sideways is the antisymmetric part of the pressure's error, which the stop rule bounds by cg_pressure_tol
    rho0 g Z (measured 1.5e-6 of the weight with it, 1e-8 with cg_stop = "relative")."""
    sim, run = still
    late = run.t > 0.25
    weight = RHO_G * 0.8 * 0.8  # N per metre of width
    assert np.abs(-run.forces["bed_force_z"][late] / weight - 1).max() < 0.01
    assert np.abs(run.forces["bed_force_x"][late]).max() < sim.scene.numerics.cg_pressure_tol * weight


def test_wave_gauge_reads_still_water_and_ignores_a_droplet_above_it(backend):
    dx = 0.05
    sc = Scene(name="drop", dim=2, dx=dx, tank=Tank(lo=(0, 0), hi=(1.0, 1.0)),
               fluid=(FluidBlock(lo=(0, 0), hi=(1.0, 0.4)), FluidBlock(lo=(0.4, 0.7), hi=(0.6, 0.8))),
               gauges=(WaveGauge("under_drop", (0.5,)), WaveGauge("clear", (0.15,))))
    sim = Simulation(sc)
    z = sim.gauges.sample()
    assert z == pytest.approx([0.4, 0.4], abs=1e-9)


def test_surge_front_ends_at_the_water_connected_to_the_wall(backend):
    dx = 0.02
    column = FluidBlock(lo=(0, 0), hi=(0.2, 0.4))
    droplet = FluidBlock(lo=(0.4, 0.0), hi=(0.46, 0.06))   # a blob on the bed, beyond a dry gap of 10 dx
    near = FluidBlock(lo=(0.22, 0.0), hi=(0.3, 0.06))      # a tongue after a gap of 1 dx: still connected
    sc = Scene(name="front", dim=2, dx=dx, tank=Tank(lo=(0, 0), hi=(1.0, 0.6)), fluid=(column, droplet),
               fronts=(SurgeFront("front", origin=0.0),))
    assert Simulation(sc).gauges.sample() == pytest.approx([0.2], abs=1e-9)
    sc2 = Scene(name="front", dim=2, dx=dx, tank=sc.tank, fluid=(column, near, droplet),
                fronts=(SurgeFront("front", origin=0.0), SurgeFront("back", origin=1.0, direction=-1)))
    front, back = Simulation(sc2).gauges.sample()
    assert front == pytest.approx(0.3, abs=1e-9)
    assert back == pytest.approx(1.0, abs=1e-9)  # from the right wall nothing is connected: the origin


def test_probe_in_dry_space_or_inside_a_solid_warns(tmp_path):
    sc = Scene(name="dry", dim=2, dx=0.05, tank=Tank(lo=(0, 0), hi=(1.0, 1.0)),
               fluid=(FluidBlock(lo=(0, 0), hi=(0.5, 0.4)),), solids=(SolidBox(lo=(0.7, 0.0), hi=(0.9, 0.3)),),
               probes=(PressureProbe("air", (0.5, 0.9)), PressureProbe("buried", (0.8, 0.15))), t_end=0.01)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        Simulation(sc).run(out=tmp_path / "dry.h5")
    text = " ".join(str(w.message) for w in caught)
    assert "probe 'air'" in text and "dry at the start" in text
    assert "probe 'buried'" in text and "inside solids[0]" in text
    run = taisph.read_run(tmp_path / "dry.h5")
    assert np.all(run.wet["air"] == 0) and np.all(run.probes["air"] == 0)


def test_sensor_off_every_solid_face_is_a_clear_error():
    base = dict(name="s", dim=2, dx=0.05, tank=Tank(lo=(0, 0), hi=(1.0, 1.0)),
                fluid=(FluidBlock(lo=(0, 0), hi=(0.5, 0.4)),), solids=(SolidBox(lo=(0.6, 0.5), hi=(0.9, 0.6)),))
    Scene(**base, sensors=(Sensor("under", (0.75, 0.5), normal="-z"),))  # the solid's underside: fine
    with pytest.raises(ValueError, match="is not on a solid face"):
        Scene(**base, sensors=(Sensor("mid", (0.75, 0.3), normal="-z"),))
    with pytest.raises(ValueError, match="is not on a solid face"):
        Scene(**base, sensors=(Sensor("wrong_way", (0.75, 0.5), normal="+z"),))
    with pytest.raises(ValueError, match="does not exist in 2D"):
        Scene(**base, sensors=(Sensor("y", (0.75, 0.5), normal="+y"),))
    with pytest.raises(ValueError, match="must be one of"):
        Sensor("bad", (0.0, 0.0), normal="up")


@pytest.mark.parametrize("length, reads_before", [(0.24, 1.0), (0.26, 0.923), (0.30, 1.067)])
def test_force_on_a_block_whose_side_is_no_whole_number_of_dx_is_its_load(length, reads_before):
    """2D, dx = 0.04 m: a block `length` long and 0.2 m high on the bed of water 0.8 m deep, the hydrostatic
    pressure rho g (d - z) set on every particle. The water presses the block's top down with rho g (d - 0.2)
    per metre of its length. At 0.26 and 0.30 m (6.5 and 7.5 dx) the block's own lattice has 6 and 8 sites
    of 0.0433 and 0.0375 m; each of its particles counts its own cell, and counting dx^2 for all of them read
    dx/s = 0.923 and 1.067 times the load (measured: the same to 0.6 %)."""
    dx, d = 0.04, 0.8
    block = SolidBox(lo=(0.32, 0.0), hi=(0.32 + length, 0.2))
    water = [((0.0, 0.0), (0.32, d)), ((0.32 + length, 0.0), (1.0, d)), ((0.32, 0.2), (0.32 + length, d))]
    sc = Scene(name="block", dim=2, dx=dx, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 1.0)),
               fluid=tuple(FluidBlock(lo=lo, hi=hi) for lo, hi in water), solids=(block,),
               forces=(taisph.ForceGauge("block", lo=block.lo, hi=block.hi),), t_end=0.3,
               numerics=taisph.Numerics.from_preset("density_source"))   # volumes m / rho_j (the projection
    # reads m / rho0 at r^{n+1}: 1.0107 at 0.24 m after one step from the lattice, Simulation._sample_walls)
    sim = Simulation(sc)
    sim.step()                                      # builds the pair list
    pt = sim.particles
    n = int(pt.rows[None])
    p = pt.p.to_numpy()
    p[:n] = RHO_G * np.maximum(d - pt.x.to_numpy()[:n, 1], 0.0)
    pt.p.from_numpy(p)
    _, force = sim.forces.sample(sim.pairs)
    spacing = length / round(length / dx)
    assert dx / spacing == pytest.approx(reads_before, abs=1e-3)
    assert -force[1] / (RHO_G * (d - 0.2) * length) == pytest.approx(1.0, abs=0.01)
