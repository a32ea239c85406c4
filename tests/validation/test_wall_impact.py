"""The Zhou/Marrone dam break against the far wall (issue 25's first measurement): the wall probes P1-P3 with the
projection formulation and the free surface by density confirmed by open space, at H/dx = 40, against the
incompressible delta-SPH reference of De Courcy et al. 2024 (H/dx = 400, tests/data/decourcy_2024_P*.csv) and
against themselves with dt halved. Slow: a run to t sqrt(g/H) = 5.2 and one at dt/2 to 3.5, about 10 minutes on a
2-core CPU.

What H/dx = 40 can be held to (docs/stability.md, impact pressure against dt): the arrival within 0.06 of the
reference (0.031 late at C = 0.25, 0.052 at C = 0.125), the time means of P1 and P2 over 2.6-3.0 and 3.0-3.5
within 10 % of the reference and of each other between dt and dt/2 (measured -1 to -7 %; P3's 2.6-3.0 mean is
12 % low at C = 0.25 and 5 % at C = 0.125, so it is not held to it here), a reading whose step-to-step noise is
under a fifth of its mean (measured 0.08-0.12 rho g H on means of 0.95-1.26; 0.76 with Eq. 20 alone, whose p = 0
particles inside the water made it), and the plateau (t sqrt(g/H) = 4-5) of P1-P3 within 10 % of the reference
(measured -3.1, -2.2, -2.3 %). The 0.05-wide window peak is not held to anything at this resolution: it holds
one or two first-contact steps, and at C = 0.25 it moved by 15 % (P2: 2.03 to 1.72) between two runs that
differed only in the thread count, i.e. in round-off.
"""
import pathlib
import sys

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "demos"))
import dam_break_wall as demo  # noqa: E402

# the scan confirms every Eq. 20 candidate (free_surface_sure_ratio = 0), the configuration of docs/stability.md's
# dam-break rows; the default 0.9 serves the plate's narrow air gap
NUMERICS = dict(source="projection", density_relaxation=1.0, free_surface="density_open",
                free_surface_sure_ratio=0.0)


def noise(t, p, lo=2.8, hi=3.5, half=0.025):
    """Standard deviation of p about its running mean over 2 * half in t, for lo < t < hi."""
    m = (t > lo) & (t < hi)
    tt, pp = t[m], p[m]
    smooth = np.array([pp[np.abs(tt - a) < half].mean() for a in tt])
    return float(np.std(pp - smooth)), float(pp.mean())


def series(courant, T=3.5):
    """P1-P3 (rho g H) against t sqrt(g/H) at H/dx = 40, C = F = courant; the run must end without an error."""
    t, P, err = demo.series(40, T, courant=courant, force_factor=courant, **NUMERICS)
    assert err is None, err
    return t, P[:, :3]


@pytest.mark.slow
def test_wall_pressure_means_converge_in_dt_and_meet_the_reference_where_it_is_smooth():
    ref = demo.reference()
    runs = {0.25: series(0.25, T=5.2), 0.125: series(0.125)}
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
    for k in ("P1", "P2"):
        for a, b in zip(summary[0.25][k]["means"][1:3], summary[0.125][k]["means"][1:3]):
            assert abs(b / a - 1) < 0.10, (k, a, b)
    for k in ("P1", "P2", "P3"):
        plateau, want = summary[0.25][k]["means"][3], ref_s[k]["means"][3]
        assert abs(plateau / want - 1) < 0.10, (k, plateau, want)
