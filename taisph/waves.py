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
    """Biesel's piston transfer function H/S = 4 sinh^2(kd) / (2kd + sinh 2kd) (Eq. 24's W)."""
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
