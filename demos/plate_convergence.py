"""The plate impact against resolution: the corrected variant at several dx, each figure with its standard error
over the waves, and whether it converges.

    python demos/plate_convergence.py --dx 0.1 0.08 0.05 --t-end 26 --out runs/plate_convergence
    python demos/plate_convergence.py --runs A.h5 B.h5 C.h5 --out DIR    # tabulate run files already made

Each dx is one `demos/plate_impact.py --variants corrected --no-render` run in its own process (its run file,
VTK and figures under DIR/dx<dx>/). Written under DIR:

    convergence.md / .json  per dx: particles, wall time, the plate mean of the sensors' significant peaks, the
                            sensors' median impulse, the significant uplift and its impulse a wave, each +- its
                            bootstrap standard error over the waves (impact.wave_bootstrap_error); the sensors'
                            median impact duration against the support time 2h/c; onset lags; and, for each
                            pair of neighbouring dx, the change and its z (the change over the combined error)
    convergence.png         those figures against H/dx, with the wall time beside them

A figure is called **converging** when its last change (the two finest dx) is within two combined standard
errors and, with three or more resolutions, its power of dx (`dx_exponent`: v ~ dx^q over all of them) is
within two of its errors of 0; **not converged** otherwise. A kernel-weighted sensor averages Wagner's
square-root singularity at the wetting front over its 2h patch, so its peaks grow as dx^-1/2 until 2h is down
to the jet root, about a millimetre (README, plate impact: measured -0.53 +- 0.12 from dx = 0.1 to 0.05 m);
expect the impulses and the uplift to settle and the peaks not to. 26 s (14 waves analysed) keeps a significant peak's
error near 10 %; 12 s (four waves) leaves it at 10-35 % and its bootstrap too low (taisph.impact).
"""
import argparse
import json
import math
import pathlib
import subprocess
import sys

import numpy as np

from taisph.impact import PLATE_FIGURES

HERE = pathlib.Path(__file__).resolve().parent
FIGURES = PLATE_FIGURES   # (key in plate_summary, its error's key, label, unit)


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, nargs="+", default=None, help="spacings (m) dividing the 0.8 m depth; "
                    "default 0.1 0.08 0.0666667")
    ap.add_argument("--t-end", type=float, default=26.0, help="simulated time a run (s); default 26 (14 waves)")
    ap.add_argument("--preconditioner", default="multilevel", choices=("jacobi", "multilevel"))
    ap.add_argument("--threads", type=int, default=None, help="CPU threads a run (default: all)")
    ap.add_argument("--arch", default="auto", choices=("auto", "cpu", "cuda"))
    ap.add_argument("--runs", nargs="+", default=None, help="tabulate these plate_impact run files instead")
    ap.add_argument("--out", default="runs/plate_convergence", help="output directory")
    ap.add_argument("--smoke", action="store_true", help="one plate_impact.py --smoke run, tabulated twice: checks "
                                                         "that the demo runs and tabulates end to end")
    a = ap.parse_args(argv)
    if a.smoke:
        if a.runs or a.dx:
            ap.error("--smoke makes its own run: give no --runs or --dx")
        return a, ap
    if a.runs and a.dx:
        ap.error("--runs and --dx exclude each other: tabulate files already made, or make new ones")
    if a.runs:
        missing = [r for r in a.runs if not pathlib.Path(r).is_file()]
        if missing:
            ap.error(f"--runs: no such run file: {', '.join(missing)}")
    a.dx = a.dx or ([] if a.runs else [0.1, 0.08, 0.8 / 12])
    if len(a.dx) + len(a.runs or []) < 2:
        ap.error("give at least two resolutions (three to see a trend)")
    if not a.t_end > 0:
        ap.error(f"--t-end {a.t_end}: must be a positive time (s)")
    import warnings
    from taisph import scenes
    for dx in a.dx:   # the scene's own checks (a dx that does not divide the depth, ...), before any run
        try:
            with warnings.catch_warnings():   # plate_impact.py gives a run's warnings as it starts it
                warnings.simplefilter("ignore")
                scenes.plate_impact(dim=3, dx=dx, t_end=a.t_end)
        except ValueError as e:
            ap.error(f"--dx {dx}: {e}")
    return a, ap


def make_run(a, dx: float, out: pathlib.Path) -> pathlib.Path:
    """One corrected run at dx through demos/plate_impact.py (dx None: its --smoke run); its run file."""
    d = out / ("smoke" if dx is None else f"dx{dx:.4f}")
    size = ["--smoke"] if dx is None else ["--dx", repr(dx), "--t-end", repr(a.t_end)]
    cmd = [sys.executable, str(HERE / "plate_impact.py"), *size,
           "--variants", "corrected", "--no-render", "--preconditioner", a.preconditioner, "--arch", a.arch,
           "--out", str(d)] + (["--threads", str(a.threads)] if a.threads else [])
    print(" ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)
    return d / "corrected.h5"


def row_of(path: pathlib.Path) -> dict:
    """The figures of one run file (its cost from the summary.json that demos/plate_impact.py wrote beside it,
    else the sum of the run file's step times)."""
    import taisph
    from taisph.impact import plate_summary

    run = taisph.read_run(path)
    s = plate_summary(run)
    scene = run.scene
    cost = {}
    side = path.parent / "summary.json"
    if side.is_file():
        cost = json.loads(side.read_text())["costs"].get(path.stem, {})
    lag_rows = [s["row_lags"][r] for r in sorted(s["row_lags"])][1:]   # rows 1-4 (row 0 is the reference)
    return dict(file=str(path), variant=scene.numerics.variant, dx=scene.dx, H_over_dx=scene.wave_maker.H / scene.dx,
                waves=s["windows"], t_end=s["t_end"], status=run.attrs.get("status", "?"),
                particles=cost.get("particles", particles_of(run)),
                wall_s=cost.get("wall_s", float(np.sum(run.steps["elapsed_step"]))),
                **{k: s[k] for f in FIGURES for k in f[:2]},
                row_significant=row_means(s), peak_range=s["peak_range"], duration=s["duration"],
                support_time=s["support_time"], sensor_period=s["sensor_period"],
                lags=[v["lag"] for v in lag_rows], expected_lags=[v["expected"] for v in lag_rows])


def particles_of(run) -> int:
    """The particle count of a run file; one still running (or stopped by an error) has no final state yet,
    so its first snapshot's."""
    return len(run.final["kind"]) if run.final else len(run.snapshot(0)["x"])


def row_means(summary: dict) -> list[float]:
    """The mean significant peak of each sensor row, from the leading edge (row 0) on."""
    rows = {}
    for e in summary["sensors"].values():
        if math.isfinite(e["sensor"]["significant"]):
            rows.setdefault(e["row"], []).append(e["sensor"]["significant"])
    return [float(np.mean(rows[r])) if r in rows else math.nan for r in range(max(rows, default=-1) + 1)]


def changes(rows: list[dict]) -> list[dict]:
    """Each pair of neighbouring resolutions (coarser first in `rows`): per figure the change of the finer
    against the coarser (a fraction) and its z, the difference over the combined standard error."""
    out = []
    for c, f in zip(rows[:-1], rows[1:]):
        pair = dict(coarse=c["dx"], fine=f["dx"])
        for key, err, *_ in FIGURES:
            d = f[key] - c[key]
            se = math.hypot(c[err], f[err])
            pair[key] = dict(change=d / c[key] if c[key] else math.nan, z=d / se if se > 0 else math.nan)
        out.append(pair)
    return out


def dx_exponent(rows: list[dict], key: str, err: str) -> tuple[float, float]:
    """The power q of a figure against dx, v ~ dx^q, fitted in log-log by least squares weighted by the
    figures' errors (the error of log v is err / v), and the standard error of q from those errors; q = 0 is a
    figure that does not depend on dx, q = -0.5 one that grows as 1/sqrt(dx). NaN with fewer than three
    resolutions that have errors."""
    pts = [(math.log(r["dx"]), math.log(r[key]), r[err] / r[key]) for r in rows
           if r[key] > 0 and math.isfinite(r[key]) and r[err] > 0 and math.isfinite(r[err])]
    if len({round(x, 9) for x, *_ in pts}) < 3:
        return math.nan, math.nan
    x, y, sig = (np.array(c) for c in zip(*pts))
    w = 1.0 / sig ** 2
    xm, ym = np.sum(w * x) / np.sum(w), np.sum(w * y) / np.sum(w)
    sxx = np.sum(w * (x - xm) ** 2)
    return float(np.sum(w * (x - xm) * (y - ym)) / sxx), float(1.0 / math.sqrt(sxx))


def verdicts(pairs: list[dict], rows: list[dict] | None = None) -> dict:
    """Per figure 'converging' when its last change is within two combined errors and, with three or more
    resolutions, its power of dx (`dx_exponent`) is within two of its errors of 0: the last step alone is
    too short to show a trend that the whole range shows (a figure growing as dx^-1/2 with 8 % errors hides
    each step inside them). 'not converged' otherwise; 'too few' without two resolutions with errors."""
    out = {}
    for key, err, *_ in FIGURES:
        if not pairs or not math.isfinite(pairs[-1][key]["z"]):
            out[key] = "too few"
            continue
        settles = abs(pairs[-1][key]["z"]) <= 2.0
        q, q_se = dx_exponent(rows or [], key, err)
        if math.isfinite(q):
            settles = settles and abs(q) <= 2.0 * q_se
        out[key] = "converging" if settles else "not converged"
    return out


def fmt(v, spec=".0f"):
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def write(out: pathlib.Path, rows, pairs, verdict, title: str):
    lines = [f"# Plate impact against resolution\n\n{title}\n",
             "| dx (H/dx) | particles | wall | waves | " + " | ".join(f"{f[2]} ({f[3]})" for f in FIGURES) +
             " | sensors' duration / 2h/c (ms) | sensor period (s) | onset lags rows 1-4 (ms) |",
             "|---|---|---|---|" + "---|" * (len(FIGURES) + 3)]
    for r in rows:
        cells = [f"{fmt(r[k], '.3g')} ± {fmt(r[e], '.2g')}" for k, e, *_ in FIGURES]
        lags = ", ".join(fmt(1e3 * v) for v in r["lags"])
        lines.append(f"| {r['dx']:.4g} m ({r['H_over_dx']:.2f}) | {r['particles']:,} | {fmt(r['wall_s'])} s | "
                     f"{r['waves']} | " + " | ".join(cells) +
                     f" | {fmt(1e3 * r['duration'])} / {fmt(1e3 * r['support_time'])} | "
                     f"{fmt(r['sensor_period'], '.3f')} | {lags} |")
    if rows:
        lines.append(f"\n(x/c for rows 1-4: {', '.join(fmt(1e3 * v) for v in rows[0]['expected_lags'])} ms.)\n")
        lines += ["| dx | mean significant peak of each row, from the leading edge (Pa) |", "|---|---|"]
        lines += [f"| {r['dx']:.4g} m | {', '.join(fmt(v) for v in r['row_significant'])} |" for r in rows]
        lines.append("")
    lines += ["| finer against coarser | " + " | ".join(f[2] for f in FIGURES) + " |",
              "|---|" + "---|" * len(FIGURES)]
    for p in pairs:
        lines.append(f"| {p['fine']:.4g} against {p['coarse']:.4g} m | " + " | ".join(
            f"{fmt(100 * p[k]['change'], '+.0f')} % (z {fmt(p[k]['z'], '+.2f')})" for k, *_ in FIGURES) + " |")
    lines += ["", "Verdict (converging: the last change within 2 combined standard errors and the power of dx "
              "within 2 of its errors of 0) and the figure's power of dx (v ~ dx^q, weighted log-log fit, ± from "
              "the errors):", ""]
    exponents = {key: dx_exponent(rows, key, err) for key, err, *_ in FIGURES}
    for key, _, label, _ in FIGURES:
        q, q_se = exponents[key]
        lines.append(f"- {label}: **{verdict[key]}**; q = {fmt(q, '+.2f')} ± {fmt(q_se, '.2f')}")
    (out / "convergence.md").write_text("\n".join(lines) + "\n")
    (out / "convergence.json").write_text(json.dumps(dict(rows=rows, pairs=pairs, verdict=verdict,
                                                          dx_exponent=exponents), indent=1, default=float))


def chart(out: pathlib.Path, rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [r["H_over_dx"] for r in rows]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.2))
    peaks, impulse, uplift = FIGURES[:2], FIGURES[2], FIGURES[3:]
    for key, err, label, unit in peaks:
        axes[0].errorbar(x, [r[key] for r in rows], yerr=[r[err] for r in rows], marker="o", capsize=4,
                         label=label)
    axes[0].set(xlabel="H / dx", ylabel="Pa", title="plate mean of the significant peaks")
    axes[0].legend(fontsize=8)
    key, err, label, unit = impulse
    axes[1].errorbar(x, [r[key] for r in rows], yerr=[r[err] for r in rows], marker="o", capsize=4)
    axes[1].set(xlabel="H / dx", ylabel=f"{label} ({unit})", title=label)
    ax = axes[2]
    for key, err, label, unit in uplift:
        ref = rows[0][key] if rows[0][key] else 1.0
        ax.errorbar(x, [r[key] / ref for r in rows], yerr=[r[err] / ref for r in rows], marker="o", capsize=4,
                    label=f"{label} (/ {ref:.3g} {unit})")
    ax.set(xlabel="H / dx", ylabel="against the coarsest", title="uplift")
    ax.legend(fontsize=8)
    ax = axes[3]
    ax.plot(x, [1e3 * r["duration"] for r in rows], "o-", label="sensors' median duration (impulse / peak)")
    ax.plot(x, [1e3 * r["support_time"] for r in rows], "k--", label="support time 2h/c")
    ax.set(xlabel="H / dx", ylabel="ms", title="impact duration; wall time on the right")
    ax.legend(fontsize=8, loc="upper center")
    if all(math.isfinite(r["wall_s"]) for r in rows):
        tw = ax.twinx()
        tw.plot(x, [r["wall_s"] for r in rows], "s:", color="tab:red")
        tw.set_ylabel("wall time a run (s)", color="tab:red")
    fig.tight_layout()
    fig.savefig(out / "convergence.png", dpi=110)
    plt.close(fig)


def main(argv=None):
    a, ap = parse(argv)
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.smoke:
        paths = [make_run(a, None, out)] * 2
    else:
        paths = [pathlib.Path(r) for r in a.runs] if a.runs else [make_run(a, dx, out) for dx in a.dx]
    rows = sorted((row_of(p) for p in paths), key=lambda r: -r["dx"])
    pairs = changes(rows)
    verdict = verdicts(pairs, rows)
    each = ", ".join(f"{r['variant']} ISPH at {r['dx']:.4g} m to {r['t_end']:.1f} s ({r['status']})" for r in rows)
    title = f"{len(rows)} runs: {each}."
    write(out, rows, pairs, verdict, title)
    chart(out, rows)
    print((out / "convergence.md").read_text())


if __name__ == "__main__":
    main()
