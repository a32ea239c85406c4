"""Linear wave and wave-maker theory against the tabulated reference (tests/data, computed from the textbook
formulas): dispersion, Biesel's piston transfer function, Madsen's second-order term, the paper's wave."""
import math
import pathlib

import numpy as np
import pytest

from taisph import waves
from taisph.scenes import REFLECTION_SPACING as REFLECTION
from taisph.waves import (LinearWave, PistonMotion, SeriesMotion, flap_height_to_stroke, madsen_second_order,
                          piston_height_to_stroke, ramp, wavenumber)

DATA = pathlib.Path(__file__).resolve().parents[1] / "data"


def table(name):
    return np.genfromtxt(DATA / name, delimiter=",", names=True)


def test_dispersion_and_stroke_match_the_table():
    tab = table("dispersion_and_stroke_h0.8_H0.125.csv")
    for row in tab:
        w = LinearWave(H=0.125, T=float(row["T_s"]), d=0.8)
        assert w.k == pytest.approx(row["k_1_m"], rel=1e-7)
        assert w.L == pytest.approx(row["L_m"], rel=1e-7)
        assert w.c == pytest.approx(row["c_m_s"], rel=1e-7)
        assert w.cg == pytest.approx(row["cg_m_s"], rel=1e-7)
        assert w.ursell == pytest.approx(row["Ursell"], rel=1e-6)
        assert piston_height_to_stroke(w.k * w.d) == pytest.approx(row["H_over_S_piston"], rel=1e-7)
        assert madsen_second_order(0.125, 0.8, w.k) == pytest.approx(row["madsen_o2_m_for_H0125"], rel=1e-6)


def test_transfer_functions_match_biesel_table_and_limits():
    tab = table("biesel_transfer_functions.csv")
    for row in tab:
        kd = float(row["kh"])
        assert piston_height_to_stroke(kd) == pytest.approx(row["H_over_S_piston"], rel=1e-6)
        assert flap_height_to_stroke(kd) == pytest.approx(row["H_over_S_flap_bottom_hinged"], rel=1e-6)
    assert piston_height_to_stroke(0.01) == pytest.approx(0.01, rel=1e-4)   # shallow water: H/S = kd
    assert piston_height_to_stroke(20.0) == pytest.approx(2.0, rel=1e-6)    # deep water: H/S = 2


def test_the_papers_wave():
    ref = {r["quantity"].decode() if isinstance(r["quantity"], bytes) else r["quantity"]: r["value"]
           for r in np.genfromtxt(DATA / "target_case_T1.4_h0.8_H0.125.csv", delimiter=",", names=True,
                                  dtype=None, encoding="utf-8")}
    p = PistonMotion(LinearWave(H=0.125, T=1.4, d=0.8))
    assert p.wave.L == pytest.approx(ref["wavelength_L_m"], rel=1e-7)
    assert p.wave.k * p.wave.d == pytest.approx(ref["kh"], rel=1e-7)
    assert p.stroke == pytest.approx(ref["piston_full_stroke_S_m"], rel=1e-7)
    assert madsen_second_order(0.125, 0.8, p.wave.k) == pytest.approx(
        ref["Madsen_2nd_harmonic_paddle_amplitude_o2_m"], rel=1e-6)


def test_piston_motion_starts_at_rest_follows_eq_27_after_the_ramp_and_velocity_is_its_derivative():
    p = PistonMotion(LinearWave(H=0.125, T=1.4, d=0.8), ramp_periods=2)
    assert p.displacement(0.0) == 0.0 and p.velocity(0.0) == 0.0
    assert np.abs(p.displacement(np.linspace(0, 10, 1001))).max() <= 0.5 * p.stroke * (1 + 1e-12)
    t = np.linspace(2 * 1.4, 6 * 1.4, 200)
    w = 2 * math.pi / 1.4
    s = p.stroke
    # after the ramp, Eq. 27: S0 = -(S/2) cos(wt) about the rest position
    np.testing.assert_allclose(p.displacement(t), -0.5 * s * np.cos(w * t), atol=1e-12)
    np.testing.assert_allclose(p.velocity(t), 0.5 * s * w * np.sin(w * t), atol=1e-12)
    tt = np.linspace(0, 4 * 1.4, 4001)
    num = np.gradient(p.displacement(tt), tt)
    np.testing.assert_allclose(p.velocity(tt)[1:-1], num[1:-1], atol=2e-4 * s * w)
    p2 = PistonMotion(LinearWave(H=0.125, T=1.4, d=0.8), ramp_periods=2, second_order=True)
    assert p2.o2 == pytest.approx(-0.00053458327, rel=1e-6)
    num2 = np.gradient(p2.displacement(tt), tt)
    np.testing.assert_allclose(p2.velocity(tt)[1:-1], num2[1:-1], atol=2e-4 * s * w)


def test_ramp_is_smooth_and_bounded():
    r, dr = ramp(np.linspace(-1, 5, 601), 2.0)
    assert r.min() == 0.0 and r.max() == 1.0 and np.all(np.diff(r) >= 0) and np.all(dr >= 0)


def test_breaking_and_invalid_waves_are_clear_errors():
    with pytest.raises(ValueError, match="breaks by steepness.*Miche"):
        PistonMotion(LinearWave(H=0.5, T=1.4, d=0.8))
    with pytest.raises(ValueError, match="must all be positive"):
        wavenumber(1.4, -0.8)
    with pytest.raises(ValueError, match="Madsen"):
        PistonMotion(LinearWave(H=0.05, T=8.0, d=0.3), second_order=True)


def test_series_motion_interpolates_and_rejects_bad_series():
    m = SeriesMotion(t=(0.0, 1.0, 2.0), x=(0.0, 0.1, 0.0))
    assert m.displacement(0.5) == pytest.approx(0.05) and m.velocity(0.5) == pytest.approx(0.1)
    assert m.velocity(1.5) == pytest.approx(-0.1) and m.velocity(3.0) == 0.0 and m.displacement(3.0) == 0.0
    with pytest.raises(ValueError, match="increase strictly"):
        SeriesMotion(t=(0.0, 0.0, 1.0), x=(0, 0, 0))
    with pytest.raises(ValueError, match="non-finite"):
        SeriesMotion(t=(0.0, 1.0), x=(0, float("nan")))


# -- gauge-record analysis on synthetic records with known answers ------------------------------------------
def _record(x, t, a_i, a_r, k, omega, a2=0.0):
    return (a_i * np.cos(k * x - omega * t) + a_r * np.cos(k * x + omega * t + 0.7)
            + a2 * np.cos(2 * (k * x - omega * t)))


def test_harmonics_recover_amplitude_on_uneven_steps():
    rng = np.random.default_rng(1)
    T = 1.4
    t = np.sort(rng.uniform(0, 5 * T, 3000))
    eta = 0.003 + 0.06 * np.cos(2 * np.pi / T * t - 0.4) + 0.005 * np.cos(4 * np.pi / T * t)
    a0, (a1, a2) = waves.harmonics(t, eta, T)
    assert a0 == pytest.approx(0.003, abs=1e-6)
    assert abs(a1) == pytest.approx(0.06, rel=1e-6)
    assert np.angle(a1) == pytest.approx(0.4, abs=1e-6)
    assert abs(a2) == pytest.approx(0.005, rel=1e-5)


def test_zero_crossing_heights_and_periods():
    T = 1.4
    t = np.linspace(0, 10 * T, 20001)
    eta = 0.0625 * np.sin(2 * np.pi / T * t + 0.3)
    heights, periods = waves.zero_crossing_waves(t, eta)
    assert len(heights) == 9
    np.testing.assert_allclose(heights, 0.125, rtol=1e-4)
    np.testing.assert_allclose(periods, T, rtol=1e-6)
    # noise of 2.4 % of H (a rough surface) splits no wave
    rough = eta + np.random.default_rng(3).normal(0.0, 0.003, t.shape)
    heights, periods = waves.zero_crossing_waves(t, rough)
    assert len(heights) == 9
    np.testing.assert_allclose(periods, T, rtol=0.02)
    assert len(waves.zero_crossing_waves(t, rough, hysteresis=0)[1]) > 9


def test_incident_and_reflected_waves_separate():
    wave = waves.LinearWave(H=0.125, T=1.4, d=0.8)
    k, w = wave.k, wave.omega
    t = np.linspace(0, 4 * wave.T, 4001)
    xs = 3.0 + np.array(REFLECTION) * wave.L
    amps = [waves.harmonics(t, _record(x, t, 0.06, 0.012, k, w, a2=0.004), wave.T)[1][0] for x in xs]
    a_i, a_r, res = waves.separate_incident_reflected(xs, amps, k)
    assert abs(a_i) == pytest.approx(0.06, rel=1e-6)
    assert abs(a_r) / abs(a_i) == pytest.approx(0.2, rel=1e-5)
    assert res < 1e-6
    # two gauges (Goda & Suzuki) give the same answer
    a_i2, a_r2, _ = waves.separate_incident_reflected(xs[:2], amps[:2], k)
    assert abs(a_r2) / abs(a_i2) == pytest.approx(0.2, rel=1e-5)
    with pytest.raises(ValueError, match="half a wavelength"):
        waves.separate_incident_reflected([0.0, wave.L / 2], amps[:2], k)


def test_wavenumber_fit_finds_the_wavelength():
    wave = waves.LinearWave(H=0.125, T=1.4, d=0.8)
    k_true = wave.k * 1.03  # a wave 3 % shorter than linear theory's
    t = np.linspace(0, 4 * wave.T, 4001)
    xs = np.array([1.0, 2.0, 3.0, 3.3, 3.7, 4.0])
    amps = [waves.harmonics(t, _record(x, t, 0.06, 0.005, k_true, wave.omega), wave.T)[1][0] for x in xs]
    assert waves.fit_wavenumber(xs, amps, wave.k) == pytest.approx(k_true, rel=1e-4)


def test_flume_summary_on_a_synthetic_run_recovers_incident_and_reflected_waves():
    """A run object with the `wave_flume` scene's gauges and records of an incident wave of height 0.12 m plus a
    reflected one of 0.024 m (Kr = 0.2) with a 2 % longer wavelength than linear theory: flume_summary finds the
    wavelength, the period, Kr and the incident height; reflection() agrees given the same wavenumber."""
    from types import SimpleNamespace

    from taisph import scenes

    scene = scenes.wave_flume(dx=0.04)
    wave = waves.LinearWave(H=0.125, T=1.4, d=0.8)
    k = wave.k / 1.02
    t = np.arange(0.0, 24.0, 0.005)
    records = {g.name: 0.8 + _record(g.position[0], t, 0.06, 0.012, k, wave.omega) for g in scene.gauges}
    run = SimpleNamespace(scene=scene, t=t, gauges=records)
    s = waves.flume_summary(run)
    assert s["L_error"] == pytest.approx(0.02, abs=2e-4)
    assert abs(s["period_error"]) < 1e-3
    assert s["reflection"] == pytest.approx(0.2, rel=1e-3)
    assert s["H_incident"] == pytest.approx(0.12, rel=1e-3)
    assert s["reflection_from"] == pytest.approx(13.9, abs=0.05)
    kr, h_inc, h_ref, res = waves.reflection(run, wave, ["r0", "r1", "r2"], s["reflection_from"], k=k)
    assert kr == pytest.approx(0.2, rel=1e-6) and h_ref == pytest.approx(0.024, rel=1e-6) and res < 1e-6
    with pytest.raises(ValueError, match="no gauge 'r9'"):
        waves.reflection(run, wave, ["r0", "r9"], 14.0)
    # a run that ends before the reflected wave is back reports no reflection
    short = SimpleNamespace(scene=scene, t=t[t < 12.0], gauges={n: r[t < 12.0] for n, r in records.items()})
    assert math.isnan(waves.flume_summary(short)["reflection"])


def test_piston_transfer_function_takes_its_deep_water_limit_where_sinh_overflows():
    """H/S -> 2 as kd grows; at kd beyond a double's sinh (about 710) it must still answer 2, not overflow (a
    property test drew a 1e9 m deep flume)."""
    assert piston_height_to_stroke(349.0) == 2.0 == piston_height_to_stroke(351.0) == piston_height_to_stroke(4e9)
    assert piston_height_to_stroke(20.0) == pytest.approx(2.0, rel=1e-15)
