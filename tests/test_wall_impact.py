"""The Zhou/Marrone dam break against the far wall (issue 25's first measurement): the wall probes P1-P3 with the
projection formulation and the free surface by density confirmed by open space, at H/dx = 40, against the
incompressible delta-SPH reference of De Courcy et al. 2024 (H/dx = 400, tests/data/decourcy_2024_P*.csv) and
against themselves with dt halved. Slow: two runs to t sqrt(g/H) = 3.5, about 8 minutes on a 2-core CPU.

What H/dx = 40 can be held to (docs/stability.md, impact pressure against dt): the arrival within 0.06 of the
reference (0.031 late at C = 0.25, 0.052 at C = 0.125), the 0.05-wide window peaks within 10 % between dt and
dt/2 (measured +4, -2, -5 %), the time means of P1 and P2 over 2.6-3.0 and 3.0-3.5 within 10 % of the reference
(measured -1 to -7 %; P3's 2.6-3.0 mean is 12 % low at C = 0.25 and 5 % at C = 0.125, so it is not held to it
here), and a reading whose step-to-step noise is under a fifth of its mean (measured 0.08-0.12 rho g H on
means of 0.95-1.26; 0.76 with Eq. 20 alone, whose p = 0 particles inside the water made it).
"""
import math
import pathlib
import sys

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "demos"))
import dam_break_wall as demo  # noqa: E402

NUMERICS = dict(source="projection", density_relaxation=1.0, free_surface="density_open")


def noise(t, p, lo=2.8, hi=3.5, half=0.025):
    """Standard deviation of p about its running mean over 2 * half in t, for lo < t < hi."""
    m = (t > lo) & (t < hi)
    tt, pp = t[m], p[m]
    smooth = np.array([pp[np.abs(tt - a) < half].mean() for a in tt])
    return float(np.std(pp - smooth)), float(pp.mean())


def series(courant):
    import taisph
    from taisph import scenes
    H, g = 0.6, 9.81
    ts = math.sqrt(g / H)
    sim = taisph.Simulation(scenes.dam_break_wall(dx=H / 40, t_end=3.5 / ts, courant=courant,
                                                  force_factor=courant, **NUMERICS))
    t, rows = [], []
    while sim.t < sim.scene.t_end:
        sim.step()
        t.append(sim.t * ts)
        rows.append(sim.samples["probes"][:3] / (sim.scene.material.rho0 * g * H))
    return np.array(t), np.array(rows)


@pytest.mark.slow
def test_wall_pressure_converges_in_dt_and_meets_the_reference_where_it_is_smooth():
    ref = demo.reference()
    runs = {c: series(c) for c in (0.25, 0.125)}
    summary = {c: demo.summarise(t, {f"P{k + 1}": P[:, k] for k in range(3)}) for c, (t, P) in runs.items()}
    ref_s = {k: demo.summarise(r[:, 0], {k: r[:, 1]})[k] for k, r in ref.items()}
    for c, s in summary.items():
        assert abs(s["P1"]["onset"] - ref_s["P1"]["onset"]) < 0.06, (c, s["P1"]["onset"])
        for k in ("P1", "P2"):
            for got, want in zip(s[k]["means"][1:3], ref_s[k]["means"][1:3]):
                assert abs(got / want - 1) < 0.10, (c, k, s[k]["means"], ref_s[k]["means"])
        t, P = runs[c]
        for k in range(3):
            sd, mean = noise(t, P[:, k])
            assert sd < 0.2 * mean, (c, k, sd, mean)
    for k in ("P1", "P2", "P3"):
        a, b = summary[0.25][k]["window_peak"], summary[0.125][k]["window_peak"]
        assert abs(b / a - 1) < 0.10, (k, a, b)
