"""Wave-impact statistics of pressure series under a plate (numpy, no Taichi).

Regular waves hit the plate once a period, so a series is cut into consecutive one-period windows placed so
that the impacts lie mid-window (the phase of the series' largest value). In each window:

- the **peak** is the largest pressure; a window whose peak stays under `threshold` (Pa) is dry and dropped;
- the **onset** is the first time the pressure reaches `threshold`;
- the **impulse** is the integral of the positive pressure (Pa s);
- the **suction share** is the share of samples in the quarter period after the peak that fall below
  -`suction` x the peak: the "unphysical negative pressures after the peak" that Zheng et al. (2014) report
  for standard ISPH (the slow suction as the crest leaves the plate comes later, about half a period on);
- the **oscillation** is the window's total variation over twice its range: 1 for a pressure that rises and
  falls once, larger the more it rings or is noisy;
- the **duration** is the impulse over the peak (s): the width of a rectangle of the peak's height holding the
  wave's impulse, sqrt(pi) tau for a Gaussian pulse exp(-(t/tau)^2).

A sensor reads a kernel-weighted mean over its support (2h across), so when the wetting front sweeps it at the
phase speed c its pressure cannot rise and fall in less than about 2h/c, whatever the flow's own time scale.
`plate_summary` gives that **support time** beside the sensors' median duration: where they agree the peaks are
set by the resolution and grow as dx falls, while the impulses do not (docs/guide.md, the plate-impact case).

The **significant peak pressure** (the paper: "the average value of the largest peak pressure") is defined
here as the mean of the highest third of the per-wave peaks, like the significant wave height H1/3; with
fewer than three waves it is the largest peak. Its **standard error** (`significant_error`) is the spread of
that statistic over the waves: the standard deviation of the significant peak of bootstrap resamples of the
per-wave peaks (drawn with replacement, a fixed seed, so the figure is reproducible). Two runs whose significant
peaks differ by less than about twice their combined standard error are not distinguishable with the waves
they have. The bootstrap reads the scatter well from about 15 waves on (within 10 % for normally scattered
peaks) and too low with few (by some 40 % with four waves, a 12 s run, where the statistic is the largest peak).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scenes import mirror_sensor
from .waves import LinearWave


@dataclass
class Impacts:
    """Per-wave impact figures of one series; arrays have one entry per wet window."""

    t_peak: np.ndarray    # s
    peak: np.ndarray      # Pa
    onset: np.ndarray     # s
    impulse: np.ndarray   # Pa s
    suction_share: np.ndarray  # share of the quarter period after the peak below -suction * peak
    oscillation: np.ndarray  # total variation / (2 x range): 1 for a single rise and fall
    window: np.ndarray    # s, start of each wet window

    @property
    def n(self) -> int:
        return len(self.peak)

    @property
    def significant(self) -> float:
        return significant_peak(self.peak)

    @property
    def duration(self) -> np.ndarray:
        """Impulse over peak of each wave (s)."""
        return self.impulse / self.peak

    @property
    def significant_error(self) -> float:
        return significant_error(self.peak)

    @property
    def period(self) -> float:
        """Mean time between the peaks of consecutive windows (s; a dry window between two wet ones breaks the
        pair); NaN without such a pair."""
        if self.n < 2:
            return math.nan
        step = np.diff(self.window)
        pairs = np.abs(step - np.min(step)) < 1e-6 * max(1.0, float(np.min(step)))
        return float(np.mean(np.diff(self.t_peak)[pairs])) if pairs.any() else math.nan


def significant_peak(peaks, fraction: float = 1 / 3) -> float:
    """Mean of the highest `fraction` of `peaks` (at least one of them); NaN for none."""
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction={fraction!r} must be in (0, 1], e.g. 1/3")
    peaks = np.sort(np.asarray(peaks, float))[::-1]
    if len(peaks) == 0:
        return math.nan
    return float(peaks[: max(1, int(math.floor(fraction * len(peaks) + 1e-9)))].mean())


def significant_error(peaks, fraction: float = 1 / 3, resamples: int = 2000, seed: int = 0) -> float:
    """Bootstrap standard error of `significant_peak(peaks, fraction)`: the standard deviation of the
    significant peak over `resamples` resamples of the peaks with replacement (generator seeded by `seed`);
    NaN for fewer than two peaks (one wave says nothing about the spread)."""
    peaks = np.asarray(peaks, float)
    if not (isinstance(resamples, int) and resamples >= 2):
        raise ValueError(f"resamples={resamples!r} must be an integer >= 2, e.g. 2000")
    if len(peaks) < 2:
        return math.nan
    draws = np.random.default_rng(seed).choice(peaks, size=(resamples, len(peaks)), replace=True)
    k = max(1, int(math.floor(fraction * len(peaks) + 1e-9)))
    top = -np.sort(-draws, axis=1)[:, :k].mean(axis=1)
    return float(np.std(top, ddof=1))


def wave_table(found: dict, windows, attr: str = "peak") -> np.ndarray:
    """[sensor, window] array of the per-wave figure `attr` ("peak", "impulse", ...) of the Impacts in `found`
    ({name: Impacts}, in its order), all cut with the same `windows`; NaN where a sensor was dry that wave."""
    windows = np.asarray(windows, float)
    table = np.full((len(found), len(windows)), np.nan)
    for i, im in enumerate(found.values()):
        for a, v in zip(im.window, getattr(im, attr)):
            k = int(np.argmin(np.abs(windows - a)))
            if len(windows) and abs(windows[k] - a) < 1e-9 * max(1.0, abs(a)):
                table[i, k] = v
    return table


def plate_mean_significant(peaks: np.ndarray, fraction: float = 1 / 3) -> float:
    """Mean over the sensors (rows of a `wave_table` of peaks) of each one's significant peak over its wet
    waves; a sensor dry in every wave is left out; NaN if all are."""
    sig = [significant_peak(row[np.isfinite(row)], fraction) for row in np.asarray(peaks, float)]
    sig = [v for v in sig if math.isfinite(v)]
    return float(np.mean(sig)) if sig else math.nan


def median_of_medians(values: np.ndarray) -> float:
    """Median over the sensors (rows) of each one's median over its wet waves (columns); NaN if none is wet."""
    med = [float(np.median(row[np.isfinite(row)])) for row in np.asarray(values, float) if np.isfinite(row).any()]
    return float(np.median(med)) if med else math.nan


def wave_bootstrap_error(table, statistic, resamples: int = 2000, seed: int = 0) -> float:
    """Bootstrap standard error of `statistic(table)` over the waves: the columns of `table` ([sensor, wave],
    a `wave_table`) are drawn with replacement, whole, so every sensor keeps the waves it shared with the others
    and the error of a plate-wide figure holds the sensors' correlation (one crest hits them all; treating
    them as independent would shrink it by up to the square root of their number). NaN with fewer than two
    waves that hold a finite value (a wave with no impact at any sensor is NaN): with one, every resample
    gives the same figure and the "error" would be round-off, not a measure of the scatter."""
    table = np.asarray(table, float)
    if table.ndim != 2:
        raise ValueError(f"table must be [sensor, wave], got shape {table.shape}")
    if not (isinstance(resamples, int) and resamples >= 2):
        raise ValueError(f"resamples={resamples!r} must be an integer >= 2, e.g. 2000")
    n = table.shape[1]
    if n < 2 or int(np.isfinite(table).any(axis=0).sum()) < 2:
        return math.nan
    draws = np.random.default_rng(seed).integers(0, n, size=(resamples, n))
    values = np.array([statistic(table[:, d]) for d in draws])
    values = values[np.isfinite(values)]
    return float(np.std(values, ddof=1)) if len(values) >= 2 else math.nan


def filtered(t, p, duration: float) -> np.ndarray:
    """The centred running mean of p over a fixed `duration` (s) at each sample time: (1/tau) times the
    integral of p over [t - tau/2, t + tau/2] (p linear between samples, so uneven steps weigh right; the
    series' ends are held at their first and last values). An impact's single-step peak carries a pressure
    impulse that a shorter step makes taller and briefer (Cooker & Peregrine 1995: in incompressible flow a
    flat impact has a finite pressure impulse and no finite peak), so its peak grows as dt falls; the peak of
    the mean over a fixed duration keeps the impulse and not the step, and is what a structure whose response
    time is `duration` feels (how far it converges in dt, by formulation: docs/stability.md, the plate strip
    against dt)."""
    t, p = np.asarray(t, float), np.asarray(p, float)
    if t.shape != p.shape or t.ndim != 1:
        raise ValueError(f"t and p must be 1D series of one length, got {t.shape} and {p.shape}")
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration={duration!r} must be a positive time (s)")
    if t.size < 2:
        return p.copy()
    if np.any(np.diff(t) <= 0):
        raise ValueError("t must increase strictly")
    area = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(t))])

    def integral(x):   # integral of p from t[0] to x, x anywhere (held constant beyond the ends)
        x = np.asarray(x, float)
        inside = np.clip(x, t[0], t[-1])
        k = np.clip(np.searchsorted(t, inside, side="right") - 1, 0, t.size - 2)
        s = inside - t[k]
        slope = (p[k + 1] - p[k]) / (t[k + 1] - t[k])
        part = area[k] + s * (p[k] + 0.5 * slope * s)
        return part + np.where(x < t[0], (x - t[0]) * p[0], 0.0) + np.where(x > t[-1], (x - t[-1]) * p[-1], 0.0)

    half = 0.5 * duration
    return (integral(t + half) - integral(t - half)) / duration


def impact_windows(t, p, T: float, t_start: float = 0.0, t_stop: float | None = None):
    """Start times of the whole one-period windows in [t_start, t_stop] placed with the series' largest value
    (after t_start) mid-window."""
    t, p = np.asarray(t, float), np.asarray(p, float)
    if not T > 0:
        raise ValueError(f"T={T!r} must be a positive period (s)")
    t_stop = t[-1] if t_stop is None else t_stop
    live = (t >= t_start) & (t <= t_stop)
    if not live.any():
        return np.zeros(0)
    t_max = t[live][np.argmax(p[live])]
    first = t_max - 0.5 * T - math.floor((t_max - 0.5 * T - t_start) / T) * T
    n = int(math.floor((t_stop - first) / T + 1e-9))
    return first + T * np.arange(max(n, 0))


def impacts(t, p, T: float, *, t_start: float = 0.0, t_stop: float | None = None, threshold: float = 100.0,
            suction: float = 0.05, windows=None) -> Impacts:
    """Per-wave impact figures of pressure series p (Pa) at times t (s); see the module docstring. `windows`:
    the window start times to use (default `impact_windows` of p itself); give several sensors the same
    windows to compare their waves one by one."""
    t, p = np.asarray(t, float), np.asarray(p, float)
    if t.shape != p.shape or t.ndim != 1:
        raise ValueError(f"t and p must be 1D series of one length, got {t.shape} and {p.shape}")
    rows = []
    if windows is None:
        windows = impact_windows(t, p, T, t_start, t_stop)
    for a in windows:
        w = (t >= a) & (t < a + T)
        if np.count_nonzero(w) < 3:
            continue
        tw, pw = t[w], p[w]
        k = int(np.argmax(pw))
        if pw[k] < threshold:
            continue
        onset = tw[np.argmax(pw >= threshold)]
        pos = np.maximum(pw, 0.0)
        impulse = float(np.sum(0.5 * (pos[1:] + pos[:-1]) * np.diff(tw)))
        after = (t >= tw[k]) & (t <= tw[k] + 0.25 * T)
        share = float(np.mean(p[after] < -suction * pw[k]))
        osc = float(np.sum(np.abs(np.diff(pw))) / (2.0 * (pw.max() - pw.min())))
        rows.append((tw[k], pw[k], onset, impulse, share, osc, a))
    cols = np.array(rows, float).reshape(-1, 7).T
    return Impacts(*cols)


def row_lags(found: dict, rows: dict) -> dict:
    """Onset lag (s) of each row after row 0: found {sensor: Impacts} cut with the same windows, rows
    {sensor: row}. The lag of a row is the median, over its sensors and the waves that row 0 also saw, of the
    onset minus that wave's mean row-0 onset, less row 0's own (so row 0 is 0); NaN where no wave matches."""
    ref = {}
    for s, r in rows.items():
        if r == 0:
            for a, o in zip(found[s].window, found[s].onset):
                ref.setdefault(round(a, 9), []).append(o)
    ref = {a: float(np.mean(v)) for a, v in ref.items()}
    out = {}
    for r in sorted(set(rows.values())):
        d = [o - ref[round(a, 9)] for s, rr in rows.items() if rr == r
             for a, o in zip(found[s].window, found[s].onset) if round(a, 9) in ref]
        out[r] = float(np.median(d)) if d else math.nan
    return {r: v - out[0] for r, v in out.items()} if 0 in out else out


def sensor_layout(scene) -> dict:
    """{sensor name: (number, row, col, x from the leading edge, y from the centre line)} of a plate_impact
    scene's sensors (names s<number>). Rows and columns are the ranks of the sensors' distinct x and y (the
    paper's layout: row 0 at the leading edge, col 0 at the lowest y, as `scenes.sensor_number`)."""
    plate = scene.solids[0]
    dim = scene.dim
    y_c = None
    if dim == 3:
        y_c = plate.lo[1] if _is_half(scene) else 0.5 * (plate.lo[1] + plate.hi[1])
    xy = {s.name: (s.position[0] - plate.lo[0], 0.0 if dim == 2 else s.position[1] - y_c) for s in scene.sensors}
    xs = np.unique(np.round([v[0] for v in xy.values()], 6))
    ys = np.unique(np.round([v[1] for v in xy.values()], 6))
    if dim == 3 and _is_half(scene):
        ys = np.unique(np.concatenate([ys, -ys]))   # the columns the mirror twins fill
    elif dim == 2:
        ys = np.array([0.0])
    out = {}
    for name, (x, y) in xy.items():
        row = int(np.searchsorted(xs, round(x, 6)))
        col = int(np.searchsorted(ys, round(y, 6))) + (2 if dim == 2 else 0)
        out[name] = (int(name[1:]), row, col, x, y)
    return out


def _is_half(scene) -> bool:
    """Whether a plate_impact scene models the half y >= 0 (its plate starts on the tank's y = 0 face and ends
    short of the far one)."""
    plate, tank = scene.solids[0], scene.tank
    return scene.dim == 3 and abs(plate.lo[1] - tank.lo[1]) < 1e-9 and plate.hi[1] < tank.hi[1] - 1e-9


PEAK_DURATION = 0.04   # s, plate_summary's default filter for the peak that converges in dt (`filtered`)

# plate_summary's plate-wide figures: (its key, its standard error's key, label, unit); the convergence demo's
# table and the parameter studies' rows (taisph.studies) are these
PLATE_FIGURES = (("plate_significant", "plate_significant_error", "plate mean of the significant peaks", "Pa"),
                 ("plate_significant_filtered", "plate_significant_filtered_error",
                  "the same, each sensor filtered over 40 ms (impact.PEAK_DURATION)", "Pa"),
                 ("sensor_impulse", "sensor_impulse_error", "sensors' impulse (median)", "Pa s"),
                 ("uplift_significant", "uplift_significant_error", "significant uplift", "N"),
                 ("uplift_impulse", "uplift_impulse_error", "uplift impulse a wave", "N s"))


def figure_unit(unit: str, dim: int) -> str:
    """A PLATE_FIGURES unit as a run of `dim` reports it: a 2D strip's forces are per metre across (N/m, N s/m)."""
    return f"{unit}/m" if dim == 2 and unit.startswith("N") else unit


PEAK_STEPS = 6         # a filtered peak is resolved when the run's largest step is under duration / this


def _sensor_entries(run, layout: dict, windows, threshold: float, suction: float, peak_duration: float):
    """Per sensor of `layout` (sensor_layout) its entry of plate_summary (the paper's estimate and the Shepard
    probe, medians over the waves), and the sensors' Impacts raw and filtered over peak_duration."""
    t, T = run.t, run.scene.wave_maker.T
    sensors, found, smooth = {}, {}, {}
    for name, (n, row, col, sx, sy) in layout.items():
        entry = dict(number=n, row=row, col=col, x=sx, y=sy)
        for kind, key in (("sensor", name), ("probe", f"p{n}")):
            im = impacts(t, run.probes[key], T, threshold=threshold, suction=suction, windows=windows)
            if kind == "sensor":
                found[name] = im
                smooth[name] = impacts(t, filtered(t, run.probes[key], peak_duration), T, threshold=threshold,
                                       suction=suction, windows=windows)
            entry[kind] = dict(significant=im.significant, significant_error=im.significant_error,
                               waves=im.n, period=im.period,
                               max=float(im.peak.max()) if im.n else math.nan,
                               suction_share=float(np.median(im.suction_share)) if im.n else math.nan,
                               oscillation=float(np.median(im.oscillation)) if im.n else math.nan,
                               impulse=float(np.median(im.impulse)) if im.n else math.nan,
                               duration=float(np.median(im.duration)) if im.n else math.nan)
        entry["sensor"]["significant_filtered"] = smooth[name].significant
        sensors[n] = entry
    return sensors, found, smooth


def _mirror_difference(sensors: dict) -> float:
    """The largest difference between the significant peaks of mirror sensors (scenes.mirror_sensor) over the
    sensors' mean, for a full-width 3D run; NaN where none pairs up."""
    diffs = [abs(e["sensor"]["significant"] - sensors[mirror_sensor(n)]["sensor"]["significant"])
             for n, e in sensors.items() if mirror_sensor(n) in sensors and mirror_sensor(n) != n]
    ref = np.nanmean([e["sensor"]["significant"] for e in sensors.values()])
    return float(np.nanmax(diffs) / ref) if diffs and ref > 0 else math.nan


def plate_summary(run, *, t_start: float | None = None, threshold: float | None = None,
                  suction: float = 0.05, peak_duration: float = PEAK_DURATION) -> dict:
    """Impact figures of a plate_impact run: per sensor (paper's estimate `s<n>` and Shepard probe `p<n>`) the
    Impacts of each wave, with windows common to all sensors (placed on the uplift force's peaks), from
    `t_start` (default: the wave at full height at the plate, ramp + plate distance / c_g) to the end;
    threshold (Pa) 0.1 rho g H by default. Returns plain numbers: per-sensor significant peak, peak count and
    period, suction share and oscillation (medians over waves), the median of the sensors' periods, the row
    onset lags against the phase speed, the significant uplift force (its threshold: the pressure threshold
    times the plate's area) and its median per-wave impulse (N s: chaotic peaks scatter, impulses much less),
    the sensors' median impact duration against the support time 2h/c and, for a full-width run, the largest
    difference between mirror sensors. Plate-wide figures with their bootstrap standard errors over the waves
    (`wave_bootstrap_error`, the waves drawn whole): `plate_significant` (the mean over the sensors of their
    significant peaks), `sensor_impulse` (the median over the sensors of their median impulse a wave) and
    `uplift_impulse_error`. On a half-width run the plate-wide figures are over the modelled sensors, the
    centre line's counted once. The same peaks of each sensor's series filtered over `peak_duration` (s,
    `filtered`): `significant_filtered` per sensor and `plate_significant_filtered` (with its error), the peak
    that keeps the impulse and not the step; `peak_resolved` says whether the run's largest step after t_start
    was under peak_duration / PEAK_STEPS (the step that resolves a peak of that length: docs/stability.md),
    and `dt_largest` gives that step."""
    scene = run.scene
    wm = scene.wave_maker
    g, rho0 = scene.material.g, scene.material.rho0
    wave = LinearWave(H=wm.H, T=wm.T, d=scene.still_water_depth, g=g)
    plate = scene.solids[0]
    T = wm.T
    if t_start is None:
        t_start = wm.ramp_periods * T + (plate.lo[0] - wm.x) / wave.cg
    threshold = 0.1 * rho0 * g * wm.H if threshold is None else threshold
    t = run.t
    uplift = run.forces["uplift_z"]  # the vertical component, in 2D too
    windows = impact_windows(t, uplift, T, t_start)
    layout = sensor_layout(scene)
    sensors, found, smooth = _sensor_entries(run, layout, windows, threshold, suction, peak_duration)
    lags = row_lags(found, {k: v[1] for k, v in layout.items()})
    spacing = {r: float(np.mean([v[3] for v in layout.values() if v[1] == r])) for r in lags}
    x0 = spacing.get(0, 0.0)
    lag_rows = {r: dict(lag=lags[r], expected=(spacing[r] - x0) / wave.c) for r in lags}
    area = float(np.prod(np.asarray(plate.size[:-1])))  # m^2 (m in 2D): the uplift of the threshold pressure
    up = impacts(t, uplift, T, threshold=threshold * area, windows=windows)
    half = _is_half(scene)
    asym = _mirror_difference(sensors) if scene.dim == 3 and not half else math.nan
    all_sig = [e["sensor"]["significant"] for e in sensors.values() if np.isfinite(e["sensor"]["significant"])]
    periods = [e["sensor"]["period"] for e in sensors.values() if np.isfinite(e["sensor"]["period"])]
    durations = [e["sensor"]["duration"] for e in sensors.values() if np.isfinite(e["sensor"]["duration"])]
    peaks, impulses = wave_table(found, windows, "peak"), wave_table(found, windows, "impulse")
    smooth_peaks = wave_table(smooth, windows, "peak")
    live = t >= t_start
    dt_largest = float(np.diff(t[live]).max()) if np.count_nonzero(live) > 1 else math.nan
    up_impulse = wave_table({"uplift": up}, windows, "impulse")
    return dict(T=T, c=wave.c, t_start=t_start, t_end=float(t[-1]), threshold=threshold, windows=len(windows),
                half_width=half, sensors=sensors, row_lags=lag_rows,
                sensor_period=float(np.median(periods)) if periods else math.nan,
                uplift_significant=up.significant, uplift_significant_error=up.significant_error,
                uplift_period=up.period, uplift_waves=up.n,
                uplift_impulse=float(np.median(up.impulse)) if up.n else math.nan,
                uplift_impulse_error=wave_bootstrap_error(up_impulse, median_of_medians),
                plate_significant=plate_mean_significant(peaks),
                plate_significant_error=wave_bootstrap_error(peaks, plate_mean_significant),
                peak_duration=peak_duration, dt_largest=dt_largest,
                peak_resolved=bool(dt_largest <= peak_duration / PEAK_STEPS),
                plate_significant_filtered=plate_mean_significant(smooth_peaks),
                plate_significant_filtered_error=wave_bootstrap_error(smooth_peaks, plate_mean_significant),
                sensor_impulse=median_of_medians(impulses),
                sensor_impulse_error=wave_bootstrap_error(impulses, median_of_medians),
                peak_range=(float(min(all_sig)), float(max(all_sig))) if all_sig else (math.nan,) * 2,
                duration=float(np.median(durations)) if durations else math.nan,
                support_time=2.0 * scene.numerics.h_factor * scene.dx / wave.c,
                mirror_difference=asym)
