"""Benchmark (not a test): ms per step split into neighbour search, operators and pressure solve, particle-steps
per second, CG iterations, and a CG iteration's time against the time to stream its bytes through memory.

    python -m taisph bench [--json] [--sizes 50000 231000] [--steps 10] [--preconditioner jacobi multilevel]
                           [--profile] [--cg-stop physical relative]

Each case also counts, over one untimed step, the kernel launches and host reads a step makes and those a CG
iteration makes (LaunchCounter): on a GPU they, not the card, bound a step of a few hundred thousand
particles.
"""
from __future__ import annotations

import itertools
import json
import math
import os
import platform
import resource
import statistics
import sys
import time

import numpy as np

from . import scenes
from .backend import ensure_init
from .geometry import build_particles, estimate_particle_count

FLOAT_BYTES = {"f64": 8, "f32": 4}


def memory_copy_bandwidth(mbytes: int = 256, repeats: int = 5) -> float:
    """Bytes per second moved by a large numpy copy (read + write), best of `repeats`."""
    a = np.ones(mbytes * 2 ** 20 // 8)
    b = np.empty_like(a)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t0)
    return 2 * a.nbytes / best


def bench_scene(n_target: int, dim: int = 3, **numerics):
    """A 3D hydrostatic tank (about 1.0 x 0.5 m, 0.8 m deep: whole numbers of dx, which a Scene needs) whose
    particle count with every wall layer made is close to n_target (so that each Numerics.wall_particles times
    the same tank)."""
    def make(dx, **extra):
        n_l, n_w, n_d = (max(k, round(side / dx)) for k, side in ((4, 1.0), (4, 0.5), (8, 0.8)))
        return scenes.hydrostatic(dim=dim, dx=dx, depth=n_d * dx, length=n_l * dx, width=n_w * dx, freeboard=0.1,
                                  **{**numerics, **extra})
    candidates = [0.1 * 0.995 ** k for k in range(700)]
    dx = min(candidates, key=lambda d: abs(estimate_particle_count(make(d)) - n_target))
    n = build_particles(make(dx, wall_particles="all")).n  # the estimate ignores the open top: correct it once
    return make(dx * (n / n_target) ** (1.0 / dim))


def field_bytes(obj) -> int:
    """Bytes of the Taichi fields held directly by `obj` (and by the dict of them it may keep)."""
    import taichi as ti
    from taichi.lang.util import to_numpy_type

    total = 0
    items = list(vars(obj).values())
    items += [v for d in items if isinstance(d, dict) for v in d.values()]
    seen = set()
    for f in items:
        if isinstance(f, ti.Field) and id(f) not in seen:   # a field shared under two names counts once
            seen.add(id(f))
            comps = f.n * f.m if isinstance(f, ti.MatrixField) else 1
            total += int(np.prod(f.shape)) * comps * to_numpy_type(f.dtype)().itemsize
    return total


def memory_breakdown(sim) -> dict:
    """Bytes per particle of every per-particle and per-pair field a Simulation allocates, by owner."""
    parts = dict(particles=field_bytes(sim.particles),
                 candidate_list=0 if sim.candidates is sim.pairs else field_bytes(sim.candidates),
                 pair_list=field_bytes(sim.pairs), pressure_solver=field_bytes(sim.ppe),
                 grid=field_bytes(sim.grid), operators=field_bytes(sim.ops))
    if sim.ppe.preconditioner is not None:
        parts["multilevel"] = field_bytes(sim.ppe.preconditioner)
    per = {k: v / sim.n for k, v in parts.items()}
    per["total"] = sum(per.values())
    return per


def cg_iteration_bytes(n: int, pairs: int, fb: int) -> int:
    """Bytes one CG iteration reads and writes: the SpMV reads per pair the index, the coefficient, the
    neighbour's flag and value; the vector updates stream about a dozen per-particle arrays."""
    per_pair = 4 + fb + 4 + fb
    per_particle = 2 * 4 + 3 * fb + (7 * fb + 4) + 3 * fb
    return pairs * per_pair + n * per_particle


def resident_mb() -> float:
    """The process's resident memory now (MB; Linux /proc, NaN elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except (OSError, ValueError, IndexError):
        return math.nan


class LaunchCounter:
    """Counts, while it is entered, the Taichi kernel launches from Python and the host reads that wait for the
    device: a kernel that returns a value, a field element read from Python (`f[None]`), `to_numpy` and
    `ti.sync`. Those inside `ConjugateGradient._iterate` (the CG's iterations) are counted apart, so that the
    launches and reads per CG iteration can be told from those of the rest of a step. On the CPU each launch
    costs about 75 us (../shared/TAICHI_NOTES.md); on a GPU each read stalls the host until the device is done."""

    def __init__(self, solver):
        self.solver = solver
        self.launches = self.reads = self.cg_launches = self.cg_reads = self.cg_iterations = 0
        self._in_cg = False

    def _count(self, read: bool):
        self.launches += not read
        self.reads += read
        if self._in_cg:
            self.cg_launches += not read
            self.cg_reads += read

    def __enter__(self):
        import taichi as ti
        from taichi.lang.field import ScalarField
        from taichi.lang.kernel_impl import Kernel
        from taichi.lang.matrix import MatrixField

        counter, saved = self, []

        def wrap(owner, name, read):
            original = getattr(owner, name)
            saved.append((owner, name, original))

            def counted(*args, **kwargs):
                if read == "kernel":   # a launch, and a blocking read where it returns a value
                    counter._count(False)
                    if args[0].return_type:
                        counter._count(True)
                else:
                    counter._count(True)
                return original(*args, **kwargs)
            setattr(owner, name, counted)

        wrap(Kernel, "__call__", "kernel")
        for cls in (ScalarField, MatrixField):
            wrap(cls, "__getitem__", "read")
            wrap(cls, "to_numpy", "read")
        wrap(ti, "sync", "read")
        iterate = self.solver._iterate

        def cg_iterate(pairs, rz, rnorm, target, it):
            counter._in_cg = True
            try:
                out = iterate(pairs, rz, rnorm, target, it)
            finally:
                counter._in_cg = False
            counter.cg_iterations += out[2] - it
            return out
        self.solver._iterate = cg_iterate
        self._saved = saved
        return self

    def __exit__(self, *exc):
        for owner, name, original in reversed(self._saved):
            setattr(owner, name, original)
        del self.solver._iterate   # back to the class's method
        return False

    def figures(self, steps: int) -> dict:
        it = max(self.cg_iterations, 1)
        return dict(launches_per_step=self.launches / steps, host_reads_per_step=self.reads / steps,
                    launches_per_cg_iteration=self.cg_launches / it, host_reads_per_cg_iteration=self.cg_reads / it,
                    launches_per_step_outside_cg=(self.launches - self.cg_launches) / steps,
                    host_reads_per_step_outside_cg=(self.reads - self.cg_reads) / steps)


def run_case(n_target: int, steps: int, warmup: int = 2, preconditioner: str = "jacobi",
             neighbour_list: str = "verlet", profile: bool = False, cg_stop: str = "physical",
             wall_particles: str = "reachable") -> dict:
    from .simulation import Simulation

    backend = ensure_init()
    sc = bench_scene(n_target, cg_preconditioner=preconditioner, neighbour_list=neighbour_list, cg_stop=cg_stop,
                     wall_particles=wall_particles)
    rss0 = resident_mb()
    sim = Simulation(sc)
    for _ in range(warmup):  # compile every kernel
        sim.step()
    import taichi as ti
    with LaunchCounter(sim.ppe) as counter:   # one step, counted apart: the counting's own cost stays untimed
        sim.step()
    if profile:
        ti.profiler.clear_kernel_profiler_info()
    rows = [sim.step() for _ in range(steps)]
    if profile:
        ti.sync()
        stdout, sys.stdout = sys.stdout, sys.stderr   # Taichi prints its table on stdout: keep JSON clean
        try:
            print(f"kernel profile over {steps} steps of {sim.n:,} particles ({preconditioner}, {neighbour_list}):")
            ti.profiler.print_kernel_profiler_info("count")
        finally:
            sys.stdout = stdout
    wall = sum(r["elapsed_step"] for r in rows)
    ppe = sim.ppe
    k = 10
    ml = ppe.preconditioner
    for timed in (False, True):   # once untimed: the host loop's kernels compile where the device loop ran
        t0 = time.perf_counter()
        for _ in range(k if timed else 1):
            ppe._matvec_dot(sim.pairs)
            ppe._update(0.0)
            if ml is not None:
                ml.apply(ppe.r, ppe.z)
            ppe._direction(0.0)
        ti.sync()
    t_iter = (time.perf_counter() - t0) / k
    fb = FLOAT_BYTES[backend.precision]
    nbytes = cg_iteration_bytes(sim.n, sim.pairs.n_pairs, fb)
    if ml is not None:  # the multilevel apply reads r, diag, unknown, cell_of and members, writes z
        nbytes += sim.n * (3 * fb + 3 * 4)
    return dict(
        case=f"hydrostatic3d_{sim.n // 1000}k_{preconditioner}_{neighbour_list}_{cg_stop}_{wall_particles}",
        preconditioner=preconditioner, neighbour_list=neighbour_list, cg_stop=cg_stop, n_particles=sim.n,
        n_fluid=sim.data.n_fluid, dx=sc.dx, wall_particles=sc.numerics.wall_particles,
        walls_left_out=sim.data.walls_left_out,
        steps=steps, wall_s=wall, ms_per_step=1e3 * wall / steps,
        ms_neighbour=1e3 * statistics.mean(r["elapsed_neighbour"] for r in rows),
        ms_operators=1e3 * statistics.mean(r["elapsed_operators"] for r in rows),
        ms_pressure=1e3 * statistics.mean(r["elapsed_pressure"] for r in rows),
        ppe_share=sum(r["elapsed_pressure"] for r in rows) / wall,
        cg_iters_mean=statistics.mean(r["cg_iters"] for r in rows),
        density_cg_mean=statistics.mean(r["density_cg"] for r in rows),   # the projection's second solve
        particle_steps_per_s=sim.n * steps / wall,
        pairs_per_particle=sim.pairs.n_pairs / sim.n,
        cg_iter_ms=1e3 * t_iter, cg_iter_bytes=nbytes,
        peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        case_rss_mb=resident_mb() - rss0,   # what this case added to the process (the runtime excluded)
        field_bytes_per_particle=memory_breakdown(sim),
        arch=backend.arch, precision=backend.precision, **counter.figures(1),
        list_builds={"candidates": dict(sim.candidates.builds), "pairs": dict(sim.pairs.builds)},
    )


def main(sizes=(50_000, 231_000), steps: int = 10, as_json: bool = False,
         preconditioners=("jacobi",), neighbour_lists=("verlet",), profile: bool = False,
         cg_stops=("physical",), wall_particles=("reachable",)) -> list[dict]:
    backend = ensure_init()
    bw = memory_copy_bandwidth()
    out = []
    for n, pc, nl, cs, wp in itertools.product(sizes, preconditioners, neighbour_lists, cg_stops, wall_particles):
        r = run_case(int(n), steps, preconditioner=pc, neighbour_list=nl, profile=profile, cg_stop=cs,
                     wall_particles=wp)
        r["copy_bandwidth_gb_s"] = bw / 1e9
        r["cg_iter_vs_stream"] = r["cg_iter_ms"] / 1e3 / (r["cg_iter_bytes"] / bw)
        r["machine"] = f"{platform.machine()} {platform.processor() or ''} {platform.node()}".strip()
        out.append(r)
        fields = r["field_bytes_per_particle"]
        if as_json:
            print(json.dumps(r), flush=True)
        else:
            print(f"{r['case']}: {r['n_particles']:,} particles ({r['n_fluid']:,} fluid, dx = {r['dx']:.4f} m; "
                  f"wall particles {r['wall_particles']}, {r['walls_left_out']:,} wall sites left out), "
                  f"{backend.arch}/{backend.precision}\n"
                  f"  {r['ms_per_step']:.1f} ms/step = neighbour {r['ms_neighbour']:.1f} + operators "
                  f"{r['ms_operators']:.1f} + pressure {r['ms_pressure']:.1f} (PPE share {r['ppe_share']:.0%}, "
                  f"{r['cg_iters_mean']:.0f} CG iterations, {r['density_cg_mean']:.0f} in the density correction)\n"
                  f"  {r['particle_steps_per_s']:.3g} particle-steps/s; {r['pairs_per_particle']:.1f} pairs/particle;"
                  f" peak RSS {r['peak_rss_mb']:.0f} MB ({r['peak_rss_mb'] * 2 ** 20 / r['n_particles'] / 1e3:.2f} kB"
                  f" per particle), this case added {r['case_rss_mb']:.0f} MB "
                  f"({r['case_rss_mb'] * 2 ** 20 / r['n_particles'] / 1e3:.2f} kB per particle)\n"
                  f"  fields {fields['total']:.0f} B per particle: "
                  + ", ".join(f"{k.replace('_', ' ')} {v:.0f}" for k, v in fields.items() if k != "total") + "\n"
                  f"  CG iteration {r['cg_iter_ms']:.2f} ms for {r['cg_iter_bytes'] / 1e6:.1f} MB = "
                  f"{r['cg_iter_vs_stream']:.2f}x the streaming time at {r['copy_bandwidth_gb_s']:.1f} GB/s copy "
                  f"bandwidth\n"
                  f"  kernel launches {r['launches_per_step']:.0f} and host reads {r['host_reads_per_step']:.0f} a step "
                  f"({r['launches_per_step_outside_cg']:.0f} and {r['host_reads_per_step_outside_cg']:.0f} outside "
                  f"CG); a CG iteration {r['launches_per_cg_iteration']:.2f} launches, "
                  f"{r['host_reads_per_cg_iteration']:.2f} host reads\n"
                  f"  list builds (one pass / outgrown rows moved / counted first): "
                  + "; ".join(f"{k} " + "/".join(str(v) for v in b.values()) for k, b in r["list_builds"].items()),
                  flush=True)
    return out


if __name__ == "__main__":
    main(as_json="--json" in sys.argv)
