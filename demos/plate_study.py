"""The plate's loads against its clearance and the wave height: a parameter study on Dask (taisph.studies).

    python demos/plate_study.py                   # 2D strip, dx = 5 cm, 12 s, s/H = 0-0.8, H = 0.125 and 0.1 m
    python demos/plate_study.py --dim 3 --dx 0.1  # the 3D plate
    python demos/plate_study.py --scheduler tcp://HOST:8786   # the same cases on a running Dask cluster

The case of Sec. 3.2 of Zheng et al. (2014) (T = 1.4 s, depth 0.8 m, a 0.75 m plate 3 m from the paddle) with
its underside s above still water, s/H in --ratios, for each wave height in --heights: one study per height
(DIR/H<h>/, its study.csv, charts and summary.md), then the uplift impulse a wave and the significant uplift
against s/H for every height (DIR/uplift_impulse.png, DIR/uplift_significant.png) and DIR/summary.md, which
sets the runs beside what physics requires: the loads fall as the clearance grows and vanish once the crest no
longer reaches the plate, at s = the crest elevation (Stokes' second order: H/2 + (k H^2 / 16) cosh kd
(2 + cosh 2kd) / sinh^3 kd, 0.54 H here). At s = 0 the underside touches still water, and every crest loads it
from its first contact, as a deck at still water level is loaded.
"""
import argparse
import json
import math
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from taisph.impact import PLATE_FIGURES, figure_unit  # noqa: E402
from taisph.studies import errorbar_chart, study  # noqa: E402
from taisph.waves import wavenumber  # noqa: E402

DEPTH, PERIOD, G = 0.8, 1.4, 9.81
LOADS = tuple(next(f for f in PLATE_FIGURES if f[0] == name) for name in ("uplift_impulse", "uplift_significant"))


def crest(H: float) -> float:
    """Stokes' second-order crest elevation (m) of the case's wave of height H."""
    k = wavenumber(PERIOD, DEPTH, G)
    kd = k * DEPTH
    return H / 2 + k * H * H / 16 * math.cosh(kd) * (2 + math.cosh(2 * kd)) / math.sinh(kd) ** 3


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2)
    ap.add_argument("--dx", type=float, default=None, help="particle spacing (m); default 0.05 (2D), 0.1 (3D)")
    ap.add_argument("--t-end", type=float, default=12.0, help="simulated time (s) of every case")
    ap.add_argument("--ratios", default="0,0.1,0.2,0.3,0.5,0.8", help="clearances s/H, comma-separated, each >= 0")
    ap.add_argument("--heights", default="0.125,0.1", help="wave heights H (m), comma-separated")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: the cores)")
    ap.add_argument("--scheduler", default=None, help="a running Dask scheduler's address instead")
    ap.add_argument("--out", default="runs/plate_study", help="output directory")
    ap.add_argument("--resume", action="store_true", help="continue the studies in --out (complete cases kept)")
    ap.add_argument("--smoke", action="store_true", help="two tiny cases for 0.3 s: checks that the demo runs end "
                    "to end (its figures mean nothing)")
    a = ap.parse_args(argv)
    try:
        a.ratios = [float(v) for v in a.ratios.split(",")]
        a.heights = [float(v) for v in a.heights.split(",")]
    except ValueError:
        ap.error("--ratios and --heights are comma-separated numbers")
    if not all(r >= 0 for r in a.ratios):
        ap.error("--ratios: every s/H must be >= 0 (the scene refuses a plate below still water)")
    if not all(h > 0 for h in a.heights):
        ap.error("--heights: every H must be > 0 (m)")
    if a.smoke:
        a.dx, a.t_end, a.ratios, a.heights = 0.1, 0.3, [0.0, 0.8], [0.125]
    if a.dx is None:
        a.dx = 0.05 if a.dim == 2 else 0.1
    return a


def _load(row, name):
    """A load of a case's row; no impact found (NaN) is no load."""
    v = row.get(name, math.nan) if row["status"] == "complete" else math.nan
    return 0.0 if row["status"] == "complete" and not math.isfinite(v) else v


def main(argv=None) -> int:
    a = parse(argv)
    out = pathlib.Path(a.out)
    results = {}
    for H in a.heights:
        clearances = [round(r * H, 10) for r in a.ratios]
        rows = study("plate_impact", {"clearance": clearances}, out=out / f"H{H:g}",
                     fixed=dict(dim=a.dim, dx=a.dx, H=H, t_end=a.t_end), workers=a.workers, scheduler=a.scheduler,
                     resume=a.resume)
        results[H] = [dict(row, ratio=r) for row, r in zip(rows, a.ratios)]
    verdicts = {}
    for H, rows in results.items():
        reach = crest(H) / H
        loads = [_load(r, "uplift_impulse") for r in rows]
        errs = [r.get("uplift_impulse_error", math.nan) for r in rows]
        falls = all(loads[i + 1] <= loads[i] + 2 * (np.nan_to_num(errs[i]) + np.nan_to_num(errs[i + 1]))
                    for i in range(len(loads) - 1) if math.isfinite(loads[i]) and math.isfinite(loads[i + 1]))
        beyond = [ld for r, ld in zip(rows, loads) if r["ratio"] > reach and math.isfinite(ld)]
        verdicts[H] = dict(crest_ratio=reach, falls_with_clearance=bool(falls),
                           vanishes_beyond_crest=bool(beyond) and all(ld == 0.0 for ld in beyond),
                           cases_beyond_crest=len(beyond))
    files = _charts(out, results, a)
    _summary(out, results, verdicts, files, a)
    print(json.dumps(dict(verdicts=verdicts, files=[str(f) for f in files])))
    return 0 if all(r["status"] == "complete" for rows in results.values() for r in rows) else 1


def _charts(out, results, a):
    return [errorbar_chart(out / f"{name}.png",
                           [(f"H = {H:g} m", [r["ratio"] for r in rows], [_load(r, name) for r in rows],
                             [r.get(err, math.nan) for r in rows], crest(H) / H) for H, rows in results.items()],
                           xlabel="clearance s / H (dotted: the second-order crest)",
                           ylabel=f"{label} ({figure_unit(unit, a.dim)})",
                           title=f"plate_impact {a.dim}D, dx = {a.dx:g} m, {a.t_end:g} s")
            for name, err, label, unit in LOADS]


def _summary(out, results, verdicts, files, a):
    lines = [f"# The plate's loads against clearance: plate_impact {a.dim}D, dx = {a.dx:g} m, {a.t_end:g} s", "",
             "| H (m) | s/H | s (m) | status | " + " | ".join(f"{label} ({figure_unit(unit, a.dim)})"
                                                          for _, _, label, unit in LOADS) + " | wall (s) |",
             "|---|---|---|---|---|---|---|"]
    for H, rows in results.items():
        for r in rows:
            lines.append(f"| {H:g} | {r['ratio']:g} | {r['clearance']:g} | {r['status']} | "
                         f"{_load(r, 'uplift_impulse'):.4g} ± {r.get('uplift_impulse_error', math.nan):.2g} | "
                         f"{_load(r, 'uplift_significant'):.4g} ± {r.get('uplift_significant_error', math.nan):.2g} | "
                         f"{r['wall_s']:.0f} |")
    lines += ["", "Against physics (a load of a case with no impact found is 0):", ""]
    for H, v in verdicts.items():
        lines.append(f"- H = {H:g} m: the crest reaches s/H = {v['crest_ratio']:.3f}; the uplift impulse "
                     f"{'falls' if v['falls_with_clearance'] else 'does NOT fall'} with the clearance (within two "
                     f"standard errors); beyond the crest ({v['cases_beyond_crest']} cases) it "
                     f"{'vanishes' if v['vanishes_beyond_crest'] else 'does NOT vanish' if v['cases_beyond_crest'] else 'is not tested'}.")
    lines += ["", "Charts: " + ", ".join(f.name for f in files)]
    (out / "summary.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
