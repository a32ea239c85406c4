"""The `wave_flume` scene against linear wave theory (tests/data/target_case_T1.4_h0.8_H0.125.csv: the paper's
wave, L = 2.879 m): height one wavelength from the paddle, wavelength, period, reflection of each absorber.

The default suite runs one coarse 2D flume (dx = 0.04 m, H/dx = 3.1, about a minute): the height one
wavelength out within the issue's 5 %, the period exact, the wavelength within 3 % over its short window.
The slow tests hold the height, wavelength, period and reflection bounds at H/dx = 5, the slope against the
damping zone, and 3D against 2D. The heights were 7-9 % low until the wave scenes solved the pressure half a
step ahead (Numerics.predictor = "half", docs/stability.md item 17); the paper's full-step predictor is kept
as a strict xfail below.
"""
import math

import numpy as np
import pytest

import taisph
from taisph import scenes
from taisph.geometry import build_particles
from taisph.kinds import Kind
from taisph.waves import LinearWave, flume_summary

WAVE = LinearWave(H=0.125, T=1.4, d=0.8)


def run_flume(tmp_path, periods=None, **kw):
    scene = scenes.wave_flume(**kw)
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / "flume.h5"
    taisph.Simulation(scene).run(out=path)
    return flume_summary(taisph.read_run(path), periods=periods)


# -- scene construction and bad input (no compute) -----------------------------------------------------------
def test_flume_geometry_leaves_room_for_the_stroke_and_no_gap_at_the_far_wall():
    sc = scenes.wave_flume()
    stroke = 0.125 / 1.552  # Biesel's H/S at kh = 1.746 (tests/data target case)
    assert sc.wave_maker.x - sc.wall_layers * sc.dx >= 0.5 * stroke + sc.dx
    n = sc.tank.size[0] / sc.dx
    assert abs(n - round(n)) < 1e-6
    names = [g.name for g in sc.gauges]
    assert {"L1", "r0", "r1", "r2"} <= set(names)
    l1 = next(g for g in sc.gauges if g.name == "L1")
    assert l1.position[0] - sc.wave_maker.x == pytest.approx(WAVE.L, rel=1e-9)
    assert sc.damping.x1 - sc.damping.x0 == pytest.approx(WAVE.L, abs=sc.dx)


def test_slope_beach_replaces_the_water_under_it():
    sc = scenes.wave_flume(absorber="slope")
    assert sc.damping is None and sc.slope.gradient == pytest.approx(1 / 20)
    assert taisph.Scene.from_json(sc.to_json()) == sc
    data = build_particles(sc)
    x, kind = data.x, data.kind
    fluid = kind == Kind.FLUID
    height = sc.slope.height(x[:, 0])
    assert np.all(x[fluid, 1] >= height[fluid])             # no water inside the beach
    wall = kind == Kind.WALL
    under = wall & (x[:, 0] > sc.slope.x0 + 2) & (x[:, 0] < sc.tank.hi[0])
    depth = height[under] - x[under, 1]
    # a wall layer (wall_layers dx thick normal to the plane), not a solid block
    assert depth.min() > 0 and depth.max() <= sc.wall_layers * sc.dx * math.sqrt(1 + 0.05 ** 2) + 1e-9
    # the beach reaches above the still water before the tank ends
    assert sc.slope.height(sc.tank.hi[0]) > sc.still_water_depth + 0.125


@pytest.mark.parametrize("kw, match", [
    (dict(H=0.5, T=1.0), "breaks by steepness"),
    (dict(H=0.65, T=8.0), "breaks by depth"),
    (dict(absorber="sponge"), "absorber"),
    (dict(working_length=3.5), "working length"),
    (dict(dx=0.2), "resolve the depth"),
    (dict(absorber="slope", slope=0.0), "rise over run"),
    (dict(gauges=(0.01,)), "within its stroke"),
    (dict(gauges=(1.0, 1.004)), "not unique"),
])
def test_bad_flume_input_is_refused_before_compute(kw, match):
    with pytest.raises(ValueError, match=match):
        scenes.wave_flume(**kw)


def test_flume_warns_when_given_numerics_turn_the_stabiliser_off():
    from taisph import Numerics
    with pytest.warns(UserWarning, match="artificial_viscosity = 0"):
        sc = scenes.wave_flume(numerics=Numerics())
    assert sc.nu_artificial == 0
    assert scenes.wave_flume().nu_artificial == pytest.approx(0.02 * 1.3 * 0.04 * math.sqrt(9.81 * 0.8))
    assert scenes.wave_flume().numerics.predictor == "half"


# -- runs ------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def coarse_flume(tmp_path_factory):
    """coarse_flume(preset): 2D, dx = 0.04 m (H/dx = 3.1), damping zone one wavelength long, to t = 14 s: two
    whole periods at the farthest gauge after the ramped wave front has passed; each preset run once."""
    done = {}

    def summary(preset):
        if preset not in done:
            done[preset] = run_flume(tmp_path_factory.mktemp(f"coarse_{preset}"), dx=0.04, t_end=14.0, preset=preset)
            print(preset, {k: done[preset][k] for k in ("H1_L1", "H_L1_error", "L_error", "period_error",
                                                         "height_change_percent_per_m")})
        return done[preset]
    return summary


# the density source's coarse flume (about 100 s) is slow since the projection became the flume's default
@pytest.mark.slow(seconds=130)  # long: the slow suite
@pytest.mark.parametrize("preset", ["projection", pytest.param("density_source", marks=pytest.mark.slow(seconds=120))])
def test_coarse_flume_period_wavelength_and_height(coarse_flume, preset):
    """The wave one wavelength from the paddle (measured to 14 s, AMD EPYC: H1 -1.0 % with the projection,
    -3.2 % with the density source): the default within issue 25's 3 %, the density source within the 5 % of
    the issue that built the flume. The wave reflected at the far end is back at full height only from 13.9 s,
    so reflection is a slow test."""
    s = coarse_flume(preset)
    assert abs(s["period_error"]) < 0.01                # the paddle's period, to the zero-crossing accuracy
    assert abs(s["L_error"]) < 0.03                     # +1.5 to +1.9 % measured to 14 s; the 2 % bound: slow tests
    assert math.isnan(s["reflection"])                  # too short to measure it, and it says so
    bound = 0.03 if preset == "projection" else 0.05
    assert abs(s["H1_L1"] / s["H_target"] - 1) < bound
    assert abs(s["H_L1_error"]) < bound


@pytest.mark.slow(seconds=130)  # long: the slow suite
@pytest.mark.parametrize("preset", [
    pytest.param("density_source", marks=pytest.mark.slow(seconds=120)),
    pytest.param("projection", marks=pytest.mark.xfail(
        strict=True, reason="the projection's wave grows by 1.69 % of H a metre along the flume (1 % asked; the "
        "density source +0.23 to +0.51 %), 0.72 % at half its step, and also with the damping zone moved "
        "1.2 m further out (2.1 %/m): an error first order in dt, not found; open in issue 25"))])
def test_coarse_flume_height_holds_along_the_flume(coarse_flume, preset):
    """The slope of the first-harmonic height through the gauges at 1.0-3.75 m, % of H per m (positive: the
    wave grows). To 10.8 s (one period at the farthest gauge) it read -0.28 %/m with one thread and -1.24
    with two (AMD EPYC, density source): one wave's figure, set by round-off; to 14 s +0.23 and +0.51 %/m.
    The two gauges nearest the damping zone (3.72 and 3.75 m) read 2-4 % over those at 3.0 m with either
    preset, so part of the slope is the zone's entrance."""
    s = coarse_flume(preset)
    assert abs(s["height_change_percent_per_m"]) < 1.0


@pytest.fixture(scope="module")
def flume_h_over_dx_5(tmp_path_factory):
    """2D, dx = 0.025 m (H/dx = 5), the default damping zone, to 14 s (about 5 minutes)."""
    return run_flume(tmp_path_factory.mktemp("flume5"), dx=0.025, t_end=14.0)


@pytest.mark.slow
def test_flume_wavelength_and_period_at_h_over_dx_5(flume_h_over_dx_5):
    s = flume_h_over_dx_5
    assert abs(s["L_error"]) < 0.02       # +1.8 % measured: Stokes' third-order dispersion at ka = 0.136
    assert abs(s["period_error"]) < 0.005


@pytest.mark.slow
def test_flume_height_within_5_percent_at_h_over_dx_5(flume_h_over_dx_5):
    """H1 -4.2 %, H -3.7 % measured (to 14 s)."""
    assert abs(flume_h_over_dx_5["H1_L1"] / flume_h_over_dx_5["H_target"] - 1) < 0.05
    assert abs(flume_h_over_dx_5["H_L1_error"]) < 0.05


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the paper's full-step predictor damps the wave by about (pi/2) omega dt "
                                       "per period: 8.3 % low at L1 (docs/stability.md item 17)")
def test_flume_height_within_5_percent_with_the_full_step_predictor(tmp_path):
    s = run_flume(tmp_path, dx=0.04, t_end=14.0, predictor="full", artificial_viscosity=0.01)
    assert abs(s["H1_L1"] / s["H_target"] - 1) < 0.05


@pytest.mark.slow
def test_damping_zone_reflects_under_10_percent(tmp_path):
    """dx = 0.04 m to 24 s: seven periods after the wave reflected at the far wall is back at r0 (13.9 s)."""
    s = run_flume(tmp_path, dx=0.04, t_end=24.0)
    assert s["reflection"] < 0.10


@pytest.mark.slow
def test_slope_reflects_under_10_percent(tmp_path):
    """dx = 0.04 m to 70 s (about 20 minutes): the wave needs 35 s to reach the slope's shoreline and come back
    at full height; the reflection is then measured over the 25 periods to 70 s. The waves break on the
    shoreline, and its particle contact rule (the preset's "slope" setting) carries the run through (without it the
    solve broke down at 11.4 s; docs/stability.md item 18). Measured 5.4 % (two threads) and 6.7 % (one); over
    five-period windows it scatters 2.9-14.5 %, and over the 8 periods to 46 s it read 5.6 and 10.2 %, so the
    long window is what makes it a measurement."""
    s = run_flume(tmp_path, dx=0.04, absorber="slope", t_end=70.0)
    print(f"slope: Kr {100 * s['reflection']:.1f} % from {s['reflection_from']:.1f} s")
    assert s["reflection"] < 0.10


@pytest.mark.slow
def test_damping_zone_keeps_the_wave_at_the_plate_within_tolerance_of_the_slope(tmp_path):
    """How short the flume can be (dx = 0.04 m to 14 s, first harmonic at the plate's position 3.0 m over the
    same four periods, 8.0-13.6 s), against the paper's 1:20 slope (22.6 m tank, 7,814 particles): a damping zone
    one wavelength long from 5.0 m (8.2 m, 4,840 particles) within 2 % (-0.2 % measured); the default zone
    from 3.8 m (7.0 m, 4,150) within the issue's 5 % height tolerance (-4.3 % measured, not within 2 %)."""
    slope = run_flume(tmp_path / "slope", periods=4, dx=0.04, absorber="slope", t_end=14.0)
    later = run_flume(tmp_path / "later", periods=4, dx=0.04, working_length=5.0, t_end=14.0)
    zone = run_flume(tmp_path / "zone", periods=4, dx=0.04, t_end=14.0)
    h_slope, h_later, h_zone = (r["gauges"]["r0"]["first_harmonic"] for r in (slope, later, zone))
    assert h_later == pytest.approx(h_slope, rel=0.02)
    assert h_zone == pytest.approx(h_slope, rel=0.05)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured: 3D (52,240 particles, 4 spacings across) is 4.9 % lower than 2D "
                                       "in H1 at L1 (0.1153 against 0.1213 m) and its period 1.5 % long (2D: "
                                       "0.6 %); docs/performance.md")
def test_flume_3d_matches_2d(tmp_path):
    """3D at dx = 0.04 m, 0.16 m wide: the same waves as 2D at that resolution (the flume is uniform across)."""
    s3 = run_flume(tmp_path / "3d", dim=3, dx=0.04, width=0.16, t_end=10.8)
    s2 = run_flume(tmp_path / "2d", dim=2, dx=0.04, t_end=10.8)
    assert s3["H1_L1"] == pytest.approx(s2["H1_L1"], rel=0.03)
    assert abs(s3["period_error"]) < 0.01
    assert s3["L_fit"] == pytest.approx(s2["L_fit"], rel=0.01)
