"""Regular waves in the numerical flume, checked against linear wave theory; and the flume studies.

    python demos/wave_flume.py [--dx 0.04] [--absorber damping|slope] [--working-length 3.8]
                               [--damping-length L] [--t-end 14] [--dim 2] [--out runs/wave_flume]
    python demos/wave_flume.py --study resolution [--out runs/flume_resolution]   # H/dx = 3.1, 5, 6.25
    python demos/wave_flume.py --study length     [--out runs/flume_length]       # damping zones vs slope

One run prints the height one wavelength from the paddle against the target H, the period, the wavelength
fitted over all gauges against the dispersion relation, the reflection coefficient (gauges r0-r2, Mansard &
Funke) and the change of the wave height along the flume, and writes them to summary.json beside the run file.
A study runs several flumes one after another and writes study.csv and study.png (height error against H/dx,
or against the flume's particle count). The paper's wave (H = 0.125 m, T = 1.4 s, d = 0.8 m) by default; a 2D
run at dx = 0.04 m to 14 s takes about 1.5 minutes on a 2-core CPU, dx = 0.02 m about 11; the length study
(runs to 24 s, the slope to 70 s) about 25 minutes. Kr is NaN where a run ends before the wave reflected by the
absorber is back at full height.
"""
import argparse
import csv
import json
import pathlib
import sys
import time

import taisph
from taisph import scenes
from taisph.waves import LinearWave, flume_summary

_L = LinearWave(0.125, 1.4, 0.8).L
STUDIES = {
    # name: list of (label, wave_flume keyword arguments); the length study runs long enough for the wave
    # reflected by the absorber to come back at full height (Kr)
    "resolution": [(f"dx={dx}", dict(dx=dx)) for dx in (0.04, 0.025, 0.02)],
    "length": [("damping 0.5L, 3.8 m", dict(damping_length=0.5 * _L, t_end=24.0)),
               ("damping 0.5L sigma 20, 3.8 m", dict(damping_length=0.5 * _L, sigma_max=20.0, t_end=24.0)),
               ("damping 1L, 3.8 m", dict(t_end=24.0)),
               ("damping 1L, 5.0 m", dict(working_length=5.0, t_end=24.0)),
               ("slope 1:20, 3.8 m", dict(absorber="slope", t_end=70.0))],
}


def run_one(kw, out: pathlib.Path, progress: bool, analyse: bool = True):
    scene = scenes.wave_flume(**kw)
    out.mkdir(parents=True, exist_ok=True)
    sim = taisph.Simulation(scene)
    print(f"{sim.n:,} particles ({sim.data.n_fluid:,} fluid), dx = {scene.dx} m, H/dx = "
          f"{scene.wave_maker.H / scene.dx:.2f}, tank {scene.tank.size[0]:.2f} m, {kw}", flush=True)
    t0 = time.perf_counter()
    sim.run(out=out / "run.h5", progress=progress)
    wall = time.perf_counter() - t0
    if not analyse:   # --smoke: too short for a wave
        print(f"  {sim.step_count} steps in {wall:.1f} s -> {out / 'run.h5'}", flush=True)
        return {}
    s = flume_summary(taisph.read_run(out / "run.h5"))
    s.update(wall_s=wall, particles=sim.n, fluid_particles=sim.data.n_fluid, steps=sim.step_count,
             tank_length=scene.tank.size[0], absorber="slope" if scene.slope is not None else "damping")
    (out / "summary.json").write_text(json.dumps(s, indent=1, default=float))
    print(f"  H at L1 {s['H_L1']:.4f} m ({100 * s['H_L1_error']:+.1f} % of {s['H_target']}), period "
          f"{s['period_L1']:.4f} s ({100 * s['period_error']:+.2f} %), wavelength {s['L_fit']:.3f} m "
          f"({100 * s['L_error']:+.2f} % of {s['L_theory']:.3f}), reflection {100 * s['reflection']:.1f} % "
          f"(from {s['reflection_from']:.1f} s), "
          f"height change along the flume {s['height_change_percent_per_m']:+.2f} % of H per m; {wall:.0f} s wall, "
          f"{sim.n * sim.step_count / wall:.3g} particle-steps/s", flush=True)
    return s


def chart(rows, path, x_key, xlabel):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot([r[x_key] for r in rows], [100 * r["H_L1_error"] for r in rows], "o-", label="height at L1")
    ax.plot([r[x_key] for r in rows], [100 * r["L_error"] for r in rows], "s--", label="wavelength")
    ax.plot([r[x_key] for r in rows], [100 * r["reflection"] for r in rows], "^:", label="reflection Kr")
    for bound in (-5, 5):
        ax.axhline(bound, color="grey", lw=0.8)
    for r in rows:
        ax.annotate(r["label"], (r[x_key], 100 * r["H_L1_error"]), fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("error or Kr (%)")
    import platform
    b = taisph.backend.current()
    ax.set_title(f"wave flume, H = 0.125 m, T = 1.4 s; {platform.machine()} {b.arch} {b.precision}", fontsize=8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", choices=tuple(STUDIES), default=None)
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2)
    ap.add_argument("--dx", type=float, default=0.04, help="particle spacing (m)")
    ap.add_argument("--absorber", choices=("damping", "slope"), default="damping")
    ap.add_argument("--working-length", type=float, default=3.8, help="paddle to absorber (m)")
    ap.add_argument("--damping-length", type=float, default=None, help="damping zone (m, default one wavelength)")
    ap.add_argument("--t-end", type=float, default=14.0, help="simulated time (s)")
    ap.add_argument("--arch", choices=("auto", "cpu", "cuda"), default="auto")
    ap.add_argument("--out", default=None, help="output directory")
    ap.add_argument("--smoke", action="store_true", help="a few steps at a coarse spacing, without the wave "
                                                         "analysis: checks that the demo runs end to end")
    a = ap.parse_args(argv)
    if a.smoke:
        a.dx, a.t_end = 0.05, 0.1
    taisph.init(arch=a.arch)
    base = dict(dim=a.dim, dx=a.dx, absorber=a.absorber, working_length=a.working_length,
                damping_length=a.damping_length, t_end=a.t_end)
    if a.study is None:
        run_one(base, pathlib.Path(a.out or "runs/wave_flume"), progress=True, analyse=not a.smoke)
        return 0
    out = pathlib.Path(a.out or f"runs/flume_{a.study}")
    rows = []
    for label, kw in STUDIES[a.study]:
        s = run_one({**base, **kw}, out / label.replace(" ", "_").replace(",", "").replace(":", "-"), False)
        rows.append(dict(label=label, **{k: v for k, v in s.items() if not isinstance(v, (dict, tuple))}))
    with open(out / "study.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    x_key, xlabel = ("H_over_dx", "H / dx") if a.study == "resolution" else ("particles", "particles")
    chart(rows, out / "study.png", x_key, xlabel)
    print(out / "study.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
