#!/usr/bin/env python3
"""2D dam break with PySPH 1.0b2 (its `dam_break_2d` example), for comparison with taisph's 2D dam break.

PySPH's example: a column 1 m wide and 2 m high against the back wall of a tank 4 m x 4 m, 4 layers of wall
particles (innermost layer on x = 0 and y = 0), fluid centres from dx to 1 + dx (x) and 2 + dx (y). Schemes:
`sisph` (Muta et al.'s shifted incompressible SPH, PySPH's ISPH, fixed dt = 0.125 h / sqrt(2 g 2a)) and `wcsph`
(its default weakly compressible scheme). The example reads the module's own h and particle mass at dx = 0.03 m
whatever --dx says (PEERS.md); this driver sets them from the spacing (h = 1.3 dx, m = rho dx^2) before the
run. The example is fixed at a = 1 m.

Front: taisph's SurgeFront rule (common.surge_front) on the fluid centres measured from the wall face, which is
half a spacing off the innermost wall layer (x - dx/2, y - dx/2). The column's n + 1 particles across represent a
width of (n + 1) dx, which is the a used for Z = front / a and T = t sqrt(2g/a). Loop wall time: from one
post-step call to the next, the first step (which carries PySPH's neighbour-list set-up) counted at the median;
the same for the process's CPU time (less sensitive to a shared machine).
Kernels are compiled on first use (25-65 s) and cached in ~/.pysph: run once with a short --t-end first.

Usage (one thread; PySPH's own environment, see README.md):
  OMP_NUM_THREADS=1 VENV/bin/python pysph_dam_break.py --scheme sisph --n 50 --threads 1 --out pysph_sisph_n50.json
"""
import math
import os
import resource
import sys
import tempfile
import time

from common import G, MM, base_parser, finish, front_errors, loop_total, surge_front, write_results


def parse():
    p = base_parser(__doc__, "pysph.json")
    p.add_argument("--scheme", choices=("sisph", "wcsph"), default="sisph", help="PySPH scheme (default sisph)")
    p.add_argument("--workdir", default=None, help="PySPH's output directory (default: a temp dir)")
    p.set_defaults(n=50, a=1.0, t_end=3.0 / math.sqrt(2 * G / 1.0))
    args = finish(p.parse_args())
    if args.a != 1.0:
        p.error(f"--a {args.a}: PySPH's dam_break_2d example is built for a = 1 m (tank 4 m x 4 m); use --a 1.0")
    if args.n < 4:
        p.error(f"--n {args.n}: use at least 4 particles across the column")
    return args


def main():
    args = parse()
    os.environ["OMP_NUM_THREADS"] = str(args.threads)
    import numpy as np
    from compyle.config import get_config
    import pysph.examples.dam_break_2d as db

    ref = np.genfromtxt(args.ref, delimiter=",", skip_header=1) if args.ref else np.array(MM)
    dx = args.a / args.n
    db.dx, db.h, db.m = dx, db.hdx * dx, dx * dx * db.ro     # what create_particles and create_scheme read
    get_config().use_openmp = args.threads > 1
    work = os.path.abspath(args.workdir or tempfile.mkdtemp(prefix="pysph_"))
    rec = {"t": [], "dt": [], "front": [], "front_raw": [], "wall": [], "cpu": []}

    class Run(db.DamBreak2D):
        def post_step(self, solver):
            c0, p0 = time.perf_counter(), time.process_time()
            fluid = next(pa for pa in self.particles if pa.name == "fluid")
            x, y = np.asarray(fluid.x) - 0.5 * dx, np.asarray(fluid.y) - 0.5 * dx
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
                raise RuntimeError(f"non-finite positions at t = {solver.t}")
            fr, raw = surge_front(np, x, y, dx, 0.5 * dx)
            rec["t"].append(float(solver.t))
            rec["dt"].append(float(solver.dt))
            rec["front"].append(fr)
            rec["front_raw"].append(raw)
            rec["wall"].append(c0)
            rec["cpu"].append(p0)

    app = Run(fname=f"dam_break_2d_{args.scheme}_n{args.n}", output_dir=work)
    t_run0, p_run0 = time.perf_counter(), time.process_time()
    error = None
    try:
        app.run(["--scheme", args.scheme, "--dx", repr(dx), "--tf", repr(args.t_end), "--disable-output",
                 "-d", work, "-q"])
    except Exception as e:
        error = f"{type(e).__name__}: {e}"
        print(f"[pysph] run stopped: {error}", flush=True)
    t_run1 = time.perf_counter()
    maxrss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    fluid = next(pa for pa in app.particles if pa.name == "fluid")
    wall_pa = next(pa for pa in app.particles if pa.name == "boundary")
    n_fluid = int(fluid.get_number_of_particles())
    n_total = n_fluid + int(wall_pa.get_number_of_particles())
    a_eff = (args.n + 1) * dx   # the column's n + 1 particles across
    t, front = np.array(rec["t"]), np.array(rec["front"])
    step_wall = np.diff(np.array([t_run0] + rec["wall"]))
    steps = len(t)
    med = float(np.median(step_wall))
    loop = loop_total(np, step_wall)
    cpu_loop = loop_total(np, np.diff(np.array([p_run0] + rec["cpu"])))
    T, Z = t * math.sqrt(2 * G / a_eff), front / a_eff
    out = {
        "code": f"PySPH {args.scheme} (pysph {__import__('pysph').__version__})",
        "setup": {"n": args.n, "dim": 2, "a": args.a, "a_effective": a_eff, "dx": dx, "h": db.h, "mass": db.m,
                  "scheme": args.scheme, "t_end": args.t_end, "openmp": get_config().use_openmp},
        "threads": args.threads, "error": error, "workdir": work, "command": " ".join([sys.executable] + sys.argv),
        "fluid_particles": n_fluid, "total_particles": n_total, "steps": steps, "t_final": float(t[-1]),
        "first_step_wall_s": float(step_wall[0]), "median_step_wall_s": med, "loop_wall_s": loop,
        "loop_wall_raw_s": t_run1 - t_run0, "wall_per_sim_s": loop / float(t[-1]),
        "loop_cpu_s": cpu_loop, "cpu_per_sim_s": cpu_loop / float(t[-1]),
        "us_per_particle_step": 1e6 * loop / (steps * n_fluid),
        "us_per_total_particle_step": 1e6 * loop / (steps * n_total),
        "peak_rss_mib": maxrss_kib / 1024.0,
        "errors_unshifted": front_errors(np, T, Z, ref, 0.0),
        "errors_shifted": front_errors(np, T, Z, ref, args.shift),
        "errors_unshifted_rawmax": front_errors(np, T, np.array(rec["front_raw"]) / a_eff, ref, 0.0),
        "series": {"t": rec["t"], "dt": rec["dt"], "front": rec["front"], "front_raw": rec["front_raw"],
                   "step_wall": step_wall.tolist()},
    }
    write_results(out, args.out, "pysph")


if __name__ == "__main__":
    main()
