"""The worker of tests/unit/test_fuzz_guards.py: runs the guard fuzz at one (threads, precision) in a process of its own.

    python tests/unit/fuzz_guards_worker.py --threads 1 --precision f64 [--examples 6] [--steps 20] [--shrink]
    python tests/unit/fuzz_guards_worker.py --threads 2 --precision f32 --replay "Spec(...)"   # one example again

Taichi is initialised once per process (taisph.backend), so each combination of CPU threads and floating-point
precision needs its own. Exit status 0: every example either ran all its steps with finite, bounded values or
stopped with a named taisph.errors.SimulationError; 1: at least one did not, each falsifying example printed
(its cell geometry and the scene as JSON, which Scene.from_json reads back); 2: bad arguments.
See tests/unit/test_fuzz_guards.py for what is asserted and why.

Speed. Taichi compiles a kernel for the field shapes and the constants it sees, and keys its offline cache
(TAISPH_KERNEL_CACHE) by them and by the order the fields were made in. So every scene here has the same tank,
the same Numerics (but for isolated_water, which no kernel sees) and the same number of particles, whatever its
geometry: the tank (1.6 m x 1.0 m, 220 particles) is a 0.8 m test chamber, a solid divider 0.3 m thick and a
0.5 m ballast compartment whose solid ballast makes up the particle count; and each example starts a fresh
Taichi program (ti.reset), so that its fields are made in the same order as the first example's and every
kernel after the first example's comes from the cache
(measured on two busy cores: 5-7 s an example, against 11-16 s for one that compiles its kernels; the rest is
Taichi turning each kernel's Python into IR, which no cache skips). The cache key holds the thread count and
the precision, so each of the four workers compiles once.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import sys
import time
import traceback
import warnings
from dataclasses import dataclass

import numpy as np
from hypothesis import HealthCheck, Phase, assume, given, note, settings, strategies as st

DX = 0.1
CELL = DX
CHAMBER = 8      # cells across the test chamber, x in [0, 0.8] m
HEIGHT = 10      # cells up the tank, y in [0, 1.0] m
DIVIDER = 3      # cells: a solid wall over the whole height, x in [0.8, 1.1] m, as thick as the tank's walls
#                  (2h = 2.6 cells: the chamber's water does not see the ballast compartment's air through it)
BALLAST = 5      # cells across the ballast compartment, x in [1.1, 1.6] m
OWN = 64         # fluid + solid cells of every scene in the chamber plus the ballast: the particle count is fixed
TANK_W = CHAMBER + DIVIDER + BALLAST
STEPS = 20       # steps of a run (dt about 8.6 ms at dx = 0.1 m: about 0.17 s)
# Numerics.pressure_bound's default, doubled: the solver's own cap also counts the predictor's fastest particle,
# which this side does not see (Simulation.pressure_cap); garbage is 1e8-1e17 Pa, far beyond either
BOUND_FACTOR = 2000.0
FLUID_PAD = 1e-9  # m, added to each water block's upper corner (see scene_of)


def _note(text: str):
    """hypothesis.note inside a test (printed with a falsifying example); nothing in --replay."""
    try:
        note(text)
    except Exception:   # noqa: BLE001: outside a Hypothesis test
        pass


def m(cells) -> float:
    """Cells of the 0.1 m lattice in metres, rounded so that 3 cells is 0.3 and not 0.30000000000000004."""
    return round(cells * CELL, 10)


@dataclass(frozen=True)
class Spec:
    """A scene in cells: boxes (x0, y0, x1, y1) of water and of solid in the chamber, and how cut-off water is
    treated. `family` names the kind of scene it was drawn as."""

    family: str
    water: tuple
    solids: tuple
    isolated_water: str

    def own_cells(self) -> int:
        return sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in self.water + self.solids)


def ballast(need: int) -> tuple:
    """Solid boxes in the ballast compartment holding `need` cells: full rows from its bed, then a part row."""
    x0 = CHAMBER + DIVIDER
    rows, rest = divmod(need, BALLAST)
    out = []
    if rows:
        out.append((x0, 0, x0 + BALLAST, rows))
    if rest:
        out.append((x0, rows, x0 + rest, rows + 1))
    return tuple(out)


def scene_of(spec: Spec):
    """The scene of `spec`: its boxes in the chamber, the divider, the ballast, three probes and a bed sensor."""
    from taisph import FluidBlock, Numerics, PressureProbe, Scene, Sensor, SolidBox, Tank

    need = OWN - spec.own_cells()
    if not 0 <= need <= BALLAST * HEIGHT:
        raise ValueError(f"{spec.own_cells()} cells in the chamber: the ballast cannot make up {OWN}")
    divider = ((CHAMBER, 0, CHAMBER + DIVIDER, HEIGHT),)
    box = lambda cls, b, pad=0.0: cls((m(b[0]), m(b[1])), (m(b[2]) + pad, m(b[3]) + pad))  # noqa: E731
    top = max(b[3] for b in spec.water)   # the main water's surface (or the top of the highest water)
    mid = m(CHAMBER / 2)
    return Scene(
        name=f"fuzz_{spec.family}", dim=2, dx=DX, tank=Tank((0.0, 0.0), (m(TANK_W), m(HEIGHT))),
        # FLUID_PAD: Scene refuses a block thinner than 2 dx with no tolerance, and 0.6 - 0.4 is
        # 0.19999999999999996 (a 2-cell block from y = 0.4 m was refused); the pad adds no lattice site
        fluid=tuple(box(FluidBlock, b, FLUID_PAD) for b in spec.water),
        solids=tuple(box(SolidBox, b) for b in spec.solids + divider + ballast(need)),
        probes=(PressureProbe("bed", (mid, 0.0)), PressureProbe("surface", (mid, m(spec.water[0][3]))),
                PressureProbe("high", (mid, m(min(top + 1, HEIGHT))))),
        sensors=(Sensor("bed_sensor", (mid, 0.0), normal="+z"),),
        # max_neighbours: the pair lists' sizes from the particle count alone (pair_room counts the pairs at
        # t = 0, which differ with the geometry and would give each scene kernels of its own)
        numerics=Numerics(isolated_water=spec.isolated_water, max_neighbours=60),
        t_end=1.0)


# -- the families of scenes (cells; the chamber is x in [0, CHAMBER), y in [0, HEIGHT)) ----------------------
# Hypothesis tries the simplest example first (each integer at its lower end, each sampled_from at its first
# entry): the draws are ordered so that it is the hardest scene of its family (a sealing lid, cut-off water
# anchored, a blob hanging from the lid, the tallest column), so that even one example a family tries it.
iso = st.sampled_from(["anchor", "error"])


def down(hi, lo):
    """An integer in [lo, hi], the simplest being hi."""
    return st.integers(0, hi - lo).map(lambda k: hi - k)


@st.composite
def lid(draw):
    """Water across the chamber under a lid: touching the water's top or one cell above it (an air gap under the
    lid). A lid at least 2h = 2.6 cells thick seals the water (no air within the kernel's reach: no free
    surface, no p = 0 particle, a singular pressure system); a thinner one leaves the air above it within
    reach of the water's top row, which then counts as free surface."""
    thick = draw(st.sampled_from([True, False]))
    d = draw(st.integers(2, 5 if thick else 7))
    gap = draw(st.sampled_from([0, 0, 1]))
    room = min(HEIGHT - d - gap, OWN // CHAMBER - d)
    t = draw(st.integers(3, room) if thick else st.integers(1, min(2, room)))
    return Spec("lid", ((0, 0, CHAMBER, d),), ((0, d + gap, CHAMBER, d + gap + t),), draw(iso))


@st.composite
def partial_lid(draw):
    """A lid on part of the water's top, thin or sealing: closed beneath it, a free surface beside it (at the
    simplest, one cell of open surface beside a sealing lid)."""
    d = draw(st.integers(2, 7))
    width = draw(down(CHAMBER - 1, 1))
    x0 = draw(st.integers(0, CHAMBER - width))
    gap = draw(st.sampled_from([0, 0, 1]))
    t = draw(down(max(1, min(HEIGHT - d - gap, 4, (OWN - CHAMBER * d) // width)), 1))
    return Spec("partial_lid", ((0, 0, CHAMBER, d),), ((x0, d + gap, x0 + width, d + gap + t),), draw(iso))


@st.composite
def droplet(draw):
    """A blob of water in the air above the main water: in a box closed by a lid (sealing or thin), hanging
    from it or anywhere below it, or under the open top."""
    lid_t = draw(st.sampled_from([3, 1, 0]))
    ceiling = HEIGHT - lid_t
    bw, bh = draw(st.integers(2, 4)), draw(st.integers(2, 3))
    d = draw(st.integers(2, min(4, ceiling - bh - 1)))
    bx = draw(st.integers(0, CHAMBER - bw))
    by = draw(down(ceiling - bh, d + 1))
    solids = ((0, ceiling, CHAMBER, HEIGHT),) if lid_t else ()
    return Spec("droplet", ((0, 0, CHAMBER, d), (bx, by, bx + bw, by + bh)), solids, draw(iso))


@st.composite
def column(draw):
    """A tall narrow column that collapses and breaks up, on the bed or on a shallow pool."""
    d = draw(st.sampled_from([0, 2, 3]))
    w = draw(st.integers(2, 3))
    hc = draw(down(HEIGHT - d, 7))
    x0 = draw(st.integers(0, CHAMBER - w))
    water = ((0, 0, CHAMBER, d),) if d else ()
    return Spec("column", water + ((x0, d, x0 + w, d + hc),), (), draw(iso))


@st.composite
def ledge(draw):
    """Water on a ledge out from a side wall (the tank's, or the divider's), spilling off its free end, over a
    pool that may touch the ledge's underside."""
    length, thick = draw(st.integers(2, 5)), draw(st.integers(1, 2))
    y0 = draw(down(6, 3))
    wl = draw(down(length, 2))
    wh = draw(st.integers(2, min(3, HEIGHT - y0 - thick)))
    d = min(draw(st.sampled_from([2, 3, y0])), y0)
    left = draw(st.booleans())
    lx0 = 0 if left else CHAMBER - length
    wx0 = lx0 if left else CHAMBER - wl
    water = ((0, 0, CHAMBER, d), (wx0, y0 + thick, wx0 + wl, y0 + thick + wh))
    return Spec("ledge", water, ((lx0, y0, lx0 + length, y0 + thick),), draw(iso))


FAMILIES = {"lid": lid, "partial_lid": partial_lid, "droplet": droplet, "column": column, "ledge": ledge}


# -- the property --------------------------------------------------------------------------------------------
class Fuzz:
    def __init__(self, threads: int, fp64: bool, steps: int):
        self.threads, self.fp64, self.steps = threads, fp64, steps
        self.n_particles = None
        self.failures: list[str] = []
        self.outcomes: dict[str, int] = {}

    def fresh_taichi(self):
        """A new Taichi program for each example, made like the process's first (see the module docstring)."""
        import taisph
        import taisph.backend

        taisph.backend.reset()   # taisph.init refuses a second init: end the first runtime
        with contextlib.redirect_stdout(io.StringIO()):   # ti.init's "[Taichi] Starting on arch=x64" each time
            return taisph.init(arch="cpu", fp64=self.fp64, threads=self.threads, quiet=True)

    def check(self, spec: Spec):
        """Assert the property for one scene; raises AssertionError (with the step's state) when it fails."""
        from taisph.errors import SimulationError
        from taisph.geometry import build_particles
        from taisph.simulation import Simulation

        sc = scene_of(spec)   # the strategies draw valid scenes only: a ValueError here is a failure too
        _note(f"scene: {sc.to_json()}")
        n = build_particles(sc).n
        if self.n_particles is None:
            self.n_particles = n
        assert n == self.n_particles, f"harness: {n} particles, not the fixed {self.n_particles} (ballast wrong)"
        self.fresh_taichi()
        rho0, g = sc.material.rho0, sc.material.g
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # probes dry at the start say so
            sim = Simulation(sc)
            Z = float(sim.grid.hi[-1] - sim.grid.lo[-1])   # the domain's height, as the solver's own bound
            u_max = max_p = 0.0
            n_probes = len(sc.probes)
            for _ in range(self.steps):
                before_step, before_t = sim.step_count, sim.t
                try:
                    stats = sim.step()
                except SimulationError as e:
                    assert isinstance(e.step, int) and e.step == before_step + 1, \
                        f"{type(e).__name__} names step {e.step!r}, in step {before_step + 1}: {e}"
                    assert isinstance(e.time, float) and math.isfinite(e.time) and \
                        before_t - 1e-12 <= e.time <= before_t + 1.0, \
                        f"{type(e).__name__} names time {e.time!r}, the step began at t = {before_t}: {e}"
                    self.outcomes[type(e).__name__] = self.outcomes.get(type(e).__name__, 0) + 1
                    _note(f"stopped: {type(e).__name__}: {e}")
                    return f"stopped at step {e.step} by {type(e).__name__}"

                k = sim.step_count
                speed = float(stats["max_speed"])
                assert math.isfinite(speed), f"step {k}: max_speed = {speed}"
                u_max = max(u_max, speed)
                bound = BOUND_FACTOR * rho0 * (g * Z + u_max ** 2)
                where = (f"step {k}, t = {sim.t:.5g} s, u_max = {u_max:.4g} m/s, bound {bound:.4g} Pa, "
                         f"CG {stats['cg_iters']} iterations, residual {stats['cg_residual']:.3e}, "
                         f"anchored {stats.get('anchored')}")
                state = sim.state_by_pid()
                p = state["p"]
                max_p = max(max_p, float(np.nanmax(np.abs(p))) if np.isfinite(p).any() else math.inf)
                bad = ~np.isfinite(p) | (np.abs(p) > bound)
                if bad.any():
                    i = int(np.argmax(np.where(np.isfinite(p), np.abs(p), np.inf)))
                    at = np.round(state["x"][i].astype(float), 4).tolist()
                    raise AssertionError(f"{where}: {int(bad.sum())} of {len(p)} pressures non-finite or beyond "
                                         f"the bound, the worst p = {p[i]:.4g} Pa (particle {i}, kind "
                                         f"{int(state['kind'][i])}, at {at}); the run did not stop")
                for name in ("x", "v"):
                    assert np.isfinite(state[name]).all(), f"{where}: non-finite {name} and the run did not stop"
                assert math.isfinite(float(stats["cg_residual"])), f"{where}: non-finite CG residual"
                values = np.asarray(sim.samples["probes"], float)
                wet = np.asarray(sim.samples["wet"], float)
                names = sim.series_names()["probes"]
                for q, (name, v) in enumerate(zip(names, values)):
                    dry = q < n_probes and wet[q] == 0.0   # no fluid within 2h: reads 0 Pa (NaN allowed)
                    if dry and (math.isnan(v) or v == 0.0):
                        continue
                    assert math.isfinite(v) and abs(v) <= bound, \
                        f"{where}: probe {name!r} reads {v!r} Pa (wetness {wet[q] if q < n_probes else '-'})"
        self.outcomes["ran to the end"] = self.outcomes.get("ran to the end", 0) + 1
        return f"ran {self.steps} steps, u_max {u_max:.3g} m/s, max |p| {max_p:.3g} Pa"

    def property(self, family: str, per_family: int, explore: bool, shrink: bool):
        phases = [Phase.explicit, Phase.reuse, Phase.generate] + ([Phase.shrink] if shrink else [])
        cfg = settings(max_examples=per_family, deadline=None, derandomize=not explore, database=None,
                       phases=phases, print_blob=False,
                       suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

        @cfg
        @given(FAMILIES[family]())
        def fuzz_guards(spec):
            assume(0 <= OWN - spec.own_cells() <= BALLAST * HEIGHT)   # the ballast can make up the count
            if shrink:      # let Hypothesis see the failure (it stops at the first and shrinks it)
                self.check(spec)
                return
            t0 = time.perf_counter()
            try:            # record the failure and go on, so that one run reports every falsifying example
                outcome = self.check(spec)
            except Exception as e:   # noqa: BLE001: any other exception is a falsified example
                text = failure_text(e)
                try:
                    scene = scene_of(spec).to_json()
                except Exception as e2:   # noqa: BLE001
                    scene = f"(not built: {type(e2).__name__}: {e2})"
                self.failures.append(f"Falsifying example ({family}): {spec}\n  {text}\n  scene: {scene}")
                print(f"FAIL {spec} ({time.perf_counter() - t0:.1f} s)\n  {text}", flush=True)
            else:
                print(f"ok   {spec}: {outcome} ({time.perf_counter() - t0:.1f} s)", flush=True)

        return fuzz_guards


def failure_text(e: BaseException) -> str:
    """The property's own message for a failed assertion; the whole traceback for any other exception."""
    return f"{type(e).__name__}: {e}" if isinstance(e, AssertionError) else traceback.format_exc()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, required=True)
    ap.add_argument("--precision", choices=("f32", "f64"), required=True)
    ap.add_argument("--examples", type=int, default=6,
                    help="examples in all, shared among the families in turn (the first ones get one more)")
    ap.add_argument("--steps", type=int, default=STEPS)
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--shrink", action="store_true", help="stop at the first failure and let Hypothesis shrink it")
    ap.add_argument("--replay", action="append", default=[], metavar="SPEC",
                    help="check this example only, as a failure prints it: \"Spec(family='lid', water=...)\" "
                         "(repeatable; no Hypothesis)")
    ap.add_argument("--explore", action="store_true", default=bool(os.environ.get("TAISPH_HYPOTHESIS_RANDOM")),
                    help="fresh random examples instead of the fixed (derandomized) ones")
    args = ap.parse_args(argv)
    for key in ("TAISPH_ARCH", "TAISPH_FP64"):   # this worker runs on the CPU at the precision asked for
        os.environ.pop(key, None)
    fuzz = Fuzz(args.threads, args.precision == "f64", args.steps)
    families = args.families.split(",")
    unknown = set(families) - set(FAMILIES)
    if unknown or args.examples < 1 or args.steps < 1:
        ap.error(f"--families from {', '.join(FAMILIES)} (not {sorted(unknown)}); --examples, --steps >= 1")
    print(f"[fuzz] threads {args.threads}, {args.precision}, "
          f"{len(args.replay) if args.replay else args.examples} examples, {args.steps} steps", flush=True)
    if args.replay:
        for text in args.replay:
            spec = eval(text, {"__builtins__": {}, "Spec": Spec})   # noqa: S307: the worker's own repr
            try:
                print(f"ok   {spec}: {fuzz.check(spec)}", flush=True)
            except Exception as e:   # noqa: BLE001
                fuzz.failures.append(f"Falsifying example: {spec}\n  {failure_text(e)}")
                print(f"FAIL {spec}", flush=True)
    try:
        for i, family in enumerate(families if not args.replay else ()):
            count = args.examples // len(families) + (i < args.examples % len(families))
            if count:
                fuzz.property(family, count, args.explore, args.shrink)()
    except Exception:   # --shrink: Hypothesis has printed the falsifying example
        traceback.print_exc()
        return 1
    print(f"[fuzz] {fuzz.n_particles} particles a scene; outcomes: {fuzz.outcomes}", flush=True)
    if fuzz.failures:
        print(f"\n[fuzz] {len(fuzz.failures)} falsifying example(s) at {args.threads} thread(s), {args.precision}:",
              flush=True)
        for f in fuzz.failures:
            print(f, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
