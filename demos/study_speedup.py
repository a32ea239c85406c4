"""What a Dask study saves on this machine: the same plate cases run one after another and as one study on a
LocalCluster, in one run, their wall times set side by side and their results compared bit for bit.

    python demos/study_speedup.py [--out runs/study_speedup] [--t-end 8] [--dx 0.05] [--workers 2] [--smoke]

The cases: the 2D plate strip (`scenes.plate_impact(dim=2)`) at four clearances x two wave heights (eight
cases). One after another, each case runs through the study's own case process (`taisph.studies.run_case`,
no Dask) twice: at one thread (the study's own setting, so its results must match the study's bit for bit)
and at every core (what running the cases one by one as `python -m taisph run` would do). Then the study of the
same cases runs on a LocalCluster of `--workers` workers, one thread each. Prints and writes DIR/speedup.md:
each way's wall time, the study's over the faster of the two, and whether every case's final state and
figures are identical. Exits non-zero where they are not.
"""
import argparse
import json
import os
import pathlib
import shutil
import sys
import time

import numpy as np

from taisph import read_run
from taisph.impact import PLATE_FIGURES
from taisph.studies import plan, run_case, study
from taisph.sweep import machine

CLEARANCES = (0.0125, 0.025, 0.0375, 0.0625)   # m: s/H = 0.1-0.5 for H = 0.125 m, 0.125-0.625 for 0.1 m
HEIGHTS = (0.125, 0.1)


def one_after_another(cases, out: pathlib.Path, threads: int) -> tuple[float, list]:
    """Each case through the study's case process, one after another: (wall s, rows)."""
    out.mkdir(parents=True, exist_ok=True)
    rows, t0 = [], time.perf_counter()
    for c in cases:
        js = out / f"{c['name']}.json"
        js.write_text(c["scene"].to_json())
        rows.append(run_case(str(js), str(out / f"{c['name']}.h5"), threads))
        print(f"  {threads} thread(s): {c['name']} {rows[-1]['status']} in {rows[-1]['wall_s']:.1f} s", flush=True)
    return time.perf_counter() - t0, rows


def same(a: pathlib.Path, b: pathlib.Path) -> bool:
    """Two run files hold the same final state and the same time series, bit for bit."""
    ra, rb = read_run(a), read_run(b)
    return (np.array_equal(ra.t, rb.t) and
            all(np.array_equal(ra.final[k], rb.final[k]) for k in ("x", "v", "p")))


FIGURES = tuple(key for f in PLATE_FIGURES for key in f[:2])   # a study row's plate figures and their errors


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="runs/study_speedup")
    ap.add_argument("--dx", type=float, default=0.05)
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated time (s) of every case")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--smoke", action="store_true", help="one case of 0.1 s at dx = 0.1 m: checks that it runs")
    a = ap.parse_args(argv)
    clearances, heights = CLEARANCES, HEIGHTS
    if a.smoke:
        a.dx, a.t_end, clearances, heights = 0.1, 0.1, CLEARANCES[-1:], HEIGHTS[:1]
    for name, v in (("--dx", a.dx), ("--t-end", a.t_end)):
        if not v > 0:
            sys.exit(f"error: {name} {v} must be > 0")
    if a.workers < 1:
        sys.exit(f"error: --workers {a.workers} must be >= 1")
    out = pathlib.Path(a.out)
    if out.exists():
        shutil.rmtree(out)   # a benchmark: every way runs from scratch
    vary = {"clearance": list(clearances), "H": list(heights)}
    fixed = dict(dim=2, dx=a.dx, t_end=a.t_end)
    cases = plan("plate_impact", vary, fixed)   # every scene built and checked before anything runs
    cores = os.cpu_count() or 1
    print(f"{len(cases)} cases of plate_impact 2D, dx = {a.dx:g} m, {a.t_end:g} s, on {machine()}")

    wall_1, rows_1 = one_after_another(cases, out / "one_thread", 1)
    wall_n, rows_n = one_after_another(cases, out / f"{cores}_threads", cores) if cores > 1 else (wall_1, rows_1)
    t0 = time.perf_counter()
    rows_s = study("plate_impact", vary, out=out / "study", fixed=fixed, workers=a.workers, progress=True)
    wall_s = time.perf_counter() - t0

    identical = []
    for c, r1, rs in zip(cases, rows_1, rows_s):
        bits = same(out / "one_thread" / f"{c['name']}.h5", out / "study" / "cases" / f"{c['name']}.h5")
        figs = all((np.isnan(r1.get(f, np.nan)) and np.isnan(rs.get(f, np.nan))) or r1.get(f) == rs.get(f)
                   for f in FIGURES)
        identical.append(bits and figs and r1["status"] == rs["status"])
    best = min(wall_1, wall_n)
    lines = ["# A Dask study against the same cases one after another", "",
             f"{len(cases)} cases of `plate_impact` 2D, dx = {a.dx:g} m, {a.t_end:g} s each "
             f"({rows_1[0]['particles']} particles a case), on {machine()}, CPU backend.", "",
             "| way | wall (s) | over the faster one after another |", "|---|---|---|",
             f"| one after another, 1 thread a case | {wall_1:.1f} | {wall_1 / best:.2f} |",
             f"| one after another, {cores} threads a case | {wall_n:.1f} | {wall_n / best:.2f} |",
             f"| study, LocalCluster of {a.workers} workers x 1 thread | {wall_s:.1f} | **{wall_s / best:.2f}** |", "",
             f"Results identical to the one-thread runs (final x, v, p and the time series bit for bit, the plate "
             f"figures of impact.PLATE_FIGURES and their errors equal): {sum(identical)} of {len(cases)} cases.", "",
             f"| case | status | steps | uplift impulse (N s/m) | 1 thread (s) | {cores} threads (s) | in the study (s) |",
             "|---|---|---|---|---|---|---|"]
    for c, r1, rn, rs, ok in zip(cases, rows_1, rows_n, rows_s, identical):
        lines.append(f"| {c['name']} | {rs['status']}{'' if ok else ' (DIFFERS)'} | {rs['steps']} | "
                     f"{rs.get('uplift_impulse', float('nan')):.4g} | {r1['wall_s']:.1f} | {rn['wall_s']:.1f} | "
                     f"{rs['wall_s']:.1f} |")
    text = "\n".join(lines) + "\n"
    (out / "speedup.md").write_text(text)
    (out / "speedup.json").write_text(json.dumps(dict(cases=len(cases), wall_one_thread=wall_1,
                                                      wall_all_threads=wall_n, wall_study=wall_s,
                                                      workers=a.workers, cores=cores, machine=machine(),
                                                      ratio=wall_s / best, identical=sum(identical)), indent=1))
    print(text)
    return 0 if all(identical) else 1


if __name__ == "__main__":
    sys.exit(main())
