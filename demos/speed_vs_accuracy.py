"""Speed against accuracy: every method choice (taisph.sweep.VARIANTS) at four resolutions on the still-water
tank, the dam break and the wave flume, each measured for wall time, particle-steps per second, CG iterations,
peak memory and error against its known answer; writes DIR/sweep.csv, DIR/speed_vs_accuracy.png (error against
wall time, log-log, the Pareto front marked), DIR/cg_iterations.png and DIR/summary.md.

    python demos/speed_vs_accuracy.py [--out runs/sweep] [--quick] [--cases ...] [--variants ...] [--threads N]
    python demos/speed_vs_accuracy.py --scheduler tcp://HOST:8786 --workers 4   # the cases on a Dask cluster
    python demos/speed_vs_accuracy.py --chart-only --out DIR   # redraw from DIR/sweep.csv

The full sweep (3 cases x 4 resolutions x the 14 variants, less the two that are each scene's defaults: 144
runs; the 132 before the two surface-value variants took about 1.5 hours here at one thread a run); `--quick` (the
still-water tank and the dam break at coarse resolutions, default and f32) about a minute.
"""
import argparse
import datetime
import pathlib
import sys

import numpy as np

from taisph import sweep as S

HERE = pathlib.Path(__file__).resolve().parent
# Martin & Moyce (1952), n^2 = 2, a = 2.25 in: tests/data/README.md gives the source.
MM = HERE.parent / "tests" / "data" / "mm_surge_n2_2_a2p25in_pysph.csv"


def summary(rows, title) -> str:
    lines = [f"# Speed against accuracy\n\n{title}\n",
             "| case | resolution | variant | status | error | wall (s) | particles | steps | particle-steps/s | "
             "CG iterations | PPE share | peak RSS (MB) |", "|" + "---|" * 12]
    for r in rows:
        lines.append(f"| {r['case']} | {r['resolution']:g} | {r['variant']} | {r['status']} | {r['error']:.4g} | "
                     f"{r['wall_s']:.1f} | {int(r['particles'])} | {int(r['steps'])} | "
                     f"{r['particle_steps_per_s']:.3g} | {r['cg_iters_mean']:.1f} | {r['ppe_share']:.2f} | "
                     f"{r['peak_rss_mb']:.0f} |")
    lines.append("\nPareto front (lowest error for the wall time) per case:\n")
    for case in S.RESOLUTIONS:
        good = [r for r in rows if r["case"] == case and r["status"] == "ok" and np.isfinite(r["error"])]
        idx = S.pareto_front([r["wall_s"] for r in good], [r["error"] for r in good])
        if len(idx):
            lines.append(f"- {case}: " + "; ".join(f"{good[i]['variant']} at {good[i]['resolution']:g} "
                                                  f"({good[i]['wall_s']:.1f} s, {good[i]['error']:.3g})"
                                                  for i in idx))
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="runs/sweep")
    ap.add_argument("--quick", action="store_true", help="coarse resolutions, two variants (about a minute)")
    ap.add_argument("--cases", nargs="+", choices=tuple(S.RESOLUTIONS), default=None)
    ap.add_argument("--variants", nargs="+", choices=tuple(S.VARIANTS), default=None)
    ap.add_argument("--threads", type=int, default=None, help="CPU threads per run (default: every core)")
    ap.add_argument("--chart-only", action="store_true", help="redraw the charts and summary from DIR/sweep.csv")
    ap.add_argument("--append", action="store_true", help="add these runs to the rows already in DIR/sweep.csv")
    ap.add_argument("--workers", type=int, default=1, help="Dask workers running cases side by side (default 1: "
                    "each case timed alone; more share the cores and their wall times)")
    ap.add_argument("--scheduler", default=None, help="a running Dask scheduler's address instead of a LocalCluster")
    ap.add_argument("--smoke", action="store_true", help="one coarse still-water run of the default variant: checks "
                                                         "that the sweep runs and charts end to end")
    args = ap.parse_args(argv)
    if args.smoke:
        args.quick, args.cases, args.variants = True, args.cases or ["hydrostatic"], args.variants or ["corrected"]
    out = pathlib.Path(args.out)
    if args.chart_only:
        rows = S.read_csv(out / "sweep.csv")
    else:
        if not MM.exists():
            sys.exit(f"error: the Martin & Moyce reference {MM} is missing (it ships with the repository's tests)")
        ref = np.genfromtxt(MM, delimiter=",", skip_header=1)
        res = S.QUICK_RESOLUTIONS if args.quick else S.RESOLUTIONS
        if args.smoke:
            res = {c: r[:1] for c, r in res.items()}
        cases = args.cases or [c for c in S.RESOLUTIONS if res[c]]
        variants = args.variants or (S.QUICK_VARIANTS if args.quick else tuple(S.VARIANTS))
        rows = S.sweep(out, cases=cases, variants=variants, resolutions=res, threads=args.threads,
                       front_reference=ref, append=args.append, workers=args.workers, scheduler=args.scheduler)
    r0 = rows[0]
    title = (f"taisph, {r0['machine']}, arch {r0['arch']}, {int(r0['threads'])} threads, "
             f"{datetime.date.today().isoformat()}")
    S.chart(rows, out / "speed_vs_accuracy.png", title)
    S.iterations_chart(rows, out / "cg_iterations.png", title)
    (out / "summary.md").write_text(summary(rows, title))
    print(f"wrote {out / 'sweep.csv'}, {out / 'speed_vs_accuracy.png'}, {out / 'cg_iterations.png'}, "
          f"{out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
