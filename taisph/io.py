"""Run files (HDF5): what a run did, readable while it is written and after it stops for any reason.

Layout (all SI):
    /                 attrs: format, taisph_version, arch, precision, variant, scene (JSON), status
                      ("running", "complete" or "error"), error (message, if any), created,
                      snapshot_every (s, NaN: no snapshots)
    /steps/<column>   one row per step: step, t, dt, cg_iters, cg_residual, n_unknown, max_speed,
                      L_fallbacks, pair_fallbacks, rebuilds, wall_held (fluid particles the no-penetration
                      constraint held off a wall: in velocity, in the density correction's displacement
                      and in shifting's, each counted), cg_tolerance (the relative residual the pressure solve
                      stopped at), laplacian_solves, laplacian_residual and laplacian_kept_out
                      (Numerics.laplacian "first_order": the deferred correction's solves, its consistent
                      residual over ||b||, the fluid rows it left uncorrected, consistency.KAPPA_MAX; 1, 0
                      and 0 with "shao"),
                      elapsed_neighbour, elapsed_operators, elapsed_pressure, elapsed_step
    /probes/t         s, sample times (one per step), shared by every series below
    /probes/<name>    Pa, one series per pressure probe and per sensor (Eqs. 21-22)
    /wet/<name>       wetness of each pressure probe, sum_j V_j W (1 in the water, ~0.5 on a face, 0 dry)
    /gauges/<name>    m, free-surface elevation at each wave gauge; x of each surge front
    /forces/<name>_<axis>  N (N/m in 2D), force of the fluid on each force gauge's wall particles
    /snapshots/t      s, snapshot times (a snapshot counts once its time is written: it is written last)
    /snapshots/step   step number of each snapshot
    /snapshots/u_max  m/s, the maximum speed that sets the next time step (restart state)
    /snapshots/<f>    particle fields, one row per snapshot, in generation order, gzip-compressed:
                      x (S, N, dim) m, v (S, N, dim) m/s, p (S, N) Pa, rho (S, N) kg/m^3
    /snapshots/kind   the particle kinds (N,), in generation order (they do not change)
    /final/<field>    the particle state at the end, in generation order: x, v, p, rho, kind
    /out/<field>      spray taken out over the open top (taisph.outflow), one row a particle: pid (generation
                      index), step, t (s), x (m), v (m/s) as it left; in snapshots and /final such a particle
                      keeps that x and v, with p = 0 and rho = 0
Datasets are chunked and extendible and the file is flushed every `flush_every` steps, so a run that is killed
keeps everything up to its last flush. Snapshots are full-precision restart points (`--resume`).
"""
from __future__ import annotations

import datetime as _dt
import os
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field

import h5py
import numpy as np

from .version import __version__
from .scene import Scene

FORMAT = "taisph-run-1"
SNAPSHOT_FIELDS = ("x", "v", "p", "rho")
SERIES_GROUPS = ("probes", "wet", "gauges", "forces")
STEP_COLUMNS = {
    "step": np.int64, "t": np.float64, "dt": np.float64, "cg_iters": np.int32, "cg_residual": np.float64,
    "n_unknown": np.int64, "max_speed": np.float64, "L_fallbacks": np.int64, "pair_fallbacks": np.int64,
    "rebuilds": np.int32, "wall_held": np.int64, "particle_held": np.int64, "anchored": np.int32,
    "cut_off": np.int64, "graph_sweeps": np.int32, "cg_restarts": np.int32, "cg_floor": np.float64,
    "cg_tolerance": np.float64, "laplacian_solves": np.int32, "laplacian_residual": np.float64,
    "laplacian_kept_out": np.int64,
    "p_max": np.float64, "out": np.int32, "out_total": np.int64,
    "ghosts": np.int64, "folded": np.int32,
    "elapsed_neighbour": np.float64, "elapsed_operators": np.float64,
    "elapsed_pressure": np.float64, "elapsed_step": np.float64,
}
# Old names of step columns (earlier run files hold these; docs/guide.md): the wall-clock seconds of a
# step's parts were "wall_*", which read like wall particles. Reading maps them to the new names, a resumed old
# file goes on writing into its own datasets, and Run.steps answers to either name.
STEP_COLUMN_ALIASES = {"wall_neighbour": "elapsed_neighbour", "wall_operators": "elapsed_operators",
                       "wall_pressure": "elapsed_pressure", "wall_step": "elapsed_step"}


class StepColumns(dict):
    """Run.steps: the per-step columns by name, the old names of STEP_COLUMN_ALIASES answering too."""

    def __missing__(self, key):
        new = STEP_COLUMN_ALIASES.get(key)
        if new is not None and new in self:
            return self[new]
        raise KeyError(key)

    def __contains__(self, key):
        return dict.__contains__(self, key) or dict.__contains__(self, STEP_COLUMN_ALIASES.get(key, key))

    def get(self, key, default=None):
        return self[key] if key in self else default


def _step_dataset(steps, name: str):
    """The dataset of a step column in a file's /steps group, under its name or its old one; None if neither."""
    if name in steps:
        return steps[name]
    old = [o for o, n in STEP_COLUMN_ALIASES.items() if n == name]
    return steps[old[0]] if old and old[0] in steps else None
CHUNK = 1024


def OUT_FIELDS(dim: int):
    """The /out table's columns: name, dtype, per-row shape."""
    return [("pid", np.int64, ()), ("step", np.int64, ()), ("t", np.float64, ()), ("x", np.float64, (dim,)),
            ("v", np.float64, (dim,))]


class RunWriter:
    def __init__(self, path, scene: Scene, backend: dict, series: dict, *, flush_every: int = 50,
                 kinds=None, float_dtype=np.float64, resume: bool = False, snapshot_every: float | None = None):
        self.path = str(path)
        self.flush_every = int(flush_every)
        self._rows: list[dict] = []
        self._probe_rows: list[np.ndarray] = []
        # the sampled series: group -> names; /probes/t is the sample time of every group
        self.series = {g: list(series.get(g, ())) for g in SERIES_GROUPS}
        self.last_snapshot_step: int | None = None
        self.columns = [("probes", "t")] + [(g, n) for g in SERIES_GROUPS for n in self.series[g]]
        if resume:
            self.f = h5py.File(self.path, "a", libver="latest")
            self.f.attrs["status"] = "running"
            if "error" in self.f.attrs:
                del self.f.attrs["error"]
            if "final" in self.f:
                del self.f["final"]
            if "out" not in self.f:   # a file from before spray was counted
                self._create_out(scene.dim)
            self.f.swmr_mode = True
            return
        self.f = h5py.File(self.path, "w", libver="latest")
        a = self.f.attrs
        a["format"] = FORMAT
        a["taisph_version"] = __version__
        a["arch"] = backend["arch"]
        a["precision"] = backend["precision"]
        a["variant"] = scene.numerics.kernel_gradient   # the paper's ISPH variant: standard or corrected
        a["scene"] = scene.to_json()
        a["status"] = "running"
        a["snapshot_every"] = np.nan if snapshot_every is None else float(snapshot_every)
        a["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        steps = self.f.create_group("steps")
        for name, dtype in STEP_COLUMNS.items():
            steps.create_dataset(name, shape=(0,), maxshape=(None,), chunks=(CHUNK,), dtype=dtype)
        for group in SERIES_GROUPS:
            self.f.create_group(group)
        for group, name in self.columns:
            self.f[group].create_dataset(name, shape=(0,), maxshape=(None,), chunks=(CHUNK,), dtype=np.float64)
        self._create_out(scene.dim)
        snaps = self.f.create_group("snapshots")
        n, dim = (0 if kinds is None else len(kinds)), scene.dim
        snaps.create_dataset("kind", data=np.zeros(0, np.int8) if kinds is None else np.asarray(kinds, np.int8))
        for name, dtype in (("t", np.float64), ("step", np.int64), ("u_max", np.float64)):
            snaps.create_dataset(name, shape=(0,), maxshape=(None,), chunks=(64,), dtype=dtype)
        for name in SNAPSHOT_FIELDS:
            tail = (max(n, 1), dim) if name in ("x", "v") else (max(n, 1),)
            snaps.create_dataset(name, shape=(0,) + tail, maxshape=(None,) + tail, chunks=(1,) + tail,
                                 dtype=float_dtype, compression="gzip", compression_opts=4, shuffle=True)
        self.f.swmr_mode = True

    def _create_out(self, dim: int):
        g = self.f.create_group("out")
        for name, dtype, tail in OUT_FIELDS(dim):
            g.create_dataset(name, shape=(0,) + tail, maxshape=(None,) + tail, chunks=(64,) + tail, dtype=dtype)

    def add_out(self, rows: dict):
        """Append the particles taken out as spray this step (pid, step, t, x, v arrays of one length)."""
        g = self.f["out"]
        k = len(rows["pid"])
        for name in g:
            ds = g[name]
            n0 = ds.shape[0]
            ds.resize((n0 + k,) + ds.shape[1:])
            ds[n0:] = rows[name]

    def add_snapshot(self, t: float, step: int, u_max: float, fields: dict):
        """Append a snapshot (fields in generation order). Everything of the step is flushed first; the time
        is written last, so a run killed mid-write leaves the earlier snapshots complete."""
        self.flush()
        g = self.f["snapshots"]
        k = g["t"].shape[0]
        for name in SNAPSHOT_FIELDS:
            ds = g[name]
            ds.resize((k + 1,) + ds.shape[1:])
            ds[k] = fields[name]
        for name, value in (("step", step), ("u_max", u_max)):
            g[name].resize((k + 1,))
            g[name][k] = value
        self.f.flush()
        g["t"].resize((k + 1,))
        g["t"][k] = t
        self.f.flush()
        self.last_snapshot_step = int(step)

    def add_step(self, stats: dict, t_probe: float, values: dict):
        """One step's statistics and samples; `values` maps each group to its values in the order of names."""
        self._rows.append(stats)
        row = [[t_probe]] + [np.asarray(values[g], np.float64).reshape(-1) for g in SERIES_GROUPS if self.series[g]]
        self._probe_rows.append(np.concatenate(row))
        if len(self._rows) >= self.flush_every:
            self.flush()

    def flush(self):
        if self._rows:
            k = len(self._rows)
            for name in STEP_COLUMNS:
                ds = _step_dataset(self.f["steps"], name)
                if ds is None:  # a file from an earlier version resumed: its columns only
                    continue
                n0 = ds.shape[0]
                ds.resize((n0 + k,))
                ds[n0:] = [row[name] for row in self._rows]
            block = np.array(self._probe_rows)
            for c, (group, name) in enumerate(self.columns):
                ds = self.f[group][name]
                n0 = ds.shape[0]
                ds.resize((n0 + k,))
                ds[n0:] = block[:, c]
            self._rows, self._probe_rows = [], []
        self.f.flush()

    def close(self, *, final: dict | None = None, error: BaseException | None = None):
        if not self.f.id.valid:
            return
        self.flush()
        self.f.close()
        # Attributes and new groups cannot be added in SWMR mode: reopen to finish the file.
        with h5py.File(self.path, "a", libver="latest") as f:
            if final is not None:
                g = f.create_group("final")
                for name, arr in final.items():
                    g.create_dataset(name, data=arr, compression="gzip", shuffle=True)
            f.attrs["status"] = "error" if error is not None else "complete"
            if error is not None:
                f.attrs["error"] = f"{type(error).__name__}: {error}"


@dataclass
class Run:
    """A run file read back: attributes, the scene, per-step statistics and probe series as numpy arrays.
    Snapshots are read one at a time with `read_snapshot` (a run's snapshots can be larger than memory)."""

    attrs: dict
    scene: Scene
    steps: dict = field(default_factory=dict)
    probes: dict = field(default_factory=dict)
    gauges: dict = field(default_factory=dict)
    wet: dict = field(default_factory=dict)
    forces: dict = field(default_factory=dict)
    final: dict = field(default_factory=dict)
    snapshot_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    snapshot_step: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    path: str = ""
    out: dict = field(default_factory=dict)  # spray taken out: pid, step, t, x, v (empty arrays if none)

    @property
    def t(self) -> np.ndarray:
        return self.probes["t"]

    def snapshot(self, index: int | None = None, *, time: float | None = None) -> dict:
        return read_snapshot(self.path, index, time=time)


def _open(path):
    try:
        f = h5py.File(path, "r", libver="latest", swmr=True)
    except (OSError, FileNotFoundError) as e:
        raise ValueError(f"{path} is not a readable HDF5 run file ({e})") from None
    if f.attrs.get("format") != FORMAT:
        fmt = f.attrs.get("format")
        f.close()
        raise ValueError(f"{path} is not a taisph run file (format attribute {fmt!r}, expected {FORMAT!r})")
    return f


def _series(group, names=None) -> dict:
    """Datasets of a group cut to their common length (a run killed mid-flush can leave them uneven)."""
    names = list(group) if names is None else names
    arrays = {k: group[k][()] for k in names}
    n = min((len(a) for a in arrays.values()), default=0)
    return {k: a[:n] for k, a in arrays.items()}


def _snapshot_count(g) -> int:
    return min([g["t"].shape[0], g["step"].shape[0], g["u_max"].shape[0]]
               + [g[name].shape[0] for name in SNAPSHOT_FIELDS])


def read_run(path) -> Run:
    """Read a run file (also one still being written, through SWMR). Raises ValueError for a file that is not
    a taisph run file, or one that is damaged (truncated, a group missing, a scene that does not parse)."""
    with _damage(path):
        return _read_run(path)


@contextmanager
def _damage(path):
    """Turn what a damaged file raises while it is read (HDF5's OSError or RuntimeError, a missing group's
    KeyError) into a ValueError that names the file and says what to do."""
    try:
        yield
    except (OSError, KeyError, TypeError, RuntimeError) as err:
        raise ValueError(f"{path} is a damaged taisph run file ({type(err).__name__}: {err}): it was truncated "
                         f"or altered after writing; a run killed while writing stays readable, so copy it "
                         f"again or rerun") from err


def _read_run(path) -> Run:
    f = _open(path)
    with f:
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        try:
            scene = Scene.from_json(attrs["scene"], check_lattice=False)
        except ValueError as e:
            raise ValueError(f"{path}: its scene does not parse ({e})") from e
        problem = scene.lattice_problem()
        if problem:  # written before Scene refused such tanks: readable, but say what it ran
            warnings.warn(f"{path}: {problem} (this run was made with that gap; rerun it with a whole-dx tank)",
                          UserWarning, stacklevel=3)
        steps = StepColumns({STEP_COLUMN_ALIASES.get(k, k): a for k, a in _series(f["steps"]).items()})
        probes = _series(f["probes"])
        gauges = _series(f["gauges"]) if "gauges" in f else {}
        wet = _series(f["wet"]) if "wet" in f else {}
        forces = _series(f["forces"]) if "forces" in f else {}
        final = {k: f["final"][k][()] for k in f["final"]} if "final" in f else {}
        out = _out_table(f, scene.dim)
        snap_t, snap_step = np.zeros(0), np.zeros(0, np.int64)
        if "snapshots" in f:
            g = f["snapshots"]
            k = _snapshot_count(g)
            snap_t, snap_step = g["t"][:k], g["step"][:k]
    return Run(attrs=attrs, scene=scene, steps=steps, probes=probes, gauges=gauges, wet=wet, forces=forces,
               final=final,
               snapshot_t=snap_t, snapshot_step=snap_step, path=str(path), out=out)


def _out_table(f, dim: int) -> dict:
    """The /out table (all columns cut to their common length), or empty columns for a file without one."""
    if "out" not in f:
        return {name: np.zeros((0,) + tail, dtype) for name, dtype, tail in OUT_FIELDS(dim)}
    g = f["out"]
    n = min(g[name].shape[0] for name in g)
    return {name: g[name][:n] for name in g}


def read_snapshot(path, index: int | None = None, *, time: float | None = None) -> dict:
    """One particle snapshot: t, step, u_max and x, v, p, rho, kind (generation order). `index` counts from 0
    (negative from the end; default the last); `time` picks the snapshot nearest that time."""
    with _damage(path):
        return _read_snapshot(path, index, time)


def _read_snapshot(path, index, time) -> dict:
    f = _open(path)
    with f:
        if "snapshots" not in f or _snapshot_count(f["snapshots"]) == 0:
            raise ValueError(f"{path} holds no particle snapshots (run with a snapshot interval)")
        g = f["snapshots"]
        k = _snapshot_count(g)
        times = g["t"][:k]
        if time is not None:
            if index is not None:
                raise ValueError("give a snapshot index or a time, not both")
            if not (times[0] - 1e-9 <= time <= times[-1] + 1e-9):
                raise ValueError(f"time {time} s is outside the snapshots' span {times[0]:g}-{times[-1]:g} s "
                                 f"of {path}")
            index = int(np.argmin(np.abs(times - time)))
        index = -1 if index is None else int(index)
        if not -k <= index < k:
            raise ValueError(f"snapshot index {index} is out of range: {path} holds {k} snapshots")
        index %= k
        out = {name: g[name][index] for name in SNAPSHOT_FIELDS}
        out.update(t=float(times[index]), step=int(g["step"][index]), u_max=float(g["u_max"][index]),
                   kind=g["kind"][()], index=index)
    return out


def prepare_resume(path) -> tuple[Scene, dict, dict]:
    """Cut a run file back to its last complete snapshot so that a run can continue from it in place.
    Returns the scene, the snapshot (as read_snapshot) and the file's attributes."""
    run = read_run(path)
    if len(run.snapshot_t) == 0:
        raise ValueError(f"{path} has no checkpoint to resume from: it was written without snapshots")
    snap = read_snapshot(path, -1)
    # A run killed while writing leaves the file marked as open for SWMR writing, and HDF5 then refuses to open
    # it for writing again (h5clear would clear the mark). Readers can open it, so copy what it holds up to the
    # checkpoint into a fresh file beside it and swap that in.
    tmp = f"{path}.resume-tmp"
    try:
        _copy_to_checkpoint(path, tmp, run, snap)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    os.replace(tmp, path)
    keep = run.out["step"] <= snap["step"]   # taken out at the start of steps up to the checkpoint's
    snap["out"] = {name: col[keep] for name, col in run.out.items()}
    return run.scene, snap, run.attrs


def _copy_to_checkpoint(path, tmp, run, snap):
    with _open(path) as src, h5py.File(tmp, "w", libver="latest") as dst:
        for k, v in src.attrs.items():
            dst.attrs[k] = v
        for name in src:
            if name != "final":
                src.copy(src[name], dst, name=name)
        keep = int(np.count_nonzero(dst["steps"]["step"][: len(run.steps["step"])] <= snap["step"]))
        if keep != snap["step"]:
            raise ValueError(f"{path} is damaged: its step series has {keep} rows up to the checkpoint at step "
                             f"{snap['step']}")
        for group in ("steps",) + SERIES_GROUPS:
            for ds in dst[group].values():
                if ds.shape[0] < keep:
                    raise ValueError(f"{path} is damaged: {ds.name} has {ds.shape[0]} rows, fewer than the "
                                     f"{keep} steps up to its last checkpoint")
                ds.resize((keep,))
        if "out" in dst:
            g = dst["out"]
            rows = int(np.count_nonzero(g["step"][: min(g[name].shape[0] for name in g)] <= snap["step"]))
            for ds in g.values():
                ds.resize((rows,) + ds.shape[1:])
        g = dst["snapshots"]
        for name in ("t", "step", "u_max") + SNAPSHOT_FIELDS:
            g[name].resize((snap["index"] + 1,) + g[name].shape[1:])
