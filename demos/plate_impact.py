"""Regular waves slamming the underside of a horizontal plate: the case of Sec. 3.2 of Zheng et al. (2014).

    python demos/plate_impact.py                  # coarse (dx = 8 cm, whole width, to 12 s): under 30 min on 2 cores
    python demos/plate_impact.py --quick          # dx = 10 cm, half width, plate 1.2 m out, to 5.2 s: every output
    python demos/plate_impact.py --paper          # the paper's dx = 5 cm, 40 s (hours on a CPU; use a GPU)
    python demos/plate_impact.py --dx 0.05 --t-end 14 --symmetry --preset density_source --variants corrected
    python demos/plate_impact.py --dx 0.05 --preconditioner multilevel --threads 1   # one thread, fewer CG iterations

H = 0.125 m, T = 1.4 s in 0.8 m of water; a 0.75 m square plate 0.3 H above still water, its leading edge 3.0 m
from the paddle, 25 sensors under it (scenes.plate_impact). Each variant (standard and corrected ISPH by
default) is one run file under --out. Written beside them:

    vtk/<variant>/        a .vtp per snapshot and a .pvd for ParaView
    renders/              pressure and speed at 0.2 T, 0.5 T, 0.8 T of the last whole impact: 3D and front views
    fig4_series.png       pressure at sensors 1, 9, 13, standard against corrected (Fig. 4 of the paper)
    fig7_isolines.png     isolines of the significant peak pressure under the plate (Fig. 7)
    fig8_significant.png  significant peak pressure per sensor (Fig. 8)
    summary.md / .json    the numbers: per-sensor significant peaks, onset lags against c, period, oscillation
                          and suction after the peak of each variant, the cost of each run

The defaults are coarse so that a CPU finishes: at dx = 8 cm the wave is H/dx = 1.6 and the 3.75 cm air gap
is 0.47 spacings, so first contact comes early and peaks are smeared. dx must divide the 0.8 m depth.
--preset names the formulation (taisph.presets; default the plate scene's, "projection"). --symmetry models
half the width with a plane of mirror ghosts at the centre line (sensors at y < 0 are then read from their
mirror twins); it is exact until the first impact but not the default, because with the wall contact rule on
its impacts differ from the whole width's beyond run-to-run scatter (README, plate impact).
"""
import argparse
import json
import math
import pathlib
import sys
import time

import numpy as np

import taisph
from taisph import backend, scenes
from taisph.errors import SimulationError
from taisph.impact import PEAK_STEPS, plate_summary, sensor_layout
from taisph.presets import PRESETS
from taisph.vtk import export_run

FIG4_SENSORS = (1, 9, 13)


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=None, help="particle spacing (m), dividing the 0.8 m depth; "
                    "default 0.08")
    ap.add_argument("--t-end", type=float, default=None, help="simulated time (s); default 12")
    ap.add_argument("--variants", default="corrected,standard", help="comma-separated ISPH variants")
    ap.add_argument("--symmetry", action="store_true", help="model half the width with a plane of mirror ghosts "
                    "(55-73 %% of the cost; over 14 waves at dx = 0.1 m its loads read 11-23 %% above the whole "
                    "width's: see the README)")
    ap.add_argument("--width", type=float, default=None, help="flume width (m), an even number of dx; default the "
                    "nearest such to 1.5 m (1.44 m at dx = 0.08 m; --quick: 1.0)")
    ap.add_argument("--preset", default=None, choices=list(PRESETS),
                    help="the named formulation (taisph.presets; default the scene's, projection)")
    ap.add_argument("--quick", action="store_true", help="dx = 0.1 m, 1.0 m wide, half width, the plate 1.2 m from "
                    "the paddle (not 3.0), one ramp period, to 5.2 s: every output from "
                    "one analysed impact, fast (one wave: no standard errors, not the paper's geometry)")
    ap.add_argument("--paper", action="store_true", help="the paper's dx = 0.05 m and 40 s")
    ap.add_argument("--preconditioner", default="jacobi", choices=("jacobi", "multilevel"),
                    help="the CG preconditioner (Numerics.cg_preconditioner); multilevel took 40 CG iterations a "
                    "step against Jacobi's 88 at dx = 0.05 m (README)")
    ap.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    ap.add_argument("--arch", default="auto", choices=("auto", "cpu", "cuda"))
    ap.add_argument("--out", default="runs/plate_impact", help="output directory")
    ap.add_argument("--no-render", action="store_true", help="skip the pyvista renders")
    ap.add_argument("--smoke", action="store_true", help="--quick for 0.1 s: checks that the demo runs end to end "
                                                         "and writes every output (its figures mean nothing)")
    a = ap.parse_args(argv)
    if a.smoke:
        a.quick = True
        a.t_end = 0.1 if a.t_end is None else a.t_end
    if a.quick and a.paper:
        ap.error("--quick and --paper exclude each other")
    if a.threads is not None and a.threads < 1:
        ap.error(f"--threads {a.threads}: give a positive number of CPU threads, or leave it out for all")
    # --quick: the plate nearer the paddle, so that the full-height wave reaches it at ramp + 1.2 m / c_g = 2.4 s
    # and one whole impact window lies before 5.2 s (from 3.0 m it can take to 6.6 s)
    paper_flume = dict(plate_x=3.0, working_length=3.8)
    preset = dict(dx=0.1, t_end=5.2, ramp=1.0, width=1.0, **dict(paper_flume, plate_x=1.2)) if a.quick else \
        dict(dx=0.05, t_end=40.0, ramp=2.0, width=None, **paper_flume) if a.paper else \
        dict(dx=0.08, t_end=12.0, ramp=2.0, width=None, **paper_flume)
    a.dx = preset["dx"] if a.dx is None else a.dx
    a.t_end = preset["t_end"] if a.t_end is None else a.t_end
    a.ramp, a.plate_x, a.working_length = preset["ramp"], preset["plate_x"], preset["working_length"]
    if a.width is None:   # the quick preset's 1.0 m is 10 of its dx; another dx takes the scene's default
        a.width = preset["width"] if a.dx == preset["dx"] else None
    a.symmetry = a.symmetry or a.quick  # the smoke run is the cheaper half model; it exercises the mirror twins
    a.variants = [v.strip() for v in a.variants.split(",") if v.strip()]
    return a, ap


def build(a, variant):
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # the standard variant's water does not keep the contact margin (at dx = 0.1 m it came within 0.1 dx of
        # the side wall at 2.8 s, WallReachError with the default): it runs with every wall layer
        # (docs/stability.md, the creep into the walls)
        walls = dict(wall_particles="all") if variant == "standard" else {}
        scene = scenes.plate_impact(dim=3, dx=a.dx, t_end=a.t_end, width=a.width, symmetry=a.symmetry,
                                    ramp_periods=a.ramp, plate_x=a.plate_x, working_length=a.working_length,
                                    variant=variant, preset=a.preset, cg_preconditioner=a.preconditioner, **walls)
    return scene, [str(w.message) for w in caught]


def run_variant(a, scene, out: pathlib.Path, label: str):
    T = scene.wave_maker.T
    # checkpoints every period; dense snapshots (T/20) over the last 1.5 periods for the impact pictures
    dense = np.arange(max(a.t_end - 1.5 * T, 0.0), a.t_end, T / 20)
    sim = taisph.Simulation(scene)
    print(f"[{label}] {sim.n:,} particles ({sim.data.n_fluid:,} fluid), dx = {scene.dx} m, to {a.t_end} s",
          flush=True)
    t0 = time.perf_counter()
    path = out / f"{label}.h5"
    sim.run(out=path, progress=True, snapshot_every=T, snapshot_times=dense)
    wall = time.perf_counter() - t0
    run = taisph.read_run(path)
    return path, run, dict(particles=sim.n, fluid=sim.data.n_fluid, steps=sim.step_count, wall_s=wall,
                           particle_steps_per_s=sim.n * sim.step_count / wall,
                           ms_per_step=1e3 * wall / max(sim.step_count, 1),
                           cg_iters=float(np.mean(run.steps["cg_iters"])), **sim.out_summary())


def value_of(summary, number, kind="sensor", key="significant"):
    """A sensor's figure, from its mirror twin where the symmetry plane left it out."""
    s = summary["sensors"]
    if number not in s:
        number = scenes.mirror_sensor(number)
    return s[number].get(kind, {}).get(key, math.nan) if number in s else math.nan


def series_of(run, number, kind="s"):
    name = f"{kind}{number}"
    if name not in run.probes:
        name = f"{kind}{scenes.mirror_sensor(number)}"
    return run.probes[name]


def impact_times(run, summary):
    """The start of the last whole impact in the dense snapshots: the first row-0 onset after which 0.8 T
    still lies in the run; None if the run saw none (then the pictures fall back to the last period)."""
    T = summary["T"]
    t = run.t
    dense_from = t[-1] - 1.5 * T
    row0 = [name for name, (_, row, *_rest) in sensor_layout(run.scene).items() if row == 0]
    p = np.max([run.probes[name] for name in row0], axis=0)
    starts = []
    above = p >= summary["threshold"]
    rising = np.nonzero(above[1:] & ~above[:-1])[0] + 1
    for k in rising:
        if t[k] >= dense_from and t[k] + 0.8 * T <= t[-1] + 1e-9:
            if not starts or t[k] - starts[-1] > 0.5 * T:
                starts.append(t[k])
    return starts[-1] if starts else None


def figures(out, runs, summaries, scene):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    labels = list(runs)
    fig, axes = plt.subplots(len(FIG4_SENSORS), 1, figsize=(8, 7), sharex=True)
    for ax, n in zip(axes, FIG4_SENSORS):
        for label in labels:
            r = runs[label]
            ax.plot(r.t, series_of(r, n) / 1e3, lw=0.8, label=label)
        ax.set_ylabel(f"sensor {n} (kPa)")
        ax.axhline(0.0, color="k", lw=0.4)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"Pressure under the plate (Eqs. 21-22), dx = {scene.dx} m")
    fig.tight_layout()
    files.append(out / "fig4_series.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    label = labels[0]
    grid = np.full((5, 5), np.nan)
    for n in range(1, 26):
        row, col = divmod(n - 1, 5)
        grid[row, col] = value_of(summaries[label], n)
    xs = np.unique([x for x, _ in scenes.PAPER_SENSORS])
    ys = np.unique([y for _, y in scenes.PAPER_SENSORS])
    fig, ax = plt.subplots(figsize=(5.5, 5))
    if np.isfinite(grid).sum() >= 4 and np.nanmax(grid) > np.nanmin(grid):
        # a sensor that saw no wave above the threshold has no peak: left out of the isolines, not read as 0
        cs = ax.contour(ys, xs, np.ma.masked_invalid(grid / 1e3), levels=8, cmap="viridis")
        ax.clabel(cs, fmt="%.2f", fontsize=7)
    yy, xx = np.meshgrid(ys, xs)
    wet = np.isfinite(grid)
    ax.scatter(yy[wet], xx[wet], c="k", s=8)
    ax.scatter(yy[~wet], xx[~wet], facecolors="none", edgecolors="k", s=14, label="no wave above threshold")
    if (~wet).any():
        ax.legend(loc="lower left", fontsize=7)
    for n in range(1, 26):
        row, col = divmod(n - 1, 5)
        ax.annotate(str(n), (ys[col], xs[row]), textcoords="offset points", xytext=(3, 3), fontsize=6)
    ax.set_xlim(-0.375, 0.375)
    ax.set_ylim(0.0, 0.75)
    ax.set_xlabel("y across the flume (m)")
    ax.set_ylabel("x from the leading edge (m), waves travel up")
    ax.set_title(f"significant peak pressure (kPa), {label}")
    fig.tight_layout()
    files.append(out / "fig7_isolines.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 3.8))
    width = 0.8 / len(labels)
    for i, label in enumerate(labels):
        vals = [value_of(summaries[label], n) / 1e3 for n in range(1, 26)]
        errs = [value_of(summaries[label], n, key="significant_error") / 1e3 for n in range(1, 26)]
        ax.bar(np.arange(1, 26) + (i - 0.5 * (len(labels) - 1)) * width, vals, width, label=label,
               yerr=np.nan_to_num(errs), capsize=2, error_kw=dict(lw=0.8))
    ax.set_xlabel("sensor")
    ax.set_ylabel("significant peak (kPa)")
    ax.set_xticks(range(1, 26))
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title("significant peak pressure: mean of the highest third of per-wave peaks (no bar: no wave above "
                 "0.1 rho g H; whiskers: its standard error over the waves)", fontsize=9)
    fig.tight_layout()
    files.append(out / "fig8_significant.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def renders(out, path, run, summary, scene):
    from taisph.render import render_snapshot
    T = summary["T"]
    start = impact_times(run, summary)
    note, span = "onset at the leading edge", T
    if start is None:
        span = min(T, run.t[-1] - run.t[0])
        start, note = run.t[-1] - span, ("no impact onset in the dense snapshots: the last period instead"
                                         if span == T else "a run shorter than a period: its whole span instead")
    plate = scene.solids[0]
    y_c = plate.lo[1] if summary["half_width"] else 0.5 * (plate.lo[1] + plate.hi[1])
    region = ((plate.lo[0] - 1.2, scene.tank.lo[1], 0.3), (plate.hi[0] + 0.6, scene.tank.hi[1], scene.tank.hi[2]))
    files = []
    for frac in (0.2, 0.5, 0.8):
        files += render_snapshot(path, time=start + frac * span, out_dir=out / "renders", section_y=y_c,
                                 region=region, tag=f"{frac:.1f}T", window_size=(1000, 600))
    return files, dict(impact_start=float(start), how=note)


def fmt(v: float, spec: str = ".0f") -> str:
    """A figure of the summary, '-' where there is none (a sensor with no wave above the threshold; the standard
    error or the period of a run with a single wave)."""
    return format(v, spec) if math.isfinite(v) else "-"


def write_summary(out, a, scene, costs, summaries, warnings_, render_info, files, failed=None):
    lines = [f"# Plate impact, dx = {scene.dx} m, to {a.t_end} s ({'half width, symmetry plane' if a.symmetry else 'whole width'})",
             "", f"taisph {taisph.__version__}, arch {backend.current().arch} {backend.current().precision}; preset "
             f"{scene.numerics.preset}; the plate's "
             f"leading edge {a.plate_x:g} m from the paddle" + ("" if a.plate_x == 3.0 else " (the paper's: 3.0 m)"),
             ""]
    if warnings_:
        lines += ["Warnings:", ""] + [f"- {w}" for w in warnings_] + [""]
    if scene.dx > 0.05 + 1e-9:
        lines += [f"Coarse: H/dx = {scene.wave_maker.H / scene.dx:.2f}, the air gap is "
                  f"{0.3 * scene.wave_maker.H / scene.dx:.2f} dx; use --paper or a GPU for the paper's resolution.", ""]
    if failed:
        lines += ["Failed runs (left out of the tables and figures; their run files keep everything up to the "
                  "error):", ""] + [f"- **{v}**: {why}" for v, why in failed.items()] + [""]
    lines += ["| variant | particles | steps | wall (s) | ms/step | particle-steps/s | CG iterations | spray out |",
              "|---|---|---|---|---|---|---|---|"]
    for label, c in costs.items():
        lines.append(f"| {label} | {c['particles']:,} | {c['steps']} | {c['wall_s']:.0f} | {c['ms_per_step']:.0f} | "
                     f"{c['particle_steps_per_s']:.3g} | {c['cg_iters']:.1f} | {c.get('out', 0)} "
                     f"({100 * c.get('out_fraction', 0.0):.2g} % of the water) |")
    lines += ["", "Significant peak pressure (Pa; mean of the highest third of per-wave peaks, paper's sensor "
              "estimate ± its bootstrap standard error over the waves / Shepard probe):", "",
              "| sensor | row | " + " | ".join(summaries) + " |", "|---|---|" + "---|" * len(summaries)]
    for n in range(1, 26):
        cells = [f"{fmt(value_of(s, n))} ± {fmt(value_of(s, n, key='significant_error'))} / "
                 f"{fmt(value_of(s, n, 'probe'))}" for s in summaries.values()]
        lines.append(f"| {n} | {(n - 1) // 5} | " + " | ".join(cells) + " |")
    lines += ["", "Checks:", ""]
    for label, s in summaries.items():
        lags = ", ".join(f"row {r}: {fmt(1e3 * v['lag'])} ms (x/c {1e3 * v['expected']:.0f})"
                         for r, v in s["row_lags"].items())
        osc = np.nanmedian([e["sensor"]["oscillation"] for e in s["sensors"].values()])
        suc = np.nanmedian([e["sensor"]["suction_share"] for e in s["sensors"].values()])
        waves = f"{s['windows']} wave{'' if s['windows'] == 1 else 's'}"
        lines += [f"- **{label}**: {waves} analysed from {s['t_start']:.1f} s; plate mean of the sensors' "
                  f"significant peaks {fmt(s['plate_significant'])} ± {fmt(s['plate_significant_error'])} Pa "
                  f"(filtered over {1e3 * s['peak_duration']:.0f} ms: {fmt(s['plate_significant_filtered'])} ± "
                  f"{fmt(s['plate_significant_filtered_error'])} Pa, the peak over a fixed duration; "
                  f"{'resolved' if s['peak_resolved'] else 'NOT resolved'}: the largest step "
                  f"{fmt(1e3 * s['dt_largest'], '.3g')} ms against {1e3 * s['peak_duration'] / PEAK_STEPS:.3g} ms), "
                  f"sensors' impulse (median) {fmt(s['sensor_impulse'], '.3g')} ± "
                  f"{fmt(s['sensor_impulse_error'], '.2g')} Pa s; sensor peaks every "
                  f"{fmt(s['sensor_period'], '.3f')} s (median; T = {s['T']}), uplift every "
                  f"{fmt(s['uplift_period'], '.3f')} s, significant uplift {fmt(s['uplift_significant'], '.4g')} ± "
                  f"{fmt(s['uplift_significant_error'], '.2g')} N, "
                  f"median uplift impulse "
                  f"{fmt(s['uplift_impulse'], '.3g')} ± {fmt(s['uplift_impulse_error'], '.2g')} N s per wave"
                  f"{' (on the modelled half of the plate)' if s['half_width'] else ''}; significant peaks "
                  f"{fmt(s['peak_range'][0])}-"
                  f"{fmt(s['peak_range'][1])} Pa (sanity band 300-10,000); onset lags {lags}; median oscillation "
                  f"{fmt(osc, '.2f')} (1: one rise and fall), suction share after the peak {fmt(100 * suc, '.1f')} %; "
                  f"median impact duration (impulse / peak) {fmt(1e3 * s['duration'])} ms against the "
                  f"{1e3 * s['support_time']:.0f} ms the wetting front takes to cross a sensor's support 2h at c "
                  f"(where they agree the peaks are set by dx)"
                  + ("" if not math.isfinite(s["mirror_difference"]) else
                     f"; largest mirror-sensor difference {100 * s['mirror_difference']:.1f} % of the mean")]
    lines += ["", f"Pictures at {render_info.get('impact_start', float('nan')):.3f} s + 0.2, 0.5, 0.8 T "
              f"({render_info.get('how', 'not rendered')}).", ""]
    lines += [f"- {f.relative_to(out)}" for f in files]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    (out / "summary.json").write_text(json.dumps(dict(costs=costs, summaries=summaries, failed=failed or {},
                                                      warnings=warnings_,
                                                      renders=render_info, dx=scene.dx, t_end=a.t_end),
                                                 indent=1, default=float))


def main(argv=None):
    a, ap = parse(argv)
    try:
        built = {v: build(a, v) for v in a.variants}   # every bad input raises here, before any compute
    except ValueError as e:
        ap.error(str(e))
    if not a.variants:
        ap.error("--variants names no variant")
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    taisph.init(arch=a.arch, threads=a.threads, quiet=True)
    for w in built[a.variants[0]][1]:
        print(f"warning: {w}", file=sys.stderr)
    costs, runs, summaries, paths, failed = {}, {}, {}, {}, {}
    for v in a.variants:
        scene = built[v][0]
        try:
            paths[v], runs[v], costs[v] = run_variant(a, scene, out, v)
        except SimulationError as e:   # the run file is left readable, marked with the error; go on without it
            failed[v] = f"{type(e).__name__}: {e}"   # the message says the step, time and where
            print(f"[{v}] failed: {failed[v]} (its run file {out / f'{v}.h5'} keeps everything up to then)",
                  file=sys.stderr)
            continue
        summaries[v] = plate_summary(runs[v])
        export_run(paths[v], out / "vtk" / v)
    scene = built[a.variants[0]][0]
    files, render_info = [], {}
    if summaries:
        files = figures(out, runs, summaries, scene)
    if summaries and not a.no_render:
        from taisph.render import RenderBackendError
        first = next(iter(summaries))
        try:
            pics, render_info = renders(out, paths[first], runs[first], summaries[first], scene)
            files += pics
        except RenderBackendError as e:
            print(f"renders skipped: {e}", file=sys.stderr)
            render_info = dict(how=f"skipped: {e}")
    write_summary(out, a, scene, costs, summaries, built[a.variants[0]][1], render_info, files, failed)
    print((out / "summary.md").read_text())
    if not summaries:
        sys.exit(f"every variant failed: {failed}")


if __name__ == "__main__":
    main()
