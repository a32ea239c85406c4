"""Impact statistics (taisph.impact) on synthetic pressure series with known answers."""
import math

import numpy as np
import pytest

from taisph.impact import (impact_windows, impacts, median_of_medians, plate_mean_significant, row_lags,
                           significant_error, significant_peak, wave_bootstrap_error, wave_table)

T = 1.4


def slam_series(amplitudes, t0=2.0, lag=0.0, dt=0.002, t_end=None, noise=0.0, seed=1, ringing=()):
    """One impact a period: a short peak (10 ms) of the given amplitude (Pa), then a slow positive hump of
    200 Pa and a suction of -100 Pa half a period later; starting at t0 + lag + k T. Waves listed in `ringing`
    ring after the peak: an oscillation of 30 % of it with a 20 ms period, decaying over 40 ms."""
    t_end = t0 + T * (len(amplitudes) + 1) if t_end is None else t_end
    t = np.arange(0.0, t_end, dt)
    p = np.zeros_like(t)
    for k, a in enumerate(amplitudes):
        tk = t0 + lag + k * T
        s = t - tk
        p += a * np.exp(-(s / 0.01) ** 2)
        p += 200.0 * np.exp(-((s - 0.15) / 0.08) ** 2) - 100.0 * np.exp(-((s - 0.7) / 0.08) ** 2)
        if k in ringing:
            p += np.where(s > 0.01, 0.3 * a * np.sin(2 * np.pi * (s - 0.01) / 0.02) * np.exp(-s / 0.04), 0.0)
    p += noise * np.random.default_rng(seed).standard_normal(len(t))
    return t, p


def test_significant_peak_is_the_mean_of_the_highest_third():
    assert significant_peak([1, 2, 3, 4, 5, 6]) == pytest.approx(5.5)
    assert significant_peak([3.0, 1.0]) == 3.0          # fewer than three: the largest
    assert significant_peak([1, 9, 2, 8, 3, 7, 4]) == pytest.approx(8.5)  # floor(7 / 3) = 2 of them
    assert math.isnan(significant_peak([]))
    with pytest.raises(ValueError, match="fraction"):
        significant_peak([1.0], fraction=0.0)


def test_per_wave_peaks_period_and_significant_peak_of_a_slamming_series():
    amps = 1500.0 + 600.0 * np.sin(np.arange(9) * 1.7)   # peaks that vary from wave to wave
    t, p = slam_series(amps, ringing=(2, 5))
    found = impacts(t, p, T, threshold=100.0)
    assert found.n == len(amps)
    np.testing.assert_allclose(found.peak, amps + 200.0 * math.exp(-(0.15 / 0.08) ** 2), rtol=2e-3)
    assert found.period == pytest.approx(T, rel=1e-3)
    top = np.sort(found.peak)[::-1][:3].mean()
    assert found.significant == pytest.approx(top)
    assert found.significant == pytest.approx(np.sort(amps)[::-1][:3].mean(), rel=5e-3)
    # onset: the rise of the 10 ms peak through 100 Pa, a few ms before the peak
    assert np.all((found.t_peak - found.onset > 0) & (found.t_peak - found.onset < 0.03))
    # the ringing waves undershoot within the quarter period after the peak; the slow suction half a period
    # on does not count
    ringing = np.isin(np.arange(len(amps)), (2, 5))
    assert np.all(found.suction_share[ringing] > 0.02) and np.all(found.suction_share[~ringing] == 0)
    # oscillation: a little over 1 for the clean waves (the hump), more where they ring
    assert np.all(found.oscillation[~ringing] < 1.2) and np.all(found.oscillation[ringing] > 1.25)
    # the impulse of a clean wave: the peak's sqrt(pi) a tau plus the hump's (the ringing adds its positive lobes)
    expected = math.sqrt(math.pi) * 0.01 * amps + math.sqrt(math.pi) * 0.08 * 200.0
    np.testing.assert_allclose(found.impulse[~ringing], expected[~ringing], rtol=1e-3)
    assert np.all(found.impulse[ringing] > expected[ringing])


def test_duration_is_the_width_of_the_impulse_at_the_peaks_height_whatever_the_amplitude():
    """A Gaussian pulse A exp(-(t/tau)^2) holds sqrt(pi) A tau: its duration is sqrt(pi) tau for every A."""
    t = np.arange(0.0, 8.0, 0.0005)
    for tau in (0.01, 0.04):
        p = np.zeros_like(t)
        amps = (500.0, 1500.0, 4000.0, 900.0)
        for k, a in enumerate(amps):
            p += a * np.exp(-((t - 2.0 - k * T) / tau) ** 2)
        found = impacts(t, p, T, threshold=100.0)
        assert found.n == len(amps)
        np.testing.assert_allclose(found.duration, math.sqrt(math.pi) * tau, rtol=1e-3)


def test_dry_windows_and_a_dry_series_give_no_impact():
    t, p = slam_series([1000.0, 0.0, 0.0, 1000.0, 1000.0])
    found = impacts(t, p, T, threshold=300.0)   # the hump (200 Pa) alone is under the threshold
    assert found.n == 3
    assert found.period == pytest.approx(T, rel=1e-3)   # the gap over the dry windows is not a period
    none = impacts(t, np.zeros_like(t), T)
    assert none.n == 0 and math.isnan(none.significant) and math.isnan(none.period)


def test_windows_put_the_impacts_mid_window():
    t, p = slam_series([1000.0] * 6, t0=2.3)
    starts = impact_windows(t, p, T, t_start=1.0)
    phase = (2.3 - starts) % T
    np.testing.assert_allclose(phase, 0.5 * T, atol=0.01)
    assert starts[0] >= 1.0 and starts[-1] + T <= t[-1]


def test_row_lags_recover_the_shift_between_rows():
    amps = [1200.0, 1500.0, 1300.0, 1600.0]
    t, p0 = slam_series(amps)
    windows = impact_windows(t, p0, T, t_start=0.5)
    found, rows = {}, {}
    for r, lag in enumerate((0.0, 0.09, 0.18)):
        for c in range(2):
            _, p = slam_series(amps, lag=lag)
            found[f"s{5 * r + c + 1}"] = impacts(t, p, T, windows=windows)
            rows[f"s{5 * r + c + 1}"] = r
    lags = row_lags(found, rows)
    assert lags[0] == pytest.approx(0.0, abs=1e-9)
    assert lags[1] == pytest.approx(0.09, abs=0.003) and lags[2] == pytest.approx(0.18, abs=0.003)


def test_oscillation_separates_a_noisy_series_from_a_clean_one():
    _, clean = slam_series([1000.0] * 8)
    t, noisy = slam_series([1000.0] * 8, noise=50.0)
    assert np.median(impacts(t, noisy, T, threshold=300.0).oscillation) > \
        3 * np.median(impacts(t, clean, T, threshold=300.0).oscillation)


def test_bad_series_are_refused():
    with pytest.raises(ValueError, match="one length"):
        impacts(np.arange(5.0), np.arange(4.0), T)
    with pytest.raises(ValueError, match="positive period"):
        impact_windows(np.arange(5.0), np.arange(5.0), 0.0)


def test_significant_error_reads_the_scatter_of_the_significant_peak_over_waves():
    """Against the true spread of the statistic (many independent sets of waves): close with 15 waves, the
    documented underestimate with four; reproducible (fixed seed); NaN with one wave."""
    rng = np.random.default_rng(7)
    for n, lo, hi in ((15, 0.8, 1.1), (4, 0.5, 0.8)):
        sets = rng.normal(1000.0, 200.0, size=(400, n))
        true = np.std([significant_peak(s) for s in sets], ddof=1)
        est = np.mean([significant_error(s, resamples=400) for s in sets])
        assert lo < est / true < hi, (n, est, true)
    peaks = sets[0]
    assert significant_error(peaks) == significant_error(peaks)
    assert significant_error([5.0, 5.0, 5.0]) == 0.0
    assert math.isnan(significant_error([900.0]))
    with pytest.raises(ValueError, match="resamples"):
        significant_error(peaks, resamples=1)


def test_wave_table_lines_up_the_sensors_waves_and_marks_dry_ones():
    """Two sensors cut with the same windows: the table holds each one's per-wave peaks in its window's column,
    NaN where a sensor stayed under the threshold; the plate-wide statistics skip those."""
    t, p1 = slam_series([1500.0, 900.0, 1200.0, 700.0])
    _, p2 = slam_series([800.0, 50.0, 600.0, 1000.0])   # dry in the second wave (50 + the hump < 300 Pa)
    windows = impact_windows(t, p1, T, t_start=1.0)
    found = {n: impacts(t, p, T, threshold=300.0, windows=windows) for n, p in (("s1", p1), ("s2", p2))}
    table = wave_table(found, windows)
    assert table.shape == (2, 5) and found["s1"].n == 4   # the series runs on a period past the last wave
    np.testing.assert_array_equal(table[0, :4], found["s1"].peak)
    assert np.all(np.isnan(table[:, 4])) and np.isnan(table[1, 1])
    assert np.all(np.isfinite(table[1, [0, 2, 3]]))
    np.testing.assert_array_equal(table[1, [0, 2, 3]], found["s2"].peak)
    assert plate_mean_significant(table) == pytest.approx(0.5 * (found["s1"].significant + found["s2"].significant))
    assert plate_mean_significant(np.full((2, 3), np.nan)) != plate_mean_significant(np.full((2, 3), np.nan))
    assert median_of_medians(np.array([[1.0, 3.0, np.nan], [np.nan, np.nan, np.nan], [5.0, 7.0, 9.0]])) == 4.5


def test_wave_bootstrap_error_follows_the_sensors_correlation():
    """The plate mean's error over many independent sets of 15 waves, for five sensors that scatter
    independently and for five that one crest sets alike: drawing the waves whole reads both within the
    significant peak's own bootstrap accuracy, where the correlated error is about sqrt(5) times the other."""
    rng = np.random.default_rng(11)
    sets, n_waves = 150, 15
    ratios, trues = {}, {}
    for label in ("independent", "correlated"):
        if label == "independent":
            tables = rng.normal(1000.0, 200.0, size=(sets, 5, n_waves))
        else:
            tables = np.repeat(rng.normal(1000.0, 200.0, size=(sets, 1, n_waves)), 5, axis=1)
        true = np.std([plate_mean_significant(tb) for tb in tables], ddof=1)
        est = np.mean([wave_bootstrap_error(tb, plate_mean_significant, resamples=150, seed=k)
                       for k, tb in enumerate(tables)])
        ratios[label], trues[label] = est / true, true
    assert 0.8 < ratios["independent"] < 1.15 and 0.8 < ratios["correlated"] < 1.15, ratios
    assert 1.8 < trues["correlated"] / trues["independent"] < 2.7, trues
    one = np.ones((3, 1))
    assert math.isnan(wave_bootstrap_error(one, plate_mean_significant))
    # one wave with an impact among waves without: no scatter to measure (it read 1.8e-15 N s, round-off)
    lone = np.array([[np.nan, 11.2, np.nan, np.nan]])
    assert math.isnan(wave_bootstrap_error(lone, lambda tb: float(np.nanmedian(tb))))
    with pytest.raises(ValueError, match="sensor, wave"):
        wave_bootstrap_error(np.ones(4), plate_mean_significant)
    with pytest.raises(ValueError, match="resamples"):
        wave_bootstrap_error(np.ones((2, 4)), plate_mean_significant, resamples=1)


def test_filtered_is_exact_for_a_linear_series_on_uneven_steps_and_keeps_an_impulse():
    from taisph.impact import filtered
    rng = np.random.default_rng(3)
    t = np.unique(rng.uniform(0.0, 10.0, 500))
    p = 2.0 * t + 1.0
    f = filtered(t, p, 0.5)
    inside = (t > 0.3) & (t < 9.7)
    assert np.abs(f[inside] - p[inside]).max() < 1e-9
    # a pulse much briefer than the filter: its peak becomes its impulse over the duration
    t = np.linspace(0.0, 1.0, 20001)
    tau = 1e-3
    p = np.exp(-((t - 0.5) / tau) ** 2)
    assert filtered(t, p, 0.04).max() == pytest.approx(np.sqrt(np.pi) * tau / 0.04, rel=1e-6)


def test_a_filtered_peak_does_not_grow_with_the_step_where_the_raw_one_does():
    """The mechanism of the plate's raw peaks (docs/stability.md): a first contact is a pressure impulse J
    delivered within one step, so its sampled peak is J/dt; over a fixed 40 ms the peak is J/0.04 at any dt."""
    from taisph.impact import filtered
    J = 30.0  # Pa s
    peaks, smooth = [], []
    for dt in (0.008, 0.004, 0.002, 0.001):
        t = np.arange(0.0, 1.0, dt)
        p = np.zeros_like(t)
        p[len(t) // 2] = J / dt   # the impulse in one step (trapezoid: J over the two half-steps beside it)
        peaks.append(p.max())
        smooth.append(filtered(t, p, 0.04).max())
    assert peaks[-1] / peaks[0] == pytest.approx(8.0)
    assert max(smooth) / min(smooth) < 1.0 + 1e-9
    assert smooth[0] == pytest.approx(J / 0.04)


def test_filtered_refuses_bad_input():
    from taisph.impact import filtered
    with pytest.raises(ValueError, match="positive time"):
        filtered([0.0, 1.0], [0.0, 1.0], 0.0)
    with pytest.raises(ValueError, match="increase strictly"):
        filtered([0.0, 0.0, 1.0], [0.0, 1.0, 2.0], 0.1)
