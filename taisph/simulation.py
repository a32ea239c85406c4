"""A whole run of a scene: `Simulation` is the stepper (taisph.stepper) with the run loop, progress, snapshots into
a run file (taisph.io) and resume from one."""
from __future__ import annotations

import math
import sys
import time as _time

import numpy as np

from .errors import SimulationError
from .io import RunWriter, prepare_resume
from .stepper import Stepper


class Progress:
    """Simulated time, steps per second, ETA and CG iterations: one refreshing line on a terminal, a plain line
    every `every_s` seconds of wall time otherwise (a log file)."""

    def __init__(self, t_end: float, t0: float = 0.0, *, stream=None, every_s: float = 10.0):
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t_end, self.t0 = t_end, t0
        self.wall0 = _time.perf_counter()
        self.every = 0.25 if self.tty else every_s
        self.last = -math.inf
        self.steps0 = None  # the step before the first update: steps/s counts this run's steps only
        self.shown = False
        self.out, self.out_fraction = 0, 0.0  # spray taken out so far (taisph.outflow)

    def line(self, t: float, step: int, cg: int) -> str:
        el = _time.perf_counter() - self.wall0
        rate = (step - self.steps0) / el if el > 0 else 0.0
        done = t - self.t0
        eta = max(0.0, el * (self.t_end - t) / done) if done > 0 else math.inf
        out = f"  out: {self.out} particles, {100 * self.out_fraction:.2g} % of the water" if self.out else ""
        return (f"[taisph] t = {t:.4f}/{self.t_end:g} s  step {step}  {rate:.2f} steps/s  CG {cg}{out}  "
                f"ETA {eta:.0f} s")

    def update(self, t: float, step: int, cg: int, force: bool = False, out: int = 0, out_fraction: float = 0.0):
        now = _time.perf_counter()
        if self.steps0 is None:
            self.steps0 = step - 1
        self.out, self.out_fraction = out, out_fraction
        if not force and now - self.last < self.every:
            return
        self.last = now
        text = self.line(t, step, cg)
        if self.tty:
            self.stream.write("\r" + text + "\x1b[K")
            self.shown = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self):
        if self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()


class Simulation(Stepper):
    """Stepper plus `run` (the loop, progress and the run file), snapshots and `resume`."""

    # -- a whole run ---------------------------------------------------------------------------------------
    def run(self, t_end: float | None = None, *, out=None, progress: bool = False, max_steps: int | None = None,
            flush_every: int = 50, snapshot_every: float | None = None, resume: bool = False,
            snapshot_times=()):
        """Advance until t >= t_end (default: the scene's). The last step is not shortened to land on t_end:
        a step of another length shifts the pressure of the density-invariant source (~1/dt^2; docs/stability.md).
        With `out`, write a run file;
        it is left valid and marked with the error if the run stops on a SimulationError. `snapshot_every`
        (s) writes particle snapshots, which are also the checkpoints `resume` continues from; `resume=True`
        appends to `out` (after `Simulation.resume`). `snapshot_times` (s) adds snapshots at the first step at or
        after each of those times (dense pictures of one wave without dense snapshots all run long)."""
        t_end = self.scene.t_end if t_end is None else float(t_end)
        if not t_end > self.t:
            raise ValueError(f"t_end={t_end} must be later than the current time {self.t}")
        if resume and snapshot_every is None:
            snapshot_every = self.resumed_snapshot_every
        if snapshot_every is not None and not snapshot_every > 0:
            raise ValueError(f"snapshot_every={snapshot_every} must be a positive interval in seconds or None")
        extra = sorted(float(v) for v in snapshot_times)
        if extra and out is None:
            raise ValueError("snapshot_times needs a run file: give out=PATH")
        if not all(math.isfinite(v) and self.t <= v <= t_end for v in extra):
            raise ValueError(f"snapshot_times must lie within the run, {self.t:g}-{t_end:g} s, got {extra[0]:g}-"
                             f"{extra[-1]:g} s")
        writer = None
        if out is not None:
            writer = RunWriter(out, self.scene, self.backend.as_dict(), self.series_names(),
                               flush_every=flush_every, kinds=self.state_by_pid()["kind"],
                               float_dtype=self.particles._np_float(), resume=resume,
                               snapshot_every=snapshot_every)
        def next_snapshot() -> float:  # the first multiple of the interval, or listed time, after the current time
            later = [v for v in extra if v > self.t * (1 + 1e-12)]
            nxt = later[0] if later else math.inf
            if snapshot_every is None or writer is None:
                return nxt
            return min(nxt, (math.floor(self.t / snapshot_every * (1 + 1e-12)) + 1) * snapshot_every)

        if snapshot_every is not None and writer is not None and not resume:
            self._snapshot(writer)
        snap_next = next_snapshot()
        meter = Progress(t_end, self.t) if progress else None
        try:
            while self.t < t_end * (1 - 1e-12):
                if max_steps is not None and self.step_count >= max_steps:
                    break
                stats = self.step()
                if writer is not None:
                    if self._out_new is not None:
                        writer.add_out(self._out_new)
                    writer.add_step(stats, self.t, self.samples)
                    if self.t >= snap_next * (1 - 1e-12):
                        self._snapshot(writer)
                        snap_next = next_snapshot()
                if meter is not None:
                    meter.update(self.t, self.step_count, stats["cg_iters"], **self.out_summary())
            if meter is not None:
                meter.update(self.t, self.step_count, self.last_stats.get("cg_iters", 0), force=True,
                             **self.out_summary())
        except BaseException as e:
            if writer is not None and self._out_new is not None:
                writer.add_out(self._out_new)   # taken out by the step that stopped: /final shows them out
            if writer is not None:  # a SimulationError leaves the state it stopped in
                writer.close(final=self.state_by_pid() if isinstance(e, SimulationError) else None, error=e)
            raise
        finally:
            if meter is not None:
                meter.close()
        if writer is not None:
            if snapshot_every is not None and writer.last_snapshot_step != self.step_count:
                self._snapshot(writer)
            writer.close(final=self.state_by_pid())
        return self

    def _snapshot(self, writer):
        state = self.state_by_pid()
        writer.add_snapshot(self.t, self.step_count, self._u_max, state)

    @classmethod
    def resume(cls, path) -> "Simulation":
        """A simulation restored from the last snapshot of run file `path`, which is cut back to that snapshot
        (the steps after it are run again). Continue with `sim.run(out=path, resume=True, ...)`."""
        scene, snap, _attrs = prepare_resume(path)
        sim = cls(scene)
        if len(snap["kind"]) != sim.n or not np.array_equal(snap["kind"], sim.state_by_pid()["kind"]):
            raise ValueError(f"{path}: the checkpoint's particles do not match its scene "
                             f"({len(snap['kind'])} stored, {sim.n} generated); was it written by another version?")
        pt = sim.particles
        for name in ("x", "v", "p"):
            pt.set_by_pid(name, snap[name])
        sim.t, sim.step_count, sim._u_max = snap["t"], snap["step"], snap["u_max"]
        out = snap.get("out")
        if out is not None and len(out["pid"]):  # the spray the run had taken out by its checkpoint stays out
            sim._take_out_spray(int(snap["step"]), float(snap["t"]), pids=out["pid"])
            sim.out = {key: np.asarray(out[key]) for key in sim.out}
            sim._out_new = None
        every = float(_attrs.get("snapshot_every", math.nan))
        sim.resumed_snapshot_every = every if math.isfinite(every) else None
        return sim

