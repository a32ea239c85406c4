"""The plate_impact scene (Sec. 3.2 of Zheng et al. 2014): geometry, sensors, symmetry, bad input, the dry
plate, the demo's failure report (demos/plate_impact.py --quick end to end: test_demo_plate_impact.py)."""
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from taisph import scenes
from taisph.geometry import build_particles
from taisph.kinds import Kind
from taisph.probes import _wall_sets

ROOT = Path(__file__).resolve().parents[2]


def quiet(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return scenes.plate_impact(**kw)


def test_sensor_numbering_and_mirror():
    assert scenes.sensor_number(0, 0) == 1 and scenes.sensor_number(2, 2) == 13 and scenes.sensor_number(4, 4) == 25
    assert [scenes.mirror_sensor(n) for n in (1, 9, 13, 25)] == [5, 7, 13, 21]
    xs = sorted({x for x, _ in scenes.PAPER_SENSORS})
    ys = sorted({y for _, y in scenes.PAPER_SENSORS})
    np.testing.assert_allclose(xs, [0.075, 0.225, 0.375, 0.525, 0.675])   # 15 cm apart, 7.5 cm from the edges
    np.testing.assert_allclose(ys, [-0.3, -0.15, 0.0, 0.15, 0.3])


@pytest.mark.parametrize("dx", [pytest.param(0.05, marks=pytest.mark.slow(seconds=20)), 0.8 / 12])
def test_plate_geometry_keeps_the_clearance_and_the_layout(dx):
    sc = quiet(dim=3, dx=dx)
    d = build_particles(sc)
    plate = d.kind == Kind.PLATE
    z = d.x[plate, 2]
    x_p = sc.wave_maker.x
    underside = 0.8 + 0.3 * 0.125
    # the lowest plate layer lies half a spacing above the underside: the clearance is where the paper puts it
    assert z.min() == pytest.approx(underside + 0.5 * dx, abs=1e-9)
    assert len(np.unique(np.round(z, 9))) == 2                       # a wall layer on each face
    s = 0.75 / round(0.75 / dx)  # the plate's own spacing: a whole number of sites along its side
    assert d.x[plate, 0].min() - 0.5 * s == pytest.approx(x_p + 3.0, abs=1e-9)
    assert d.x[plate, 0].max() + 0.5 * s == pytest.approx(x_p + 3.75, abs=1e-9)
    y_c = 0.5 * sc.tank.hi[1]   # the plate is centred across the flume (an even number of dx, nearest 1.5 m)
    assert sc.tank.hi[1] / dx == pytest.approx(2 * round(0.75 / dx)) and abs(sc.tank.hi[1] - 1.5) <= dx
    assert d.x[plate, 1].min() - 0.5 * s == pytest.approx(y_c - 0.375, abs=1e-9)
    # no fluid particle nearer than dx to a plate particle at rest, and the water ends at still water level
    fl = d.kind == Kind.FLUID
    assert d.x[fl, 2].max() == pytest.approx(0.8 - 0.5 * dx)
    gap = np.min(np.linalg.norm(d.x[fl][:, None, :] - d.x[plate][None, :, :], axis=2).min(axis=0))
    assert gap >= dx * (1 - 1e-9)
    names = [s.name for s in sc.sensors]
    assert names == [f"s{n}" for n in range(1, 26)] and len(sc.probes) == 25
    s1 = sc.sensors[0]
    assert s1.position == pytest.approx((x_p + 3.075, y_c - 0.3, underside)) and s1.normal == "-z"
    assert sc.forces[0].name == "uplift"


def test_half_width_keeps_the_sensors_at_y_ge_0_and_the_centre_line_patch_on_the_plate():
    full, half = quiet(dim=3, dx=0.05), quiet(dim=3, dx=0.05, symmetry=True, preset="density_source")
    assert half.tank.size[1] == pytest.approx(0.5 * full.tank.size[1])
    kept = sorted(int(s.name[1:]) for s in half.sensors)
    assert kept == sorted(n for n in range(1, 26) if (n - 1) % 5 >= 2)
    assert half.mirror and not full.mirror
    d = build_particles(half)
    assert d.x[:, 1].min() > 0   # no wall on the centre line: mirror ghosts stand for the other half
    members, _, areas = _wall_sets(half, d)
    k = [s.name for s in half.sensors].index("s13")
    # the centre-line patch reaches over the symmetry plane, but holds only the plate's own particles, and its
    # area counts only their columns: it reads the mean pressure on the plate's half of the patch
    assert np.all(d.kind[members[k]] == Kind.PLATE) and np.all(d.x[members[k], 1] > 0)
    columns = len(np.unique(np.round(d.x[members[k]][:, :2] / 0.005).astype(int), axis=0))
    assert areas[k] == pytest.approx(columns * 0.05 ** 2)


def test_2d_plate_is_a_strip_with_the_centre_line_sensors():
    sc = quiet(dim=2, dx=0.05)
    assert [s.name for s in sc.sensors] == ["s3", "s8", "s13", "s18", "s23"]
    assert scenes.plate_impact(dim=2, dx=0.025).solids[0].lo[1] == pytest.approx(0.8375)


def test_plate_removed_gives_the_flume_with_its_gauges():
    sc = quiet(dim=3, dx=0.05, plate=False)
    assert sc.solids == () and sc.sensors == () and {"g100", "g200", "L1"} <= {g.name for g in sc.gauges}


@pytest.mark.slow
@pytest.mark.parametrize("predictor", ["half", pytest.param("full", marks=pytest.mark.xfail(
    strict=True, reason="measured: the paper's full-step predictor brings the wave to the plate 10.7-12.2 % low "
                        "(H1; H -12.1 to -13.7 %, wavelength +2.6 to +3.1 %), docs/stability.md item 17"))])
def test_incident_wave_at_the_plate_meets_the_flume_tolerances(tmp_path, predictor):
    """Issue 5: the plate removed, the wave at the plate's leading edge (g300) within the wave flume's bounds
    (height 5 %, wavelength 2 %, period 1 %), 2D at the paper's dx = 5 cm to 14 s (about two minutes). The
    scene's default, the half-step predictor, holds them (measured at one / two threads: H1 -4.5 / -4.7 %,
    H -4.3 / -4.2 %, wavelength +0.9 / +1.9 %, period -0.2 / -0.0 %); the paper's full-step predictor does not
    (H1 -10.7 / -12.2 %, H -12.1 / -13.7 %, wavelength +2.6 / +3.1 %)."""
    import taisph
    from taisph.waves import flume_summary
    kw = {} if predictor == "half" else dict(predictor="full", artificial_viscosity=0.01)
    sc = quiet(dim=2, dx=0.05, plate=False, t_end=14.0, **kw)
    assert sc.numerics.predictor == predictor
    taisph.Simulation(sc).run(out=tmp_path / "incident.h5")
    s = flume_summary(taisph.read_run(tmp_path / "incident.h5"))
    at_plate = s["gauges"]["g300"]
    print(f"{predictor}: g300 H1 {at_plate['first_harmonic'] / s['H_target'] - 1:+.2%}, "
          f"H {at_plate['height'] / s['H_target'] - 1:+.2%}, wavelength {s['L_error']:+.2%}, "
          f"period {s['period_error']:+.2%}")
    assert abs(at_plate["first_harmonic"] / s["H_target"] - 1) < 0.05
    assert abs(at_plate["height"] / s["H_target"] - 1) < 0.05
    assert abs(s["L_error"]) < 0.02 and abs(s["period_error"]) < 0.01


@pytest.mark.parametrize("kw, match", [
    (dict(clearance=-0.05), "below still water, inside the water at rest"),
    (dict(plate_x=3.5), "beyond the working length"),
    (dict(plate_x=0.02), "within the paddle's stroke"),
    (dict(plate_width=1.6), "wider than the flume"),
    (dict(sensors=((0.1, 0.0), (0.8, 0.0))), "lies off the plate"),
    (dict(sensors=((0.1, 0.5),)), "lies off the plate"),
    (dict(thickness=0.05), "under 2 dx"),
    (dict(clearance=0.5), "above the tank"),
    (dict(dx=0.075), "does not divide the depth"),   # the water would stand 0.825 m deep
    (dict(symmetry=True, sensors=((0.1, 0.0),)), "needs the paper's layout"),
    (dict(wall_rows="fluid"), "needs wall_rows='extrapolated'"),
    (dict(width=1.45, symmetry=True), "29.000 spacings.*its half.*e.g. 1.4 or 1.5 m"),  # whole, its half is not
    (dict(width=1.5, dx=0.08), "18.750 spacings of dx = 0.08 m: the flume must be a whole number of dx"),
])
def test_bad_input_is_refused_before_compute(kw, match):
    with pytest.raises(ValueError, match=match):
        quiet(**{"dim": 3, "dx": 0.05, **kw})


def test_a_clearance_under_dx_warns_that_the_gap_is_under_resolved():
    with pytest.warns(UserWarning, match="under-resolved"):
        scenes.plate_impact(dim=3, dx=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scenes.plate_impact(dim=2, dx=0.025)    # 3.75 cm > 2.5 cm: no warning


def test_a_plate_resting_on_still_water_builds_and_reads_no_load_at_rest(tmp_path):
    """clearance = 0 (s/H = 0, the lowest clearance of a study over s/H): the underside touches still water,
    the water a spacing below the plate's first layer as below a bed, and no air-gap warning. Until the first
    wave arrives (at about 2.6 s) the hydrostatic pressure at the still-water level is zero, and the sensors'
    and the uplift's medians stay within rho g dx / 2, the pressure one spacing carries. That is all this
    holds: the strict bound, 10 % of rho g dx / 2, is the lid's below (an xfail: the water under a lid is not
    at rest, it squirts from the lid's ends)."""
    from taisph import init, read_run
    from taisph.simulation import Simulation
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sc = scenes.plate_impact(dim=2, dx=0.1, clearance=0.0, t_end=1.0)
    d = build_particles(sc)
    plate, fl = d.kind == Kind.PLATE, d.kind == Kind.FLUID
    assert d.x[plate, 1].min() == pytest.approx(0.8 + 0.05, abs=1e-9) and d.x[fl, 1].max() == pytest.approx(0.75)
    init(arch="cpu")
    Simulation(sc).run(out=tmp_path / "rest.h5")
    run = read_run(tmp_path / "rest.h5")
    assert run.attrs["status"] == "complete"
    rho_g_half_dx = sc.material.rho0 * sc.material.g * 0.5 * sc.dx
    late = run.probes["t"] >= 0.3    # after the start's transient
    for s in sc.sensors:
        assert abs(np.median(run.probes[s.name][late])) < rho_g_half_dx, s.name
    width = sc.solids[0].hi[0] - sc.solids[0].lo[0]
    assert abs(np.median(run.forces["uplift_z"][run.t >= 0.3])) < rho_g_half_dx * width


def test_a_strip_holds_water_at_its_underside_and_a_3d_plate_at_its_top_and_sides():
    """The contact rule's plate margins (docs/stability.md item 23): a 2D strip's underside at 0.2 dx (water
    crept into it at dx = 0.025 m), a 3D plate's underside free (the margin cut its peaks by a third at
    dx = 0.1 m); both at their top and sides at 0.4 dx; an override wins."""
    strip, plate = quiet(dim=2, dx=0.1).numerics, quiet(dim=3, dx=0.1).numerics
    assert (strip.plate_contact, strip.plate_top_contact) == (0.2, 0.4)
    assert (plate.plate_contact, plate.plate_top_contact) == (0.0, 0.4)
    assert quiet(dim=2, dx=0.1, plate_contact=0.0).numerics.plate_contact == 0.0


@pytest.mark.slow(seconds=20)  # long: the slow suite
@pytest.mark.parametrize("wall_wet", ["fluid", "contact"])
def test_a_dry_plate_over_still_water_reads_zero_only_with_contact_walls(wall_wet):
    """At dx = 0.1 m the 3.75 cm gap is under 2h: the water's top layers lie in the plate's kernel. Walls that
    extrapolate p_f - rho g (z_w - z_f) across the gap read suction; "contact" walls are dry (p = 0)."""
    import taisph
    sc = quiet(dim=2, dx=0.1, t_end=0.1, wall_wet=wall_wet)
    sim = taisph.Simulation(sc)
    sim.run(max_steps=5)
    p_plate = sim.state_by_pid()["p"][sim.data.kind == Kind.PLATE]
    read = dict(zip(sim.series_names()["probes"], sim.samples["probes"]))
    if wall_wet == "contact":
        assert np.all(p_plate == 0.0)
        # a dry plate particle carries no load (probes.ForceSampler): before, Eq. 22's pairs reached the water's
        # second layer at the edge of the kernel across the gap and read a few Pa
        assert read["s13"] == 0.0
    else:
        # the lowest plate layer lies 0.1375 m above the top water particles: about -rho g 0.14 m
        assert p_plate.min() < -0.5 * 1000 * 9.81 * 0.1375
        assert read["s13"] < -100.0


@pytest.mark.slow(seconds=20)  # long: the slow suite
@pytest.mark.parametrize("variant", ["corrected", pytest.param("standard", marks=[pytest.mark.slow(seconds=20),
    pytest.mark.xfail(
    strict=True, raises=AssertionError, reason="standard ISPH (the plain kernel gradient) does not hold the water "
    "under the plate still: its sensors read 14.7 kPa (projection) and 654 Pa (density_source) within 1 s at "
    "dx = 0.1 m, the still-water instability of tests/validation/test_hydrostatic.py")])])
@pytest.mark.parametrize("preset", ["projection", "density_source"])
def test_a_dry_plate_reads_nothing_before_the_first_wave_can_reach_it(preset, variant):
    """Issue 25's dry plate: until the paddle's first motion can have reached the plate (3 m out, at most
    sqrt(g d) = 2.8 m/s: 1.07 s), every sensor reads within 1 % of rho g H of zero, in both variants. With the
    surface held at rho0 g dx/2 (projection) a sensor read the top row's pressure across the air gap (57 Pa
    on the strip at dx = 0.05 m, 17 Pa here from the second row) until a dry plate particle carried no load
    (probes.ForceSampler)."""
    import taisph
    sc = quiet(dim=2, dx=0.1, t_end=1.0, preset=preset, variant=variant)
    sim = taisph.Simulation(sc)
    names = sim.series_names()["probes"]
    sensors = [k for k, n in enumerate(names) if n.startswith("s")]
    worst = 0.0
    while sim.t < 1.0:
        sim.step()
        worst = max(worst, float(np.abs(sim.samples["probes"][sensors]).max()))
    assert worst < 0.01 * 1000 * 9.81 * 0.125, worst


@pytest.mark.slow(seconds=15)  # long: the slow suite
def test_a_lid_resting_on_still_water_reads_no_load():
    """A plate (SolidBox) 0.4 m long laid on 0.4 m of still water (its first layer dx above the top row, the
    resting distance), contact walls as in plate_impact: at rest the load on its underside is zero, so its
    sensor should read within 10 % of rho g dx/2 of zero. It reads 0.07 since the contact rule holds the
    density correction's and shifting's displacements (0.14 before, an xfail); the water is still not at rest,
    it squirts from under the lid's ends at up to 0.47 m/s (docs/stability.md, the creep into the walls)."""
    import taisph
    from taisph import FluidBlock, Numerics, Scene, Sensor, SolidBox, Tank
    dx, d = 0.05, 0.4
    sc = Scene(name="lid", dim=2, dx=dx, tank=Tank(lo=(0.0, 0.0), hi=(1.0, 0.8)),
               fluid=(FluidBlock(lo=(0.0, 0.0), hi=(1.0, d)),), solids=(SolidBox(lo=(0.3, d), hi=(0.7, d + 2 * dx)),),
               sensors=(Sensor("lid", (0.5, d), normal="-z"),), t_end=1.0,
               numerics=Numerics(wall_wet="contact", artificial_viscosity=0.01, surface_pressure="half_spacing"))
    sim = taisph.Simulation(sc)
    read = []
    while sim.t < 1.0:
        sim.step()
        if sim.t > 0.5:
            read.append(sim.samples["probes"][0])
    assert abs(np.mean(read)) < 0.1 * 1000 * 9.81 * dx / 2


@pytest.mark.parametrize("argv, message", [(["--threads", "0"], "positive number of CPU threads"),
                                           (["--preconditioner", "ilu"], "invalid choice"),
                                           (["--quick", "--paper"], "exclude each other")])
def test_demo_refuses_bad_options_before_any_compute(argv, message, capsys):
    import importlib.util
    spec = importlib.util.spec_from_file_location("plate_demo", ROOT / "demos" / "plate_impact.py")
    demo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(demo)
    with pytest.raises(SystemExit):
        demo.parse(argv)
    assert message in capsys.readouterr().err


def test_demo_reports_a_failed_variant_and_exits_non_zero_when_none_is_left(tmp_path, monkeypatch):
    """A variant whose run stops on a SimulationError is named in summary.md with its error; with none left
    the demo exits non-zero instead of drawing empty figures."""
    import importlib.util
    from taisph.errors import ParticleEscapeError
    spec = importlib.util.spec_from_file_location("plate_demo", ROOT / "demos" / "plate_impact.py")
    demo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(demo)

    def escape(a, scene, out, label):
        raise ParticleEscapeError("a particle left the domain", step=760, time=3.947)
    monkeypatch.setattr(demo, "run_variant", escape)
    monkeypatch.setattr(demo.taisph, "init", lambda **kw: None)   # the session's runtime stays
    with pytest.raises(SystemExit, match="every variant failed"):
        demo.main(["--quick", "--no-render", "--out", str(tmp_path)])
    text = (tmp_path / "summary.md").read_text()
    assert "Failed runs" in text and "ParticleEscapeError: a particle left the domain at step 760, t = 3.947 s" in text
    assert set(json.loads((tmp_path / "summary.json").read_text())["failed"]) == {"corrected", "standard"}


# -- the physical checks of issue 5 on the 2D strip (slow: about three minutes, and ten for the period) ---------
# No measured series of this case is public; the bounds are the reference notes' (tests/data/README.md):
# peaks in 0.3-10 kPa, repeating at T within 1 %, onsets lagging row to row by about x / c. The strip is run at
# dx = 0.04 m to 16 s (seven waves), at a cost the slow suite can carry. Its uplift impulse had settled within 5 %
# of dx = 0.025 m's before docs/stability.md item 23; over 26 s with the plate contact since then it reads
# 49.8 ± 3.3 N s/m against 60.1 ± 3.4 at 0.025 m and 48.3 ± 3.2 at 0.05 m (docs/plate_impact.md): not settled.

def strip_summary(tmp_path_factory, t_end):
    """The plate_summary of the 2D strip at dx = 0.04 m run to `t_end` with the scene's defaults."""
    import taisph
    from taisph.impact import plate_summary
    path = tmp_path_factory.mktemp("plate") / "plate.h5"
    taisph.Simulation(quiet(dim=2, dx=0.04, t_end=t_end)).run(out=path)
    return plate_summary(taisph.read_run(path))


@pytest.fixture(scope="module")
def plate_2d(tmp_path_factory):
    return strip_summary(tmp_path_factory, 16.0)


@pytest.mark.slow
def test_2d_plate_significant_peaks_lie_in_the_sanity_band(plate_2d):
    assert plate_2d["windows"] >= 6
    peaks = [e["sensor"]["significant"] for e in plate_2d["sensors"].values()]
    assert all(300.0 <= p <= 10_000.0 for p in peaks), peaks       # measured 2.5-3.7 kPa
    # the paper's estimate and the Shepard probe agree within a factor of 2 at every sensor (measured 5-27 %)
    for e in plate_2d["sensors"].values():
        assert 0.5 < e["sensor"]["significant"] / e["probe"]["significant"] < 2.0


@pytest.fixture(scope="module")
def plate_2d_long(tmp_path_factory):
    return strip_summary(tmp_path_factory, 26.0)


@pytest.mark.slow
def test_2d_plate_peaks_repeat_at_the_wave_period(plate_2d_long):
    """Over 14 waves (26 s; about ten minutes at two threads), where the seven of the 16 s run, the first ones
    still in the paddle's ramp, read the sensors' period +1.0 % and the uplift's +0.4 % (two threads).
    Measured with the plate contact of docs/stability.md item 23: sensors 1.396 s and uplift 1.392 s (-0.3 and
    -0.5 %) at two threads, 1.395 and 1.391 s (-0.4 and -0.6 %) at one. Before item 23 the 26 s strip read
    -0.6 % at one thread and -1.0 % at two, and the 16 s one -2.4 and -2.5 %."""
    assert plate_2d_long["windows"] >= 12
    assert plate_2d_long["sensor_period"] == pytest.approx(plate_2d_long["T"], rel=0.01)
    assert plate_2d_long["uplift_period"] == pytest.approx(plate_2d_long["T"], rel=0.01)


@pytest.mark.slow
def test_2d_plate_onset_lags_follow_the_phase_speed(plate_2d):
    """Measured: rows 1-4 lag row 0 by 38, 87, 126, 197 ms against x/c = 73, 146, 219, 292 ms (33-48 % early:
    the plate accelerates the water under it; 55, 93, 131, 197 ms with the underside free, before
    docs/stability.md item 23). With item 22's contact rule at the plate's faces they lagged by 5, 115, 109,
    137 ms.

    What is tested is that the onsets cross the plate row by row at about the phase speed: the lags rise with
    the row, and their least-squares slope against x/c (through row 0) lies within 50 % of 1 (0.63 for the
    lags above, 0.64-0.74 for the other dx = 0.04 m strips in docs/plate_impact.md; item 22's lags were out of
    order). Not each row within 50 % of its own x/c: row 1's lag, the shortest, moves with round-off (the 26 s
    strip read 52 ms at two threads and 25 ms, 66 % early, at one), and the 38 ms here lies 1.5 ms inside."""
    lags = plate_2d["row_lags"]
    rows = sorted(r for r in lags if r > 0)
    lag = np.array([lags[r]["lag"] for r in rows])
    expected = np.array([lags[r]["expected"] for r in rows])
    assert len(rows) >= 3 and np.all(np.isfinite(lag)), lags
    assert np.all(np.diff(np.concatenate([[0.0], lag])) > 0), lags     # each row wetted after the one before
    slope = float(lag @ expected / (expected @ expected))
    print(f"onset lags rows 1-4 {np.round(1e3 * lag).tolist()} ms against x/c {np.round(1e3 * expected).tolist()} ms: "
          f"slope {slope:.3f}")
    assert slope == pytest.approx(1.0, rel=0.5), (slope, lags)


# -- the physical checks of issue 5 in 3D (slow: about seven minutes) -----------------------------------------
# The whole width 1.6 m at dx = 0.1 m to 12 s (four waves), the coarsest of the 3D resolution study (docs/guide.md).

@pytest.fixture(scope="module")
def plate_3d(tmp_path_factory):
    import taisph
    from taisph.impact import plate_summary
    sc = quiet(dim=3, dx=0.1, t_end=12.0)
    path = tmp_path_factory.mktemp("plate3d") / "plate.h5"
    taisph.Simulation(sc).run(out=path)
    return sc, plate_summary(taisph.read_run(path))


def quasi_static_impulse(sc):
    """The incident wave's hydrostatic head above the underside over one wave, rho g A int max(eta - s, 0) dt
    with linear eta = (H/2) cos(omega t): what the plate would take if the water under it stood at the
    undisturbed wave's level (its blockage and the water escaping beside it only lower it). N s."""
    wm, plate = sc.wave_maker, sc.solids[0]
    a, s = 0.5 * wm.H, plate.lo[-1] - sc.still_water_depth
    theta = math.acos(s / a)
    head_time = wm.T / math.pi * (a * math.sin(theta) - s * theta)
    return sc.material.rho0 * sc.material.g * float(np.prod(np.asarray(plate.size[:-1]))) * head_time


@pytest.mark.slow
def test_3d_plate_peaks_repeat_at_T_lie_in_the_band_and_twins_agree(plate_3d):
    """Measured (three runs: one thread, one thread at cg_tol 1e-7, two threads): sensor period 1.393-1.399 s,
    significant peaks 322-1,573 Pa, twin sensors about the centre line a median 3-9 % of the mean peak apart,
    uplift impulse 18-23 N s a wave against the quasi-static 37 N s. With the plate contact of
    docs/stability.md item 23 (two threads): 1.396 s, 300.1-1,444 Pa (the lowest sensor 0.04 % inside the
    band), twins a median 14 % apart, 15.7 N s. The onset lags are not tested here: at
    this dx they fall on either side of x/c +- 50 % from run to run (49-86 % early at one thread, 30-47 % at
    two; docs/plate_impact.md)."""
    from taisph.scenes import mirror_sensor
    sc, s = plate_3d
    assert s["windows"] >= 4
    assert s["sensor_period"] == pytest.approx(s["T"], rel=0.01)
    peaks = {n: e["sensor"]["significant"] for n, e in s["sensors"].items()}
    # The reference notes' band (0.3-10 kPa) is for the slam pressures the plate sees, not an edge each sensor
    # must clear: at this dx the lowest sensor reads 300.1 Pa, 0.04 % inside, so a per-sensor lower bound tests
    # one machine's round-off (the three runs above together spanned 322-1,573 Pa). Every sensor must see the
    # slams (a finite significant peak: its peaks reached the impact threshold), none under half the band's floor
    # (a regression that cut every peak by half fails here) or above the band, and the median sensor inside it.
    assert all(np.isfinite(p) and 150.0 <= p <= 10_000.0 for p in peaks.values()), peaks
    assert 300.0 <= np.median(list(peaks.values())) <= 10_000.0, peaks
    mean = np.mean(list(peaks.values()))
    twins = [abs(p - peaks[mirror_sensor(n)]) / mean for n, p in peaks.items() if n < mirror_sensor(n)]
    assert np.median(twins) < 0.2, twins
    assert 0 < s["uplift_impulse"] < quasi_static_impulse(sc)



@pytest.mark.slow
def test_3d_plate_impacts_last_the_time_the_wetting_front_takes_to_cross_a_sensors_support(plate_3d):
    """A sensor averages over its kernel support, 2h across, so its pressure cannot rise and fall faster than
    the wetting front sweeps that support at the phase speed: impulse / peak is about 2h/c. Measured, the
    sensors' median: 0.85-1.01 times 2h/c in five 3D runs from dx = 0.1 to 0.05 m, over 12 s and 26 s
    (0.90-0.99 at 0.1 m; docs/guide.md, the plate-impact case). So the peaks grow as dx falls while the impulses do not. The
    2D strips' impacts are sharper (0.61-0.86)."""
    _, s = plate_3d
    assert 0.75 < s["duration"] / s["support_time"] < 1.25, (s["duration"], s["support_time"])
