#!/usr/bin/env python3
"""Dam break with taisph (Taichi projection ISPH), outputs matching dfsph_dam_break.py and pysph_dam_break.py.

Scene: taisph.scenes.dam_break(dim=3, a, dx=a/n, t_end) -- column a x a x 2a (width a) against the back wall of
a tank 4a long, 3a high, a wide; n x n x 2n fluid particles plus the wall particles. With --dim 2: the column
a x 2a in a tank 4a long and 3a high, n x 2n fluid particles (beside PySPH's 2D dam break). The front is taisph's own
SurgeFront gauge "front" (x from the back wall). Loop wall time: the sum of the per-step "elapsed_step" with the
first step (which carries ~10 s of kernel compilation) counted at the median step's cost.

Usage (one thread):
  TI_SKIP_VERSION_CHECK=ON .venv/bin/python taisph_dam_break.py \
      --n 34 --threads 1 --out taisph_n34.json [--t-end 0.26] [--run-file taisph_n34.h5] [--max-steps K]
      [--preconditioner multilevel] [--cg-tol 1e-4] [--dim 2 --a 1.0 --n 50 --t-end 0.677]
"""
import argparse
import math
import os
import resource
import sys
import time

from common import G, MM, base_parser, finish, front_errors, loop_total, write_results

def parse():
    p = base_parser(__doc__, 'taisph.json')
    p.add_argument("--run-file", default=None, help="taisph run file (HDF5); default: OUT with .h5")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps (dry runs)")
    p.add_argument("--preconditioner", choices=("jacobi", "multilevel"), default="jacobi",
                   help="Numerics.cg_preconditioner (default jacobi, taisph's default)")
    p.add_argument("--cg-tol", type=float, default=1e-6, help="Numerics.cg_tol (default 1e-6, taisph's default)")
    p.add_argument("--dim", type=int, choices=(2, 3), default=3, help="2 or 3 (default 3)")
    return finish(p.parse_args())



def main():
    args = parse()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "TI_NUM_COMPILE_THREADS"):
        os.environ.setdefault(var, str(args.threads))   # Taichi compiles on 4 threads unless told
    import numpy as np
    import taisph

    ref = np.genfromtxt(args.ref, delimiter=",", skip_header=1) if args.ref else np.array(MM)
    out_json = os.path.abspath(args.out)
    run_file = os.path.abspath(args.run_file or os.path.splitext(out_json)[0] + ".h5")
    if os.path.exists(run_file):
        os.remove(run_file)
    backend = taisph.init(arch="cpu", threads=args.threads, quiet=True)
    a, n = args.a, args.n
    dx = a / n
    scene = taisph.scenes.dam_break(dim=args.dim, a=a, dx=dx, t_end=args.t_end, cg_preconditioner=args.preconditioner,
                                    cg_tol=args.cg_tol)
    t0 = time.perf_counter()
    sim = taisph.Simulation(scene)
    t1 = time.perf_counter()
    n_fluid, n_total = int(sim.data.n_fluid), int(sim.n)
    print(f"[taisph] {taisph.__file__}: n={n} dx={dx:.6g} m, fluid {n_fluid} (expected {n ** (args.dim - 1) * 2 * n}), "
          f"total {n_total}, threads {args.threads}, backend {backend}, set-up {t1 - t0:.1f} s", flush=True)
    step_cpu = []          # process CPU time of each step (all threads): less sensitive to a shared machine
    plain_step = sim.step

    def timed_step(*a, **kw):
        c0 = time.process_time()
        stats = plain_step(*a, **kw)
        step_cpu.append(time.process_time() - c0)
        return stats

    sim.step = timed_step
    error = None
    try:
        sim.run(out=run_file, max_steps=args.max_steps, progress=True)
    except Exception as e:  # the run file stays valid up to the failing step
        error = f"{type(e).__name__}: {e}"
        print(f"[taisph] run stopped: {error}", flush=True)
    t2 = time.perf_counter()
    maxrss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    run = taisph.read_run(run_file)
    t = np.asarray(run.t, float)
    front = np.asarray(run.gauges["front"], float)
    st = {k: np.asarray(v) for k, v in run.steps.items()}
    wall = st["elapsed_step"].astype(float)
    steps = len(wall)
    med = float(np.median(wall))
    loop = loop_total(np, wall)
    cpu_loop = loop_total(np, step_cpu)
    TS = math.sqrt(2 * G / a)
    T, Z = t * TS, front / a
    out = {
        "code": f"taisph {getattr(taisph, '__version__', '?')} ({taisph.__file__})",
        "setup": {"n": n, "dim": args.dim, "a": a, "dx": dx, "t_end": args.t_end, "h": float(sim.h),
                  "variant": scene.numerics.variant, "wall_layers": int(scene.wall_layers),
                  "tank": [list(scene.tank.lo), list(scene.tank.hi)], "backend": str(backend),
                  "numerics": {k: (v if isinstance(v, (int, float, str, bool, type(None))) else str(v))
                               for k, v in vars(scene.numerics).items()}},
        "error": error, "threads": args.threads, "run_file": run_file, "command": " ".join([sys.executable] + sys.argv),
        "fluid_particles": n_fluid, "total_particles": n_total, "steps": steps, "t_final": float(t[-1]),
        "init_wall_s": t1 - t0, "first_step_wall_s": float(wall[0]), "median_step_wall_s": med,
        "loop_wall_s": loop, "loop_wall_raw_s": t2 - t1,
        "wall_per_sim_s": loop / float(t[-1]),
        "loop_cpu_s": cpu_loop, "cpu_per_sim_s": cpu_loop / float(t[-1]),
        "us_per_particle_step": 1e6 * loop / (steps * n_fluid),
        "us_per_total_particle_step": 1e6 * loop / (steps * n_total),
        "peak_rss_mib": maxrss_kib / 1024.0,
        "cg_iters_mean": float(np.mean(st["cg_iters"])) if "cg_iters" in st else None,
        "errors_unshifted": front_errors(np, T, Z, ref, 0.0),
        "errors_shifted": front_errors(np, T, Z, ref, args.shift),
        "series": {"t": t.tolist(), "front": front.tolist(), "dt": st.get("dt", np.zeros(0)).tolist(),
                   "cg_iters": st.get("cg_iters", np.zeros(0)).tolist(), "step_wall": wall.tolist()},
    }
    write_results(out, out_json, "taisph")


if __name__ == "__main__":
    main()
