"""Linear wave theory for the wave flume (numpy, no Taichi): dispersion, the piston wave maker of Zheng et al.
(2014) Eqs. (23)-(27) with Biesel's transfer function (Eq. 24), Madsen's (1971) second-order paddle correction,
a smooth start, paddle motion from a given displacement series, and the limits a wave must respect.

Conventions: d water depth (m), H wave height (m), T period (s), g gravity (m/s^2); the paddle moves along +x
from its rest position; S is the full stroke (2 x the displacement amplitude).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MADSEN_LIMIT = 8 * math.pi ** 2 / 3  # H L^2 / d^3 below which Madsen's second-order theory holds


def angular_frequency(k: float, d: float, g: float = 9.81) -> float:
    """omega (rad/s) of wavenumber k (1/m) in depth d (m) by the linear dispersion relation, omega^2 = g k tanh(k d)."""
    return math.sqrt(g * k * math.tanh(k * d))


def wavenumber(T: float, d: float, g: float = 9.81) -> float:
    """k (1/m) from the linear dispersion relation omega^2 = g k tanh(k d), by Newton's method."""
    if not (T > 0 and d > 0 and g > 0):
        raise ValueError(f"period T={T} s, depth d={d} m and gravity g={g} m/s^2 must all be positive")
    omega = 2 * math.pi / T
    k = max(omega ** 2 / g, omega / math.sqrt(g * d))  # deep- or shallow-water start, whichever is larger
    for _ in range(100):
        th = math.tanh(k * d)
        f = g * k * th - omega ** 2
        df = g * th + g * k * d * (1 - th * th)
        step = f / df
        k -= step
        if abs(step) < 1e-15 * k:
            break
    return k


@dataclass(frozen=True)
class LinearWave:
    """Airy wave of height H (m) and period T (s) in depth d (m)."""

    H: float
    T: float
    d: float
    g: float = 9.81

    @property
    def omega(self) -> float:
        return 2 * math.pi / self.T

    @property
    def k(self) -> float:
        return wavenumber(self.T, self.d, self.g)

    @property
    def L(self) -> float:
        return 2 * math.pi / self.k

    @property
    def c(self) -> float:
        return self.omega / self.k

    @property
    def n(self) -> float:
        kd = self.k * self.d
        return 0.5 * (1 + 2 * kd / math.sinh(2 * kd))

    @property
    def cg(self) -> float:
        return self.n * self.c

    @property
    def steepness_limit(self) -> float:
        """Miche's breaking limit on H/L: 0.142 tanh(kd)."""
        return 0.142 * math.tanh(self.k * self.d)

    @property
    def ursell(self) -> float:
        return self.H * self.L ** 2 / self.d ** 3

    def check(self):
        """Raise ValueError for a wave that breaks by steepness (Miche) or by depth (H > 0.78 d)."""
        if not self.H > 0:
            raise ValueError(f"wave height H={self.H} m must be positive")
        if self.H / self.L > self.steepness_limit:
            raise ValueError(f"the wave H={self.H} m, T={self.T} s breaks by steepness in d={self.d} m: H/L = "
                             f"{self.H / self.L:.4f} exceeds Miche's limit 0.142 tanh(kd) = "
                             f"{self.steepness_limit:.4f}; use H <= {self.steepness_limit * self.L:.4f} m")
        if self.H > 0.78 * self.d:
            raise ValueError(f"the wave H={self.H} m breaks by depth: H exceeds 0.78 d = {0.78 * self.d:.4f} m")
        return self


def piston_height_to_stroke(kd: float) -> float:
    """Biesel's piston transfer function H/S = 4 sinh^2(kd) / (2kd + sinh 2kd) (Eq. 24's W). Beyond kd = 350,
    where sinh overflows a double, it is its deep-water limit 2 tanh(kd) / (1 + 2kd / sinh 2kd) = 2 to the last
    bit."""
    if kd > 350.0:
        return 2.0
    return 4 * math.sinh(kd) ** 2 / (2 * kd + math.sinh(2 * kd))


def flap_height_to_stroke(kd: float) -> float:
    """Bottom-hinged flap, stroke at the still-water level: 4 (sinh kd / kd)(kd sinh kd - cosh kd + 1) /
    (sinh 2kd + 2kd)."""
    return 4 * (math.sinh(kd) / kd) * (kd * math.sinh(kd) - math.cosh(kd) + 1) / (math.sinh(2 * kd) + 2 * kd)


def madsen_second_order(H: float, d: float, k: float) -> float:
    """Amplitude o2 (m) of Madsen's (1971) second-harmonic paddle term that suppresses the free second harmonic:
    o2 = H^2 / (32 d) (3 cosh kd / sinh^3 kd - 2 / m1), m1 = H/S (Biesel)."""
    kd = k * d
    m1 = piston_height_to_stroke(kd)
    return H ** 2 / (32 * d) * (3 * math.cosh(kd) / math.sinh(kd) ** 3 - 2 / m1)


def ramp(t, duration: float):
    """Smooth start: 0 at t = 0, 1 from t = duration on, (1 - cos(pi t / duration)) / 2 between; and its
    derivative (1/s)."""
    t = np.asarray(t, float)
    if duration <= 0:
        return np.ones_like(t), np.zeros_like(t)
    s = np.clip(t / duration, 0.0, 1.0)
    r = 0.5 * (1 - np.cos(math.pi * s))
    dr = np.where((t > 0) & (t < duration), 0.5 * math.pi / duration * np.sin(math.pi * s), 0.0)
    return r, dr


@dataclass(frozen=True)
class PistonMotion:
    """The paddle of Eqs. (26)-(27): S0(t) = -(H / 2W) cos(omega t), U0(t) = (H / 2W) omega sin(omega t), times
    a smooth ramp over `ramp_periods` periods. With `second_order`, Madsen's X = (S/2) sin(wt + phi) +
    o2 sin(2wt + 2phi) with the paper's phase phi = -pi/2: X = -(S/2) cos(wt) - o2 sin(2wt). Raises ValueError
    for a breaking wave or (second order) one outside Madsen's range."""

    wave: LinearWave
    ramp_periods: float = 2.0
    second_order: bool = False

    def __post_init__(self):
        self.wave.check()
        if not self.ramp_periods >= 0:
            raise ValueError(f"ramp_periods={self.ramp_periods} must be >= 0")
        if self.second_order and self.wave.ursell > MADSEN_LIMIT:
            raise ValueError(f"Madsen's second-order paddle theory needs H L^2/d^3 < {MADSEN_LIMIT:.1f}; this wave "
                             f"has {self.wave.ursell:.1f}: use second_order=False or a shorter/lower wave")

    @property
    def stroke(self) -> float:
        """Full stroke S = H / W (m)."""
        w = self.wave
        return w.H / piston_height_to_stroke(w.k * w.d)

    @property
    def o2(self) -> float:
        w = self.wave
        return madsen_second_order(w.H, w.d, w.k) if self.second_order else 0.0

    def _raw(self, t):
        w = self.wave.omega
        a, b = 0.5 * self.stroke, self.o2
        x = -a * np.cos(w * t) - b * np.sin(2 * w * t)
        u = a * w * np.sin(w * t) - 2 * b * w * np.cos(2 * w * t)
        return x, u

    def displacement(self, t):
        """Paddle displacement (m) from its rest position, which is the mean position of the motion; the ramp
        multiplies it, so the paddle starts at rest there."""
        t = np.asarray(t, float)
        x, _ = self._raw(t)
        r, _ = ramp(t, self.ramp_periods * self.wave.T)
        return r * x

    def velocity(self, t):
        """Paddle velocity (m/s), the time derivative of displacement()."""
        t = np.asarray(t, float)
        x, u = self._raw(t)
        r, dr = ramp(t, self.ramp_periods * self.wave.T)
        return r * u + dr * x


@dataclass(frozen=True)
class SeriesMotion:
    """A paddle driven by a displacement time series (t in s, x in m), linearly interpolated; the velocity is the
    slope of each interval. Before the first sample the paddle sits at x[0], after the last at x[-1]."""

    t: tuple
    x: tuple

    def __post_init__(self):
        t, x = np.asarray(self.t, float), np.asarray(self.x, float)
        if t.ndim != 1 or t.shape != x.shape or len(t) < 2:
            raise ValueError(f"a paddle series needs matching 1D arrays t and x of at least 2 samples, "
                             f"got shapes {t.shape} and {x.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
            raise ValueError("the paddle series has a non-finite sample")
        if not np.all(np.diff(t) > 0):
            raise ValueError("the paddle series' times must increase strictly")
        object.__setattr__(self, "t", tuple(t.tolist()))
        object.__setattr__(self, "x", tuple(x.tolist()))

    def displacement(self, t):
        return np.interp(t, self.t, self.x)

    def velocity(self, t):
        ts, xs = np.asarray(self.t), np.asarray(self.x)
        slope = np.diff(xs) / np.diff(ts)
        i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(slope) - 1)
        inside = (np.asarray(t) >= ts[0]) & (np.asarray(t) < ts[-1])
        return np.where(inside, slope[i], 0.0)


# -- analysis of gauge records ------------------------------------------------------------------------------
def analysis_window(t, T: float, t_start: float, periods: int | None = None):
    """Mask of the samples in a window of a whole number of periods starting at t_start (the longest that fits
    the record, or `periods`). Raises ValueError when not even one period fits."""
    t = np.asarray(t, dtype=float)
    n = int(math.floor((t[-1] - t_start) / T + 1e-9)) if len(t) else 0
    if periods is not None:
        n = min(n, int(periods))
    if n < 1:
        raise ValueError(f"the record ends at t = {t[-1] if len(t) else 0:.3f} s: no whole period T = {T} s fits "
                         f"after t_start = {t_start} s; run longer or start the window earlier")
    return (t >= t_start) & (t <= t_start + n * T)


def harmonics(t, eta, T: float, n_harmonics: int = 2):
    """Least-squares fit eta ~ a0 + sum_n Re(A_n exp(-i n omega t)) over the samples given (use a window of
    whole periods); returns (a0, [A_1, ..., A_N]) with A_n complex (m): |A_1| is the first-harmonic amplitude.
    Uneven time steps are fine."""
    t = np.asarray(t, dtype=float)
    eta = np.asarray(eta, dtype=float)
    ok = np.isfinite(eta)
    if ok.sum() < 2 * n_harmonics + 2:
        raise ValueError(f"only {int(ok.sum())} finite samples: too few for {n_harmonics} harmonics")
    t, eta = t[ok], eta[ok]
    w = 2 * math.pi / T
    cols = [np.ones_like(t)]
    for n in range(1, n_harmonics + 1):
        cols += [np.cos(n * w * t), np.sin(n * w * t)]
    coef = np.linalg.lstsq(np.stack(cols, 1), eta, rcond=None)[0]
    return float(coef[0]), [complex(coef[2 * n - 1], coef[2 * n]) for n in range(1, n_harmonics + 1)]


def zero_crossing_waves(t, eta, mean: float | None = None, hysteresis: float = 0.25):
    """Zero-up-crossing analysis about `mean` (default: the record's mean): returns (heights, periods) of the
    complete waves, in m and s, with crossing times interpolated linearly. A Schmitt trigger: a wave starts at
    the last zero up-crossing before the record, having been below -band, rises above +band (band =
    hysteresis x the record's standard deviation), so ripples on a rough surface near the mean level do not
    split a wave (0 turns this off)."""
    t = np.asarray(t, dtype=float)
    eta = np.asarray(eta, dtype=float)
    ok = np.isfinite(eta)
    t, eta = t[ok], eta[ok]
    e = eta - (np.mean(eta) if mean is None else mean)
    band = hysteresis * float(np.std(e)) if len(e) else 0.0
    up, low, last = [], False, -1
    for i in range(len(e) - 1):
        if e[i] < 0 <= e[i + 1]:
            last = i
        if e[i] < -band:
            low = True
        elif low and e[i + 1] > band and last >= 0:
            up.append(last)
            low = False
    up = np.asarray(up, dtype=np.int64)  # increasing: each trigger follows a new zero up-crossing
    tc = t[up] - e[up] * (t[up + 1] - t[up]) / (e[up + 1] - e[up])
    heights = np.array([e[a:b + 1].max() - e[a:b + 1].min() for a, b in zip(up[:-1], up[1:])])
    return heights, np.diff(tc)


def separate_incident_reflected(x, amplitudes, k: float):
    """Incident and reflected first-harmonic amplitudes from complex amplitudes at gauges x (m) (Mansard &
    Funke 1980, least squares; Goda & Suzuki 1976 for two gauges): with eta ~ Re(A exp(-i omega t)),
    A(x) = a_I exp(i k x) + a_R exp(-i k x). Returns (a_I, a_R, residual) with a_I, a_R complex (m) and
    residual the RMS misfit over |a_I|. Gauges must not be a multiple of L/2 apart (the split is singular)."""
    x = np.asarray(x, dtype=float)
    b = np.asarray(amplitudes, dtype=complex)
    if len(x) < 2:
        raise ValueError("separating incident and reflected waves needs at least two gauges")
    m = np.stack([np.exp(1j * k * x), np.exp(-1j * k * x)], 1)
    # the split of a pair is ill-conditioned as sin(k dx) -> 0 (Goda & Suzuki); one good pair is enough
    best = max(abs(math.sin(k * (a - b))) for i, a in enumerate(x) for b in x[i + 1:])
    if best < 0.15:
        raise ValueError(f"gauges at {x.tolist()} m are all too near a multiple of half a wavelength "
                         f"({math.pi / k:.3f} m) apart to separate the waves: space them L/10 to 3L/10")
    (a_i, a_r), *_ = np.linalg.lstsq(m, b, rcond=None)
    res = float(np.sqrt(np.mean(np.abs(m @ np.array([a_i, a_r]) - b) ** 2)) / max(abs(a_i), 1e-300))
    return complex(a_i), complex(a_r), res


def fit_wavenumber(x, amplitudes, k_guess: float, span: float = 0.2, n: int = 2001):
    """The wavenumber (1/m) that best explains the complex amplitudes at gauges x as an incident plus a reflected
    wave (searched over k_guess (1 +- span), then refined): the measured wavelength is 2 pi / k. Needs three or
    more gauges spread over at least a quarter wavelength (better: more than one)."""
    x = np.asarray(x, dtype=float)
    if len(x) < 3:
        raise ValueError("fitting the wavenumber needs three or more gauges")
    if x.max() - x.min() < 0.5 * math.pi / k_guess:
        raise ValueError(f"gauges span {x.max() - x.min():.3f} m, under a quarter wavelength: spread them out")

    def misfit(k):
        m = np.stack([np.exp(1j * k * x), np.exp(-1j * k * x)], 1)
        c, *_ = np.linalg.lstsq(m, np.asarray(amplitudes, dtype=complex), rcond=None)
        return float(np.sum(np.abs(m @ c - amplitudes) ** 2))

    ks = np.linspace(k_guess * (1 - span), k_guess * (1 + span), n)
    best = ks[int(np.argmin([misfit(k) for k in ks]))]
    step = ks[1] - ks[0]
    fine = np.linspace(best - step, best + step, 201)
    return float(fine[int(np.argmin([misfit(k) for k in fine]))])


@dataclass
class GaugeWaves:
    """What one gauge measured over its analysis window."""

    name: str
    distance: float        # m from the paddle's rest position
    t_start: float         # s, start of the analysis window
    periods: int           # whole periods analysed
    height: float          # m, mean zero-up-crossing wave height
    first_harmonic: float  # m, 2 |A_1| (the height of the fitted first harmonic)
    period: float          # s, mean zero-crossing period
    mean_level: float      # m, mean elevation about still water


def settled_from(run, wave: LinearWave, path: float, settle_periods: float) -> float:
    """When a wave that has travelled `path` (m) from the paddle is at full height: the end of the paddle's ramp
    carried at c_g, plus settle_periods T."""
    return run.scene.wave_maker.ramp_periods * wave.T + path / wave.cg + settle_periods * wave.T


def gauge_amplitudes(run, wave: LinearWave, gauges, mask):
    """Positions x (m) and first-harmonic complex amplitudes (harmonics) of `gauges` over the samples in
    `mask`."""
    d = run.scene.still_water_depth
    xs = [g.position[0] for g in gauges]
    amps = [harmonics(run.t[mask], run.gauges[g.name][mask] - d, wave.T)[1][0] for g in gauges]
    return xs, amps


def flume_waves(run, wave: LinearWave, settle_periods: float = 2.0, t_start: float | None = None,
                periods: int | None = None):
    """Wave heights and periods at the gauges of a run (`taisph.read_run`). A gauge at distance s from the
    paddle is analysed from settled_from(s) (the ramped wave train's front has passed), or from t_start, over
    the whole periods left (or `periods`). Returns {name: GaugeWaves}."""
    scene = run.scene
    x_paddle = scene.wave_maker.x
    d = scene.still_water_depth
    out = {}
    for gauge in scene.gauges:
        s = gauge.position[0] - x_paddle
        t0 = settled_from(run, wave, s, settle_periods) if t_start is None else t_start
        m = analysis_window(run.t, wave.T, t0, periods)
        eta = run.gauges[gauge.name][m] - d
        if not np.isfinite(eta).all():
            raise ValueError(f"gauge {gauge.name!r} found no water surface at {np.sum(~np.isfinite(eta))} samples "
                             f"of its window: it reads a dry or broken surface")
        heights, tz = zero_crossing_waves(run.t[m], eta)
        a0, (a1, *_) = harmonics(run.t[m], eta, wave.T)
        n = int(round((run.t[m][-1] - run.t[m][0]) / wave.T))
        out[gauge.name] = GaugeWaves(gauge.name, s, t0, n, float(np.mean(heights)) if len(heights) else math.nan,
                                     2 * abs(a1), float(np.mean(tz)) if len(tz) else math.nan, a0)
    return out


def reflection(run, wave: LinearWave, names, t_start: float, periods: int | None = None, k: float | None = None):
    """Reflection coefficient |a_R| / |a_I| from gauges `names` of a run over a common window from t_start
    (separate_incident_reflected); returns (Kr, incident height 2|a_I|, reflected height 2|a_R|, residual)."""
    by_name = {g.name: g for g in run.scene.gauges}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ValueError(f"the run has no gauge {unknown[0]!r}: it has {', '.join(by_name)}")
    m = analysis_window(run.t, wave.T, t_start, periods)
    xs, amps = gauge_amplitudes(run, wave, [by_name[n] for n in names], m)
    a_i, a_r, res = separate_incident_reflected(xs, amps, wave.k if k is None else k)
    return abs(a_r) / abs(a_i), 2 * abs(a_i), 2 * abs(a_r), res


def _key(gauge):
    return tuple(round(c, 9) for c in gauge.position)


def _distinct(gauges):
    """Gauges at distinct positions (the first of any that coincide)."""
    seen, out = set(), []
    for g in gauges:
        if _key(g) not in seen:
            seen.add(_key(g))
            out.append(g)
    return out


def _shoreline(scene) -> float:
    """x (m) where a slope meets the still water."""
    return scene.slope.x0 + (scene.still_water_depth - scene.tank.lo[-1]) / scene.slope.gradient


def flume_summary(run, periods: int | None = None, settle_periods: float = 2.0) -> dict:
    """The wave-flume checks of a `wave_flume` run (taisph.read_run), as a dict of plain numbers:
    per-gauge waves (flume_waves); the height at `L1` (one wavelength from the paddle) and its error against the
    target H; the mean zero-crossing period there; the wavelength fitted over every gauge (fit_wavenumber,
    common window after the farthest gauge has settled) against the dispersion relation; the reflection
    coefficient from gauges r0, r1, r2; and the change of the first-harmonic height along the flume (the slope
    of a least-squares line through the gauges, % of H per metre: positive where the wave grows along it)."""
    scene = run.scene
    wm = scene.wave_maker
    wave = LinearWave(H=wm.H, T=wm.T, d=scene.still_water_depth, g=scene.material.g)
    per_gauge = flume_waves(run, wave, settle_periods=settle_periods, periods=periods)
    distinct = _distinct(scene.gauges)
    far = max(g.distance for g in per_gauge.values())
    t_common = settled_from(run, wave, far, settle_periods)
    m = analysis_window(run.t, wave.T, t_common, periods)
    k_fit = fit_wavenumber(*gauge_amplitudes(run, wave, distinct, m), wave.k)
    # Reflection: from when the wave reflected by the far end at full height is back at r0 (the ramp's end
    # travelling there and back at c_g), with the wavenumber fitted over that same window (linear k would
    # read a wave 2 % longer than theory as 1 % reflection).
    r_gauges = [g for g in scene.gauges if g.name in ("r0", "r1", "r2")]
    kr = h_inc = h_ref = t_back = math.nan
    if len(r_gauges) >= 2:
        x_end = scene.tank.hi[0] if scene.slope is None else _shoreline(scene)
        t_back = settled_from(run, wave, 2 * x_end - wm.x - r_gauges[0].position[0], settle_periods)
        if run.t[-1] >= t_back + wave.T:  # else the run ends before the reflected wave is back: NaN
            xs, amps = gauge_amplitudes(run, wave, distinct, analysis_window(run.t, wave.T, t_back, periods))
            k_back = fit_wavenumber(xs, amps, wave.k)
            at = {_key(g): a for g, a in zip(distinct, amps)}  # r0 may share its place with another gauge
            a_i, a_r, _ = separate_incident_reflected([g.position[0] for g in r_gauges],
                                                      [at[_key(g)] for g in r_gauges], k_back)
            kr, h_inc, h_ref = abs(a_r) / abs(a_i), 2 * abs(a_i), 2 * abs(a_r)
    rows = [per_gauge[g.name] for g in distinct]
    dist = np.array([g.distance for g in rows])
    h1 = np.array([g.first_harmonic for g in rows])
    change = float(np.polyfit(dist, h1, 1)[0]) / wave.H * 100 if len(dist) > 1 else math.nan
    at_l1 = per_gauge["L1"]
    return dict(
        H_target=wave.H, T=wave.T, L_theory=wave.L, dx=scene.dx, H_over_dx=wave.H / scene.dx,
        H_L1=at_l1.height, H_L1_error=at_l1.height / wave.H - 1, H1_L1=at_l1.first_harmonic,
        period_L1=at_l1.period, period_error=at_l1.period / wave.T - 1, periods_L1=at_l1.periods,
        L_fit=2 * math.pi / k_fit, L_error=wave.k / k_fit - 1, reflection=kr, H_incident=h_inc,
        H_reflected=h_ref, reflection_from=t_back, height_change_percent_per_m=change,
        window_common=(t_common, float(run.t[m][-1])),
        gauges={n: dict(distance=g.distance, height=g.height, first_harmonic=g.first_harmonic,
                        period=g.period, mean_level=g.mean_level, t_start=g.t_start, periods=g.periods)
                for n, g in per_gauge.items()})
