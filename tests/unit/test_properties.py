"""Property-based tests over scene parameters (hypothesis): every input either gives a scene that builds, round-trips
through JSON and has its particles where the scene says, or raises a clear ValueError, before any compute. Never
another exception, a hang, or particles that are not finite.

The strategies mix ordinary values with the edges users hit: zero, negative, NaN and infinite numbers, the wrong
dimension, spacings far too fine (which must be refused by the capacity guard before allocating) and far too
coarse. CI's examples are fixed (derandomized); set TAISPH_HYPOTHESIS_RANDOM=1 to explore further."""
import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings, strategies as st

from taisph import Numerics, Scene, scenes
from taisph.geometry import build_particles
from taisph.kinds import Kind

# TAISPH_HYPOTHESIS_RANDOM=1 explores with fresh random examples (and 10x as many) instead of CI's fixed ones
EXPLORE = bool(os.environ.get("TAISPH_HYPOTHESIS_RANDOM"))
SETTINGS = dict(deadline=None, derandomize=not EXPLORE, suppress_health_check=[HealthCheck.too_slow])


def many(n):
    return 10 * n if EXPLORE else n
CAP = 60_000  # max_particles for the property runs: larger scenes must be refused by the capacity guard

edge = st.sampled_from([0.0, -1.0, math.nan, math.inf, -math.inf, 1e-9, 1e9])


@st.composite
def params(draw, **ranges):
    """Plausible values for every parameter (floats in their (lo, hi)); in half the examples one of them,
    chosen at random, is replaced by an edge value."""
    values = {name: draw(st.floats(lo, hi)) for name, (lo, hi) in ranges.items()}
    if draw(st.booleans()):
        values[draw(st.sampled_from(sorted(ranges)))] = draw(edge)
    return values


dims = st.sampled_from([2, 2, 2, 3, 3, 1, 4])


def number(lo, hi):
    """A Numerics value: plausible in [lo, hi] or an edge value."""
    return st.one_of(st.floats(lo, hi), edge)


def whole(value, dx, n=1):
    """`value` rounded to a whole number of n dx (Scene refuses tank sides that are not), edge values left as
    they are."""
    if not (isinstance(value, float) and math.isfinite(value) and value > 0 and isinstance(dx, float)
            and math.isfinite(dx) and dx > 0):
        return value
    return max(1, round(value / (n * dx))) * n * dx


def check_scene(make):
    """Call `make`; a ValueError must carry a message; a scene must round-trip and build finite particles."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a warning (under-resolved gap, off-lattice plate) is fine
        try:
            sc = make()
        except ValueError as e:
            assert len(str(e)) > 10, f"unhelpful error {e!r}"
            event("refused")
            return None
        assert isinstance(sc, Scene)
        assert Scene.from_json(sc.to_json()) == sc
        try:
            data = build_particles(sc)
        except ValueError as e:  # CapacityError is a ValueError: refused before allocating
            assert len(str(e)) > 10, f"unhelpful error {e!r}"
            event("refused by the capacity guard")
            return None
    event("built")
    assert data.n > 0 and np.isfinite(data.x).all()
    fluid = data.x[data.kind == Kind.FLUID]
    assert len(fluid) > 0, "a scene that builds must hold water"
    lo, hi = np.asarray(sc.tank.lo), np.asarray(sc.tank.hi)
    assert (fluid >= lo - 1e-9).all() and (fluid <= hi + 1e-9).all(), "water outside the tank"
    assert math.isfinite(data.mass) and data.mass > 0
    return sc


@settings(max_examples=many(60), **SETTINGS)
@given(dim=dims, p=params(k=(8.0, 40.0), depth=(0.2, 1.0), length=(0.2, 1.0), freeboard=(0.1, 0.5),
                          t_end=(0.1, 10.0), courant=(0.05, 0.5)))
def test_hydrostatic_builds_or_refuses(dim, p):
    k = p.pop("k")
    dx = p["depth"] / k if math.isfinite(p["depth"]) and math.isfinite(k) and k != 0 else k
    p["length"] = whole(p["length"], dx)
    check_scene(lambda: scenes.hydrostatic(dim=dim, dx=dx, width=p["length"], max_particles=CAP, **p))


@settings(max_examples=many(60), **SETTINGS)
@given(dim=dims, p=params(a=(0.05, 0.3), k=(4.0, 30.0), width=(0.05, 0.3)),
       variant=st.sampled_from(["corrected", "corrected", "standard", "magic"]))
def test_dam_break_builds_or_refuses(dim, p, variant):
    k = p.pop("k")
    k = float(round(k)) if math.isfinite(k) and k >= 1 else k   # a / dx whole, so that the tank's 4a is too
    dx = p["a"] / k if math.isfinite(p["a"]) and math.isfinite(k) and k != 0 else k
    p["width"] = whole(p["width"], dx)
    check_scene(lambda: scenes.dam_break(dim=dim, dx=dx, variant=variant, max_particles=CAP, **p))


@settings(max_examples=many(60), **SETTINGS)
@given(dim=st.sampled_from([2, 2, 2, 3]), n_depth=st.integers(4, 20),
       p=params(H=(0.02, 0.15), T=(0.8, 1.6), depth=(0.4, 1.0), working_length=(4.0, 6.0), width=(0.2, 0.4)),
       absorber=st.sampled_from(["damping", "damping", "slope", "beach"]))
def test_wave_flume_builds_or_refuses(dim, n_depth, p, absorber):
    dx = p["depth"] / n_depth if math.isfinite(p["depth"]) else p["depth"]
    p["width"] = whole(p["width"], dx)
    check_scene(lambda: scenes.wave_flume(dim=dim, dx=dx, absorber=absorber, gauges=(1.0,), max_particles=CAP,
                                          **p))


@settings(max_examples=many(40), **SETTINGS)
@given(dim=st.sampled_from([2, 2, 3]), p=params(clearance=(0.01, 0.1), plate_x=(1.5, 3.0), plate_length=(0.3, 0.8),
                                               plate_width=(0.3, 0.8), width=(0.8, 1.5)),
       symmetry=st.booleans(), thickness=st.sampled_from([None, 0.2, 0.25, 0.1]))
def test_plate_impact_builds_or_refuses(dim, p, symmetry, thickness):
    p["width"] = whole(p["width"], 0.1, n=2)
    check_scene(lambda: scenes.plate_impact(dim=dim, dx=0.1, symmetry=symmetry, thickness=thickness,
                                            max_particles=CAP, **p))


numeric_fields = st.fixed_dictionaries({}, optional={
    "h_factor": number(0.5, 3.0), "courant": number(0.0, 1.5), "force_factor": number(0.0, 1.5),
    "cg_tol": number(1e-15, 1.0), "cg_max_iter": st.one_of(st.integers(-5, 5000), st.just(2.5)),
    "free_surface_ratio": number(0.5, 1.2), "shifting": number(-1.0, 10.0), "wall_contact": number(-0.1, 0.6),
    "plate_contact": number(-0.1, 0.6), "plate_top_contact": number(-0.1, 0.6),
    "particle_contact": number(-0.1, 1.2), "dt_floor": number(-0.1, 1.2),
    "speed_limit": number(-1.0, 30.0),
    "density_relaxation": number(-1.0, 3.0), "kernel_gradient": st.sampled_from(["corrected", "standard", "x"]),
    "free_surface": st.sampled_from(["density", "divergence", "geometric", "density_open", "colour"]),
    "isolated_water": st.sampled_from(["error", "anchor", "ignore"]), "headroom": number(0.0, 5.0),
    "surface_pressure": st.sampled_from(["zero", "half_spacing", "hydrostatic"]),
    "pressure_bound": number(0.0, 1e4), "spray_limit": number(-0.5, 1.5),
    "pressure_gradient": st.sampled_from(["hybrid", "symmetric", "difference", "sym"])})


@settings(max_examples=many(150), **SETTINGS)
@given(fields=numeric_fields)
def test_numerics_is_valid_or_refused_with_the_field_named(fields):
    try:
        num = Numerics(**fields)
    except ValueError as e:
        assert any(name in str(e) for name in fields), f"{e} names none of {sorted(fields)}"
        return
    for name, value in fields.items():
        assert getattr(num, name) == value
        if isinstance(value, float):
            assert math.isfinite(value), f"Numerics accepted {name}={value}"
