"""The piston paddle as moving wall particles (issue 4, first part): its particles follow S(t) and U(t) of the
wave-maker theory, it is declared and checked as part of a scene, and bad flumes are refused before any compute.
The waves it makes are checked in tests/validation/test_wave_flume.py."""
import numpy as np
import pytest

from taisph.kinds import Kind
from taisph.scene import DampingZone, FluidBlock, Scene, Tank, WaveMaker
from taisph.simulation import Simulation


def flume(t_end=0.3, **wm):
    args = dict(x=0.24, H=0.125, T=1.4)
    args.update(wm)
    return Scene(name="flume", dim=2, dx=0.04, tank=Tank(lo=(0, 0), hi=(6.0, 1.2)),
                 fluid=(FluidBlock(lo=(0.24, 0), hi=(6.0, 0.8)),), wave_maker=WaveMaker(**args),
                 damping=DampingZone(4.0, 6.0, 5.0), t_end=t_end)


def test_paddle_particles_follow_the_wave_maker_motion(backend, tol):
    sc = flume(ramp_periods=0.1)
    sim = Simulation(sc)
    kind = sim.state_by_pid()["kind"]
    paddle = kind == Kind.MOVING_WALL
    assert paddle.sum() == 3 * 30  # three layers over the tank's 1.2 m height
    x_rest = sim.state_by_pid()["x"][paddle]
    assert np.isclose(x_rest[:, 0].max(), 0.24 - 0.02)
    sim.run()
    st = sim.state_by_pid()
    s, u = float(sim.motion.displacement(sim.t)), float(sim.motion.velocity(sim.t))
    assert abs(s) > 0.005  # it has moved
    np.testing.assert_allclose(st["x"][paddle][:, 0] - x_rest[:, 0], s, atol=tol)
    np.testing.assert_allclose(st["x"][paddle][:, 1], x_rest[:, 1], atol=tol)
    np.testing.assert_allclose(st["v"][paddle][:, 0], u, atol=tol)
    assert np.all(st["v"][kind == Kind.WALL] == 0)


def test_scene_round_trip_with_wave_maker_and_damping():
    sc = flume(second_order=True)
    assert Scene.from_json(sc.to_json()) == sc


def test_bad_flumes_are_refused_before_any_compute():
    with pytest.raises(ValueError, match="breaks by steepness"):
        flume(H=0.5)
    with pytest.raises(ValueError, match="leaves .* behind it"):
        flume(x=0.13, t_end=10.0)  # the paddle (0.12 m thick) would hit the tank's end wall moving back 0.04 m
    with pytest.raises(ValueError, match="overlaps the paddle"):
        Scene(name="f", dim=2, dx=0.04, tank=Tank(lo=(0, 0), hi=(6.0, 1.2)),
              fluid=(FluidBlock(lo=(0.0, 0), hi=(6.0, 0.8)),), wave_maker=WaveMaker(x=0.24))
    with pytest.raises(ValueError, match="cannot hold depth"):
        Scene(name="f", dim=2, dx=0.04, tank=Tank(lo=(0, 0), hi=(6.0, 0.88)),
              fluid=(FluidBlock(lo=(0.24, 0), hi=(6.0, 0.8)),), wave_maker=WaveMaker(x=0.24))
    with pytest.raises(ValueError, match="too short for this stroke"):
        Scene(name="f", dim=2, dx=0.01, tank=Tank(lo=(0, 0), hi=(0.4, 1.2)),
              fluid=(FluidBlock(lo=(0.24, 0), hi=(0.3, 0.8)),), wave_maker=WaveMaker(x=0.24), t_end=10.0)
    with pytest.raises(ValueError, match="x1=.* must be beyond"):
        DampingZone(3.0, 2.0)


def test_middle_layer_of_a_paddle_has_no_face_and_the_bed_under_its_stroke_faces_up():
    from taisph.geometry import build_particles

    sc = flume()
    d = build_particles(sc)
    mid = (d.kind == Kind.MOVING_WALL) & np.isclose(d.x[:, 0], 0.18) & np.isclose(d.x[:, 1], 0.5)
    front = (d.kind == Kind.MOVING_WALL) & np.isclose(d.x[:, 0], 0.22) & np.isclose(d.x[:, 1], 0.5)
    assert np.all(d.face[mid] == 0)  # open space on both sides: no normal (it would be round-off)
    np.testing.assert_allclose(d.face[front], [[0.02, 0.0]], atol=1e-12)
    under = (d.kind == Kind.WALL) & np.isclose(d.x[:, 0], 0.22) & np.isclose(d.x[:, 1], -0.02)
    np.testing.assert_allclose(d.face[under], [[0.0, 0.02]], atol=1e-12)  # faces the space the paddle sweeps


@pytest.mark.slow  # a stability regression of docs/stability.md item 11, about 15 s
def test_still_water_stays_still_beside_a_paddle_held_off_the_lattice(backend):
    """Regression: a paddle moved by 0.3 dx and held still used to start a contact-line instability (0.4 m/s by
    3 s, docs/stability.md item 11); the no-penetration constraint then used round-off normals of its middle
    layer. Now the speed stays at the still-water level."""
    off = -0.3 * 0.04
    sc = Scene(name="held", dim=2, dx=0.04, tank=Tank(lo=(0, 0), hi=(1.2, 1.2)),
               fluid=(FluidBlock(lo=(0.24, 0), hi=(1.2, 0.8)),),
               wave_maker=WaveMaker(x=0.24, series_t=(0.0, 1.0, 100.0), series_x=(0.0, off, off)), t_end=3.0)
    sim = Simulation(sc)
    top = 0.0
    while sim.t < 3.0:
        speed = sim.step()["max_speed"]
        if sim.t > 2.0:  # a second after the paddle stopped
            top = max(top, speed)
    assert top < 0.05, top
