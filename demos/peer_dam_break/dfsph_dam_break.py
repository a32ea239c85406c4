#!/usr/bin/env python3
"""3D dam break with SPlisHSPlasH's DFSPH (pysplishsplash 2.19), headless, for comparison with taisph.

Column a x 2a x a (x along the tank, y up, z across) of n x 2n x n particles (spacing 2r = a/n), tank 4a long,
3a high, a wide; volume-map boundaries (Bender et al. 2019). Because DFSPH with volume maps blows up when fluid
starts closer than ~3 radii to a wall, the walls touching the column (back wall, bed, both side walls) are moved
out by --gap radii (default 3) from the column's faces, so particle centres start 4 r from those walls as in the
shipped DamBreakModel.json; the far wall and lid keep their distance from the column (4a, 3a). CFL caps of the
shipped scene (max 5 ms, min 0.1 ms, start 5 ms at r = 0.025 m) are scaled by r / 0.025.

Surge front: the rule of taisph's SurgeFront gauge: fluid with centre within 2 spacings of the bed, histogram of
x (from the back wall) in bins of one spacing, the end of the run of occupied bins connected to the wall (a dry
gap of more than 2 bins ends it), front = largest x in that last bin + r. Also recorded: the plain largest x in
the band (+ r) and the front measured from the column's initial back face (front - gap).

Usage (one thread):
  python dfsph_dam_break.py --n 34 --threads 1 --out dfsph_n34.json [--t-end 0.26]
The script re-executes itself with LD_PRELOAD=libGLdispatch.so.0 (pysplishsplash segfaults without it here) and
sets OMP_NUM_THREADS before importing pysplishsplash.
"""
import argparse
import json
import math
import os
import resource
import sys
import tempfile
import time

from common import G, MM, base_parser, finish, front_errors, loop_total, surge_front, write_results

GLDISPATCH = "/usr/lib/x86_64-linux-gnu/libGLdispatch.so.0"
DATA = os.path.join(os.path.dirname(sys.executable), "data")

def parse():
    p = base_parser(__doc__, 'dfsph.json')
    p.add_argument("--gap", type=float, default=3.0, help="gap between column faces and walls (particle radii)")
    p.add_argument("--workdir", default=None, help="where the scene file and output go (default: a temp dir)")
    return finish(p.parse_args())


def reexec_with_env(threads):
    env = os.environ
    need = GLDISPATCH not in env.get("LD_PRELOAD", "") or env.get("OMP_NUM_THREADS") != str(threads)
    if need and not env.get("_DFSPH_REEXEC"):
        new = dict(env, OMP_NUM_THREADS=str(threads), OPENBLAS_NUM_THREADS=str(threads), _DFSPH_REEXEC="1",
                   LD_PRELOAD=(GLDISPATCH + " " + env.get("LD_PRELOAD", "")).strip())
        os.execve(sys.executable, [sys.executable] + sys.argv, new)


def scene_dict(n, a, gap_r):
    d = a / n                      # spacing
    r = 0.5 * d                    # SPlisHSPlasH particle radius
    g = gap_r * r                  # gap column face -> wall
    s = r / 0.025                  # scale of the shipped dam break's time-step caps
    L, H, W = 4 * a + g, 3 * a + g, a + 2 * g   # tank interior: back wall x=0, bed y=0, sides z=0 and z=W
    # FluidBlock (denseMode 0) puts particles at box.min + 2r + k*2r, k < round(size/2r) - 1: a box of
    # (n_k + 1) spacings holds n_k particles; its first centre is at box.min + 2r = g + r from the wall.
    lo = [g - r, g - r, g - r]
    hi = [lo[0] + (n + 1) * d, lo[1] + (2 * n + 1) * d, lo[2] + (n + 1) * d]
    cell = 4 * r                   # the shipped map: 40 x 30 x 15 cells on 4 x 3 x 1.5 m at r = 0.025 (cell 4r)
    res = [int(math.ceil(L / cell)), int(math.ceil(H / cell)), int(math.ceil(W / cell))]
    conf = {
        "particleRadius": r,
        "numberOfStepsPerRenderUpdate": 1,
        "simulationMethod": 4,             # DFSPH
        "gravitation": [0, -G, 0],
        "timeStepSize": 0.005 * s,
        "cflMethod": 1,
        "cflFactor": 1,
        "cflMaxTimeStepSize": 0.005 * s,
        "cflMinTimeStepSize": 0.0001 * s,
        "particleAttributes": "density;velocity",
        "boundaryHandlingMethod": 2,       # volume maps (Bender 2019)
        "enablePartioExport": False,
        "enableVTKExport": False,
        "enableRigidBodyExport": False,
        "enableRigidBodyVTKExport": False,
        "enableStateExport": False,
        "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.05, "maxIterationsV": 100,
                  "maxErrorV": 0.1, "enableDivergenceSolver": True},
    }
    scene = {
        "Configuration": conf,
        "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 1,
                       "Standard viscosity": {"viscosity": 0.01}}],
        "RigidBodies": [{
            "geometryFile": os.path.join(DATA, "models", "UnitBox.obj"),
            "translation": [L / 2, H / 2, W / 2], "rotationAxis": [1, 0, 0], "rotationAngle": 0,
            "scale": [L, H, W], "color": [0.1, 0.4, 0.6, 1.0], "isDynamic": False, "isWall": True,
            "mapInvert": True, "mapThickness": 0.0, "mapResolution": res}],
        "FluidBlocks": [{"denseMode": 0, "start": lo, "end": hi, "translation": [0, 0, 0], "scale": [1, 1, 1]}],
    }
    info = dict(n=n, a=a, spacing=d, radius=r, gap=g, gap_radii=gap_r, tank_interior=[L, H, W],
                fluid_box=[lo, hi], map_resolution=res, dt_max=0.005 * s, dt_min=0.0001 * s, dt_start=0.005 * s,
                expected_fluid=n * 2 * n * n)
    return scene, info


def main():
    args = parse()
    reexec_with_env(args.threads)
    import numpy as np
    import pysplishsplash as sph

    ref = np.genfromtxt(args.ref, delimiter=",", skip_header=1) if args.ref else np.array(MM)
    scene, info = scene_dict(args.n, args.a, args.gap)
    work = os.path.abspath(args.workdir or tempfile.mkdtemp(prefix="dfsph_"))
    os.makedirs(work, exist_ok=True)
    scene_file = os.path.join(work, f"dam_break_n{args.n}.json")
    with open(scene_file, "w") as f:
        json.dump(scene, f, indent=1)
    d, r, a = info["spacing"], info["radius"], args.a

    base = sph.Exec.SimulatorBase()
    t_init0 = time.perf_counter()
    base.init(sceneFile=scene_file, useCache=False, outputDir=os.path.join(work, "output"), initialPause=False,
              useGui=False, stopAt=args.t_end)
    base.initSimulation()
    t_init1 = time.perf_counter()
    sim = sph.Simulation.getCurrent()
    fluid = sim.getFluidModel(0)
    tm = sph.TimeManager.getCurrent()
    n_fluid = int(fluid.numActiveParticles())
    print(f"[dfsph] n={args.n} r={r:.6g} m, fluid particles {n_fluid} (expected {info['expected_fluid']}), "
          f"threads {os.environ.get('OMP_NUM_THREADS')}, init {t_init1 - t_init0:.2f} s", flush=True)
    pos0 = np.array(fluid.getFieldBuffer("position"), copy=True).reshape(-1, 3)[:n_fluid]
    info["initial_min"] = pos0.min(axis=0).tolist()
    info["initial_max"] = pos0.max(axis=0).tolist()

    rec = {"t": [], "dt": [], "front": [], "front_raw": [], "wall": [], "cpu": [], "iters": []}
    cb_time = [0.0]
    state = {"last_print": time.perf_counter()}
    ts = sim.getTimeStep()

    def callback():
        c0, p0 = time.perf_counter(), time.process_time()
        p = np.asarray(fluid.getFieldBuffer("position")).reshape(-1, 3)[:n_fluid]
        fr, raw = surge_front(np, p[:, 0], p[:, 1], d, r)
        rec["t"].append(float(tm.getTime()))
        rec["dt"].append(float(tm.getTimeStepSize()))
        rec["front"].append(fr)
        rec["front_raw"].append(raw)
        try:
            rec["iters"].append(int(ts.getValueInt(sph.TimeStepDFSPH.SOLVER_ITERATIONS)))
        except Exception:
            pass
        if not np.all(np.isfinite(p[::97])):
            raise RuntimeError("non-finite positions")
        rec["wall"].append(c0)
        rec["cpu"].append(p0)
        c1 = time.perf_counter()
        cb_time[0] += c1 - c0
        if c1 - state["last_print"] > 30:
            state["last_print"] = c1
            print(f"[dfsph] t={rec['t'][-1]:.4f} step {len(rec['t'])} front {fr:.4f} wall {c1 - t_run0:.0f} s",
                  flush=True)

    base.setTimeStepCB(callback)
    t_run0, p_run0 = time.perf_counter(), time.process_time()
    error = None
    try:
        base.runSimulation()
    except Exception as e:
        error = f"{type(e).__name__}: {e}"
        print(f"[dfsph] run stopped: {error}", flush=True)
    t_run1 = time.perf_counter()
    try:
        base.cleanup()
    except Exception:
        pass
    maxrss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    t = np.array(rec["t"])
    front = np.array(rec["front"])
    marks = np.array([t_run0] + rec["wall"])
    step_wall = np.diff(marks)       # callback c0 to next c0: step + previous callback
    steps = len(t)
    med = float(np.median(step_wall))
    loop = loop_total(np, step_wall)   # the first step carries the boundary (volume-map) set-up
    cpu_loop = loop_total(np, np.diff(np.array([p_run0] + rec["cpu"])))
    TS = math.sqrt(2 * G / a)
    T, Z = t * TS, front / a
    out = {
        "code": "SPlisHSPlasH DFSPH (pysplishsplash 2.19.0)", "setup": info, "threads": args.threads, "error": error,
        "scene_file": scene_file, "command": " ".join([sys.executable] + sys.argv),
        "fluid_particles": n_fluid, "total_particles": n_fluid, "steps": steps, "t_final": float(t[-1]),
        "init_wall_s": t_init1 - t_init0, "first_step_wall_s": float(step_wall[0]),
        "median_step_wall_s": med, "loop_wall_s": loop, "loop_wall_raw_s": t_run1 - t_run0,
        "callback_wall_s": cb_time[0],
        "wall_per_sim_s": loop / float(t[-1]),
        "loop_cpu_s": cpu_loop, "cpu_per_sim_s": cpu_loop / float(t[-1]),
        "us_per_particle_step": 1e6 * loop / (steps * n_fluid),
        "peak_rss_mib": maxrss_kib / 1024.0,
        "errors_unshifted": front_errors(np, T, Z, ref, 0.0),
        "errors_shifted": front_errors(np, T, Z, ref, args.shift),
        "errors_unshifted_from_column_face": front_errors(np, T, (front - info["gap"]) / a, ref, 0.0),
        "errors_shifted_from_column_face": front_errors(np, T, (front - info["gap"]) / a, ref, args.shift),
        "errors_unshifted_rawmax": front_errors(np, T, np.array(rec["front_raw"]) / a, ref, 0.0),
        "series": {"t": rec["t"], "dt": rec["dt"], "front": rec["front"], "front_raw": rec["front_raw"],
                   "iters": rec["iters"], "step_wall": step_wall.tolist()},
    }
    write_results(out, args.out, "dfsph")


if __name__ == "__main__":
    main()
