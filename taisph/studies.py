"""Parameter studies on Dask (`dask.distributed`): a named scene over the product of some of its parameters, one
simulation per case, each in its own process (a Taichi runtime per case), on the cores of one machine (a
`LocalCluster` started and closed here) or on the workers of a cluster (`scheduler=ADDRESS`).

    python -m taisph study hydrostatic --vary depth=0.4,0.5 --vary courant=0.2,0.25 --dx 0.05 --t-end 1 --out DIR
    taisph.study("plate_impact", {"clearance": [0.0, 0.0375]}, out="DIR", fixed=dict(dim=2, dx=0.05, t_end=8))

Layout of DIR: `study.json` (the study's inputs, written before any compute, then its rows), `cases/<name>.json`
(each case's scene, written before any compute), `cases/<name>.h5` (its run file), `cases/<name>.result.json`
(its row), `study.csv` (one row per case, rewritten as cases finish), `<figure>.png` charts of each figure
against each varied parameter with error bars, and `summary.md`.

A study run again on the same DIR with `resume=True` (`--resume`) keeps the cases whose run file is complete
(or stopped with a named error) and whose scene is unchanged, and resumes the others from their last
checkpoint (snapshots every t_end/20). A case that stops with a named error (taisph.errors) is recorded with
the error and the time it reached, and the study goes on; a case whose process dies (a killed worker) is
retried by Dask (`retries`), from its checkpoint.
"""
from __future__ import annotations

import csv
import inspect
import itertools
import json
import math
import os
import pathlib
import re
import subprocess
import sys
import time
from dataclasses import fields

from . import scenes as _scenes
from .impact import PLATE_FIGURES, figure_unit
from .scene import NUMERICS_ALIASES, Numerics, Scene

# the plate's figures that a study charts against each varied parameter (all of impact.PLATE_FIGURES are in a row)
CHARTED = ("plate_significant", "sensor_impulse", "uplift_significant", "uplift_impulse")
# a row: the case, its varied values, then these (resumed: continued from a checkpoint; kept: finished by an
# earlier study of the same DIR and not run again; wall_s: this run of it), then the scene's figures
COLUMNS = ("case", "status", "error", "t_reached", "t_end", "particles", "steps", "wall_s", "resumed", "kept")
RETRIES = 2   # Dask reruns a case whose process died this many times (from its checkpoint)


UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "ms": 1e-3, "s": 1.0}   # --vary suffixes, to SI (m, s)
_WITH_UNIT = re.compile(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)(mm|cm|ms|m|s)$")


def parse_value(text: str):
    """A --vary value: a number with a unit suffix (UNITS: 25mm, 3.5cm, 1.4s) in SI, an int, a float, else the
    string itself (a preset's or an absorber's name)."""
    m = _WITH_UNIT.match(text)
    if m:
        return round(float(m.group(1)) * UNITS[m.group(2)], 12)
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_vary(text: str) -> tuple[str, list]:
    """`NAME=V1,V2,...` or `NAME=START:STOP:STEP` (STOP included) into (NAME, values)."""
    name, sep, rhs = text.partition("=")
    name, rhs = name.strip(), rhs.strip()
    if not sep or not name or not rhs:
        raise ValueError(f"--vary {text!r}: write NAME=V1,V2,... or NAME=START:STOP:STEP "
                         f"(e.g. clearance=0,0.1,0.2 or clearance=0:0.2:0.05)")
    if ":" in rhs:
        parts = rhs.split(":")
        try:
            start, stop, step = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"--vary {text!r}: a range is START:STOP:STEP, three numbers") from None
        if len(parts) != 3 or not step > 0 or not stop >= start:
            raise ValueError(f"--vary {text!r}: a range START:STOP:STEP needs STEP > 0 and STOP >= START")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        return name, [round(start + k * step, 12) for k in range(n)]
    values = [parse_value(v.strip()) for v in rhs.split(",")]
    if any(v == "" for v in values):
        raise ValueError(f"--vary {text!r}: an empty value in the list")
    if len(set(map(repr, values))) != len(values):
        raise ValueError(f"--vary {text!r}: a value is repeated")
    return name, values


def _own_parameters(scene_name: str) -> set:
    """The scene function's own keywords, less the objects a study cannot vary (numerics, material)."""
    fn = _scenes.SCENES[scene_name][0]
    return {p for p in inspect.signature(fn).parameters if p not in ("numerics_overrides", "numerics", "material")}


def _accepted(scene_name: str) -> set:
    """The keywords scene `scene_name` takes: its own parameters, Numerics' fields and their old names."""
    return _own_parameters(scene_name) | {f.name for f in fields(Numerics)} | set(NUMERICS_ALIASES)


def case_name(params: dict) -> str:
    """A file-safe name from the varied values: clearance0.0375_H0.1."""
    def fmt(v):
        return f"{v:g}" if isinstance(v, float) else str(v)
    name = "_".join(f"{k}{fmt(v)}" for k, v in params.items()) or "case"
    return re.sub(r"[^A-Za-z0-9_.+-]", "-", name)


def plan(scene_name: str, vary: dict, fixed: dict) -> list[dict]:
    """Every case of the study, its scene built (and so checked) before anything runs: a list of dicts with the
    case's name, its varied values and its Scene. An unknown scene or parameter, or a value the scene refuses,
    raises ValueError naming it."""
    if scene_name not in _scenes.SCENES:
        raise ValueError(f"scene {scene_name!r} is not known: choose one of {', '.join(_scenes.SCENES)}")
    if not vary:
        raise ValueError("a study varies at least one parameter: give --vary NAME=V1,V2,...")
    accepted = _accepted(scene_name)
    for name in list(vary) + list(fixed):
        if name not in accepted:
            own = sorted(_own_parameters(scene_name))
            raise ValueError(f"{scene_name} has no parameter {name!r}: it takes {', '.join(own)} and any Numerics "
                             f"field (python -m taisph methods)")
    clash = set(vary) & set(fixed)
    if clash:
        raise ValueError(f"{sorted(clash)} both varied and fixed: give each once")
    names = list(vary)
    out = []
    for combo in itertools.product(*(vary[n] for n in names)):
        params = dict(zip(names, combo))
        try:
            scene = _scenes.get(scene_name, **fixed, **params)
        except (ValueError, TypeError) as e:
            raise ValueError(f"case {case_name(params)} ({params}): {e}") from None
        out.append(dict(name=case_name(params), params=params, scene=scene))
    if len({c["name"] for c in out}) != len(out):
        raise ValueError("two cases have the same name: vary values that differ in their printed form")
    return out


def _status(h5: pathlib.Path) -> str | None:
    """A case's run file's status attribute ("complete", "running", "error"), None if there is none."""
    if not h5.is_file():
        return None
    import h5py
    try:
        with h5py.File(h5, "r", libver="latest", swmr=True) as f:
            return str(f.attrs.get("status", "running"))
    except OSError:
        return "unreadable"


def run_case(scene_json: str, h5: str, threads: int) -> dict:
    """One case in its own process (`python -m taisph.studies case ...`): a Dask task. Returns the case's row; a
    process that died without writing one raises, so that Dask retries the case."""
    result = pathlib.Path(h5).with_suffix(".result.json")
    result.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "taisph.studies", "case", scene_json, h5, "--threads", str(threads)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if not result.is_file():
        raise RuntimeError(f"case {pathlib.Path(h5).stem}: its process ended ({proc.returncode}) without a result:\n"
                           f"{proc.stderr[-2000:]}")
    return json.loads(result.read_text())


def _figures(run) -> dict:
    """The plate's figures of a plate_impact run with their standard errors (NaN where it has too few impacts)."""
    from .impact import plate_summary
    out = {}
    try:
        s = plate_summary(run)
    except (ValueError, IndexError, KeyError) as e:   # too short a run: no impact to analyse
        s = {"_note": str(e)}
    for name, err, _, _ in PLATE_FIGURES:
        out[name] = float(s.get(name, math.nan))
        out[err] = float(s.get(err, math.nan))
    # the peaks' support: the waves analysed, the sensors' impact duration against the time the wetting front
    # takes to cross a sensor's support 2h (where they agree the peaks are set by dx), and whether the largest
    # step resolves a peak over impact.PEAK_DURATION
    out.update(waves=int(s.get("windows", 0)), duration=float(s.get("duration", math.nan)),
               support_time=float(s.get("support_time", math.nan)), peak_resolved=bool(s.get("peak_resolved", False)))
    if "_note" in s:
        out["figures_note"] = s["_note"]
    return out


def _die_with_parent():
    """End this case process when the worker that started it dies (a killed worker): otherwise it would go on
    writing the run file that Dask's retry of the case resumes."""
    import threading
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(3)
    threading.Thread(target=watch, daemon=True).start()


def _case_main(scene_json: str, h5: str, threads: int) -> int:
    """The case process: run (or resume) the scene into its run file and write its row beside it."""
    from . import init, read_run
    from .errors import SimulationError
    from .simulation import Simulation

    _die_with_parent()
    init(arch=os.environ.get("TAISPH_ARCH", "cpu"), threads=threads, quiet=True)
    scene = Scene.from_json(pathlib.Path(scene_json).read_text())
    path = pathlib.Path(h5)
    t0 = time.perf_counter()
    status, error = "complete", ""
    resumed = _status(path) in ("running", "error")
    sim = None
    try:
        if resumed:
            sim = Simulation.resume(path)
            sim.run(out=path, resume=True)
        else:
            path.unlink(missing_ok=True)
            sim = Simulation(scene)
            sim.run(out=path, snapshot_every=scene.t_end / 20)
    except SimulationError as e:   # recorded, not raised: the study goes on
        status, error = f"error: {type(e).__name__}", str(e).splitlines()[0][:300]
    wall = time.perf_counter() - t0
    run = read_run(path)
    row = dict(status=status, error=error, t_reached=float(run.t[-1]) if len(run.t) else 0.0, t_end=scene.t_end,
               particles=int(sim.n) if sim is not None else 0, steps=int(len(run.t)), wall_s=wall,
               resumed=resumed)
    if scene.sensors and status == "complete" and any(s.name.startswith("s") for s in scene.sensors):
        row.update(_figures(run))
    path.with_suffix(".result.json").write_text(json.dumps(row))
    return 0


def _write_tables(out: pathlib.Path, cases: list, rows: dict, meta: dict):
    """study.csv and study.json as they stand (rows of the cases finished so far, in case order)."""
    names = list(cases[0]["params"]) if cases else []
    extra = sorted({k for r in rows.values() for k in r} - set(COLUMNS) - set(names))
    cols = ["case", *names, *[c for c in COLUMNS if c != "case"], *extra]
    tmp = out / "study.csv.tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for c in cases:
            if c["name"] in rows:
                w.writerow({"case": c["name"], **c["params"], **rows[c["name"]]})
    tmp.replace(out / "study.csv")
    doc = dict(meta, cases=[dict(name=c["name"], params=c["params"], row=rows.get(c["name"])) for c in cases])
    (out / "study.json").write_text(json.dumps(doc, indent=1, default=str))


def errorbar_chart(path, lines, *, xlabel: str, ylabel: str, title: str | None = None) -> pathlib.Path:
    """A PNG of error-bar lines: each (label or None, x, y, err, vline) draws y(x) with its errors (NaN: none) and,
    where vline is a number, a dotted vertical line there in the line's colour. Returns path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for label, x, y, err, vline in lines:
        drawn = ax.errorbar(x, y, yerr=[v if math.isfinite(v) else 0.0 for v in err], marker="o", capsize=3,
                            label=label)
        if vline is not None:
            ax.axvline(vline, ls=":", color=drawn[0].get_color(), lw=1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    if any(line[0] for line in lines):
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return pathlib.Path(path)


def _charts(out: pathlib.Path, cases: list, rows: dict) -> list[pathlib.Path]:
    """Each charted figure against each numeric varied parameter, one line per value of the others."""
    names = list(cases[0]["params"])
    files = []
    for fig_name, err_name, label, unit in (f for f in PLATE_FIGURES if f[0] in CHARTED):
        if not any(math.isfinite(rows.get(c["name"], {}).get(fig_name, math.nan)) for c in cases):
            continue
        for x_name in names:
            if not all(isinstance(c["params"][x_name], (int, float)) for c in cases):
                continue
            others = [n for n in names if n != x_name]
            groups = {}
            for c in cases:
                groups.setdefault(tuple(c["params"][n] for n in others), []).append(c)
            lines = []
            for key, group in groups.items():
                pts = [(c["params"][x_name], rows[c["name"]].get(fig_name, math.nan),
                        rows[c["name"]].get(err_name, math.nan)) for c in group if c["name"] in rows]
                pts = sorted(p for p in pts if math.isfinite(p[1]))
                if pts:
                    tag = ", ".join(f"{n} = {v:g}" if isinstance(v, float) else f"{n} = {v}"
                                    for n, v in zip(others, key))
                    lines.append((tag or None, *zip(*pts), None))
            files.append(errorbar_chart(out / f"{fig_name}_vs_{x_name}.png", lines, xlabel=x_name,
                                        ylabel=f"{label} ({figure_unit(unit, cases[0]['scene'].dim)})"))
    return files


def _summary(out: pathlib.Path, meta: dict, cases: list, rows: dict, charts: list):
    names = list(cases[0]["params"])
    varied = ", ".join(f"{n} = {meta['vary'][n]}" for n in names)
    lines = [f"# Study of {meta['scene']}", "",
             f"Varied: {varied}; fixed: {meta['fixed'] or 'nothing'}.",
             f"{len(rows)} of {len(cases)} cases have a row; "
             f"{sum(1 for r in rows.values() if r['status'] == 'complete')} complete, "
             f"{sum(1 for r in rows.values() if r['status'].startswith('error'))} stopped with a named error.", "",
             "| case | " + " | ".join(names) + " | status | t reached (s) | particles | steps | wall (s) |",
             "|" + "---|" * (len(names) + 6)]
    for c in cases:
        r = rows.get(c["name"])
        if r is None:
            lines.append(f"| {c['name']} | " + " | ".join(str(c["params"][n]) for n in names) + " | not run | | | | |")
            continue
        lines.append(f"| {c['name']} | " + " | ".join(str(c["params"][n]) for n in names)
                     + f" | {r['status']} | {r['t_reached']:.4g} | {r['particles']} | {r['steps']} | {r['wall_s']:.1f} |")
    if charts:
        lines += ["", "Charts: " + ", ".join(p.name for p in charts)]
    (out / "summary.md").write_text("\n".join(lines) + "\n")


def on_dask(calls, *, workers: int | None = None, threads_per_worker: int = 1, scheduler: str | None = None,
            retries: int = RETRIES, progress: bool = True):
    """Run each (key, function, args) of `calls` as a Dask task and yield (key, result) as each finishes, the
    result being the exception where the task failed more often than `retries` allows. On `scheduler` (an
    address) or else on a LocalCluster of `workers` processes (default: the cores over threads_per_worker),
    started and closed here; its dashboard address is printed when `progress`."""
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        n = workers or max(1, (os.cpu_count() or 1) // threads_per_worker)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
    client = Client(scheduler or cluster)
    try:
        link = getattr(client, "dashboard_link", None)
        if progress and link:
            print(f"[study] Dask dashboard: {link}", file=sys.stderr)
        futures = {client.submit(fn, *args, key=key, pure=False, retries=retries): key for key, fn, args in calls}
        for fut in as_completed(futures):
            try:
                yield futures[fut], fut.result()
            except Exception as e:
                yield futures[fut], e
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def study(scene: str, vary: dict, *, out, fixed: dict | None = None, workers: int | None = None,
          threads_per_worker: int = 1, scheduler: str | None = None, progress: bool = True,
          retries: int = RETRIES, resume: bool = False) -> list[dict]:
    """Run `scene` over the product of `vary` ({parameter: values}), `fixed` ({parameter: value}, e.g. dx, dim,
    t_end) in every case, into DIR `out`. Each case is a Dask task on `scheduler` (an address; None: a
    LocalCluster of `workers` processes, default the cores over threads_per_worker, started and closed here)
    that runs its simulation in its own process with `threads_per_worker` threads. Returns the rows in case
    order. Bad input is refused before anything is written or started. A DIR that already holds a study's
    cases is continued only with `resume=True` (complete cases kept, the others resumed from their checkpoint)."""
    fixed = dict(fixed or {})
    if not (isinstance(threads_per_worker, int) and threads_per_worker >= 1):
        raise ValueError(f"threads_per_worker={threads_per_worker!r} must be a whole number >= 1")
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers={workers!r} must be a whole number >= 1 or None (the cores)")
    cases = plan(scene, vary, fixed)
    out = pathlib.Path(out)
    if not resume and any((out / "cases").glob("*.json")):
        raise ValueError(f"{out} already holds a study's cases: give resume=True (--resume) to continue it, "
                         f"keeping its complete cases, or another directory")
    (out / "cases").mkdir(parents=True, exist_ok=True)
    meta = dict(scene=scene, vary=vary, fixed=fixed, threads_per_worker=threads_per_worker)
    rows = {}
    todo = []
    for c in cases:   # inputs first: every case's scene, before any compute
        js, h5 = out / "cases" / f"{c['name']}.json", out / "cases" / f"{c['name']}.h5"
        text = c["scene"].to_json()
        same = js.is_file() and js.read_text() == text
        if not same:
            js.write_text(text)
            h5.unlink(missing_ok=True)   # a changed scene starts over
        res = h5.with_suffix(".result.json")
        done = json.loads(res.read_text()) if same and res.is_file() else None
        if done is not None and _status(h5) in ("complete", "error") and (
                done["status"] == "complete" or done["status"].startswith("error")):
            rows[c["name"]] = dict(done, kept=True)   # finished before (or stopped by a named error): kept
        else:
            todo.append((c, js, h5))
    _write_tables(out, cases, rows, meta)
    if todo:
        calls = [(f"case-{c['name']}", run_case, (str(js), str(h5), threads_per_worker)) for c, js, h5 in todo]
        by_key = {f"case-{c['name']}": c for c, _, _ in todo}
        t0, failed = time.perf_counter(), 0
        for key, result in on_dask(calls, workers=workers, threads_per_worker=threads_per_worker,
                                   scheduler=scheduler, retries=retries, progress=progress):
            c = by_key[key]
            if isinstance(result, BaseException):   # the case's process died more often than the retries allow
                row = dict(status=f"failed: {type(result).__name__}", error=str(result).splitlines()[0][:300],
                           t_reached=math.nan, t_end=c["scene"].t_end, particles=0, steps=0, wall_s=math.nan,
                           resumed=False, kept=False)
                failed += 1
            else:
                row = dict(result, kept=False)
            rows[c["name"]] = row
            _write_tables(out, cases, rows, meta)
            if progress:
                done = sum(1 for cc, _, _ in todo if cc["name"] in rows)
                el = time.perf_counter() - t0
                eta = el * (len(todo) - done) / done if done else math.inf
                print(f"[study] {done}/{len(todo)} done, {len(todo) - done} running or queued, {failed} failed; "
                      f"{c['name']}: {row['status']}; ETA {eta:.0f} s", file=sys.stderr)
    charts = _charts(out, cases, rows)
    _summary(out, meta, cases, rows, charts)
    return [dict(case=c["name"], **c["params"], **rows[c["name"]]) for c in cases if c["name"] in rows]


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m taisph.studies")
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("case", help="run one case (the study's worker process)")
    c.add_argument("scene_json")
    c.add_argument("h5")
    c.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    return _case_main(a.scene_json, a.h5, a.threads)


if __name__ == "__main__":
    sys.exit(main())
