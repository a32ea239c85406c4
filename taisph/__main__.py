"""Command line: `python -m taisph scenes | presets | methods | run | bench | render | vtk` (see README)."""
from __future__ import annotations

import argparse
import sys

from . import scenes
from .presets import DEFAULT_PRESET, PRESETS


def _run(args):
    from .backend import init

    init(arch=args.arch, fp64={"auto": None, "f64": True, "f32": False}[args.precision])
    from .simulation import Simulation

    if args.resume is not None:
        if args.scene is not None or args.out is not None:
            raise ValueError("--resume RUN.h5 continues that run in place: give no scene name and no --out")
        sim = Simulation.resume(args.resume)
        scene, out = sim.scene, args.resume
        t_end = scene.t_end if args.t_end is None else args.t_end
        print(f"[taisph] resuming {out} at t = {sim.t:.4f} s (step {sim.step_count}), to t = {t_end:g} s",
              file=sys.stderr)
    else:
        if args.scene is None or args.out is None:
            raise ValueError("give a scene name and --out RUN.h5 (or --resume RUN.h5)")
        kw = dict(dim=args.dim, variant=args.variant, preset=args.preset)
        if args.dx is not None:
            kw["dx"] = args.dx
        if args.t_end is not None:
            kw["t_end"] = args.t_end
        scene = scenes.get(args.scene, **kw)
        t_end, out = scene.t_end, args.out
        sim = Simulation(scene)
        print(f"[taisph] {scene.name}: {sim.n:,} particles ({sim.data.n_fluid:,} fluid), dx = {scene.dx:g} m, "
              f"{scene.numerics.kernel_gradient}, preset {scene.numerics.preset}, to t = {scene.t_end:g} s -> {out}",
              file=sys.stderr)
    every = args.snapshot_every
    if every is None and args.resume is None:
        every = scene.t_end / 20
    sim.run(t_end, out=out, progress=not args.quiet, snapshot_every=every, resume=args.resume is not None)
    out_n = sim.out_summary()
    print(f"[taisph] done: t = {sim.t:.4f} s, {sim.step_count} steps; spray out over the open top: {out_n['out']} "
          f"particles ({100 * out_n['out_fraction']:.2g} % of the water) -> {out}", file=sys.stderr)
    return 0


def _scenes(_args):
    for name, (_, text) in scenes.SCENES.items():
        print(f"{name:14s} {text}")
    return 0


def _presets(_args):
    from .presets import describe
    print(describe())
    return 0


def _methods(args):
    if args.departures:
        from .scene import departures_table
        print(departures_table())
    else:
        from .methods import describe
        print(describe())
    return 0


def _bench(args):
    from .backend import init
    from .bench import main

    init(arch=args.arch, fp64={"auto": None, "f64": True, "f32": False}[args.precision], quiet=args.json,
         profile=args.profile)
    main(sizes=args.sizes, steps=args.steps, as_json=args.json, preconditioners=args.preconditioner,
         neighbour_lists=args.neighbour_list, profile=args.profile, cg_stops=args.cg_stop,
         wall_particles=args.wall_particles)
    return 0


def _render(args):
    from .render import RenderBackendError, render_snapshot

    try:
        files = render_snapshot(args.run_file, args.time, args.out, fields=args.field, window_size=args.size)
    except RenderBackendError as e:  # nothing renders off screen here: one line saying what to install
        raise ValueError(str(e)) from None
    for file in files:
        print(file)
    return 0


def _vtk(args):
    from .vtk import export_run

    pvd = export_run(args.run_file, args.out, compress=not args.no_compress)
    print(pvd)
    return 0


def _study(args) -> int:
    from .studies import parse_value, parse_vary, study

    vary = dict(parse_vary(v) for v in args.vary)
    if len(vary) != len(args.vary):
        raise ValueError("a parameter is given to --vary twice: give each once, with all its values")
    fixed = {}
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--set {item!r}: write NAME=VALUE")
        fixed[name.strip()] = parse_value(value.strip())
    for name, value in (("dim", args.dim), ("dx", args.dx), ("t_end", args.t_end)):
        if value is not None:
            fixed[name] = value
    rows = study(args.scene, vary, out=args.out, fixed=fixed, workers=args.workers,
                 threads_per_worker=args.threads_per_worker, scheduler=args.scheduler, progress=not args.quiet,
                 resume=args.resume)
    bad = [r for r in rows if r["status"] != "complete"]
    print(f"{len(rows)} cases, {len(rows) - len(bad)} complete -> {args.out}/study.csv")
    return 1 if bad else 0


def _bench_parser(sub):
    """The `bench` command's arguments: each list of choices is timed in every combination, in one run."""
    b = sub.add_parser("bench", help="time the 3D hydrostatic tank at two sizes")
    b.add_argument("--json", action="store_true", help="one JSON object per case")
    b.add_argument("--sizes", type=int, nargs="+", default=[50_000, 231_000])
    b.add_argument("--steps", type=int, default=10)
    b.add_argument("--preconditioner", nargs="+", choices=("jacobi", "multilevel"), default=["jacobi"],
                   help="CG preconditioners to time, each at every size, in this one run")
    b.add_argument("--neighbour-list", nargs="+", choices=("verlet", "direct"), default=["verlet"],
                   help="neighbour lists to time (Numerics.neighbour_list), each with every size and preconditioner")
    b.add_argument("--cg-stop", nargs="+", choices=("physical", "relative"), default=["physical"],
                   help="CG stop rules to time (Numerics.cg_stop), each with every other choice")
    b.add_argument("--wall-particles", nargs="+", choices=("reachable", "all"), default=["reachable"],
                   help="tank wall sites made (Numerics.wall_particles), each with every other choice, on the same "
                        "tank")
    b.add_argument("--arch", choices=("auto", "cpu", "cuda"), default="auto")
    b.add_argument("--precision", choices=("auto", "f64", "f32"), default="auto")
    b.add_argument("--profile", action="store_true",
                   help="Taichi's kernel profiler over each case's timed steps: a table of time per kernel "
                        "(on stderr with --json); the profiler's timers add a little to every figure")
    b.set_defaults(func=_bench)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m taisph", description="taisph: projection ISPH wave flume")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run a named scene and write a run file")
    r.add_argument("scene", nargs="?", choices=list(scenes.SCENES))
    r.add_argument("--dim", type=int, choices=(2, 3), default=2)
    r.add_argument("--dx", type=float, default=None, help="particle spacing (m)")
    r.add_argument("--t-end", type=float, default=None, help="simulated time (s)")
    r.add_argument("--variant", choices=("standard", "corrected"), default="corrected")
    r.add_argument("--preset", choices=list(PRESETS), default=None,
                   help=f"the named formulation (default: {DEFAULT_PRESET}, every scene's; "
                        "`python -m taisph presets` lists them)")
    r.add_argument("--arch", choices=("auto", "cpu", "cuda"), default="auto")
    r.add_argument("--precision", choices=("auto", "f64", "f32"), default="auto")
    r.add_argument("--out", default=None, help="run file to write (HDF5)")
    r.add_argument("--snapshot-every", type=float, default=None,
                   help="interval (s) of particle snapshots, which are also restart points (default t_end/20)")
    r.add_argument("--resume", default=None, metavar="RUN.h5",
                   help="continue RUN.h5 in place from its last snapshot")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.set_defaults(func=_run)
    s = sub.add_parser("scenes", help="list the named scenes")
    s.set_defaults(func=_scenes)
    pr = sub.add_parser("presets", help="list the named formulations with their citations and settings")
    pr.set_defaults(func=_presets)
    me = sub.add_parser("methods", help="list every registry of method choices with its entries and citations")
    me.add_argument("--departures", action="store_true",
                    help="print the table of the default's departures from the paper (the README's) instead")
    me.set_defaults(func=_methods)
    _bench_parser(sub)
    st = sub.add_parser("study", help="a parameter study on Dask: the scene over the product of --vary lists")
    st.add_argument("scene", choices=list(scenes.SCENES))
    st.add_argument("--vary", action="append", default=[], metavar="NAME=VALUES",
                    help="a parameter and its values, V1,V2,... or START:STOP:STEP (stop included); several "
                         "--vary make the full product")
    st.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a parameter held fixed in every case (any scene keyword or Numerics field)")
    st.add_argument("--dim", type=int, choices=(2, 3), default=None)
    st.add_argument("--dx", type=float, default=None, help="particle spacing (m)")
    st.add_argument("--t-end", type=float, default=None, help="simulated time (s) of every case")
    st.add_argument("--out", required=True, help="the study's directory")
    st.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores / threads)")
    st.add_argument("--threads-per-worker", type=int, default=1, help="CPU threads of each case")
    st.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="a running Dask scheduler (tcp://host:8786) instead of a LocalCluster")
    st.add_argument("--resume", action="store_true", help="continue the study in --out: keep its complete cases, "
                    "resume the others from their last checkpoint")
    st.add_argument("--quiet", action="store_true", help="no progress lines")
    st.set_defaults(func=_study)
    rd = sub.add_parser("render", help="PNG pictures of a run file's snapshot (needs pyvista, off screen)")
    rd.add_argument("run_file", metavar="RUN.h5")
    rd.add_argument("--time", type=float, default=None,
                    help="snapshot time (s), the nearest snapshot is drawn (default the last)")
    rd.add_argument("--field", nargs="+", choices=("pressure", "speed"), default=["pressure", "speed"])
    rd.add_argument("--size", type=int, nargs=2, default=(1200, 800), metavar=("WIDTH", "HEIGHT"),
                    help="picture size in pixels")
    rd.add_argument("--out", required=True, help="directory for the PNG files")
    rd.set_defaults(func=_render)
    vt = sub.add_parser("vtk", help="ParaView files: one .vtp per snapshot and a .pvd collection")
    vt.add_argument("run_file", metavar="RUN.h5")
    vt.add_argument("--out", required=True, help="directory for the .vtp and .pvd files")
    vt.add_argument("--no-compress", action="store_true", help="write the arrays without zlib compression")
    vt.set_defaults(func=_vtk)
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:  # bad input: a clear message, no traceback
        print(f"taisph: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
